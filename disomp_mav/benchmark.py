"""The honest benchmark: every planner on the paper's five cases and a generated family, on
seeds no tuning used, with Welch's t-test for each pair of planners.

Each (scenario, planner, seed) is one kinematic run; every planner meets the same seeds, so
the same targets. Per scenario and planner: the mean, standard deviation and 95% interval of
the targets destroyed (and of coverage); per scenario and pair of planners: the difference of
the means, its 95% interval and Welch's two-sided p-value. The generated family
(``random-N``) is also pooled into one row. ``benchmark_table`` renders it as Markdown.
"""

from __future__ import annotations

import itertools
import os
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from .campaign import statistics
from .kinematic import simulate
from .scenario import GENERATED_PREFIX, load_scenario

__all__ = ["run_benchmark", "welch", "benchmark_table", "DEFAULT_SCENARIOS", "DEFAULT_SEEDS", "FAMILY"]

FAMILY = "random-*"
DEFAULT_SCENARIOS = ("paper", "paper-case1", "paper-case2", "paper-case3", "paper-case4",
                     *(f"{GENERATED_PREFIX}{n}" for n in range(10)))
DEFAULT_SEEDS = tuple(range(1000, 1040))  # never used to choose a parameter or a planner's design

_KEEP = ("targets_destroyed", "attack_value", "coverage", "min_separation_m", "min_threat_clearance_m",
         "min_border_clearance_m", "max_turn_deg")


def _one(job) -> dict:
    name, planner, seed, steps = job
    s = simulate(load_scenario(name), planner, steps, seed).summary
    return {"scenario": name, "planner": planner, "seed": seed, **{k: s[k] for k in _KEEP},
            "decision_ms_median": s["decision_ms"]["median"]}


def welch(a, b) -> dict:
    """Welch's t-test of mean(a) - mean(b): the difference, its 95% interval, the p-value."""
    from scipy import stats as _stats  # imported here: it takes a second, which every command would pay

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    diff = float(a.mean() - b.mean())
    if a.var() == 0.0 and b.var() == 0.0:  # two constant samples: scipy has no answer
        return {"diff": diff, "ci95": [diff, diff], "p": 1.0 if diff == 0.0 else 0.0}
    with warnings.catch_warnings():
        # a constant sample (the lawnmower on Table 1's straight tracks) makes scipy warn of
        # precision loss in its moments; the test is then the one-sample t-test, and exact
        warnings.filterwarnings("ignore", "Precision loss occurred", RuntimeWarning)
        res = _stats.ttest_ind(a, b, equal_var=False)
        ci = res.confidence_interval(0.95)
    return {"diff": diff, "ci95": [float(ci.low), float(ci.high)], "p": float(res.pvalue)}


def _summarise(runs: list[dict], planners: list[str]) -> dict:
    by = {p: [r for r in runs if r["planner"] == p] for p in planners}
    out = {"planners": {}, "pairs": {}}
    for p, rs in by.items():
        out["planners"][p] = {
            "targets_destroyed": statistics([r["targets_destroyed"] for r in rs]),
            "coverage": statistics([r["coverage"] for r in rs]),
            "attack_value": statistics([r["attack_value"] for r in rs]),
        }
    for a, b in itertools.combinations(planners, 2):
        out["pairs"][f"{a} - {b}"] = welch([r["targets_destroyed"] for r in by[a]], [r["targets_destroyed"] for r in by[b]])
    return out


def run_benchmark(scenarios, planners, seeds, steps: int = 500, workers: int | None = None, progress: bool = False) -> dict:
    """Every (scenario, planner, seed); returns benchmark.json's content."""
    jobs = [(s, p, seed, steps) for s in scenarios for p in planners for seed in seeds]
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        it = map(_one, jobs)
        runs = _progress(it, len(jobs), progress)
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            runs = _progress(ex.map(_one, jobs, chunksize=4), len(jobs), progress)
    out = {"steps": steps, "seeds": list(seeds), "planners": list(planners), "scenarios": {}}
    for s in scenarios:
        out["scenarios"][s] = _summarise([r for r in runs if r["scenario"] == s], list(planners))
    family = [r for r in runs if r["scenario"].startswith(GENERATED_PREFIX)]
    if family:
        out["scenarios"][FAMILY] = _summarise(family, list(planners))
    out["runs"] = runs
    return out


def _progress(it, total: int, progress: bool) -> list:
    if progress:
        from tqdm import tqdm

        it = tqdm(it, total=total, unit="run", desc="benchmark", leave=False)
    return list(it)


def benchmark_table(result: dict, against: str | None = None) -> str:
    """Markdown: mean targets destroyed +- sd per scenario and planner, and Welch's p-value of
    ``against`` (default: the first planner) minus each other planner."""
    planners = result["planners"]
    against = against or planners[0]
    others = [p for p in planners if p != against]
    head = ["scenario", *planners, *(f"{against} - {o} (p)" for o in others)]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, data in result["scenarios"].items():
        cells = [f"`{name}`" if name != FAMILY else f"{FAMILY} (pooled)"]
        for p in planners:
            t = data["planners"][p]["targets_destroyed"]
            cells.append(f"{t['mean']:.2f} +- {t['std']:.2f}")
        for o in others:
            w = data["pairs"].get(f"{against} - {o}")
            if w is None:
                w = data["pairs"][f"{o} - {against}"]
                w = {"diff": -w["diff"], "p": w["p"]}
            cells.append(f"{w['diff']:+.2f} ({w['p']:.3f})")
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"
