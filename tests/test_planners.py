"""Planners as plug-ins: docs/planners.md's planner, installed from a temporary package (a
dist-info with its ``disomp.planners`` entry point, as an installer leaves it), flies in
``run``, ``sitl``, ``benchmark`` and ``campaign`` by its entry-point name and as module:Class
(and in ``fly``: tests/test_sitl_realtime.py);
a planner that cannot be flown is refused in one line."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import with_site

ROOT = Path(__file__).resolve().parent.parent
STEPS = 60


@pytest.fixture(scope="module")
def site(planner_site) -> Path:
    return planner_site


def _disomp(site: Path, *argv: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sim_bridge.cli", *argv], cwd=cwd, env=with_site(site), capture_output=True,
                          text=True, timeout=timeout)


def _check_flown(summary: dict, name: str) -> None:
    """Flown by ``name`` for STEPS steps within the turn limit and the area (the safety filter's)."""
    from disomp_mav.scenario import load_scenario

    assert summary["planner"] == name
    assert summary["steps"] == STEPS
    assert summary["max_turn_deg"] <= load_scenario("paper").uav_model.max_turn_deg + 1e-6
    assert summary["min_border_clearance_m"] >= 0.0


def test_the_docs_planner_flies_in_run_by_its_entry_point_and_as_module_class(site, tmp_path):
    got = {}
    for name in ("least-seen", "least_seen:LeastSeen"):
        out = tmp_path / name.replace(":", "_")
        done = _disomp(site, "run", "--scenario", "paper", "--planner", name, "--steps", str(STEPS), "--out", str(out),
                       "--no-plot", "--quiet", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        got[name] = json.loads((out / "summary.json").read_text())
        _check_flown(got[name], name)
    strip = lambda s: {k: v for k, v in s.items() if k not in ("planner", "wall_s", "decision_ms", "timing")}
    assert strip(got["least-seen"]) == strip(got["least_seen:LeastSeen"])   # one planner, two names
    builtin = _disomp(site, "run", "--scenario", "paper", "--planner", "disomp", "--steps", str(STEPS),
                      "--out", str(tmp_path / "disomp"), "--no-plot", "--quiet", cwd=tmp_path)
    assert builtin.returncode == 0, builtin.stderr
    mine = [r for r in (tmp_path / "least-seen" / "trajectory.csv").read_text().splitlines()]
    theirs = [r for r in (tmp_path / "disomp" / "trajectory.csv").read_text().splitlines()]
    assert mine[0] == theirs[0] and mine != theirs, "the plug-in flies its own path"


def test_the_docs_planner_flies_in_lockstep_sitl(site, tmp_path):
    out = tmp_path / "sitl"
    done = _disomp(site, "sitl", "--scenario", "paper", "--planner", "least-seen", "--steps", str(STEPS), "--out", str(out),
                   "--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    _check_flown(json.loads((out / "summary.json").read_text()), "least-seen")


def test_the_docs_planner_is_compared_in_the_benchmark_and_the_campaign(site, tmp_path):
    done = _disomp(site, "benchmark", "--scenarios", "paper", "--planners", "random,least-seen", "--seeds", "0-1",
                   "--family", "none", "--steps", str(STEPS), "--workers", "2", "--out", str(tmp_path / "bench"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    b = json.loads((tmp_path / "bench" / "benchmark.json").read_text())
    assert {r["planner"] for r in b["runs"]} == {"random", "least-seen"} and len(b["runs"]) == 4
    done = _disomp(site, "campaign", "--scenario", "paper", "--planners", "least_seen:LeastSeen,scan", "--seeds", "0-1",
                   "--steps", str(STEPS), "--workers", "2", "--out", str(tmp_path / "camp"), "--no-plot", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    c = json.loads((tmp_path / "camp" / "campaign.json").read_text())
    assert set(c["cells"][0]["planners"]) == {"least_seen:LeastSeen", "scan"}
    assert c["runs"] == 4 and c["errors"] == 0


@pytest.mark.parametrize("name, says", [
    ("nope", "unknown planner 'nope' (known: disomp, disomp+, front, scan, scan-full, random, broken, least-seen; or module:Class)"),
    ("broken", "planner 'broken': entry point 'broken' (broken_planner:Nothing) does not load: RuntimeError: this plug-in is broken"),
    ("no_such_module:X", "planner 'no_such_module:X': module 'no_such_module' does not import: ModuleNotFoundError: No module named 'no_such_module'"),
    ("not_a_planner:Thing", "planner 'not_a_planner:Thing': 'Thing' of module 'not_a_planner' is not a subclass of disomp_mav.planners.Agent"),
    ("not_a_planner:Gone", "planner 'not_a_planner:Gone': module 'not_a_planner' has no 'Gone'"),
    ("not_a_planner:NoSearch", "planner 'not_a_planner:NoSearch': 'NoSearch' of module 'not_a_planner' does not define search"),
    (":X", "planner ':X': give it as module:Class"),
])
def test_a_planner_that_cannot_fly_is_refused_in_one_line(site, tmp_path, name, says):
    for argv in (["run", "--planner", name], ["benchmark", "--planners", f"disomp,{name}"]):
        done = _disomp(site, *argv, "--steps", "5", cwd=tmp_path, timeout=60)
        err = done.stderr.strip()
        assert done.returncode == 2 and "Traceback" not in err, err
        assert says in err and len(err.splitlines()) == 1, err
