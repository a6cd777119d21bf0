"""The mission in the logs: coverage, separation, threat clearance and the targets.

Three ways to know the mission:

- The project's dialect. The world says once a second which mission this is (DISOMP_MISSION:
  the mission clock, the steps, the area, R_S and the scenario's name). Every frame is put on
  mission time: the log's stamp less the offset that the world's messages show, the smallest
  difference between a record's stamp and the mission time it carries (the fastest exchange,
  as NTP takes it; in a lockstep log it is exact). The measures are then the run summary's
  own (:func:`~disomp_mav.world.metrics.mission_metrics`), from the same telemetry recorder
  the run used: each UAV's position at the start of each step of its life, its track between,
  detections (a camera's first DISOMP_TARGET_REPORT of each target) and destructions (the
  world's DISOMP_TARGET_STATUS DESTROYED). The targets' own tracks are the world's
  ADSB_VEHICLE. The scenario is the one given, else the run folder's ``scenario.toml`` beside
  the log (``RUN/tlogs/*.tlog``), else the built-in one the message names, each checked
  against the message's area and R_S; without one, the message's area and R_S and the threats
  the cameras reported make the scenario, and each UAV lives from its first step intent to one
  step past its last.
- The world's step marks in autopilot logs (DataFlash NVAL ``DISOMPSTEP``/``DISOMPLAST`` and
  MSG ``SRC=251/1:UAV i detected|destroyed target j``, which ArduPilot logs as it receives
  them): each log's positions go on mission time by its own marks (:func:`mission_map`), the
  clock is the marks' (:func:`_marks_clock`), and the scenario is the one given or the run's
  ``scenario.toml`` up to three folders above a log; then the same measures as above.
- A scenario alone (a log without the dialect: an autopilot flying an exported mission, a
  real flight). The whole log is the mission; times are the log's from its first fix, at the
  vehicles' clock rate (a SITL log at speed-up 10 reads in flight seconds); a "step" is each
  d metres (the scenario's step) flown along a track, the kinematic definition, so coverage
  and the largest turn are measured as for a run. Such a log holds no targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import dialect
from ..geodesy import LocalFrame
from ..mavlink.framing import Frame
from ..mavlink.ids import CAMERA_COMPID, WORLD_SYSID
from ..physical import MissionClock, uav_spans
from ..scenario import MAX_AREA_M, MAX_STEPS, Scenario, ScenarioError, Threat, is_builtin, load_scenario, mission_fingerprint, scenario_from_dict
from ..world.metrics import StepRow, Track, mission_metrics, threat_clearances
from ..world.telemetry import TelemetryRecorder, UavTelemetry

__all__ = ["MissionCollector", "MissionSpec", "MissionSeries", "AnalysisError", "mission_of", "mission_map", "GRID_DT_S", "ADSB_BASE"]

GRID_DT_S = 0.25        # the separation's time grid, as a SITL run's summary takes it
MAX_WINDOW_S = 2.5e6    # the longest mission measured: 10^7 points of that grid (29 days)
MAX_ROWS = 10_000_000   # step positions (steps x UAVs) a mission may have
MAX_THREATS = 1000      # threats taken from camera reports
ADSB_BASE = 0xD15000    # the world's ADSB_VEHICLE ICAO address of target i is ADSB_BASE + i
_RECORDED = frozenset((0, 30, 33))  # what the telemetry recorder takes from the vehicles


class AnalysisError(ValueError):
    """Logs and a scenario that do not go together; the message is one line."""


@dataclass(frozen=True)
class MissionSpec:
    """What DISOMP_MISSION says."""

    step0_s: float
    step_s: float
    steps: int
    lat_deg: float
    lon_deg: float
    width_m: float
    height_m: float
    cell_m: float
    detect_radius_m: float
    fingerprint: int
    scenario: str


def _sane(spec: MissionSpec) -> bool:
    """A mission clock a run can have: finite, a step of 1 ms to a day, at most MAX_STEPS
    steps, starting within a year of mission time 0 (the area is checked as a scenario's)."""
    numbers = (spec.step0_s, spec.step_s, spec.width_m, spec.height_m, spec.cell_m, spec.detect_radius_m)
    return (all(math.isfinite(v) for v in numbers) and 1e-3 <= spec.step_s <= 86_400.0 and spec.steps <= MAX_STEPS
            and abs(spec.step0_s) <= 3.2e7)


@dataclass
class MissionCollector:
    """Keeps, from :func:`~.logs.scan_tlog`'s ``on_frame``, the frames the mission needs."""

    frames: list[tuple[int, Frame]] = field(default_factory=list)       # for the telemetry recorder
    specs: dict[MissionSpec, int] = field(default_factory=dict)          # spec -> smallest stamp - mission time (us)
    threats: dict[int, tuple[float, float, float]] = field(default_factory=dict)  # id -> (lat, lon, radius)
    intents: dict[int, list[int]] = field(default_factory=dict)         # planner sysid -> steps it committed
    targets: dict[int, list[tuple[int, float, float]]] = field(default_factory=dict)  # id -> (stamp_us, lat, lon)
    refused: int = 0                                                    # DISOMP_MISSIONs out of range

    def __post_init__(self):
        self.D = dialect.load()
        self._rx = self.D.MAVLink(None)
        D = self.D
        self._dialect_ids = {D.MAVLINK_MSG_ID_DISOMP_TARGET_REPORT, D.MAVLINK_MSG_ID_DISOMP_TARGET_STATUS}
        self._decoded = {D.MAVLINK_MSG_ID_DISOMP_MISSION, D.MAVLINK_MSG_ID_DISOMP_THREAT_REPORT,
                         D.MAVLINK_MSG_ID_DISOMP_STEP_INTENT, D.MAVLINK_MSG_ID_ADSB_VEHICLE}
        self.ids = frozenset(_RECORDED | self._dialect_ids | self._decoded)  # the frames it wants

    def __call__(self, stamp_us: int, fr: Frame) -> None:
        mid = fr.msgid
        if mid in _RECORDED or mid in self._dialect_ids:
            self.frames.append((stamp_us, fr))
            return
        if mid not in self._decoded:
            return
        try:
            msg = self._rx.decode(bytearray(fr.raw))
        except self.D.MAVError:
            return
        kind = msg.get_type()
        if kind == "DISOMP_MISSION" and fr.sysid == WORLD_SYSID:
            name = msg.scenario if isinstance(msg.scenario, str) else msg.scenario.decode("utf-8", errors="replace")
            spec = MissionSpec(msg.step0_s, msg.step_s, msg.steps, msg.lat / 1e7, msg.lon / 1e7, msg.width_m,
                               msg.height_m, msg.cell_m, msg.detect_radius_m, msg.fingerprint, name.rstrip("\x00"))
            if _sane(spec):
                offset = stamp_us - msg.time_boot_ms * 1000
                self.specs[spec] = min(self.specs.get(spec, offset), offset)
            else:
                self.refused += 1
        elif kind == "DISOMP_THREAT_REPORT" and fr.compid == CAMERA_COMPID:
            if (math.isfinite(msg.radius_m) and 0 < msg.radius_m <= MAX_AREA_M and abs(msg.lat) <= 900_000_000
                    and abs(msg.lon) <= 1_800_000_000 and (msg.threat_id in self.threats or len(self.threats) < MAX_THREATS)):
                self.threats.setdefault(msg.threat_id, (msg.lat / 1e7, msg.lon / 1e7, float(msg.radius_m)))
        elif kind == "DISOMP_STEP_INTENT" and msg.step <= MAX_STEPS:
            self.intents.setdefault(fr.sysid, []).append(msg.step)
        elif kind == "ADSB_VEHICLE" and fr.sysid == WORLD_SYSID and ADSB_BASE <= msg.ICAO_address < ADSB_BASE + 65536:
            self.targets.setdefault(msg.ICAO_address - ADSB_BASE, []).append((stamp_us, msg.lat / 1e7, msg.lon / 1e7))


@dataclass
class MissionSeries:
    """What the mission plots draw, in the scenario's local metres and mission seconds."""

    scenario: Scenario
    tracks: dict[int, Track]
    targets: dict[int, np.ndarray]          # id -> (n, 2) positions over time
    events: list[dict]
    curve: list[dict]                       # {"t_s", "step", "coverage"}


# ---------------------------------------------------------------------------- the scenario


def _matches(sc: Scenario, spec: MissionSpec) -> str | None:
    """None when ``sc`` has the area and R_S ``spec`` says; else what differs."""
    a = sc.area
    pairs = [("origin latitude", a.origin_lat_deg, spec.lat_deg, 2e-7), ("origin longitude", a.origin_lon_deg, spec.lon_deg, 2e-7),
             ("width", a.width_m, spec.width_m, 1e-3 * a.width_m), ("height", a.height_m, spec.height_m, 1e-3 * a.height_m),
             ("cell", a.cell_m, spec.cell_m, 1e-3 * a.cell_m),
             ("R_S", sc.uav_model.detect_radius_m, spec.detect_radius_m, 1e-3 * sc.uav_model.detect_radius_m)]
    for what, mine, said, tol in pairs:
        if abs(mine - said) > tol:
            return f"its {what} is {mine:g}, the log's mission has {said:g}"
    return None


def _from_spec(spec: MissionSpec, col: MissionCollector) -> Scenario:
    """A scenario made of what the log says: its area and R_S, validated as a scenario file's
    are (a log may say anything), and the threats the cameras reported."""
    name = spec.scenario if spec.scenario and spec.scenario.isprintable() else "from the log"
    data = {"name": name, "area": {"width_m": spec.width_m, "height_m": spec.height_m, "cell_m": spec.cell_m,
                                   "origin_lat_deg": spec.lat_deg, "origin_lon_deg": spec.lon_deg},
            "uav_model": {"detect_radius_m": spec.detect_radius_m},
            "uav": [{"id": i} for i in sorted(col.intents) if 1 <= i <= 250] or [{"id": 1}]}
    try:
        sc = scenario_from_dict(data, "the log's DISOMP_MISSION")
    except ScenarioError as e:
        raise AnalysisError(f"{e} (give the run's scenario with --scenario)") from None
    frame = LocalFrame(spec.lat_deg, spec.lon_deg)
    threats = []
    for tid, (lat, lon, radius) in sorted(col.threats.items()):
        x, y = frame.to_local(lat, lon)
        threats.append(Threat(id=tid, x_m=x, y_m=y, radius_m=radius))
    return replace(sc, threat=tuple(threats))


def _resolve(spec: MissionSpec, col: MissionCollector, given: Scenario | None, given_as: str | None,
             paths: list[Path], notes: list[str]) -> tuple[Scenario, str, bool]:
    """(scenario, where it came from, whether it is a whole scenario) for the log's mission.
    A scenario found on its own must be the log's (its :func:`mission_fingerprint`); one given
    must at least have its area and R_S, and is said when it differs otherwise."""
    if given is not None:
        differs = _matches(given, spec)
        if differs:
            raise AnalysisError(f"--scenario {given_as}: not the logs' mission ({spec.scenario!r}): {differs}")
        if mission_fingerprint(given) != spec.fingerprint:
            notes.append(f"--scenario {given_as}: its UAVs, targets, threats or events differ from the flown mission's "
                         f"({spec.scenario!r}); measured with the scenario given")
        return given, f"--scenario {given_as}", True
    candidates = [(p, None) for p in dict.fromkeys(c for path in paths for c in (path.parent.parent / "scenario.toml",
                                                                                 path.parent / "scenario.toml"))]
    if spec.scenario and is_builtin(spec.scenario):
        candidates.append((None, spec.scenario))
    for path, name in candidates:
        if path is not None and not path.is_file():
            continue
        try:
            sc = load_scenario(path if path is not None else name)
        except ScenarioError as e:
            notes.append(f"{path}: not read ({e})")
            continue
        if mission_fingerprint(sc) == spec.fingerprint and _matches(sc, spec) is None:
            return sc, (str(path) if path is not None else f"built-in scenario {name!r}"), True
        if path is not None:
            notes.append(f"{path}: not the logs' mission")
    return _from_spec(spec, col), "the log (DISOMP_MISSION and the cameras' threat reports)", False


# ---------------------------------------------------------------------------- measures


def _threat_rows(sc: Scenario, tracks: dict[int, Track]) -> list[dict]:
    clear = threat_clearances(sc, tracks)
    return [{"id": t.id, "x_m": round(t.x_m, 1), "y_m": round(t.y_m, 1), "radius_m": t.radius_m,
             "clearance_m": None if math.isinf(clear[t.id]) else round(clear[t.id], 3)} for t in sc.threat]


def _scenario_near(paths: list[Path], notes: list[str]) -> tuple[Scenario | None, str | None]:
    """The run's ``scenario.toml`` in a folder at most three above a log (a ``disomp fly``
    run keeps its ArduPlanes' logs in ``RUN/arduplane/uav<i>/logs/``)."""
    for path in dict.fromkeys(q / "scenario.toml" for p in paths for q in list(p.parents)[:4]):
        if not path.is_file():
            continue
        try:
            return load_scenario(path), str(path)
        except ScenarioError as e:
            notes.append(f"{path}: not read ({e})")
    return None, None


def _with_dialect(spec: MissionSpec, offset_us: int, col: MissionCollector, sc: Scenario, whole: bool):
    clock = MissionClock(spec.step_s, t0_s=spec.step0_s)
    steps = spec.steps or (max((max(s) for s in col.intents.values()), default=-1) + 1)
    if whole:
        spans = uav_spans(sc, steps)
    else:
        spans = {u: (min(s), min(steps, max(s) + 1)) for u, s in sorted(col.intents.items())}
    if steps * max(1, len(spans)) > MAX_ROWS:
        raise AnalysisError(f"the log's mission has {steps:,} steps for {len(spans)} UAVs, more than the analysis takes "
                            f"({MAX_ROWS:,} step positions)")
    rec = TelemetryRecorder(LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg))
    for stamp, fr in col.frames:
        rec.feed((stamp - offset_us) / 1e6, fr)
    heard = [t for u in rec.uavs.values() for t in (u.t_s[:1] + u.t_s[-1:])]
    if spans and heard:
        first, last = clock.time_of(min(f for f, _ in spans.values())), clock.time_of(max(b for _, b in spans.values()))
        if last - first > MAX_WINDOW_S or first < min(heard) - MAX_WINDOW_S or last > max(heard) + MAX_WINDOW_S:
            raise AnalysisError(f"the log's mission clock (steps {min(f for f, _ in spans.values())}..{steps} from "
                                f"{first:.0f} s to {last:.0f} s) does not fit its telemetry ({min(heard):.0f} s to "
                                f"{max(heard):.0f} s of mission time)")
    mission, series, window = _measure(sc, clock, steps, spans, rec)
    frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
    series.targets = {tid: np.array([frame.to_local(lat, lon) for _, lat, lon in pts]) for tid, pts in sorted(col.targets.items())}
    mission = {"source": "dialect", "clock": {"step0_s": spec.step0_s, "step_s": spec.step_s, "steps": steps,
                                              "log_minus_mission_s": round(offset_us / 1e6, 6)}, **mission}
    return mission, series, (None if window is None else ((window[0] * 1e6 + offset_us) / 1e6, (window[1] * 1e6 + offset_us) / 1e6))


