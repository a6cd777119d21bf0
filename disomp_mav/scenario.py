"""Scenario model: frozen dataclasses, loaded from TOML.

Every field has a unit in its name (``_m``, ``_s``, ``_deg``, ``_mps``, ``_steps``) or
is dimensionless (``alpha``, ``value``, ``..._prob``, ``..._ratio``), a default, and a
line of documentation in its metadata; ``disomp scenario --fields`` prints them as the
table in ``docs/scenario.md``. Positions are local metres from the area's south-west
corner (x east, y north); headings are degrees counter-clockwise from east.

A file may start from a built-in with ``base = "paper"`` and override only what differs.
A bad file raises :class:`ScenarioError` with one line naming the file, the field and
the problem.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import reprlib
import tomllib
import typing
import zlib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import tomli_w

from .geodesy import EARTH_RADIUS_M
from .inputs import InputError, read_toml

__all__ = [
    "Area",
    "UavModel",
    "UavStart",
    "AcoParams",
    "CommParams",
    "TargetModel",
    "Target",
    "Threat",
    "Event",
    "Rally",
    "Scenario",
    "ScenarioError",
    "BUILTIN_NAMES",
    "GENERATED_PREFIX",
    "is_builtin",
    "load_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_to_toml",
    "mission_fingerprint",
    "fields_table",
    "show",
    "key_name",
    "spec_field",
    "check_field",
    "field_rows",
]


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message is one line: file, field, problem."""


