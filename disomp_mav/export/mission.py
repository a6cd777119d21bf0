"""Missions for real autopilots: built from a run, written and read as QGC WPL 110 and as
QGroundControl ``.plan`` files.

A UAV's mission is its flown path thinned to waypoints (:mod:`.thin`) at one altitude above
home: a DO_CHANGE_SPEED to the aircraft's airspeed first, a NAV_WAYPOINT per kept point, and
at the end a NAV_LOITER_UNLIM over the last point (``at_end="loiter"``, the default: the
aircraft circles where its search ended, as ``disomp agent`` leaves it), a
NAV_RETURN_TO_LAUNCH (``"rtl"``) or nothing (``"none"``: ArduPlane then returns home by
itself). The scenario's threats become exclusion circles of the geofence (radius R_T, the
real danger; the planner keeps lambda * R_T), its rally points rally items.

Files follow what the tools write and read:

- WPL: ``QGC WPL 110``, tab-separated, home as row 0 (frame 0, absolute altitude), the items
  from row 1 in GLOBAL_RELATIVE_ALT (frame 3), DO commands in frame 2; as MAVProxy's
  ``wp save`` and Mission Planner write it (latitudes and longitudes to 8 decimals).
- ``.plan``: QGroundControl's version 1 JSON, as MAVSDK's MissionRaw imports it: integer
  versions (``mission`` 2, ``geoFence`` 2, ``rallyPoints`` 2), ``autoContinue`` a boolean,
  no NaN (ArduPilot refuses NaN outside a waypoint's param4), firmware and vehicle type
  (ArduPilot fixed-wing by default, PX4 with ``firmware="px4"``).

A bad file stops with :class:`MissionFileError`: one line naming the file, the line or key,
and the problem.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..geodesy import LocalFrame
from ..mavlink.ardupilot_store import LOCATION_COMMANDS, nan_refused
from ..inputs import InputError, read_bounded
from .run_dir import RunData
from .thin import Thinned, thin_path

__all__ = ["Item", "Mission", "ExportOptions", "MissionFileError", "uav_mission", "write_wpl", "read_wpl",
           "write_plan", "read_plan", "read_mission", "CMD", "FRAME", "MISSION", "FENCE", "RALLY",
           "default_tolerance_m"]

MISSION, FENCE, RALLY = 0, 1, 2  # MAV_MISSION_TYPE


class CMD:
    WAYPOINT = 16
    LOITER_UNLIM = 17
    LOITER_TURNS = 18
    LOITER_TIME = 19
    RETURN_TO_LAUNCH = 20
    LAND = 21
    TAKEOFF = 22
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    FENCE_RETURN_POINT = 5000
    FENCE_POLYGON_INCLUSION = 5001
    FENCE_POLYGON_EXCLUSION = 5002
    FENCE_CIRCLE_INCLUSION = 5003
    FENCE_CIRCLE_EXCLUSION = 5004
    RALLY_POINT = 5100


class FRAME:
    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3
    GLOBAL_INT = 5
    GLOBAL_RELATIVE_ALT_INT = 6
    GLOBAL_TERRAIN_ALT = 10
    GLOBAL_TERRAIN_ALT_INT = 11


_FRAMES = {0, 2, 3, 5, 6, 10, 11}
_RALLY_FRAMES = {0, 3, 5, 6, 10, 11}
_FIRMWARE = {"ardupilot": 3, "px4": 12}  # MAV_AUTOPILOT, as .plan's firmwareType
_FIXED_WING = 1                          # MAV_TYPE


def _known_commands() -> frozenset[int]:
    from pymavlink.dialects.v20 import ardupilotmega as M

    return frozenset(M.enums["MAV_CMD"])


_MAV_CMDS = _known_commands()


class MissionFileError(ValueError):
    """A mission file that cannot be used; one line naming the file, the line or key, the problem."""


@dataclass(frozen=True)
class Item:
    """One mission item as a file holds it: degrees and metres (``alt_m`` in ``frame``)."""

    command: int
    frame: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0
    autocontinue: bool = True
    mission_type: int = MISSION

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)


@dataclass
class Mission:
    """Home (lat, lon, alt AMSL; None when the file has none), the mission items without
    home, the geofence and the rally points."""

    home: tuple[float, float, float] | None
    items: list[Item]
    fence: list[Item] = field(default_factory=list)
    rally: list[Item] = field(default_factory=list)
    firmware: str = "ardupilot"
    cruise_speed_mps: float | None = None
    source: str | None = None   # "wpl", "plan", "fence" or "rally" when read from a file: what it carries


@dataclass(frozen=True)
class ExportOptions:
    """How a path becomes a mission. None takes the default written beside each field."""

    tolerance_m: float | None = None   # a fifth of the scenario's turn radius (52 m on `paper`)
    alt_m: float | None = None         # above home: the scenario's cruise_alt_m
    acceptance_m: float = 0.0          # NAV_WAYPOINT param2; 0: the autopilot's WP_RADIUS
    speed_mps: float | None = None     # a DO_CHANGE_SPEED to this airspeed first; None: no such item
    at_end: str = "loiter"             # "loiter", "rtl" or "none"
    firmware: str = "ardupilot"        # "ardupilot" or "px4"


def default_tolerance_m(turn_radius_m: float) -> float:
    """The default cross-track tolerance: a fifth of the turn radius (52 m on ``paper``), at
    least 5 m. About what the aircraft deviates from its planned steps anyway (its tracking
    error in SITL stays under 50 m), so the thinning adds little to it, while the planner's
    small step-to-step corrections no longer each need a waypoint."""
    return max(5.0, round(0.2 * turn_radius_m, 1))


def uav_mission(run: RunData, uav: int, opts: ExportOptions = ExportOptions()) -> tuple[Mission, Thinned, list]:
    """UAV ``uav``'s mission from ``run``: (the mission, the thinning, the kept points in local metres)."""
    if uav not in run.paths:
        raise ValueError(f"the run has no UAV {uav} (its UAVs: {', '.join(map(str, run.uavs))})")
    if opts.at_end not in ("loiter", "rtl", "none"):
        raise ValueError(f"at_end: 'loiter', 'rtl' or 'none', not {opts.at_end!r}")
    if opts.firmware not in _FIRMWARE:
        raise ValueError(f"firmware: 'ardupilot' or 'px4', not {opts.firmware!r}")
    sc = run.scenario
    m = sc.uav_model
    frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
    rows = run.paths[uav]
    pts = [(x, y) for _, _, x, y in rows]
    tol = default_tolerance_m(m.turn_radius_m) if opts.tolerance_m is None else opts.tolerance_m
    thinned = thin_path(pts, tol, m.turn_radius_m)
    kept = [pts[i] for i in thinned.keep]
    alt = m.cruise_alt_m if opts.alt_m is None else opts.alt_m
    lat0, lon0 = frame.to_global(*pts[0])
    home = (lat0, lon0, sc.area.origin_alt_m)
    items: list[Item] = []
    if opts.speed_mps is not None:
        items.append(Item(CMD.DO_CHANGE_SPEED, FRAME.MISSION, 0.0, float(opts.speed_mps), -1.0, 0.0))
    for x, y in kept:
        lat, lon = frame.to_global(x, y)
        items.append(Item(CMD.WAYPOINT, FRAME.GLOBAL_RELATIVE_ALT, 0.0, float(opts.acceptance_m), 0.0, 0.0, lat, lon, alt))
    last = items[-1]
    if opts.at_end == "loiter":
        items.append(Item(CMD.LOITER_UNLIM, FRAME.GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0, 0.0, last.lat_deg, last.lon_deg, alt))
    elif opts.at_end == "rtl":
        items.append(Item(CMD.RETURN_TO_LAUNCH, FRAME.MISSION))
    fence = []
    for t in sc.threat:
        lat, lon = frame.to_global(t.x_m, t.y_m)
        fence.append(Item(CMD.FENCE_CIRCLE_EXCLUSION, FRAME.GLOBAL, float(t.radius_m), 0.0, 0.0, 0.0, lat, lon, 0.0,
                          autocontinue=False, mission_type=FENCE))
    rally = []
    for r in sc.rally:
        lat, lon = frame.to_global(r.x_m, r.y_m)
        rally.append(Item(CMD.RALLY_POINT, FRAME.GLOBAL_RELATIVE_ALT, 0.0, 0.0, 0.0, 0.0, lat, lon,
                          alt if r.alt_m is None else r.alt_m, autocontinue=False, mission_type=RALLY))
    return Mission(home, items, fence, rally, opts.firmware, opts.speed_mps), thinned, kept


