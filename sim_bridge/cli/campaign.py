"""``disomp campaign``: a scenario's fields swept, times planners, times seeds, on local
processes or a dask.distributed cluster; resumable, into one table (runs.parquet)."""

from __future__ import annotations

import argparse
import signal
import sys
import time

from .benchmark import number_list
from .common import UserError, planner_list, positive_int, steps_int

MAX_WORKERS_PER_CORE = 8   # more processes than this only share the cores and the memory
SPEC_FLAGS = ("scenario", "planners", "seeds", "runs", "vary", "steps", "kind")


def sweep_arg(text: str):
    from disomp_mav.campaign import CampaignError, parse_sweep

    try:
        return parse_sweep(text)
    except CampaignError as e:
        raise argparse.ArgumentTypeError(str(e).removeprefix(f"--vary {text!r}: ")) from None


sweep_arg.admits = "FIELD=V1,V2,...: a scenario field (TABLE.FIELD) or uavs, and its values"


def scheduler_address(text: str) -> str:
    """tcp://HOST:PORT (or tls://, or HOST:PORT)."""
    t = text.strip()
    rest = t.split("://", 1)[1] if "://" in t else t
    host, _, port = rest.rpartition(":")
    if t.split("://", 1)[0] not in ("tcp", "tls") and "://" in t or not host or not (port.isascii() and port.isdigit()) \
            or not 0 < int(port) < 65536 or not t.isprintable():
        raise argparse.ArgumentTypeError(f"expected tcp://HOST:PORT, got {text!r}")
    return t if "://" in t else f"tcp://{t}"


scheduler_address.admits = "tcp://HOST:PORT, tls://HOST:PORT or HOST:PORT"


def add_parser(sub) -> None:
    p = sub.add_parser("campaign", help="sweep scenario fields x planners x seeds, on local processes or dask; resumable")
    p.add_argument("file", nargs="?", metavar="CAMPAIGN.toml", help="the campaign as a file (scenario, planners, seeds, "
                   "steps, kind and a [vary] table), instead of the flags below")
    p.add_argument("--scenario", default=None, help="built-in name or a TOML file (default: paper)")
    p.add_argument("--planners", type=planner_list, default=None, help="default: disomp,scan")
    p.add_argument("--seeds", type=number_list, default=None, help="A-B or A,B,C (default: 0-19)")
    p.add_argument("--runs", type=positive_int, default=None, help="seeds 0..N-1 (instead of --seeds)")
    p.add_argument("--vary", type=sweep_arg, action="append", default=None, metavar="FIELD=V1,V2,...",
                   help="sweep a scenario field (e.g. comm.loss_prob=0,0.2) or uavs=2,4,8; repeat to sweep several")
    p.add_argument("--steps", type=steps_int, default=None, help="default: the scenario's")
    p.add_argument("--kind", choices=("kinematic", "sitl"), default=None, help="the simulator (sitl: lockstep JSBSim SITL)")
    p.add_argument("--engine", choices=("local", "dask"), default="local", help="where the runs go: local processes, or a dask cluster (--scheduler)")
    p.add_argument("--scheduler", type=scheduler_address, default=None, help="--engine dask: the scheduler's address")
    p.add_argument("--workers", type=positive_int, default=None, help="--engine local: processes (default: one per core; at most 8 per core)")
    p.add_argument("--out", default="runs/campaign", help="the output folder")
    p.add_argument("--no-plot", action="store_true", help="write no figures")
    p.set_defaults(func=main)


def spec_of(args):
    from disomp_mav.campaign import DEFAULT_PLANNERS, DEFAULT_SEEDS, CampaignError, CampaignSpec, check_spec, spec_from_toml
    from disomp_mav.scenario import ScenarioError, load_scenario

    if args.file is not None:
        given = [f"--{f}" for f in SPEC_FLAGS if getattr(args, f) is not None]
        if given:
            raise UserError(f"{args.file}: the campaign is in the file; {given[0]} cannot be given with it")
        try:
            spec = spec_from_toml(args.file)
        except CampaignError as e:
            raise UserError(str(e)) from None
        return spec
    if args.seeds is not None and args.runs is not None:
        raise UserError("--seeds and --runs: give one of them")
    scenario = args.scenario or "paper"
    try:
        steps = args.steps or load_scenario(scenario).steps
    except ScenarioError as e:
        raise UserError(str(e)) from None
    seeds = args.seeds if args.seeds is not None else (list(range(args.runs)) if args.runs is not None else list(DEFAULT_SEEDS))
    sweeps = tuple(args.vary or ())
    names = [s.field for s in sweeps]
    if len(set(names)) < len(names):
        raise UserError(f"--vary {next(n for n in names if names.count(n) > 1)}: swept twice")
    spec = CampaignSpec(scenario, tuple(args.planners or DEFAULT_PLANNERS), tuple(seeds), steps, sweeps,
                        args.kind or "kinematic")
    try:
        check_spec(spec)
    except CampaignError as e:
        raise UserError(f"--{e}") from None
    return spec