def spec_field(default, doc: str, *, lo=None, hi=None, lo_open=False, choices=None, inf_ok=False):
    """A dataclass field with its documentation and its admissible range; a number is
    finite unless ``inf_ok`` (infinity then means "no limit"). :func:`check_field` checks a
    value against it, :func:`field_rows` documents it."""
    meta = {"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "inf_ok": inf_ok}
    return field(default=default, metadata=meta)


_f = spec_field


# What the planners' grids may take: each UAV holds a pheromone grid (4 bytes a cell) and a
# coverage grid (1 byte), the simulator one more coverage grid.
GRID_MEMORY_BUDGET_BYTES = 2 * 2**30
MAX_AREA_M = 1_000_000.0  # the flat-earth frame's reach: an area up to 1000 km on a side
MAX_STEPS = 1_000_000  # a run's steps, in a scenario or on the command line (the paper flies 500-1000)
_GRID_BYTES_PER_CELL_PER_UAV = 5


@dataclass(frozen=True)
class Area:
    """The rectangular mission area and its grid."""

    width_m: float = _f(20000.0, "east-west extent of the area", lo=0.0, hi=MAX_AREA_M, lo_open=True)
    height_m: float = _f(20000.0, "north-south extent of the area", lo=0.0, hi=MAX_AREA_M, lo_open=True)
    cell_m: float = _f(20.0, "side of one grid cell (paper: 20 km / 1000 cells)", lo=1.0, hi=100_000.0)
    origin_lat_deg: float = _f(-35.363261, "WGS84 latitude of the south-west corner (ArduPilot SITL home); the flat-earth frame stops short of the poles", lo=-85.0, hi=85.0)
    origin_lon_deg: float = _f(149.165230, "WGS84 longitude of the south-west corner", lo=-180.0, hi=180.0)
    origin_alt_m: float = _f(584.0, "ground altitude AMSL at the origin", lo=-500.0, hi=9000.0)

    @property
    def nx(self) -> int:
        """Number of cells along x (east)."""
        return max(1, round(self.width_m / self.cell_m))

    @property
    def ny(self) -> int:
        """Number of cells along y (north)."""
        return max(1, round(self.height_m / self.cell_m))


@dataclass(frozen=True)
class UavModel:
    """Performance shared by every UAV (the paper's UAVs are homogeneous)."""

    speed_mps: float = _f(200.0, "ground speed V_u (paper: 200 m/s, 10 cells per step)", lo=1.0, hi=1000.0)
    step_s: float = _f(1.0, "duration of one decision step (paper: targets move 1 cell = 20 m per step at 20 m/s)", lo=0.01, hi=3600.0)
    max_turn_deg: float = _f(45.0, "largest heading change per step, phi_max", lo=0.1, hi=180.0)
    detect_radius_m: float = _f(600.0, "sensor radius R_S projected on the ground (paper: 30 cells)", lo=1.0, hi=MAX_AREA_M)
    attack_radius_m: float = _f(150.0, "strike range R_A: more than half a step, so a UAV cannot step over a target it flies at", lo=1.0, hi=MAX_AREA_M)
    min_separation_m: float = _f(100.0, "safe distance d_min between two UAVs, half a step", lo=0.0, hi=MAX_AREA_M)
    threat_sense_m: float = _f(1000.0, "a threat is sensed within this distance of its margin circle (more than two turning diameters plus a step)", lo=0.0, hi=MAX_AREA_M)
    threat_margin_ratio: float = _f(1.1, "lambda: a UAV keeps out of lambda * R_T from a threat centre", lo=1.0, hi=10.0)
    track_margin_m: float = _f(0.0, "room the planner leaves for the aircraft's tracking error: its steps and turn circles stay this far inside the area and outside keep-outs (SITL sets it; 0 in the kinematic simulator, whose UAVs fly their steps exactly)", lo=0.0, hi=MAX_AREA_M)
    cruise_alt_m: float = _f(100.0, "flight altitude above the origin, for waypoint export and SITL (the vehicle takes targets 10-5000 m above home)", lo=10.0, hi=5000.0)

    @property
    def step_m(self) -> float:
        """Displacement d of one step."""
        return self.speed_mps * self.step_s

    @property
    def turn_radius_m(self) -> float:
        """Radius of the circle whose chords of length d turn by exactly phi_max."""
        from .turn import chord_turn_radius_m

        return chord_turn_radius_m(self.step_m, self.max_turn_deg)


@dataclass(frozen=True)
class UavStart:
    """One UAV: where it starts and when it is in the mission."""

    id: int = _f(1, "MAVLink system id of the UAV", lo=1, hi=250)
    x_m: float = _f(0.0, "start position, east of the origin, within the area")
    y_m: float = _f(0.0, "start position, north of the origin, within the area")
    heading_deg: float | None = _f(None, "start heading, degrees counter-clockwise from east (0 east, 90 north; not compass); absent: drawn from the run's seed", lo=-360.0, hi=360.0)
    join_step: int = _f(0, "step at which the UAV enters the mission", lo=0, hi=MAX_STEPS)


@dataclass(frozen=True)
class AcoParams:
    """Ant-colony search parameters (paper Table 2, and what the paper leaves open)."""

    local_attenuation: float = _f(2.0, "Delta tau_l0 of Eq. 16, pheromone removed at a UAV's own cell per step", lo=0.0, hi=1e6)
    global_update: float = _f(10.0, "Delta tau_g0 of Eq. 17", lo=0.0, hi=1e6)
    alpha: float = _f(2.0, "weight of pheromone in Eq. 18", lo=0.0, hi=20.0)
    beta: float = _f(5.0, "weight of the heuristic in Eq. 18", lo=0.0, hi=20.0)
    uncertainty_f: float = _f(0.022, "F of Eq. 17", lo=0.0, hi=1.0)
    stall_steps: int = _f(50, "I_t: steps without coverage growth before escaping to the nearest unsearched cell", lo=1, hi=MAX_STEPS)
    initial_pheromone: float = _f(10.0, "tau at every cell at the start; one pass of a UAV removes about 7", lo=0.0, hi=1e6, lo_open=True)
    global_interval_steps: int = _f(10, "steps between two global updates (Eq. 17)", lo=1, hi=MAX_STEPS)
    local_radius_m: float = _f(600.0, "R of Eq. 16; the sensor radius, so pheromone falls where the UAV has looked", lo=1.0, hi=MAX_AREA_M)
    candidate_headings: int = _f(9, "candidate headings spread evenly over [-phi_max, +phi_max]", lo=2, hi=361)
    exploration_prob: float = _f(0.1, "probability of drawing the candidate in proportion to Eq. 18's score instead of the argmax (ACS rule); the seed's only effect on a straight-target run", lo=0.0, hi=1.0)
    heuristic_floor: float = _f(0.02, "added to eta, the share of unsearched cells in a candidate's footprint, so pheromone still ranks fully searched candidates", lo=1e-6, hi=1.0)


@dataclass(frozen=True)
class CommParams:
    """The communication module: what one UAV hears of another."""

    interval_steps: int = _f(1, "steps between two state reports of a UAV", lo=1, hi=MAX_STEPS)
    range_m: float = _f(math.inf, "largest distance over which a message arrives (inf: no limit)", lo=0.0, inf_ok=True)
    loss_prob: float = _f(0.0, "probability that a message is lost, independently", lo=0.0, hi=1.0)
    delay_steps: int = _f(0, "steps a message takes to arrive", lo=0, hi=MAX_STEPS)
    latency_s: float = _f(0.0, "SITL: the link model's latency between two UAVs, on top of delay_steps; the kinematic simulator adds the whole steps it spans to the delay", lo=0.0, hi=3600.0)
    jitter_s: float = _f(0.0, "SITL: a uniform extra delay in [0, jitter_s] per frame (the kinematic simulator has none)", lo=0.0, hi=3600.0)
    neighbour_timeout_steps: int = _f(30, "a neighbour unheard for this long is no longer predicted (Eq. 14)", lo=1, hi=MAX_STEPS)


@dataclass(frozen=True)
class TargetModel:
    """How targets move."""

    speed_mps: float = _f(20.0, "target speed V_T (paper: 1 cell per step)", lo=0.0, hi=1000.0)
    border: str = _f("reflect", "at the area's edge a target 'reflect's like a billiard ball or 'stop's", choices=("reflect", "stop"))
    random_turn_deg: float = _f(30.0, "a randomly moving target turns by a uniform draw in +-this each step", lo=0.0, hi=180.0)


@dataclass(frozen=True)
class Target:
    """One ground target (paper Table 1)."""

    id: int = _f(1, "target label", lo=0, hi=65535)
    x_m: float = _f(0.0, "start position, east of the origin, within the area")
    y_m: float = _f(0.0, "start position, north of the origin, within the area")
    value: float = _f(10.0, "attack value (Eq. 5)", lo=0.0, hi=1e6)
    heading_deg: float = _f(0.0, "initial direction of motion, degrees counter-clockwise from east (not compass)", lo=-360.0, hi=360.0)
    motion: str = _f("straight", "'straight' or 'random'", choices=("straight", "random"))


@dataclass(frozen=True)
class Threat:
    """A circular threat zone."""

    id: int = _f(1, "threat label", lo=0, hi=65535)
    x_m: float = _f(0.0, "centre, east of the origin", lo=-MAX_AREA_M, hi=2 * MAX_AREA_M)
    y_m: float = _f(0.0, "centre, north of the origin", lo=-MAX_AREA_M, hi=2 * MAX_AREA_M)
    radius_m: float = _f(1000.0, "radius R_T; no UAV may be inside", lo=1.0, hi=MAX_AREA_M)


@dataclass(frozen=True)
class Rally:
    """A rally point: where an aircraft may go home to instead of its launch point (exported
    with the missions; the planner does not use it)."""

    id: int = _f(1, "rally point label", lo=0, hi=65535)
    x_m: float = _f(0.0, "east of the origin, within the area")
    y_m: float = _f(0.0, "north of the origin, within the area")
    alt_m: float | None = _f(None, "altitude above home; absent: the cruise altitude", lo=10.0, hi=5000.0)


@dataclass(frozen=True)
class Event:
    """Something that happens to a UAV at a step."""

    step: int = _f(0, "step at which it happens", lo=0, hi=MAX_STEPS)
    uav: int = _f(1, "the UAV's id", lo=1, hi=250)
    kind: str = _f("lost", "'lost': the UAV stops flying and reporting (in SITL its vehicle and planner stop)", choices=("lost",))


@dataclass(frozen=True)
class Scenario:
    """A whole mission: area, UAVs, targets, threats and planner parameters."""

    name: str = _f("custom", "name shown in outputs: one line of at most 100 printable characters")
    steps: int = _f(500, "default number of steps of a run", lo=1, hi=MAX_STEPS)
    area: Area = field(default_factory=Area, metadata={"doc": "the area"})
    uav_model: UavModel = field(default_factory=UavModel, metadata={"doc": "UAV performance"})
    aco: AcoParams = field(default_factory=AcoParams, metadata={"doc": "search parameters"})
    comm: CommParams = field(default_factory=CommParams, metadata={"doc": "communication"})
    target_model: TargetModel = field(default_factory=TargetModel, metadata={"doc": "target motion"})
    uav: tuple[UavStart, ...] = field(default=(), metadata={"doc": "the UAVs"})
    target: tuple[Target, ...] = field(default=(), metadata={"doc": "the targets"})
    threat: tuple[Threat, ...] = field(default=(), metadata={"doc": "the threats"})
    event: tuple[Event, ...] = field(default=(), metadata={"doc": "what happens to UAVs during the mission"})
    rally: tuple[Rally, ...] = field(default=(), metadata={"doc": "rally points, for the exported missions"})

    def lost_step(self, uav_id: int) -> int | None:
        """The step at which UAV ``uav_id`` is lost, or None."""
        return next((e.step for e in self.event if e.kind == "lost" and e.uav == uav_id), None)


# ---------------------------------------------------------------------------- loading

_TABLES = {"area": Area, "uav_model": UavModel, "aco": AcoParams, "comm": CommParams, "target_model": TargetModel}
_ARRAYS = {"uav": UavStart, "target": Target, "threat": Threat, "event": Event, "rally": Rally}


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]{1,64}")
_SHOW = reprlib.Repr()
_SHOW.maxstring, _SHOW.maxother, _SHOW.maxlist, _SHOW.maxdict = 40, 40, 4, 4