# ---------------------------------------------------------------------------- WPL

WPL_HEADER = "QGC WPL 110"


def _wpl_row(seq: int, current: int, it: Item) -> str:
    p = "\t".join(f"{v:.6f}" for v in it.params)
    return (f"{seq}\t{current}\t{it.frame}\t{it.command}\t{p}\t{it.lat_deg:.8f}\t{it.lon_deg:.8f}\t{it.alt_m:.6f}"
            f"\t{int(it.autocontinue)}")


def wpl_text(items: list[Item], home: tuple[float, float, float] | None) -> str:
    """A WPL file: home as row 0 when given (a mission), else the items from row 0 (a fence
    or rally file, as MAVProxy's ``fence save`` writes them)."""
    rows = [WPL_HEADER]
    if home is not None:
        rows.append(_wpl_row(0, 1, Item(CMD.WAYPOINT, FRAME.GLOBAL, lat_deg=home[0], lon_deg=home[1], alt_m=home[2])))
    first = len(rows) - 1
    rows += [_wpl_row(first + k, 0, it) for k, it in enumerate(items)]
    return "\n".join(rows) + "\n"


def write_wpl(mission: Mission, path: str | Path) -> Path:
    """The mission as a WPL file (home in row 0). A mission without a home (downloaded from
    PX4, which keeps none in its list) gets the first waypoint's position at altitude 0 in
    row 0, so that the file keeps the convention every WPL reader expects."""
    home = mission.home
    if home is None:
        first = next((it for it in mission.items if it.frame != FRAME.MISSION), None)
        home = (first.lat_deg, first.lon_deg, 0.0) if first is not None else (0.0, 0.0, 0.0)
    p = Path(path)
    p.write_text(wpl_text(mission.items, home), encoding="utf-8")
    return p


