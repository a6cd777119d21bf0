"""The scenario model: built-ins as the paper states them, TOML round trip, loader errors."""

import math

import pytest

from disomp_mav.scenario import (
    BUILTIN_NAMES,
    ScenarioError,
    fields_table,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
)

TABLE1 = {  # id: (x km, y km, value, heading deg)
    1: (3, 3, 20, 0), 2: (3, 5, 50, 90), 3: (6, 5, 40, 45), 4: (6, 12, 20, -30), 5: (12, 5, 20, 60),
    6: (12, 12, 30, 45), 7: (18, 5, 30, 150), 8: (18, 12, 20, 180), 9: (19, 12, 20, 150),
}


def test_paper_matches_section_4_1_and_tables():
    sc = load_scenario("paper")
    assert (sc.area.nx, sc.area.ny, sc.area.cell_m) == (1000, 1000, 20.0)
    assert [(u.id, u.x_m, u.y_m) for u in sc.uav] == [(1, 8000.0, 12000.0), (2, 8000.0, 8000.0)]
    m = sc.uav_model
    assert m.step_m / sc.area.cell_m == 10 and m.max_turn_deg == 45 and m.detect_radius_m / sc.area.cell_m == 30
    assert sc.target_model.speed_mps * m.step_s / sc.area.cell_m == 1
    assert {t.id: (t.x_m / 1000, t.y_m / 1000, t.value, t.heading_deg) for t in sc.target} == TABLE1
    a = sc.aco
    assert (a.local_attenuation, a.global_update, a.alpha, a.beta, a.uncertainty_f, a.stall_steps) == (2, 10, 2, 5, 0.022, 50)


def test_cases():
    c1, c2, c3, c4 = (load_scenario(f"paper-case{i}") for i in (1, 2, 3, 4))
    assert [(u.id, u.x_m, u.y_m, u.join_step) for u in c1.uav][-1] == (3, 14000.0, 12000.0, 0)
    assert c2.uav[-1].join_step == 172
    assert sorted(t.id for t in c3.target if t.motion == "random") == [1, 4, 6, 8]
    assert [(t.x_m, t.y_m, t.radius_m) for t in c4.threat] == [(12000, 6000, 3600), (4000, 14000, 3000), (16000, 16000, 1000)]


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_toml_round_trip(name, tmp_path):
    sc = load_scenario(name)
    path = tmp_path / "s.toml"
    path.write_text(scenario_to_toml(sc))
    assert load_scenario(path) == sc
    assert scenario_from_dict(scenario_to_dict(sc)) == sc


