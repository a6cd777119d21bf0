"""The ``disomp`` command: thin wrappers over the library."""

from __future__ import annotations

import argparse
import sys
import time

from .scenario import BUILTIN_NAMES, ScenarioError, fields_table, load_scenario, scenario_to_toml

__all__ = ["main"]

_PLANNERS = ("disomp", "scan", "random")


def _run(args) -> int:
    from .kinematic import simulate
    from .outputs import write_run

    sc = load_scenario(args.scenario)
    t0 = time.perf_counter()
    result = simulate(sc, args.planner, args.steps, args.seed, progress=sys.stderr.isatty() and not args.quiet)
    out = write_run(result, args.out, plot=not args.no_plot)
    s = result.summary
    if not args.quiet:
        print(
            f"{s['scenario']} / {s['planner']} seed {s['seed']}: {s['steps']} steps, "
            f"{s['targets_destroyed']} targets destroyed (value {s['attack_value']:g}), "
            f"coverage {100 * s['coverage']:.1f}%, decision median {s['decision_ms']['median']} ms, "
            f"{time.perf_counter() - t0:.2f} s -> {out}"
        )
    return 0


def _campaign(args) -> int:
    from .campaign import run_campaign, write_campaign

    sc = load_scenario(args.scenario)
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    bad = [p for p in planners if p not in _PLANNERS]
    if bad or not planners:
        raise ScenarioError(f"--planners: unknown planner {bad[0] if bad else '(none)'!r} (known: {', '.join(_PLANNERS)})")
    result = run_campaign(sc, planners, args.runs, args.steps or sc.steps, args.workers, progress=sys.stderr.isatty())
    out = write_campaign(result, args.out)
    for p, data in result["planners"].items():
        t, c = data["targets_destroyed"], data["coverage"]
        print(
            f"{p:>7}: targets destroyed {t['mean']:.2f} +- {t['std']:.2f} (95% CI {t['ci95'][0]:.2f}..{t['ci95'][1]:.2f}), "
            f"coverage {100 * c['mean']:.1f}% +- {100 * c['std']:.1f}"
        )
    print(f"-> {out}")
    return 0


def _scenario(args) -> int:
    if args.fields:
        sys.stdout.write(fields_table())
    elif args.name is None:
        print("\n".join(BUILTIN_NAMES))
    else:
        sys.stdout.write(scenario_to_toml(load_scenario(args.name)))
    return 0


def _positive(text: str) -> int:
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="disomp", description="DISOMP cooperative search-and-attack planning for fixed-wing UAVs.")
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="fly one mission in the kinematic simulator")
    run.add_argument("--scenario", default="paper", help=f"built-in ({', '.join(BUILTIN_NAMES)}) or a TOML file")
    run.add_argument("--planner", choices=_PLANNERS, default="disomp")
    run.add_argument("--steps", type=_positive, default=None, help="steps to fly (default: the scenario's)")
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--out", default="runs/latest", help="output folder")
    run.add_argument("--no-plot", action="store_true", help="skip mission.png")
    run.add_argument("--quiet", action="store_true")
    run.set_defaults(func=_run)

    camp = sub.add_parser("campaign", help="seeds 0..N-1 of several planners, on all cores")
    camp.add_argument("--scenario", default="paper")
    camp.add_argument("--planners", default="disomp,scan")
    camp.add_argument("--runs", type=_positive, default=20)
    camp.add_argument("--steps", type=_positive, default=None)
    camp.add_argument("--workers", type=_positive, default=None, help="processes (default: all cores)")
    camp.add_argument("--out", default="runs/campaign")
    camp.set_defaults(func=_campaign)

    scn = sub.add_parser("scenario", help="list built-ins, print one as TOML, or document the fields")
    scn.add_argument("name", nargs="?", help="built-in name or TOML file to print")
    scn.add_argument("--fields", action="store_true", help="print the table of every field")
    scn.set_defaults(func=_scenario)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except ScenarioError as exc:
        print(f"disomp: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"disomp: error: {exc.filename or ''}: {exc.strerror}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
