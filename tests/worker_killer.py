"""A value that kills the process that unpickles it, unless that is the process that
made it: put into a sweep task, it kills the Dask worker that receives the task (as a
segfaulting solver would) and nothing else (the in-process scheduler unpickles too)."""

from __future__ import annotations

import os


def _die_unless(pid: int) -> str:
    if os.getpid() != pid:
        os._exit(3)
    return "harmless here"


class DiesInWorker:
    """Pickles to a call of :func:`_die_unless` with the maker's pid."""

    def __reduce__(self):
        return (_die_unless, (os.getpid(),))
