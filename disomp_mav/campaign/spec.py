"""A campaign as asked for: its spec (a scenario, planners, seeds, sweeps, steps), read from
TOML or arguments and checked, and its cells and runs (jobs)."""

from __future__ import annotations

import itertools
import json
import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..scenario import MAX_STEPS, Scenario, ScenarioError, load_scenario, scenario_from_dict, scenario_to_dict

MEASURES = ("targets_destroyed", "coverage", "attack_value")
DEFAULT_PLANNERS = ("disomp", "scan")
DEFAULT_SEEDS = tuple(range(20))
TIMING = ("wall_s", "decision_ms.median", "decision_ms.p99")  # columns that measure the machine, not the run
KINDS = ("kinematic", "sitl")
_TABLES = ("area", "uav_model", "aco", "comm", "target_model")


class CampaignError(ValueError):
    """A campaign that cannot run as asked; the message is one line."""


@dataclass(frozen=True)
class Sweep:
    field: str                  # a dotted scenario field, or "uavs"
    values: tuple


@dataclass(frozen=True)
class CampaignSpec:
    scenario: str
    planners: tuple[str, ...]
    seeds: tuple[int, ...]
    steps: int
    sweeps: tuple[Sweep, ...] = ()
    kind: str = "kinematic"

    def cells(self) -> list[dict]:
        """Every combination of the swept values, as {field: value}, in the order given."""
        return [dict(zip([s.field for s in self.sweeps], combo)) for combo in itertools.product(*[s.values for s in self.sweeps])]

    def to_json(self) -> dict:
        d = asdict(self)
        d["sweeps"] = [{"field": s.field, "values": list(s.values)} for s in self.sweeps]
        d["planners"], d["seeds"] = list(self.planners), list(self.seeds)
        return d


def parse_sweep(text: str) -> Sweep:
    """``FIELD=V1,V2,...`` (values as TOML scalars: 0.2, 4, true, "name")."""
    name, eq, values = text.partition("=")
    name = name.strip()
    if not eq or not name or not values.strip():
        raise CampaignError(f"--vary {text!r}: expected FIELD=V1,V2,...")
    out = []
    for v in values.split(","):
        v = v.strip()
        try:
            out.append(tomllib.loads(f"v = {v}")["v"])
        except tomllib.TOMLDecodeError:
            out.append(v)
    _check_field(name)
    if len(set(map(repr, out))) < len(out):
        raise CampaignError(f"--vary {name}: a value given twice")
    return Sweep(name, tuple(out))


def _check_field(name: str) -> None:
    if name == "uavs":
        return
    from dataclasses import fields

    parts = name.split(".")
    if len(parts) != 2 or parts[0] not in _TABLES:
        raise CampaignError(f"--vary {name}: not a scenario field (TABLE.FIELD with TABLE one of {', '.join(_TABLES)}, "
                            "or uavs)")
    cls = {f.name: f.type for f in fields(Scenario)}[parts[0]]
    from .. import scenario as _sc

    known = {f.name for f in fields(getattr(_sc, cls) if isinstance(cls, str) else cls)}
    if parts[1] not in known:
        raise CampaignError(f"--vary {name}: {parts[0]} has no field {parts[1]!r}")


def spec_from_toml(path: str | Path) -> CampaignSpec:
    """A campaign file: ``scenario``, ``planners``, ``seeds`` (a list, or "A-B"), ``steps``,
    ``kind`` and a ``[vary]`` table of field = [values]."""
    from ..inputs import read_toml

    try:
        d = read_toml(path)
    except ValueError as e:
        raise CampaignError(str(e)) from None
    known = {"scenario", "planners", "seeds", "steps", "kind", "vary"}
    extra = sorted(set(d) - known)
    if extra:
        raise CampaignError(f"{path}: unknown key {extra[0]!r} (known: {', '.join(sorted(known))})")
    try:
        seeds = d.get("seeds", list(DEFAULT_SEEDS))
        if isinstance(seeds, str):
            a, _, b = seeds.partition("-")
            lo, hi = int(a), int(b or a)
            if not 0 <= lo <= hi < lo + MAX_SEEDS:
                raise CampaignError(f"{path}: seeds: {seeds!r} is not A-B with 0 <= A <= B, at most {MAX_SEEDS:,} of them")
            seeds = list(range(lo, hi + 1))
        vary = d.get("vary", {})
        if not isinstance(vary, dict):
            raise CampaignError(f"{path}: vary: expected a table of field = [values]")
        sweeps = []
        for k, v in vary.items():
            if isinstance(v, dict):  # a dotted key makes a nested table: comm.loss_prob = [...]
                for kk, vv in v.items():
                    _check_field(f"{k}.{kk}")
                    sweeps.append(Sweep(f"{k}.{kk}", tuple(vv if isinstance(vv, list) else [vv])))
            else:
                _check_field(k)
                sweeps.append(Sweep(k, tuple(v if isinstance(v, list) else [v])))
        planners = d.get("planners", list(DEFAULT_PLANNERS))
        scenario = str(d.get("scenario", "paper"))
        steps = d.get("steps")
        if steps is None:
            try:
                steps = load_scenario(scenario).steps
            except ScenarioError as e:
                raise CampaignError(str(e)) from None
        if not isinstance(planners, list) or not isinstance(seeds, list):
            raise CampaignError(f"{path}: planners and seeds: expected lists")
        spec = CampaignSpec(scenario, tuple(planners), tuple(seeds), steps, tuple(sweeps), str(d.get("kind", "kinematic")))
        try:
            check_spec(spec)
        except CampaignError as e:
            raise CampaignError(f"{path}: {e}") from None
        return spec
    except (TypeError, ValueError) as e:
        if isinstance(e, CampaignError):
            raise
        raise CampaignError(f"{path}: {e}") from None


