"""Which Robotarium API generation (v1 or v2) is being imitated.

The generation decides what ``Robotarium(...)`` builds (v1: axle 0.105 m, no
initialization drive, ``call_at_scripts_end()``; v2: axle 0.11 m, the charger
initialization drive, ``debug()``), how the names that exist in both
generations with different behaviour act (``create_si_to_uni_dynamics``,
``create_si_to_uni_dynamics_with_backwards_motion``, ``create_si_to_uni_mapping``,
``create_si_position_controller`` defaults, ``topological_neighbors``), and which
names a star import gives (:mod:`rps_compat._star`). It is, first rule that
applies:

1. what :func:`set_generation` set in this process;
2. the environment variable ``RPS_COMPAT_API`` (``v1`` or ``v2``);
3. for ``Robotarium(...)`` only: a call only one generation accepts (positional
   arguments: v1, v2 is keyword-only; a v2-only keyword such as
   ``skip_initialization``: v2, v1 rejects it). These win even over 1 and 2,
   which could only turn the call into a TypeError;
4. what the calling script shows (:mod:`rps_compat._detect`): its constructor
   call, its end-of-script report (``call_at_scripts_end()`` v1, ``debug()`` v2),
   names only one generation has (``r.axes``/``r.figure`` v1,
   ``r._axes_handle``/``r._fig`` v2, the generation-only utility functions). The
   whole module is read, so a factory called before the Robotarium is created
   already follows the script. Code of an imported module (a library such as
   ``rmpp``) is not read; it follows the Robotarium already created (5), else the
   ``__main__`` script;
5. the generation of the last ``Robotarium`` created in this process;
6. v2, the generation the server runs now, with a one-time
   :class:`GenerationWarning` saying how to choose v1 when the code asking is a
   script (an imported module gets v2 silently).

:func:`generation_shown_by` is rules 1, 2, 4 and 5 for a given frame (None when
nothing decides); :func:`generation` adds rule 6.

Randomness
----------
The originals draw from numpy's and Python's global generators (v2's staging
slots use ``random.sample``, which seeding numpy does not fix). Here the v2
staging slots are drawn as on the server, with ``random.sample`` on Python's
global ``random`` state (:func:`python_random`), and every other random draw of
``rps_compat`` (initial conditions, waypoints of the initialization drive, sensor
noise, random graphs) comes from one :class:`numpy.random.Generator`,
:func:`rng`. :func:`seed` seeds both (``random.seed(k)`` and the generator);
else the environment variable ``RPS_COMPAT_SEED`` (an integer) seeds both when
either is first used; else the generator comes from OS entropy and ``random``
keeps its own state (which a script's ``random.seed`` fixes, as on the server).
``seed(k)`` followed by the same script gives the same run.
"""

from __future__ import annotations

import os
import random
import sys
import types
import warnings
from typing import Literal

import numpy as np

Generation = Literal["v1", "v2"]
_override: Generation | None = None
_inferred: Generation | None = None
_rng: np.random.Generator | None = None


class GenerationWarning(UserWarning):
    """The script shows neither generation; rps_compat simulates v2 (how to choose v1)."""


_warned = False


def as_generation(value: str, what: str = "generation") -> Generation:
    """``value`` as a :data:`Generation`; ValueError naming ``what`` otherwise."""
    if value == "v1":
        return "v1"
    if value == "v2":
        return "v2"
    raise ValueError(f"{what} must be 'v1' or 'v2', got {value!r}")


def _explicit() -> Generation | None:
    if _override is not None:
        return _override
    env = os.environ.get("RPS_COMPAT_API", "").strip().lower()
    if not env:
        return None
    return as_generation(env, "RPS_COMPAT_API")


