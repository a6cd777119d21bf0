"""How fast ``disomp analyze`` reads a log of a million messages.

The log is the ArduPlane SITL fixture (43,354 records) laid end to end 24 times, each copy's
timestamps moved on past the one before. Printed: records, seconds, records per second, and
pymavlink's own parse rate of the same bytes for comparison (``mavutil`` over the file).

``--dataflash``: the real ArduPlane's DataFlash fixture (30,625 records) laid end to end 33
times (each copy a new boot, as a log of several flights is); printed: records, seconds,
records per second, and pymavlink's DataFlash reader going through every record of it.

``--mission``: a lockstep SITL run of ``paper`` (500 steps, seed 0) is flown first, and its
merged tlog analysed with the mission (coverage, separation, targets); printed: records,
seconds, and each mission measure beside the run's summary.json.

Run: python benchmarks/bench_analyze.py [--copies 24] [--dataflash [--copies 33]] [--mission]
"""

from __future__ import annotations

import argparse
import platform
import struct
import sys
import tempfile
import time
from pathlib import Path

from disomp_mav.analysis.report import analyze_logs
from disomp_mav.mavlink.tlog import read_tlog

FIXTURE = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "arduplane-sitl-mission.tlog"
DATAFLASH = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "arduplane-logs" / "arduplane-uav1.BIN"


def build(copies: int, path: Path) -> int:
    records = read_tlog(FIXTURE)
    span = records[-1][0] - records[0][0] + 1_000_000
    n = 0
    with path.open("wb") as fh:
        for k in range(copies):
            for stamp, raw in records:
                fh.write(struct.pack(">Q", stamp + k * span) + raw)
                n += 1
    return n


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--copies", type=int, default=None)
    ap.add_argument("--dataflash", action="store_true", help="a DataFlash log of a million records")
    ap.add_argument("--mission", action="store_true", help="analyse a 500-step SITL run of paper with its mission")
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, Python {sys.version.split()[0]}")
    if args.mission:
        return mission()
    if args.dataflash:
        return dataflash(args.copies or 33)
    args.copies = args.copies or 24
    with tempfile.TemporaryDirectory() as d:
        log = Path(d) / "big.tlog"
        n = build(args.copies, log)
        t0 = time.perf_counter()
        report = analyze_logs([log])
        wall = time.perf_counter() - t0
        print(f"analyze: {n:,} records ({log.stat().st_size / 2**20:.0f} MiB) in {wall:.1f} s, {n / wall:,.0f} records/s; "
              f"UAV 1 flight time {report['uavs']['1']['flight_time_s']:.0f} s, damage {len(report['logs'][0]['damage'])}")
        from pymavlink import mavutil

        t0 = time.perf_counter()
        mlog = mavutil.mavlink_connection(str(log))
        m = 0
        while mlog.recv_msg() is not None:
            m += 1
        wall_p = time.perf_counter() - t0
        print(f"pymavlink alone: {m:,} messages in {wall_p:.1f} s, {m / wall_p:,.0f} messages/s")
    return 0 if wall < 30.0 else 1


def dataflash(copies: int) -> int:
    data = DATAFLASH.read_bytes()
    data = data[:data.rfind(b"\xa3\x95", 0, len(data) - 100)]  # without its cut-short last record
    with tempfile.TemporaryDirectory() as d:
        log = Path(d) / "big.BIN"
        log.write_bytes(data * copies)
        t0 = time.perf_counter()
        report = analyze_logs([log])
        wall = time.perf_counter() - t0
        n = report["logs"][0]["records"]
        u = report["uavs"]["1"]
        print(f"analyze: {n:,} DataFlash records ({log.stat().st_size / 2**20:.0f} MiB) in {wall:.1f} s, "
              f"{n / wall:,.0f} records/s; {u['reboots'] + 1} boots, {u['flight_time_s']:.0f} s in the air")
        from pymavlink import DFReader

        t0 = time.perf_counter()
        r = DFReader.DFReader_binary(str(log))
        m = 0
        while r.recv_msg() is not None:
            m += 1
        wall_p = time.perf_counter() - t0
        print(f"pymavlink's reader through every record: {m:,} in {wall_p:.1f} s, {m / wall_p:,.0f} records/s")
    return 0 if wall < 30.0 else 1


def mission() -> int:
    import json

    from disomp_mav.scenario import load_scenario
    from sim_bridge.sitl import plan_sitl, run_lockstep, write_sitl

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "run"
        t0 = time.perf_counter()
        write_sitl(run_lockstep(plan_sitl(load_scenario("paper"), steps=500, seed=0), out), out, plot=False)
        print(f"flown: paper, 500 steps, seed 0, in {time.perf_counter() - t0:.1f} s")
        summary = json.loads((out / "summary.json").read_text())
        log = out / "tlogs" / "merged.tlog"
        t0 = time.perf_counter()
        report = analyze_logs([log])
        wall = time.perf_counter() - t0
        records = report["logs"][0]["records"]
        print(f"analyze: {records:,} records ({log.stat().st_size / 2**20:.0f} MiB) with the mission in {wall:.1f} s, "
              f"{records / wall:,.0f} records/s")
        m = report["mission"]
        for key, mine in (("coverage", "coverage"), ("min_separation_m", "min_separation_horizontal_m"),
                          ("min_border_clearance_m", "min_border_clearance_m"), ("targets_detected", "targets_detected"),
                          ("targets_destroyed", "targets_destroyed"), ("max_turn_deg", "max_turn_deg")):
            print(f"  {key}: summary {summary[key]}, analyze {m[mine]}")
        print(f"  events: {'the same' if m['events'] == summary['events'] else 'differ'} ({len(summary['events'])})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
