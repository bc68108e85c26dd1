"""Which Robotarium API generation (v1 or v2) is being imitated.

Most names exist in only one generation, so they need no choice.  Where a name
exists in both with different behaviour (``create_si_to_uni_dynamics``,
``create_si_position_controller`` defaults, ``create_si_to_uni_mapping``,
``determine_font_size``, ``topological_neighbors``, the ``Robotarium``
constructor when called with keywords both generations accept), the
generation is:

1. whatever :func:`set_generation` set in this process, else
2. the environment variable ``RPS_COMPAT_API`` (``v1`` or ``v2``), else
3. ``v2``, the generation the server runs now.

The ``Robotarium`` constructor overrides this from the call itself: positional
arguments are v1 only (v2 is keyword-only); a v2-only keyword
(``skip_initialization``, ``use_distance_sensors``, ``obstacles``,
``show_*``) means v2.
"""

from __future__ import annotations

import os
from typing import Literal

Generation = Literal["v1", "v2"]
_VALID = ("v1", "v2")
_override: str | None = None


def generation() -> Generation:
    """The generation in force for names whose behaviour differs."""
    if _override is not None:
        return _override  # type: ignore[return-value]
    env = os.environ.get("RPS_COMPAT_API", "v2").strip().lower()
    if env not in _VALID:
        raise ValueError(f"RPS_COMPAT_API must be 'v1' or 'v2', got {env!r}")
    return env  # type: ignore[return-value]


def set_generation(gen: Generation | None) -> None:
    """Force ``'v1'`` or ``'v2'`` for this process; ``None`` restores the default."""
    global _override
    if gen is not None and gen not in _VALID:
        raise ValueError(f"generation must be 'v1' or 'v2', got {gen!r}")
    _override = gen
