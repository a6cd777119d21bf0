"""Lockstep SITL: the planner agents fly JSBSim vehicles over MAVLink through the router core,
and every invariant of the planner holds in the vehicles' telemetry."""

import dataclasses
import json
import math

import pytest

from disomp_mav.scenario import Event, load_scenario
from sim_bridge.sitl import plan_sitl, run_lockstep, write_sitl

TURN_TOLERANCE_DEG = 5.0  # the heading change per step may pass phi_max by this (closed-loop tracking)
BANK_TOLERANCE_DEG = 2.0


def _check(plan, result):
    """Every planner invariant, in what the vehicles flew."""
    s = result.run.summary
    sc = plan.scenario
    m = sc.uav_model
    if sc.threat:
        assert s["min_threat_clearance_m"] >= 0.0, "a UAV flew into a threat"
    if len(plan.uavs) > 1:
        assert s["min_separation_m"] >= m.min_separation_m
    assert s["min_border_clearance_m"] >= 0.0, "a UAV left the area"
    assert s["max_turn_deg"] <= m.max_turn_deg + TURN_TOLERANCE_DEG
    for uav, bank in result.truth_max_bank_deg.items():
        assert bank <= plan.roll_limit_deg + BANK_TOLERANCE_DEG, f"UAV {uav} banked {bank:.1f} deg"
    for uav, v in s["sitl"]["vehicles"].items():
        assert v["max_bank_deg"] <= plan.roll_limit_deg + BANK_TOLERANCE_DEG  # and in its telemetry
        assert v["modes"][-1] == 15, f"UAV {uav} ended in mode {v['modes'][-1]}, not GUIDED"


PAPER_STEPS = 250   # the paper's mission flown long: 2000 s of flight


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    plan = plan_sitl(load_scenario("paper"), steps=PAPER_STEPS, seed=0)
    result = run_lockstep(plan, out)
    write_sitl(result, out)
    return plan, result, out


def test_a_long_paper_mission_keeps_every_invariant_in_the_telemetry(paper):
    plan, result, out = paper
    _check(plan, result)
    s = result.run.summary
    assert (s["scenario"], s["planner"], s["seed"], s["steps"], s["kind"], s["mode"]) == ("paper", "disomp", 0, PAPER_STEPS, "sitl", "lockstep")
    # every step of both UAVs was decided, on their own vehicle, in GUIDED
    assert sorted((d["uav"], d["step"]) for d in result.decisions) == [(u, k) for u in (1, 2) for k in range(PAPER_STEPS)]
    assert s["targets_destroyed"] >= 1 and s["coverage"] > 0.2
    assert s["sitl"]["step_s"] == 8.0 and s["sim_time_s"] == 8.0 * PAPER_STEPS


