"""The real ArduPlane SITL in the loop: flying our JSBSim airframe through its JSON physics
interface (``disomp sitl --autopilot arduplane``), and flying its own built-in model under
``disomp fly``. These tests need the executable (``DISOMP_ARDUPLANE``; skipped, saying so,
without it), except those of a binary that is missing, not executable or ends at once."""

import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from disomp_mav.scenario import Event, load_scenario
from sim_bridge.cli import main as cli
from sim_bridge.firmware import PREROLL_S
from sim_bridge.sitl import plan_sitl, run_lockstep, write_sitl

from conftest import processes_mentioning

BANK_TOLERANCE_DEG = 3.0   # the firmware's own roll controller may pass ROLL_LIMIT_DEG by this
TURN_LIMIT_DEG = 45.0
TIMING = ("wall_s", "decision_ms")
FLY_SPEEDUP = 20.0   # the speed-up of the fly and realtime tests: an ArduPlane takes about a fifth of a core at x10


def _without_timing(d):
    """A summary without what depends on the wall clock (how long the work took)."""
    if isinstance(d, dict):
        return {k: _without_timing(v) for k, v in d.items() if k not in TIMING}
    if isinstance(d, list):
        return [_without_timing(v) for v in d]
    return d


def _check_flight(plan, summary):
    m = plan.scenario.uav_model
    assert summary["max_turn_deg"] <= TURN_LIMIT_DEG
    assert summary["min_border_clearance_m"] >= 0.0, "a UAV left the area"
    if summary["min_separation_m"] is not None:
        assert summary["min_separation_m"] >= m.min_separation_m


# ---------------------------------------------------------------------------- disomp sitl

@pytest.fixture(scope="module")
def flown(arduplane_binary, tmp_path_factory):
    """``disomp sitl --autopilot arduplane`` on paper, twice with the same seed."""
    outs = []
    for k in range(2):
        out = tmp_path_factory.mktemp(f"arduplane{k}")
        rc = cli(["sitl", "--scenario", "paper", "--planner", "disomp+", "--autopilot", "arduplane",
                  "--arduplane", str(arduplane_binary), "--steps", "40", "--seed", "3", "--out", str(out),
                  "--no-plot", "--quiet"])
        assert rc == 0
        outs.append(out)
    return outs


def test_arduplane_flies_the_planners_steps_on_our_airframe_within_the_limits(flown):
    out = flown[0]
    s = json.loads((out / "summary.json").read_text())
    plan = plan_sitl(load_scenario("paper"), planner="disomp+", steps=40, seed=3, autopilot="arduplane")
    assert s["steps"] == 40 and s["sitl"]["autopilot"] == "arduplane"
    _check_flight(plan, s)
    for uav, v in s["sitl"]["vehicles"].items():  # from its own telemetry (ATTITUDE)
        assert 15 in v["modes"], f"UAV {uav} never took GUIDED"
        assert v["max_bank_deg"] <= plan.roll_limit_deg + BANK_TOLERANCE_DEG, f"UAV {uav} banked {v['max_bank_deg']}"
        assert v["max_bank_deg"] > 0.5 * plan.roll_limit_deg  # it did turn
    for uav, fw in s["firmware"].items():  # and in our flight model's truth
        assert fw["max_bank_deg"] <= plan.roll_limit_deg + BANK_TOLERANCE_DEG
        parm = (out / "arduplane" / f"uav{uav}" / "run.parm").read_text().split()
        assert fw["frame_rate_hz"] == float(parm[parm.index("SIM_RATE_HZ") + 1])
        assert fw["frames"] > fw["frame_rate_hz"] * (PREROLL_S + plan.end_t_s) * 0.99   # every frame answered
        assert fw["resent"] == 0 and fw["restarts"] == 0 and fw["bad_packets"] == 0
        assert (out / "arduplane" / f"uav{uav}" / "arduplane.log").is_file()
    for name in ("summary.json", "trajectory.csv", "targets.csv", "decisions.csv", "sitl.log",
                 "tlogs/vehicle1.tlog", "tlogs/vehicle2.tlog", "tlogs/merged.tlog"):
        assert (out / name).is_file(), name
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 41
    log = (out / "sitl.log").read_text()
    assert "UAV 1: ArduPlane armed, in LOITER, flying our disomp_uav" in log


