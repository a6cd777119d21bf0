"""The world: ground truth that no UAV sees directly, as a core without sockets or clock.

    world.receive(data, now_s)          # MAVLink from the router
    world.poll(now_s) -> [(sysid, frame)]

For a scenario, the world moves the targets in simulation time (the kinematic simulator's
target motion, one scenario step at a time), holds the threats, and reads each vehicle's
position from its GLOBAL_POSITION_INT (compid 1). For each UAV it sends, from that UAV's
camera (sysid i, compid 100), a DISOMP_TARGET_REPORT for every live target within R_S and
a DISOMP_THREAT_REPORT for every threat within sensing range (lambda R_T +
``threat_sense_m``), at ``sensor_rate_hz``. A UAV strikes by claiming a target
(DISOMP_TARGET_STATUS, state CLAIMED); the world resolves the strike when that UAV is
within R_A of the target, once, and reports DISOMP_TARGET_STATUS DESTROYED from its own
sysid 251. It shows the live targets to ground stations as ADSB_VEHICLE.

``poll`` returns frames keyed by the sysid whose link should carry them: a UAV's camera
frames by its sysid, the world's own by 251.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from disomp_mav.geodesy import LocalFrame
from disomp_mav.kinematic import TargetTruth
from disomp_mav.scenario import Scenario

from . import dialect
from .framing import Framer

__all__ = ["World", "WorldEvent", "WORLD_SYSID", "CAMERA_COMPID"]

WORLD_SYSID = 251
CAMERA_COMPID = 100
_GLOBAL_POSITION_INT = 33


@dataclass(frozen=True)
class WorldEvent:
    t_s: float
    uav: int
    target: int
    kind: str  # "detected" or "destroyed"


@dataclass
class World:
    scenario: Scenario
    seed: int = 0
    sensor_rate_hz: float = 2.0
    adsb_rate_hz: float = 1.0
    claim_timeout_s: float = 3.0
    positions: dict[int, tuple[float, float]] = field(default_factory=dict)  # sysid -> local (x_east, y_north)
    events: list[WorldEvent] = field(default_factory=list)

    def __post_init__(self):
        sc = self.scenario
        self.D = dialect.load()
        self.frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
        self.targets = TargetTruth(sc, np.random.default_rng(np.random.SeedSequence(self.seed).spawn(1)[0]))
        self._steps = 0
        self._framer = Framer()
        self._mav = {}  # (sysid, compid) -> encoder, so each source keeps its own sequence
        self._claims: dict[int, tuple[int, float]] = {}  # uav -> (target, t_s)
        self._next_sensor = 0.0
        self._next_adsb = 0.0
        self._out: list[tuple[int, bytes]] = []
        self._detected: set[tuple[int, int]] = set()
        self._boot_s: float | None = None

    # ------------------------------------------------------------------ input

    def _enc(self, sysid: int, compid: int):
        key = (sysid, compid)
        if key not in self._mav:
            self._mav[key] = self.D.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        return self._mav[key]

    def receive(self, data: bytes, now_s: float, datagram: bool = True) -> None:
        rx = self._enc(WORLD_SYSID, 0)
        for fr in self._framer.feed(data, datagram=datagram):
            if fr.msgid == _GLOBAL_POSITION_INT and fr.compid == 1 and len(fr.payload) >= 12:
                lat, lon = np.frombuffer(fr.payload.ljust(12, b"\0")[4:12], dtype="<i4")
                self.positions[fr.sysid] = self.frame.to_local(lat / 1e7, lon / 1e7)
            elif fr.msgid == self.D.MAVLINK_MSG_ID_DISOMP_TARGET_STATUS:
                try:
                    (msg,) = rx.parse_buffer(fr.raw) or [None]
                except Exception:
                    continue
                if msg is not None and msg.state == self.D.DISOMP_TARGET_STATE_CLAIMED:
                    self._claims[msg.uav_sysid] = (msg.target_id, now_s)

    # ------------------------------------------------------------------ time

    def _advance(self, now_s: float) -> None:
        step_s = self.scenario.uav_model.step_s
        while (self._steps + 1) * step_s <= now_s:
            self.targets.move()
            self._steps += 1

    def _boot_ms(self, now_s: float) -> int:
        if self._boot_s is None:
            self._boot_s = now_s
        return int((now_s - self._boot_s) * 1000) & 0xFFFFFFFF

    def _resolve_strikes(self, now_s: float) -> None:
        ra = self.scenario.uav_model.attack_radius_m
        t = self.targets
        for uav, (tid, t_claim) in list(self._claims.items()):
            if now_s - t_claim > self.claim_timeout_s or uav not in self.positions or tid not in t.ids:
                continue
            i = t.ids.index(tid)
            ux, uy = self.positions[uav]
            if t.alive[i] and math.hypot(t.x[i] - ux, t.y[i] - uy) <= ra:
                t.alive[i] = False
                del self._claims[uav]
                self.events.append(WorldEvent(now_s, uav, tid, "destroyed"))
                m = self._enc(WORLD_SYSID, 1)
                self._out.append((WORLD_SYSID, m.disomp_target_status_encode(
                    self._boot_ms(now_s), tid, uav, self.D.DISOMP_TARGET_STATE_DESTROYED, 0.0).pack(m)))

    def _sense(self, now_s: float) -> None:
        sc = self.scenario
        rs = sc.uav_model.detect_radius_m
        t = self.targets
        ms = self._boot_ms(now_s)
        for uav in sorted(self.positions):
            ux, uy = self.positions[uav]
            cam = self._enc(uav, CAMERA_COMPID)
            for i in np.flatnonzero(t.alive & ((t.x - ux) ** 2 + (t.y - uy) ** 2 <= rs * rs)):
                lat, lon = self.frame.to_global(float(t.x[i]), float(t.y[i]))
                course = (90.0 - float(t.heading[i])) % 360.0  # scenario heading (ccw from east) -> compass
                self._out.append((uav, cam.disomp_target_report_encode(ms, t.ids[i], int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                                        course, float(t.speed[i]), float(t.value[i])).pack(cam)))
                if (uav, t.ids[i]) not in self._detected:
                    self._detected.add((uav, t.ids[i]))
                    self.events.append(WorldEvent(now_s, uav, t.ids[i], "detected"))
            for th in sc.threat:
                if math.hypot(th.x_m - ux, th.y_m - uy) <= th.radius_m * sc.uav_model.threat_margin_ratio + sc.uav_model.threat_sense_m:
                    lat, lon = self.frame.to_global(th.x_m, th.y_m)
                    self._out.append((uav, cam.disomp_threat_report_encode(ms, th.id, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                                            th.radius_m).pack(cam)))

    def _adsb(self, now_s: float) -> None:
        t = self.targets
        m = self._enc(WORLD_SYSID, 1)
        flags = (self.D.ADSB_FLAGS_VALID_COORDS | self.D.ADSB_FLAGS_VALID_ALTITUDE | self.D.ADSB_FLAGS_VALID_HEADING
                 | self.D.ADSB_FLAGS_VALID_VELOCITY | self.D.ADSB_FLAGS_VALID_CALLSIGN)
        alt_mm = int(self.scenario.area.origin_alt_m * 1000)
        for i in np.flatnonzero(t.alive):
            lat, lon = self.frame.to_global(float(t.x[i]), float(t.y[i]))
            course = (90.0 - float(t.heading[i])) % 360.0
            self._out.append((WORLD_SYSID, m.adsb_vehicle_encode(
                0xD15000 + t.ids[i], int(round(lat * 1e7)), int(round(lon * 1e7)), self.D.ADSB_ALTITUDE_TYPE_GEOMETRIC, alt_mm,
                int(course * 100) % 36000, int(float(t.speed[i]) * 100), 0, f"TGT{t.ids[i]:02d}".encode(),
                self.D.ADSB_EMITTER_TYPE_SERVICE_SURFACE, 1, flags, 0).pack(m)))

    def poll(self, now_s: float) -> list[tuple[int, bytes]]:
        self._advance(now_s)
        self._resolve_strikes(now_s)
        if now_s >= self._next_sensor:
            self._next_sensor = now_s + 1.0 / self.sensor_rate_hz
            self._sense(now_s)
        if now_s >= self._next_adsb:
            self._next_adsb = now_s + 1.0 / self.adsb_rate_hz
            self._adsb(now_s)
        out, self._out = self._out, []
        return out