def main(args) -> int:
    from disomp_mav.campaign import (CampaignError, RunStore, cores, jobs_of, row_of, run_dask, run_kinematic, run_local,
                                     scenario_digest, write_results)

    if args.engine == "dask" and args.scheduler is None:
        raise UserError("--engine dask: needs --scheduler tcp://HOST:PORT")
    if args.engine == "local" and args.scheduler is not None:
        raise UserError("--scheduler: only with --engine dask")
    spec = spec_of(args)
    try:
        jobs = jobs_of(spec)
        store = RunStore(args.out, spec, scenario_digest(spec))
    except CampaignError as e:
        raise UserError(str(e)) from None
    todo = [j for j in jobs if not store.done(j.key)]
    n_cores = cores()
    workers = args.workers
    if workers is not None and workers > MAX_WORKERS_PER_CORE * n_cores:
        workers = MAX_WORKERS_PER_CORE * n_cores
        print(f"campaign: --workers {args.workers} capped at {workers} ({MAX_WORKERS_PER_CORE} per core)", file=sys.stderr)
    if spec.kind == "sitl":
        from ..sitl import sitl_summary as run
    else:
        run = run_kinematic
    cells = len(spec.cells())
    print(f"campaign: {spec.scenario}, {cells} cells x {len(spec.planners)} planners x {len(spec.seeds)} seeds = "
          f"{len(jobs)} runs ({spec.kind}, {spec.steps} steps); {len(jobs) - len(todo)} done, {len(todo)} to run "
          f"on {args.engine}" + (f" ({args.scheduler})" if args.scheduler else ""), flush=True)
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), unit="run", desc="campaign", file=sys.stderr,
                   smoothing=0.05)
    errors = []
    t0 = time.monotonic()
    shown = [t0]

    def on_result(job, summary, error):
        store.add(row_of(job, summary, error))
        if error is not None:
            errors.append(f"{job.key}: {error}")
        if bar is not None:
            bar.update(1)
        elif time.monotonic() - shown[0] > 30.0:
            shown[0] = time.monotonic()
            done = len(store.rows)
            rate = (done - (len(jobs) - len(todo))) / (shown[0] - t0)
            left = (len(jobs) - done) / rate if rate > 0 else float("inf")
            print(f"campaign: {done}/{len(jobs)} runs, {rate:.2f} runs/s, {left:.0f} s left", flush=True)

    interrupted = False
    old = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        if args.engine == "dask":
            run_dask(todo, run, on_result, args.scheduler)
        else:
            run_local(todo, run, on_result, workers)
    except KeyboardInterrupt:
        interrupted = True
    except CampaignError as e:
        store.close()
        write_results(spec, store, plot=False)
        raise UserError(str(e)) from None
    finally:
        signal.signal(signal.SIGTERM, old)
        if bar is not None:
            bar.close()
    store.close()
    result = write_results(spec, store, plot=not args.no_plot and not interrupted)
    for e in errors[:10]:
        print(f"campaign: run failed: {e}", file=sys.stderr)
    if interrupted:
        print(f"campaign: interrupted with {len(store.rows)} of {len(jobs)} runs done (in {args.out}/runs.parquet); "
              "the same command again runs the rest", file=sys.stderr)
        return 130
    for cell in result["cells"]:
        label = ", ".join(f"{k}={v}" for k, v in cell["params"].items()) or spec.scenario
        for p, st in cell["planners"].items():
            t, c = st["targets_destroyed"], st["coverage"]
            if not t["n"]:
                print(f"{label}: {p:>9}: no run ended")
            elif t["ci95"] is None:
                print(f"{label}: {p:>9}: targets destroyed {t['mean']:.2f}, coverage {100 * c['mean']:.1f}% (one run)")
            else:
                print(f"{label}: {p:>9}: targets destroyed {t['mean']:.2f} +- {t['std']:.2f} (95% CI {t['ci95'][0]:.2f}.."
                      f"{t['ci95'][1]:.2f}), coverage {100 * c['mean']:.1f}% +- {100 * c['std']:.1f}")
    print(f"-> {args.out} ({len(store.rows)} runs, {result['errors']} failed)")
    return 0


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt
