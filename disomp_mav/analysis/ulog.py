"""PX4 ULog files read through pyulog into the same per-vehicle record a tlog gives
(:class:`~.report.UavLog`).

One ULog is one vehicle over one boot; its clock is ``timestamp`` (microseconds since boot).
What is taken, by topic:

- positions: vehicle_global_position (altitudes above the first fix), else vehicle_gps_position /
  sensor_gps with a 3-D fix; ground speed, fix and the UTC clock from the latter;
- attitude: vehicle_attitude (bank and heading from its quaternion; the turn rate from
  vehicle_angular_velocity, else vehicle_attitude's own yawspeed, else from the headings);
  airspeed: airspeed_validated, else airspeed;
- state: vehicle_status (nav_state as the mode, arming_state, failsafe), vehicle_land_detected
  (the autopilot's own in-air flag), mission_result (waypoints reached), the parameters
  (initial and changed; MAV_SYS_ID is the sysid), the logged messages (errors are those of level
  ERR and worse);
- the estimator's health from estimator_status: filter faults, innovation test ratios.

Every topic instance is counted as ``ulog_info`` counts it (``name`` for instance 0, ``name:k``
for instance k). A file pyulog marks corrupt, and the logger's dropouts, are said.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from .formats import LogFormatError, quiet

__all__ = ["read_ulog", "NAV_STATES"]

# PX4 vehicle_status.nav_state
NAV_STATES = {
    0: "MANUAL", 1: "ALTCTL", 2: "POSCTL", 3: "AUTO_MISSION", 4: "AUTO_LOITER", 5: "AUTO_RTL", 6: "POSITION_SLOW",
    7: "AUTO_RTGS", 8: "AUTO_LANDENGFAIL", 9: "AUTO_LANDGPSFAIL", 10: "ACRO", 12: "DESCEND", 13: "TERMINATION",
    14: "OFFBOARD", 15: "STAB", 16: "RATTITUDE", 17: "AUTO_TAKEOFF", 18: "AUTO_LAND", 19: "AUTO_FOLLOW_TARGET",
    20: "AUTO_PRECLAND", 21: "ORBIT", 22: "AUTO_VTOL_TAKEOFF",
}
_ARMED = 2             # vehicle_status.arming_state ARMED
_LOG_ERR = 3           # syslog levels: 0 EMERG .. 3 ERR .. 7 DEBUG
_RATIOS = (("vel_test_ratio", "SV"), ("pos_test_ratio", "SP"), ("hgt_test_ratio", "SH"), ("mag_test_ratio", "SM"),
           ("tas_test_ratio", "SVT"))


class UlogScan:
    """What the reader saw of the file itself."""

    def __init__(self, path: Path):
        self.path = str(path)
        self.kind = "ulog"
        self.bytes = path.stat().st_size
        self.counts: dict[str, int] = {}
        self.damage: list[tuple[int, int, str]] = []
        self.vehicle: str | None = None
        self.notes: list[str] = []

    @property
    def records(self) -> int:
        return sum(self.counts.values())


class _GoingRound(Exception):
    pass


class _Guarded(io.BytesIO):
    """The file's bytes as pyulog reads them, with two guards against a damaged file:

    - pyulog skips a corrupt record by reading its header and body, then seeking back by the
      body's declared size less one byte; at the end of a file the body it got is shorter
      than declared, and that seek lands before the header, to read it again for ever. Such
      a seek is made to land where pyulog meant it to (one byte past the header).
    - whatever else makes it go round: reading more than ``_BUDGET`` times the file ends it."""

    _BUDGET = 20

    def __init__(self, data: bytes):
        super().__init__(data)
        self._left = self._BUDGET * len(data) + (1 << 20)
        self._asked = self._got = 0

    def read(self, n=-1):
        data = super().read(n)
        self._asked, self._got = (n if n is not None and n >= 0 else len(data)), len(data)
        self._left -= len(data) + 1
        if self._left < 0:
            raise _GoingRound()
        return data

    def seek(self, offset, whence=0):
        if whence == 1 and self._got < self._asked and offset == -2 - self._asked:
            offset = -2 - self._got
        return super().seek(offset, whence)


def _col(d, *names):
    for n in names:
        if n in d.data:
            return np.asarray(d.data[n])
    return None


def read_ulog(path: str | Path, uav) -> UlogScan:
    """Read ``path`` into ``uav`` (a :class:`~.report.UavLog`); :class:`~.formats.LogFormatError`
    when pyulog cannot read it at all."""
    from pyulog import ULog

    p = Path(path)
    scan = UlogScan(p)
    said = io.StringIO()
    try:
        with quiet(said):
            log = ULog(_Guarded(p.read_bytes()))
    except _GoingRound:
        raise LogFormatError(f"{p}: a ULog too damaged to read (pyulog went over the same bytes again and again)") from None
    except (MemoryError, RecursionError) as exc:
        raise LogFormatError(f"{p}: a ULog too damaged to read ({type(exc).__name__})") from None
    except Exception as exc:  # pyulog's own failure on what is no ULog after all
        raise LogFormatError(f"{p}: not readable as a ULog ({type(exc).__name__}: {exc})"[:300]) from None
    if log.file_corruption:
        warned = sum(1 for line in said.getvalue().splitlines() if line.strip())
        scan.notes.append(f"pyulog found the file corrupt in places and read on past them ({warned} warnings)")
    drops = getattr(log, "dropouts", []) or []
    if drops:
        scan.notes.append(f"the logger dropped data {len(drops)} times, "
                          f"{sum(d.duration for d in drops) / 1000.0:.1f} s in all")
    info = log.msg_info_dict
    scan.vehicle = " ".join(str(info[k]) for k in ("sys_name", "ver_hw", "ver_sw_branch") if k in info) or None
    for d in log.data_list:
        n = len(d.data.get("timestamp", ()))
        key = d.name if d.multi_id == 0 else f"{d.name}:{d.multi_id}"
        scan.counts[key] = scan.counts.get(key, 0) + n
    u = uav
    u.clock = "timestamp"
    _read(log, u, scan)
    return scan


def _topic(log, name):
    for d in log.data_list:
        if d.name == name and d.multi_id == 0 and len(d.data.get("timestamp", ())):
            return d
    return None


def _read(log, u, scan: UlogScan) -> None:
    params = dict(log.initial_parameters)
    for _, name, value in log.changed_parameters:
        params[name] = value
    u.params = {k: float(v) for k, v in params.items() if isinstance(v, (int, float)) and math.isfinite(v)}
    sysid = u.params.get("MAV_SYS_ID")
    if sysid is not None and 0 < sysid < 256:
        u.sysid = int(sysid)
    stamps = [int(log.start_timestamp), int(log.last_timestamp)]
    u.boot_us = [s for s in stamps if s >= 0]
    u.boot_ms = [s // 1000 for s in u.boot_us]

    st = _topic(log, "vehicle_status")
    if st is not None:
        t = st.data["timestamp"] / 1e6
        nav = _col(st, "nav_state")
        arming = _col(st, "arming_state")
        failsafe = _col(st, "failsafe")
        for i in range(len(t)):
            if nav is not None:
                name = NAV_STATES.get(int(nav[i]), str(int(nav[i])))
                if name != u._mode:
                    u._mode = name
                    u.modes.append({"t_s": float(t[i]), "mode": name})
            if arming is not None:
                on = int(arming[i]) == _ARMED
                if not u.armed or u.armed[-1][1] != on:
                    u.add_armed(float(t[i]), on)
            if failsafe is not None and i and bool(failsafe[i]) != bool(failsafe[i - 1]):
                u.events.append({"t_s": float(t[i]), "event": "FAILSAFE_ON" if failsafe[i] else "FAILSAFE_OFF"})
    ld = _topic(log, "vehicle_land_detected")
    if ld is not None and "landed" in ld.data:
        for t, landed in zip(ld.data["timestamp"] / 1e6, ld.data["landed"]):
            on = not bool(landed)
            if not u.in_air or u.in_air[-1][1] != on:
                u.in_air.append((float(t), on))

    gps = _topic(log, "vehicle_gps_position") or _topic(log, "sensor_gps")
    if gps is not None:
        t = gps.data["timestamp"] / 1e6
        fix = _col(gps, "fix_type")
        vel = _col(gps, "vel_m_s")
        utc = _col(gps, "time_utc_usec")
        for i in range(len(t)):
            ok = fix is not None and int(fix[i]) >= 3
            if vel is not None and math.isfinite(float(vel[i])):
                u.add_speed(float(t[i]), float(vel[i]), ok)
            if ok and utc is not None and u.utc_minus_clock_s is None and int(utc[i]) > 0:
                u.utc_minus_clock_s = int(utc[i]) / 1e6 - float(t[i])
    gp = _topic(log, "vehicle_global_position")
    if gp is not None:
        _fixes(u, gp.data["timestamp"], _col(gp, "lat"), _col(gp, "lon"), _col(gp, "alt"), scale=1.0)
    elif gps is not None:
        lat, lon = _col(gps, "latitude_deg"), _col(gps, "longitude_deg")
        scale = 1.0
        if lat is None:
            lat, lon, scale = _col(gps, "lat"), _col(gps, "lon"), 1e-7
        alt = _col(gps, "altitude_msl_m")
        if alt is None:
            alt = _col(gps, "alt")
            alt = None if alt is None else alt / 1000.0
        fix = _col(gps, "fix_type")
        keep = fix >= 3 if fix is not None else np.ones(len(gps.data["timestamp"]), dtype=bool)
        _fixes(u, gps.data["timestamp"][keep], None if lat is None else lat[keep], None if lon is None else lon[keep],
               None if alt is None else alt[keep], scale=scale)
    if u.utc_minus_clock_s is not None:
        shift = int(round(u.utc_minus_clock_s * 1e6))
        u.fixes = [(us + shift, *rest) for us, *rest in u.fixes]

    att = _topic(log, "vehicle_attitude")
    if att is not None and all(f"q[{k}]" in att.data for k in range(4)):
        q0, q1, q2, q3 = (att.data[f"q[{k}]"].astype(float) for k in range(4))
        roll = np.degrees(np.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2)))
        yaw = np.degrees(np.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 * q2 + q3 * q3)))
        t = att.data["timestamp"] / 1e6
        ok = np.isfinite(roll) & np.isfinite(yaw)
        u.roll_deg = list(zip(t[ok].tolist(), roll[ok].tolist()))
        u.yaw_deg = list(zip(t[ok].tolist(), (yaw[ok] % 360.0).tolist()))
        if "yawspeed" in att.data:
            r = np.degrees(att.data["yawspeed"].astype(float))
            u.yaw_rate_deg_s = r[np.isfinite(r)].tolist()
    av = _topic(log, "vehicle_angular_velocity")
    if av is not None and "xyz[2]" in av.data:
        r = np.degrees(av.data["xyz[2]"].astype(float))
        u.yaw_rate_deg_s = r[np.isfinite(r)].tolist()
    for name, fields in (("airspeed_validated", ("true_airspeed_m_s", "calibrated_airspeed_m_s", "indicated_airspeed_m_s")),
                         ("airspeed", ("true_airspeed_m_s", "indicated_airspeed_m_s"))):
        a = _topic(log, name)
        v = _col(a, *fields) if a is not None else None
        if v is not None:
            t = a.data["timestamp"] / 1e6
            ok = np.isfinite(v.astype(float))
            u.airspeed = list(zip(t[ok].tolist(), v[ok].astype(float).tolist()))
            break

    mr = _topic(log, "mission_result")
    if mr is not None and "seq_reached" in mr.data:
        last = None
        for t, seq in zip(mr.data["timestamp"] / 1e6, mr.data["seq_reached"]):
            if int(seq) >= 0 and seq != last:
                u.reached.append({"t_s": float(t), "seq": int(seq)})
            last = seq
    for m in log.logged_messages:
        t = m.timestamp / 1e6
        raw = int(m.log_level)
        level = raw - 48 if 48 <= raw <= 55 else raw if 0 <= raw <= 7 else None  # PX4 writes '0'..'7'; pyulog gives its code
        u.statustext.append({"t_s": t, "severity": level, "text": m.message})
        if level is not None and level <= _LOG_ERR:
            u.errors.append({"t_s": t, "subsystem": "logged message", "code": m.message})

    es = _topic(log, "estimator_status")
    if es is not None:
        ekf = {"source": "estimator_status", "samples": len(es.data["timestamp"])}
        ff = _col(es, "filter_fault_flags")
        if ff is not None:
            bad = np.flatnonzero(ff.astype(np.int64) != 0)
            ts = es.data["timestamp"] / 1e6
            ekf.update({"fault_samples": int(len(bad)), "faults_from_t_s": float(ts[bad[0]]) if len(bad) else None,
                        "faults_until_t_s": float(ts[bad[-1]]) if len(bad) else None})
        ratios, over = {}, {}
        for field, key in _RATIOS:
            v = _col(es, field)
            if v is None:
                continue
            v = v.astype(float)[np.isfinite(v.astype(float))]
            ratios[key] = round(float(v.max()), 3) if len(v) else 0.0
            over[key] = int((v > 1.0).sum())
        ekf["max_test_ratio"], ekf["test_ratio_over_1_samples"] = ratios, over
        u.ekf = ekf


def _fixes(u, stamps, lat, lon, alt, scale: float) -> None:
    if lat is None or lon is None:
        return
    lat = lat.astype(float) * scale
    lon = lon.astype(float) * scale
    alt = alt.astype(float) if alt is not None else np.full(len(lat), np.nan)
    ok = np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90.0) & (np.abs(lon) <= 180.0) & \
        ~((np.abs(lat) < 1e-3) & (np.abs(lon) < 1e-3))
    if not ok.any():
        return
    alt0 = next((a for a in alt[ok] if math.isfinite(a)), math.nan)
    for us, la, lo, a in zip(np.asarray(stamps)[ok].tolist(), lat[ok].tolist(), lon[ok].tolist(), alt[ok].tolist()):
        u.fixes.append((int(us), us / 1e6, la, lo, a - alt0 if math.isfinite(a) else math.nan))
        u.amsl.append(a)
