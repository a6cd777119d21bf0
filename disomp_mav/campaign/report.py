"""A campaign's results: campaign.json (statistics per cell and planner, pairwise tests), its
table for the terminal and its sweep plots."""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path

from ..outputs import write_json

from .spec import CampaignSpec, MEASURES
from .statistics import paired, statistics
from .store import RunStore


def summarise(spec: CampaignSpec, rows: list[dict]) -> dict:
    """campaign.json: per cell, per planner the statistics of each measure, and the pairwise
    paired-by-seed tests of targets destroyed and coverage."""
    out = {"campaign": spec.to_json(), "runs": len(rows), "errors": sum(r.get("error") is not None for r in rows),
           "cells": []}
    for i, params in enumerate(spec.cells()):
        mine = [r for r in rows if r["cell"] == i and r.get("error") is None]
        cell = {"cell": i, "params": params, "planners": {}, "pairs": {}}
        by = {p: {r["seed"]: r for r in mine if r["planner"] == p} for p in spec.planners}
        for p in spec.planners:
            rs = [by[p][s] for s in sorted(by[p])]
            cell["planners"][p] = {m: statistics([r[m] for r in rs]) for m in MEASURES}
        for a, b in itertools.combinations(spec.planners, 2):
            seeds = sorted(set(by[a]) & set(by[b]))
            if len(seeds) > 1:
                cell["pairs"][f"{a} - {b}"] = {m: paired([by[a][s][m] for s in seeds], [by[b][s][m] for s in seeds])
                                               for m in ("targets_destroyed", "coverage")}
        out["cells"].append(cell)
    return out


def write_results(spec: CampaignSpec, store: RunStore, plot: bool = True) -> dict:
    """runs.parquet, campaign.json and the sweep plots, from what the store holds."""
    store.write_table()
    result = summarise(spec, list(store.rows.values()))
    write_json(store.out / "campaign.json", result)
    (store.out / "campaign.md").write_text(campaign_table(result), encoding="utf-8")
    if plot:
        plot_sweeps(spec, result, store.out)
    return result


def campaign_table(result: dict) -> str:
    """campaign.md: per cell, each planner's mean targets destroyed and coverage with their 95%
    intervals, the best mean in bold (and any whose interval reaches it)."""
    spec = result["campaign"]
    planners = spec["planners"]
    fields = [s["field"] for s in spec["sweeps"]]
    lines = [f"{spec['scenario']}, {len(spec['seeds'])} seeds per cell ({spec['seeds'][0]}..{spec['seeds'][-1]}), "
             f"{spec['steps']} steps, {spec['kind']}; mean [95% interval]", ""]
    for measure, scale, fmt in (("targets_destroyed", 1.0, "{:.2f}"), ("coverage", 100.0, "{:.1f}")):
        lines.append(f"{'targets destroyed' if measure == 'targets_destroyed' else 'coverage (%)'}:")
        lines.append("")
        lines.append("| " + " | ".join(fields or ["cell"]) + " | " + " | ".join(planners) + " |")
        lines.append("|" + "---|" * len(fields or ["cell"]) + "---:|" * len(planners))
        for cell in result["cells"]:
            st = {p: cell["planners"][p][measure] for p in planners}
            best = max((v["mean"] for v in st.values() if v["n"]), default=math.nan)
            row = []
            for p in planners:
                v = st[p]
                if not v["n"]:
                    row.append("-")
                    continue
                if v["ci95"] is None:  # one run: no interval to compare
                    row.append(f"{fmt.format(v['mean'] * scale)} (n=1)")
                    continue
                text = f"{fmt.format(v['mean'] * scale)} [{fmt.format(v['ci95'][0] * scale)}, {fmt.format(v['ci95'][1] * scale)}]"
                row.append(f"**{text}**" if v["ci95"][1] >= best else text)
            lines.append("| " + " | ".join(str(cell["params"][f]) for f in fields) + (" | " if fields else "all | ")
                         + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


def plot_sweeps(spec: CampaignSpec, result: dict, out: Path) -> list[Path]:
    """sweep-FIELD.png for each swept field (sweep.png without one): targets destroyed and
    coverage against it, a line per planner, the 95% interval as a band; one column per
    combination of the other swept values (up to four; beyond that, their runs pooled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    cells = result["cells"]
    axes_fields = [s.field for s in spec.sweeps] or [None]
    for fld in axes_fields:
        others = [s for s in spec.sweeps if s.field != fld]
        combos = list(itertools.product(*[s.values for s in others])) if others else [()]
        pooled = len(combos) > 4
        if pooled:
            combos = [None]
        xs = next(s.values for s in spec.sweeps if s.field == fld) if fld else (0,)
        fig, axes = plt.subplots(2, len(combos), figsize=(3.6 * len(combos) + 1, 6), dpi=100, squeeze=False)
        for col, combo in enumerate(combos):
            for row, measure in enumerate(("targets_destroyed", "coverage")):
                ax = axes[row][col]
                for p in spec.planners:
                    mean, lo, hi = [], [], []
                    for x in xs:
                        picked = [c for c in cells if (fld is None or c["params"][fld] == x)
                                  and (combo is None or all(c["params"][o.field] == v for o, v in zip(others, combo)))]
                        stats = [c["planners"][p][measure] for c in picked if c["planners"][p][measure]["n"]]
                        if not stats:
                            mean.append(math.nan), lo.append(math.nan), hi.append(math.nan)
                            continue
                        n = sum(s["n"] for s in stats)
                        m = sum(s["mean"] * s["n"] for s in stats) / n
                        halves = [(s["ci95"][1] - s["ci95"][0]) / 2 if s["ci95"] else math.nan for s in stats]
                        # pooled cells: the interval of the mean of independent means, weighted by runs
                        half = math.sqrt(sum((h * s["n"]) ** 2 for h, s in zip(halves, stats))) / n
                        scale = 100.0 if measure == "coverage" else 1.0
                        mean.append(m * scale), lo.append((m - half) * scale), hi.append((m + half) * scale)
                    xv = [float(x) if isinstance(x, (int, float)) else i for i, x in enumerate(xs)]
                    line, = ax.plot(xv, mean, "o-", ms=3, lw=1.2, label=p)
                    ax.fill_between(xv, lo, hi, color=line.get_color(), alpha=0.18, lw=0)
                if fld == "uavs" and min(xv) > 0 and max(xv) >= 4 * min(xv):
                    ax.set_xscale("log", base=2)  # swarm sizes double
                if fld is not None:
                    ax.set_xticks(xv, [str(x) for x in xs])
                    ax.minorticks_off()
                ax.set_ylabel("targets destroyed" if measure == "targets_destroyed" else "coverage (%)")
                ax.set_xlabel(fld or "")
                ax.grid(alpha=0.3)
                if row == 0:
                    title = "all runs" if combo is None else ", ".join(f"{o.field}={v}" for o, v in zip(others, combo)) or spec.scenario
                    ax.set_title(title, fontsize=9)
        axes[0][0].legend(fontsize=8)
        fig.suptitle(f"{spec.scenario}: {len(spec.seeds)} seeds per point, {spec.steps} steps ({spec.kind}); band: 95% interval",
                     fontsize=10)
        fig.tight_layout()
        path = out / (f"sweep-{re.sub(r'[^A-Za-z0-9_.-]', '_', fld)}.png" if fld else "sweep.png")
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written
