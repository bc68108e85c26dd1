"""A value that kills the process that unpickles it, unless that is the process that
made it: put into a sweep task, it kills the Dask worker that receives the task (as a
segfaulting solver would) and nothing else.

The in-process scheduler unpickles a task too, and Dask (2026.11) pickles what it
got again for the worker: unpickled in the maker's process, the value is again a
killer with the maker's pid, so the copy the worker receives still kills it."""

from __future__ import annotations

import os


def _die_unless(pid: int) -> DiesInWorker:
    if os.getpid() != pid:
        os._exit(3)
    return DiesInWorker(pid)


class DiesInWorker:
    """Pickles to a call of :func:`_die_unless` with the maker's pid."""

    def __init__(self, pid: int | None = None):
        self.pid = os.getpid() if pid is None else pid

    def __reduce__(self):
        return (_die_unless, (self.pid,))
