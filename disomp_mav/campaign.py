"""Campaigns: many seeds of several planners on one scenario, on all cores."""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .kinematic import simulate
from .outputs import write_json
from .scenario import Scenario

__all__ = ["run_campaign", "write_campaign", "statistics", "plot_campaign", "worker_count"]


def worker_count(requested: int | None, jobs: int) -> int:
    """Processes for ``jobs`` runs: as asked (default: the cores), never more than the runs."""
    return max(1, min(requested or os.cpu_count() or 1, jobs))


def _one(job: tuple[Scenario, str, int, int]) -> dict:
    sc, planner, steps, seed = job
    return simulate(sc, planner, steps, seed).summary


def statistics(values: list[float]) -> dict:
    """Mean, sample standard deviation and a 95% confidence interval of the mean (Student t)."""
    a = np.asarray(values, dtype=float)
    n = len(a)
    mean = float(a.mean()) if n else math.nan
    std = float(a.std(ddof=1)) if n > 1 else 0.0
    half = _t95(n - 1) * std / math.sqrt(n) if n > 1 else 0.0
    return {"mean": mean, "std": std, "ci95": [mean - half, mean + half], "n": n}


def _t95(dof: int) -> float:
    """Two-sided 95% quantile of Student's t."""
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def run_campaign(
    scenario: Scenario,
    planners: list[str],
    runs: int,
    steps: int,
    workers: int | None = None,
    progress: bool = False,
) -> dict:
    """Seeds 0..runs-1 of every planner; returns the campaign.json content."""
    jobs = [(scenario, p, steps, seed) for p in planners for seed in range(runs)]
    workers = worker_count(workers, len(jobs))
    if workers == 1:
        summaries = [_one(j) for j in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            it = ex.map(_one, jobs)
            if progress:
                from tqdm import tqdm

                it = tqdm(it, total=len(jobs), unit="run", desc=f"{scenario.name} campaign", leave=False)
            summaries = list(it)
    out = {"scenario": scenario.name, "runs": runs, "steps": steps, "planners": {}}
    for p in planners:
        mine = [s for s in summaries if s["planner"] == p]
        out["planners"][p] = {
            "targets_destroyed": statistics([s["targets_destroyed"] for s in mine]),
            "coverage": statistics([s["coverage"] for s in mine]),
            "attack_value": statistics([s["attack_value"] for s in mine]),
            "runs": mine,
        }
    return out


def write_campaign(result: dict, out_dir: str | Path) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "campaign.json", result)
    plot_campaign(result, out / "campaign.png")
    return out


def plot_campaign(result: dict, path: str | Path) -> None:
    """Targets destroyed per run for each planner, with the means (like the paper's Fig. 9)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    for p, data in result["planners"].items():
        runs = data["runs"]
        seeds = [r["seed"] for r in runs]
        line, = ax.plot(seeds, [r["targets_destroyed"] for r in runs], "o-", ms=4, lw=1, label=f"{p} (mean {data['targets_destroyed']['mean']:.2f})")
        ax.axhline(data["targets_destroyed"]["mean"], color=line.get_color(), ls="--", lw=1)
        curves = np.array([[c for _, c in r["coverage_curve"]] for r in runs])
        steps = [s for s, _ in runs[0]["coverage_curve"]]
        ax2.plot(steps, 100 * curves.mean(axis=0), color=line.get_color(), label=p)
        ax2.fill_between(steps, 100 * curves.min(axis=0), 100 * curves.max(axis=0), color=line.get_color(), alpha=0.15)
    ax.set_xlabel("run (seed)")
    ax.set_ylabel("targets destroyed")
    ax.set_title(f"{result['scenario']}: {result['runs']} runs of {result['steps']} steps", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax2.set_xlabel("step")
    ax2.set_ylabel("coverage (%), mean and range")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
