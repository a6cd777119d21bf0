"""ArduPilot DataFlash logs (binary ``.bin``, text ``.log``) read through pymavlink's DataFlash
reader into the same per-vehicle record a tlog gives (:class:`~.report.UavLog`).

One log is one vehicle over one boot; its clock is ``TimeUS`` (microseconds since boot). What
is taken, by message:

- positions: POS (the EKF's, as GLOBAL_POSITION_INT is), or GPS with a 3-D fix when the log
  has no POS; ground speed and fix from GPS (the first receiver);
- attitude: ATT (bank; the turn rate from its yaw); airspeed: CTUN ``As`` (the estimate
  VFR_HUD carries), else ARSP;
- state: MODE, ARM (else EV armed/disarmed, else STAT ``Armed``), STAT ``isFlying`` (the
  autopilot's own in-air flag); PARM; CMD (mission items); MSG (and "Reached waypoint #n");
- faults: ERR (subsystem and code, named), EV (events, named), and the EKF's health from
  XKF4 / NKF4 of core 0: its filter-fault and timeout bits and its innovation test ratios;
- its GPS clock (GPS ``GWk``/``GMS``): UTC of ``TimeUS`` 0, to put several logs on one clock;
- the mission, where the project's world flew with it: NVAL ``DISOMPSTEP`` (each step's start
  and its mission time, as received), ``DISOMPLAST`` (its last step) and MSG ``SRC=251/1:UAV i detected|destroyed target j``.

Only those types are decoded (the reader's index skips the others); every type is counted, as
``mavlogdump.py`` counts. A stretch of bytes that is no record, and a record cut short at the
end, are reported with their offsets, as the tlog reader reports damage.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..mavlink.ids import LAST_STEP_MARK, MAX_UAV_SYSID, STEP_MARK, WORLD_SYSID
from .formats import LogFormatError, quiet

__all__ = ["DataflashScan", "read_dataflash", "ERR_SUBSYSTEMS", "EVENTS", "GPS_EPOCH_UTC_S"]

GPS_EPOCH_UTC_S = 315964800.0       # 1980-01-06 in UNIX seconds
GPS_LEAP_S = 18                      # GPS - UTC since 2017 (ArduPilot logs GPS time)
_WANTED = ["PARM", "MODE", "ARM", "EV", "ERR", "STAT", "GPS", "POS", "ATT", "CTUN", "ARSP", "CMD", "MSG", "VER",
           "XKF4", "NKF4", "NVAL"]
_WORLD_SAYS = re.compile(rf"^SRC={WORLD_SYSID}/\d+:UAV (\d{{1,3}}) (detected|destroyed) target (\d{{1,5}})$")
_REACHED = re.compile(r"Reached (?:waypoint|command) #(\d+)")
_SKIPPED = re.compile(r"Skipped (\d+) bad bytes in log at offset (\d+)")
_BAD_HEADER = re.compile(r"bad header 0x[0-9a-f]+(?: 0x[0-9a-f]+)? at (\d+)")

# ArduPilot's AP_Logger LogErrorSubsystem and LogEvent (AP_Logger/AP_Logger.h)
ERR_SUBSYSTEMS = {
    1: "MAIN", 2: "RADIO", 3: "COMPASS", 4: "OPTFLOW", 5: "FAILSAFE_RADIO", 6: "FAILSAFE_BATT", 7: "FAILSAFE_GPS",
    8: "FAILSAFE_GCS", 9: "FAILSAFE_FENCE", 10: "FLIGHT_MODE", 11: "GPS", 12: "CRASH_CHECK", 13: "FLIP",
    14: "AUTOTUNE", 15: "PARACHUTES", 16: "EKFCHECK", 17: "FAILSAFE_EKFINAV", 18: "BARO", 19: "CPU",
    20: "FAILSAFE_ADSB", 21: "TERRAIN", 22: "NAVIGATION", 23: "FAILSAFE_TERRAIN", 24: "EKF_PRIMARY",
    25: "THRUST_LOSS_CHECK", 26: "FAILSAFE_SENSORS", 27: "FAILSAFE_LEAK", 28: "PILOT_INPUT", 29: "FAILSAFE_VIBE",
    30: "INTERNAL_ERROR", 31: "FAILSAFE_DEADRECKON",
}
EVENTS = {
    10: "ARMED", 11: "DISARMED", 15: "AUTO_ARMED", 17: "LAND_COMPLETE_MAYBE", 18: "LAND_COMPLETE",
    19: "LOST_GPS", 21: "FLIP_START", 22: "FLIP_END", 25: "SET_HOME", 26: "SET_SIMPLE_ON", 27: "SET_SIMPLE_OFF",
    28: "NOT_LANDED", 29: "SET_SUPERSIMPLE_ON", 30: "AUTOTUNE_INITIALISED", 31: "AUTOTUNE_OFF",
    32: "AUTOTUNE_RESTART", 33: "AUTOTUNE_SUCCESS", 34: "AUTOTUNE_FAILED", 35: "AUTOTUNE_REACHED_LIMIT",
    36: "AUTOTUNE_PILOT_TESTING", 37: "AUTOTUNE_SAVEDGAINS", 38: "SAVE_TRIM", 39: "SAVEWP_ADD_WP",
    41: "FENCE_ENABLE", 42: "FENCE_DISABLE", 43: "ACRO_TRAINER_OFF", 44: "ACRO_TRAINER_LEVELING",
    45: "ACRO_TRAINER_LIMITED", 46: "GRIPPER_GRAB", 47: "GRIPPER_RELEASE", 49: "PARACHUTE_DISABLED",
    50: "PARACHUTE_ENABLED", 51: "PARACHUTE_RELEASED", 52: "LANDING_GEAR_DEPLOYED", 53: "LANDING_GEAR_RETRACTED",
    54: "MOTORS_EMERGENCY_STOPPED", 55: "MOTORS_EMERGENCY_STOP_CLEARED", 56: "MOTORS_INTERLOCK_DISABLED",
    57: "MOTORS_INTERLOCK_ENABLED", 58: "ROTOR_RUNUP_COMPLETE", 59: "ROTOR_SPEED_BELOW_CRITICAL",
    60: "EKF_ALT_RESET", 61: "LAND_CANCELLED_BY_PILOT", 62: "EKF_YAW_RESET", 63: "AVOIDANCE_ADSB_ENABLE",
    64: "AVOIDANCE_ADSB_DISABLE", 65: "AVOIDANCE_PROXIMITY_ENABLE", 66: "AVOIDANCE_PROXIMITY_DISABLE",
    67: "GPS_PRIMARY_CHANGED", 71: "ZIGZAG_STORE_A", 72: "ZIGZAG_STORE_B", 73: "LAND_REPO_ACTIVE",
    74: "STANDBY_ENABLE", 75: "STANDBY_DISABLE", 76: "FENCE_ALT_MAX_ENABLE", 77: "FENCE_ALT_MAX_DISABLE",
    78: "FENCE_ALT_MIN_ENABLE", 79: "FENCE_ALT_MIN_DISABLE", 80: "FENCE_CIRCLE_ENABLE",
    81: "FENCE_CIRCLE_DISABLE", 82: "FENCE_POLYGON_ENABLE", 83: "FENCE_POLYGON_DISABLE",
    85: "EK3_SOURCES_SET_TO_PRIMARY", 86: "EK3_SOURCES_SET_TO_SECONDARY", 87: "EK3_SOURCES_SET_TO_TERTIARY",
    90: "AIRSPEED_PRIMARY_CHANGED", 163: "SURFACED", 164: "NOT_SURFACED", 165: "BOTTOM_REACHED",
    166: "NOT_BOTTOM",
}
_EKF_RATIOS = ("SV", "SP", "SH", "SM", "SVT")  # velocity, position, height, magnetometer, airspeed test ratios


@dataclass
class DataflashScan:
    """What the reader saw of the file itself."""

    path: str
    kind: str                                  # "dataflash" or "dataflash-text"
    bytes: int = 0
    records: int = 0
    counts: dict[str, int] = field(default_factory=dict)   # records per type, as mavlogdump counts
    damage: list[tuple[int, int, str]] = field(default_factory=list)  # (offset, length, "corrupt"/"truncated")
    vehicle: str | None = None                 # the firmware's own words (VER / the first MSG)
    notes: list[str] = field(default_factory=list)


# the innovation timeouts (XKF4.TS bits) and solution-status flags (SS bits) worth a report
_TIMEOUTS = {0: "position", 1: "velocity", 2: "height", 3: "magnetometer", 4: "airspeed", 5: "drag"}
_STATUS = {14: "gps_glitching", 17: "rejecting_airspeed", 18: "dead_reckoning"}


class _Ekf:
    def __init__(self):
        self.samples = 0
        self.faults = 0          # samples with a filter fault bit set (FS)
        self.first_fault_t_s: float | None = None
        self.last_fault_t_s: float | None = None
        self.timeouts = {name: 0 for name in _TIMEOUTS.values()}  # samples with each innovation timed out
        self.status = {name: 0 for name in _STATUS.values()}
        self.max_ratio = {k: 0.0 for k in _EKF_RATIOS}
        self.over_1 = {k: 0 for k in _EKF_RATIOS}   # samples where the test ratio failed (> 1)
        self.source: str | None = None

    def add(self, t: float, m) -> None:
        self.samples += 1
        fs, ts, ss = (int(v) if isinstance(v, int) else 0 for v in (getattr(m, "FS", 0), getattr(m, "TS", 0),
                                                                    getattr(m, "SS", 0)))
        if fs:
            self.faults += 1
            if self.first_fault_t_s is None:
                self.first_fault_t_s = t
            self.last_fault_t_s = t
        for bit, name in _TIMEOUTS.items():
            if ts >> bit & 1:
                self.timeouts[name] += 1
        for bit, name in _STATUS.items():
            if ss >> bit & 1:
                self.status[name] += 1
        for k in _EKF_RATIOS:
            v = getattr(m, k, None)
            if isinstance(v, (int, float)) and math.isfinite(v):
                self.max_ratio[k] = max(self.max_ratio[k], float(v))
                if v > 1.0:
                    self.over_1[k] += 1

    def report(self) -> dict | None:
        if not self.samples:
            return None
        return {"source": self.source, "samples": self.samples, "fault_samples": self.faults,
                "faults_from_t_s": self.first_fault_t_s, "faults_until_t_s": self.last_fault_t_s,
                "timeout_samples": dict(self.timeouts), "status_samples": dict(self.status),
                "max_test_ratio": {k: round(v, 3) for k, v in self.max_ratio.items()},
                "test_ratio_over_1_samples": dict(self.over_1)}


def _num(v) -> float | None:
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def read_dataflash(path: str | Path, uav, text: bool = False) -> DataflashScan:
    """Read ``path`` into ``uav`` (a :class:`~.report.UavLog`); the scan says what the file held.
    :class:`~.formats.LogFormatError` when pymavlink cannot read it as DataFlash at all."""
    from pymavlink import DFReader, mavutil

    p = Path(path)
    scan = DataflashScan(str(p), "dataflash-text" if text else "dataflash", bytes=p.stat().st_size)
    said = io.StringIO()
    try:
        with quiet(said):
            r = DFReader.DFReader_text(str(p)) if text else DFReader.DFReader_binary(str(p))
    except (MemoryError, RecursionError) as exc:
        raise LogFormatError(f"{p}: a DataFlash log too damaged to read ({type(exc).__name__})") from None
    except Exception as exc:  # the reader's own failure on what is no DataFlash after all
        raise LogFormatError(f"{p}: not readable as a DataFlash log ({type(exc).__name__}: {exc})"[:300]) from None
    try:
        names = getattr(r, "id_to_name", {}) or {}
        counts = getattr(r, "counts", None)
        if isinstance(counts, dict):  # the text reader counts by name
            scan.counts = {str(k): int(c) for k, c in counts.items() if c}
        elif counts is not None and names:
            scan.counts = {names[i]: int(c) for i, c in enumerate(counts) if c and i in names}
            _cut_short(r, scan)
        modes = mavutil.mode_mapping_bynumber(getattr(r, "mav_type", None) or mavutil.mavlink.MAV_TYPE_FIXED_WING) or {}
        with quiet(said):
            _read(r, uav, scan, modes)
    finally:
        with contextlib.suppress(Exception):
            r.close() if hasattr(r, "close") else None
    if not scan.counts:  # the text reader keeps no index: what it read
        scan.counts = dict(uav.counts)
    scan.records = sum(scan.counts.values())
    for line in said.getvalue().splitlines():
        m = _SKIPPED.search(line)
        if m:
            scan.damage.append((int(m.group(2)), int(m.group(1)), "corrupt"))
            continue
        m = _BAD_HEADER.search(line)
        if m:
            ofs = int(m.group(1))
            if scan.damage and scan.damage[-1][2] == "corrupt" and scan.damage[-1][0] + scan.damage[-1][1] == ofs:
                o, n, k = scan.damage[-1]
                scan.damage[-1] = (o, n + 1, k)
            else:
                scan.damage.append((ofs, 1, "corrupt"))
    return scan


def _cut_short(r, scan: DataflashScan) -> None:
    """A record whose header the index counted but whose body the file ends inside (a log
    closed by a power cut or a kill) is no record: it is taken off the counts and said."""
    offsets, formats, n = getattr(r, "offsets", None), getattr(r, "formats", {}), getattr(r, "data_len", 0)
    if not offsets:
        return
    for i, offs in enumerate(offsets):
        fmt = formats.get(i)
        if not offs or fmt is None or i not in r.id_to_name:
            continue
        last = offs[-1]
        if last + fmt.len > n:
            name = r.id_to_name[i]
            scan.counts[name] -= 1
            if not scan.counts[name]:
                del scan.counts[name]
            scan.damage.append((last, n - last, "truncated"))


def _read(r, u, scan: DataflashScan, modes: dict) -> None:
    u.clock = "TimeUS"
    ekf = _Ekf()
    armed_from = None           # "ARM", "EV" or "STAT": the first kind that said it
    airspeed_from = None
    have_pos = "POS" in scan.counts or not scan.counts
    sysid = None
    while True:
        try:
            m = r.recv_match(type=_WANTED)
        except Exception as exc:  # the reader's own failure on a damaged record: what came before stays
            scan.notes.append(f"reading stopped at offset {getattr(r, 'offset', '?')}: {type(exc).__name__}: {exc}"[:200])
            break
        if m is None:
            break
        kind = m.get_type()
        u.counts[kind] = u.counts.get(kind, 0) + 1
        us = getattr(m, "TimeUS", None)
        if not isinstance(us, int) or us < 0:
            us = None
        if us is not None:
            u.add_clock(us // 1000, us)
        t = u.now_s
        if kind == "PARM":
            name, value = getattr(m, "Name", None), _num(getattr(m, "Value", None))
            if isinstance(name, str) and value is not None:
                u.params[name] = value
                if name in ("SYSID_THISMAV", "MAV_SYSID") and 0 < value < 256:
                    sysid = int(value)
        elif kind == "MODE":
            num = getattr(m, "ModeNum", getattr(m, "Mode", None))
            name = modes.get(num, str(num))
            if name != u._mode:
                u._mode = name
                u.modes.append({"t_s": t, "mode": name})
        elif kind == "ARM" or (kind == "EV" and getattr(m, "Id", None) in (10, 11)) or kind == "STAT":
            if kind == "STAT":
                flying = getattr(m, "isFlying", None)
                if flying is not None and t is not None:
                    u.in_air.append((t, bool(flying)))
            if kind == "EV":
                u.events.append({"t_s": t, "event": EVENTS.get(m.Id, str(m.Id))})
            state = (bool(getattr(m, "ArmState", 0)) if kind == "ARM" else
                     m.Id == 10 if kind == "EV" else bool(getattr(m, "Armed", 0)))
            if armed_from is None or armed_from == kind or (armed_from == "STAT" and kind != "STAT"):
                if armed_from == "STAT" and kind != "STAT":
                    u.armed, u.armed_boot = [], []  # a better source than the 10 Hz flag: from the start again
                armed_from = kind
                # ARM and EV are events, each said (a log of several boots arms in each); the
                # 10 Hz flag only where it changes
                if kind != "STAT" or not u.armed or u.armed[-1][1] != state:
                    u.add_armed(t, state)
        elif kind == "EV":
            u.events.append({"t_s": t, "event": EVENTS.get(getattr(m, "Id", None), str(getattr(m, "Id", None)))})
        elif kind == "ERR":
            sub, code = getattr(m, "Subsys", None), getattr(m, "ECode", None)
            u.errors.append({"t_s": t, "subsystem": ERR_SUBSYSTEMS.get(sub, str(sub)), "code": code})
        elif kind == "GPS":
            if getattr(m, "I", 0) not in (0, None):
                continue
            status, spd = getattr(m, "Status", 0), _num(getattr(m, "Spd", None))
            fix = isinstance(status, int) and status >= 3
            if t is not None and spd is not None:
                u.add_speed(t, spd, fix)
            wk, ms = getattr(m, "GWk", 0), getattr(m, "GMS", 0)
            if fix and u.utc_minus_clock_s is None and isinstance(wk, int) and isinstance(ms, int) and wk > 0 and us:
                u.utc_minus_clock_s = GPS_EPOCH_UTC_S + wk * 604800.0 + ms / 1000.0 - GPS_LEAP_S - us / 1e6
            if not have_pos and fix:
                _fix(u, us, t, m, getattr(m, "Alt", None), None)
        elif kind == "POS":
            _fix(u, us, t, m, getattr(m, "Alt", None), getattr(m, "RelHomeAlt", None))
        elif kind == "ATT":
            roll, yaw = _num(getattr(m, "Roll", None)), _num(getattr(m, "Yaw", None))
            if t is not None and roll is not None:
                u.roll_deg.append((t, roll))
            if t is not None and yaw is not None:
                u.yaw_deg.append((t, yaw))
        elif kind in ("CTUN", "ARSP"):
            if kind == "ARSP" and getattr(m, "I", 0) not in (0, None):
                continue
            v = _num(getattr(m, "As" if kind == "CTUN" else "Airspeed", None))
            if v is None or t is None:
                continue
            if airspeed_from is None:
                airspeed_from = kind
            if kind == airspeed_from or (kind == "CTUN" and airspeed_from == "ARSP"):
                if kind != airspeed_from:
                    u.airspeed, airspeed_from = [], kind  # the estimate VFR_HUD carries, from the start again
                u.airspeed.append((t, v))
        elif kind == "CMD":
            u.mission_items.append({"t_s": t, "seq": getattr(m, "CNum", None), "total": getattr(m, "CTot", None),
                                    "command": getattr(m, "CId", None), "lat": _num(getattr(m, "Lat", None)),
                                    "lon": _num(getattr(m, "Lng", None)), "alt_m": _num(getattr(m, "Alt", None))})
        elif kind == "MSG":
            text = getattr(m, "Message", "")
            if not isinstance(text, str):
                continue
            if scan.vehicle is None and text.startswith(("ArduPlane", "ArduCopter", "ArduRover", "ArduSub", "Blimp",
                                                         "AntennaTracker")):
                scan.vehicle = text
            u.statustext.append({"t_s": t, "severity": None, "text": text})
            said = _WORLD_SAYS.match(text)
            if said and t is not None and 1 <= int(said.group(1)) <= MAX_UAV_SYSID and int(said.group(3)) < 65536:
                u.world_events.append((t, said.group(2), int(said.group(1)), int(said.group(3))))
            hit = _REACHED.search(text)
            if hit:
                u.reached.append({"t_s": t, "seq": int(hit.group(1))})
        elif kind == "NVAL":
            name, ms, value = getattr(m, "Name", None), getattr(m, "TimeBootMS", None), _num(getattr(m, "Value", None))
            if (name in (STEP_MARK, LAST_STEP_MARK) and getattr(m, "SSys", None) == WORLD_SYSID and isinstance(ms, int)
                    and t is not None and value is not None and 0 <= value <= 1e7 and value == int(value)):
                if name == STEP_MARK:
                    u.step_marks.append((t, ms / 1000.0, int(value)))
                else:
                    u.last_step = max(u.last_step or 0, int(value))
        elif kind in ("XKF4", "NKF4"):
            if getattr(m, "C", 0) not in (0, None) or (ekf.source not in (None, kind)):
                continue
            ekf.source = kind
            if t is not None:
                ekf.add(t, m)
    u.ekf = ekf.report()
    if sysid is not None:
        u.sysid = sysid
    if u.utc_minus_clock_s is not None:  # positions on the GPS clock, which every log shares
        shift = int(round(u.utc_minus_clock_s * 1e6))
        u.fixes = [(us + shift, *rest) for us, *rest in u.fixes]


def _fix(u, us, t, m, alt, rel) -> None:
    lat, lon = _num(getattr(m, "Lat", None)), _num(getattr(m, "Lng", None))
    if lat is None or lon is None or t is None or us is None:
        return
    if (abs(lat) < 1e-3 and abs(lon) < 1e-3) or abs(lat) > 90.0 or abs(lon) > 180.0:
        return
    alt = _num(alt)
    rel = _num(rel)
    u.fixes.append((us, t, lat, lon, rel if rel is not None else (alt if alt is not None else 0.0)))
    u.amsl.append(alt if alt is not None else math.nan)