def _measure(sc: Scenario, clock: MissionClock, steps: int, spans: dict, rec: TelemetryRecorder):
    """The summary's measures of what ``rec`` holds (on mission time), the series for the
    plots, and the mission's window in mission seconds (None without spans)."""
    rows = rec.rows(clock, spans)
    tracks = rec.tracks(clock, spans)
    events = rec.events(clock)
    m = mission_metrics(sc, steps=steps, rows=rows, tracks=tracks, events=events, grid_dt_s=GRID_DT_S)
    curve = [{"step": k, "t_s": round(k * clock.step_s, 3), "coverage": c} for k, c in m.pop("coverage_curve")]
    if spans:
        window = (clock.time_of(min(f for f, _ in spans.values())), clock.time_of(max(last for _, last in spans.values())))
    else:
        window = None
    mission = {
        "window_s": None if window is None else [round(w - clock.t0_s, 3) for w in window],
        **m,
        "coverage_curve": curve,
        "events": events,
        "threats": _threat_rows(sc, tracks),
    }
    return mission, MissionSeries(sc, tracks, {}, events, curve), window


# ---------------------------------------------------------------------------- autopilot logs with step marks


def mission_map(marks: list[tuple[float, float, int]]):
    """The map from a log's own clock to mission time that its step marks give (``(t_s,
    mission s, step)`` each, as the autopilot received them), or None without a usable mark:
    linear between marks (a SITL that cannot hold its speed-up drifts), and beyond them at
    the marks' mean rate (1 with one mark)."""
    pts = sorted((t, m) for t, m, _ in marks if math.isfinite(t) and math.isfinite(m))
    tv, tm = [], []
    for t, m in pts:
        if not tv or (t > tv[-1] and m > tm[-1]):
            tv.append(t)
            tm.append(m)
    if not tv:
        return None
    tv_a, tm_a = np.asarray(tv), np.asarray(tm)
    rate = float((tm_a[-1] - tm_a[0]) / (tv_a[-1] - tv_a[0])) if len(tv) > 1 else 1.0

    def to_mission(t):
        t = np.asarray(t, dtype=float)
        out = np.interp(t, tv_a, tm_a)
        out = np.where(t < tv_a[0], tm_a[0] + (t - tv_a[0]) * rate, out)
        return np.where(t > tv_a[-1], tm_a[-1] + (t - tv_a[-1]) * rate, out)

    return to_mission


