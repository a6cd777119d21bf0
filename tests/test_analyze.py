"""``disomp analyze`` on real logs: the ArduPlane SITL fixture against what its README says,
a log with frames taken out, a damaged and a truncated log, and a ``disomp sitl`` run's
tlogs against that run's summary."""

import json
import random
import struct
from pathlib import Path

import pytest

from disomp_mav.analysis.report import analyze_logs
from disomp_mav.mavlink.tlog import read_tlog
from sim_bridge.cli import main

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "arduplane-sitl-mission.tlog"  # its README.md beside it


@pytest.fixture(scope="module")
def fixture_report():
    assert FIXTURE.exists(), f"the ArduPlane fixture is missing: {FIXTURE}"
    return analyze_logs([FIXTURE])


def test_the_arduplane_fixture_reads_as_its_readme_says(fixture_report):
    u = fixture_report["uavs"]["1"]
    assert list(fixture_report["uavs"]) == ["1"] and u["autopilot"] == "MAV_AUTOPILOT_ARDUPILOTMEGA"
    # modes and when they began, in the vehicle's own time (README: 1.8, 22.6, 43.6, 232.1, 257.8, 292.1 s)
    assert [m["mode"] for m in u["modes"]] == ["INITIALISING", "MANUAL", "TAKEOFF", "AUTO", "GUIDED", "AUTO", "RTL"]
    assert [m["t_s"] for m in u["modes"]] == pytest.approx([1.8, 1.8, 22.6, 43.6, 232.1, 257.8, 292.1], abs=0.1)
    # waypoints 1-5 reached at 69.8, 99.6, 163.1, 226.6 and 292.1 s
    reached = {r["seq"]: r["t_s"] for r in u["waypoints_reached"] if r["seq"] > 0}
    assert reached == pytest.approx({1: 69.8, 2: 99.6, 3: 163.1, 4: 226.6, 5: 292.1}, abs=0.1)
    # its clock spans about 353 s (1.8 to 354.6), though the host clock spans 35.5 s at x10
    assert u["log_span_s"] == pytest.approx(354.6 - 1.8, abs=0.2)
    # in the air from the take-off roll (armed at 23.1 s, moving at over 3 m/s a second later) to
    # the end, still flying: mavflighttime.py says 0:33 of host time on this log, 330 s at x10
    assert len(u["flights"]) == 1 and 23.1 < u["flights"][0][0] < 26.0 and u["flights"][0][1] == pytest.approx(354.6, abs=0.1)
    assert u["flight_time_s"] == pytest.approx(330.0, abs=5.0) and u["ranges_over"] == "the air (flights)"
    assert u["in_air_time_s"] is None  # ArduPlane sends no EXTENDED_SYS_STATE
    assert u["clock_s"] == pytest.approx([1.8, 354.6], abs=0.1)
    # its frames span 35.5 s of the host, which the report gives in the vehicle's seconds
    src = fixture_report["logs"][0]["sources"]["1:1"]
    assert src["span_s"] == pytest.approx(354.6 - 1.8, abs=1.0) and src["clock_rate"] == pytest.approx(352.8 / 35.5, rel=0.01)
    assert u["alt_rel_m"][1] == pytest.approx(122.1, abs=0.1) and u["max_bank_deg"] == pytest.approx(60.6, abs=0.1)
    # armed at 23.1 s: the next heartbeat (1 Hz) says so
    assert u["armed_time_s"] == pytest.approx(354.6 - 23.1, abs=1.0)
    assert u["mission_uploads"] == [{"t_s": pytest.approx(22.3, abs=0.1), "count": 6, "items": 6,
                                     "result": "MAV_MISSION_ACCEPTED"}]
    assert [(c["command"], c["result"]) for c in u["commands"]] == [
        ("MAV_CMD_DO_SET_MODE", "MAV_RESULT_ACCEPTED"), ("MAV_CMD_COMPONENT_ARM_DISARM", "MAV_RESULT_ACCEPTED"),
        ("MAV_CMD_DO_SET_MODE", "MAV_RESULT_ACCEPTED"), ("MAV_CMD_DO_REPOSITION", "MAV_RESULT_ACCEPTED"),
        ("MAV_CMD_DO_SET_MODE", "MAV_RESULT_ACCEPTED")]
    assert any("Reached waypoint #3" in s["text"] for s in u["statustext"])
    assert fixture_report["sources"] == {"1:1": {"messages": 42910, "lost": 0}, "255:190": {"messages": 444, "lost": 0}}
    types = fixture_report["logs"][0]["sources"]["1:1"]["types"]
    assert (types["GLOBAL_POSITION_INT"]["count"], types["HEARTBEAT"]["count"], len(types)) == (1412, 361, 41)
    assert fixture_report["logs"][0]["damage"] == []
    assert fixture_report["mission"] == {
        "min_separation_m": None, "min_separation_horizontal_m": None, "source": None,
        "notes": ["no scenario given and no DISOMP_MISSION in the logs: only what the logs alone hold"]}


