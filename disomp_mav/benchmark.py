"""The honest benchmark: every planner on the paper's five cases, on seeds no tuning used, and
on a family of generated missions no tuning used, with a test for each pair of planners.

Each (scenario, planner, seed) is one kinematic run; every planner meets the same seeds, so
the same targets. Per scenario and planner: the mean, standard deviation and 95% interval of
the targets destroyed, of coverage and of the probe detection share
(:func:`disomp_mav.world.metrics.probe_detection`: the chance that one more target, placed
at random, would have been found) beside the most any search can expect of it
(:func:`disomp_mav.world.metrics.swept_area_bound`), and the safety invariants each run broke
(:func:`disomp_mav.world.metrics.broken_invariants`); per scenario and pair of planners: the
difference of the means, its 95% interval and Welch's two-sided p-value.

The family is many generated missions (``random-N`` for N in ``family``), each flown once by
every planner, on seed N. A fixed scenario's few targets are one draw: a lawnmower whose
lanes happen to cross them wins there whatever its search is worth, and ten such missions
flown forty times each measure ten draws. Hundreds of missions measure the planners on the
kind of mission. Its pairs are paired by mission (the t-test of the per-mission
differences): missions differ far more (2-8 UAVs, 6-12 targets) than two planners do on one.
``benchmark_table`` renders the result as Markdown. Ctrl-C (or SIGTERM, in the command) stops
the workers at once and raises :class:`BenchmarkInterrupted` with the runs that had ended.
"""

from __future__ import annotations

import itertools
import os
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from .campaign.statistics import paired, statistics, welch
from .kinematic import simulate
from .pool import quiet_worker, stop_pool, stops_held
from .scenario import GENERATED_PREFIX, load_scenario
from .world.metrics import broken_invariants, probe_detection, swept_area_bound

__all__ = ["run_benchmark", "BenchmarkInterrupted", "welch", "paired", "benchmark_table", "DEFAULT_SCENARIOS", "DEFAULT_SEEDS",
           "DEFAULT_FAMILY", "FAMILY"]

FAMILY = "random-*"
DEFAULT_SCENARIOS = ("paper", "paper-case1", "paper-case2", "paper-case3", "paper-case4")
DEFAULT_SEEDS = tuple(range(1000, 1040))  # never used to choose a parameter or a planner's design
DEFAULT_FAMILY = tuple(range(2000, 2400))  # random-N missions that no tuning or design choice looked at

_KEEP = ("targets_destroyed", "attack_value", "coverage", "min_separation_m", "min_threat_clearance_m",
         "min_border_clearance_m", "max_turn_deg")


def _one(job) -> dict:
    name, planner, seed, steps = job
    res = simulate(load_scenario(name), planner, steps, seed)
    s = res.summary
    return {"scenario": name, "planner": planner, "seed": seed, **{k: s[k] for k in _KEEP},
            "probe_detection": round(probe_detection(res.scenario, res.trajectory, steps), 6),
            "swept_area_bound": round(swept_area_bound(res.scenario, steps), 6), "broken": broken_invariants(res.scenario, s), "decision_ms_median": s["decision_ms"]["median"]}


def _summarise(runs: list[dict], planners: list[str], by_mission: bool = False) -> dict:
    by = {p: sorted((r for r in runs if r["planner"] == p), key=lambda r: (r["scenario"], r["seed"])) for p in planners}
    out = {"planners": {}, "pairs": {}, "test": "paired" if by_mission else "welch"}
    for p, rs in by.items():
        out["planners"][p] = {
            "targets_destroyed": statistics([r["targets_destroyed"] for r in rs]),
            "coverage": statistics([r["coverage"] for r in rs]),
            "attack_value": statistics([r["attack_value"] for r in rs]),
            "probe_detection": statistics([r["probe_detection"] for r in rs]),
            "swept_area_bound": float(np.mean([r["swept_area_bound"] for r in rs])),
            "broken_runs": sum(bool(r["broken"]) for r in rs),
        }
    test = paired if by_mission else welch
    for a, b in itertools.combinations(planners, 2):
        out["pairs"][f"{a} - {b}"] = test([r["targets_destroyed"] for r in by[a]], [r["targets_destroyed"] for r in by[b]])
    return out