def _marks_clock(uavs, sc: Scenario) -> tuple[MissionClock, int, float]:
    """(the mission clock, the last step marked, the largest lateness of a mark against that
    clock) from every log's step marks: a step's mark is sent at the first moment its start
    has passed (never early), so the clock is the marks' rate and their earliest offset."""
    first: dict[int, float] = {}
    for u in uavs:
        for _, m, k in u.step_marks:
            if k <= MAX_STEPS and math.isfinite(m):
                first[k] = min(first.get(k, m), m)
    if not first:
        raise AnalysisError("the logs' step marks are out of range")
    ks = np.array(sorted(first), dtype=float)
    ms = np.array([first[int(k)] for k in ks])
    step_s = float(np.polyfit(ks, ms, 1)[0]) if len(ks) > 1 else sc.uav_model.step_s
    if not (math.isfinite(step_s) and 1e-3 <= step_s <= 86_400.0):
        raise AnalysisError(f"the logs' step marks give a step of {step_s:g} s, not a mission clock")
    late = ms - ks * step_s
    t0 = float(late.min())
    return MissionClock(step_s, t0_s=t0), int(ks[-1]), float((late - t0).max())


def _from_marks(sc: Scenario, uavs):
    """The mission of autopilot logs that hold the world's step marks and events (DataFlash
    logs of a ``disomp fly`` or ``disomp sitl`` run): each log's positions put on mission
    time by its own marks, then measured as the run's summary is."""
    marked = [u for u in uavs if u.step_marks]
    clock, steps, late = _marks_clock(marked, sc)
    said = [u.last_step for u in marked if u.last_step is not None and u.last_step <= MAX_STEPS]
    if said:
        steps = max(steps, max(said))  # the last step's mark may come after a log ends (the run stops at that moment)
    spans = uav_spans(sc, steps)
    if steps * max(1, len(spans)) > MAX_ROWS:
        raise AnalysisError(f"the logs' mission has {steps:,} steps for {len(spans)} UAVs, more than the analysis takes "
                            f"({MAX_ROWS:,} step positions)")
    frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
    rec = TelemetryRecorder(frame)
    intervals = {}
    told: dict[tuple[str, int], tuple[float, int]] = {}
    for u in marked:
        to_mission = mission_map(u.step_marks)
        if to_mission is None or len(u.fixes) < 2:
            continue
        t = to_mission([f[1] for f in u.fixes])
        keep = np.concatenate(([True], np.diff(t) > 0))
        t = t[keep]
        xy = np.array([frame.to_local(f[2], f[3]) for f in u.fixes])[keep]
        alt = np.array([f[4] for f in u.fixes], dtype=float)[keep]
        if len(t) < 2:
            continue
        vx, vy = np.gradient(xy[:, 0], t), np.gradient(xy[:, 1], t)
        rec.uavs[u.sysid] = UavTelemetry(list(t), list(xy[:, 0]), list(xy[:, 1]), list(np.degrees(np.arctan2(vy, vx))),
                                         list(alt))
        intervals[u.sysid] = round(float(np.median(np.diff(t))), 4)
        for tv, kind, uav, target in u.world_events:
            tm = float(to_mission([tv])[0])
            if (kind, target) not in told or tm < told[(kind, target)][0]:
                told[(kind, target)] = (tm, uav)
    for (kind, target), (tm, uav) in sorted(told.items(), key=lambda kv: kv[1][0]):
        (rec.detections if kind == "detected" else rec.destructions).append((tm, uav, target))
    mission, series, window = _measure(sc, clock, steps, spans, rec)
    mission = {"source": "step marks",
               "clock": {"step0_s": round(clock.t0_s, 6), "step_s": round(clock.step_s, 6), "steps": steps,
                         "marks": sum(len(u.step_marks) for u in marked), "latest_mark_s": round(late, 3),
                         "position_interval_s": intervals},
               **mission}
    return mission, series, window