def place_uavs(d: dict, n: int) -> dict:
    """The scenario (as data) with UAVs 1..N, starts evenly spaced on the segment from its first
    UAV's start to its last's, both ends included (one UAV in the scenario: a step apart going
    east from it). A UAV whose id the scenario has keeps its join step; events of UAVs beyond N
    are dropped. For ``paper`` (UAVs at (8, 12) and (8, 8) km), N = 2 is the paper's own."""
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 250:
        raise CampaignError(f"--vary uavs: {n!r} is not a number of UAVs (1..250)")
    old = d.get("uav", [])
    if not old:
        raise CampaignError("--vary uavs: the scenario has no UAV to place the others from")
    (x0, y0), (x1, y1) = (old[0]["x_m"], old[0]["y_m"]), (old[-1]["x_m"], old[-1]["y_m"])
    if len(old) == 1 or (x0, y0) == (x1, y1):
        step = d.get("uav_model", {}).get("speed_mps", 200.0) * d.get("uav_model", {}).get("step_s", 1.0)
        x1, y1 = x0 + step * (n - 1), y0
    joins = {u["id"]: u.get("join_step", 0) for u in old}
    uavs = []
    for k in range(n):
        f = k / (n - 1) if n > 1 else 0.0
        u = {"id": k + 1, "x_m": round(x0 + f * (x1 - x0), 3), "y_m": round(y0 + f * (y1 - y0), 3)}
        if joins.get(k + 1):
            u["join_step"] = joins[k + 1]
        uavs.append(u)
    out = dict(d)
    out["uav"] = uavs
    out["event"] = [e for e in d.get("event", []) if e["uav"] <= n]
    return out


def _label(params: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in params.items()) or "base"


def cell_scenarios(spec: CampaignSpec) -> list[tuple[dict, Scenario]]:
    """(params, scenario) of every cell, each validated; a cell that is no valid scenario is
    refused in one line naming it."""
    try:
        base = scenario_to_dict(load_scenario(spec.scenario))
    except ScenarioError as e:
        raise CampaignError(str(e)) from None
    out = []
    for params in spec.cells():
        d = json.loads(json.dumps(base))
        for name, value in params.items():
            if name == "uavs":
                d = place_uavs(d, value)
            else:
                table, key = name.split(".")
                d.setdefault(table, {})[key] = value
        try:
            sc = scenario_from_dict(d, f"cell {_label(params)}")
        except ScenarioError as e:
            raise CampaignError(str(e)) from None
        out.append((params, sc))
    return out


@dataclass(frozen=True)
class Job:
    key: str
    cell: int
    params: dict = field(hash=False)
    scenario: Scenario = field(hash=False)
    planner: str = ""
    seed: int = 0
    steps: int = 0
    kind: str = "kinematic"


def run_key(params: dict, planner: str, seed: int) -> str:
    """A run's name: its swept values, planner and seed (the same on every machine)."""
    return f"{_label(params)}|{planner}|{seed}"


MAX_SEEDS = 100_000


def check_spec(spec: CampaignSpec) -> None:
    """What any campaign must be, from flags or a file: one line for the first thing that is not."""
    from ..planners import PlannerError, planner_class

    if spec.kind not in KINDS:
        raise CampaignError(f"kind: {spec.kind!r} is not one of {', '.join(KINDS)}")
    if not spec.planners or not spec.seeds:
        raise CampaignError("planners and seeds: a campaign needs at least one of each")
    for name, items in (("planners", spec.planners), ("seeds", spec.seeds), ("vary", [w.field for w in spec.sweeps])):
        dup = next((x for i, x in enumerate(items) if x in items[:i]), None)
        if dup is not None:
            raise CampaignError(f"{name}: {dup!r} given twice")
    for p in spec.planners:
        if not isinstance(p, str):
            raise CampaignError(f"planners: {p!r} is no planner name")
        try:
            planner_class(p)
        except PlannerError as e:
            raise CampaignError(f"planners: {e}") from None
    if len(spec.seeds) > MAX_SEEDS or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2**63
                                              for x in spec.seeds):
        raise CampaignError(f"seeds: at most {MAX_SEEDS:,} whole numbers, each 0..2^63-1")
    if not (isinstance(spec.steps, int) and not isinstance(spec.steps, bool) and 1 <= spec.steps <= MAX_STEPS):
        raise CampaignError(f"steps: {spec.steps!r} is not 1..{MAX_STEPS:,}")
    for w in spec.sweeps:
        if not w.values:
            raise CampaignError(f"vary {w.field}: no values")
        for v in w.values:
            if isinstance(v, float) and not math.isfinite(v):
                raise CampaignError(f"vary {w.field}: {v!r} is not a finite number")
            if not isinstance(v, (int, float, str, bool)):
                raise CampaignError(f"vary {w.field}: {v!r} is not a number, a word or true/false")
        if len(set(map(repr, w.values))) < len(w.values):
            raise CampaignError(f"vary {w.field}: a value given twice")


def scenario_digest(spec: CampaignSpec) -> str:
    """SHA-256 of the campaign's scenario as loaded: a scenario file edited between two starts
    is another campaign."""
    import hashlib

    return hashlib.sha256(json.dumps(scenario_to_dict(load_scenario(spec.scenario)), sort_keys=True).encode()).hexdigest()


def jobs_of(spec: CampaignSpec) -> list[Job]:
    check_spec(spec)
    return [Job(run_key(params, p, seed), i, params, sc, p, seed, spec.steps, spec.kind)
            for i, (params, sc) in enumerate(cell_scenarios(spec)) for p in spec.planners for seed in spec.seeds]