def run_benchmark(scenarios, planners, seeds, steps: int = 500, workers: int | None = None, progress: bool = False,
                  family=()) -> dict:
    """Every (scenario, planner, seed), and every generated mission ``random-N`` for N in
    ``family`` once per planner on seed N; returns benchmark.json's content."""
    family, seeds = list(family), list(seeds)
    jobs = [(s, p, seed, steps) for s in scenarios for p in planners for seed in seeds]
    n_fixed = len(jobs)
    jobs += [(f"{GENERATED_PREFIX}{n}", p, n, steps) for n in family for p in planners]
    workers = workers or os.cpu_count() or 1
    runs = _run_all(jobs, workers, progress)
    fixed, missions = runs[:n_fixed], runs[n_fixed:]
    out = {"steps": steps, "seeds": seeds, "family": family, "planners": list(planners), "scenarios": {}}
    for s in scenarios:
        out["scenarios"][s] = _summarise([r for r in fixed if r["scenario"] == s], list(planners))
    if family:
        out["scenarios"][FAMILY] = _summarise(missions, list(planners), by_mission=True)
    out["runs"] = runs
    return out


class BenchmarkInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a benchmark: ``runs`` are the runs that had ended (in the
    order of the jobs), of ``total``."""

    def __init__(self, runs: list[dict], total: int):
        super().__init__(f"{len(runs)} of {total} runs done")
        self.runs, self.total = runs, total


def _run_all(jobs: list, workers: int, progress: bool) -> list[dict]:
    """Each job's run, in the jobs' order; on an interrupt, the workers stopped and
    :class:`BenchmarkInterrupted` with the runs done."""
    runs: list[dict | None] = [None] * len(jobs)
    bar = None
    if progress:
        from .progress import Progress

        bar = Progress(len(jobs), "benchmark", unit="run")
    done = 0
    try:
        if workers == 1:
            for k, job in enumerate(jobs):
                runs[k] = _one(job)
                done += 1
                if bar is not None:
                    bar.update_to(done)
        else:
            ex = ProcessPoolExecutor(max_workers=workers, initializer=quiet_worker)
            try:
                with stops_held():   # the workers are forked here: a stop waits until the pool knows them
                    futures = {ex.submit(_one, job): k for k, job in enumerate(jobs)}
                for fut in as_completed(futures):
                    runs[futures[fut]] = fut.result()
                    done += 1
                    if bar is not None:
                        bar.update_to(done)
            except BaseException:
                stop_pool(ex)
                raise
            ex.shutdown(wait=True)
    except KeyboardInterrupt:
        raise BenchmarkInterrupted([r for r in runs if r is not None], len(jobs)) from None
    finally:
        if bar is not None:
            bar.close()
    return runs


def _family_label(result: dict) -> str:
    fam = result["family"]
    return f"{GENERATED_PREFIX}{min(fam)}..{max(fam)} ({len(fam)} missions, paired)"


def benchmark_table(result: dict, against: str | None = None) -> str:
    """Markdown: mean targets destroyed +- sd per scenario and planner, and the p-value of
    ``against`` (default: the first planner) minus each other planner (Welch's; paired by
    mission on the family's row); then the mean probe detection share per scenario and
    planner beside the swept-area bound, and the runs that broke a safety invariant."""
    planners = result["planners"]
    against = against or planners[0]
    others = [p for p in planners if p != against]
    head = ["scenario", *planners, *(f"{against} - {o} (p)" for o in others)]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, data in result["scenarios"].items():
        cells = [f"`{name}`" if name != FAMILY else _family_label(result)]
        for p in planners:
            t = data["planners"][p]["targets_destroyed"]
            cells.append(f"{t['mean']:.2f} +- {t['std']:.2f}" if t["std"] is not None else f"{t['mean']:.2f} (n={t['n']})")
        for o in others:
            w = data["pairs"].get(f"{against} - {o}")
            if w is None:
                w = data["pairs"][f"{o} - {against}"]
                w = {"diff": -w["diff"], "p": w["p"]}
            cells.append(f"{w['diff']:+.2f} ({w['p']:.3f})")
        rows.append("| " + " | ".join(cells) + " |")
    rows += ["", "Probe detection share (%): the chance that one more target, placed at random, would have been found; "
             "bound: the share of the area the footprints can sweep, the most any search can expect.", "",
             "| scenario | " + " | ".join(planners) + " | bound |", "|" + "---|" * (len(planners) + 2)]
    for name, data in result["scenarios"].items():
        cells = [f"`{name}`" if name != FAMILY else _family_label(result)]
        cells += [f"{100.0 * data['planners'][p]['probe_detection']['mean']:.1f}" for p in planners]
        cells.append(f"{100.0 * data['planners'][planners[0]]['swept_area_bound']:.1f}")
        rows.append("| " + " | ".join(cells) + " |")
    broken = [r for r in result.get("runs", []) if r.get("broken")]
    rows += ["", f"Runs that broke a safety invariant: {len(broken)} of {len(result.get('runs', []))}" + (":" if broken else ".")]
    rows += [f"- `{r['scenario']}` {r['planner']} seed {r['seed']}: {'; '.join(r['broken'])}" for r in broken]
    return "\n".join(rows) + "\n"