def test_its_tlog_is_the_firmware_flying_our_flight_model(flown):
    """ArduPlane SITL reports the physics it was given (SIMSTATE) beside its own estimate
    (GLOBAL_POSITION_INT, ATTITUDE): ours, as our flight model had it."""
    import math

    from pymavlink import mavutil

    s = json.loads((flown[0] / "summary.json").read_text())
    m = mavutil.mavlink_connection(str(flown[0] / "tlogs" / "vehicle1.tlog"))
    kinds, sim_roll, gaps, last_pos = {}, 0.0, [], None
    while True:
        msg = m.recv_match()
        if msg is None:
            break
        kind = msg.get_type()
        if kind == "BAD_DATA" or msg.get_srcSystem() != 1:
            continue
        kinds[kind] = kinds.get(kind, 0) + 1
        if kind == "GLOBAL_POSITION_INT":
            last_pos = (msg.lat / 1e7, msg.lon / 1e7)
        elif kind == "SIMSTATE":
            sim_roll = max(sim_roll, abs(math.degrees(msg.roll)))
            if last_pos is not None:
                dn = (msg.lat / 1e7 - last_pos[0]) * 111_320.0
                de = (msg.lng / 1e7 - last_pos[1]) * 111_320.0 * math.cos(math.radians(last_pos[0]))
                gaps.append(math.hypot(dn, de))
    assert kinds["HEARTBEAT"] > 300 and kinds["ATTITUDE"] > 300 and kinds["SIMSTATE"] > 300
    assert sim_roll <= s["firmware"]["1"]["max_bank_deg"] + 0.05  # SIMSTATE is our flight model's roll
    assert sim_roll > 0.5 * s["sitl"]["roll_limit_deg"]
    assert max(gaps) < 60.0  # its estimate sits on our flight model (under a second of flight apart)


def test_its_dataflash_logs_alone_give_the_runs_summary(flown, capsys):
    """In lockstep the firmware logs the world's step marks at the mission's own ticks: its two
    DataFlash logs, with the run's scenario.toml found above them, give the summary to what
    25 Hz POS records against 4 Hz GLOBAL_POSITION_INT allow."""
    out = flown[0]
    s = json.loads((out / "summary.json").read_text())
    bins = sorted(out.glob("arduplane/uav*/logs/*.BIN"))
    assert len(bins) == 2
    assert cli(["analyze", *map(str, bins), "--out", str(out / "analysis"), "--no-plot"]) == 0
    m = json.loads((out / "analysis" / "report.json").read_text())["mission"]
    assert m["source"] == "step marks" and m["scenario_from"] == str(out / "scenario.toml")
    assert (m["clock"]["step0_s"], m["clock"]["step_s"], m["clock"]["steps"]) == (s["sitl"]["t0_s"], s["sitl"]["step_s"], 40)
    moved = _flown_in_one_sample_m(out, s, wind=1.0)  # our flight model flies in still air
    assert m["coverage"] == pytest.approx(s["coverage"], abs=1e-3)
    assert m["min_separation_horizontal_m"] == pytest.approx(s["min_separation_m"], abs=2 * moved)
    assert m["min_border_clearance_m"] == pytest.approx(s["min_border_clearance_m"], abs=moved)
    assert m["max_turn_deg"] == pytest.approx(s["max_turn_deg"], abs=0.5)
    assert (m["targets_destroyed"], m["targets_detected"]) == (s["targets_destroyed"], s["targets_detected"])


def test_the_same_seed_flies_the_same_mission(flown):
    a, b = (_without_timing(json.loads((out / "summary.json").read_text())) for out in flown)
    for s in (a, b):
        for fw in s["firmware"].values():
            fw.pop("workdir")
    assert a == b
    assert (flown[0] / "trajectory.csv").read_text() == (flown[1] / "trajectory.csv").read_text()