def _check_item(it: Item, where: str, nan_ok: bool = False) -> None:
    """Refuse what no autopilot can take; and, unless ``nan_ok`` (a PX4 plan), a NaN parameter
    where ArduPilot refuses one."""
    if it.command not in _MAV_CMDS:
        raise MissionFileError(f"{where}: unknown command {it.command}")
    if it.frame not in _FRAMES:
        raise MissionFileError(f"{where}: unknown or unsupported frame {it.frame}")
    for n, v in enumerate(it.params, start=1):
        if math.isinf(v):
            raise MissionFileError(f"{where}: param{n} is infinite")
    bad = None if nan_ok else nan_refused(it.command, it.params)
    if bad is not None:
        raise MissionFileError(f"{where}: param{bad} is NaN (null in a .plan), which ArduPilot refuses there "
                               f"(MAV_MISSION_INVALID_PARAM{bad}): give it a number")
    if it.frame != FRAME.MISSION:
        if not -90.0 <= it.lat_deg <= 90.0:
            raise MissionFileError(f"{where}: latitude {it.lat_deg:g} is outside -90..90")
        if not -180.0 <= it.lon_deg <= 180.0:
            raise MissionFileError(f"{where}: longitude {it.lon_deg:g} is outside -180..180")
    if math.isinf(it.alt_m) or (math.isnan(it.alt_m) and it.command in LOCATION_COMMANDS):
        raise MissionFileError(f"{where}: altitude {it.alt_m} is not a finite number")


def _read_text(path: str | Path) -> str:
    try:
        data = read_bounded(path, 64 << 20)
    except InputError as exc:
        raise MissionFileError(str(exc)) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionFileError(f"{path}: not UTF-8 text (byte {exc.start})") from None


_WPL_COLUMNS = ("INDEX", "CURRENT_WP", "COORD_FRAME", "COMMAND", "PARAM1", "PARAM2", "PARAM3", "PARAM4",
                "LAT", "LON", "ALT", "AUTOCONTINUE")


