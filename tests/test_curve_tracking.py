"""The curve tracker's command shaping: inside the v2 barrier's speed octagon, and a
robot that starts facing away from its first move turns on the spot, then follows the
curve inside the cells it holds without a clipped turn."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmpp.arena import Arena
from rmpp.curve_tracking import CurveTracker, octagon_scale
from rmpp.trajectory import build_trajectory

ARENA = Arena(8, 5, secure_area=0.1)
PROJECTION_M = 0.03  # the v2 unicycle barrier's default projection distance


def _v2_barrier():
    from rps_compat.utilities.barrier_certificates import (
        create_uni_barrier_certificate_with_boundary,
    )

    return create_uni_barrier_certificate_with_boundary(
        safety_radius=0.12,
        projection_distance=PROJECTION_M,
        boundary_points=np.array([-1.6, 1.6, -1.0, 1.0]),
    )


@settings(max_examples=120, deadline=None)
@given(
    st.floats(-np.pi, np.pi),
    st.floats(-np.pi, np.pi),
    st.floats(-0.3, 0.3),
    st.floats(-4.0, 4.0),
)
def test_octagon_scaled_commands_pass_the_v2_barrier_unchanged(th0, th1, v, w):
    # Two robots far apart and far from the boundary: only the speed octagon can bind.
    barrier = _v2_barrier()
    poses = np.array([[-0.8, 0.8], [0.0, 0.0], [th0, th1]])
    dxu = np.array([[v, 0.0], [w, 0.0]])
    out = octagon_scale(dxu, poses, PROJECTION_M)
    # The scaling is uniform (curvature kept) and never speeds a robot up.
    ratio = out[:, 0] / np.where(dxu[:, 0] != 0, dxu[:, 0], 1.0)
    scale = ratio[np.abs(dxu[:, 0]) > 1e-12]
    assert np.all(scale <= 1.0 + 1e-12) and np.all(scale > 0)
    assert np.allclose(scale, scale[0]) if scale.size else True
    # Oracle: the platform's own barrier leaves the scaled command as it is ...
    certified = np.asarray(barrier(out.copy(), poses.copy()), dtype=float)
    assert np.allclose(certified, out, atol=1e-6)
    # ... and the scaling is not needlessly slow: 1 % past it, the barrier cuts.
    if scale.size and scale[0] < 1.0:
        beyond = out * 1.01
        cut = np.asarray(barrier(beyond.copy(), poses.copy()), dtype=float)
        assert not np.allclose(cut, beyond, atol=1e-6)


def _held_cells_contain(arena: Arena, cells, p, slack: float) -> bool:
    """Whether ``p`` lies in the union of ``cells`` grown by ``slack`` (test's own boxes)."""
    for c in cells:
        x0, y0, w, h = arena.cell_rect(c)
        if x0 - slack <= p[0] <= x0 + w + slack and y0 - slack <= p[1] <= y0 + h + slack:
            return True
    return False


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("heading", [0.0, np.pi, -np.pi / 2])
def test_a_robot_facing_away_from_its_first_move_keeps_to_its_cells(heading):
    import rps_compat.robotarium as robotarium
    from rmpp.robotarium_setup import report_counts
    from rmpp.tracking import RobotariumSession, TrackingParams, platform_tools

    # Robot 0's first move goes up (+y); it starts facing right, left or down.
    path = [(2, 1), (2, 2), (3, 2), (4, 2), (4, 3)]
    starts = ARENA.initial_poses([path[0], (7, 4)], 0.0)
    starts[2, 0] = heading
    r = robotarium.Robotarium(
        number_of_robots=2,
        show_figure=False,
        sim_in_real_time=False,
        initial_conditions=starts,
        skip_initialization=True,
    )
    session = RobotariumSession(r)
    params = TrackingParams(tolerance=0.04)
    tools = platform_tools(r, params)
    cut = []
    barrier = tools.barrier

    def counting(dxu, poses):
        out = barrier(dxu, poses)
        cut.append(float(np.abs(np.asarray(out) - np.asarray(dxu)).max()))
        return out

    tools.barrier = counting
    tracker = CurveTracker(2, tools, params, hold=session.poses[:2])
    traj = build_trajectory(ARENA, path, 4, kind="spline", start=session.poses[:2, 0])
    k = 0
    driving_at_limit = 0
    tracker.follow(0, traj, k)
    for _ in range(3000):
        tracker.advance(session.poses)
        if tracker.idle(0):
            k += 1
            if k == len(path) - 1:
                break
            tracker.follow(0, traj, k)
        # The robot is inside the two cells its move holds.
        assert _held_cells_contain(ARENA, [path[k], path[k + 1]], session.poses[:2, 0], 0.0)
        nominal = tracker.nominal_commands(session.poses)
        # It never drives on with its turn rate at the limit (clipped): it slows down.
        if nominal[0, 0] > 0.02:
            driving_at_limit += abs(nominal[1, 0]) >= 0.99 * params.angular_velocity_limit
        session.step(tracker.certify(nominal, session.poses))
    assert k == len(path) - 1, "the robot did not finish its path"
    assert driving_at_limit == 0
    assert max(cut) <= 1e-6  # the barrier never had to change a command
    r.debug()
    assert report_counts(r)["actuator"] == 0
