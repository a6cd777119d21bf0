"""The honest benchmark: the generated scenario family, Welch's test, and `disomp benchmark`."""

import json
import math
import warnings

import numpy as np
import pytest
from scipy import stats

from disomp_mav.benchmark import FAMILY, benchmark_table, paired, run_benchmark, welch
from disomp_mav.grid import CoverageMap, Grid
from disomp_mav.kinematic import simulate
from disomp_mav.scenario import ScenarioError, load_scenario, scenario_from_dict, scenario_to_dict
from disomp_mav.world.metrics import StepRow, broken_invariants, probe_detection, swept_area_bound
from sim_bridge.cli import main


@pytest.mark.parametrize("n", range(12))
def test_generated_scenarios_are_valid_and_reproducible(n):
    sc = load_scenario(f"random-{n}")
    assert sc.name == f"random-{n}"
    assert 2 <= len(sc.uav) <= 8 and 6 <= len(sc.target) <= 12 and len(sc.threat) <= 3
    lam = sc.uav_model.threat_margin_ratio
    for u in sc.uav:
        assert 0 < u.x_m < sc.area.width_m and 0 < u.y_m < sc.area.height_m
        for t in sc.threat:
            assert math.hypot(u.x_m - t.x_m, u.y_m - t.y_m) > lam * t.radius_m, f"UAV {u.id} starts in threat {t.id}"
    for t in sc.target:
        assert 0 <= t.x_m <= sc.area.width_m and 0 <= t.y_m <= sc.area.height_m and 10 <= t.value <= 50
    assert scenario_to_dict(load_scenario(f"random-{n}")) == scenario_to_dict(sc)


def test_generated_scenarios_differ_and_can_be_a_base(tmp_path):
    casts = {json.dumps(scenario_to_dict(load_scenario(f"random-{n}"))["target"]) for n in range(10)}
    assert len(casts) == 10
    assert len({len(load_scenario(f"random-{n}").uav) for n in range(10)}) >= 4  # team sizes vary
    f = tmp_path / "more.toml"
    f.write_text('base = "random-3"\nsteps = 77\n')
    sc = load_scenario(f)
    assert sc.steps == 77 and sc.target == load_scenario("random-3").target
    for bad in ("random-", "random-x", "random--1"):
        with pytest.raises(ScenarioError, match="unknown scenario"):
            load_scenario(bad)


def test_welch_matches_scipy_and_its_interval_is_where_p_is_five_percent():
    rng = np.random.default_rng(5)
    a, b = rng.normal(5.0, 1.0, 40), rng.normal(4.2, 2.0, 33)
    w = welch(a, b)
    assert w["diff"] == pytest.approx(a.mean() - b.mean())
    assert w["p"] == pytest.approx(stats.ttest_ind(a, b, equal_var=False).pvalue)
    lo, hi = w["ci95"]
    assert lo < w["diff"] < hi
    # shifting a by either end of the interval puts the difference exactly at p = 0.05
    assert welch(a - lo, b)["p"] == pytest.approx(0.05, abs=1e-9)
    assert welch(a - hi, b)["p"] == pytest.approx(0.05, abs=1e-9)
    assert welch([3, 3, 3], [3, 3, 3])["p"] == 1.0


def test_welch_against_a_constant_sample_is_the_one_sample_test_and_does_not_warn():
    varying = np.random.default_rng(6).integers(2, 8, 40).astype(float)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning fails the test
        w = welch(varying, [5.0] * 40)
    assert w["p"] == pytest.approx(stats.ttest_1samp(varying, 5.0).pvalue)


def test_paired_test_matches_scipy_and_its_interval_is_where_p_is_five_percent():
    rng = np.random.default_rng(9)
    base = rng.normal(6.0, 2.0, 50)  # missions differ far more than the planners do
    a, b = base + rng.normal(0.3, 0.5, 50), base
    w = paired(a, b)
    assert w["diff"] == pytest.approx((a - b).mean())
    assert w["p"] == pytest.approx(stats.ttest_rel(a, b).pvalue)
    assert w["p"] < 0.01 < welch(a, b)["p"]  # pairing removes the missions' spread
    lo, hi = w["ci95"]
    assert paired(a - lo, b)["p"] == pytest.approx(0.05, abs=1e-9)
    assert paired(a - hi, b)["p"] == pytest.approx(0.05, abs=1e-9)
    assert paired([3, 4, 5], [2, 3, 4]) == {"diff": 1.0, "ci95": [1.0, 1.0], "p": 0.0}
    assert paired([3, 4], [3, 4])["p"] == 1.0
    with pytest.raises(ValueError, match="must match"):
        paired([1, 2, 3], [1, 2])


