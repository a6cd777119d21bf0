"""Realtime SITL and ``disomp fly``: real processes on 127.0.0.1 UDP, a real MAVSDK client on
the ground-station port, and nothing left running afterwards, whatever happens."""

import json
import math
import os
import signal
import subprocess
import sys
import time

from conftest import alive, children_of, ctrl_c_works, wait_for, with_site
from mavsdk import ComponentType, Configuration, Mavsdk

from disomp_mav.physical import flown_at
from disomp_mav.scenario import load_scenario
from vehicles.autopilot import bank_limit_for_turn

DISOMP = [sys.executable, "-m", "sim_bridge.cli"]


def _launch(out, *extra, steps=40):
    return subprocess.Popen([*DISOMP, "sitl", "--realtime", "--speedup", "20", "--steps", str(steps), "--out", str(out),
                             "--gcs", "udpin:127.0.0.1:0", "--quiet", *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=ctrl_c_works)


def _check_summary(s, steps, mode="realtime", uavs=(1, 2)):
    sc = load_scenario("paper")
    assert s["mode"] == mode and s["steps"] == steps
    assert s["min_separation_m"] >= sc.uav_model.min_separation_m
    assert s["min_border_clearance_m"] >= 0.0
    assert s["max_turn_deg"] <= sc.uav_model.max_turn_deg + 5.0
    for uav in uavs:
        v = s["sitl"]["vehicles"][str(uav)]
        assert v["max_bank_deg"] <= s["sitl"]["roll_limit_deg"] + 2.0 and v["modes"][-1] == 15


def test_a_realtime_run_at_speedup_20_is_watched_by_mavsdk(tmp_path):
    out = tmp_path / "rt"
    proc = _launch(out, steps=24)
    m = None
    try:
        kids = wait_for(lambda: len(children_of(proc.pid)) == 6 and children_of(proc.pid), 30.0, "router, world, 2 vehicles, 2 agents")
        ports = wait_for(lambda: (out / "ports.json").exists() and json.loads((out / "ports.json").read_text()), 30.0, "ports.json")
        m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        m.add_any_connection(f"udpout://127.0.0.1:{ports['gcs']}")
        seen = wait_for(lambda: {s.get_system_id() for s in m.get_systems() if s.has_autopilot()} >= {1, 2} and
                        {s.get_system_id() for s in m.get_systems()}, 30.0, "MAVSDK to see both vehicles")
        assert {1, 2} <= seen
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if m is not None:
            m.destroy()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    s = json.loads((out / "summary.json").read_text())
    _check_summary(s, 24)
    assert s["sitl"]["decisions"] == 48
    assert [p for p in ("router.log", "world.log", "vehicle1.log", "vehicle2.log", "agent1.log", "agent2.log")
            if (out / "logs" / p).stat().st_size == 0] == []
    assert alive(kids) == []


def test_a_process_that_dies_stops_the_run_and_says_which(tmp_path):
    out = tmp_path / "rt"
    proc = _launch(out, steps=300)
    try:
        kids = wait_for(lambda: len(children_of(proc.pid)) == 6 and children_of(proc.pid), 30.0, "every process")
        (victim,) = [pid for pid, cmd in kids.items() if " vehicle " in cmd and "--sysid 2 " in cmd]
        time.sleep(1.0)
        os.kill(victim, signal.SIGKILL)
        _, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 2
    assert "the vehicle2 process ended" in stderr and "vehicle2.log" in stderr and "Traceback" not in stderr
    assert alive(kids) == []


def test_ctrl_c_stops_every_process(tmp_path):
    out = tmp_path / "rt"
    proc = _launch(out, steps=300)
    try:
        kids = wait_for(lambda: len(children_of(proc.pid)) == 6 and children_of(proc.pid), 30.0, "every process")
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130 and "interrupted" in stderr and "Traceback" not in stderr
    assert alive(kids) == []


def test_a_killed_launcher_takes_its_processes_with_it(tmp_path):
    out = tmp_path / "rt"
    proc = _launch(out, steps=300)
    try:
        kids = wait_for(lambda: len(children_of(proc.pid)) == 6 and children_of(proc.pid), 30.0, "every process")
        proc.kill()  # SIGKILL: no chance to clean up; the kernel's parent-death signal does it
        proc.wait(10)
        wait_for(lambda: alive(kids) == [], 10.0, "the children to die with their parent")
    finally:
        if proc.poll() is None:
            proc.kill()


def test_fly_flies_two_vehicles_started_by_hand(tmp_path, paper_home, planner_site):
    """Two ``disomp vehicle`` processes, each waiting on a port of its own; ``disomp fly``
    takes them over (they are armed and flying) and flies the mission, with the planner of
    docs/planners.md installed as a plug-in."""
    sc = load_scenario("paper")
    flown = flown_at(sc, 25.0)
    roll = bank_limit_for_turn(flown.uav_model.step_m, sc.uav_model.max_turn_deg, 25.0)
    vehicles, ports = [], {}
    fly = None
    try:
        for u in sc.uav:
            lat, lon, alt = paper_home(u.x_m, u.y_m)
            p = subprocess.Popen([*DISOMP, "vehicle", "--sysid", str(u.id), f"--home={lat},{lon},{alt}", "--heading-deg", "90",
                                  "--connect", "udpin:127.0.0.1:0", "--speedup", "20", "--param", f"ROLL_LIMIT_DEG={roll}"],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            vehicles.append(p)
            banner = p.stdout.readline()
            ports[u.id] = int(banner.split("MAVLink on udpin:127.0.0.1:")[1].split(",")[0])
        out = tmp_path / "fly"
        fly = subprocess.run([*DISOMP, "fly", "--scenario", "paper", "--steps", "20", "--speedup", "20", "--out", str(out),
                              "--planner", "least-seen",
                              *[a for i, port in ports.items() for a in ("--connect", f"{i}=udpout:127.0.0.1:{port}")]],
                             capture_output=True, text=True, timeout=120, env=with_site(planner_site))
    finally:
        for p in vehicles:
            p.terminate()
        for p in vehicles:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
    assert fly.returncode == 0, fly.stderr
    assert "UAV 1: taking -> flying" in fly.stdout and "UAV 2: taking -> flying" in fly.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["planner"] == "least-seen" and s["sitl"]["decisions"] == 40
    _check_summary(s, 20, mode="fly")
    rows = [r.split(",") for r in (out / "trajectory.csv").read_text().splitlines()[1:]]
    start = {int(r[2]): (float(r[3]), float(r[4])) for r in rows if r[0] == "0"}
    # they were circling their homes (LOITER, radius about 300 m at this bank limit) when fly took
    # them over, and flew the mission on from there
    assert math.hypot(start[1][0] - 8000.0, start[1][1] - 12000.0) < 1000.0
    assert math.hypot(start[2][0] - 8000.0, start[2][1] - 8000.0) < 1000.0


def test_a_uav_lost_in_realtime_has_its_processes_killed_and_the_run_completes(tmp_path):
    scen = tmp_path / "lost.toml"
    scen.write_text('base = "paper"\n[[event]]\nstep = 10\nuav = 2\nkind = "lost"\n')
    out = tmp_path / "rt"
    proc = subprocess.Popen([*DISOMP, "sitl", "--realtime", "--speedup", "20", "--steps", "20", "--scenario", str(scen),
                             "--out", str(out), "--gcs", "udpin:127.0.0.1:0", "--quiet", "--no-plot"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # every child started and past its exec (a child still forking shows its parent's command line)
        kids = wait_for(lambda: (k := children_of(proc.pid)) and len(k) == 6
                        and sum("--sysid 2 " in cmd for cmd in k.values()) == 2 and k, 30.0, "every process")
        uav2 = [pid for pid, cmd in kids.items() if "--sysid 2 " in cmd]
        wait_for(lambda: alive(uav2) == [], 60.0, "UAV 2's vehicle and agent to be killed at step 10")
        assert proc.poll() is None  # the others carry on
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, stderr
    s = json.loads((out / "summary.json").read_text())
    decided = {}
    for line in (out / "decisions.csv").read_text().splitlines()[1:]:
        uav, step = line.split(",")[:2]
        decided.setdefault(int(uav), []).append(int(step))
    assert decided[1] == list(range(20)) and decided[2] == list(range(10))
    last = {}
    for r in (out / "trajectory.csv").read_text().splitlines()[1:]:
        step, _, uav = r.split(",")[:3]
        last[int(uav)] = max(last.get(int(uav), 0), int(step))
    assert last == {1: 20, 2: 10}
    assert s["min_border_clearance_m"] >= 0.0 and alive(kids) == []