def test_arduplane_flies_the_c172x_too(arduplane_binary, tmp_path):
    plan = plan_sitl(load_scenario("paper"), planner="disomp+", steps=20, seed=2, airframe="c172x",
                     autopilot="arduplane")
    result = run_lockstep(plan, tmp_path, arduplane=arduplane_binary)
    s = result.run.summary
    _check_flight(plan, s)
    assert s["steps"] == 20
    for uav, v in s["sitl"]["vehicles"].items():
        assert 15 in v["modes"]
        assert 0.5 * plan.roll_limit_deg < v["max_bank_deg"] <= plan.roll_limit_deg + BANK_TOLERANCE_DEG
    assert not processes_mentioning(str(tmp_path))


def test_a_uav_joins_and_one_is_lost_as_with_our_vehicles(arduplane_binary, tmp_path):
    sc = load_scenario("paper-case1")
    sc = dataclasses.replace(sc, uav=sc.uav[:2] + (dataclasses.replace(sc.uav[2], join_step=4),),
                             event=(Event(step=8, uav=2, kind="lost"),))
    plan = plan_sitl(sc, planner="disomp+", steps=14, seed=0, autopilot="arduplane")
    pids = {}

    def watch(now, nodes):
        for i, n in nodes.items():
            if n.firmware is not None and n.firmware.proc is not None:
                pids[i] = n.firmware.proc.pid
        if 2 in nodes and not nodes[2].vehicle_on:
            assert not nodes[2].firmware.proc.running  # its firmware stops with it

    result = run_lockstep(plan, tmp_path, on_tick=watch, arduplane=arduplane_binary)
    write_sitl(result, tmp_path, plot=False)
    steps = {}
    for r in result.run.trajectory:
        steps.setdefault(r.uav, []).append(r.step)
    assert steps[1] == list(range(15)) and steps[2] == list(range(9)) and steps[3] == list(range(4, 15))
    texts = [t for _, t in result.notes]
    assert "UAV 2: lost at step 8 (vehicle stopped)" in texts
    assert "UAV 3: ArduPlane armed, in LOITER, flying our disomp_uav" in texts
    assert min(d["step"] for d in result.decisions if d["uav"] == 3) == 4
    _check_flight(plan, result.run.summary)
    assert not processes_mentioning(str(tmp_path))


def test_an_arduplane_killed_mid_run_is_said_in_one_line_and_the_others_fly_on(arduplane_binary, tmp_path):
    plan = plan_sitl(load_scenario("paper"), planner="disomp+", steps=12, seed=1, autopilot="arduplane")
    killed = []

    def watch(now, nodes):
        if now >= plan.clock.time_of(4) and not killed:
            os.kill(nodes[2].firmware.proc.pid, signal.SIGKILL)
            killed.append(now)

    result = run_lockstep(plan, tmp_path, on_tick=watch, arduplane=arduplane_binary)
    lost = [w for w in result.warnings if w.startswith("UAV 2:")]
    assert len(lost) == 1 and "\n" not in lost[0]
    assert "ArduPlane stopped answering (killed by SIGKILL)" in lost[0] and "UAV 2 is lost, the others fly on" in lost[0]
    last = {}
    for r in result.run.trajectory:
        last[r.uav] = max(last.get(r.uav, 0), r.step)
    assert last[1] == 12 and last[2] <= 5
    assert not processes_mentioning(str(tmp_path))


# ---------------------------------------------------------------------------- bad binaries

def _written(path):
    path.write_text("not a program")
    return path


