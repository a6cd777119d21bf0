"""How fast ``disomp analyze`` reads a log of a million messages.

The log is the ArduPlane SITL fixture (43,354 records) laid end to end 24 times, each copy's
timestamps moved on past the one before. Printed: records, seconds, records per second, and
pymavlink's own parse rate of the same bytes for comparison (``mavutil`` over the file).

Run: python benchmarks/bench_analyze.py [--copies 24]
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
    ap.add_argument("--copies", type=int, default=24)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, Python {sys.version.split()[0]}")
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


if __name__ == "__main__":
    raise SystemExit(main())
