"""``disomp campaign``: seeds 0..N-1 of several planners on one scenario, on all cores."""

from __future__ import annotations

import sys

from disomp_mav.scenario import load_scenario

from .common import planner_list, positive_int, steps_int


def add_parser(sub) -> None:
    p = sub.add_parser("campaign", help="seeds 0..N-1 of several planners, on all cores")
    p.add_argument("--scenario", default="paper")
    p.add_argument("--planners", type=planner_list, default="disomp,scan")
    p.add_argument("--runs", type=positive_int, default=20)
    p.add_argument("--steps", type=steps_int, default=None)
    p.add_argument("--workers", type=positive_int, default=None, help="processes (default: all cores)")
    p.add_argument("--out", default="runs/campaign")
    p.set_defaults(func=main)


def main(args) -> int:
    from disomp_mav.campaign import run_campaign, write_campaign

    sc = load_scenario(args.scenario)
    planners = args.planners
    from disomp_mav.outputs import prepare_out

    prepare_out(args.out, ("campaign.json",))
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
