"""The mission runtime driven by hand, as the Robotarium driver drives it: the
asynchronous request/arrived protocol, waits and blockers, scheduled replans,
timers, and errors on misuse."""

from __future__ import annotations

import pytest
from test_executor import corridor

from rmpp.events import EventQueue
from rmpp.ltl import observe
from rmpp.runtime import MissionRuntime
from rmpp.scenario import scenario_from_dict


def crossing(**execution):
    return scenario_from_dict(
        {
            "name": "crossing",
            "robots": [[0, 1], [1, 0]],
            "grid": {"width": 3, "height": 3, "obstacles": [[1, 0, 1], [0, 0, 0], [1, 0, 1]]},
            "zones": {"rows": [[2, 1, "b", 0.9], [1, 2, "c", 0.9]]},
            "mission": {"kind": "boolean", "formula": "b & c"},
            "execution": execution,
        }
    )


def test_async_protocol_by_hand():
    rt = MissionRuntime(crossing(), mode="async")
    rt.start(10.0)  # the caller's clock need not start at 0
    paths = rt.remaining_paths()
    assert all(p[1] == (1, 1) for p in paths)  # both must cross the centre
    first = 0  # equal path lengths: the lower robot number goes first
    other = 1 - first
    assert rt.request(first, 10.0) == (1, 1)
    assert rt.request(first, 10.1) == (1, 1)  # asking again while moving: same grant
    assert rt.request(other, 10.1) is None
    assert rt.waiting[other].blocker == first and rt.waiting[other].reason == "occupied"
    with pytest.raises(ValueError, match="grant"):
        rt.arrived(other, (1, 1), 10.5)
    rt.arrived(first, (1, 1), 11.0)
    assert rt.request(other, 11.0) is None  # still standing in the centre
    nxt = rt.request(first, 11.0)
    assert nxt == paths[first][2]
    assert rt.request(other, 11.5) is None  # it holds the centre until it arrives
    rt.arrived(first, nxt, 12.0)
    assert rt.request(other, 12.0) == (1, 1)
    assert other not in rt.waiting
    rt.arrived(other, (1, 1), 13.0)
    last = rt.request(other, 13.0)
    rt.arrived(other, last, 14.0)
    assert rt.done and rt.success
    tr = rt.trace
    assert tr.makespan_s == pytest.approx(4.0)
    assert [s.time_s for s in tr.steps] == pytest.approx([0.0, 1.0, 2.0, 3.0, 4.0])
    assert {w.wait.blocker for w in tr.waits} == {first}
    assert tr.stages[0].observation == frozenset({"b", "c"}) and tr.stages[0].goal_holds


def test_sync_round_protocol_and_misuse():
    rt = MissionRuntime(crossing(), mode="sync")
    with pytest.raises(RuntimeError, match="start"):
        rt.decide_round(0.0)
    rt.start(0.0)
    with pytest.raises(RuntimeError, match="start\\(\\) called twice"):
        rt.start(0.0)
    with pytest.raises(RuntimeError, match="async"):
        rt.request(0, 0.0)
    d = rt.decide_round(0.0)
    assert len(d.granted) == 1 and len(d.waits) == 1
    rt.complete_round(d, 1.0)
    assert set(rt.waiting) == {d.waits[0].robot}
    while not rt.done:
        d = rt.decide_round(rt.trace.steps[-1].time_s)
        rt.complete_round(d, rt.trace.steps[-1].time_s + 1.0)
    assert rt.success and rt.trace.makespan_s == 3.0
    with pytest.raises(ValueError, match="mode"):
        MissionRuntime(crossing(), mode="lockstep")


def test_temporal_and_spatial_replans():
    sc = corridor("long", 8, execution={"replan_period_s": 2.5})
    rt = MissionRuntime(sc, mode="sync")
    rt.start(0.0)
    assert rt.next_timer(0.0) == pytest.approx(2.5)
    t = 0.0
    while not rt.done:
        d = rt.decide_round(t)
        t += 1.0
        rt.complete_round(d, t)
    reasons = [(r.reason, r.time_s) for r in rt.trace.replans]
    assert reasons == [("start", 0.0), ("period", 3.0), ("period", 6.0)]
    assert rt.success and rt.trace.moves == 7

    sc2 = corridor("long2", 8, execution={"replan_every_cells": 3})
    rt = MissionRuntime(sc2, mode="async")
    rt.start(0.0)
    t = 0.0
    while not rt.done:
        cell = rt.request(0, t)
        t += 1.0
        rt.arrived(0, cell, t)
    assert [r.reason for r in rt.trace.replans] == ["start", "cells", "cells"]
    assert [r.starts[0] for r in rt.trace.replans] == [(0, 0), (3, 0), (6, 0)]


def test_timed_event_fires_at_its_time_and_instant_replans():
    sc = corridor(
        "moving-goal",
        6,
        events=[
            {
                "kind": "instant",
                "time_s": 2.0,
                "replace_zones": True,
                "zone_rows": [[0, 0, "b", 0.9]],
            }
        ],
    )
    rt = MissionRuntime(sc, mode="async")
    rt.start(0.0)
    assert rt.next_timer(0.0) == 2.0
    cell = rt.request(0, 0.0)
    rt.arrived(0, cell, 1.0)
    cell = rt.request(0, 1.0)
    rt.tick(2.0)  # the event fires while the robot moves: applied, replan waits
    ev = rt.trace.events[0]
    assert ev.fired_time_s == 2.0 and ev.applied_by == "instant"
    assert len(rt.trace.replans) == 1 and rt.replan_due == "instant"
    assert rt.request(0, 2.0) == cell  # moving: keeps its grant
    rt.arrived(0, cell, 2.5)  # arrival: the replan runs, the robot turns back
    assert [r.reason for r in rt.trace.replans] == ["start", "instant"]
    # _fire applied the event; the replan that planned with it says so
    assert rt.trace.replans[0].events_applied == []
    assert rt.trace.replans[1].events_applied == [0]
    t = 2.5
    while not rt.done:
        c = rt.request(0, t)
        t += 1.0
        rt.arrived(0, c, t)
    assert rt.success and rt.cells == [(0, 0)]


