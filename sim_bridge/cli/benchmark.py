"""``disomp benchmark``: every planner on the paper's cases, on seeds no tuning used, and on a
family of generated missions no tuning used, with a test for each pair."""

from __future__ import annotations

import argparse
import sys

from disomp_mav.planners import PLANNERS as BUILTIN_PLANNERS

from .common import UserError, planner_list, positive_int, steps_int


MAX_RUNS_LISTED = 100_000  # seeds or missions one option may list


def number_list(text: str) -> list[int]:
    """A-B or A,B,C (whole numbers 0..2^63-1, at most MAX_RUNS_LISTED of them)."""
    out: list[int] = []
    for part in text.split(","):
        a, sep, b = part.partition("-")
        a, b = a.strip(), b.strip()
        if not (a.isascii() and a.isdigit()) or (sep and not (b.isascii() and b.isdigit())):
            raise argparse.ArgumentTypeError(f"expected A-B or A,B,C (whole numbers), got {text!r}")
        lo, hi = int(a), int(b) if sep else int(a)
        if hi < lo:
            raise argparse.ArgumentTypeError(f"{part.strip()} is empty")
        if hi >= 2**63 or len(out) + hi - lo + 1 > MAX_RUNS_LISTED:
            raise argparse.ArgumentTypeError(f"{text!r}: at most {MAX_RUNS_LISTED:,} numbers, each below 2^63")
        out += range(lo, hi + 1)
    return out


number_list.admits = f"at most {MAX_RUNS_LISTED:,} whole numbers, each below 2^63"


def family_list(text: str) -> list[int]:
    """Like :func:`number_list`, or 'none'."""
    return [] if text.strip().lower() == "none" else number_list(text)


family_list.admits = number_list.admits + ", or none"


def add_parser(sub) -> None:
    from disomp_mav.benchmark import DEFAULT_FAMILY, DEFAULT_SCENARIOS, DEFAULT_SEEDS

    p = sub.add_parser("benchmark", help="every planner on the paper's cases and on generated random-N missions, with a test per pair")
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="comma-separated names or files")
    p.add_argument("--planners", type=planner_list, default=",".join(BUILTIN_PLANNERS),
                   help="the planners compared, comma-separated (the built-in ones, an installed one, module:Class)")
    p.add_argument("--seeds", type=number_list, default=f"{DEFAULT_SEEDS[0]}-{DEFAULT_SEEDS[-1]}", help="A-B or A,B,C (default: held-out seeds)")
    p.add_argument("--family", type=family_list, default=f"{DEFAULT_FAMILY[0]}-{DEFAULT_FAMILY[-1]}",
                   help="generated missions random-N, each flown once per planner on seed N: A-B or A,B,C, or 'none' "
                   "(default: missions no tuning used)")
    p.add_argument("--steps", type=steps_int, default=500, help="steps of every run")
    p.add_argument("--workers", type=positive_int, default=None, help="processes (default: all cores)")
    p.add_argument("--against", default=None, help="the planner the table compares with each other one "
                   "(default: disomp+ when it runs, else the first of --planners)")
    p.add_argument("--out", default="runs/benchmark", help="the output folder")
    p.set_defaults(func=main)


def main(args) -> int:
    from pathlib import Path

    from disomp_mav.benchmark import BenchmarkInterrupted, benchmark_table, run_benchmark
    from disomp_mav.outputs import write_json
    from disomp_mav.scenario import load_scenario

    scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    for s in scenarios:
        load_scenario(s)  # a bad name or file stops here, before any run
    planners = args.planners
    against = args.against or ("disomp+" if "disomp+" in planners else planners[0])
    if against not in planners:
        raise UserError(f"--against: {against!r} is not one of --planners ({', '.join(planners)})")
    seeds, family = args.seeds, args.family
    if not scenarios and not family:
        raise UserError("nothing to run: no --scenarios and --family none")
    out = Path(args.out)
    try:
        result = run_benchmark(scenarios, planners, seeds, args.steps, args.workers, progress=True,
                               family=family)
    except BenchmarkInterrupted as stop:
        # what ended is kept: the runs, and no table (its tests need every run)
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / "benchmark.json", {"steps": args.steps, "seeds": list(seeds), "family": list(family),
                                            "planners": list(planners), "scenario_names": scenarios,
                                            "interrupted": {"runs_done": len(stop.runs), "runs": stop.total},
                                            "runs": stop.runs})
        (out / "benchmark.md").unlink(missing_ok=True)
        print(f"benchmark: interrupted with {len(stop.runs)} of {stop.total} runs done (each in "
              f"{out / 'benchmark.json'}; no table)", file=sys.stderr)
        return 130
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "benchmark.json", result)
    table = benchmark_table(result, against)
    (out / "benchmark.md").write_text(table, encoding="utf-8")
    sys.stdout.write(table)
    print(f"-> {out}")
    return 0
