"""``disomp analyze`` on logs the project did not write: the real ArduPlane's DataFlash logs and
a ground station's tlogs (tests/fixtures/arduplane-logs, recorded by
tests/fixtures/record_arduplane_logs.py), held to what pymavlink's own tools say of the same
files; files of no log kind refused in one line; hostile DataFlash logs and tlogs."""

import math
import re
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from disomp_mav.analysis.formats import LogFormatError, sniff
from disomp_mav.analysis.report import analyze_logs
from sim_bridge.cli import main

HERE = Path(__file__).parent / "fixtures"
LOGS = HERE / "arduplane-logs"
BIN = [LOGS / "arduplane-uav1.BIN", LOGS / "arduplane-uav2.BIN"]
TLOG = [LOGS / "arduplane-uav1.tlog", LOGS / "arduplane-uav2.tlog"]
X10 = LOGS / "arduplane-x10.tlog"   # both aircraft in one ground station's tlog, at speed-up 10


def _tool(name: str, *args) -> str:
    """A pymavlink tool's output on the fixtures (the independent reading)."""
    return subprocess.run([sys.executable, "-m", f"pymavlink.tools.{name}", *map(str, args)], capture_output=True,
                          text=True, timeout=300, check=True).stdout


def _dump_counts(path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for line in _tool("mavlogdump", path).splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[2] != "BAD_DATA":
            counts[parts[2]] = counts.get(parts[2], 0) + 1
    return counts


def _flight_time_s(path) -> int:
    m = re.search(r"Total time in air: (\d+):(\d\d)", _tool("mavflighttime", path))
    return int(m.group(1)) * 60 + int(m.group(2))


@pytest.fixture(scope="module")
def both_bins():
    return analyze_logs(BIN)


@pytest.mark.parametrize("path", BIN + TLOG + [X10], ids=lambda p: p.name)
def test_message_counts_are_what_mavlogdump_counts(path):
    report = analyze_logs([path])
    log = report["logs"][0]
    if log["format"] == "tlog":
        got: dict[str, int] = {}
        for src in log["sources"].values():
            for kind, v in src["types"].items():
                got[kind] = got.get(kind, 0) + v["count"]
    else:
        got = log["types"]
    assert got == _dump_counts(path)


@pytest.mark.parametrize("path", BIN + TLOG, ids=lambda p: p.name)
def test_flight_time_is_within_2_s_of_mavflighttime(path):
    u = next(iter(analyze_logs([path])["uavs"].values()))
    # mavflighttime.py counts whole seconds (it goes through time.localtime) on the GPS clock of
    # a DataFlash log and the host clock of a tlog, one and the same at speed-up 1
    assert abs(u["flight_time_s"] - _flight_time_s(path)) <= 2.0
    assert u["flight_time_s"] < u["armed_time_s"] < u["log_span_s"]  # on the ground armed, and before arming


@pytest.mark.parametrize("path", BIN, ids=lambda p: p.name)
def test_modes_and_their_times_are_the_logs_mode_records(path):
    from pymavlink import mavutil

    names = mavutil.mode_mapping_bynumber(mavutil.mavlink.MAV_TYPE_FIXED_WING)
    records = [(int(m.group(1)) / 1e6, names[int(m.group(2))])
               for m in re.finditer(r"MODE \{TimeUS : (\d+), Mode : \d+, ModeNum : (\d+)", _tool("mavlogdump", "--types",
                                                                                               "MODE", path))]
    expected = [records[0]] + [r for prev, r in zip(records, records[1:]) if r[1] != prev[1]]  # a change of mode each
    u = next(iter(analyze_logs([path])["uavs"].values()))
    assert [(m["t_s"], m["mode"]) for m in u["modes"]] == [(pytest.approx(t, abs=1e-3), n) for t, n in expected]
    assert [m["mode"] for m in u["modes"]] == ["MANUAL", "TAKEOFF", "AUTO", "RTL"]


def test_a_tlog_reads_the_same_flight_as_its_dataflash_log():
    t = analyze_logs([TLOG[0]])["uavs"]["1"]
    b = analyze_logs([BIN[0]])["uavs"]["1"]
    assert [m["mode"] for m in t["modes"] if m["mode"] != "INITIALISING"] == [m["mode"] for m in b["modes"]]
    # a tlog dates a change by the vehicle's clock reading last heard before the heartbeat that
    # says it (heartbeats at 1 Hz, clock readings at 2 Hz)
    for mt, mb in zip([m for m in t["modes"] if m["mode"] != "INITIALISING"], b["modes"]):
        assert abs(mt["t_s"] - mb["t_s"]) < 1.5
    assert [w["seq"] for w in t["waypoints_reached"]] == [w["seq"] for w in b["waypoints_reached"]] == [1, 2]
    assert t["max_bank_deg"] == pytest.approx(b["max_bank_deg"], abs=2.0)
    assert t["distance_m"] == pytest.approx(b["distance_m"], rel=0.02)


def test_the_dataflash_report_has_parameters_faults_ekf_and_mission(both_bins):
    u1, u2 = both_bins["uavs"]["1"], both_bins["uavs"]["2"]
    for u in (u1, u2):
        assert u["clock"] == "TimeUS" and u["parameters"] > 1000 and u["bank_limit_deg"] == 65.0
        assert [e["event"] for e in u["events"]] == ["SET_HOME", "ARMED"]
        assert u["ekf"]["source"] == "XKF4" and u["ekf"]["samples"] > 1000
        assert max(u["ekf"]["max_test_ratio"].values()) < 1.0  # a healthy filter
        assert [i["seq"] for i in u["mission_items"]] == [0, 1, 2]  # home and the two waypoints
        # its in-air flag: from the take-off run to the end, a little longer than armed-and-moving
        assert u["in_air_time_s"] == pytest.approx(u["flight_time_s"], abs=2.0)
        assert u["ranges_over"] == "the air (the autopilot's in-air flag)"
    assert u1["alt_rel_m"][1] == pytest.approx(100.0, abs=5.0) and u2["alt_rel_m"][1] == pytest.approx(150.0, abs=5.0)
    assert both_bins["logs"][0]["vehicle"].startswith("ArduPlane V4.8")


def test_the_closest_approach_of_two_dataflash_logs_is_their_own_fixes_on_the_gps_clock(both_bins):
    said = subprocess.run([sys.executable, str(HERE / "closest_approach.py"), *map(str, BIN)], capture_output=True,
                          text=True, timeout=120, check=True).stdout
    truth = float(re.search(r"closest approach ([\d.]+) m 3-D", said).group(1))
    assert both_bins["mission"]["min_separation_m"] == pytest.approx(truth, abs=2.0)
    assert 45.0 < truth < 60.0  # head on, 50 m apart in altitude


# ---------------------------------------------------------------------------- not logs


@pytest.mark.parametrize("content, words", [
    (b"", "an empty file, no log"),
    (b"hello, this is, a text\nfile\n", "a CSV text"),
    (b"just some words\n", "a text file"),
    (b'{"json": true}', "a JSON text"),
    (b"\x89PNG\r\n\x1a\n" + bytes(100), "a PNG image"),
    (b"\x1f\x8b\x08" + bytes(100), "gzip-compressed data"),
    (bytes(range(0xA0)) * 30, "no tlog record, DataFlash or ULog header"),  # no byte of a frame's or record's magic
], ids=["empty", "csv", "text", "json", "png", "gzip", "binary"])
def test_a_file_of_no_log_kind_is_refused_in_one_line(tmp_path, capsys, content, words):
    p = tmp_path / "what.log"
    p.write_bytes(content)
    with pytest.raises(LogFormatError, match=re.escape(words)):
        sniff(p)
    assert main(["analyze", str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and "Traceback" not in err[0]


def test_a_run_folder_given_for_a_log_says_where_its_log_is(tmp_path, capsys):
    (tmp_path / "run" / "tlogs").mkdir(parents=True)
    (tmp_path / "run" / "tlogs" / "merged.tlog").write_bytes(TLOG[0].read_bytes()[:1000])
    assert main(["analyze", str(tmp_path / "run"), "--out", str(tmp_path / "out")]) == 2
    assert "a run folder; its log is" in capsys.readouterr().err


@pytest.mark.parametrize("path, kind", [(BIN[0], "dataflash"), (TLOG[0], "tlog")], ids=["bin", "tlog"])
def test_the_kind_is_read_from_the_content_not_the_name(tmp_path, path, kind):
    p = tmp_path / "renamed.ulg"
    p.write_bytes(path.read_bytes()[:50_000])
    assert sniff(p) == kind


# ---------------------------------------------------------------------------- hostile


_HEAD = {kind: path.read_bytes()[:120_000] for kind, path in (("bin", BIN[0]), ("tlog", TLOG[0]))}


def _damage(data: bytes, cuts) -> bytes:
    b = bytearray(data)
    for op, at, n, byte in cuts:
        at %= max(1, len(b))
        if op == "overwrite":
            b[at:at + n] = bytes([byte]) * min(n, len(b) - at)
        elif op == "insert":
            b[at:at] = bytes([byte]) * n
        elif op == "cut":
            del b[at:at + n]
        else:  # truncate
            del b[at:]
    return bytes(b)


_CUTS = st.lists(st.tuples(st.sampled_from(["overwrite", "insert", "cut", "truncate"]), st.integers(0, 10**6),
                           st.integers(1, 3000), st.integers(0, 255)), max_size=6)


@pytest.fixture(scope="module")
def heads(tmp_path_factory):
    text = tmp_path_factory.mktemp("text") / "00000001.log"
    _as_text_log(BIN[0], text)
    return {**_HEAD, "log": text.read_bytes()[:120_000]}


@pytest.mark.parametrize("kind", ["bin", "log", "tlog"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=_CUTS)
def test_a_damaged_log_gives_a_report_or_one_line_never_a_traceback(tmp_path, heads, kind, cuts):
    p = tmp_path / f"damaged.{kind}"
    p.write_bytes(_damage(heads[kind], cuts))
    try:
        report = analyze_logs([p])
    except LogFormatError as e:
        assert "\n" not in str(e) and str(p) in str(e)
        return
    for u in report["uavs"].values():  # what it says is numbers, not NaN (or None)
        for key in ("flight_time_s", "log_span_s", "distance_m"):
            assert math.isfinite(u[key])


def test_a_tlog_whose_first_stamp_is_past_any_clock_reads_on_from_the_next_record(tmp_path):
    """Its first byte set (a stamp over 2^63 us, which Hypothesis found): that record is the
    damage, and every record after it is read."""
    data = bytearray(_HEAD["tlog"])
    whole = tmp_path / "whole.tlog"
    whole.write_bytes(bytes(data))
    data[0] = 128
    p = tmp_path / "far.tlog"
    p.write_bytes(bytes(data))
    (log,), (before,) = analyze_logs([p])["logs"], analyze_logs([whole])["logs"]
    assert log["damage"][0] == {"offset": 0, "length": log["damage"][0]["length"], "kind": "corrupt"}
    assert log["records"] == before["records"] - 1


def test_a_dataflash_log_with_a_huge_declared_length_and_nan_fields_reads(tmp_path):
    """A FMT record that declares a 255-byte message; records full of NaN."""
    data = bytearray(_HEAD["bin"])
    i = data.find(b"\xa3\x95\x80")  # the first FMT: the FMT of FMT; the next ones define the types
    j = data.find(b"\xa3\x95\x80", i + 3)
    data[j + 4] = 255                 # its message length
    p = tmp_path / "hostile.BIN"
    p.write_bytes(bytes(data))
    # pymavlink's reader cannot lay out the records of a type whose format lies about its
    # length: the log is refused in one line that names it (no traceback, nothing printed)
    with pytest.raises(LogFormatError, match=r"hostile.BIN: not readable as a DataFlash log \(error: unpack requires"):
        analyze_logs([p])
    nan = bytearray(_HEAD["bin"])
    gps = nan.find(b"GPS\x00", nan.find(b"GPS\x00") + 4)  # past its FMT: inside the records
    nan[gps:gps + 400] = b"\x00\x00\xc0\x7f" * 100
    p.write_bytes(bytes(nan))
    report = analyze_logs([p])
    u = report["uavs"]["1"]
    assert report["logs"][0]["format"] == "dataflash" and u["log_span_s"] > 0
    assert u["alt_rel_m"] is not None and u["airspeed_mps"] is not None
    assert all(math.isfinite(v) for v in u["alt_rel_m"] + u["airspeed_mps"])


# ---------------------------------------------------------------------------- ULog

ULOG = HERE / "ulog" / "sample_log_small.ulg"


def _pyulog(tool: str, path) -> str:
    import shutil

    exe = shutil.which(tool) or str(Path(sys.executable).parent / tool)
    return subprocess.run([exe, str(path)], capture_output=True, text=True, timeout=120, check=True).stdout


def test_a_ulog_counts_its_topics_as_ulog_info_does():
    report = analyze_logs([ULOG])
    log = report["logs"][0]
    want = {}
    for m in re.finditer(r"^ (\S+) \((\d+), \d+\)\s+(\d+)\s+\d+$", _pyulog("ulog_info", ULOG), re.M):
        name, multi, n = m.group(1), int(m.group(2)), int(m.group(3))
        want[name if multi == 0 else f"{name}:{multi}"] = n
    assert log["format"] == "ulog" and log["types"] == want and log["records"] == sum(want.values())
    assert "dropped data 1 times" in " ".join(log["notes"])
    u = report["uavs"]["1"]
    assert u["log_span_s"] == pytest.approx(19 * 60 + 34, abs=1.0)  # ulog_info: duration 0:19:34


def test_a_ulog_says_its_messages_and_its_hop_as_ulog_messages_does():
    u = analyze_logs([ULOG])["uavs"]["1"]
    said = [(int(h) * 3600 + int(m) * 60 + float(s), text)
            for h, m, s, text in re.findall(r"^(\d+):(\d\d):([\d.]+) \w+: (.*)$", _pyulog("ulog_messages", ULOG), re.M)]
    assert [(pytest.approx(t, abs=1e-3), text) for t, text in said] == [(s["t_s"], s["text"]) for s in u["statustext"]]
    published = (HERE / "ulog" / "sample_log_small_messages.txt").read_text().splitlines()
    assert [line.split(": ", 1)[1] for line in published] == [s["text"] for s in u["statustext"]]
    # in the air from take-off to landing, by the autopilot's own land detector
    takeoff, landing = said[0][0], said[1][0]
    assert u["in_air_time_s"] == pytest.approx(landing - takeoff, abs=0.1)
    assert u["armed_time_s"] == pytest.approx(said[2][0] - u["modes"][0]["t_s"], abs=0.5)
    assert u["clock"] == "timestamp" and u["parameters"] > 900 and u["bank_limit_deg"] == 35.0  # FW_R_LIM
    assert u["ekf"]["source"] == "estimator_status" and u["ekf"]["fault_samples"] == 0


_ULOG_HEAD = ULOG.read_bytes()[:150_000]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=_CUTS)
def test_a_damaged_ulog_gives_a_report_or_one_line_never_a_traceback(tmp_path, cuts):
    p = tmp_path / "damaged.ulg"
    p.write_bytes(_damage(_ULOG_HEAD, cuts))
    try:
        report = analyze_logs([p])
    except LogFormatError as e:
        assert "\n" not in str(e) and str(p) in str(e)
        return
    for u in report["uavs"].values():
        for key in ("flight_time_s", "log_span_s", "distance_m"):
            assert math.isfinite(u[key])


def _as_text_log(src: Path, dst: Path) -> None:
    """The binary log written out as a DataFlash text log (``FMT, ...`` and one line per record,
    as Mission Planner converts one), record by record through pymavlink's reader."""
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(src))
    with dst.open("w") as out:
        while (m := r.recv_msg()) is not None:
            if m.fmt.name == "FMT":
                out.write(f"FMT, {m.Type}, {m.Length}, {m.Name}, {m.Format}, {m.Columns}\n")
                continue
            vals = [(v.decode(errors="replace") if isinstance(v, bytes) else str(v)) for v in
                    (getattr(m, c) for c in m.fmt.columns)]
            out.write(", ".join([m.fmt.name] + vals) + "\n")


def test_a_text_dataflash_log_reads_as_its_binary_log(tmp_path):
    text = tmp_path / "00000001.log"
    _as_text_log(BIN[0], text)
    assert sniff(text) == "dataflash-text"
    a, b = analyze_logs([text]), analyze_logs([BIN[0]])
    ua, ub = a["uavs"]["1"], b["uavs"]["1"]
    assert a["logs"][0]["format"] == "dataflash-text"
    for key in ("modes", "flights", "flight_time_s", "in_air_time_s", "armed_time_s", "log_span_s", "alt_rel_m",
                "airspeed_mps", "max_bank_deg", "bank_limit_deg", "waypoints_reached", "mission_items", "parameters",
                "events", "errors", "positions", "distance_m"):
        assert ua[key] == ub[key], key
    assert b["logs"][0]["types"]["GPS"] == a["logs"][0]["types"]["GPS"]


def test_a_tlog_recorded_at_speed_up_10_reads_in_the_vehicles_time(tmp_path):
    """The two fixture tlogs merged into one recorder's log, as at speed-up 1, and again with the
    recorder's clock running a tenth as fast as the vehicles' (a SITL run at speed-up 10)."""
    from disomp_mav.mavlink.tlog import read_tlog

    records = sorted(read_tlog(TLOG[0]) + read_tlog(TLOG[1]), key=lambda r: r[0])
    t0 = records[0][0]
    logs = {}
    for k in (1, 10):
        path = tmp_path / f"merged-x{k}.tlog"
        with path.open("wb") as fh:
            for stamp, raw in records:
                fh.write(struct.pack(">Q", t0 + (stamp - t0) // k) + raw)
        logs[k] = analyze_logs([path])
    one, ten = logs[1], logs[10]
    src1, src10 = one["logs"][0]["sources"]["1:1"], ten["logs"][0]["sources"]["1:1"]
    assert src1["clock_rate"] == 1.0 and src10["clock_rate"] == pytest.approx(10.0, rel=0.01)
    # the vehicle streams at 2 Hz of its own time, whatever the recorder's clock
    for src in (src1, src10):
        assert src["types"]["GLOBAL_POSITION_INT"]["rate_hz"] == pytest.approx(2.0, rel=0.05)
    # the separation grid is 0.25 s of the vehicles' time in both, and the exact 3-D approach the same
    h1, h10 = one["mission"]["min_separation_horizontal_m"], ten["mission"]["min_separation_horizontal_m"]
    assert h10 == pytest.approx(h1, abs=2.0) and h1 < 15.0  # head on: they pass within metres
    assert ten["mission"]["min_separation_m"] == pytest.approx(one["mission"]["min_separation_m"], abs=0.5)
    assert one["mission"]["min_separation_m"] == pytest.approx(50.0, abs=2.0)


def test_a_real_speed_up_10_tlog_of_two_aircraft_reads_in_flight_seconds():
    """Two ArduPlanes at speed-up 10 in one ground station's tlog: the closest approach is
    their own fixes on their own clocks (tests/fixtures/closest_approach.py --tlog), and rates,
    spans and gaps are in the vehicles' seconds (the host clock ran a tenth as fast)."""
    said = subprocess.run([sys.executable, str(HERE / "closest_approach.py"), "--tlog", str(X10)], capture_output=True,
                          text=True, timeout=120, check=True).stdout
    truth3, truth2 = map(float, re.search(r"closest approach ([\d.]+) m 3-D \(([\d.]+) m horizontal", said).groups())
    r = analyze_logs([X10])
    assert r["mission"]["min_separation_m"] == pytest.approx(truth3, abs=2.0)
    assert r["mission"]["min_separation_horizontal_m"] == pytest.approx(truth2, abs=2.0)
    assert 45.0 < truth3 < 60.0  # head on, 50 m apart in altitude
    sources = r["logs"][0]["sources"]
    for key in ("1:1", "2:1"):
        src = sources[key]
        assert src["clock_rate"] == pytest.approx(10.0, rel=0.01)
        assert src["types"]["GLOBAL_POSITION_INT"]["rate_hz"] == pytest.approx(2.0, rel=0.05)  # 2 Hz of its clock
        assert src["gaps"] == 0 and src["longest_gap_s"] < 1.0  # a frame at least every second of flight
        assert src["span_s"] == pytest.approx(r["uavs"][key[0]]["log_span_s"], abs=2.0)
    # the ground station heartbeats to each once a second of the host: up to 10 s of flight
    # without a frame from it, a gap
    gcs = sources["255:190"]
    assert gcs["longest_gap_s"] == pytest.approx(10.0, rel=0.05)
    assert gcs["span_s"] / 10.0 - 2 <= gcs["gaps"] < gcs["messages"]
    for u in r["uavs"].values():
        assert [m["mode"] for m in u["modes"]] == ["INITIALISING", "MANUAL", "TAKEOFF", "AUTO", "RTL"]
        assert 120.0 < u["flight_time_s"] < 160.0   # the flight at speed-up 1 took 2:18


# ---------------------------------------------------------------------------- DataFlash logs of a mission

STEP0_S, STEP_S, STEPS, V = 7.0, 8.0, 30, 25.0


def _pose(uav: int, t: float) -> tuple[float, float]:
    """Two straight crossings of (10 km, 10 km): UAV 1 east at t = 100 s, UAV 2 north at 110 s."""
    return (10_000.0 + V * (t - 100.0), 10_000.0) if uav == 1 else (10_000.0, 10_000.0 + V * (t - 110.0))


def _marked_log(path: Path, uav: int, clock, sc) -> None:
    """A text DataFlash log of UAV ``uav`` whose clock reads ``clock(mission s)``: POS at 25 Hz
    of its clock, the world's step marks (sent up to 40 ms after each step's start, received
    10 ms later) and the world's words on targets, as ArduPlane logs what it receives."""
    import numpy as np

    from disomp_mav.geodesy import LocalFrame

    frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
    lines = ["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 64, 0, PARM, QNf, TimeUS,Name,Value", "FMT, 65, 0, POS, QLLfff, TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt",
             "FMT, 66, 0, NVAL, QINfBB, TimeUS,TimeBootMS,Name,Value,SSys,SCom", "FMT, 67, 0, MSG, QZ, TimeUS,Message"]
    records = [(0.5, f"PARM, {{us}}, SYSID_THISMAV, {uav}")]
    for k in range(STEPS + 1):
        sent = STEP0_S + k * STEP_S + 0.02 * (k % 3)
        records.append((clock(sent) + 0.01, f"NVAL, {{us}}, {int(sent * 1000)}, DISOMPSTEP, {k}, 251, 1"))
    for t, text in ((50.0, "UAV 1 detected target 3"), (55.0, "UAV 2 detected target 3"), (60.0, "UAV 2 destroyed target 3")):
        records.append((clock(t) + 0.01, f"MSG, {{us}}, SRC=251/1:{text}"))
    mission = np.linspace(0.0, 260.0, 200_000)   # its clock's 25 Hz, as mission times
    for tv in np.arange(clock(0.0), clock(260.0), 0.04):
        tm = float(np.interp(tv, [clock(t) for t in mission[[0, -1]]], mission[[0, -1]]))
        lat, lon = frame.to_global(*_pose(uav, tm))
        records.append((tv, f"POS, {{us}}, {lat:.9f}, {lon:.9f}, 684.0, 100.0, 100.0"))
    records.sort(key=lambda r: r[0])
    path.write_text("\n".join(lines + [text.format(us=int(round(t * 1e6))) for t, text in records]) + "\n")


def test_dataflash_logs_with_the_worlds_step_marks_are_measured_on_the_missions_steps(tmp_path):
    """Two logs on clocks that agree with neither each other nor the mission (one 40 s ahead,
    one started 13 s in and running at 0.95): the marks put both on the mission's steps, so the
    separation, coverage and events are the mission's."""
    from disomp_mav.scenario import load_scenario
    from disomp_mav.world.metrics import StepRow, coverage_of

    sc = load_scenario("paper")
    clocks = {1: lambda t: t + 40.0, 2: lambda t: 13.0 + 0.95 * t}
    paths = []
    for uav, clock in clocks.items():
        paths.append(tmp_path / f"uav{uav}.log")
        _marked_log(paths[-1], uav, clock, sc)
    r = analyze_logs(paths, scenario=sc, scenario_as="paper")
    m = r["mission"]
    assert m["source"] == "step marks" and m["clock"]["steps"] == STEPS
    assert m["clock"]["step_s"] == pytest.approx(STEP_S, abs=0.002)
    assert m["clock"]["step0_s"] == pytest.approx(STEP0_S, abs=0.02)
    closest = V * math.sqrt(2 * 5.0 ** 2)   # at t = 105 s, each 125 m from the crossing
    assert m["min_separation_horizontal_m"] == pytest.approx(closest, abs=0.5)
    assert m["min_separation_m"] == pytest.approx(closest, abs=0.5)
    rows = [StepRow(k, k * STEP_S, u, *_pose(u, STEP0_S + k * STEP_S), 0.0 if u == 1 else 90.0)
            for u in (1, 2) for k in range(STEPS + 1)]
    assert m["coverage"] == pytest.approx(coverage_of(sc, rows, STEPS)[0], abs=1e-4)
    assert m["max_turn_deg"] == pytest.approx(0.0, abs=0.5)
    assert [(e["step"], e["uav"], e["target"], e["kind"]) for e in m["events"]] == [
        (math.ceil((50.0 - STEP0_S) / STEP_S), 1, 3, "detected"), (math.ceil((60.0 - STEP0_S) / STEP_S), 2, 3, "destroyed")]
    assert m["targets_detected"] == 1 and m["targets_destroyed"] == 1
    assert {u["time_base"] for u in r["uavs"].values()} == {"mission time (the world's step marks)"}


def test_step_marks_without_a_scenario_say_what_to_give(tmp_path):
    from disomp_mav.scenario import load_scenario

    path = tmp_path / "uav1.log"
    _marked_log(path, 1, lambda t: t + 40.0, load_scenario("paper"))
    m = analyze_logs([path])["mission"]
    assert m["source"] is None and any("give --scenario" in n for n in m["notes"])


@pytest.mark.parametrize("lines, words", [
    (["NVAL, 9000000, 7000, DISOMPSTEP, 0, 251, 1", "NVAL, 10000000, 4294967295, DISOMPSTEP, 2, 251, 1"],
     "not a mission clock: the mission is not measured"),
    (["NVAL, 1000000, 7000, DISOMPSTEP, nan, 251, 1", "NVAL, 9000000, 15000, DISOMPSTEP, 1e30, 251, 1"],
     "the logs hold no DISOMP_MISSION"),   # no mark at all: measured over the scenario alone
    (["NVAL, 1000000, 7000, DISOMPSTEP, 0, 251, 1", "NVAL, 9000000, 15000, DISOMPSTEP, 1, 251, 1",
      "MSG, 5000000, SRC=251/1:UAV 99999999999 detected target 3", "MSG, 5000000, SRC=251/1:UAV 1 destroyed target 9999999"],
     "put on mission time by the world's step marks"),   # words of no UAV and no target: not taken
])
def test_hostile_step_marks_give_a_report_that_says_so(tmp_path, lines, words):
    from disomp_mav.geodesy import LocalFrame
    from disomp_mav.scenario import load_scenario

    sc = load_scenario("paper")
    lat, lon = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg).to_global(5000.0, 5000.0)
    head = ["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
            "FMT, 65, 0, POS, QLLfff, TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt",
            "FMT, 66, 0, NVAL, QINfBB, TimeUS,TimeBootMS,Name,Value,SSys,SCom", "FMT, 67, 0, MSG, QZ, TimeUS,Message"]
    body = lines + [f"POS, {us}, {lat + us * 1e-13:.9f}, {lon:.9f}, 684.0, 100.0, 100.0" for us in range(0, 20_000_000, 40_000)]
    path = tmp_path / "hostile.log"
    path.write_text("\n".join(head + sorted(body, key=lambda ln: int(ln.split(",")[1]))) + "\n")
    m = analyze_logs([path], scenario=sc, scenario_as="paper")["mission"]
    assert any(words in n for n in m["notes"]), m["notes"]
    assert not m.get("events")
