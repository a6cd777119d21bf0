"""The real PX4 SITL (1.15, its SIH airplane) flown by the planner: ``disomp fly
--launch-px4`` starts two, takes them off to Hold and flies the mission's steps through them
(DO_REPOSITION with the change-mode flag, above sea level), reading their roll limit. Needs
the PX4 folder (``DISOMP_PX4``; skipped, saying so, without it)."""

import json
import subprocess
import sys

import pytest

from disomp_mav.scenario import load_scenario
from sim_bridge.px4 import px4_mode
from sim_bridge.sitl import plan_sitl

from conftest import processes_mentioning

STEPS = 20
HOLD = (4, 3)


@pytest.fixture(scope="module")
def flown(px4_dir, tmp_path_factory):
    """``disomp fly --launch-px4`` on paper for STEPS steps at x5: (output folder, what it printed)."""
    out = tmp_path_factory.mktemp("px4-fly") / "fly"
    done = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "fly", "--launch-px4", "--px4", str(px4_dir),
                           "--planner", "disomp+", "--steps", str(STEPS), "--speedup", "5", "--out", str(out),
                           "--no-plot"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert not processes_mentioning(str(out)), "a PX4 was left running"
    return out, done.stdout


def test_two_px4s_fly_the_planners_steps_in_hold_within_the_turn_limit(flown):
    out, said = flown
    s = json.loads((out / "summary.json").read_text())
    plan = plan_sitl(load_scenario("paper"), planner="disomp+", steps=STEPS, seed=0, airspeed_mps=15.0)
    assert s["steps"] == STEPS and s["sitl"]["airspeed_mps"] == 15.0
    for i in (1, 2):
        assert f"fly: UAV {i}: PX4 in Hold" in said and f"UAV {i}: taking -> flying" in said
        assert f"UAV {i}: mission over: circling the last step's end in Hold" in said
    assert "refused" not in said and "unsupported" not in said.lower()
    for uav, v in s["sitl"]["vehicles"].items():  # Hold (AUTO.LOITER) from first to last, from their heartbeats
        assert {px4_mode(m) for m in v["modes"]} == {HOLD}, f"UAV {uav}: modes {v['modes']}"
    # the invariants, from their telemetry
    assert s["max_turn_deg"] <= plan.scenario.uav_model.max_turn_deg
    assert s["min_border_clearance_m"] >= 0.0
    assert s["min_separation_m"] >= plan.scenario.uav_model.min_separation_m
    # they followed the steps: the positions at each step's start are near the planner's step ends
    assert s["sitl"]["cross_track_m"]["median"] < 0.5 * plan.scenario.uav_model.step_m
    # and they moved on every step: a step's worth of track each
    rows = (out / "trajectory.csv").read_text().splitlines()[1:]
    assert len(rows) == 2 * (STEPS + 1)


def test_fly_reads_px4s_roll_limit_and_says_what_it_means_for_the_turn_limit(flown):
    out, said = flown
    s = json.loads((out / "summary.json").read_text())
    assert s["roll_limit_param"] == {"1": "FW_R_LIM", "2": "FW_R_LIM"}
    assert s["roll_limit_deg"] == {"1": 50.0, "2": 50.0}   # the SIH airplane's FW_R_LIM
    warned = [ln for ln in said.splitlines() if "FW_R_LIM is 50" in ln]
    assert len(warned) == 2 and all("takes no FW_R_LIM under 35" in ln for ln in warned)
