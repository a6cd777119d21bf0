"""``disomp benchmark``: every planner on the paper's cases, on seeds no tuning used, and on a
family of generated missions no tuning used, with a test for each pair."""

from __future__ import annotations

import sys

from disomp_mav.agent import PLANNERS

from .common import UserError, positive_int, steps_int


def _numbers(text: str, option: str = "--seeds") -> list[int]:
    out = []
    for part in text.split(","):
        a, sep, b = part.partition("-")
        if not a.strip().isdigit() or (sep and not b.strip().isdigit()):
            raise UserError(f"{option}: expected A-B or A,B,C (whole numbers), got {text!r}")
        lo, hi = int(a), int(b) if sep else int(a)
        if hi < lo:
            raise UserError(f"{option}: {part} is empty")
        out += range(lo, hi + 1)
    return out


def add_parser(sub) -> None:
    from disomp_mav.benchmark import DEFAULT_FAMILY, DEFAULT_SCENARIOS, DEFAULT_SEEDS

    p = sub.add_parser("benchmark", help="every planner on the paper's cases and on generated random-N missions, with a test per pair")
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="comma-separated names or files")
    p.add_argument("--planners", default=",".join(PLANNERS))
    p.add_argument("--seeds", default=f"{DEFAULT_SEEDS[0]}-{DEFAULT_SEEDS[-1]}", help="A-B or A,B,C (default: held-out seeds)")
    p.add_argument("--family", default=f"{DEFAULT_FAMILY[0]}-{DEFAULT_FAMILY[-1]}",
                   help="generated missions random-N, each flown once per planner on seed N: A-B or A,B,C, or 'none' "
                   "(default: missions no tuning used)")
    p.add_argument("--steps", type=steps_int, default=500)
    p.add_argument("--workers", type=positive_int, default=None, help="processes (default: all cores)")
    p.add_argument("--against", default=None, help="the planner the table compares with each other one "
                   "(default: disomp+ when it runs, else the first of --planners)")
    p.add_argument("--out", default="runs/benchmark")
    p.set_defaults(func=main)


def main(args) -> int:
    from pathlib import Path

    from disomp_mav.benchmark import benchmark_table, run_benchmark
    from disomp_mav.outputs import write_json
    from disomp_mav.scenario import load_scenario

    scenarios = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    for s in scenarios:
        load_scenario(s)  # a bad name or file stops here, before any run
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    bad = [p for p in planners if p not in PLANNERS]
    if bad or not planners:
        raise UserError(f"--planners: unknown planner {bad[0] if bad else '(none)'!r} (known: {', '.join(PLANNERS)})")
    against = args.against or ("disomp+" if "disomp+" in planners else planners[0])
    if against not in planners:
        raise UserError(f"--against: {against!r} is not one of --planners ({', '.join(planners)})")
    seeds = _numbers(args.seeds)
    family = [] if args.family.strip().lower() == "none" else _numbers(args.family, "--family")
    if not scenarios and not family:
        raise UserError("nothing to run: no --scenarios and --family none")
    result = run_benchmark(scenarios, planners, seeds, args.steps, args.workers, progress=sys.stderr.isatty(),
                           family=family)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "benchmark.json", result)
    table = benchmark_table(result, against)
    (out / "benchmark.md").write_text(table, encoding="utf-8")
    sys.stdout.write(table)
    print(f"-> {out}")
    return 0
