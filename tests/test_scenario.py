"""Scenario loading: TOML/JSON/dict/MovingAI/embedded, round trip, and every validation error."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rmpp.errors import ScenarioError
from rmpp.movingai import parse_map
from rmpp.scenario import (
    ExecutionParams,
    PlannerParams,
    load_scenario,
    register_embedded,
    scenario_from_dict,
    scenario_to_dict,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(Path(__file__).parent))
from benchmark_maps import map_path  # noqa: E402


def base() -> dict:
    return {
        "name": "t",
        "robots": [[0, 0], [2, 1]],
        "grid": {"width": 3, "height": 2, "obstacles": [[0, 0.5, 0], [0, 0, 0]]},
        "zones": {"names": ["green", "blue"], "rows": [[2, 0, "b", 0.9], [0, 1, "blue", 0.7]]},
        "mission": {"kind": "boolean", "formula": "green & !c"},
    }


def test_fixture_loads_with_flip_and_names():
    s = load_scenario(DATA / "thesis_5_1.toml")
    env = s.environment
    assert (env.width, env.height) == (7, 5)
    # dense rows are top row first: row 1 of the file is y = 3
    assert env.obstacle_prob[3, 2] == 1.0 and env.obstacle_prob[2, 4] == 0.3
    assert env.obstacle_prob[0].sum() == 0.0
    assert env.zone_prob[0, 5, 0] == 0.9 and env.zone_prob[1, 6, 0] == 0.4  # "green" = b
    assert env.zone_names == ("green", "blue")
    assert s.robots == [(0, 0), (0, 4)]
    assert s.execution.replan_every_cells == 3 and s.seed == 1
    e0, e1 = s.events
    assert (e0.kind, e0.time_s, e0.update.obstacle_rows) == ("instant", 4.0, ((4, 2, 1.0),))
    assert (e1.kind, e1.stage, e1.cells, e1.index) == ("change", 1, 2, 1)
    assert e1.update.zone_rows == ((3, 4, 1, 0.5),)


def test_defaults_documented_values():
    s = scenario_from_dict({"robots": [[0, 0]], "grid": {"width": 2, "height": 1}})
    assert s.planner == PlannerParams() and s.execution == ExecutionParams()
    assert s.mission.formula == "true" and s.environment.n_zones == 0
    assert math.isclose(s.planner.weight_floor, math.log(1e-9))


def _same(a, b):
    ea, eb = a.environment, b.environment
    assert np.array_equal(ea.zone_prob, eb.zone_prob)
    assert np.array_equal(ea.obstacle_prob, eb.obstacle_prob)
    assert ea.zone_names == eb.zone_names
    assert (a.robots, a.mission, a.planner, a.execution, a.seed, a.name) == (
        b.robots,
        b.mission,
        b.planner,
        b.execution,
        b.seed,
        b.name,
    )
    assert len(a.events) == len(b.events)
    for x, y in zip(a.events, b.events):
        assert (x.kind, x.time_s, x.stage, x.cells, x.label) == (
            y.kind,
            y.time_s,
            y.stage,
            y.cells,
            y.label,
        )
        assert x.update.zone_rows == y.update.zone_rows
        assert x.update.obstacle_rows == y.update.obstacle_rows
        for f in ("zone_dense", "obstacle_dense"):
            u, v = getattr(x.update, f), getattr(y.update, f)
            assert (u is None) == (v is None)
            if u is not None:
                assert np.array_equal(u, v)


def test_round_trip_through_json(tmp_path):
    s = load_scenario(DATA / "thesis_5_1.toml")
    d = scenario_to_dict(s)
    text = json.dumps(d)
    p = tmp_path / "s.json"
    p.write_text(text)
    _same(s, load_scenario(p))
    _same(s, scenario_from_dict(json.loads(text)))


def test_dense_events_round_trip():
    d = base()
    d["events"] = [
        {
            "kind": "change",
            "time_s": 1.5,
            "label": "all",
            "zone_dense": {"c": [[1, 0, 0], [0, 0, 0.25]]},
            "obstacles": [[0, 0, 1], [0, 0, 0]],
        }
    ]
    s = scenario_from_dict(d)
    u = s.events[0].update
    assert u.zone_dense[1, 0, :].tolist() == [0.0, 1.0]  # first entry = top-left = (0, 1)
    assert u.zone_dense[0, 2, 1] == 0.25 and u.obstacle_dense[1, 2] == 1.0
    _same(s, scenario_from_dict(json.loads(json.dumps(scenario_to_dict(s)))))
    env2 = s.environment.apply(u)
    assert env2.zone_prob[:, :, 0].sum() == 0.0  # dense replaces every zone


def test_an_event_without_a_trigger_is_named_when_written_out():
    d = base()
    d["events"] = [{"kind": "change", "time_s": 1.0, "obstacles": [[0, 0, 1], [0, 0, 0]]}]
    s = scenario_from_dict(d)
    # built in code rather than loaded: neither a time nor a stage and cell count
    s.events = [dataclasses.replace(s.events[0], time_s=None)]
    with pytest.raises(ValueError, match=r"events\[0\] has neither time_s nor"):
        scenario_to_dict(s)


def test_toml_and_json_same_schema(tmp_path):
    """The same tree written as TOML and as JSON loads as the same scenario."""
    toml = (DATA / "thesis_5_1.toml").read_text()
    s1 = load_scenario(DATA / "thesis_5_1.toml")
    p = tmp_path / "copy.toml"
    p.write_text(toml)
    _same(s1, load_scenario("copy.toml", relative_to=tmp_path))
    tree = tomllib.loads(toml)
    q = tmp_path / "copy.json"
    q.write_text(json.dumps(tree))
    s2 = load_scenario(q)
    _same(s1, s2)
    assert s2.source == str(q) and s2.robots == [tuple(c) for c in tree["robots"]]
    # and a JSON file with a field wrong the TOML way is refused the same way
    tree["planner"] = {"tau": 2.0}
    q.write_text(json.dumps(tree))
    with pytest.raises(ScenarioError) as e:
        load_scenario(q)
    assert e.value.field == "planner.tau" and e.value.source == str(q)


def test_movingai_map(tmp_path):
    text = "type octile\nheight 2\nwidth 3\nmap\n.@.\n..T\n"
    blocked = parse_map(text)
    assert blocked.tolist() == [[False, False, True], [False, True, False]]  # y = 0 is bottom
    (tmp_path / "m.map").write_text(text)
    s = scenario_from_dict(
        {"robots": [[0, 0]], "grid": {"map": "m.map", "obstacle_rows": [[0, 1, 0.2]]}},
        base_dir=tmp_path,
    )
    assert s.environment.obstacle_prob.tolist() == [[0, 0, 1], [0.2, 1, 0]]


def test_benchmark_map_loads():
    blocked = parse_map(map_path("room-32-32-4").read_text())
    assert blocked.shape == (32, 32) and int((~blocked).sum()) == 682


def test_embedded_registry_wins_over_files():
    d = base()
    d["name"] = "embedded-one"
    register_embedded("no_such_dir/bundle_scn.toml", d)
    s = load_scenario("/does/not/exist/bundle_scn.toml")
    assert s.name == "embedded-one" and s.source == "bundle_scn.toml"


def test_zone_count_inferred_and_sparse_cells():
    s = scenario_from_dict(
        {
            "robots": [[0, 0]],
            "grid": {"width": 2, "height": 2},
            "zones": {"cells": {"d": [[1, 1, 0.5]]}},
            "mission": {"formula": "c | d"},
        }
    )
    assert s.environment.n_zones == 3 and s.environment.zone_prob[1, 1, 2] == 0.5


def test_ltl_formula_letters_checked():
    d = base()
    d["mission"] = {"kind": "ltl", "formula": "F(green & X c) & G !b U c"}
    assert scenario_from_dict(d).mission.kind == "ltl"


@pytest.mark.parametrize("formula", ["GF b", "GFb", "Fb & Gc", "F green & G(blue -> X b)"])
def test_ltl_formulas_the_parser_accepts_load(formula):
    from rmpp.ltl import parse_ltl

    d = base()
    d["mission"] = {"kind": "ltl", "formula": formula}
    assert scenario_from_dict(d).mission.formula == formula
    parse_ltl(formula, {"green": "b", "blue": "c"})  # the planner reads it the same way


@pytest.mark.parametrize(
    "formula, words",
    [
        ("b W c", "weak until 'W' is not supported"),  # W / M: named as unsupported operators
        ("b M c", "strong release 'M' is not supported"),
        ("F(b U", "ends where an operand was expected"),
        ("F a", "reserved for obstacles"),
        ("G(b -> F e)", "zone 'e' is not defined"),
    ],
)
def test_ltl_formulas_the_parser_rejects_name_file_and_field(formula, words):
    d = base()
    d["mission"] = {"kind": "ltl", "formula": formula}
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict(d, source="bad.toml")
    err = ei.value
    assert err.source == "bad.toml" and err.field == "mission.formula"
    assert words in str(err) and str(err).startswith("bad.toml")


def test_planner_b_loads_as_an_integer():
    d = base()
    assert scenario_from_dict(d).planner.b is None  # default: b is minimised
    d["planner"] = {"b": 2}
    b = scenario_from_dict(d).planner.b
    assert b == 2 and isinstance(b, int)


def test_a_start_cell_with_an_obstacle_probability_is_refused():
    """A robot stands on its start cell, so the cell is known free (docs/scenario_format.md,
    "Start cells"): the planner's prediction and the evaluation's worlds both take it so."""
    d = base()
    d["robots"] = [[1, 1]]  # obstacle probability 0.5 there
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(d, source="s.toml")
    assert (e.value.field, e.value.value) == ("robots[0]", [1, 1])
    assert "known free" in str(e.value) and "obstacle probability is 0.5" in str(e.value)
    assert str(e.value).startswith("s.toml, field 'robots[0]', value [1, 1]: ")


def _mut(path, value):
    d = base()
    node = d
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
    last = keys[-1]
    if isinstance(node, list):
        node[int(last)] = value
    elif value is _DEL:
        del node[last]
    else:
        node[last] = value
    return d


_DEL = object()

BAD = [
    ("nmae", "x", "nmae", "did you mean 'name'"),
    ("grid.widht", 3, "grid.widht", "did you mean 'width'"),
    ("planner.tua", 0.5, "planner.tua", "did you mean 'tau'"),
    ("zones.rows", [[2, 0, "b", 1.2]], "zones.rows[0]", "outside [0, 1]"),
    ("zones.rows", [[3, 0, "b", 0.2]], "zones.rows[0]", "outside the 3 x 2 grid"),
    ("zones.rows", [[0, 0, "e", 0.2]], "zones.rows[0]", "zone does not exist"),
    ("zones.rows", [[0, 0, "a", 0.2]], "zones.rows[0]", "reserved for obstacles"),
    ("zones.rows", [[0, 0, 0.2]], "zones.rows[0]", "[x, y, zone, p]"),
    ("zones.names", ["green", "green"], "zones.names", "distinct"),
    ("grid.obstacles", [[0, 0, 0]], "grid.obstacles", "needs 2 rows"),
    ("grid.obstacles", [[0, 0], [0, 0]], "grid.obstacles[0]", "needs 3 entries"),
    ("grid.obstacles", [[0, -0.1, 0], [0, 0, 0]], "grid.obstacles[0][1]", "outside [0, 1]"),
    ("grid.obstacle_rows", [[0, 5, 0.5]], "grid.obstacle_rows[0]", "outside the 3 x 2 grid"),
    ("grid.width", "3", "grid.width", "integer"),
    ("robots", [[0, 0], [0, 0]], "robots[1]", "same cell"),
    ("robots", [[0, 0], [5, 0]], "robots[1]", "outside"),
    ("robots", [], "robots", "non-empty"),
    ("robots", _DEL, "robots", "missing"),
    ("grid.obstacle_rows", [[0, 0, 1.0]], "robots[0]", "certain obstacle"),
    ("mission.formula", "b & d", "mission.formula", "not defined"),
    ("mission.formula", "b & a", "mission.formula", "reserved for obstacles"),
    ("mission.formula", "b & (c", "mission.formula", "expected ')'"),
    ("mission.kind", "ctl", "mission.kind", "'boolean' or 'ltl'"),
    ("planner.tau", 1.0, "planner.tau", "(0, 1)"),
    ("planner.tau_obs", 1.5, "planner.tau_obs", "[0, 1]"),
    ("planner.weight_floor", 1.0, "planner.weight_floor", "negative"),
    ("planner.backend", "gurobi", "planner.backend", "'auto', 'highs' or 'scipy'"),
    ("planner.congestion", "x", "planner.congestion", "lexicographic"),
    ("planner.lambda_p", -1.0, "planner.lambda_p", ">= 0"),
    ("planner.b", 0, "planner.b", "whole number >= 1"),
    ("planner.b", 1.5, "planner.b", "whole number >= 1"),
    ("planner.b", "two", "planner.b", "number"),
    ("execution.supervisor", "maybe", "execution.supervisor", "'sync' or 'async'"),
    ("execution.api", "v3", "execution.api", "'v1' or 'v2'"),
    ("execution.secure_area", 0.6, "execution.secure_area", "[0, 0.5)"),
    ("execution.points_per_cell", 0, "execution.points_per_cell", ">= 1"),
    ("execution.tolerance_m", 0.0, "execution.tolerance_m", "> 0"),
    ("execution.replan_period_s", -1.0, "execution.replan_period_s", "> 0"),
    ("execution.replan_every_cells", 1.5, "execution.replan_every_cells", "integer"),
    ("execution.seconds_per_cell", "fast", "execution.seconds_per_cell", "number"),
    ("execution.velocity_limit_mps", 0.3, "execution.velocity_limit_mps", "(0, 0.2]"),
    ("execution.position_gain", 0.0, "execution.position_gain", "> 0"),
]


@pytest.mark.parametrize("path, value, field, words", BAD, ids=[b[0] + ":" + b[3] for b in BAD])
def test_validation_errors(path, value, field, words):
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict(_mut(path, value), source="bad.toml")
    err = ei.value
    assert err.source == "bad.toml" and err.field == field
    assert words in str(err)
    assert str(err).startswith("bad.toml")


EVENT_BAD = [
    ({"kind": "later", "time_s": 1}, "events[0].kind", "'instant'"),
    ({"kind": "change"}, "events[0]", "exactly one trigger"),
    ({"kind": "change", "time_s": 1, "stage": 1, "cells": 0}, "events[0]", "exactly one"),
    ({"kind": "change", "stage": 1}, "events[0]", "both stage and cells"),
    (
        {"kind": "change", "stage": 0, "cells": 1, "replace_zones": True},
        "events[0].stage",
        "from 1",
    ),
    ({"kind": "change", "time_s": -2, "replace_zones": True}, "events[0].time_s", ">= 0"),
    ({"kind": "change", "time_s": 1}, "events[0]", "must change something"),
    (
        {"kind": "change", "time_s": 1, "zone_rows": [[0, 0, "z", 0.1]]},
        "events[0].zone_rows[0]",
        "zone does not exist",
    ),
    (
        {"kind": "change", "time_s": 1, "obstacle_rows": [[0, 0, 2]]},
        "events[0].obstacle_rows[0]",
        "outside [0, 1]",
    ),
    (
        {"kind": "change", "time_s": 1, "zone_dense": {"b": [[0, 0, 0]]}},
        "events[0].zone_dense.b",
        "needs 2 rows",
    ),
    ({"kind": "change", "time_s": 1, "zonerows": []}, "events[0].zonerows", "did you mean"),
]


@pytest.mark.parametrize("event, field, words", EVENT_BAD)
def test_event_validation_errors(event, field, words):
    d = base()
    d["events"] = [copy.deepcopy(event)]
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict(d, source="ev.json")
    assert ei.value.field == field and words in str(ei.value)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_utf8_byte_order_mark_is_accepted(tmp_path, suffix):
    d = base()
    text = json.dumps(d) if suffix == ".json" else _toml(d)
    p = tmp_path / ("bom" + suffix)
    p.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    s = load_scenario(p)
    assert s.name == "t" and s.robots == [(0, 0), (2, 1)]


def _toml(d: dict) -> str:
    """The base scenario as TOML (enough of the format for it)."""
    lines = [f"name = {json.dumps(d['name'])}", f"robots = {json.dumps(d['robots'])}"]
    for table in ("grid", "zones", "mission"):
        lines.append(f"[{table}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in d[table].items()]
    return "\n".join(lines) + "\n"


def test_negative_seed_is_rejected_with_its_field():
    d = base()
    d["seed"] = -5
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict(d, source="bad.toml")
    assert ei.value.field == "seed" and ">= 0" in str(ei.value)
    d["seed"] = 0
    assert scenario_from_dict(d).seed == 0


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.toml")
    p = tmp_path / "bad.toml"
    p.write_text("robots = [[0, 0]\n")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(p)
    q = tmp_path / "bad.json"
    q.write_text("{")
    with pytest.raises(ScenarioError, match="invalid JSON"):
        load_scenario(q)
    m = tmp_path / "m.map"
    m.write_text("type octile\nheight 2\nwidth 2\nmap\n..\n.\n")
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict({"robots": [[0, 0]], "grid": {"map": "m.map"}}, base_dir=tmp_path)
    assert ei.value.field == "grid.map" and "row 2" in str(ei.value)


def test_tracking_fields_reach_the_tracker_and_round_trip():
    from rmpp.robotarium_setup import tracking_params
    from rmpp.scenario import scenario_to_dict

    d = _mut("execution.velocity_limit_mps", 0.1)
    d["execution"]["position_gain"] = 2.0
    s = scenario_from_dict(d)
    assert (s.execution.velocity_limit_mps, s.execution.position_gain) == (0.1, 2.0)
    params = tracking_params(s)
    assert (params.velocity_limit, params.gain) == (0.1, 2.0)
    again = scenario_from_dict(scenario_to_dict(s))
    assert again.execution == s.execution
    # unset fields keep the tracker's own defaults
    from rmpp.tracking import TrackingParams

    plain = tracking_params(scenario_from_dict(base()))
    defaults = TrackingParams(tolerance=plain.tolerance)
    assert (plain.velocity_limit, plain.gain) == (defaults.velocity_limit, defaults.gain)


@pytest.mark.parametrize(
    "zones,field,value",
    [
        ({"rows": [[0, 0, "b", 0.9], [2, 1, "b", 0.8]]}, "zones.rows[1]", [2, 1, "b", 0.8]),
        ({"cells": {"b": [[0, 0, 0.9], [2, 1, 0.7]]}}, "zones.cells.b[1]", [2, 1, 0.7]),
        ({"dense": {"b": [[0, 0, 0.6], [0, 0, 0]]}}, "zones.dense.b", [2, 1]),
    ],
)
def test_a_zone_cell_on_a_certain_obstacle_is_refused_at_load(zones, field, value):
    d = {
        "name": "z",
        "robots": [[0, 1]],
        "grid": {"width": 3, "height": 2, "obstacle_rows": [[2, 1, 1.0]]},
        "zones": zones,
        "mission": {"formula": "b"},
    }
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(d, source="z.toml")
    assert (e.value.source, e.value.field, e.value.value) == ("z.toml", field, value)
    assert "on cell (2, 1), which is a certain obstacle" in str(e.value)
    d["grid"]["obstacle_rows"] = [[2, 1, 0.6]]  # an uncertain obstacle under a zone is fine
    assert scenario_from_dict(d).environment.zone_prob[1, 2, 0] > 0


def test_a_scenario_file_without_a_mission_table_is_refused(tmp_path):
    """Without it the goal would be 'true', planned as nothing to do and reported as a
    success; a file must say what its mission is (formula = "true" included)."""
    p = tmp_path / "nomission.toml"
    p.write_text("robots = [[0, 0]]\n[grid]\nwidth = 2\nheight = 1\n")
    with pytest.raises(ScenarioError) as e:
        load_scenario(p)
    assert (e.value.source, e.value.field) == (str(p), "mission")
    assert "missing [mission] table" in str(e.value)
    p.write_text('robots = [[0, 0]]\n[grid]\nwidth = 2\nheight = 1\n[mission]\nformula = "true"\n')
    assert load_scenario(p).mission.formula == "true"
