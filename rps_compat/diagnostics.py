"""Process-wide counters that the end-of-script reports read.

Not part of the original ``rps`` API: the originals return the nominal input
(v1) or zeros (v2) when a barrier QP fails, and the v1 report never says so.
Here every failure is counted, so the report can show it.
"""

from __future__ import annotations

import warnings
from collections import Counter

_barrier_failures: Counter[str] = Counter()


def record_barrier_failure(certificate: str, detail: str = "") -> None:
    """Count one failed barrier QP of ``certificate`` and warn about it."""
    _barrier_failures[certificate] += 1
    msg = f"{certificate}: safety QP failed ({detail}); unsafe robots commanded to stop."
    warnings.warn(msg, RuntimeWarning, stacklevel=3)


def barrier_failures() -> dict[str, int]:
    """Failure counts per certificate name since the last :func:`reset`."""
    return dict(_barrier_failures)


def reset() -> None:
    _barrier_failures.clear()