def show(value) -> str:
    """A value as an error message quotes it: one short line whatever it holds."""
    return _SHOW.repr(value)


def key_name(key: str) -> str:
    """A TOML key as an error message names it: as written when bare, quoted otherwise
    (so a key holding a newline or a very long one still gives one short line)."""
    return key if isinstance(key, str) and _BARE_KEY.fullmatch(key) else show(key)


def _base_type(tp):
    """float | None -> (float, True); int -> (int, False)."""
    args = typing.get_args(tp)
    if args and type(None) in args:
        return next(a for a in args if a is not type(None)), True
    return tp, False


def _convert(value, tp, where: str):
    base, _ = _base_type(tp)
    if base is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}: expected a number, got {show(value)}")
        if math.isnan(value):
            raise ScenarioError(f"{where}: expected a number, got nan")
        return float(value)
    if base is int:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected an integer, got {show(value)}")
        return value
    if base is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, got {show(value)}")
        return value
    raise ScenarioError(f"{where}: unsupported field type")  # pragma: no cover - schema bug


def check_field(value, meta, where: str) -> None:
    """ScenarioError ``where: problem`` unless ``value`` is within its field's range."""
    if value is None:
        return
    if isinstance(value, float) and math.isnan(value):
        raise ScenarioError(f"{where}: expected a number, got nan")
    if isinstance(value, float) and math.isinf(value) and not meta.get("inf_ok"):
        raise ScenarioError(f"{where}: must be finite, got {value}")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ScenarioError(f"{where}: must be one of {', '.join(map(repr, choices))}, got {show(value)}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta.get("lo_open") and value == lo)):
        op = ">" if meta.get("lo_open") else ">="
        raise ScenarioError(f"{where}: must be {op} {lo:g}, got {value:g}")
    if hi is not None and value > hi:
        raise ScenarioError(f"{where}: must be <= {hi:g}, got {value:g}")


def _build(cls, data, where: str):
    if not isinstance(data, dict):
        raise ScenarioError(f"{where}: expected a table, got {show(data)}")
    hints = typing.get_type_hints(cls)
    names = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ScenarioError(f"{where}.{key_name(unknown[0])}: unknown field (known: {', '.join(names)})")
    kwargs = {}
    for key, value in data.items():
        fw = f"{where}.{key}"
        value = _convert(value, hints[key], fw)
        check_field(value, names[key].metadata, fw)
        kwargs[key] = value
    return cls(**kwargs)


def scenario_from_dict(data: dict, source: str = "<scenario>") -> Scenario:
    """Build and validate a scenario from TOML-shaped data; errors name ``source``."""
    try:
        return _scenario_from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _scenario_from_dict(data: dict) -> Scenario:
    known = {"name", "steps", "base", *_TABLES, *_ARRAYS}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ScenarioError(f"{key_name(unknown[0])}: unknown field (known: {', '.join(sorted(known - {'base'}))})")
    kwargs = {}
    for key in ("name",):
        if key in data:
            kwargs[key] = _convert(data[key], str, key)
    if "steps" in data:
        kwargs["steps"] = _convert(data["steps"], int, "steps")
        check_field(kwargs["steps"], {"lo": 1, "hi": MAX_STEPS}, "steps")
    for key, cls in _TABLES.items():
        if key in data:
            kwargs[key] = _build(cls, data[key], key)
    for key, cls in _ARRAYS.items():
        if key in data:
            items = data[key]
            if not isinstance(items, list):
                raise ScenarioError(f"{key}: expected an array of tables ([[{key}]]), got {show(items)}")
            kwargs[key] = tuple(_build(cls, item, f"{key}[{i}]") for i, item in enumerate(items))
    sc = Scenario(**kwargs)
    _validate(sc)
    return sc


def _validate(sc: Scenario) -> None:
    """Checks that span fields; each names the field that breaks it."""
    if not sc.uav:
        raise ScenarioError("uav: a scenario needs at least one [[uav]]")
    if len(sc.name) > 100 or not sc.name.isprintable():
        raise ScenarioError(f"name: one line of at most 100 printable characters, got {show(sc.name)}")
    north = sc.area.origin_lat_deg + math.degrees(sc.area.height_m / EARTH_RADIUS_M)
    if abs(north) > 89.0:
        raise ScenarioError(f"area.height_m: the area's north edge would lie at latitude {north:.1f}, beyond +-89")
    w, h = sc.area.width_m, sc.area.height_m
    cells = math.ceil(w / sc.area.cell_m) * math.ceil(h / sc.area.cell_m)
    need = cells * (_GRID_BYTES_PER_CELL_PER_UAV * len(sc.uav) + 1)
    if need > GRID_MEMORY_BUDGET_BYTES:
        raise ScenarioError(f"area.cell_m: a {math.ceil(w / sc.area.cell_m):,} x {math.ceil(h / sc.area.cell_m):,} grid "
                            f"for {len(sc.uav)} UAVs would need {_size(need)}, over the budget of "
                            f"{_size(GRID_MEMORY_BUDGET_BYTES)}: use larger cells")
    # the footprints: each UAV's sensor disk (1 byte a cell) and pheromone kernel (4 bytes),
    # cropped to the grid, and the float64 arrays that build them
    reach = max(round(w / sc.area.cell_m), round(h / sc.area.cell_m), 1)
    n = len(sc.uav)
    for name, radius, per_uav in (("uav_model.detect_radius_m", sc.uav_model.detect_radius_m, 1),
                                  ("aco.local_radius_m", sc.aco.local_radius_m, 4)):
        side = 2 * min(math.floor(radius / sc.area.cell_m), reach) + 1
        need += side * side * (per_uav * (n + 1) + 24)
        if need > GRID_MEMORY_BUDGET_BYTES:
            raise ScenarioError(f"{name}: a footprint of {side:,} x {side:,} cells with the grid would need "
                                f"{_size(need)}, over the budget of {_size(GRID_MEMORY_BUDGET_BYTES)}: "
                                "use a smaller radius or larger cells")
    for key in ("uav", "target", "threat", "rally"):
        ids = [item.id for item in getattr(sc, key)]
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ScenarioError(f"{key}[{ids.index(dup[0], ids.index(dup[0]) + 1)}].id: duplicate id {dup[0]}")
    for key in ("uav", "target", "rally"):
        for i, item in enumerate(getattr(sc, key)):
            for coord, top in (("x_m", w), ("y_m", h)):
                v = getattr(item, coord)
                if not 0.0 <= v <= top:
                    raise ScenarioError(f"{key}[{i}].{coord}: {v:g} is outside the area [0, {top:g}]")
    joins = {u.id: u.join_step for u in sc.uav}
    lost: set[int] = set()
    for i, e in enumerate(sc.event):
        if e.uav not in joins:
            raise ScenarioError(f"event[{i}].uav: no [[uav]] has id {e.uav}")
        if e.step <= joins[e.uav]:
            raise ScenarioError(f"event[{i}].step: {e.step} is not after UAV {e.uav}'s join_step {joins[e.uav]}")
        if e.kind == "lost":
            if e.uav in lost:
                raise ScenarioError(f"event[{i}].uav: UAV {e.uav} is already lost")
            lost.add(e.uav)
    for i, u in enumerate(sc.uav):
        for t in sc.threat:
            limit = t.radius_m * sc.uav_model.threat_margin_ratio
            if math.hypot(u.x_m - t.x_m, u.y_m - t.y_m) < limit:
                raise ScenarioError(f"uav[{i}].x_m: the start lies within lambda * R_T of threat {t.id}")


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} EiB"  # pragma: no cover