def test_every_applied_event_is_reported_by_the_replan_that_first_plans_with_it():
    """INSTANT (applied when fired) and CHANGE (applied by a replan) alike: each applied
    event is in the events_applied of exactly one replan, the first one after it."""
    sc = corridor(
        "both-kinds",
        6,
        execution={"replan_every_cells": 2},
        events=[
            {"kind": "instant", "time_s": 0.0, "zone_rows": [[5, 0, "b", 0.95]]},
            {"kind": "change", "stage": 1, "cells": 1, "zone_rows": [[4, 0, "b", 0.9]]},
            {"kind": "instant", "stage": 1, "cells": 3, "zone_rows": [[3, 0, "b", 0.9]]},
        ],
    )
    rt = MissionRuntime(sc, mode="async")
    rt.start(0.0)
    t = 0.0
    while not rt.done:
        c = rt.request(0, t)
        t += 1.0
        rt.arrived(0, c, t)
        rt.tick(t)
    trace = rt.trace
    assert trace.applied_order == [0, 1, 2]
    for rec in trace.events:
        reporting = [r for r in trace.replans if rec.position in r.events_applied]
        assert len(reporting) == 1, (rec.position, [r.events_applied for r in trace.replans])
        first_after = min(
            (r for r in trace.replans if r.seq > rec.applied_seq), key=lambda r: r.seq
        )
        assert reporting[0] is first_after
    # the event fired at 0 is planned with by the start plan
    assert trace.replans[0].reason == "start" and trace.replans[0].events_applied == [0]


def test_observe_activation_rule():
    sc = crossing()
    env = sc.environment
    assert observe(env, [(2, 1)], 0.5) == frozenset({"b"})
    assert observe(env, [(2, 1), (1, 2)], 0.95) == frozenset()
    assert observe(env, [], 0.5) == frozenset()


def test_event_queue_books():
    sc = scenario_from_dict(
        {
            "name": "q",
            "robots": [[0, 0]],
            "grid": {"width": 3, "height": 1},
            "zones": {"rows": [[2, 0, "b", 0.9]]},
            "events": [
                {"kind": "change", "time_s": 1.0, "zone_rows": [[1, 0, "b", 0.5]]},
                {"kind": "instant", "stage": 1, "cells": 2, "zone_rows": [[1, 0, "b", 0.1]]},
                {"kind": "change", "time_s": 1.0, "zone_rows": [[0, 0, "b", 0.5]]},
                {"kind": "change", "stage": 2, "cells": 0, "zone_rows": [[0, 0, "b", 0.2]]},
            ],
        }
    )
    q = EventQueue(sc.events)
    assert q.next_time() == 1.0
    assert q.fire(0.5, 1, 0) == []
    fired = q.fire(1.0, 1, 1)
    assert [f.position for f in fired] == [0, 2]
    assert q.buffered == ()  # the runtime buffers each CHANGE as it takes it
    for f in fired:
        q.hold(f)
    assert [f.position for f in q.buffered] == [0, 2]
    with pytest.raises(ValueError, match="CHANGE"):
        q.hold(q.fire(1.5, 1, 2)[0])
    assert [f.position for f in q.take_buffer()] == [0, 2] and q.buffered == ()
    assert q.unfired(1, 2, 3.0) == [(3, "mission ended in stage 1, before stage 2")]


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_extension_points_see_every_step_and_every_plan(mode):
    """on_step runs once per recorded step, before it is written; plan_goal plans."""
    from test_runtime_updates import drive

    seen, plans = [], []

    class Watching(MissionRuntime):
        def on_step(self, now_s):
            seen.append((len(self.trace.steps), list(self.cells)))

        def plan_goal(self, goal, avoid, pinned):
            plans.append(str(goal))
            return super().plan_goal(goal, avoid, pinned)

    rt = Watching(crossing(replan_every_cells=1), mode=mode)
    rt.start(0.0)
    drive(rt)
    assert rt.success
    # one call per step, each before its record, with the cells the record holds
    assert [k for k, _ in seen] == list(range(len(rt.trace.steps)))
    assert [c for _, c in seen] == [s.cells for s in rt.trace.steps]
    assert plans == ["b & c"] * len(rt.trace.replans) and len(plans) > 1
    # the plain runtime makes the same run
    ref = MissionRuntime(crossing(replan_every_cells=1), mode=mode)
    ref.start(0.0)
    drive(ref)
    assert [s.cells for s in ref.trace.steps] == [s.cells for s in rt.trace.steps]


def test_the_sensing_runtime_overrides_only_public_extension_points():
    from rmpp.evaluation.loops import SensingRuntime

    own = {n for n, v in vars(SensingRuntime).items() if callable(v)} - {"__init__"}
    assert own == {"on_step", "plan_goal"}
