"""The real PX4 SITL (1.15, its SIH airplane) flown by the planner: ``disomp fly
--launch-px4`` starts two, takes them off to Hold and flies the mission's steps through them
(DO_REPOSITION with the change-mode flag, above sea level), reading their roll limit. Needs
the PX4 folder (``DISOMP_PX4``; skipped, saying so, without it)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from disomp_mav.scenario import BUILTIN_NAMES, load_scenario
from sim_bridge.px4 import px4_mode
from sim_bridge.sitl import plan_sitl

from conftest import processes_mentioning

STEPS = 12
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


MISSION_STEPS = 5   # each built-in scenario's UAV 1 export, flown
PILOT_STEPS = 10
SPEEDUP = 5.0   # the one PX4 of the missions, its flights and its ULog (its protocol timeouts run on its clock)


@pytest.fixture(scope="module")
def airborne(px4_dir, tmp_path_factory):
    """One PX4 SIH airplane circling in Hold at 100 m above the UAV 1 start every built-in
    scenario shares, at x5, logging (SDLOG_MODE 0: from arming)."""
    from sim_bridge.px4 import launch_px4_fleet, stop_px4_fleet

    plan = plan_sitl(load_scenario("paper"), planner="disomp+", steps=MISSION_STEPS, airspeed_mps=15.0)
    u = next(u for u in plan.uavs if u.uav == 1)
    for name in BUILTIN_NAMES:   # the home serves them all
        other = next(v for v in plan_sitl(load_scenario(name), steps=1, airspeed_mps=15.0).uavs if v.uav == 1)
        assert (other.lat_deg, other.lon_deg) == (u.lat_deg, u.lon_deg), name
    work = tmp_path_factory.mktemp("px4-mission")
    (a,) = launch_px4_fleet(px4_dir, {1: (u.lat_deg, u.lon_deg, plan.flown.area.origin_alt_m)}, work,
                            speed_factor=SPEEDUP, params={1: {"FW_AIRSPD_TRIM": 15.0, "SDLOG_MODE": 0}},
                            takeoff_alt_m=100.0)
    yield a
    stop_px4_fleet([a])
    assert not processes_mentioning(str(work)), "a PX4 was left running"


class Gcs:
    """A ground station of the test's own (pymavlink, sysid 255): heartbeats as it reads. On a
    ``udpin`` address it can answer only once it has heard the other side: ``heard`` waits."""

    def __init__(self, url: str, heard: bool = True):
        from pymavlink import mavutil

        self.M = mavutil.mavlink
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self._beat = 0.0
        if heard and self.conn.wait_heartbeat(timeout=30) is None:
            self.conn.close()
            raise AssertionError(f"no heartbeat at {url} in 30 s")

    def recv(self, types, timeout_s: float = 1.0):
        import time

        if time.monotonic() >= self._beat:
            self._beat = time.monotonic() + 0.5
            self.conn.mav.heartbeat_send(self.M.MAV_TYPE_GCS, self.M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        return self.conn.recv_match(type=types, blocking=True, timeout=timeout_s)

    def set_mode(self, main: int, sub: int) -> None:
        self.conn.mav.command_long_send(1, 1, self.M.MAV_CMD_DO_SET_MODE, 0, 1, main, sub, 0, 0, 0, 0)

    def close(self) -> None:
        self.conn.close()


RTL = (4, 5)
PILOT_RTL_STEP, PILOT_RTL_STEPS = 3, 2   # RTL asked at step 3; Hold asked 2 steps after PX4 is seen in RTL


@pytest.fixture(scope="module")
def piloted(airborne, tmp_path_factory):
    """``disomp fly`` on that PX4 for PILOT_STEPS steps with a ground station beside it: at
    step PILOT_RTL_STEP's start a pilot switches it to RTL, and back to Hold PILOT_RTL_STEPS
    steps after its heartbeat says RTL (however late PX4 takes it on a loaded machine).
    (output folder, what fly printed, the modes the ground station saw)."""
    import time

    from sim_bridge.arduplane import free_udp_port

    out = tmp_path_factory.mktemp("px4-pilot") / "fly"
    port = free_udp_port()
    gcs = Gcs(f"udpin:127.0.0.1:{port}", heard=False)   # fly is not started yet
    p = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "fly", "--connect", f"1={airborne.url}",
                          "--planner", "disomp+", "--steps", str(PILOT_STEPS), "--speedup", str(SPEEDUP),
                          "--gcs", f"udpout:127.0.0.1:{port}", "--out", str(out), "--no-plot"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen, asked, rtl_at, sent = [], [], None, 0
    try:
        t_end = time.monotonic() + 180.0
        while p.poll() is None and time.monotonic() < t_end:
            m = gcs.recv(["NAMED_VALUE_FLOAT", "HEARTBEAT"], timeout_s=0.2)
            if m is None:
                continue
            if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.get_srcComponent() == 1:
                mode = px4_mode(m.custom_mode)
                if not seen or seen[-1] != mode:
                    seen.append(mode)
            elif m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "DISOMPSTEP":
                step = int(m.value)
                if RTL in seen and rtl_at is None:
                    rtl_at = step
                if not asked and step >= PILOT_RTL_STEP:
                    asked.append(RTL)
                if asked == [RTL] and rtl_at is not None and step >= rtl_at + PILOT_RTL_STEPS:
                    asked.append(HOLD)
                if asked and sent != len(asked):
                    sent = len(asked)
                    gcs.set_mode(*asked[-1])
        said, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        gcs.close()
    assert p.returncode == 0, said[-2000:] + err[-2000:]
    assert asked == [RTL, HOLD], (asked, seen)
    return out, said, seen


def test_a_pilot_takes_a_px4_from_the_agent_and_gives_it_back(piloted):
    """A pilot's RTL on the real PX4: the agent stops moving Hold's point (PX4 stays in RTL until
    the pilot's Hold, no step is decided meanwhile), and flies on once Hold is back."""
    import csv

    from pymavlink import mavutil

    out, said, seen = piloted
    assert seen == [HOLD, RTL, HOLD], seen
    assert "UAV 1: flying -> paused" in said
    assert "UAV 1: the vehicle left Hold (for RTL): not commanding until it is back in Hold" in said
    assert "UAV 1: paused -> flying" in said
    s = json.loads((out / "summary.json").read_text())
    with open(out / "decisions.csv") as f:
        decided = {int(r["step"]): float(r["t_s"]) for r in csv.DictReader(f) if r["uav"] == "1"}
    # the pause, from sitl.log (the vehicle's clock) to decisions.csv's (seconds from step 0)
    notes = (out / "sitl.log").read_text().splitlines()[1:]
    (paused,), (resumed,) = ([float(ln.split()[1]) - s["sitl"]["t0_s"] for ln in notes if ln.endswith(f"UAV 1: {change}")]
                             for change in ("flying -> paused", "paused -> flying"))
    # decided a few seconds before each step's start: none while paused, a step or more of them
    # skipped, every one after Hold is back to the mission's end
    assert not [k for k, t in decided.items() if paused <= t <= resumed], (paused, resumed, decided)
    first = min(decided)   # control is taken in time for step 0, or on a loaded machine the next
    assert first <= 1, decided
    skipped = sorted(set(range(first, PILOT_STEPS)) - set(decided))
    assert skipped and skipped == list(range(skipped[0], skipped[-1] + 1)), skipped
    assert skipped[0] > first and decided[skipped[0] - 1] < paused < resumed < decided[skipped[-1] + 1]
    assert skipped[-1] + 1 < PILOT_STEPS - 1 and set(range(skipped[-1] + 1, PILOT_STEPS)) <= set(decided)
    # and from the vehicle's own link: no DO_REPOSITION went to it while it was in RTL
    log = mavutil.mavlink_connection(str(out / "tlogs" / "vehicle1.tlog"))
    mode, sent_in_rtl, rtl_beats = None, 0, 0
    while (m := log.recv_match(type=["HEARTBEAT", "COMMAND_INT"])) is not None:
        if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and m.get_srcComponent() == 1:
            mode = px4_mode(m.custom_mode)
            rtl_beats += mode == RTL
        elif m.get_type() == "COMMAND_INT" and m.command == mavutil.mavlink.MAV_CMD_DO_REPOSITION and mode == RTL:
            sent_in_rtl += 1
    log.close()
    assert rtl_beats > 5 and sent_in_rtl == 0
    assert s["steps"] == PILOT_STEPS
    assert s["guidance_period_param"] == {"1": "NPFG_PERIOD"} and s["guidance_period_s"] == {"1": 10.0}
    assert "fly: UAV 1: FW_R_LIM 50 deg, NPFG_PERIOD 10 s" in said


def _cli(*argv) -> tuple[int, str]:
    """``disomp ARGV`` in this process: (exit code, what it printed)."""
    import contextlib
    import io

    from sim_bridge.cli import main as cli

    said = io.StringIO()
    with contextlib.redirect_stdout(said):
        rc = cli(list(argv))
    return rc, said.getvalue()


def _items(plan_file):
    return [(it["command"], *it["params"][4:7]) for it in json.loads(plan_file.read_text())["mission"]["items"]]


def _param(gcs, name: str, value: float | None = None) -> float:
    """PX4's parameter ``name`` as its PARAM_VALUE says, set to ``value`` first if given (an
    INT32 one by MAVLink's integer-in-float convention, as PX4 takes it)."""
    import struct

    import time

    kind = gcs.M.MAV_PARAM_TYPE_INT32 if name == "MIS_TKO_LAND_REQ" else gcs.M.MAV_PARAM_TYPE_REAL32
    m, t_end = None, time.monotonic() + 20.0
    while m is None and time.monotonic() < t_end:   # asked again each second: a datagram may be lost
        if value is None:
            gcs.conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        else:
            raw = struct.unpack("<f", struct.pack("<i", int(value)))[0] if kind == gcs.M.MAV_PARAM_TYPE_INT32 else value
            gcs.conn.mav.param_set_send(1, 1, name.encode(), raw, kind)
        t_ask = time.monotonic() + 1.0
        while m is None and time.monotonic() < t_ask:
            got = gcs.recv("PARAM_VALUE", timeout_s=0.2)
            if got is not None and got.param_id == name:
                m = got
    assert m is not None, f"no PARAM_VALUE of {name} in 20 s"
    return struct.unpack("<i", struct.pack("<f", m.param_value))[0] if m.param_type == kind == \
        gcs.M.MAV_PARAM_TYPE_INT32 else m.param_value


NEAR_M = 100.0   # MIS_DIST_1WP for the first upload: the aircraft, circling elsewhere, is farther


@pytest.fixture(scope="module")
def missions(airborne, piloted, tmp_path_factory):
    """Every built-in scenario's export for PX4 (UAV 1, MISSION_STEPS steps), one after another
    on that PX4: uploaded, downloaded, flown in AUTO.MISSION from its own telemetry, then Hold
    again. Before the first, its MIS_TKO_LAND_REQ and MIS_DIST_1WP are read and the latter set
    to NEAR_M; upload's warnings are then tried (AUTO.MISSION asked for) and followed (each
    parameter set to 0, the mission uploaded again). {scenario: record}, and "defaults"."""
    import math
    import time

    work = tmp_path_factory.mktemp("px4-missions")
    gcs = Gcs(airborne.url)
    try:
        flown = {"defaults": {n: _param(gcs, n) for n in ("MIS_TKO_LAND_REQ", "MIS_DIST_1WP")}}
        assert _param(gcs, "MIS_DIST_1WP", NEAR_M) == NEAR_M
    finally:
        gcs.close()
    for name in BUILTIN_NAMES:
        rec = flown[name] = {}
        run, plan_file, back = work / name, work / f"{name}.plan", work / f"{name}-back.plan"
        assert _cli("run", "--scenario", name, "--planner", "disomp+", "--steps", str(MISSION_STEPS), "--out", str(run),
                    "--no-plot", "--quiet")[0] == 0
        assert _cli("export", str(run), "--uav", "1", "--format", "plan", "--firmware", "px4", "--speed-mps", "15",
                    "--out", str(plan_file))[0] == 0
        rec["upload_rc"], rec["upload_said"] = _cli("upload", str(plan_file), "--connect", airborne.url)
        rec["set"] = [p for p in ("MIS_TKO_LAND_REQ", "MIS_DIST_1WP") if f"PX4's {p} is" in rec["upload_said"]]
        if rec["set"]:
            gcs = Gcs(airborne.url)
            try:  # what the warning says: PX4 refuses the mission; then set it to 0, and upload again
                gcs.set_mode(4, 4)
                while (m := gcs.recv("COMMAND_ACK", timeout_s=10)) is not None and m.command != gcs.M.MAV_CMD_DO_SET_MODE:
                    pass
                rec["refused_ack"] = None if m is None else m.result
                for param in rec["set"]:
                    assert _param(gcs, param, 0) == 0, param
            finally:
                gcs.close()
            rec["again_rc"], rec["again_said"] = _cli("upload", str(plan_file), "--connect", airborne.url)
        rec["download_rc"], _ = _cli("download", "--connect", airborne.url, "--out", str(back))
        rec["sent"], rec["back"] = json.loads(plan_file.read_text()), json.loads(back.read_text())
        rec["sent_items"], rec["back_items"] = _items(plan_file), _items(back)
        waypoints = [(seq, it["params"][4], it["params"][5]) for seq, it in enumerate(rec["sent"]["mission"]["items"])
                     if it["command"] == 16]
        rec["waypoints"] = [seq for seq, _, _ in waypoints]
        reached, closest = [], {seq: math.inf for seq, _, _ in waypoints}
        gcs = Gcs(airborne.url)
        try:  # AUTO.MISSION, then its own telemetry until the last waypoint is reached
            gcs.set_mode(4, 4)
            t_end = time.monotonic() + 120.0
            while time.monotonic() < t_end and (not reached or reached[-1] < waypoints[-1][0]):
                m = gcs.recv(["MISSION_ITEM_REACHED", "GLOBAL_POSITION_INT"])
                if m is None or m.get_srcSystem() != 1:
                    continue
                if m.get_type() == "MISSION_ITEM_REACHED" and (not reached or m.seq != reached[-1]):
                    reached.append(m.seq)
                elif m.get_type() == "GLOBAL_POSITION_INT":
                    for seq, lat, lon in waypoints:
                        dn = math.radians(m.lat / 1e7 - lat) * 6378137.0
                        de = math.radians(m.lon / 1e7 - lon) * 6378137.0 * math.cos(math.radians(lat))
                        closest[seq] = min(closest[seq], math.hypot(dn, de))
            gcs.set_mode(*HOLD)   # and Hold, for the next one
            while (m := gcs.recv("HEARTBEAT")) is not None and time.monotonic() < t_end + 10.0:
                if m.get_srcSystem() == 1 and m.get_srcComponent() == 1 and px4_mode(m.custom_mode) == HOLD:
                    break
        finally:
            gcs.close()
        rec["reached"], rec["closest_m"] = reached, closest
    # and rally points, which no built-in scenario has: paper-case4 with one, uploaded and read back
    (work / "rally.toml").write_text('base = "paper-case4"\n[[rally]]\nid = 1\nx_m = 9000.0\ny_m = 9000.0\n')
    run, plan_file, back = work / "rally", work / "rally.plan", work / "rally-back.plan"
    assert _cli("run", "--scenario", str(work / "rally.toml"), "--planner", "disomp+", "--steps", str(MISSION_STEPS),
                "--out", str(run), "--no-plot", "--quiet")[0] == 0
    assert _cli("export", str(run), "--uav", "1", "--format", "plan", "--firmware", "px4", "--speed-mps", "15",
                "--out", str(plan_file))[0] == 0
    rally = flown["rally"] = {}
    rally["upload_rc"], rally["upload_said"] = _cli("upload", str(plan_file), "--connect", airborne.url)
    rally["download_rc"], _ = _cli("download", "--connect", airborne.url, "--out", str(back))
    rally["sent"], rally["back"] = json.loads(plan_file.read_text()), json.loads(back.read_text())
    return flown


def test_every_scenarios_mission_uploads_downloads_and_px4_flies_it_through_every_waypoint(missions):
    import re

    rally = missions["rally"]
    assert rally["upload_rc"] == 0 and "3 fence items, 1 rally items read back as sent" in rally["upload_said"]
    assert rally["download_rc"] == 0
    (sent,), (back,) = rally["sent"]["rallyPoints"]["points"], rally["back"]["rallyPoints"]["points"]
    assert back == pytest.approx(sent, abs=1.5e-7)
    flights = {name: missions[name] for name in BUILTIN_NAMES}
    # the SIH airplane's: a landing required, and a first waypoint within 900 m of the aircraft
    assert missions["defaults"] == {"MIS_TKO_LAND_REQ": 2, "MIS_DIST_1WP": 900.0}
    # both said on the first upload (MIS_DIST_1WP then NEAR_M), with the distance; PX4 then
    # refuses AUTO.MISSION as they say; set to 0 as they say, neither is said again
    first = flights[BUILTIN_NAMES[0]]
    assert first["set"] == ["MIS_TKO_LAND_REQ", "MIS_DIST_1WP"], first["upload_said"]
    away = re.search(r"MIS_DIST_1WP is 100 m and the aircraft is (\d+) m from the mission's first waypoint",
                     first["upload_said"])
    assert away and int(away.group(1)) > NEAR_M, first["upload_said"]
    assert first["refused_ack"] not in (None, 0), first["refused_ack"]   # not MAV_RESULT_ACCEPTED
    assert all(not rec["set"] for name, rec in flights.items() if name != BUILTIN_NAMES[0])
    for name, rec in flights.items():
        assert rec["upload_rc"] == 0 and "verified" in rec["upload_said"], (name, rec["upload_said"])
        said = [ln for ln in rec["upload_said"].splitlines() if "warning" in ln]
        assert len(said) == len(rec["set"]) and all("it will not start this mission in AUTO.MISSION" in ln for ln in said)
        if rec["set"]:
            assert rec["again_rc"] == 0 and "verified" in rec["again_said"] and "warning" not in rec["again_said"]
        assert rec["download_rc"] == 0
        # PX4 keeps no home item: what went is what comes back, to the 1e-7 degree the protocol carries
        assert [(c, pytest.approx(lat, abs=1.5e-7), pytest.approx(lon, abs=1.5e-7), alt)
                for c, lat, lon, alt in rec["back_items"]] == rec["sent_items"], name
        threats = len(load_scenario(name).threat)
        assert len(rec["sent"]["geoFence"]["circles"]) == threats == len(rec["back"]["geoFence"]["circles"]), name
        assert len(rec["waypoints"]) >= 3, name
        # every waypoint reached, in order, and flown past within its acceptance
        assert [s for s in rec["reached"] if s in rec["closest_m"]] == rec["waypoints"], (name, rec["reached"])
        assert max(rec["closest_m"].values()) < 100.0, (name, rec["closest_m"])
    assert any(len(load_scenario(n).threat) for n in BUILTIN_NAMES)   # fences went too


def test_the_px4s_own_ulog_is_read_as_pyulog_reads_it(airborne, piloted, missions, tmp_path):
    """Its ULog (written from arming), once PX4 is stopped: ``disomp analyze`` gives the modes
    and their times, the time armed and in the air, the waypoints reached and the bank that
    pyulog's own ULog reader and ``ulog_info`` give for the same file, and the flights above
    are in it."""
    import re

    from pyulog import ULog

    from disomp_mav.analysis.ulog import NAV_STATES
    from sim_bridge.cli import main as cli
    from sim_bridge.px4 import stop_px4_fleet

    stop_px4_fleet([airborne])
    (ulg,) = sorted(airborne.process.workdir.glob("log/*/*.ulg"))
    assert cli(["analyze", str(ulg), "--out", str(tmp_path / "an"), "--no-plot"]) == 0
    r = json.loads((tmp_path / "an" / "report.json").read_text())
    (u,) = r["uavs"].values()
    ulog = ULog(str(ulg), ["vehicle_status", "vehicle_land_detected", "mission_result", "vehicle_attitude"])
    data = {d.name: d.data for d in ulog.data_list if d.multi_id == 0}
    vs = data["vehicle_status"]
    changes = [(round(t / 1e6, 3), NAV_STATES[int(n)]) for k, (t, n) in enumerate(zip(vs["timestamp"], vs["nav_state"]))
               if k == 0 or n != vs["nav_state"][k - 1]]
    assert [(m["t_s"], m["mode"]) for m in u["modes"]] == changes
    names = [m for _, m in changes]
    assert names[:2] == ["AUTO_TAKEOFF", "AUTO_LOITER"] and "AUTO_RTL" in names     # the take-off, the pilot's RTL
    assert names.count("AUTO_MISSION") == len(BUILTIN_NAMES)                           # one per mission flown
    # the log's span as ulog_info gives it (in whole seconds)
    info = subprocess.run(["ulog_info", str(ulg)], capture_output=True, text=True, timeout=60).stdout
    h, mi, sec = map(int, re.search(r"duration: (\d+):(\d+):(\d+)", info).groups())
    assert abs(u["log_span_s"] - (h * 3600 + mi * 60 + sec)) < 1.0
    # in the air: the autopilot's own flag
    ld = data["vehicle_land_detected"]
    air = [(t, bool(x)) for t, x in zip(ld["timestamp"], ld["landed"])] + [(ulog.last_timestamp, None)]
    assert u["in_air_time_s"] == pytest.approx(sum((b[0] - a[0]) / 1e6 for a, b in zip(air, air[1:]) if a[1] is False),
                                               abs=0.1)   # to the log's end
    # waypoints: mission_result's seq_reached changes, which are the missions' own
    mr = data["mission_result"]
    seqs = [int(s) for k, s in enumerate(mr["seq_reached"]) if s >= 0 and (k == 0 or s != mr["seq_reached"][k - 1])]
    assert [w["seq"] for w in u["waypoints_reached"]] == seqs
    assert sum(len(missions[name]["waypoints"]) for name in BUILTIN_NAMES) <= len(seqs)
    # bank: from vehicle_attitude's quaternion
    q = data["vehicle_attitude"]
    w, x, y, z = (q[f"q[{i}]"] for i in range(4))
    roll = np.degrees(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
    assert u["max_bank_deg"] == pytest.approx(float(np.max(np.abs(roll))), abs=0.01)
    assert u["bank_limit_deg"] == 50.0   # FW_R_LIM