def _clock_rate(uavs) -> float:
    """Vehicle seconds per log second, over every UAV's clock readings (1 when they say nothing)."""
    num = den = 0.0
    for u in uavs:
        b = np.asarray(u.boot_ms, dtype=float) / 1000.0
        s = np.asarray(u.boot_us, dtype=float) / 1e6
        db, ds = np.diff(b), np.diff(s)
        ok = (db >= 0) & (ds > 0)
        num += float(db[ok].sum())
        den += float(ds[ok].sum())
    rate = num / den if den > 0 else 1.0
    return min(1000.0, max(1e-3, rate)) if math.isfinite(rate) and rate > 0 else 1.0  # SITL runs at most ~1000x


def _from_tracks(sc: Scenario, uavs) -> tuple[dict, MissionSeries]:
    """The mission of a log without the dialect (see the module docstring)."""
    frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
    have = [u for u in uavs if u.fixes]
    rate = _clock_rate(have)
    first = min((u.fixes[0][0] for u in have), default=0)
    d = sc.uav_model.step_m
    tracks, rows = {}, []
    for u in have:
        t = (np.array([f[0] for f in u.fixes], dtype=float) - first) / 1e6 * rate
        xy = np.array([frame.to_local(f[2], f[3]) for f in u.fixes])
        keep = np.concatenate(([True], np.diff(t) > 0))
        t, xy = t[keep], xy[keep]
        tracks[u.sysid] = Track(t, xy[:, 0], xy[:, 1])
        along = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))))
        if along[-1] / d > MAX_STEPS or t[-1] - t[0] > MAX_WINDOW_S:
            raise AnalysisError(f"UAV {u.sysid}'s track ({along[-1] / 1000:,.0f} km over {t[-1] - t[0]:,.0f} s) is more "
                                f"than the analysis takes over a scenario ({MAX_STEPS:,} steps of {d:g} m, "
                                f"{MAX_WINDOW_S:,.0f} s)")
        marks = np.arange(0.0, along[-1] + 1e-9, d)
        tk = np.interp(marks, along, t)
        xk, yk = np.interp(marks, along, xy[:, 0]), np.interp(marks, along, xy[:, 1])
        for k in range(len(marks)):
            dx, dy = (xk[k + 1] - xk[k], yk[k + 1] - yk[k]) if k + 1 < len(marks) else (xk[k] - xk[k - 1], yk[k] - yk[k - 1]) if k else (0.0, 0.0)
            rows.append(StepRow(k, float(tk[k]), u.sysid, float(xk[k]), float(yk[k]), math.degrees(math.atan2(dy, dx))))
    steps = max((r.step for r in rows), default=0)
    m = mission_metrics(sc, steps=steps, rows=rows, tracks=tracks, events=[], grid_dt_s=GRID_DT_S)
    reached = {}
    for r in rows:
        reached[r.step] = max(reached.get(r.step, 0.0), r.t_s)
    curve = [{"step": k, "t_s": round(reached.get(k, 0.0), 3), "coverage": c} for k, c in m.pop("coverage_curve")]
    for key in ("targets_destroyed", "attack_value", "targets_detected"):
        m[key] = None  # such a log holds no targets
    mission = {
        "source": "scenario",
        "clock": {"log_rate": round(rate, 6), "step_m": d},
        "window_s": [0.0, round(max((float(tr.t_s[-1]) for tr in tracks.values()), default=0.0), 3)],
        **m,
        "coverage_curve": curve,
        "events": None,
        "threats": _threat_rows(sc, tracks),
    }
    return mission, MissionSeries(sc, tracks, {}, [], curve)


