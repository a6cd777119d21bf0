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


@pytest.fixture(scope="module")
def airborne(px4_dir, tmp_path_factory):
    """One PX4 SIH airplane circling in Hold at 100 m above paper-case4's UAV 1 start, at x5."""
    from sim_bridge.px4 import launch_px4_fleet, stop_px4_fleet

    plan = plan_sitl(load_scenario("paper-case4"), planner="disomp+", steps=12, seed=0, airspeed_mps=15.0)
    u = next(u for u in plan.uavs if u.uav == 1)
    work = tmp_path_factory.mktemp("px4-mission")
    (a,) = launch_px4_fleet(px4_dir, {1: (u.lat_deg, u.lon_deg, plan.flown.area.origin_alt_m)}, work, speed_factor=5.0,
                            params={1: {"FW_AIRSPD_TRIM": 15.0}}, takeoff_alt_m=100.0)
    yield a
    stop_px4_fleet([a])
    assert not processes_mentioning(str(work)), "a PX4 was left running"


def _items(plan_file):
    return [(it["command"], *it["params"][4:7]) for it in json.loads(plan_file.read_text())["mission"]["items"]]


def test_an_exported_mission_uploads_downloads_and_px4_flies_it_through_every_waypoint(airborne, tmp_path, capsys):
    import math
    import time

    from pymavlink import mavutil

    from sim_bridge.cli import main as cli

    run, plan_file, back = tmp_path / "run", tmp_path / "m.plan", tmp_path / "back.plan"
    assert cli(["run", "--scenario", "paper-case4", "--planner", "disomp+", "--steps", "12", "--out", str(run),
                "--no-plot", "--quiet"]) == 0
    assert cli(["export", str(run), "--uav", "1", "--format", "plan", "--firmware", "px4", "--speed-mps", "15",
                "--out", str(plan_file)]) == 0
    sent = json.loads(plan_file.read_text())
    assert len(sent["geoFence"]["circles"]) == 3   # the scenario's threats, as keep-out circles
    capsys.readouterr()
    assert cli(["upload", str(plan_file), "--connect", airborne.url]) == 0
    said = capsys.readouterr().out
    assert "verified" in said
    # the SIH airplane's MIS_TKO_LAND_REQ is 2: PX4 would not start a mission without a landing
    assert ("upload: warning: PX4's MIS_TKO_LAND_REQ is 2 (a landing item required): it will not start this mission "
            "in AUTO.MISSION") in said
    gcs = mavutil.mavlink_connection(airborne.url, source_system=255, source_component=190)
    try:  # as the warning says; PX4 checks a mission when it arrives, so it goes again
        assert gcs.wait_heartbeat(timeout=30) is not None
        gcs.mav.param_set_send(1, 1, b"MIS_TKO_LAND_REQ", 0.0, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
        assert gcs.recv_match(type="PARAM_VALUE", blocking=True, timeout=10) is not None
    finally:
        gcs.close()
    assert cli(["upload", str(plan_file), "--connect", airborne.url]) == 0
    said = capsys.readouterr().out
    assert "verified" in said and "warning" not in said
    assert cli(["download", "--connect", airborne.url, "--out", str(back)]) == 0
    got = json.loads(back.read_text())
    # PX4 keeps no home item: what went is what comes back, to the 1e-7 degree the protocol carries
    assert [(c, pytest.approx(lat, abs=1.5e-7), pytest.approx(lon, abs=1.5e-7), alt) for c, lat, lon, alt in _items(back)] \
        == _items(plan_file)
    assert len(got["geoFence"]["circles"]) == 3
    waypoints = [(seq, it["params"][4], it["params"][5]) for seq, it in enumerate(sent["mission"]["items"])
                 if it["command"] == 16]
    # AUTO.MISSION, then its own telemetry: every waypoint reached, in order, and flown past
    gcs = mavutil.mavlink_connection(airborne.url, source_system=255, source_component=190)
    try:
        assert gcs.wait_heartbeat(timeout=30) is not None
        gcs.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 4, 0, 0, 0, 0)
        reached, closest = [], {seq: math.inf for seq, _, _ in waypoints}
        t_end = time.monotonic() + 180.0
        while time.monotonic() < t_end and (not reached or reached[-1] < waypoints[-1][0]):
            m = gcs.recv_match(type=["MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=1.0)
            if m is None or m.get_srcSystem() != 1:
                continue
            if m.get_type() == "MISSION_ITEM_REACHED" and (not reached or m.seq != reached[-1]):
                reached.append(m.seq)
            elif m.get_type() == "GLOBAL_POSITION_INT":
                for seq, lat, lon in waypoints:
                    dn = math.radians(m.lat / 1e7 - lat) * 6378137.0
                    de = math.radians(m.lon / 1e7 - lon) * 6378137.0 * math.cos(math.radians(lat))
                    closest[seq] = min(closest[seq], math.hypot(dn, de))
            elif m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                gcs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    finally:
        gcs.close()
    assert [s for s in reached if s in closest] == [seq for seq, _, _ in waypoints], f"reached {reached}"
    assert max(closest.values()) < 100.0, closest   # each flown past within its acceptance