def test_base_and_override(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('base = "paper-case4"\nname = "mine"\n[uav_model]\nmax_turn_deg = 30.0\n')
    sc = load_scenario(path)
    assert sc.name == "mine" and sc.uav_model.max_turn_deg == 30.0 and len(sc.threat) == 3
    assert sc.uav_model.speed_mps == 200.0  # untouched fields keep the base's value
    path.write_text('base = "paper-case4"\n[uav_model]\nmax_turn_deg = 30.0\n')
    assert load_scenario(path).name == "mine"    # no name: the file's, not its base's


def test_turn_radius_is_the_chord_circle():
    m = load_scenario("paper").uav_model
    # chords of length d on a circle of this radius turn by exactly phi_max
    assert math.degrees(2 * math.asin(m.step_m / (2 * m.turn_radius_m))) == pytest.approx(m.max_turn_deg)


BAD = [
    ("[area]\nwidth_m = 'wide'\n", "area.width_m: expected a number"),
    ("[area]\nwidth_m = -5.0\n", "area.width_m: must be > 0"),
    ("[uav_model]\nspeeed_mps = 3.0\n", "uav_model.speeed_mps: unknown field"),
    ("[comm]\nloss_prob = 1.5\n", "comm.loss_prob: must be <= 1"),
    ("[aco]\nstall_steps = 2.5\n", "aco.stall_steps: expected an integer"),
    ("[target_model]\nborder = 'wrap'\n", "target_model.border: must be one of"),
    ("[[uav]]\nid = 1\nx_m = 30000.0\ny_m = 1.0\n", "uav[0].x_m: 30000 is outside the area"),
    ("[[uav]]\nid = 1\n[[uav]]\nid = 1\n", "uav[1].id: duplicate id 1"),
    ("[[uav]]\nid = 1\n[[event]]\nstep = 0\nuav = 1\n", "event[0].step: 0 is not after UAV 1's join_step 0"),
    ("[[uav]]\nid = 1\n[[event]]\nstep = 5\nuav = 2\n", "event[0].uav: no [[uav]] has id 2"),
    ("[[uav]]\nid = 1\n[[event]]\nstep = 5\nuav = 1\nkind = 'boom'\n", "event[0].kind: must be one of 'lost'"),
    ("[[uav]]\nid = 1\nlost_step = 3\n", "uav[0].lost_step: unknown field"),
    ("steps = 0\n[[uav]]\nid = 1\n", "steps: must be >= 1"),
    ("name = 'x'\n", "uav: a scenario needs at least one"),
    ("[[uav]]\nid = 1\nx_m = 1000.0\ny_m = 1000.0\n[[threat]]\nid = 1\nx_m = 1000.0\ny_m = 1000.0\n", "uav[0].x_m: the start lies within"),
    ("[area\nwidth_m = 1\n", "not valid TOML"),
    ("uav = 3\n", "uav: expected an array of tables"),
    ("bogus = 1\n", "bogus: unknown field"),
]


@pytest.mark.parametrize("text,expected", BAD)
def test_bad_files_give_one_line_naming_file_and_field(tmp_path, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(str(path) + ": ")
    assert expected in msg


def test_missing_file_and_unknown_name(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match=r"unknown scenario \(built-in: paper"):
        load_scenario("papr")
    bad = tmp_path / "b.toml"
    bad.write_text('base = "nothing"\n')
    with pytest.raises(ScenarioError, match="base: unknown built-in 'nothing'"):
        load_scenario(bad)


def test_every_field_is_documented_in_docs(pytestconfig):
    docs = (pytestconfig.rootpath / "docs" / "scenario.md").read_text()
    assert fields_table() in docs, "docs/scenario.md is out of date: paste `disomp scenario --fields`"


@pytest.mark.parametrize("table, field", [("area", "width_m"), ("area", "cell_m"), ("uav_model", "detect_radius_m"),
                                          ("aco", "local_radius_m"), ("uav_model", "speed_mps"), ("target_model", "speed_mps")])
def test_an_infinite_field_is_refused_in_one_line(tmp_path, table, field):
    p = tmp_path / "inf.toml"
    p.write_text(f'base = "paper"\n[{table}]\n{field} = inf\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(p))
    msg = str(exc.value)
    assert msg == f"{p}: {table}.{field}: must be finite, got inf"


def test_a_grid_over_the_memory_budget_is_refused_before_it_is_built(tmp_path):
    p = tmp_path / "big.toml"
    p.write_text('base = "paper"\n[area]\nwidth_m = 1e6\nheight_m = 1e6\ncell_m = 5.0\n')
    with pytest.raises(ScenarioError) as exc:
        load_scenario(str(p))
    msg = str(exc.value)
    assert msg.startswith(f"{p}: area.cell_m: a 200,000 x 200,000 grid for 2 UAVs would need") and "over the budget of 2 GiB" in msg
    # the paper's grid is far within it, and an infinite comm range is still "no limit"
    assert load_scenario("paper").comm.range_m == math.inf


def test_steps_beyond_the_limit_are_refused(tmp_path):
    p = tmp_path / "steps.toml"
    p.write_text('base = "paper"\nsteps = 1e12\n')
    with pytest.raises(ScenarioError, match=r"steps: must be <= 1e\+06, got 1e\+12"):
        load_scenario(str(p))
