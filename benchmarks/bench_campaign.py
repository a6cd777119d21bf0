"""How fast campaigns run: runs per second with 1 and 2 workers, on local processes and on a
dask.distributed LocalCluster, and the overhead each engine adds per task.

Two workloads, the same for every engine:
- real runs: paper, the disomp planner, seeds 0..N-1 at 200 steps;
- empty runs: the same at 1 step, whose work is nearly nothing, so that what is left is the
  engine's overhead: (wall x workers - the same runs' time in this process) / runs.

Printed: one line per (engine, workers, workload). Run: python benchmarks/bench_campaign.py [--runs 48]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time

from disomp_mav.campaign import CampaignSpec, RunStore, jobs_of, row_of, run_dask, run_kinematic, run_local


def _engine(name: str, workers: int, jobs, client=None) -> float:
    with tempfile.TemporaryDirectory() as d:
        store = RunStore(d, CampaignSpec("paper", ("disomp",), tuple(j.seed for j in jobs), jobs[0].steps))

        def on_result(job, summary, error):
            assert error is None, error
            store.add(row_of(job, summary, None))

        t0 = time.perf_counter()
        if name == "local":
            run_local(jobs, run_kinematic, on_result, workers)
        else:
            run_dask(jobs, run_kinematic, on_result, client)
        wall = time.perf_counter() - t0
        store.close()
        assert len(store.rows) == len(jobs)
        return wall


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=48)
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {sys.version.split()[0]}")
    from distributed import Client, LocalCluster

    for label, steps, runs in (("real", args.steps, args.runs), ("empty", 1, 4 * args.runs)):
        jobs = jobs_of(CampaignSpec("paper", ("disomp",), tuple(range(runs)), steps))
        t0 = time.perf_counter()
        for j in jobs:
            run_kinematic(j)
        inproc = time.perf_counter() - t0
        print(f"{label}: {runs} runs of {steps} steps in this process: {inproc:.2f} s, {runs / inproc:.1f} runs/s")
        for workers in (1, 2):
            wall = _engine("local", workers, jobs)
            print(f"  local x{workers}: {wall:.2f} s, {runs / wall:.1f} runs/s, overhead per task "
                  f"{1000 * (wall * workers - inproc) / runs:.1f} ms")
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                              host="127.0.0.1") as lc, Client(lc) as client:
                client.run(lambda: None)  # the workers are up before the clock starts
                wall = _engine("dask", workers, jobs, client)
            print(f"  dask  x{workers}: {wall:.2f} s, {runs / wall:.1f} runs/s, overhead per task "
                  f"{1000 * (wall * workers - inproc) / runs:.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
