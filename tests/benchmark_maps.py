"""Where the tests find the MovingAI benchmark maps: one place, one override.

The three small maps the tests use are kept in ``tests/data/maps/`` (with their
notice), so a fresh clone has them.  ``RMPP_MAPS=DIR`` points the tests at
another folder holding maps of the same names (e.g. the team's shared one); a
map found in neither place skips the test that needs it, saying where it looked.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

#: The maps shipped with the tests.
BUNDLED = Path(__file__).resolve().parent / "data" / "maps"
#: Environment variable naming a folder that overrides :data:`BUNDLED`.
ENV_VAR = "RMPP_MAPS"


def maps_dir() -> Path:
    """The folder maps are read from: ``$RMPP_MAPS`` when set, else :data:`BUNDLED`."""
    override = os.environ.get(ENV_VAR)
    return Path(override) if override else BUNDLED


def map_path(name: str) -> Path:
    """The path of benchmark map ``name`` (without ``.map``); skips the test when absent."""
    path = maps_dir() / f"{name}.map"
    if not path.is_file():
        where = f"{ENV_VAR}={os.environ[ENV_VAR]}" if os.environ.get(ENV_VAR) else "the default"
        hint = f"{ENV_VAR}=DIR names a folder with it"
        pytest.skip(f"benchmark map {path} not found ({where}; {hint})")
    return path
