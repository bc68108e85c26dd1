"""End to end: 20 robots swap antipodal points on an ellipse in rps_compat's Robotarium.

Each robot heads for the point opposite it, so all 20 meet in the middle. With the SI
position controller, the SI->unicycle map and the unicycle barrier with boundary, the
end-of-script report must show no collision (too-close) and no boundary count, the
robots must actually arrive (so the run is not trivially safe by standing still), and
no barrier QP may have failed.
"""

from __future__ import annotations

import numpy as np
import pytest

from rps_compat import api, diagnostics
from rps_compat.utilities import barrier_certificates as bc
from rps_compat.utilities import transformations as tf

N = 20
STEPS = 1500  # 49.5 s of robot time; the swap needs about 40 s


def _ellipse_poses():
    ang = np.linspace(0, 2 * np.pi, N, endpoint=False)
    return np.vstack([1.3 * np.cos(ang), 0.8 * np.sin(ang), ang + np.pi])


def _drive(r, barrier, si_to_uni, controller, goals):
    for _ in range(STEPS):
        x = r.get_poses()
        dxu = barrier(si_to_uni(controller(x[:2], goals), x), x)
        r.set_velocities(np.arange(N), dxu)
        r.step()
    return r.get_poses()


@pytest.fixture(autouse=True)
def _restore_generation():
    yield
    api.set_generation(None)
    diagnostics.reset()


@pytest.mark.slow
def test_v2_antipodal_swap_is_clean(capsys):
    from rps_compat.robotarium import Robotarium
    from rps_compat.utilities.controllers import create_si_position_controller

    api.set_generation("v2")
    diagnostics.reset()
    ic = _ellipse_poses()
    goals = -ic[:2]
    r = Robotarium(
        number_of_robots=N,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=ic,
        skip_initialization=True,
    )
    final = _drive(
        r,
        bc.create_uni_barrier_certificate_with_boundary(),
        tf.create_si_to_uni_dynamics_v2(),
        create_si_position_controller(),
        goals,
    )
    r.debug()
    report = capsys.readouterr().out
    assert "too close" not in report and "outside boundaries" not in report
    assert "Barrier certificate QP failures" not in report
    assert r._errors.get("robots_too_close", 0) == 0
    assert r._errors.get("robots_outside_boundaries", 0) == 0
    assert diagnostics.barrier_failures() == {}
    assert np.max(np.hypot(*(final[:2] - goals))) < 0.05


@pytest.mark.slow
def test_v1_antipodal_swap_is_clean(capsys):
    from rps_compat.robotarium import Robotarium
    from rps_compat.utilities.controllers import create_si_position_controller

    api.set_generation("v1")
    diagnostics.reset()
    ic = _ellipse_poses()
    goals = -ic[:2]
    r = Robotarium(N, False, False, ic)
    final = _drive(
        r,
        bc.create_unicycle_barrier_certificate_with_boundary(),
        tf.create_si_to_uni_dynamics_v1(),
        create_si_position_controller(),
        goals,
    )
    r.call_at_scripts_end()
    report = capsys.readouterr().out
    assert "collided" not in report and "outside the boundaries" not in report
    assert "Barrier certificate QP failures" not in report
    assert diagnostics.barrier_failures() == {}
    assert np.max(np.hypot(*(final[:2] - goals))) < 0.05


def test_failure_shows_in_the_end_of_script_report(capsys):
    import warnings

    from rps_compat.robotarium import Robotarium

    api.set_generation("v2")
    diagnostics.reset()
    ic = np.array([[0.0, 0.0], [0.0, 0.0], [0.5, 0.5]])  # two robots on one spot
    r = Robotarium(
        number_of_robots=2,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=ic,
        skip_initialization=True,
    )
    barrier = bc.create_uni_barrier_certificate_with_boundary()
    x = r.get_poses()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        dxu = barrier(np.array([[0.1, 0.1], [0.0, 0.0]]), x)
    assert np.all(dxu == 0.0)
    r.set_velocities(np.arange(2), dxu)
    r.step()
    r.debug()
    assert "Barrier certificate QP failures" in capsys.readouterr().out
