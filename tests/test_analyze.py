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
    assert u["flight_time_s"] == pytest.approx(354.6 - 1.8, abs=0.2)
    assert u["clock_s"] == pytest.approx([1.8, 354.6], abs=0.1)
    assert fixture_report["logs"][0]["sources"]["1:1"]["span_s"] == pytest.approx(35.5, abs=0.5)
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
    assert fixture_report["mission"] == {"min_separation_m": None, "min_separation_horizontal_m": None}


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
    assert "UAV 1: 352.7 s of its clock" in said and "INITIALISING -> MANUAL -> TAKEOFF -> AUTO -> GUIDED -> AUTO -> RTL" in said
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