def generation_shown_by(frame: types.FrameType | None) -> Generation | None:
    """Rules 1, 2, 4, 5 of the module docstring for code running in ``frame``.

    ``frame`` may be an rps_compat frame: the first frame outside rps_compat is
    the one read. None when nothing decides (rule 6 is the caller's).
    """
    from rps_compat import _detect

    explicit = _explicit()
    if explicit is not None:
        return explicit
    user = _detect.caller(frame)
    if user is not None and _detect.is_script(user):
        verdict = _detect.evidence_of(user).verdict
        if verdict is not None:
            return verdict
    elif _inferred is not None:
        return _inferred  # a library follows the Robotarium
    main = _detect.main_frame_evidence()
    if main is not None and main.verdict is not None:
        return main.verdict
    return _inferred


def generation() -> Generation:
    """The generation in force for the code calling this (see the module docstring)."""
    gen = generation_shown_by(sys._getframe(1))
    if gen is not None:
        return gen
    _warn_default(sys._getframe(1))
    return "v2"


def _warn_default(frame: types.FrameType | None) -> None:
    """Rule 6: tell a script's author once per process that v2 was assumed, and how to choose.

    Code of an imported module (a library constructing the Robotarium or calling a
    factory) gets v2 silently: the warning is for the author of a script.
    """
    global _warned
    from rps_compat import _detect

    user = _detect.caller(frame)
    if _warned or user is None or not _detect.is_script(user):
        return
    _warned = True
    message = (
        f"rps_compat: the script does not show which Robotarium API it is written for "
        f"({_detect.evidence_of(user).summary()}); simulating v2, the API the Robotarium "
        "runs now. A v1 script shows it by calling r.call_at_scripts_end() (a v2 one by "
        "r.debug()); or choose with RPS_COMPAT_API=v1|v2 or rps_compat.set_generation('v1') "
        "before creating the Robotarium."
    )
    warnings.warn_explicit(message, GenerationWarning, user.f_code.co_filename, user.f_lineno)


def set_generation(gen: Generation | None) -> None:
    """Force ``'v1'`` or ``'v2'`` for this process; ``None`` restores the default.

    ``None`` also forgets the generation of earlier ``Robotarium`` objects.
    """
    global _override, _inferred
    if gen is None:
        _inferred = None
    _override = None if gen is None else as_generation(gen)


def _note_constructor_generation(gen: Generation) -> None:
    """Remember the generation of the ``Robotarium`` just created (rule 5)."""
    global _inferred
    _inferred = gen


def seed(value: int | None) -> None:
    """Restart ``rps_compat``'s random streams from ``value`` (``None``: OS entropy).

    Seeds the PCG64 generator behind :func:`rng` and Python's global ``random``
    state, which the v2 staging slots are drawn from (``random.sample``, as on
    the server).

    Parameters
    ----------
    value : int or None
        The seed.
    """
    global _rng
    if value is not None and not isinstance(value, (int, np.integer)):
        raise TypeError(f"seed must be an int or None, got {value!r}")
    _rng = np.random.default_rng(value)
    random.seed(None if value is None else int(value))


def _env_seed() -> int | None:
    env = os.environ.get("RPS_COMPAT_SEED", "").strip()
    if not env:
        return None
    try:
        return int(env)
    except ValueError:
        raise ValueError(f"RPS_COMPAT_SEED must be an integer, got {env!r}") from None


def rng() -> np.random.Generator:
    """The generator behind every random draw of ``rps_compat`` but the staging slots.

    Created on first use from ``RPS_COMPAT_SEED`` when that is set (which then
    also seeds Python's ``random``, see :func:`python_random`), else from OS
    entropy; :func:`seed` replaces it.
    """
    global _rng
    if _rng is None:
        value = _env_seed()
        _rng = np.random.default_rng(value)
        if value is not None:
            random.seed(value)
    return _rng


def python_random() -> types.ModuleType:
    """Python's global ``random`` state, which the v2 staging slots are drawn from.

    The server calls ``random.sample`` on the global state, so a script's own
    ``random.seed`` fixes its charger slots; here ``RPS_COMPAT_SEED`` (applied on
    the first draw of either stream) and :func:`seed` fix them too.  Returns the
    ``random`` module (its functions share that state).
    """
    rng()  # applies RPS_COMPAT_SEED to both streams on first use
    return random