def test_benchmark_runs_every_case_and_pairs_the_family_by_mission():
    r = run_benchmark(["paper", "random-3"], ["scan", "random"], [7, 8], steps=40, workers=1, family=[4, 5, 6])
    assert len(r["runs"]) == 2 * 2 * 2 + 3 * 2
    assert r["family"] == [4, 5, 6] and r["seeds"] == [7, 8]
    res = simulate(load_scenario("random-5"), "scan", 40, 5)
    (run,) = [x for x in r["runs"] if (x["scenario"], x["planner"], x["seed"]) == ("random-5", "scan", 5)]
    assert run["targets_destroyed"] == res.summary["targets_destroyed"]
    assert run["probe_detection"] == pytest.approx(probe_detection(res.scenario, res.trajectory, 40), abs=1e-6)
    fam = {p: [x["targets_destroyed"] for x in r["runs"] if x["planner"] == p and x["scenario"] in ("random-4", "random-5", "random-6")]
           for p in ("scan", "random")}
    pooled = r["scenarios"][FAMILY]
    assert pooled["test"] == "paired" and pooled["planners"]["scan"]["targets_destroyed"]["n"] == 3
    assert pooled["planners"]["scan"]["targets_destroyed"]["mean"] == pytest.approx(np.mean(fam["scan"]))
    assert pooled["pairs"]["scan - random"] == paired(fam["scan"], fam["random"])
    # a generated scenario named in the scenarios is a row of its own, over the seeds
    assert r["scenarios"]["random-3"]["test"] == "welch"
    assert r["scenarios"]["random-3"]["planners"]["scan"]["targets_destroyed"]["n"] == 2
    pair = r["scenarios"]["paper"]["pairs"]["scan - random"]
    assert pair == welch([x["targets_destroyed"] for x in r["runs"] if x["scenario"] == "paper" and x["planner"] == "scan"],
                         [x["targets_destroyed"] for x in r["runs"] if x["scenario"] == "paper" and x["planner"] == "random"])
    table = benchmark_table(r).splitlines()
    assert table[0].startswith("| scenario | scan | random | scan - random (p) |")
    assert table[4].startswith("| random-4..6 (3 missions, paired) |")
    probe_rows = table[table.index("| scenario | scan | random | bound |") + 2:][:3]
    assert [row.split(" | ")[0] for row in probe_rows] == ["| `paper`", "| `random-3`", "| random-4..6 (3 missions, paired)"]
    assert all(x["broken"] == [] for x in r["runs"]) and table[-1] == "Runs that broke a safety invariant: 0 of 14."
    hit = r["runs"][3]
    hit["broken"] = ["separation 7.7 m"]
    assert benchmark_table(r).splitlines()[-2:] == ["Runs that broke a safety invariant: 1 of 14:",
                                                    f"- `{hit['scenario']}` {hit['planner']} seed {hit['seed']}: separation 7.7 m"]


def test_broken_invariants_names_each_one_a_summary_shows():
    sc = load_scenario("paper")
    clean = {"min_separation_m": 150.0, "min_threat_clearance_m": None, "min_border_clearance_m": 3.0,
             "max_turn_deg": 45.0, "turns_clamped": 0}
    assert broken_invariants(sc, clean) == []
    assert broken_invariants(sc, {**clean, "min_separation_m": None}) == []  # one UAV: no pair
    worst = {"min_separation_m": 99.5, "min_threat_clearance_m": -2.25, "min_border_clearance_m": -0.1,
             "max_turn_deg": 46.0, "turns_clamped": 0}
    assert broken_invariants(sc, worst) == ["separation 99.5 m", "inside a threat by 2.2 m", "outside the area", "turn 46.00 deg"]
    assert broken_invariants(sc, {**clean, "turns_clamped": 2}) == ["turn 45.00 deg"]


def _still_uav(width_m: float, speed_mps: float, steps: int) -> tuple:
    sc = scenario_from_dict({"area": {"width_m": width_m, "height_m": width_m, "cell_m": 20.0},
                             "target_model": {"speed_mps": speed_mps},
                             "uav": [{"id": 1, "x_m": width_m / 2, "y_m": width_m / 2}]})
    rows = [StepRow(k, float(k), 1, width_m / 2, width_m / 2, 0.0) for k in range(steps + 1)]
    return sc, rows