def _range_text(meta) -> str:
    if meta.get("choices"):
        return ", ".join(map(repr, meta["choices"]))
    lo, hi = meta.get("lo"), meta.get("hi")
    low = "" if lo is None else (f"> {lo:g}" if meta.get("lo_open") else f">= {lo:g}")
    high = "" if hi is None else f"<= {hi:g}"
    text = " and ".join(t for t in (low, high) if t)
    return text + ("; inf allowed" if meta.get("inf_ok") else "")


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = {**out[key], **value}
        else:
            out[key] = copy.deepcopy(value)
    return out


def _read_toml(path: Path) -> dict:
    try:
        return read_toml(path)
    except InputError as exc:
        raise ScenarioError(str(exc)) from None


# ---------------------------------------------------------------------------- built-ins

def _paper_dict() -> dict:
    return tomllib.loads(resources.files("disomp_mav.scenarios").joinpath("paper.toml").read_text("utf-8"))


def _case1(d: dict) -> dict:
    d["name"] = "paper-case1"
    d["uav"] = d["uav"] + [{"id": 3, "x_m": 14000.0, "y_m": 12000.0}]
    return d


def _case2(d: dict) -> dict:
    d = _case1(d)
    d["name"] = "paper-case2"
    d["uav"][-1]["join_step"] = 172
    return d


