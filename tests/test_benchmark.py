"""The honest benchmark: the generated scenario family, Welch's test, and `disomp benchmark`."""

import json
import math
import warnings

import numpy as np
import pytest
from scipy import stats

from disomp_mav.benchmark import FAMILY, benchmark_table, run_benchmark, welch
from disomp_mav.grid import CoverageMap, Grid
from disomp_mav.kinematic import simulate
from disomp_mav.scenario import ScenarioError, load_scenario, scenario_to_dict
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


def test_benchmark_runs_every_case_and_pools_the_family():
    r = run_benchmark(["paper", "random-3", "random-4"], ["scan", "random"], [7, 8], steps=40, workers=1)
    assert len(r["runs"]) == 3 * 2 * 2
    direct = simulate(load_scenario("random-4"), "scan", 40, 8).summary["targets_destroyed"]
    (run,) = [x for x in r["runs"] if (x["scenario"], x["planner"], x["seed"]) == ("random-4", "scan", 8)]
    assert run["targets_destroyed"] == direct
    pooled = r["scenarios"][FAMILY]["planners"]["scan"]["targets_destroyed"]
    fam = [x["targets_destroyed"] for x in r["runs"] if x["planner"] == "scan" and x["scenario"] != "paper"]
    assert pooled["n"] == 4 and pooled["mean"] == pytest.approx(np.mean(fam))
    pair = r["scenarios"]["paper"]["pairs"]["scan - random"]
    assert pair == welch([x["targets_destroyed"] for x in r["runs"] if x["scenario"] == "paper" and x["planner"] == "scan"],
                         [x["targets_destroyed"] for x in r["runs"] if x["scenario"] == "paper" and x["planner"] == "random"])
    table = benchmark_table(r).splitlines()
    assert table[0].startswith("| scenario | scan | random | scan - random (p) |")
    assert len(table) == 2 + 4 and table[-1].startswith(f"| {FAMILY} (pooled)")


def test_benchmark_command_writes_json_and_table(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["benchmark", "--scenarios", "paper-case4", "--planners", "disomp+,random", "--seeds", "3-4",
                 "--steps", "30", "--workers", "1", "--out", str(out)]) == 0
    data = json.loads((out / "benchmark.json").read_text())
    assert data["seeds"] == [3, 4] and data["planners"] == ["disomp+", "random"]
    table = (out / "benchmark.md").read_text()
    assert table in capsys.readouterr().out
    assert table.splitlines()[0].endswith("| disomp+ - random (p) |")


@pytest.mark.parametrize("args, message", [
    (["--seeds", "5-2"], "--seeds: 5-2 is empty"),
    (["--seeds", "a-b"], "--seeds: expected"),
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
