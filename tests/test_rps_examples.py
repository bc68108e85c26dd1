"""Every example script under rps_compat/examples runs headless to completion."""

from __future__ import annotations

import pkgutil
import runpy
import time
import warnings

import pytest

import rps_compat
import rps_compat.examples
import rps_compat.robotarium as robotarium_module
from rps_compat import api, diagnostics

EXAMPLES = sorted(m.name for m in pkgutil.iter_modules(rps_compat.examples.__path__))


@pytest.fixture(autouse=True)
def _no_pacing(monkeypatch):
    # The scripts ask for sim_in_real_time=True like user scripts do; skip the waiting.
    monkeypatch.setattr(
        robotarium_module, "_wait_for_real_time", lambda prev, dt: time.perf_counter()
    )
    yield
    api.set_generation(None)
    diagnostics.reset()


def test_examples_are_found():
    assert {"v1_go_to_poses", "v1_consensus_ring", "v2_patrol", "v2_distance_sensor_stop"} <= set(
        EXAMPLES
    )


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_runs_clean(name, capsys):
    rps_compat.seed(2024)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # solver chatter is not what this test is about
        runpy.run_module(f"rps_compat.examples.{name}", run_name="__main__")
    out = capsys.readouterr().out
    if name.startswith("v1"):
        assert "##### DEBUG OUTPUT #####" in out
        assert "collided" not in out and "outside the boundaries" not in out
    else:
        assert "Your simulation took approximately" in out
        assert "will NOT run" not in out
