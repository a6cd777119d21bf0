"""A run folder read back: its scenario, summary, UAV paths, target tracks and events.

A run of ``disomp run``, ``disomp sitl`` or ``disomp plan`` holds ``scenario.toml`` (the
scenario it flew, whole), ``summary.json``, ``trajectory.csv`` and ``targets.csv``. A folder
written before ``scenario.toml`` and ``targets.csv`` existed still reads when its scenario is
a built-in (the name in ``summary.json``); its target tracks are then absent. Every problem is
one line naming the file.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..inputs import InputError, read_bounded
from ..scenario import Scenario, ScenarioError, is_builtin, load_scenario

__all__ = ["RunData", "RunDirError", "load_run", "TARGET_COLUMNS"]

TARGET_COLUMNS = ["step", "t_s", "target", "x_m", "y_m"]
_MAX_CSV_BYTES = 1 << 30


class RunDirError(ValueError):
    """A run folder that cannot be read; one line naming the file."""


@dataclass
class RunData:
    scenario: Scenario
    summary: dict
    paths: dict[int, list[tuple[int, float, float, float]]]   # uav -> (step, t_s, x_m, y_m), by step
    targets: dict[int, list[tuple[int, float, float, float]]] = field(default_factory=dict)  # target -> same
    events: list[dict] = field(default_factory=list)

    @property
    def uavs(self) -> list[int]:
        return sorted(self.paths)


def _rows(path: Path, columns: list[str]) -> list[dict]:
    try:
        text = read_bounded(path, _MAX_CSV_BYTES).decode("utf-8")
    except InputError as exc:
        raise RunDirError(str(exc)) from None
    except UnicodeDecodeError as exc:
        raise RunDirError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    reader = csv.DictReader(text.splitlines())
    missing = [c for c in columns if c not in (reader.fieldnames or [])]
    if missing:
        raise RunDirError(f"{path}: line 1: no column {missing[0]!r} (expected {', '.join(columns)})")
    out = []
    for n, row in enumerate(reader, start=2):
        try:
            out.append({c: float(row[c]) for c in columns})
        except (TypeError, ValueError):
            bad = next(c for c in columns if not _is_number(row.get(c)))
            raise RunDirError(f"{path}: line {n}: {bad} is not a number: {row.get(bad)!r}") from None
        if not all(math.isfinite(v) for v in out[-1].values()):
            raise RunDirError(f"{path}: line {n}: a value is not finite")
    return out


def _is_number(text) -> bool:
    try:
        float(text)
    except (TypeError, ValueError):
        return False
    return True


def _by_id(rows: list[dict], key: str) -> dict[int, list[tuple[int, float, float, float]]]:
    out: dict[int, list] = {}
    for r in rows:
        out.setdefault(int(r[key]), []).append((int(r["step"]), r["t_s"], r["x_m"], r["y_m"]))
    for v in out.values():
        v.sort()
    return out


def load_run(run_dir: str | Path) -> RunData:
    """The run in ``run_dir``; RunDirError (one line) when it cannot be read."""
    d = Path(run_dir)
    if not d.is_dir():
        raise RunDirError(f"{d}: no such run folder")
    summary_path = d / "summary.json"
    try:
        summary = json.loads(read_bounded(summary_path, 64 << 20).decode("utf-8"))
    except InputError as exc:
        raise RunDirError(f"{exc} (is {d} a run folder?)") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunDirError(f"{summary_path}: not JSON: {' '.join(str(exc).split())}") from None
    if not isinstance(summary, dict):
        raise RunDirError(f"{summary_path}: not a run summary")
    sc_path = d / "scenario.toml"
    try:
        if sc_path.exists():
            scenario = load_scenario(sc_path)
        elif isinstance(summary.get("scenario"), str) and is_builtin(summary["scenario"]):
            scenario = load_scenario(summary["scenario"])
        else:
            raise RunDirError(f"{sc_path}: no such file, and the run's scenario "
                              f"{summary.get('scenario')!r} is no built-in: re-run it with this version")
    except ScenarioError as exc:
        raise RunDirError(str(exc)) from None
    paths = _by_id(_rows(d / "trajectory.csv", ["step", "t_s", "uav", "x_m", "y_m"]), "uav")
    targets = _by_id(_rows(d / "targets.csv", TARGET_COLUMNS), "target") if (d / "targets.csv").exists() else {}
    events = summary.get("events") if isinstance(summary.get("events"), list) else []
    return RunData(scenario, summary, paths, targets, [e for e in events if isinstance(e, dict)])