def _case3(d: dict) -> dict:
    d["name"] = "paper-case3"
    for t in d["target"]:
        if t["id"] in (1, 4, 6, 8):
            t["motion"] = "random"
    return d


def _case4(d: dict) -> dict:
    d["name"] = "paper-case4"
    d["threat"] = [
        {"id": 1, "x_m": 12000.0, "y_m": 6000.0, "radius_m": 3600.0},
        {"id": 2, "x_m": 4000.0, "y_m": 14000.0, "radius_m": 3000.0},
        {"id": 3, "x_m": 16000.0, "y_m": 16000.0, "radius_m": 1000.0},
    ]
    return d


_BUILTINS = {
    "paper": lambda d: d,
    "paper-case1": _case1,
    "paper-case2": _case2,
    "paper-case3": _case3,
    "paper-case4": _case4,
}
BUILTIN_NAMES = tuple(_BUILTINS)
GENERATED_PREFIX = "random-"


def _generated(n: int) -> dict:
    """``random-N``: the paper's area and parameters with a cast drawn from N alone.

    2-8 UAVs, 6-12 targets at random positions with random headings and values (10-50),
    each moving randomly with probability 0.3, and 0-3 threats with random centres and radii
    (1-3.6 km, the paper's range) that keep off the UAVs' starts. The same N is the same
    scenario on every machine.
    """
    import numpy as np

    rng = np.random.default_rng([0x5CE7, n])
    d = _paper_dict()
    d["name"] = f"{GENERATED_PREFIX}{n}"
    w, h = d["area"]["width_m"], d["area"]["height_m"]
    threats = []
    for i in range(int(rng.integers(0, 4))):
        r = float(rng.uniform(1000.0, 3600.0))
        threats.append({"id": i + 1, "x_m": round(float(rng.uniform(r, w - r)), 1), "y_m": round(float(rng.uniform(r, h - r)), 1),
                        "radius_m": round(r, 1)})
    lam = d.get("uav_model", {}).get("threat_margin_ratio", 1.1)

    def clear(x, y, room):
        return all(math.hypot(x - t["x_m"], y - t["y_m"]) >= lam * t["radius_m"] + room for t in threats)

    uavs = []
    n_uavs = int(rng.integers(2, 9))
    while len(uavs) < n_uavs:
        x, y = float(rng.uniform(2000.0, w - 2000.0)), float(rng.uniform(2000.0, h - 2000.0))
        if clear(x, y, 1500.0) and all(math.hypot(x - u["x_m"], y - u["y_m"]) >= 1000.0 for u in uavs):
            uavs.append({"id": len(uavs) + 1, "x_m": round(x, 1), "y_m": round(y, 1)})
    d["uav"] = uavs
    d["threat"] = threats
    d["target"] = [
        {"id": i + 1, "x_m": round(float(rng.uniform(0.0, w)), 1), "y_m": round(float(rng.uniform(0.0, h)), 1),
         "value": float(rng.integers(1, 6) * 10), "heading_deg": round(float(rng.uniform(-180.0, 180.0)), 1),
         "motion": "random" if rng.random() < 0.3 else "straight"}
        for i in range(int(rng.integers(6, 13)))
    ]
    return d