def _write(records, path):
    with open(path, "wb") as fh:
        for stamp, raw in records:
            fh.write(struct.pack(">Q", stamp) + raw)
    return path


def test_frames_removed_from_a_log_are_counted_lost_per_source(tmp_path):
    records = read_tlog(FIXTURE)
    rng = random.Random(5)
    removed = {"1:1": 0, "255:190": 0}
    kept = []
    for stamp, raw in records:
        src = f"{raw[5]}:{raw[6]}"
        if rng.random() < (0.03 if src == "1:1" else 0.1):
            removed[src] += 1
            continue
        kept.append((stamp, raw))
    report = analyze_logs([_write(kept, tmp_path / "holes.tlog")])
    assert removed["1:1"] > 1000 and removed["255:190"] > 30
    assert {k: v["lost"] for k, v in report["sources"].items()} == removed
    assert {k: v["messages"] for k, v in report["sources"].items()} == {"1:1": 42910 - removed["1:1"],
                                                                       "255:190": 444 - removed["255:190"]}


def test_a_source_silent_for_five_seconds_shows_its_gap_where_it_was(tmp_path):
    records = read_tlog(FIXTURE)
    t0 = records[0][0]
    cut = [(stamp, raw) for stamp, raw in records if f"{raw[5]}:{raw[6]}" == "1:1" and 10e6 <= stamp - t0 < 15e6]
    kept = [r for r in records if not (f"{r[1][5]}:{r[1][6]}" == "1:1" and 10e6 <= r[0] - t0 < 15e6)]
    src = analyze_logs([_write(kept, tmp_path / "silent.tlog")])["logs"][0]["sources"]
    before = max(stamp for stamp, raw in records if f"{raw[5]}:{raw[6]}" == "1:1" and stamp - t0 < 10e6)
    after = min(stamp for stamp, raw in records if f"{raw[5]}:{raw[6]}" == "1:1" and stamp - t0 >= 15e6)
    # 5 s of a source at ~1200 frames/s: the sequence number alone says len(cut) % 256; the
    # rest is the source's rate's estimate, to the nearest count the sequence number allows
    assert src["1:1"]["gaps"] == 1 and src["1:1"]["lost"] % 256 == len(cut) % 256
    assert src["1:1"]["lost"] == pytest.approx(len(cut), abs=256) and src["1:1"]["lost_estimated"] == src["1:1"]["lost"] - len(cut) % 256
    # in the vehicle's seconds: the log was recorded at speed-up ~10
    rate = src["1:1"]["clock_rate"]
    assert rate == pytest.approx(352.8 / 35.5, rel=0.01)
    assert src["1:1"]["longest_gap_s"] == pytest.approx((after - before) / 1e6 * rate, abs=1e-3)
    assert src["1:1"]["longest_gap_from_s"] == pytest.approx((before - t0) / 1e6 * rate, abs=1e-3)
    assert src["255:190"]["gaps"] == 0  # the ground station went on talking


def test_a_damaged_and_truncated_log_is_read_past_the_damage_which_is_reported_with_its_offset(tmp_path):
    records = read_tlog(FIXTURE)
    data = bytearray()
    starts = []
    for stamp, raw in records:
        starts.append(len(data))
        data += struct.pack(">Q", stamp) + raw
    hit = 20000  # overwrite three records in the middle with garbage
    data[starts[hit] + 3:starts[hit + 3] - 2] = bytes(random.Random(1).randrange(256) for _ in range(starts[hit + 3] - 2 - starts[hit] - 3))
    cut = len(data) - 7  # and cut the last record short
    path = tmp_path / "damaged.tlog"
    path.write_bytes(bytes(data[:cut]))
    report = analyze_logs([path])
    log = report["logs"][0]
    corrupt = [d for d in log["damage"] if d["kind"] == "corrupt"]
    truncated = [d for d in log["damage"] if d["kind"] == "truncated"]
    assert len(corrupt) == 1 and corrupt[0]["offset"] == starts[hit] and corrupt[0]["offset"] + corrupt[0]["length"] == starts[hit + 3]
    assert truncated == [{"offset": starts[-1], "length": cut - starts[-1], "kind": "truncated"}]
    assert log["records"] == len(records) - 4  # the three overwritten ones and the cut last one, no other
    assert report["uavs"]["1"]["waypoints_reached"]  # what comes after the damage is read