def mission_of(col: MissionCollector, uavs, paths: list[Path], scenario: Scenario | None = None,
               scenario_as: str | None = None):
    """(the report's mission entries, the series for the plots or None, the window in log
    seconds for the separation or None) of what ``col`` kept (see the module docstring)."""
    notes: list[str] = []
    if col.refused:
        notes.append(f"{col.refused} DISOMP_MISSION messages ignored: their clock is out of range")
    if len(col.specs) > 1:
        names = sorted({s.scenario for s in col.specs})
        notes.append(f"the logs hold {len(col.specs)} missions ({', '.join(map(repr, names))}): analyse one run at a time "
                     "for the mission's measures")
        return {"source": None, "notes": notes}, None, None
    if col.specs:
        (spec, offset), = col.specs.items()
        sc, origin, whole = _resolve(spec, col, scenario, scenario_as, paths, notes)
        mission, series, window = _with_dialect(spec, offset, col, sc, whole)
        if not whole:
            notes.append("no scenario file: threats are those the cameras reported, and target values are not known")
        return {**mission, "scenario": sc.name, "scenario_from": origin, "notes": notes}, series, window
    marked = [u for u in uavs if u.step_marks]
    if marked:
        sc, origin = scenario, f"--scenario {scenario_as}"
        if sc is None:
            sc, origin = _scenario_near(paths, notes)
        if sc is None:
            notes.append("the autopilot logs hold the mission's step marks, but no scenario is known: give --scenario "
                         "(or keep the run's scenario.toml above the logs)")
            return {"source": None, "notes": notes}, None, None
        try:
            mission, series, window = _from_marks(sc, uavs)
        except AnalysisError as e:
            notes.append(f"{e}: the mission is not measured")
            return {"source": None, "notes": notes}, None, None
        ids = {u.id for u in sc.uav}
        for u in uavs:
            if u.fixes and not u.step_marks:
                notes.append(f"UAV {u.sysid}: its log holds no step marks: not in the mission's measures")
            elif u.step_marks and u.sysid not in ids:
                notes.append(f"UAV {u.sysid}: no UAV of scenario {sc.name!r}: not in the mission's measures")
        notes.append("positions are each autopilot's own (DataFlash POS), put on mission time by the world's step marks "
                     "it logged; the run's summary has them as its telemetry arrived, so positions may differ by the "
                     "distance flown in one sample interval")
        return {**mission, "scenario": sc.name, "scenario_from": origin, "notes": notes}, series, window
    if scenario is not None:
        mission, series = _from_tracks(scenario, uavs)
        if series.tracks and not any(0 <= x <= scenario.area.width_m and 0 <= y <= scenario.area.height_m
                                     for tr in series.tracks.values() for x, y in zip(tr.x_m, tr.y_m)):
            notes.append(f"no track enters scenario {scenario.name!r}'s area")
        notes.append("the logs hold no DISOMP_MISSION: the whole log is the mission, and no targets are known")
        return {**mission, "scenario": scenario.name, "scenario_from": f"--scenario {scenario_as}", "notes": notes}, series, None
    notes.append("no scenario given and no DISOMP_MISSION in the logs: only what the logs alone hold")
    return {"source": None, "notes": notes}, None, None