def test_the_outputs_of_a_run(paper):
    plan, result, out = paper
    s = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "planner", "seed", "steps", "targets_destroyed", "attack_value", "coverage", "events",
                "min_separation_m", "min_threat_clearance_m", "max_turn_deg", "decision_ms", "sim_time_s", "wall_s"):
        assert key in s
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert rows[0] == "step,t_s,uav,x_m,y_m,heading_deg" and len(rows) == 1 + 2 * (PAPER_STEPS + 1)
    first = dict(zip(rows[0].split(","), rows[1].split(",")))
    assert (first["step"], first["t_s"]) == ("0", "0.000")
    assert rows[-1].startswith(f"{PAPER_STEPS},{8.0 * PAPER_STEPS:.3f},2,")
    png = (out / "mission.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    tlogs = {p.name for p in (out / "tlogs").glob("*.tlog")}
    assert {"merged.tlog", "vehicle1.tlog", "planner1.tlog", "camera1.tlog", "world.tlog"} <= tlogs
    assert "UAV 1: taking -> flying" in (out / "sitl.log").read_text()
    # the events of the summary are the world's, dated by step
    destroyed = [e for e in s["events"] if e["kind"] == "destroyed"]
    assert len(destroyed) == s["targets_destroyed"] == len(result.recorder.destructions)
    for e in destroyed:
        assert e["step"] == math.ceil(e["t_s"] / 8.0 - 1e-9)


def test_every_csv_and_the_worlds_telemetry_share_one_clock(paper):
    """``t_s`` is simulated seconds from step 0's start everywhere (the summary says so): step k at
    k x step_s in trajectory.csv and targets.csv, each decision a little before its step starts,
    and each target, at the t_s of a camera report the world sent, where targets.csv has it
    (the way from one step's row to the next)."""
    import csv

    from disomp_mav import dialect
    from disomp_mav.geodesy import LocalFrame
    from disomp_mav.mavlink.tlog import iter_tlog

    plan, result, out = paper
    s = json.loads((out / "summary.json").read_text())
    step_s = s["time"]["step_s"]
    assert step_s == plan.clock.step_s == 8.0 and "from the start of step 0" in s["time"]["t_s"]

    def rows(name):
        with open(out / name) as f:
            return list(csv.DictReader(f))

    for name in ("trajectory.csv", "targets.csv"):
        assert all(float(r["t_s"]) == pytest.approx(int(r["step"]) * step_s) for r in rows(name)), name
    decided = rows("decisions.csv")
    assert len(decided) == 2 * PAPER_STEPS
    for r in decided:
        k, t, pose_t = int(r["step"]), float(r["t_s"]), float(r["pose_t_s"])
        assert (k - 1) * step_s < t <= k * step_s and pose_t <= t, r
    at = {(int(r["target"]), int(r["step"])): (float(r["x_m"]), float(r["y_m"])) for r in rows("targets.csv")}
    sc = plan.flown
    frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
    reach = sc.target_model.speed_mps * sc.uav_model.step_s   # how far a target goes in a step
    D = dialect.load()
    rx = D.MAVLink(None)
    checked = 0
    for uav in (1, 2):
        for _, fr in iter_tlog(out / "tlogs" / f"camera{uav}.tlog"):
            if fr.msgid != D.MAVLINK_MSG_ID_DISOMP_TARGET_REPORT:
                continue
            m = rx.decode(bytearray(fr.raw))
            t = m.time_boot_ms / 1000.0 - s["sitl"]["t0_s"]
            k = math.floor(t / step_s + 1e-9)
            f = t / step_s - k
            a = at[(m.target_id, k)]
            b = at.get((m.target_id, k + 1), a)
            if min(a[0], a[1], sc.area.width_m - a[0], sc.area.height_m - a[1]) < reach:
                continue   # it may turn back off the border within the step: not a straight line
            want = (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
            got = frame.to_local(m.lat / 1e7, m.lon / 1e7)
            assert math.dist(got, want) < 0.5, (uav, m.target_id, t, got, want)
            checked += 1
    assert checked > 50


def test_a_tlog_reads_back_with_pymavlink(paper):
    from pymavlink import mavutil

    _, result, out = paper
    m = mavutil.mavlink_connection(str(out / "tlogs" / "vehicle1.tlog"))
    kinds = {}
    while (msg := m.recv_match()) is not None:
        kinds[msg.get_type()] = kinds.get(msg.get_type(), 0) + 1
    flown_s = 8.0 * PAPER_STEPS
    assert kinds.get("GLOBAL_POSITION_INT", 0) > flown_s * 3 and kinds.get("HEARTBEAT", 0) >= flown_s
    assert "BAD_DATA" not in kinds


def test_threats_are_never_entered():
    plan = plan_sitl(load_scenario("paper-case4"), steps=250, seed=1)
    result = run_lockstep(plan)
    _check(plan, result)
    assert result.run.summary["min_threat_clearance_m"] is not None


def _strip(s):
    s = json.loads(json.dumps(s))
    s.pop("decision_ms")
    s.pop("wall_s")
    return s


def test_the_same_seed_gives_the_same_summary():
    sc = load_scenario("paper-case3")  # random target motion: the seed matters
    a = run_lockstep(plan_sitl(sc, steps=30, seed=4)).run.summary
    b = run_lockstep(plan_sitl(sc, steps=30, seed=4)).run.summary
    c = run_lockstep(plan_sitl(sc, steps=30, seed=5)).run.summary
    assert _strip(a) == _strip(b)
    assert _strip(a) != _strip(c)


def test_a_tlog_that_cannot_be_written_is_said_once_and_the_run_flies_on(tmp_path, capsys):
    from sim_bridge.cli import main

    out = tmp_path / "run"
    (out / "tlogs").mkdir(parents=True)
    (out / "tlogs" / "vehicle1.tlog").symlink_to("/dev/full")  # every write: No space left on device
    assert main(["sitl", "--scenario", "paper", "--steps", "20", "--seed", "4", "--out", str(out), "--no-plot", "--quiet"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("disomp sitl: warning: tlog ") and "vehicle1.tlog" in err[0], err
    assert "No space left on device" in err[0]
    said = (out / "sitl.log").read_text()
    assert said.count("vehicle1.tlog") == 1
    flown = json.loads((out / "summary.json").read_text())
    clean = run_lockstep(plan_sitl(load_scenario("paper"), steps=20, seed=4)).run.summary
    assert (flown["coverage"], flown["targets_destroyed"], flown["comm"]) == (clean["coverage"], clean["targets_destroyed"], clean["comm"])


def test_a_third_uav_joins_at_step_172():
    plan = plan_sitl(load_scenario("paper-case2"), steps=180, seed=0)
    result = run_lockstep(plan)
    _check(plan, result)
    steps = {}
    for r in result.run.trajectory:
        steps.setdefault(r.uav, []).append(r.step)
    assert steps[1] == list(range(181)) and steps[3] == list(range(172, 181))
    assert min(d["step"] for d in result.decisions if d["uav"] == 3) == 172
    first = next(r for r in result.run.trajectory if r.uav == 3)
    assert math.hypot(first.x_m - 14000.0, first.y_m - 12000.0) < 60.0  # at its start point when its first step starts


def test_a_lost_uav_stops_and_the_others_carry_on():
    sc = load_scenario("paper-case1")
    sc = dataclasses.replace(sc, event=(Event(step=30, uav=2, kind="lost"),))
    plan = plan_sitl(sc, steps=50, seed=0)
    result = run_lockstep(plan)
    _check(plan, result)
    last = {}
    for r in result.run.trajectory:
        last[r.uav] = max(last.get(r.uav, 0), r.step)
    assert last == {1: 50, 2: 30, 3: 50}
    assert max(d["step"] for d in result.decisions if d["uav"] == 2) == 29
    assert "UAV 2: lost at step 30 (vehicle stopped)" in [text for _, text in result.notes]
    # its telemetry stops with it
    assert result.recorder.uavs[2].t_s[-1] <= plan.clock.time_of(30) + 0.01


def test_late_reports_are_predicted_by_eq14():
    """With 2 steps of latency between UAVs, each agent's view of the other is at least 2
    steps old, and the neighbour it plans with is that report moved on by Eq. 14."""
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, comm=dataclasses.replace(sc.comm, delay_steps=2))
    plan = plan_sitl(sc, steps=30, seed=0)
    seen = []

    def watch(now, nodes):
        link = nodes[1].agent
        if link.decisions and link.decisions[-1]["step"] == 29 and not seen:
            seen.append((link.last_neighbours, dict(link.agent.neighbours._latest)))

    result = run_lockstep(plan, on_tick=watch)
    (nbs, latest), = seen
    (nb,) = nbs
    r = latest[2]
    age = 29 - r.step
    assert age >= 2.0
    h = math.radians(r.heading_deg)
    d = plan.flown.uav_model.step_m
    assert nb.age_steps == pytest.approx(age)
    assert (nb.x_m, nb.y_m) == pytest.approx((r.x_m + age * d * math.cos(h), r.y_m + age * d * math.sin(h)))
    _check(plan, result)


def test_the_c172x_flies_the_mission_within_its_bank_limit():
    plan = plan_sitl(load_scenario("paper"), steps=80, seed=2, airframe="c172x")
    assert plan.clock.step_s == 4.0 and plan.roll_limit_deg == pytest.approx(39.9, abs=0.1)
    result = run_lockstep(plan)
    _check(plan, result)


@pytest.mark.parametrize("airframe,step_s,target_mps,roll_deg,turn_deg", [
    ("disomp_uav", 8.0, 2.5, 12.336, 40.136),
    ("c172x", 4.0, 5.0, 39.862, 38.24),
])
def test_the_physical_mapping_of_paper(airframe, step_s, target_mps, roll_deg, turn_deg):
    """docs/sitl.md's table: a step is d / V, targets keep 20 m per step, the roll limit is
    bank_limit_for_turn(d, phi_max, V), and the planner plans with the turn that bank flies."""
    plan = plan_sitl(load_scenario("paper"), airframe=airframe)
    m = plan.flown.uav_model
    assert (plan.clock.step_s, m.step_m) == (step_s, 200.0)
    assert plan.flown.target_model.speed_mps * step_s == pytest.approx(20.0)
    assert plan.roll_limit_deg == pytest.approx(roll_deg, abs=1e-3)
    assert m.max_turn_deg == pytest.approx(turn_deg, abs=1e-3) and m.track_margin_m == 100.0
    # the scenario itself is untouched
    assert plan.scenario.uav_model.max_turn_deg == 45.0 and plan.scenario.uav_model.step_s == 1.0