def parse_wpl(text: str, source: str, mission_type: int = MISSION) -> tuple[tuple[float, float, float] | None, list[Item]]:
    """(home, items) of WPL text: for a mission, row 0 is home (as ArduPilot stores it)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() not in ("QGC WPL 110", "QGC WPL 100"):
        got = lines[0].strip()[:40] if lines else ""
        raise MissionFileError(f"{source}: line 1: expected the header 'QGC WPL 110', got {got!r}")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.startswith("#"):
            continue
        cols = line.split()
        if len(cols) != 12:
            raise MissionFileError(f"{source}: line {n}: expected 12 columns ({' '.join(_WPL_COLUMNS)}), got {len(cols)}")
        values = []
        for k, (name, text_v) in enumerate(zip(_WPL_COLUMNS, cols)):
            try:
                values.append(int(text_v) if k in (0, 1, 2, 3, 11) else float(text_v))
            except ValueError:
                kind = "a whole number" if k in (0, 1, 2, 3, 11) else "a number"
                raise MissionFileError(f"{source}: line {n}: {name} is not {kind}: {text_v[:20]!r}") from None
        seq, cur, frame, cmd, p1, p2, p3, p4, lat, lon, alt, ac = values
        it = Item(cmd, frame, p1, p2, p3, p4, lat, lon, alt, bool(ac), mission_type)
        _check_item(it, f"{source}: line {n}")
        rows.append((seq, it))
    home = None
    if mission_type == MISSION and rows and rows[0][0] == 0 and rows[0][1].command in (CMD.WAYPOINT, 0):
        h = rows.pop(0)[1]
        home = (h.lat_deg, h.lon_deg, h.alt_m)
    return home, [it for _, it in rows]


def read_wpl(path: str | Path) -> Mission:
    """A WPL mission file (home in row 0)."""
    home, items = parse_wpl(_read_text(path), str(path))
    return Mission(home, items, source="wpl")


# ---------------------------------------------------------------------------- .plan

def _plan_item(it: Item, seq: int) -> dict:
    d = {"type": "SimpleItem", "autoContinue": bool(it.autocontinue), "command": it.command, "doJumpId": seq,
         "frame": it.frame, "params": [it.param1, it.param2, it.param3, it.param4, it.lat_deg, it.lon_deg, it.alt_m]}
    if it.frame == FRAME.GLOBAL_RELATIVE_ALT:
        d.update(AltitudeMode=1, Altitude=it.alt_m, AMSLAltAboveTerrain=None)
    return d


def plan_dict(mission: Mission) -> dict:
    """The mission as QGroundControl ``.plan`` JSON (version 1)."""
    home = mission.home or (0.0, 0.0, 0.0)
    circles = [{"circle": {"center": [f.lat_deg, f.lon_deg], "radius": f.param1},
                "inclusion": f.command == CMD.FENCE_CIRCLE_INCLUSION, "version": 1}
               for f in mission.fence if f.command in (CMD.FENCE_CIRCLE_EXCLUSION, CMD.FENCE_CIRCLE_INCLUSION)]
    polygons, k = [], 0
    fence = mission.fence
    while k < len(fence):
        f = fence[k]
        if f.command in (CMD.FENCE_POLYGON_INCLUSION, CMD.FENCE_POLYGON_EXCLUSION):
            n = max(1, int(f.param1))
            vertices = fence[k:k + n]
            polygons.append({"inclusion": f.command == CMD.FENCE_POLYGON_INCLUSION,
                             "polygon": [[v.lat_deg, v.lon_deg] for v in vertices], "version": 1})
            k += n
        else:
            k += 1
    return {
        "fileType": "Plan",
        "groundStation": "QGroundControl",
        "version": 1,
        "mission": {
            "version": 2,
            "firmwareType": _FIRMWARE[mission.firmware],
            "vehicleType": _FIXED_WING,
            "cruiseSpeed": _cruise_speed(mission),
            "hoverSpeed": 5.0,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": list(home),
            "items": [_plan_item(it, seq) for seq, it in enumerate(mission.items, start=1)],
        },
        "geoFence": {"version": 2, "circles": circles, "polygons": polygons},
        "rallyPoints": _rally_json(mission.rally),
    }


def write_plan(mission: Mission, path: str | Path) -> Path:
    """The mission as a QGroundControl ``.plan`` file."""
    p = Path(path)
    p.write_text(json.dumps(plan_dict(mission), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return p


def _get(d, key: str, where: str, kind, source: str):
    if not isinstance(d, dict) or key not in d:
        raise MissionFileError(f"{source}: {where}{key}: missing")
    v = d[key]
    ok = (isinstance(v, kind) and not (kind in (int, float, (int, float)) and isinstance(v, bool))) if kind is not None else True
    if not ok:
        names = {list: "a list", dict: "an object", str: "a string", int: "a whole number", bool: "true or false",
                 (int, float): "a number"}
        raise MissionFileError(f"{source}: {where}{key}: expected {names.get(kind, kind)}, got {json.dumps(v)[:40]}")
    return v


def _number(v, where: str, source: str, nan_ok: bool = False) -> float:
    if v is None and nan_ok:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise MissionFileError(f"{source}: {where}: expected a number, got {json.dumps(v)[:40]}")
    return float(v)


def _lat_lon(v, where: str, source: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise MissionFileError(f"{source}: {where}: expected [lat, lon]")
    return _number(v[0], where, source), _number(v[1], where, source)


def _list_or_empty(d: dict, key: str, where: str, source: str) -> list:
    return _get(d, key, where, list, source) if key in d else []


# QGroundControl's complex items whose file keeps the items QGroundControl sends for them
# ("TransectStyleComplexItem"."Items", which QGroundControl uploads as loaded), and the versions
# of them QGroundControl reads
_EXPANDED_COMPLEX = {"survey": (4, 5), "CorridorScan": (3,)}


def _plan_simple_item(raw, where: str, source: str, nan_ok: bool) -> Item:
    """A QGroundControl SimpleItem: ``params`` of 7 (the .plan form), or ``coordinate`` and 4
    params (QGroundControl's older form, which it still reads), or QGC's first ``.mission``
    form (``param1`` .. ``param4`` and ``coordinate``)."""
    if not isinstance(raw, dict):
        raise MissionFileError(f"{source}: {where}: expected an object")
    kind = raw.get("type")
    if kind not in ("SimpleItem", "missionItem"):
        raise MissionFileError(f"{source}: {where}.type: expected SimpleItem or ComplexItem, got {json.dumps(kind)[:40]}")
    cmd = _get(raw, "command", f"{where}.", int, source)
    frame = _get(raw, "frame", f"{where}.", int, source)
    ac = _get(raw, "autoContinue", f"{where}.", bool, source)
    if kind == "missionItem":
        params = [raw.get(f"param{n}") for n in range(1, 5)]
        params += list(_get(raw, "coordinate", f"{where}.", list, source))
        key = "param1..4, coordinate"
    elif "coordinate" in raw:
        params = list(_get(raw, "params", f"{where}.", list, source))
        if len(params) != 4:
            raise MissionFileError(f"{source}: {where}.params: expected 4 values beside a coordinate, got {len(params)}")
        params += list(_get(raw, "coordinate", f"{where}.", list, source))
        key = "params+coordinate"
    else:
        params = _get(raw, "params", f"{where}.", list, source)
        key = "params"
    if len(params) != 7:
        raise MissionFileError(f"{source}: {where}.{key.split(',')[0]}: expected 7 values in all, got {len(params)}")
    if params[6] is None and cmd in LOCATION_COMMANDS:
        mode = raw.get("AltitudeMode")
        why = ("QGroundControl computes this item's altitude from terrain data when it uploads"
               if mode == 3 or kind == "SimpleItem" else "it has no altitude")
        raise MissionFileError(f"{source}: {where}.params[6]: no altitude ({why}): give the altitude, or upload "
                               "this plan from QGroundControl")
    vals = [_number(v, f"{where}.params[{n}]", source, nan_ok=True) for n, v in enumerate(params)]
    it = Item(cmd, frame, *vals[:4], *(0.0 if math.isnan(v) else v for v in vals[4:6]), vals[6], ac)
    _check_item(it, f"{source}: {where}", nan_ok=nan_ok)
    return it


def _plan_complex_item(raw: dict, where: str, source: str, nan_ok: bool) -> list[Item]:
    """A survey or corridor scan as the items its file keeps, which is what QGroundControl
    uploads for it; any other complex item is refused, naming it."""
    sub = raw.get("complexItemType")
    versions = _EXPANDED_COMPLEX.get(sub)
    if versions is None:
        raise MissionFileError(f"{source}: {where}: a QGroundControl {json.dumps(sub)[:30]} complex item is not "
                               "supported (QGroundControl builds its items when it uploads, and its file does not keep "
                               "them): upload this plan from QGroundControl, or save its items from there after an "
                               "upload")
    version = raw.get("version")
    if version not in versions:
        raise MissionFileError(f"{source}: {where}.version: a {sub} of version {json.dumps(version)[:20]}; QGroundControl "
                               f"reads versions {', '.join(map(str, versions))}")
    saved = raw.get("TransectStyleComplexItem", {}).get("Items") if isinstance(raw.get("TransectStyleComplexItem"), dict) else None
    if not isinstance(saved, list) or not saved:
        raise MissionFileError(f"{source}: {where}.TransectStyleComplexItem.Items: this {sub} keeps no items, which "
                               "QGroundControl would build from its polygon and camera: open and save it in "
                               "QGroundControl")
    return [_plan_simple_item(r, f"{where}.TransectStyleComplexItem.Items[{n}]", source, nan_ok)
            for n, r in enumerate(saved)]


def _plan_items(raw_items: list, where: str, source: str, nan_ok: bool) -> list[Item]:
    items = []
    for k, raw in enumerate(raw_items):
        w = f"{where}[{k}]"
        if isinstance(raw, dict) and raw.get("type") == "ComplexItem":
            items += _plan_complex_item(raw, w, source, nan_ok)
        else:
            items.append(_plan_simple_item(raw, w, source, nan_ok))
    return items


def _plan_home(mission: dict, where: str, source: str):
    home_v = _get(mission, "plannedHomePosition", where, list, source)
    if len(home_v) != 3:
        raise MissionFileError(f"{source}: {where}plannedHomePosition: expected [lat, lon, alt]")
    return tuple(_number(v, f"{where}plannedHomePosition[{k}]", source) for k, v in enumerate(home_v))


def parse_legacy_mission(doc: dict, source: str) -> Mission:
    """QGroundControl's ``.mission`` file, from before ``.plan``: a JSON object with ``items``
    (version 1: ``missionItem`` with ``param1`` .. ``param4``; version 2: SimpleItem) and, in
    version 2, ``plannedHomePosition``. QGroundControl still opens them."""
    version = _get(doc, "version", "", int, source) if "version" in doc else 1
    if version not in (1, 2):
        raise MissionFileError(f"{source}: version: expected 1 or 2 for a QGroundControl .mission file, got {version}")
    firmware = "px4" if doc.get("firmwareType", doc.get("MAV_AUTOPILOT")) == 12 else "ardupilot"
    home = _plan_home(doc, "", source) if "plannedHomePosition" in doc else None
    items = _plan_items(_get(doc, "items", "", list, source), "items", source, nan_ok=firmware == "px4")
    return Mission(home, items, firmware=firmware, source="plan")


def parse_plan(text: str, source: str) -> Mission:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{source}: not JSON: {exc.msg} (line {exc.lineno}, column {exc.colno})") from None
    if not isinstance(doc, dict):
        raise MissionFileError(f"{source}: not a .plan file (expected a JSON object)")
    if "fileType" not in doc and "items" in doc:
        return parse_legacy_mission(doc, source)
    if doc.get("fileType") != "Plan":
        raise MissionFileError(f"{source}: fileType: expected \"Plan\", got {json.dumps(doc.get('fileType'))[:40]}")
    if _get(doc, "version", "", int, source) != 1:
        raise MissionFileError(f"{source}: version: expected 1, got {doc['version']}")
    mission = doc.get("mission", {})  # a plan may hold only a fence or rally points
    if not isinstance(mission, dict):
        raise MissionFileError(f"{source}: mission: expected an object")
    firmware = {v: k for k, v in _FIRMWARE.items()}.get(mission.get("firmwareType"), "ardupilot")
    home, items = None, []
    if mission:
        if _get(mission, "version", "mission.", int, source) != 2:
            raise MissionFileError(f"{source}: mission.version: expected 2, got {mission['version']}")
        home = _plan_home(mission, "mission.", source)
        items = _plan_items(_get(mission, "items", "mission.", list, source), "mission.items", source,
                            nan_ok=firmware == "px4")
    fence_doc = _get(doc, "geoFence", "", dict, source) if "geoFence" in doc else {}
    fence = []
    if fence_doc.get("version") == 1 and fence_doc.get("polygon"):  # version 1: one inclusion polygon
        fence_doc = dict(fence_doc, polygons=[{"inclusion": True, "polygon": fence_doc["polygon"]}])
    if fence_doc.get("breachReturn") is not None:  # where ArduPilot returns to on a breach
        ret = fence_doc["breachReturn"]
        if not isinstance(ret, list) or len(ret) not in (2, 3):
            raise MissionFileError(f"{source}: geoFence.breachReturn: expected [lat, lon, alt]")
        lat, lon = _lat_lon(ret[:2], "geoFence.breachReturn", source)
        it = Item(CMD.FENCE_RETURN_POINT, FRAME.GLOBAL, lat_deg=lat, lon_deg=lon, autocontinue=False,
                  mission_type=FENCE)
        _check_item(it, f"{source}: geoFence.breachReturn")
        fence.append(it)
    for k, c in enumerate(_list_or_empty(fence_doc, "circles", "geoFence.", source)):
        where = f"geoFence.circles[{k}]"
        if c.get("homeCentered"):
            raise MissionFileError(f"{source}: {where}.homeCentered: a circle centred on the vehicle's home when it "
                                   "is uploaded is not supported: give the circle a fixed centre")
        circle = _get(c, "circle", f"{where}.", dict, source)
        lat, lon = _lat_lon(circle.get("center"), f"{where}.circle.center", source)
        r = _number(circle.get("radius"), f"{where}.circle.radius", source)
        if not r > 0:
            raise MissionFileError(f"{source}: {where}.circle.radius: must be > 0, got {r:g}")
        inclusion = bool(c.get("inclusion", False))
        it = Item(CMD.FENCE_CIRCLE_INCLUSION if inclusion else CMD.FENCE_CIRCLE_EXCLUSION, FRAME.GLOBAL, r,
                  lat_deg=lat, lon_deg=lon, autocontinue=False, mission_type=FENCE)
        _check_item(it, f"{source}: {where}")
        fence.append(it)
    for k, poly in enumerate(_list_or_empty(fence_doc, "polygons", "geoFence.", source)):
        where = f"geoFence.polygons[{k}]"
        vertices = _get(poly, "polygon", f"{where}.", list, source)
        if len(vertices) < 3:
            raise MissionFileError(f"{source}: {where}.polygon: a polygon needs at least 3 vertices")
        cmd = CMD.FENCE_POLYGON_INCLUSION if poly.get("inclusion", True) else CMD.FENCE_POLYGON_EXCLUSION
        for n, v in enumerate(vertices):
            lat, lon = _lat_lon(v, f"{where}.polygon[{n}]", source)
            it = Item(cmd, FRAME.GLOBAL, float(len(vertices)), lat_deg=lat, lon_deg=lon, autocontinue=False,
                      mission_type=FENCE)
            _check_item(it, f"{source}: {where}.polygon[{n}]")
            fence.append(it)
    rally_doc = _get(doc, "rallyPoints", "", dict, source) if "rallyPoints" in doc else {}
    rally = []
    for k, pt in enumerate(_list_or_empty(rally_doc, "points", "rallyPoints.", source)):
        where = f"rallyPoints.points[{k}]"
        frame = FRAME.GLOBAL_RELATIVE_ALT  # versions 1 and 2: above home, as QGroundControl writes them
        if isinstance(pt, dict):  # QGC's version 3: {"coordinate": [...], "frame": N}
            frame = pt.get("frame", frame)
            if isinstance(frame, bool) or frame not in _RALLY_FRAMES:
                raise MissionFileError(f"{source}: {where}.frame: {frame!r} is not a rally frame "
                                       f"(0 AMSL, 3 above home, 10 above terrain, or their _INT twins 5, 6, 11)")
            pt = pt.get("coordinate")
        if not isinstance(pt, list) or len(pt) != 3:
            raise MissionFileError(f"{source}: {where}: expected [lat, lon, alt]")
        lat, lon, alt = (_number(v, where, source) for v in pt)
        it = Item(CMD.RALLY_POINT, frame, lat_deg=lat, lon_deg=lon, alt_m=alt, autocontinue=False,
                  mission_type=RALLY)
        _check_item(it, f"{source}: {where}")
        rally.append(it)
    if not mission and not fence and not rally:
        raise MissionFileError(f"{source}: no mission, fence or rally points: nothing to upload")
    cruise = mission.get("cruiseSpeed")
    return Mission(home, items, fence, rally, firmware, float(cruise) if isinstance(cruise, (int, float))
                   and not isinstance(cruise, bool) else None, source="plan")


def _cruise_speed(mission: Mission) -> float:
    """The mission's airspeed: the one it was made for, else its first DO_CHANGE_SPEED of an
    airspeed (what a downloaded mission holds), else QGroundControl's default, 15 m/s."""
    if mission.cruise_speed_mps:
        return mission.cruise_speed_mps
    for it in mission.items:
        if it.command == CMD.DO_CHANGE_SPEED and it.param1 == 0.0 and it.param2 > 0:  # speed type 0: airspeed
            return it.param2
    return 15.0


def _rally_json(rally: list[Item]) -> dict:
    """Version 2 (points above home, as MAVSDK imports them) when every point is above home;
    else version 3, each point with its frame, so that an AMSL point stays AMSL."""
    if all(r.frame in (FRAME.GLOBAL_RELATIVE_ALT, FRAME.GLOBAL_RELATIVE_ALT_INT) for r in rally):
        return {"version": 2, "points": [[r.lat_deg, r.lon_deg, r.alt_m] for r in rally]}
    return {"version": 3, "points": [{"coordinate": [r.lat_deg, r.lon_deg, r.alt_m], "frame": r.frame} for r in rally]}


def read_plan(path: str | Path) -> Mission:
    """A QGroundControl ``.plan`` file."""
    return parse_plan(_read_text(path), str(path))


def _finite(text: str, what: str, where: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise MissionFileError(f"{where}: {what} {text[:20]!r} is not a number") from None
    if not math.isfinite(v):
        raise MissionFileError(f"{where}: {what} {text[:20]!r} is not a finite number")
    return v


def _data_lines(text: str):
    for n, line in enumerate(text.splitlines(), start=1):
        if line.strip() and not line.lstrip().startswith("#"):
            yield n, line.split()


def parse_fence_list(text: str, source: str) -> list[Item]:
    """MAVProxy's fence list (``fence save``, pymavlink's MAVFenceLoader): one ``lat lon`` per
    line, the return point first, then the polygon's vertices with the first one again at the
    end. As the mission protocol carries it: a return point (5000) and an inclusion polygon
    (5001) of the vertices, the closing repeat dropped."""
    pts = []
    for n, cols in _data_lines(text):
        where = f"{source}: line {n}"
        if len(cols) != 2:
            raise MissionFileError(f"{where}: expected 'lat lon', got {len(cols)} columns")
        lat, lon = (_finite(c, w, where) for c, w in zip(cols, ("latitude", "longitude")))
        if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
            raise MissionFileError(f"{where}: {lat:g}, {lon:g} is not a position")
        pts.append((lat, lon))
    vertices = pts[1:]
    if len(vertices) > 1 and vertices[-1] == vertices[0]:
        vertices = vertices[:-1]
    if len(vertices) < 3:
        raise MissionFileError(f"{source}: a fence list needs a return point and at least 3 vertices, got "
                               f"{len(pts)} points")
    ret = Item(CMD.FENCE_RETURN_POINT, FRAME.GLOBAL, lat_deg=pts[0][0], lon_deg=pts[0][1], autocontinue=False,
               mission_type=FENCE)
    return [ret] + [Item(CMD.FENCE_POLYGON_INCLUSION, FRAME.GLOBAL, float(len(vertices)), lat_deg=lat, lon_deg=lon,
                         autocontinue=False, mission_type=FENCE) for lat, lon in vertices]


def parse_rally_list(text: str, source: str) -> list[Item]:
    """MAVProxy's rally list (``rally save``, pymavlink's MAVRallyLoader): ``RALLY lat lon alt
    break_alt land_dir flags`` per line, altitudes above home. The mission protocol carries a
    rally point's position and altitude only: a line with a break altitude, landing direction or
    flags is refused rather than sent without them."""
    items = []
    for n, cols in _data_lines(text):
        where = f"{source}: line {n}"
        if len(cols) != 7 or cols[0].upper() != "RALLY":
            raise MissionFileError(f"{where}: expected 'RALLY lat lon alt break_alt land_dir flags'")
        lat, lon, alt, brk, land, flags = (_finite(c, w, where) for c, w in
                                           zip(cols[1:], ("latitude", "longitude", "alt", "break_alt", "land_dir", "flags")))
        if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
            raise MissionFileError(f"{where}: {lat:g}, {lon:g} is not a position")
        if brk or land or flags:
            raise MissionFileError(f"{where}: break_alt {brk:g}, land_dir {land:g}, flags {flags:g}: the mission "
                                   "protocol carries only a rally point's position and altitude; set them to 0 "
                                   "to upload it, or load the file with MAVProxy's rally module")
        items.append(Item(CMD.RALLY_POINT, FRAME.GLOBAL_RELATIVE_ALT, lat_deg=lat, lon_deg=lon, alt_m=alt,
                          autocontinue=False, mission_type=RALLY))
    if not items:
        raise MissionFileError(f"{source}: no rally points")
    return items


def _list_kind(text: str) -> str | None:
    """'rally' or 'fence' for MAVProxy's list files (no header), else None."""
    first = next((cols for _, cols in _data_lines(text)), None)
    if first is None:
        return None
    if first[0].upper() == "RALLY":
        return "rally"
    if len(first) == 2:
        return "fence"
    return None


def read_mission(path: str | Path) -> Mission:
    """A WPL (``.txt``, ``.waypoints``, ``.wpl``, or any file starting with the header),
    ``.plan`` file, or MAVProxy's fence or rally list, by its content."""
    text = _read_text(path)
    if text.lstrip().startswith("{"):
        return parse_plan(text, str(path))
    kind = _list_kind(text) if not text.lstrip().startswith("QGC WPL") else None
    if kind == "fence":
        return Mission(None, [], parse_fence_list(text, str(path)), source="fence")
    if kind == "rally":
        return Mission(None, [], rally=parse_rally_list(text, str(path)), source="rally")
    home, items = parse_wpl(text, str(path))
    return Mission(home, items, source="wpl")

