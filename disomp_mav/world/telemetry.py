"""What a SITL run's telemetry says: flown tracks, step rows and events, for the metrics.

:class:`TelemetryRecorder` is fed (mission time, frame) pairs: live from the router in
lockstep, or read back from the router's merged tlog after a realtime run. It keeps

- each vehicle's positions and courses from its GLOBAL_POSITION_INT (sysid i, compid 1),
- each vehicle's largest bank from ATTITUDE, and its modes from HEARTBEAT,
- detections (a camera's DISOMP_TARGET_REPORT, compid 100) and destructions (the world's
  DISOMP_TARGET_STATUS DESTROYED, sysid 251),

and turns them into the :mod:`disomp_mav.world.metrics` inputs: the position of each UAV at
the start of each step it flies (interpolated in time), its track over its steps, and the
events dated by step (the first step boundary at or after the event).

Fed as frames arrive on a host that can fall behind (``vehicle_clock=True``: ``disomp fly``, a
realtime run), a position is dated by the vehicle's own clock (its ``time_boot_ms``) put on
mission time by the smallest delay seen over the last ``CLOCK_WINDOW_S``: a burst of samples
read late in one go keeps each sample's own moment instead of all taking the moment of the read.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np

from .. import dialect
from ..geodesy import LocalFrame
from ..mavlink.framing import Frame
from ..mavlink.ids import AUTOPILOT_COMPID, CAMERA_COMPID, WORLD_SYSID
from ..physical import MissionClock
from .metrics import StepRow, Track

__all__ = ["TelemetryRecorder", "UavTelemetry"]

_GPI = struct.Struct("<IiiiihhhH")
_ATTITUDE = struct.Struct("<Iffffff")
_HEARTBEAT = struct.Struct("<IBBBBB")
CLOCK_WINDOW_S = 10.0   # mission seconds over which the smallest arrival delay of a vehicle's samples is taken


@dataclass
class UavTelemetry:
    t_s: list[float] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    heading_deg: list[float] = field(default_factory=list)  # course, ccw from east
    alt_rel_m: list[float] = field(default_factory=list)
    max_bank_deg: float = 0.0
    modes: list[tuple[float, int]] = field(default_factory=list)
    boot_ms: int | None = None                               # time_boot_ms of the last position taken
    delays: list[tuple[float, float]] = field(default_factory=list)  # (arrival t_s, arrival - boot s), recent


class TelemetryRecorder:
    def __init__(self, frame: LocalFrame, vehicle_clock: bool = False):
        self.frame = frame
        self.vehicle_clock = vehicle_clock
        self.D = dialect.load()
        self._rx = self.D.MAVLink(None)
        self.uavs: dict[int, UavTelemetry] = {}
        self.detections: list[tuple[float, int, int]] = []   # (t_s, uav, target), first sighting of each target
        self.destructions: list[tuple[float, int, int]] = []  # (t_s, uav, target)
        self._detected: set[int] = set()
        self._destroyed: set[int] = set()

    def feed(self, t_s: float, fr: Frame) -> None:
        mid = fr.msgid
        if fr.compid == AUTOPILOT_COMPID and fr.sysid != WORLD_SYSID:
            if mid == 33:
                boot_ms, lat, lon, _, rel, vx, vy, _, _ = _GPI.unpack(fr.payload.ljust(_GPI.size, b"\0"))
                if lat == 0 and lon == 0:
                    return  # no fix: not a place
                u = self.uavs.setdefault(fr.sysid, UavTelemetry())
                if self.vehicle_clock:
                    if u.boot_ms is not None and boot_ms == u.boot_ms:
                        return  # the same sample heard on another link
                    t_s = self._on_vehicle_clock(u, t_s, boot_ms)
                if u.t_s and t_s <= u.t_s[-1]:
                    return  # the same sample heard on another link, or one older than the last
                u.boot_ms = boot_ms
                x, y = self.frame.to_local(lat / 1e7, lon / 1e7)
                u.t_s.append(t_s)
                u.x_m.append(x)
                u.y_m.append(y)
                u.heading_deg.append(math.degrees(math.atan2(vx, vy)))  # vx north, vy east
                u.alt_rel_m.append(rel / 1000.0)
            elif mid == 30:
                roll = _ATTITUDE.unpack(fr.payload.ljust(_ATTITUDE.size, b"\0"))[1]
                u = self.uavs.setdefault(fr.sysid, UavTelemetry())
                u.max_bank_deg = max(u.max_bank_deg, abs(math.degrees(roll)))
            elif mid == 0:
                custom = _HEARTBEAT.unpack(fr.payload.ljust(_HEARTBEAT.size, b"\0"))[0]
                u = self.uavs.setdefault(fr.sysid, UavTelemetry())
                if not u.modes or u.modes[-1][1] != custom:
                    u.modes.append((t_s, custom))
            return
        if mid == self.D.MAVLINK_MSG_ID_DISOMP_TARGET_REPORT and fr.compid == CAMERA_COMPID:
            msg = self._decode(fr)
            if msg is not None and msg.target_id not in self._detected:
                self._detected.add(msg.target_id)
                self.detections.append((t_s, fr.sysid, msg.target_id))
        elif mid == self.D.MAVLINK_MSG_ID_DISOMP_TARGET_STATUS and fr.sysid == WORLD_SYSID:
            msg = self._decode(fr)
            if msg is not None and msg.state == self.D.DISOMP_TARGET_STATE_DESTROYED and msg.target_id not in self._destroyed:
                self._destroyed.add(msg.target_id)
                self.destructions.append((t_s, msg.uav_sysid, msg.target_id))

    @staticmethod
    def _on_vehicle_clock(u: UavTelemetry, arrival_s: float, boot_ms: int) -> float:
        """The mission time of a sample that the vehicle stamped ``boot_ms`` and that arrived
        at ``arrival_s``: its stamp plus the smallest delay of the last CLOCK_WINDOW_S (a
        vehicle whose clock went back, a reboot, starts the window again)."""
        delay = arrival_s - boot_ms / 1000.0
        if u.boot_ms is not None and boot_ms < u.boot_ms:
            u.delays.clear()
        u.delays.append((arrival_s, delay))
        while u.delays[0][0] < arrival_s - CLOCK_WINDOW_S:
            u.delays.pop(0)
        return min(arrival_s, boot_ms / 1000.0 + min(d for _, d in u.delays))

    def _decode(self, fr: Frame):
        try:
            return self._rx.decode(bytearray(fr.raw))
        except self.D.MAVError:
            return None

    # ------------------------------------------------------------------ results

    def _arrays(self, uav: int):
        u = self.uavs[uav]
        return (np.asarray(u.t_s), np.asarray(u.x_m), np.asarray(u.y_m), np.unwrap(np.radians(u.heading_deg)))

    def rows(self, clock: MissionClock, spans: dict[int, tuple[int, int]]) -> list[StepRow]:
        """Each UAV's pose at the start of every step in its span (first, last), inclusive."""
        out = []
        for uav, (first, last) in sorted(spans.items()):
            if uav not in self.uavs or not self.uavs[uav].t_s:
                continue
            t, x, y, h = self._arrays(uav)
            for k in range(first, last + 1):
                tk = clock.time_of(k)
                if tk > t[-1] + 1.0:  # telemetry ended before this step (a lost vehicle)
                    break
                hk = math.degrees(float(np.interp(tk, t, h)))
                out.append(StepRow(k, round(tk - clock.t0_s, 6), uav, float(np.interp(tk, t, x)), float(np.interp(tk, t, y)),
                                   (hk + 180.0) % 360.0 - 180.0))
        return out

    def tracks(self, clock: MissionClock, spans: dict[int, tuple[int, int]]) -> dict[int, Track]:
        """Each UAV's telemetry from the start of its first step to the start of its last,
        with the ends interpolated; times in seconds from step 0."""
        out = {}
        for uav, (first, last) in sorted(spans.items()):
            if uav not in self.uavs or not self.uavs[uav].t_s:
                continue
            t, x, y, _ = self._arrays(uav)
            t0, t1 = clock.time_of(first), min(clock.time_of(last), float(t[-1]))
            inside = (t > t0) & (t < t1)
            ts = np.concatenate([[t0], t[inside], [t1]])
            out[uav] = Track(ts - clock.t0_s, np.interp(ts, t, x), np.interp(ts, t, y))
        return out

    def events(self, clock: MissionClock) -> list[dict]:
        """Detections and destructions, dated by the first step boundary at or after them."""
        evs = [(t, uav, tid, "detected") for t, uav, tid in self.detections]
        evs += [(t, uav, tid, "destroyed") for t, uav, tid in self.destructions]
        evs.sort(key=lambda e: (e[0], e[3] != "detected"))
        out = []
        for t, uav, tid, kind in evs:
            step = max(0, math.ceil(clock.step_at(t) - 1e-9))
            out.append({"step": step, "t_s": round(t - clock.t0_s, 3), "uav": uav, "target": tid, "kind": kind})
        return out