def test_analyze_writes_the_report_and_tables_and_says_what_it_found(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["analyze", str(FIXTURE), "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    u = report["uavs"]["1"]
    for key in ("flight_time_s", "distance_m", "max_bank_deg", "modes"):
        assert key in u
    assert set(report["mission"]) >= {"min_separation_m", "min_separation_horizontal_m"}
    assert report["sources"]["1:1"] == {"messages": 42910, "lost": 0}
    assert (out / "modes.csv").read_text().splitlines()[1:3] == ["1,1.825,INITIALISING", "1,1.825,MANUAL"]
    said = capsys.readouterr().out
    assert "UAV 1: 330.2 s in the air of 352.7 s of its clock" in said and "INITIALISING -> MANUAL -> TAKEOFF -> AUTO -> GUIDED -> AUTO -> RTL" in said
    page = (out / "report.html").read_text()
    for plot in ("map.png", "bank.png", "loss.png"):
        assert (out / plot).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"alt='{plot}' src='data:image/png;base64," in page  # inline: the page stands alone
    assert "<td>MAV_CMD_DO_REPOSITION</td>" in page and "<td>RTL</td>" in page
    assert main(["analyze", str(tmp_path / "none.tlog"), "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == f"disomp: error: {tmp_path / 'none.tlog'}: no such file"


def test_a_sitl_runs_merged_tlog_holds_every_sender_without_a_gap(tmp_path):
    """Every core numbers its frames as MAVLink senders do, so the router's merged tlog of a
    lockstep run shows each (sysid, compid) with 0 lost."""
    from disomp_mav.scenario import load_scenario
    from sim_bridge.sitl import plan_sitl, run_lockstep

    out = tmp_path / "sitl"
    run_lockstep(plan_sitl(load_scenario("paper-case1"), steps=20, seed=3), out)
    report = analyze_logs([out / "tlogs" / "merged.tlog"])
    assert sorted(report["uavs"]) == ["1", "2", "3"]
    assert {"1:1", "1:191", "2:1", "2:191", "3:1", "3:191", "251:1"} <= set(report["sources"])
    assert {k: v["lost"] for k, v in report["sources"].items()} == {k: 0 for k in report["sources"]}
    assert report["mission"]["min_separation_m"] > 0


# ---------------------------------------------------------------------------- the mission


def _mission_scenario():
    """paper-case4 (three threats) with a third UAV joining at step 8 and UAV 2 lost at step 30."""
    import dataclasses

    from disomp_mav.scenario import Event, UavStart, load_scenario

    sc = load_scenario("paper-case4")
    return dataclasses.replace(sc, uav=sc.uav + (UavStart(id=3, x_m=10000.0, y_m=1500.0, join_step=8),),
                               event=(Event(step=30, uav=2, kind="lost"),))


@pytest.fixture(scope="module")
def sitl_run(tmp_path_factory):
    from sim_bridge.sitl import plan_sitl, run_lockstep, write_sitl

    out = tmp_path_factory.mktemp("sitl") / "run"
    # seed 8: the first whose 40 steps destroy a target (seeds 0-7 destroy none), so that the
    # report's events and targets are compared with some in them
    result = run_lockstep(plan_sitl(_mission_scenario(), steps=40, seed=8), out)
    write_sitl(result, out, plot=False)
    return out, json.loads((out / "summary.json").read_text())


MEASURES = ("coverage", "min_threat_clearance_m", "min_border_clearance_m", "targets_destroyed", "targets_detected",
            "attack_value", "max_turn_deg")


def _agrees(mission: dict, summary: dict) -> None:
    """The stated tolerance: coverage to 1e-6, distances and turns to 0.01 (m or deg), counts
    and events exactly."""
    for key in MEASURES:
        assert mission[key] == pytest.approx(summary[key], abs=1e-6 if key == "coverage" else 0.01), key
    assert mission["min_separation_horizontal_m"] == pytest.approx(summary["min_separation_m"], abs=0.01)
    assert mission["events"] == summary["events"]
    assert [(c["step"], c["coverage"]) for c in mission["coverage_curve"]] == [tuple(c) for c in summary["coverage_curve"]]


def test_a_sitl_runs_tlog_gives_the_runs_own_mission_measures(sitl_run, tmp_path, capsys):
    """The run folder's scenario.toml is found beside tlogs/, and coverage, separation,
    threat clearance and targets agree with summary.json."""
    run, summary = sitl_run
    assert summary["targets_destroyed"] >= 1 and summary["min_threat_clearance_m"] is not None
    out = tmp_path / "report"
    assert main(["analyze", str(run / "tlogs" / "merged.tlog"), "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    m = report["mission"]
    assert m["source"] == "dialect" and m["scenario_from"] == str(run / "scenario.toml") and m["notes"] == []
    _agrees(m, summary)
    assert m["clock"]["steps"] == 40 and m["clock"]["step_s"] == summary["sitl"]["step_s"]
    assert m["window_s"] == [0.0, 40 * summary["sitl"]["step_s"]]
    assert m["min_separation_m"] >= m["min_separation_horizontal_m"] - 0.01  # 3-D: never closer than horizontally
    assert {t["id"] for t in m["threats"]} == {1, 2, 3}
    assert min(t["clearance_m"] for t in m["threats"]) == pytest.approx(summary["min_threat_clearance_m"], abs=0.01)
    said = capsys.readouterr().out
    assert f"coverage {100 * summary['coverage']:.2f}%, {summary['targets_destroyed']} targets destroyed" in said
    page = (out / "report.html").read_text()
    for plot in ("coverage.png", "targets.png"):
        assert f"alt='{plot}' src='data:image/png;base64," in page
    events = (out / "events.csv").read_text().splitlines()
    assert len(events) == 1 + len(summary["events"]) and events[0] == "step,t_s,uav,target,kind"
    assert (out / "coverage.csv").read_text().splitlines()[-1].endswith(f",{summary['coverage']}")


def test_a_lone_tlog_takes_its_scenario_from_the_flag_or_else_from_what_it_says(sitl_run, tmp_path, capsys):
    run, summary = sitl_run
    lone = tmp_path / "flight.tlog"
    lone.write_bytes((run / "tlogs" / "merged.tlog").read_bytes())
    given = analyze_logs([lone], scenario=_mission_scenario(), scenario_as="mine.toml")["mission"]
    assert given["scenario_from"] == "--scenario mine.toml" and given["notes"] == []
    _agrees(given, summary)
    # the built-in paper-case4 has the same name and area but not this run's UAVs and events:
    # the log's fingerprint says so, and the mission is made of what the log holds
    alone = analyze_logs([lone])["mission"]
    assert alone["scenario_from"].startswith("the log") and alone["scenario"] == "paper-case4"
    for key in ("coverage", "min_border_clearance_m", "targets_destroyed", "targets_detected", "max_turn_deg"):
        assert alone[key] == pytest.approx(summary[key], abs=1e-6 if key == "coverage" else 0.01), key
    assert alone["min_separation_horizontal_m"] == pytest.approx(summary["min_separation_m"], abs=0.01)
    assert alone["attack_value"] == 0.0  # target values are not in the log
    full = {t["id"]: t["clearance_m"] for t in given["threats"]}
    assert alone["threats"] and all(t["clearance_m"] == pytest.approx(full[t["id"]], abs=0.01) for t in alone["threats"])
    from disomp_mav.scenario import load_scenario

    other = analyze_logs([lone], scenario=load_scenario("paper-case4"), scenario_as="paper-case4")["mission"]
    assert other["notes"] == ["--scenario paper-case4: its UAVs, targets, threats or events differ from the flown "
                              "mission's ('paper-case4'); measured with the scenario given"]
    small = tmp_path / "small.toml"
    small.write_text('name = "small"\n[area]\nwidth_m = 5000.0\nheight_m = 5000.0\n[[uav]]\nid = 1\n')
    assert main(["analyze", str(lone), "--scenario", str(small), "--out", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err.strip() == (f"disomp: error: --scenario {small}: not the logs' mission ('paper-case4'): "
                                               "its width is 5000, the log's mission has 20000")


def test_a_log_without_the_dialect_is_measured_over_a_given_scenario_in_its_vehicles_seconds():
    """The ArduPlane fixture (SITL at speed-up ~10) over ``paper``, whose area holds its home:
    the whole log is the mission, on the vehicle's clock rate, a step every d flown."""
    from disomp_mav.scenario import load_scenario

    sc = load_scenario("paper")
    report = analyze_logs([FIXTURE], scenario=sc, scenario_as="paper")
    m = report["mission"]
    assert m["source"] == "scenario" and m["targets_destroyed"] is None and m["events"] is None
    assert m["clock"]["log_rate"] == pytest.approx(352.7 / 35.5, rel=0.02)
    first_fix_s = report["uavs"]["1"]["log_span_s"] - m["window_s"][1]
    assert 0.0 <= first_fix_s < 10.0  # the window is the flight from its first fix, in vehicle seconds
    steps = m["coverage_curve"][-1]["step"]
    assert steps == int(report["uavs"]["1"]["distance_m"] // sc.uav_model.step_m)  # one step per d flown
    assert 0.0 < m["coverage"] == m["coverage_curve"][-1]["coverage"]
    assert m["min_border_clearance_m"] < 0  # it flew out of the area's south-west corner


def test_a_vehicle_that_reboots_inside_a_log_counts_the_flight_of_both_boots(tmp_path):
    records = read_tlog(FIXTURE)
    span = records[-1][0] - records[0][0]
    twice = records + [(stamp + span + 1_000_000, raw) for stamp, raw in records]
    u = analyze_logs([_write(twice, tmp_path / "twice.tlog")])["uavs"]["1"]
    assert u["reboots"] == 1
    assert u["log_span_s"] == pytest.approx(2 * 352.7, abs=0.2)
    assert u["flight_time_s"] == pytest.approx(2 * u["flights"][0][1] - 2 * u["flights"][0][0], abs=1.0)


def test_a_hostile_mission_message_is_refused_in_one_line(tmp_path):
    """A DISOMP_MISSION asking for a grid of 10^12 cells is refused as a scenario file would
    be, and one whose clock is NaN, or would count billions of steps, is no mission at all."""
    from disomp_mav import dialect
    from disomp_mav.analysis.mission import AnalysisError
    from disomp_mav.mavlink.framing import pack

    D = dialect.load()
    mav = D.MAVLink(None, srcSystem=251, srcComponent=1)
    base = 1_767_225_600_000_000

    def log(name, **over):
        f = dict(step0_s=7.0, step_s=8.0, steps=10, lat=-353632610, lon=1491652300, width_m=1e6, height_m=1e6,
                 cell_m=1.0, detect_radius_m=300.0, fingerprint=0, scenario=b"hostile")
        f.update(over)
        raws = [pack(mav.disomp_mission_encode(k * 1000, **f), mav) for k in range(3)]
        return _write([(base + k * 1_000_000, raw) for k, raw in enumerate(raws)], tmp_path / name)

    with pytest.raises(AnalysisError) as err:
        analyze_logs([log("huge.tlog")])
    assert "\n" not in str(err.value) and "area.cell_m" in str(err.value) and "over the budget" in str(err.value)
    # a clock 10^7 s before its telemetry: the mission's grid would not fit in memory
    far = dict(step0_s=-3.0e7, step_s=8.0, steps=10, lat=-353632610, lon=1491652300, width_m=20000.0, height_m=20000.0,
               cell_m=20.0, detect_radius_m=600.0, fingerprint=0, scenario=b"far")
    uav = D.MAVLink(None, srcSystem=1, srcComponent=1)
    planner = D.MAVLink(None, srcSystem=1, srcComponent=191)
    raws = [pack(mav.disomp_mission_encode(0, **far), mav),
            pack(uav.global_position_int_encode(1000, -353600000, 1491700000, 600000, 100000, 0, 0, 0, 0), uav),
            pack(planner.disomp_step_intent_encode(1000, -353600000, 1491700000, 0.0, 0), planner)]
    with pytest.raises(AnalysisError, match="does not fit its telemetry"):
        analyze_logs([_write([(base + k * 1_000_000, raw) for k, raw in enumerate(raws)], tmp_path / "far.tlog")])
    for name, over in (("nan.tlog", {"step_s": float("nan")}), ("long.tlog", {"steps": 4_000_000_000}),
                       ("instant.tlog", {"step_s": 1e-300})):
        report = analyze_logs([log(name, **over)])
        assert report["mission"]["source"] is None, name
        assert report["mission"]["notes"][0] == "3 DISOMP_MISSION messages ignored: their clock is out of range"
