"""How much memory a planning MILP needs, and the refusal of one that would not fit.

The estimate is linear in the RMPN's size: building the sparse model, the
solver's copy of it (HiGHS presolve, LP factorisation, the branch-and-bound
tree of a few nodes) and the planner's own arrays grow with the number of
transitions (two per pair of adjacent cells) and of places.  The
coefficients are measured (``bench/bench_planner_scale.py``): about
1.2 kB per transition on open maps of 256 x 256 and 512 x 512 cells, all
included; the estimate rounds that up.

The limit is a share of what the machine has free: a quarter of ``MemAvailable``
(``/proc/meminfo``; the physical memory where that file does not exist),
or ``RMPP_MODEL_MEMORY_MB`` (megabytes) when that environment variable is
set.  A model above it is refused before any array is built, with its size
and the estimate, instead of being left to exhaust the machine.
"""

from __future__ import annotations

import os

from rmpp.errors import ModelTooLarge

__all__ = ["MEMORY_ENV", "estimate_bytes", "memory_limit_bytes", "check_model_size"]

#: Environment variable overriding the memory the planner allows itself, MB.
MEMORY_ENV = "RMPP_MODEL_MEMORY_MB"

_BYTES_PER_TRANSITION = 1600
_BYTES_PER_PLACE = 400
_BASE_BYTES = 64 * 2**20


def estimate_bytes(places: int, transitions: int) -> int:
    """Estimated peak memory of building and solving a model of this size, bytes."""
    return _BASE_BYTES + _BYTES_PER_TRANSITION * int(transitions) + _BYTES_PER_PLACE * int(places)


def _available_bytes() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def memory_limit_bytes() -> int | None:
    """The memory a model may take: ``RMPP_MODEL_MEMORY_MB``, else a quarter of what is free."""
    raw = os.environ.get(MEMORY_ENV, "").strip()
    if raw:
        try:
            mb = float(raw)
        except ValueError:
            raise ModelTooLarge(
                f"environment variable {MEMORY_ENV}={raw!r} is not a number of megabytes",
                places=0,
                transitions=0,
                needed_bytes=0,
                limit_bytes=0,
            ) from None
        return int(mb * 2**20)
    avail = _available_bytes()
    return None if avail is None else avail // 4


def _mb(n: int) -> str:
    return f"{n / 2**20:,.0f} MB" if n < 2**30 else f"{n / 2**30:,.1f} GB"


def check_model_size(
    places: int, transitions: int, *, what: str = "", at_least: bool = False
) -> int:
    """Raise :class:`~rmpp.errors.ModelTooLarge` when the model would not fit.

    Parameters
    ----------
    places, transitions:
        Size of the RMPN the model is built over.
    what:
        Words on where the size comes from, added to the message.
    at_least:
        The size is a lower bound (:mod:`rmpp.region_floor`), found before the
        searches that give the real one: the message says "at least".

    Returns
    -------
    int
        The estimate, bytes, when the model fits.
    """
    need = estimate_bytes(places, transitions)
    limit = memory_limit_bytes()
    if limit is not None and need > limit:
        origin = (
            f"{MEMORY_ENV}"
            if os.environ.get(MEMORY_ENV, "").strip()
            else ("a quarter of the memory this machine has free")
        )
        raise ModelTooLarge(
            f"the planning model is too large: {'at least ' if at_least else ''}"
            f"{places:,} cells and {transitions:,} moves"
            f"{(' (' + what + ')') if what else ''} would need "
            f"{'at least' if at_least else 'about'} {_mb(need)} of memory, "
            f"more than the {_mb(limit)} allowed ({origin}); use a coarser grid, fewer "
            f"robots or a goal whose zones are closer to the robots",
            places=places,
            transitions=transitions,
            needed_bytes=need,
            limit_bytes=limit,
        )
    return need