@pytest.mark.parametrize("make, words", [
    (lambda d: d / "nothing-here", "no such file"),
    (lambda d: _written(d / "plain"), "not executable"),
    (lambda d: d, "not a file"),
])
def test_a_binary_that_is_missing_or_not_executable_is_said_in_one_line(tmp_path, capsys, make, words):
    rc = cli(["sitl", "--autopilot", "arduplane", "--arduplane", str(make(tmp_path)), "--steps", "2",
              "--out", str(tmp_path / "out"), "--no-plot"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("disomp: error: --arduplane: ") and err.endswith(words) and "\n" not in err


def test_no_binary_at_all_says_what_to_set(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISOMP_ARDUPLANE", raising=False)
    rc = cli(["sitl", "--autopilot", "arduplane", "--steps", "2", "--out", str(tmp_path), "--no-plot"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "set DISOMP_ARDUPLANE=PATH or give --arduplane PATH" in err and "\n" not in err


def test_a_binary_that_exits_at_once_is_said_in_one_line_and_nothing_is_left(tmp_path, capsys):
    fake = tmp_path / "arduplane"
    fake.write_text("#!/bin/sh\necho 'error while loading shared libraries: libfoo.so' >&2\nexit 3\n")
    fake.chmod(0o755)
    t0 = time.monotonic()
    rc = cli(["sitl", "--autopilot", "arduplane", "--arduplane", str(fake), "--steps", "2",
              "--out", str(tmp_path / "out"), "--no-plot"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "\n" not in err
    assert err.startswith("disomp: error: UAV 1: ArduPlane did not start (exit code 3); it last said: "
                          "error while loading shared libraries: libfoo.so")
    assert time.monotonic() - t0 < 10.0
    assert not processes_mentioning(str(tmp_path))


# ---------------------------------------------------------------------------- disomp fly

def test_disomp_fly_flies_two_arduplanes_in_guided_and_reads_their_roll_limit(arduplane_fleet, tmp_path):
    plan = plan_sitl(load_scenario("paper"), planner="disomp+", steps=30, seed=0)
    homes = {u.uav: (u.lat_deg, u.lon_deg, plan.flown.area.origin_alt_m, u.heading_deg) for u in plan.uavs}
    wide = round(plan.roll_limit_deg + 8.0, 1)
    params = {1: {"ROLL_LIMIT_DEG": round(plan.roll_limit_deg, 2), "AIRSPEED_CRUISE": plan.airspeed_mps,
                  "NAVL1_PERIOD": 18.0},
              2: {"ROLL_LIMIT_DEG": wide, "AIRSPEED_CRUISE": plan.airspeed_mps, "NAVL1_PERIOD": 14.0}}
    fleet = arduplane_fleet(homes, params=params, takeoff_alt_m=plan.flown.uav_model.cruise_alt_m, speedup=FLY_SPEEDUP)
    out = tmp_path / "fly"
    argv = [sys.executable, "-m", "sim_bridge.cli", "fly", "--planner", "disomp+", "--steps", "30", "--speedup", str(FLY_SPEEDUP),
            "--out", str(out), "--no-plot"] + [a for p in fleet for a in ("--connect", f"{p.uav}={p.url}")]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    said = done.stdout.splitlines()
    warned = [ln for ln in said if "ROLL_LIMIT_DEG" in ln and "warning" in ln]
    assert len(warned) == 1 and warned[0].startswith(f"fly: warning: UAV 2: ROLL_LIMIT_DEG is {wide:g}")
    for i in (1, 2):
        assert f"UAV {i}: taking -> flying" in done.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == 30 and s["mode"] == "fly"
    assert s["roll_limit_deg"]["1"] == pytest.approx(plan.roll_limit_deg, abs=0.01)
    # the L1 controller's period, read as set
    assert s["guidance_period_param"] == {"1": "NAVL1_PERIOD", "2": "NAVL1_PERIOD"}
    assert s["guidance_period_s"] == {"1": 18.0, "2": 14.0}
    assert f"fly: UAV 1: ROLL_LIMIT_DEG {round(plan.roll_limit_deg, 2):g} deg, NAVL1_PERIOD 18 s" in said
    for uav, v in s["sitl"]["vehicles"].items():
        assert v["modes"][-1] == 15, f"UAV {uav} is not in GUIDED at the end"
    _check_flight(plan, s)
    for name in ("trajectory.csv", "tlogs/vehicle1.tlog", "tlogs/vehicle2.tlog"):
        assert (out / name).is_file()


def test_disomp_fly_says_which_autopilot_is_silent_and_keeps_saying_it(tmp_path):
    from sim_bridge.arduplane import free_udp_port

    port = free_udp_port()  # nothing listens on it: TCP connections are refused
    argv = [sys.executable, "-m", "sim_bridge.cli", "fly", "--connect", f"1=tcp:127.0.0.1:{port}", "--steps", "5",
            "--out", str(tmp_path), "--no-plot"]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines, t0 = [], time.monotonic()
    try:
        while len([ln for _, ln in lines if "waiting for a heartbeat" in ln]) < 2 and time.monotonic() - t0 < 40:
            line = p.stdout.readline()
            if not line:
                break
            lines.append((time.monotonic() - t0, line.strip()))
    finally:
        p.send_signal(signal.SIGTERM)
        p.wait(timeout=10)
    silent = [(t, ln) for t, ln in lines if "waiting for a heartbeat" in ln]
    assert [ln for _, ln in silent[:2]] == [
        f"fly: UAV 1: waiting for a heartbeat on tcp:127.0.0.1:{port} (connection refused), 1 s",
        f"fly: UAV 1: waiting for a heartbeat on tcp:127.0.0.1:{port} (connection refused), 6 s"]
    assert silent[0][0] < 10.0   # said at once (the interpreter's start and imports included), not after a wait


# ---------------------------------------------------------------------------- realtime

def test_realtime_flies_arduplanes_paced_and_a_lost_ones_firmware_dies_with_it(arduplane_binary, tmp_path):
    scen = tmp_path / "lost.toml"
    scen.write_text('base = "paper"\n[[event]]\nstep = 5\nuav = 2\nkind = "lost"\n')
    out = tmp_path / "rt"
    firmware_of_2 = []

    def watch():
        firmware_of_2[:] = [pid for pid, cmd in processes_mentioning(str(out / "arduplane" / "uav2"))]
        return firmware_of_2

    argv = [sys.executable, "-m", "sim_bridge.cli", "sitl", "--realtime", "--autopilot", "arduplane", "--arduplane",
            str(arduplane_binary), "--speedup", "10", "--steps", "10", "--scenario", str(scen), "--out", str(out),
            "--gcs", "udpin:127.0.0.1:0", "--quiet", "--no-plot"]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        from conftest import wait_for

        wait_for(watch, 60.0, "UAV 2's ArduPlane")
        wait_for(lambda: not watch(), 60.0, "UAV 2's ArduPlane to end with its lost UAV")
        assert p.poll() is None  # the others fly on
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["mode"] == "realtime" and s["sitl"]["autopilot"] == "arduplane"
    last = {}
    for r in (out / "trajectory.csv").read_text().splitlines()[1:]:
        step, _, uav = r.split(",")[:3]
        last[int(uav)] = max(last.get(int(uav), 0), int(step))
    assert last == {1: 10, 2: 5}
    assert 15 in s["sitl"]["vehicles"]["1"]["modes"]
    plan = plan_sitl(load_scenario("paper"), steps=10, autopilot="arduplane")
    assert s["sitl"]["vehicles"]["1"]["max_bank_deg"] <= plan.roll_limit_deg + BANK_TOLERANCE_DEG
    _check_flight(plan, s)
    assert "ArduPlane armed, in LOITER" in (out / "logs" / "vehicle1.log").read_text()
    assert not processes_mentioning(str(out))


@pytest.mark.parametrize("argv, words", [
    (["fly"], "--connect SYSID=URL for each autopilot, or --launch-arduplane, or --launch-px4 (one of them)"),
    (["fly", "--launch-arduplane", "--connect", "1=udpin:127.0.0.1:14551"], "(one of them)"),
    (["fly", "--launch-arduplane", "--launch-px4"], "(one of them)"),
    (["fly", "--connect", "1=udpin:127.0.0.1:14551", "--px4", "/tmp"], "--px4: only with --launch-px4"),
    (["fly", "--connect", "1=udpin:127.0.0.1:14551", "--arduplane", "/bin/true"], "--arduplane: only with --launch-arduplane"),
    (["sitl", "--arduplane", "/bin/true"], "--arduplane: only with --autopilot arduplane"),
])
def test_arduplane_options_that_do_not_go_together_are_refused_in_one_line(argv, words, capsys, tmp_path):
    rc = cli(argv + ["--out", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and words in err and "\n" not in err


FLY_STEPS = 30
# paper with a target at each UAV's start point, where its ArduPlane circles before the mission
# (R_S is 600 m): found at once, whatever the realtime run's timing does to the planner's choices
NEAR = """base = "paper"
name = "paper-near"
[[target]]
id = 1
x_m = 8000.0
y_m = 12000.0
value = 40.0
[[target]]
id = 2
x_m = 8000.0
y_m = 8000.0
value = 40.0
"""


@pytest.fixture(scope="module")
def fly_launched(arduplane_binary, tmp_path_factory):
    """``disomp fly --launch-arduplane`` on NEAR: (its output folder, what it printed)."""
    work = tmp_path_factory.mktemp("fly-launched")
    (work / "near.toml").write_text(NEAR)
    out = work / "fly"
    done = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "fly", "--launch-arduplane", "--arduplane",
                           str(arduplane_binary), "--scenario", str(work / "near.toml"), "--planner", "disomp+",
                           "--steps", str(FLY_STEPS), "--speedup", str(FLY_SPEEDUP), "--out", str(out), "--no-plot"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return out, done.stdout


def test_fly_can_launch_its_own_arduplanes(fly_launched):
    out, said = fly_launched
    assert "fly: UAV 1: ArduPlane in LOITER" in said and "fly: UAV 2: ArduPlane in LOITER" in said
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == FLY_STEPS and all(v["modes"][-1] == 15 for v in s["sitl"]["vehicles"].values())
    assert not processes_mentioning(str(out))


def _median_interval_s(tlog, msg_type: str) -> float:
    """The median interval of ``msg_type`` in a tlog, in the vehicle's own clock (time_boot_ms)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog))
    boot = []
    while (m := log.recv_match(type=msg_type)) is not None:
        boot.append(m.time_boot_ms)
    log.close()
    gaps = sorted(b - a for a, b in zip(boot, boot[1:]) if b > a)
    return gaps[len(gaps) // 2] / 1000.0


def _flown_in_one_sample_m(out, summary, wind: float) -> float:
    """How far a UAV flies between two of the summary's positions (GLOBAL_POSITION_INT, the
    slower of the two vehicles), at ``wind`` times its airspeed: the most a minimum over those
    samples can differ from one over the logs' 25 Hz POS."""
    interval = max(_median_interval_s(out / "tlogs" / f"vehicle{i}.tlog", "GLOBAL_POSITION_INT") for i in (1, 2))
    return summary["sitl"]["airspeed_mps"] * wind * interval


def _arrival_gap_s(tlog, sysid: int) -> float:
    """The 99th percentile of the intervals at which UAV ``sysid``'s GLOBAL_POSITION_INT
    arrived, on the tlog's clock (the mission's, the summary's): in realtime a loaded machine
    stretches some of them past the vehicle's own rate."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog))
    t = []
    while (m := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        if m.get_srcSystem() == sysid:
            t.append(m._timestamp)
    log.close()
    gaps = sorted(b - a for a, b in zip(t, t[1:]))
    return gaps[int(0.99 * (len(gaps) - 1))]


def test_the_arduplanes_own_dataflash_logs_give_the_runs_summary(fly_launched):
    """The two DataFlash logs alone (no tlog), with the run's scenario: the summary's
    coverage, separation, turns, border clearance and targets. The summary has the positions
    as GLOBAL_POSITION_INT arrived (every ``gap`` of the mission's clock, at most, but for one
    in a hundred), the logs at POS's 25 Hz at the vehicle's step marks: a position may differ
    by what a UAV flies in one such gap, and a heading by what it turns in one at its largest
    bank."""
    out, _ = fly_launched
    s = json.loads((out / "summary.json").read_text())
    bins = sorted(out.glob("arduplane/uav*/logs/*.BIN"))
    assert len(bins) == 2
    report_dir = out / "analysis"
    assert cli(["analyze", *map(str, bins), "--scenario", str(out / "scenario.toml"), "--out", str(report_dir)]) == 0
    r = json.loads((report_dir / "report.json").read_text())
    m = r["mission"]
    assert m["source"] == "step marks"
    assert m["clock"]["steps"] == FLY_STEPS
    assert m["clock"]["step_s"] == pytest.approx(s["sitl"]["step_s"], rel=1e-3)
    assert m["clock"]["step0_s"] == pytest.approx(s["sitl"]["t0_s"], abs=0.15)  # a mark is late by at most a tick
    gap = max(_arrival_gap_s(out / "tlogs" / f"vehicle{i}.tlog", i) for i in (1, 2))
    v = s["sitl"]["airspeed_mps"]
    moved = v * 1.3 * gap  # ground speed with the wind the built-in model has
    bank = max(u["max_bank_deg"] for u in s["sitl"]["vehicles"].values())
    turned = math.degrees(9.80665 * math.tan(math.radians(bank)) / v) * gap
    assert m["coverage"] == pytest.approx(s["coverage"], abs=0.002)
    assert m["min_separation_horizontal_m"] == pytest.approx(s["min_separation_m"], abs=2 * moved)
    assert m["min_border_clearance_m"] == pytest.approx(s["min_border_clearance_m"], abs=moved)
    assert m["max_turn_deg"] == pytest.approx(s["max_turn_deg"], abs=turned)
    for key in ("targets_destroyed", "targets_detected", "attack_value"):
        assert m[key] == s[key], key
    assert s["targets_detected"] == 2
    said = [(e["step"], e["uav"], e["target"], e["kind"]) for e in m["events"]]
    assert said == [(e["step"], e["uav"], e["target"], e["kind"]) for e in s["events"]]
    for u in r["uavs"].values():
        assert u["time_base"] == "mission time (the world's step marks)"


def test_realtime_an_arduplane_killed_mid_run_is_a_lost_uav_and_the_others_fly_on(arduplane_binary, tmp_path):
    from conftest import wait_for

    out = tmp_path / "rt"
    argv = [sys.executable, "-m", "sim_bridge.cli", "sitl", "--realtime", "--autopilot", "arduplane", "--arduplane",
            str(arduplane_binary), "--speedup", "10", "--steps", "10", "--out", str(out),
            "--gcs", "udpin:127.0.0.1:0", "--quiet", "--no-plot"]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: "ArduPlane armed" in _read(out / "logs" / "vehicle2.log"), 60.0, "UAV 2 to fly")
        time.sleep(2.0)
        for pid, _ in processes_mentioning(str(out / "arduplane" / "uav2")):
            os.kill(pid, signal.SIGKILL)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    said = [ln for ln in err.splitlines() if "UAV 2" in ln]
    assert len(said) == 1 and "ArduPlane stopped answering (killed by SIGKILL)" in said[0]
    assert said[0].endswith("UAV 2 is lost, the others fly on")
    last = {}
    for r in (out / "trajectory.csv").read_text().splitlines()[1:]:
        step, _, uav = r.split(",")[:3]
        last[int(uav)] = max(last.get(int(uav), 0), int(step))
    assert last[1] == 10 and last[2] < 10
    assert not processes_mentioning(str(out))


def _read(path):
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def test_a_relative_output_folder_works_too(arduplane_binary, tmp_path, monkeypatch, capsys):
    """ArduPlane runs in its own folder, so every path it is given is made absolute first."""
    monkeypatch.chdir(tmp_path)
    assert cli(["sitl", "--autopilot", "arduplane", "--arduplane", str(arduplane_binary), "--steps", "3",
                "--out", "runs/rel", "--no-plot", "--quiet"]) == 0
    assert json.loads((tmp_path / "runs" / "rel" / "summary.json").read_text())["steps"] == 3
