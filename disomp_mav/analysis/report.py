"""What the logs say, per UAV, per source and for the mission: the data of ``report.json``.

Times of a UAV are its own clock (``time_boot_ms``): a SITL log at speed-up 10 spans a tenth
of the flight in host time. A clock that goes back by more than ``REBOOT_S`` is a reboot: the
flight time adds up the clock's spans between reboots. Positions before a fix (latitude and longitude both within
0.001 deg of zero, as autopilots report before their EKF has an origin) are not a place.
Separation between UAVs is taken on the log's own time (every UAV's messages were logged by
one router or ground station), interpolated on a 0.25 s grid over the time they share, and
over the mission's steps only when the logs say them (:mod:`.mission`, which also gives the
mission's coverage, threat clearance and targets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..geodesy import LocalFrame
from .logs import LogScan, scan_tlog
from .mission import MAX_WINDOW_S, MissionCollector, MissionSeries, mission_of

__all__ = ["UavLog", "Analysis", "analyze", "analyze_logs", "SEPARATION_GRID_S", "REBOOT_S"]

SEPARATION_GRID_S = 0.25
REBOOT_S = 5.0
_NO_FIX_DEG = 1e-3
_GCS = 6          # MAV_TYPE_GCS
_INVALID = 8      # MAV_AUTOPILOT_INVALID
_ARMED = 128      # MAV_MODE_FLAG_SAFETY_ARMED


@dataclass
class UavLog:
    """One vehicle (an autopilot's sysid) as the logs show it."""

    sysid: int
    autopilot: int | None = None
    mav_type: int | None = None
    boot_ms: list[int] = field(default_factory=list)         # every time_boot_ms it sent
    boot_us: list[int] = field(default_factory=list)         # the log's stamp of each
    fixes: list[tuple[int, float, float, float, float]] = field(default_factory=list)  # (stamp_us, t_s, lat, lon, alt_rel_m)
    amsl: list[float] = field(default_factory=list)
    airspeed: list[float] = field(default_factory=list)
    roll_deg: list[tuple[float, float]] = field(default_factory=list)   # (t_s, roll)
    yaw_rate_deg_s: list[float] = field(default_factory=list)
    params: dict[str, float] = field(default_factory=dict)
    modes: list[dict] = field(default_factory=list)
    armed: list[tuple[float | None, bool]] = field(default_factory=list)
    statustext: list[dict] = field(default_factory=list)
    commands: list[dict] = field(default_factory=list)
    mission_uploads: list[dict] = field(default_factory=list)
    reached: list[dict] = field(default_factory=list)
    _mode: str | None = None
    _pending: list = field(default_factory=list)             # mode changes before the first clock reading

    @property
    def now_s(self) -> float | None:
        return self.boot_ms[-1] / 1000.0 if self.boot_ms else None


def _mode_name(msg) -> str:
    from pymavlink import mavutil

    return mavutil.mode_string_v10(msg)


class _Collector:
    """Feeds on decoded messages (:func:`~.logs.scan_tlog`'s ``on_message``)."""

    def __init__(self):
        self.uavs: dict[int, UavLog] = {}
        self.senders: dict[int, int] = {}   # sysid -> MAV_TYPE heard in its HEARTBEAT

    def uav(self, sysid: int) -> UavLog:
        u = self.uavs.get(sysid)
        if u is None:
            u = self.uavs[sysid] = UavLog(sysid)
        return u

    def __call__(self, stamp_us: int, msg) -> None:
        kind = msg.get_type()
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        if kind == "HEARTBEAT":
            self.senders.setdefault(src, msg.type)
            if msg.type == _GCS or msg.autopilot == _INVALID or comp != 1:
                return
            u = self.uav(src)
            u.autopilot, u.mav_type = msg.autopilot, msg.type
            mode = _mode_name(msg)
            if mode != u._mode:
                u._mode = mode
                entry = {"t_s": u.now_s, "mode": mode}
                (u.modes if u.now_s is not None else u._pending).append(entry)
            armed = bool(msg.base_mode & _ARMED)
            if not u.armed or u.armed[-1][1] != armed:
                u.armed.append((u.now_s, armed))
            return
        target = getattr(msg, "target_system", None)
        if kind in ("COMMAND_LONG", "COMMAND_INT") and target in self.uavs:
            self.uav(target).commands.append({"t_s": self.uav(target).now_s, "command": _enum("MAV_CMD", msg.command),
                                              "from": f"{src}:{comp}", "result": None})
            return
        if kind == "MISSION_COUNT" and target in self.uavs and getattr(msg, "mission_type", 0) == 0:
            self.uav(target).mission_uploads.append({"t_s": self.uav(target).now_s, "count": msg.count, "items": 0,
                                                     "result": None})
            return
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM") and target in self.uavs and getattr(msg, "mission_type", 0) == 0:
            ups = self.uav(target).mission_uploads
            if ups:
                ups[-1]["items"] = max(ups[-1]["items"], msg.seq + 1)
            return
        if src not in self.uavs or comp != 1:
            return
        u = self.uavs[src]
        tb = getattr(msg, "time_boot_ms", None)
        if tb is not None:
            u.boot_ms.append(tb)
            u.boot_us.append(stamp_us)
            if u._pending:
                for e in u._pending:
                    e["t_s"] = u.now_s
                u.modes = u._pending + u.modes
                u._pending = []
        t = u.now_s
        if kind == "GLOBAL_POSITION_INT":
            lat, lon = msg.lat / 1e7, msg.lon / 1e7
            if (abs(lat) < _NO_FIX_DEG and abs(lon) < _NO_FIX_DEG) or abs(lat) > 90.0 or abs(lon) > 180.0:
                return  # no fix yet, or no place on earth
            u.fixes.append((stamp_us, t, lat, lon, msg.relative_alt / 1000.0))
            u.amsl.append(msg.alt / 1000.0)
        elif kind == "ATTITUDE":
            u.roll_deg.append((t, math.degrees(msg.roll)))
            u.yaw_rate_deg_s.append(math.degrees(msg.yawspeed))
        elif kind == "VFR_HUD":
            u.airspeed.append(msg.airspeed)
        elif kind == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
            u.params[name.rstrip("\x00")] = float(msg.param_value)
        elif kind == "STATUSTEXT":
            u.statustext.append({"t_s": t, "severity": msg.severity, "text": msg.text})
        elif kind == "COMMAND_ACK":
            name = _enum("MAV_CMD", msg.command)
            pending = next((c for c in u.commands if c["result"] is None and c["command"] == name), None)
            if pending is not None:
                pending["result"] = _enum("MAV_RESULT", msg.result)
        elif kind == "MISSION_ACK" and getattr(msg, "mission_type", 0) == 0 and u.mission_uploads:
            if u.mission_uploads[-1]["result"] is None:
                u.mission_uploads[-1]["result"] = _enum("MAV_MISSION_RESULT", msg.type)
        elif kind == "MISSION_ITEM_REACHED":
            u.reached.append({"t_s": t, "seq": msg.seq})


def _enum(enum: str, value: int) -> str:
    from pymavlink.dialects.v20 import ardupilotmega as M

    e = M.enums.get(enum, {}).get(value)
    return e.name if e is not None else str(value)


def _bank_limit(params: dict[str, float]) -> float | None:
    if "ROLL_LIMIT_DEG" in params:
        return params["ROLL_LIMIT_DEG"]
    if "LIM_ROLL_CD" in params:
        return params["LIM_ROLL_CD"] / 100.0
    return None


def _clock_spans(boot_ms: list[int]) -> list[tuple[int, int]]:
    """(first, last) time_boot_ms of each stretch between reboots."""
    spans: list[list[int]] = []
    for b in boot_ms:
        if spans and b >= spans[-1][1] - REBOOT_S * 1000:
            spans[-1][0] = min(spans[-1][0], b)
            spans[-1][1] = max(spans[-1][1], b)
        else:
            spans.append([b, b])
    return [(a, b) for a, b in spans]


def _range(values) -> list[float] | None:
    return [round(float(min(values)), 3), round(float(max(values)), 3)] if values else None


def _uav_report(u: UavLog) -> dict:
    fixes = u.fixes
    distance = 0.0
    if len(fixes) > 1:
        frame = LocalFrame(fixes[0][2], fixes[0][3])
        xy = np.array([frame.to_local(lat, lon) for _, _, lat, lon, _ in fixes])
        distance = float(np.hypot(*np.diff(xy, axis=0).T).sum())
    limit = _bank_limit(u.params)
    rolls = [abs(r) for _, r in u.roll_deg]
    over = None
    if limit is not None and u.roll_deg:
        times = [t for t, r in u.roll_deg]
        dt = np.diff(times, append=times[-1]) if len(times) > 1 else np.zeros(1)
        over = round(float(sum(d for d, (_, r) in zip(dt, u.roll_deg) if abs(r) > limit + 2.0)), 3)
    armed_s = 0.0
    end = u.now_s
    for (t0, on), nxt in zip(u.armed, u.armed[1:] + [(end, None)]):
        if on and t0 is not None and nxt[0] is not None:
            armed_s += nxt[0] - t0
    spans = _clock_spans(u.boot_ms)
    return {
        "flight_time_s": round(sum(b - a for a, b in spans) / 1000.0, 3),
        "reboots": max(0, len(spans) - 1),
        "clock_s": _range([b / 1000.0 for b in u.boot_ms]),
        "armed_time_s": round(armed_s, 3),
        "distance_m": round(distance, 1),
        "alt_rel_m": _range([f[4] for f in fixes]),
        "alt_amsl_m": _range(u.amsl),
        "airspeed_mps": _range(u.airspeed),
        "max_bank_deg": round(max(rolls), 3) if rolls else None,
        "bank_limit_deg": limit,
        "time_over_bank_limit_s": over,     # |roll| above the limit by more than 2 deg
        "max_turn_rate_deg_s": round(max(abs(r) for r in u.yaw_rate_deg_s), 3) if u.yaw_rate_deg_s else None,
        "modes": [{"t_s": None if m["t_s"] is None else round(m["t_s"], 3), "mode": m["mode"]} for m in u.modes],
        "commands": u.commands,
        "mission_uploads": u.mission_uploads,
        "waypoints_reached": [{"t_s": round(r["t_s"], 3) if r["t_s"] is not None else None, "seq": r["seq"]}
                              for r in u.reached],
        "statustext": u.statustext,
        "autopilot": _enum("MAV_AUTOPILOT", u.autopilot) if u.autopilot is not None else None,
        "positions": len(fixes),
    }


def _separation(uavs: list[UavLog], window: tuple[float, float] | None = None) -> tuple[float | None, float | None]:
    """(3-D, horizontal) closest approach of any two UAVs, time-aligned on the log's time
    (within ``window``, log seconds, when given). The horizontal one is the summary's own
    measure (:func:`~disomp_mav.world.metrics.min_separation`); the 3-D one takes the
    altitudes, sampled on the same grid."""
    from ..world.metrics import Track, min_separation

    tracks = [u for u in uavs if len(u.fixes) > 1]
    if len(tracks) < 2:
        return None, None
    frame = LocalFrame(tracks[0].fixes[0][2], tracks[0].fixes[0][3])
    series = {}
    for u in tracks:
        t = np.array([f[0] for f in u.fixes], dtype=float) / 1e6
        xy = np.array([frame.to_local(f[2], f[3]) for f in u.fixes])
        alt = np.array(u.amsl[:len(u.fixes)])
        keep = np.concatenate(([True], np.diff(t) > 0))  # one sample per instant, for interpolation
        t, xy, alt = t[keep], xy[keep], alt[keep]
        if window is not None:
            lo, hi = window
            if t[0] > hi or t[-1] < lo:
                continue
            a, b = max(lo, t[0]), min(hi, t[-1])
            inside = (t > a) & (t < b)
            ts = np.concatenate(([a], t[inside], [b])) if b > a else np.array([a])
            xy = np.stack([np.interp(ts, t, xy[:, 0]), np.interp(ts, t, xy[:, 1])], axis=-1)
            t, alt = ts, np.interp(ts, t, alt)
        series[u.sysid] = (t, xy, alt)
    if len(series) < 2:
        return None, None
    span = max(float(t[-1]) for t, _, _ in series.values()) - min(float(t[0]) for t, _, _ in series.values())
    if span > MAX_WINDOW_S:
        return None, None  # the time grid would not fit in memory (a hostile log's stamps)
    horizontal = min_separation({s: Track(t, xy[:, 0], xy[:, 1]) for s, (t, xy, _) in series.items()}, SEPARATION_GRID_S)
    best3 = math.inf
    ids = sorted(series)
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            (ta, xa, za), (tb, xb, zb) = series[ids[a]], series[ids[b]]
            lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
            if hi <= lo:
                continue
            grid = np.arange(lo, hi, SEPARATION_GRID_S)
            d = np.hypot(np.interp(grid, ta, xa[:, 0]) - np.interp(grid, tb, xb[:, 0]),
                         np.interp(grid, ta, xa[:, 1]) - np.interp(grid, tb, xb[:, 1]))
            best3 = min(best3, float(np.sqrt(d * d + (np.interp(grid, ta, za) - np.interp(grid, tb, zb)) ** 2).min()))
    if not math.isfinite(horizontal):
        return None, None
    return (round(best3, 2) if math.isfinite(best3) else None), round(horizontal, 2)


def _sources_report(scan: LogScan) -> dict:
    """Per source: messages, lost, rates per type and gaps (times in seconds from the log's first record)."""
    out = {}
    t0 = min((st.first_us for st in scan.sources.values() if st.first_us is not None), default=0)
    for (sysid, compid), st in sorted(scan.sources.items()):
        span = (st.last_us - st.first_us) / 1e6 if st.first_us is not None else 0.0
        out[f"{sysid}:{compid}"] = {
            "messages": st.messages, "lost": st.lost, "lost_estimated": st.lost_estimated,
            "loss": round(st.lost / (st.messages + st.lost), 6) if st.messages + st.lost else 0.0,
            "span_s": round(span, 3),
            "gaps": st.gaps,   # silences over logs.GAP_US, log time
            "longest_gap_s": round(st.longest_gap_us / 1e6, 3),
            "longest_gap_from_s": None if st.longest_gap_from_us is None else round((st.longest_gap_from_us - t0) / 1e6, 3),
            "types": {k: {"count": v, "rate_hz": round(v / span, 3) if span > 0 else None}
                      for k, v in sorted(st.types.items())},
        }
    return out


@dataclass
class Analysis:
    """The report (``report.json``) and the series behind it, for the plots."""

    report: dict
    uavs: dict[int, UavLog]
    scans: list[LogScan]
    mission: MissionSeries | None = None


def analyze_logs(paths: list[str | Path], progress=None, scenario=None, scenario_as: str | None = None) -> dict:
    """The report of one or more tlogs (see the module docstring); ``scenario`` (a
    :class:`~disomp_mav.scenario.Scenario`, named ``scenario_as`` in messages) is the mission's."""
    return analyze(paths, progress, scenario, scenario_as).report


def analyze(paths: list[str | Path], progress=None, scenario=None, scenario_as: str | None = None) -> Analysis:
    """:func:`analyze_logs`, with the series kept. Raises
    :class:`~disomp_mav.analysis.mission.AnalysisError` for a scenario that is not the logs' mission."""
    col = _Collector()
    mcol = MissionCollector()
    logs = []
    scans = []
    for p in paths:
        scan = scan_tlog(p, on_message=col, progress=progress, on_frame=mcol, frame_ids=mcol.ids)
        scans.append(scan)
        logs.append({"path": str(p), "records": scan.records, "bytes": scan.bytes, "undecoded": scan.undecoded,
                     "damage": [{"offset": d.offset, "length": d.length, "kind": d.kind} for d in scan.damage],
                     "sources": _sources_report(scan)})
    sources: dict = {}
    for log in logs:
        for key, st in log["sources"].items():
            agg = sources.setdefault(key, {"messages": 0, "lost": 0})
            agg["messages"] += st["messages"]
            agg["lost"] += st["lost"]
    mission, series, window = mission_of(mcol, list(col.uavs.values()), [Path(p) for p in paths], scenario, scenario_as)
    sep3, sep2 = _separation(list(col.uavs.values()), window)
    if "min_separation_m" in mission:  # the mission's own (the summary's) horizontal measure, on its steps
        sep2 = mission.pop("min_separation_m")
    report = {
        "uavs": {str(s): _uav_report(u) for s, u in sorted(col.uavs.items())},
        "mission": {"min_separation_m": sep3, "min_separation_horizontal_m": sep2, **mission},
        "sources": sources,
        "logs": logs,
    }
    return Analysis(report, dict(sorted(col.uavs.items())), scans, series)