def test_probe_detection_of_still_targets_is_the_area_share_under_the_footprints():
    sc, rows = _still_uav(4000.0, 0.0, 20)
    share = math.pi * sc.uav_model.detect_radius_m ** 2 / 4000.0 ** 2  # 7.1%
    assert probe_detection(sc, rows, 20, probes=20000) == pytest.approx(share, abs=0.008)
    assert probe_detection(sc, rows, 0, probes=20000) == 0.0


def test_swept_area_bound_counts_each_uav_from_its_join_to_its_loss():
    sc = load_scenario("paper")
    one = math.pi * 600.0 ** 2 + 2 * 600.0 * 200.0 * 500 * 1.0025  # m^2; targets at a tenth of the UAVs' speed
    assert swept_area_bound(sc, 500) == pytest.approx(2 * one / 20000.0 ** 2, rel=1e-4)  # 60.7%
    joins = load_scenario("paper-case2")  # UAV 3 joins at step 172
    late = math.pi * 600.0 ** 2 + 2 * 600.0 * 200.0 * (500 - 172) * 1.0025
    assert swept_area_bound(joins, 500) == pytest.approx((2 * one + late) / 20000.0 ** 2, rel=1e-4)
    assert swept_area_bound(joins, 100) == pytest.approx(swept_area_bound(sc, 100))  # not joined yet
    assert swept_area_bound(sc, 100000) == 1.0
    sc_still, rows = _still_uav(4000.0, 0.0, 50)
    assert probe_detection(sc_still, rows, 50, probes=5000) <= swept_area_bound(sc_still, 50) + 0.01


def test_probe_detection_counts_moving_probes_that_pass_the_footprint_and_is_a_fixed_draw():
    sc, rows = _still_uav(4000.0, 20.0, 400)
    early, late = probe_detection(sc, rows, 1, probes=5000), probe_detection(sc, rows, 400, probes=5000)
    assert early == pytest.approx(math.pi * 600.0 ** 2 / 4000.0 ** 2, abs=0.015)
    assert late > 3 * early  # targets crossing the area meet the footprint
    assert probe_detection(sc, rows, 400, probes=5000) == late  # the same probes every time
    assert probe_detection(sc, rows, 400, probes=5000, seed=1) != late


def test_benchmark_command_writes_json_and_table(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["benchmark", "--scenarios", "paper-case4", "--planners", "disomp+,random", "--seeds", "3-4",
                 "--family", "5,9", "--steps", "30", "--workers", "1", "--out", str(out)]) == 0
    data = json.loads((out / "benchmark.json").read_text())
    assert data["seeds"] == [3, 4] and data["family"] == [5, 9] and data["planners"] == ["disomp+", "random"]
    assert sorted({(r["scenario"], r["seed"]) for r in data["runs"]}) == [("paper-case4", 3), ("paper-case4", 4),
                                                                         ("random-5", 5), ("random-9", 9)]
    table = (out / "benchmark.md").read_text()
    assert table in capsys.readouterr().out
    assert table.splitlines()[0].endswith("| disomp+ - random (p) |")


@pytest.mark.parametrize("args, message", [
    (["--seeds", "5-2"], "--seeds: 5-2 is empty"),
    (["--seeds", "a-b"], "--seeds: expected"),
    (["--family", "9-3"], "--family: 9-3 is empty"),
    (["--family", "all"], "--family: expected"),
    (["--seeds", "0-99999999999"], "at most 100,000 numbers"),
    (["--scenarios", "", "--family", "none"], "nothing to run"),
    (["--planners", "disomp,ants"], "unknown planner 'ants'"),
    (["--scenarios", "nowhere"], "nowhere: unknown scenario"),
    (["--planners", "scan,random", "--against", "disomp"], "--against: 'disomp' is not one of --planners"),
])
def test_benchmark_bad_arguments_are_one_line(tmp_path, capsys, args, message):
    assert main(["benchmark", "--out", str(tmp_path / "b"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not (tmp_path / "b").exists()


def test_eta_is_a_share_of_the_whole_footprint():
    """A footprint centred on the area's corner is a quarter inside: it is worth a quarter."""
    g = Grid(100, 100, 20.0)
    cov = CoverageMap(g, 600.0)
    corner, middle = cov.unsearched_share([(0, 0), (50, 50)])
    assert middle == 1.0
    assert corner == pytest.approx(0.25, abs=0.03)
    cov.mark(*g.centre_of(50, 50))
    assert cov.unsearched_share([(50, 50)])[0] == 0.0
