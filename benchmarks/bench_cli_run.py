"""Wall time of `disomp run --scenario paper --steps 1000 --planner P` from the command line.

Starts the installed command as a user would (interpreter start, imports, the run,
summary, CSV and the PNG), five times per planner, and prints each time and the median.
Run: python benchmarks/bench_cli_run.py [--planners disomp,disomp+]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planners", default="disomp,disomp+")
    args = ap.parse_args()
    exe = shutil.which("disomp")
    cmd = [exe] if exe else [sys.executable, "-m", "sim_bridge.cli"]
    with tempfile.TemporaryDirectory() as tmp:
        for planner in args.planners.split(","):
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                subprocess.run(cmd + ["run", "--scenario", "paper", "--steps", "1000", "--planner", planner, "--quiet",
                                      "--out", tmp], check=True)
                times.append(time.perf_counter() - t0)
            print(f"disomp run --scenario paper --steps 1000 --planner {planner}:", ", ".join(f"{t:.2f} s" for t in times))
            print(f"median {statistics.median(times):.2f} s (target <= 3 s)")


if __name__ == "__main__":
    main()
