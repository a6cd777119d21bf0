"""What the logs say, per UAV, per source and for the mission: the data of ``report.json``.

The logs are tlogs (:mod:`.logs`), DataFlash logs (:mod:`.dataflash`) and ULogs (:mod:`.ulog`),
told apart by their content (:mod:`.formats`); each reader fills a :class:`UavLog` per vehicle.
Times of a UAV are its own clock (``time_boot_ms``, DataFlash ``TimeUS``, ULog ``timestamp``):
a SITL log at speed-up 10 spans a tenth of the flight in host time. A clock that goes back by
more than ``REBOOT_S`` is a reboot: the log's span adds up the clock's spans between reboots.
The flight time is the time in the air (:func:`_flights`: armed, with a 3-D fix and moving,
mavflighttime.py's rule), beside the autopilot's own in-air flag where the log has one.
Positions before a fix (latitude and longitude both within 0.001 deg of zero, as autopilots
report before their EKF has an origin) are not a place. Separation between UAVs is taken on a
time they share: a tlog's stamps (every UAV's messages logged by one router or ground station),
stretched by the vehicles' clock rate, or the GPS time of DataFlash logs and ULogs; the 3-D
closest approach is exact between the tracks' own fixes, the horizontal one the summary's
measure on a 0.25 s grid, over the mission's steps only when the logs say them (:mod:`.mission`,
which also gives the mission's coverage, threat clearance and targets).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..geodesy import LocalFrame
from .dataflash import read_dataflash
from .formats import sniff
from .logs import LogScan, scan_tlog
from .ulog import read_ulog
from .mission import MAX_WINDOW_S, MissionCollector, MissionSeries, mission_map, mission_of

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
    airspeed: list[tuple[float, float]] = field(default_factory=list)   # (t_s, m/s)
    roll_deg: list[tuple[float, float]] = field(default_factory=list)   # (t_s, roll)
    yaw_rate_deg_s: list[float] = field(default_factory=list)
    yaw_deg: list[tuple[float, float]] = field(default_factory=list)    # (t_s, heading), where no rate is logged
    speed: list[tuple[float, float, bool]] = field(default_factory=list)  # (t_s, ground speed m/s, 3-D fix)
    in_air: list[tuple[float, bool]] = field(default_factory=list)      # the autopilot's own flag, where logged
    errors: list[dict] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    ekf: dict | None = None
    mission_items: list[dict] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    clock: str = "time_boot_ms"
    utc_minus_clock_s: float | None = None   # UTC of the clock's 0, from its GPS (DataFlash, ULog)
    log: str | None = None                    # the log it was read from, for a DataFlash log or ULog
    params: dict[str, float] = field(default_factory=dict)
    modes: list[dict] = field(default_factory=list)
    armed: list[tuple[float | None, bool]] = field(default_factory=list)
    statustext: list[dict] = field(default_factory=list)
    commands: list[dict] = field(default_factory=list)
    mission_uploads: list[dict] = field(default_factory=list)
    reached: list[dict] = field(default_factory=list)
    step_marks: list[tuple[float, float, int]] = field(default_factory=list)  # (t_s, mission s, step): the world's DISOMPSTEP
    world_events: list[tuple[float, str, int, int]] = field(default_factory=list)  # (t_s, kind, uav, target) it was told
    last_step: int | None = None              # the mission's last step, as the world's DISOMPLAST says
    on_mission_clock: bool = False            # its fixes' stamps are mission time (from its step marks)
    _mode: str | None = None
    _pending: list = field(default_factory=list)             # mode changes before the first clock reading

    boot: int = 0                              # boots seen so far (its clock went back by more than REBOOT_S)
    armed_boot: list[int] = field(default_factory=list)   # the boot of each ``armed`` entry
    speed_boot: list[int] = field(default_factory=list)   # the boot of each ``speed`` sample

    @property
    def now_s(self) -> float | None:
        return self.boot_ms[-1] / 1000.0 if self.boot_ms else None

    def add_clock(self, boot_ms: int, stamp_us: int) -> None:
        """A reading of its clock, logged at ``stamp_us``."""
        if self.boot_ms and boot_ms < self.boot_ms[-1] - REBOOT_S * 1000:
            self.boot += 1
        self.boot_ms.append(boot_ms)
        self.boot_us.append(stamp_us)

    def add_armed(self, t_s: float | None, on: bool) -> None:
        self.armed.append((t_s, on))
        self.armed_boot.append(self.boot)

    def add_speed(self, t_s: float, speed_mps: float, fix: bool) -> None:
        self.speed.append((t_s, speed_mps, fix))
        self.speed_boot.append(self.boot)


def _mode_name(msg) -> str:
    from pymavlink import mavutil

    return mavutil.mode_string_v10(msg)


class _Collector:
    """Feeds on decoded messages (:func:`~.logs.scan_tlog`'s ``on_message``)."""

    def __init__(self):
        self.uavs: dict[int, UavLog] = {}
        self.senders: dict[int, int] = {}   # sysid -> MAV_TYPE heard in its HEARTBEAT
        self._gps_raw: dict[int, bool] = {}  # sysid -> its GPS_RAW_INT was heard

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
            if not u.armed or u.armed[-1][1] != armed or u.armed_boot[-1] != u.boot:  # each boot says its own
                u.add_armed(u.now_s, armed)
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
            u.add_clock(tb, stamp_us)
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
            if not self._gps_raw.get(src) and t is not None:  # ground speed from the EKF when no GPS_RAW_INT is logged
                u.add_speed(t, math.hypot(msg.vx, msg.vy) / 100.0, True)
        elif kind == "GPS_RAW_INT":
            if t is not None and msg.vel != 0xFFFF:
                if not self._gps_raw.get(src):
                    self._gps_raw[src] = True
                    u.speed, u.speed_boot = [], []  # the receiver's, as mavflighttime.py reads it, from the start again
                u.add_speed(t, msg.vel / 100.0, msg.fix_type >= 3)
        elif kind == "EXTENDED_SYS_STATE":
            if t is not None and msg.landed_state:  # 0: undefined
                u.in_air.append((t, msg.landed_state in (2, 3, 4)))  # in air, taking off, landing
        elif kind == "ATTITUDE":
            u.roll_deg.append((t, math.degrees(msg.roll)))
            u.yaw_rate_deg_s.append(math.degrees(msg.yawspeed))
        elif kind == "VFR_HUD":
            if t is not None and math.isfinite(msg.airspeed):
                u.airspeed.append((t, msg.airspeed))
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
    if "FW_R_LIM" in params:  # PX4 fixed-wing
        return params["FW_R_LIM"]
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


GROUND_SPEED_MPS = 3.0   # moving, as mavflighttime.py's default


def _flights(u: UavLog) -> list[tuple[float, float]]:
    """The stretches in the air: armed, with a 3-D fix and over ``GROUND_SPEED_MPS`` over the
    ground (mavflighttime.py's rule, and armed), from one sample to the first one below it; a
    reboot ends a flight at the last sample before it."""
    armed_at: dict[int, list[tuple[float, bool]]] = {}
    for (t, on), k in zip(u.armed, u.armed_boot):
        if t is not None:
            armed_at.setdefault(k, []).append((t, on))
    known = bool(u.armed)
    out, start, last, boot = [], None, None, 0
    armed, j, on = armed_at.get(0, []), 0, not known
    for (t, v, fix), k in zip(u.speed, u.speed_boot):
        if k != boot:
            if start is not None:
                out.append((start, last))
                start = None
            boot, armed, j, on, last = k, armed_at.get(k, []), 0, not known, None
        while j < len(armed) and armed[j][0] <= t:
            on = armed[j][1]
            j += 1
        if not fix:
            continue
        last = t
        if start is None and on and v > GROUND_SPEED_MPS:
            start = t
        elif start is not None and (v < GROUND_SPEED_MPS or not on):
            out.append((start, t))
            start = None
    if start is not None and last is not None:
        end = u.now_s if u.now_s is not None and u.now_s >= last else last
        out.append((start, end))
    return out


def _flag_time(flags: list[tuple[float, bool]], end: float | None) -> float | None:
    if not flags:
        return None
    total = 0.0
    for (t, on), nxt in zip(flags, flags[1:] + [(end if end is not None else flags[-1][0], None)]):
        if on:
            total += max(0.0, nxt[0] - t)
    return round(total, 3)


def _inside(times, spans: list[tuple[float, float]]) -> np.ndarray:
    """Which of ``times`` fall in any of ``spans`` (a None time in none)."""
    t = np.array([np.nan if x is None else x for x in times], dtype=float)
    if not spans or not len(t):
        return np.zeros(len(t), dtype=bool)
    sp = sorted(spans)
    starts = np.array([a for a, _ in sp])
    ends = np.maximum.accumulate(np.array([b for _, b in sp]))  # the farthest end of the spans begun by then
    i = np.searchsorted(starts, t, side="right") - 1
    ok = i >= 0
    out = np.zeros(len(t), dtype=bool)
    out[ok] = t[ok] <= ends[i[ok]]
    return out


def _max_turn_rate(u: UavLog, air: list[tuple[float, float]]) -> float | None:
    """The largest yaw rate: ATTITUDE's own, or (a log of headings) from consecutive headings
    in the air, where an EKF's yaw alignment on the ground is no turn."""
    if u.yaw_rate_deg_s:
        return round(max(abs(r) for r in u.yaw_rate_deg_s), 3)
    yaw_deg = [ty for ty, ok in zip(u.yaw_deg, _inside([t for t, _ in u.yaw_deg], air)) if ok] if air else u.yaw_deg
    if len(yaw_deg) < 2:
        return None
    t = np.array([a for a, _ in yaw_deg])
    yaw = np.unwrap(np.radians([b for _, b in yaw_deg]))
    dt = np.diff(t)
    ok = (dt > 1e-3) & (dt < 1.0)  # neighbours in time, not the two sides of a gap
    if not ok.any():
        return None
    return round(float(np.degrees(np.abs(np.diff(yaw)[ok] / dt[ok])).max()), 3)


def _flag_spans(flags: list[tuple[float, bool]], end: float | None) -> list[tuple[float, float]]:
    out = []
    for (t, on), nxt in zip(flags, flags[1:] + [(end if end is not None else flags[-1][0], None)]):
        if on and nxt[0] >= t:
            out.append((t, nxt[0]))
    return out


def _time_base(u: UavLog) -> str:
    """What puts this vehicle's samples beside another's (separation across logs)."""
    if u.log is None:
        return "log stamps"                # a tlog: the recorder's clock, one for all it recorded
    if u.on_mission_clock:
        return "mission time (the world's step marks)"
    return "GPS time" if u.utc_minus_clock_s is not None else "own clock"


def _uav_report(u: UavLog) -> dict:
    flights = _flights(u)
    # the ranges over the air: the autopilot's own in-air flag where the log has it (a take-off
    # roll is moving but on the ground), else the flights
    air = _flag_spans(u.in_air, u.now_s) if u.in_air else flights
    in_air = _inside([f[1] for f in u.fixes], air) if air else np.ones(len(u.fixes), dtype=bool)
    fixes = [f for f, ok in zip(u.fixes, in_air) if ok]
    amsl = [a for a, ok in zip(u.amsl, in_air) if ok]
    airspeed = ([v for (t, v), ok in zip(u.airspeed, _inside([t for t, _ in u.airspeed], air)) if ok] if air
                else [v for _, v in u.airspeed])
    distance = 0.0
    if len(u.fixes) > 1:
        frame = LocalFrame(u.fixes[0][2], u.fixes[0][3])
        xy = np.array([frame.to_local(lat, lon) for _, _, lat, lon, _ in u.fixes])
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
    out = {
        "clock": u.clock,
        "time_base": _time_base(u),
        "log_span_s": round(sum(b - a for a, b in spans) / 1000.0, 3),
        "flight_time_s": round(float(sum(b - a for a, b in flights)), 3),
        "flights": [[round(a, 3), round(b, 3)] for a, b in flights],
        "in_air_time_s": _flag_time(u.in_air, end),   # the autopilot's own flag, where the log has it
        "reboots": max(0, len(spans) - 1),
        "clock_s": _range([b / 1000.0 for b in u.boot_ms]),
        "armed_time_s": round(armed_s, 3),
        "distance_m": round(distance, 1),
        "ranges_over": ("the air (the autopilot's in-air flag)" if u.in_air and air else "the air (flights)" if air
                        else "the whole log (no flight in it)"),
        "alt_rel_m": _range([f[4] for f in fixes if math.isfinite(f[4])]),
        "alt_amsl_m": _range([a for a in amsl if math.isfinite(a)]),
        "airspeed_mps": _range(airspeed),
        "max_bank_deg": round(max(rolls), 3) if rolls else None,
        "bank_limit_deg": limit,
        "time_over_bank_limit_s": over,     # |roll| above the limit by more than 2 deg
        "max_turn_rate_deg_s": _max_turn_rate(u, air),
        "modes": [{"t_s": None if m["t_s"] is None else round(m["t_s"], 3), "mode": m["mode"]} for m in u.modes],
        "commands": u.commands,
        "mission_uploads": u.mission_uploads,
        "mission_items": u.mission_items,
        "waypoints_reached": [{"t_s": round(r["t_s"], 3) if r["t_s"] is not None else None, "seq": r["seq"]}
                              for r in u.reached],
        "statustext": u.statustext,
        "errors": u.errors,
        "events": u.events,
        "ekf": u.ekf,
        "autopilot": _enum("MAV_AUTOPILOT", u.autopilot) if u.autopilot is not None else None,
        "positions": len(u.fixes),
        "parameters": len(u.params),
    }
    if u.log is not None:
        out["log"] = u.log
    return out


def _separation(uavs: list[UavLog], window: tuple[float, float] | None = None) -> tuple[float | None, float | None]:
    """(3-D, horizontal) closest approach of any two UAVs, time-aligned on the log's time
    (within ``window``, log seconds, when given). The horizontal one is the summary's own
    measure (:func:`~disomp_mav.world.metrics.min_separation`), on a grid of
    ``SEPARATION_GRID_S`` of the vehicles' time: a tlog's stamps are the recorder's clock, so
    a SITL log at speed-up k has its times stretched by the vehicles' clock rate first. The 3-D
    one is exact (:func:`_closest_3d`)."""
    from ..world.metrics import Track, min_separation
    from .mission import _clock_rate

    tracks = [u for u in uavs if len(u.fixes) > 1]
    if len(tracks) < 2:
        return None, None
    frame = LocalFrame(tracks[0].fixes[0][2], tracks[0].fixes[0][3])
    recorded = [u for u in tracks if u.log is None]  # on a recorder's clock (tlogs), one rate for all
    rate = _clock_rate(recorded) if recorded else 1.0
    if abs(rate - 1.0) < 0.01:
        rate = 1.0  # real time, or lockstep: the stamps are the vehicles' time already
    t0 = min(u.fixes[0][0] for u in tracks) / 1e6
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
        if u.log is None and rate != 1.0:
            t = t0 + (t - t0) * rate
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
            best3 = min(best3, _closest_3d(series[ids[a]], series[ids[b]]))
    if not math.isfinite(horizontal):
        return None, None
    return (round(best3, 2) if math.isfinite(best3) else None), round(horizontal, 2)


def _closest_3d(sa, sb) -> float:
    """The closest approach of two tracks (t, xy, alt), each interpolated linearly between its
    own samples: exact, on the union of their sample times (between two of them the distance
    vector is linear in time, so its smallest length has a closed form)."""
    (ta, xa, za), (tb, xb, zb) = sa, sb
    lo, hi = max(ta[0], tb[0]), min(ta[-1], tb[-1])
    if hi < lo:
        return math.inf
    t = np.unique(np.concatenate((ta[(ta >= lo) & (ta <= hi)], tb[(tb >= lo) & (tb <= hi)], [lo, hi])))
    d = np.stack([np.interp(t, ta, xa[:, 0]) - np.interp(t, tb, xb[:, 0]),
                  np.interp(t, ta, xa[:, 1]) - np.interp(t, tb, xb[:, 1]),
                  np.interp(t, ta, za) - np.interp(t, tb, zb)], axis=-1)
    best = float(np.sqrt((d * d).sum(axis=1)).min())
    if len(t) > 1:
        p, q = d[:-1], d[1:] - d[:-1]           # d(s) = p + s q, s in [0, 1]
        qq = (q * q).sum(axis=1)
        s = np.clip(np.where(qq > 0, -(p * q).sum(axis=1) / np.where(qq > 0, qq, 1.0), 0.0), 0.0, 1.0)
        m = p + s[:, None] * q
        best = min(best, float(np.sqrt((m * m).sum(axis=1)).min()))
    return best


def _vehicle_rates(uavs: dict[int, UavLog]) -> dict[int, float]:
    """Each vehicle's clock seconds per log second (1 within 1%: real time, or lockstep)."""
    from .mission import _clock_rate

    out = {}
    for sysid, u in uavs.items():
        r = _clock_rate([u])
        out[sysid] = 1.0 if abs(r - 1.0) < 0.01 else r
    return out


def _sources_report(scan: LogScan, rates: dict[int, float] | None = None) -> dict:
    """Per source: messages, lost, rates per type, span and gaps, all in seconds of the
    vehicles' clock (times from the log's first record). ``rates`` is sysid -> its clock's
    seconds per log second (from its time_boot_ms); a source that is no vehicle (the world, a
    ground station) runs on the vehicles' rate in the same log, since a SITL run paces them
    all alike: a tlog recorded at speed-up 10 says 4 Hz where the vehicle sent 4 Hz, and a
    gap is a silence of over a second of flight."""
    rates = rates or {}
    out = {}
    mine = sorted(rates[s] for s, _ in scan.sources if s in rates)
    log_rate = mine[len(mine) // 2] if mine else 1.0
    t0 = min((st.first_us for st in scan.sources.values() if st.first_us is not None), default=0)
    for (sysid, compid), st in sorted(scan.sources.items()):
        rate = rates.get(sysid, log_rate)
        span = (st.last_us - st.first_us) / 1e6 * rate if st.first_us is not None else 0.0
        out[f"{sysid}:{compid}"] = {
            "clock_rate": round(rate, 4),   # its clock's seconds per second of the log
            "messages": st.messages, "lost": st.lost, "lost_estimated": st.lost_estimated,
            "loss": round(st.lost / (st.messages + st.lost), 6) if st.messages + st.lost else 0.0,
            "span_s": round(span, 3),
            "gaps": st.silences(rate),   # silences over logs.GAP_US of its clock and twice its usual interval
            "longest_gap_s": round(st.longest_gap_us / 1e6 * rate, 3),
            "longest_gap_from_s": (None if st.longest_gap_from_us is None
                                   else round((st.longest_gap_from_us - t0) / 1e6 * rate, 3)),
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
    flight_logs: list[UavLog] = []   # one vehicle each: DataFlash logs (and ULogs)
    for p in paths:
        kind = sniff(p)
        if kind in ("dataflash", "dataflash-text", "ulog"):
            u = UavLog(1, log=str(p))
            fs = read_ulog(p, u) if kind == "ulog" else read_dataflash(p, u, text=kind == "dataflash-text")
            flight_logs.append(u)
            logs.append({"path": str(p), "format": kind, "records": fs.records, "bytes": fs.bytes,
                         "damage": [{"offset": o, "length": n, "kind": k} for o, n, k in fs.damage],
                         "vehicle": fs.vehicle, "types": dict(sorted(fs.counts.items())), "notes": fs.notes, "sources": {}})
            if progress is not None:
                progress(fs.bytes)
            continue
        scan = scan_tlog(p, on_message=col, progress=progress, on_frame=mcol, frame_ids=mcol.ids)
        scans.append(scan)
        logs.append({"path": str(p), "format": "tlog", "records": scan.records, "bytes": scan.bytes,
                     "undecoded": scan.undecoded,
                     "damage": [{"offset": d.offset, "length": d.length, "kind": d.kind} for d in scan.damage],
                     "sources": _sources_report(scan, _vehicle_rates(col.uavs))})
    for u in flight_logs:  # a log with the world's step marks: its positions on mission time, which all such share
        to_mission = mission_map(u.step_marks) if u.step_marks else None
        if to_mission is not None and u.fixes:
            tm = to_mission([f[1] for f in u.fixes])
            u.fixes = [(int(round(float(m) * 1e6)), *rest) for m, (_, *rest) in zip(tm, u.fixes)]
            u.on_mission_clock = True
    for u in flight_logs:  # each its own vehicle: a sysid another log has too is numbered on
        if u.sysid in col.uavs:
            was, u.sysid = u.sysid, next(i for i in range(1, 1 << 16) if i not in col.uavs)
            logs[[log["path"] for log in logs].index(u.log)]["notes"].append(
                f"its vehicle says sysid {was}, which another log has: reported as UAV {u.sysid}")
        col.uavs[u.sysid] = u
    sources: dict = {}
    for log in logs:
        for key, st in log["sources"].items():
            agg = sources.setdefault(key, {"messages": 0, "lost": 0})
            agg["messages"] += st["messages"]
            agg["lost"] += st["lost"]
    mission, series, window = mission_of(mcol, list(col.uavs.values()), [Path(p) for p in paths], scenario, scenario_as)
    bases = {_time_base(u) for u in col.uavs.values() if u.fixes}
    if len(bases) > 1 or "own clock" in bases and len([u for u in col.uavs.values() if u.fixes]) > 1:
        mission.setdefault("notes", []).append(
            f"the vehicles' positions are on different clocks ({', '.join(sorted(bases))}): their separation is only as "
            "good as those clocks agree")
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