def _builtin_dict(name: str) -> dict:
    if name.startswith(GENERATED_PREFIX):
        return _generated(int(name[len(GENERATED_PREFIX):]))
    return _BUILTINS[name](_paper_dict())


def is_builtin(name: str) -> bool:
    """A name of a built-in scenario: one of BUILTIN_NAMES, or random-N for a whole N >= 0."""
    tail = name[len(GENERATED_PREFIX):] if name.startswith(GENERATED_PREFIX) else None
    return name in _BUILTINS or (tail is not None and tail.isascii() and tail.isdigit() and len(tail) <= 9)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file by path (named by its ``name``, else for the
    file: ``mine.toml`` is ``mine``, whatever its ``base``)."""
    text = str(name_or_path)
    if is_builtin(text):
        return scenario_from_dict(_builtin_dict(text), f"built-in {text}")
    path = Path(text)
    if not path.suffix and not path.exists():
        raise ScenarioError(f"{text}: unknown scenario (built-in: {', '.join(BUILTIN_NAMES)}, {GENERATED_PREFIX}N; "
                            "or a path to a .toml file)")
    data = _read_toml(path)
    if "name" not in data:
        data["name"] = path.stem   # a file's scenario is its own, not its base's: named for the file
    base = data.pop("base", None)
    if base is not None:
        if not isinstance(base, str) or not is_builtin(base):
            raise ScenarioError(f"{path}: base: unknown built-in {show(base)} (built-in: {', '.join(BUILTIN_NAMES)}, {GENERATED_PREFIX}N)")
        data = _merge(_builtin_dict(base), data)
    return scenario_from_dict(data, str(path))


# ---------------------------------------------------------------------------- writing

def scenario_to_dict(sc: Scenario) -> dict:
    """TOML-shaped data (absent optionals left out) that loads back to an equal scenario."""

    def clean(obj):
        if isinstance(obj, dict):
            return {k: clean(v) for k, v in obj.items() if v is not None}
        if isinstance(obj, (list, tuple)):
            return [clean(v) for v in obj]
        return obj

    return clean(dataclasses.asdict(sc))


def mission_fingerprint(sc: Scenario) -> int:
    """A CRC-32 of what a run's mission measures depend on and flying it at another airspeed
    does not change: the area, R_S, the UAVs, targets, threats and events. A log that carries
    it (DISOMP_MISSION) can tell its scenario from another of the same name."""
    d = scenario_to_dict(sc)
    keep = {k: d.get(k) for k in ("area", "uav", "target", "threat", "event")}
    keep["detect_radius_m"] = sc.uav_model.detect_radius_m
    return zlib.crc32(json.dumps(keep, sort_keys=True).encode())


def scenario_to_toml(sc: Scenario) -> str:
    """The scenario as a TOML document."""
    return tomli_w.dumps(scenario_to_dict(sc))


def field_rows(cls, table: str, skip=()) -> list[str]:
    """Markdown rows ``| table | field | default | range | meaning |`` of a dataclass whose
    fields were made by :func:`spec_field`."""
    rows = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        default = f.default if f.default is not dataclasses.MISSING else ""
        shown = "absent" if default is None else (f"`{default!r}`" if isinstance(default, str) else f"`{default}`")
        rows.append(f"| {table} | `{f.name}` | {shown} | {_range_text(f.metadata)} | {f.metadata['doc']} |")
    return rows


def fields_table() -> str:
    """A Markdown table of every scenario field: table, name, default, meaning."""
    rows = ["| table | field | default | range | meaning |", "|---|---|---|---|---|"]
    for key, cls in [("", Scenario), *_TABLES.items(), *(( f"[[{k}]]", c) for k, c in _ARRAYS.items())]:
        rows += field_rows(cls, key or "(top)", skip=(_TABLES | _ARRAYS) if key == "" else ())
    return "\n".join(rows) + "\n"
