"""Which Robotarium API generation (v1 or v2) is being imitated.

Most names exist in only one generation, so they need no choice.  Where a name
exists in both with different behaviour (``create_si_to_uni_dynamics``,
``create_si_position_controller`` defaults, ``create_si_to_uni_mapping``,
``determine_font_size``, ``topological_neighbors``, the ``Robotarium``
constructor when called with keywords both generations accept), the
generation is:

1. whatever :func:`set_generation` set in this process, else
2. the environment variable ``RPS_COMPAT_API`` (``v1`` or ``v2``), else
3. the generation of the last ``Robotarium`` whose constructor call was
   unambiguous (see below), so that ``create_si_to_uni_mapping()`` called after
   ``Robotarium(5, True, False)`` behaves as in v1, else
4. ``v2``, the generation the server runs now.

The ``Robotarium`` constructor overrides this from the call itself: positional
arguments are v1 only (v2 is keyword-only); a v2-only keyword
(``skip_initialization``, ``use_distance_sensors``, ``obstacles``,
``show_*``) means v2.

Randomness
----------
The originals draw from numpy's and Python's global generators (v2's staging
slots use ``random.sample``, which seeding numpy does not fix). Here every
random draw of ``rps_compat`` (initial conditions, staging slots, waypoints of
the initialization drive, sensor noise, random graphs) comes from one
:class:`numpy.random.Generator`, :func:`rng`. It is seeded by :func:`seed`, else
by the environment variable ``RPS_COMPAT_SEED`` (an integer) when first used,
else from OS entropy. ``seed(k)`` followed by the same script gives the same run.
"""

from __future__ import annotations

import os
from typing import Literal

import numpy as np

Generation = Literal["v1", "v2"]
_VALID = ("v1", "v2")
_override: str | None = None
_inferred: str | None = None
_rng: np.random.Generator | None = None


def generation() -> Generation:
    """The generation in force for names whose behaviour differs."""
    if _override is not None:
        return _override  # type: ignore[return-value]
    env = os.environ.get("RPS_COMPAT_API", "").strip().lower()
    if not env:
        return _inferred or "v2"  # type: ignore[return-value]
    if env not in _VALID:
        raise ValueError(f"RPS_COMPAT_API must be 'v1' or 'v2', got {env!r}")
    return env  # type: ignore[return-value]


def set_generation(gen: Generation | None) -> None:
    """Force ``'v1'`` or ``'v2'`` for this process; ``None`` restores the default.

    ``None`` also forgets the generation inferred from earlier constructor calls.
    """
    global _override, _inferred
    if gen is None:
        _inferred = None
    if gen is not None and gen not in _VALID:
        raise ValueError(f"generation must be 'v1' or 'v2', got {gen!r}")
    _override = gen


def _note_constructor_generation(gen: Generation) -> None:
    """Remember the generation an unambiguous ``Robotarium(...)`` call asked for."""
    global _inferred
    _inferred = gen


def seed(value: int | None) -> None:
    """Restart the ``rps_compat`` random stream from ``value`` (``None``: OS entropy).

    Parameters
    ----------
    value : int or None
        Seed of the PCG64 stream behind :func:`rng`.
    """
    global _rng
    if value is not None and not isinstance(value, (int, np.integer)):
        raise TypeError(f"seed must be an int or None, got {value!r}")
    _rng = np.random.default_rng(value)


def rng() -> np.random.Generator:
    """The generator behind every random draw of ``rps_compat``.

    Created on first use from ``RPS_COMPAT_SEED`` when that is set, else from
    OS entropy; :func:`seed` replaces it.
    """
    global _rng
    if _rng is None:
        env = os.environ.get("RPS_COMPAT_SEED", "").strip()
        if env:
            try:
                value: int | None = int(env)
            except ValueError:
                raise ValueError(f"RPS_COMPAT_SEED must be an integer, got {env!r}") from None
        else:
            value = None
        _rng = np.random.default_rng(value)
    return _rng
