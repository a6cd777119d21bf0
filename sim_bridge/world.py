"""The world: ground truth that no UAV sees directly, as a MAVLink core without sockets or clock.

    world.receive(link, data, now_s)     # MAVLink from the router
    world.poll(now_s) -> [Outgoing]      # link "world" for its own frames, "uav<i>" for UAV i's camera

The truth is :class:`disomp_mav.world.truth.TargetTruth`, the kinematic simulator's own:
targets move one scenario step per ``step_s`` of mission time (smoothly in between, along
the step's heading), so the positions at each step boundary are the kinematic ones for the
same seed. The world reads each vehicle's position from its GLOBAL_POSITION_INT (compid 1)
and, for each UAV whose position is fresh, sends from that UAV's camera (sysid i, compid 100)
to its planner (target i, compid 191) a DISOMP_TARGET_REPORT for every live target within R_S
and a DISOMP_THREAT_REPORT for every threat within sensing range, at ``sensor_rate_hz``.

A UAV strikes by claiming a target (DISOMP_TARGET_STATUS CLAIMED from its own planner: the
claim's ``uav_sysid`` must be the sender's sysid, and a UAV of the scenario; the router lets
a sysid in only on that UAV's own links). The world resolves the strike as soon as
that UAV is within R_A of the target while its claim is fresh, once, and tells the striker's
planner (DISOMP_TARGET_STATUS DESTROYED from sysid 251, addressed to it); the planner tells
the others, as in the kinematic simulator. Ground stations see the live targets as
ADSB_VEHICLE and each destruction as a STATUSTEXT, from sysid 251. Once a second from mission
time 0 the world says which mission this is (DISOMP_MISSION: its clock, steps, area, sensor
radius, scenario name and :func:`~disomp_mav.scenario.mission_fingerprint`), so that a log of
the run can be read back on the mission's own steps.

The autopilots' own logs get the mission too: at the start of each step the world sends
NAMED_VALUE_FLOAT ``DISOMPSTEP`` (the step; ``time_boot_ms`` the mission time) and
``DISOMPLAST`` (the mission's last step, when it has one), and it says
each UAV's first sight of each target and each destruction in a STATUSTEXT ("UAV 2 detected
target 5", "UAV 1 destroyed target 3"). ArduPilot logs what it receives of both (NVAL and MSG
``SRC=251/1:...``), so that ``disomp analyze`` of the DataFlash logs alone puts them on the
mission's steps and finds its events.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from disomp_mav import dialect
from disomp_mav.geodesy import LocalFrame
from disomp_mav.mavlink.core import Outgoing
from disomp_mav.mavlink.framing import Framer, pack
from disomp_mav.mavlink.ids import AUTOPILOT_COMPID, CAMERA_COMPID, LAST_STEP_MARK, PLANNER_COMPID, STEP_MARK, WORLD_SYSID
from disomp_mav.physical import MissionClock
from disomp_mav.scenario import Scenario, mission_fingerprint
from disomp_mav.world.truth import TargetTruth, sensed_threats

__all__ = ["World", "WorldEvent", "WORLD_SYSID", "CAMERA_COMPID", "WORLD_LINK", "STEP_MARK", "camera_link"]

WORLD_LINK = "world"
_GLOBAL_POSITION_INT = 33


def camera_link(sysid: int) -> str:
    """The name of the world's link that carries UAV ``sysid``'s camera frames."""
    return f"uav{sysid}"


@dataclass(frozen=True)
class WorldEvent:
    t_s: float
    uav: int
    target: int
    kind: str  # "detected" or "destroyed"


@dataclass
class World:
    """The truth of ``scenario`` (as flown: see :func:`disomp_mav.physical.flown_at`), from
    ``seed``, on ``clock`` (default: step 0 at mission time 0)."""

    scenario: Scenario
    seed: int = 0
    clock: MissionClock | None = None
    steps: int | None = None       # the mission's length, as DISOMP_MISSION tells it (None: not said)
    sensor_rate_hz: float = 2.0
    adsb_rate_hz: float = 1.0
    claim_steps: float = 1.5       # a claim stays valid this many steps (a planner claims every step)
    fresh_s: float = 2.0           # a UAV whose position is older than this is not sensed for
    positions: dict[int, tuple[float, float]] = field(default_factory=dict)  # sysid -> local (x_east, y_north)
    events: list[WorldEvent] = field(default_factory=list)

    def __post_init__(self):
        sc = self.scenario
        if self.clock is None:
            self.clock = MissionClock(sc.uav_model.step_s)
        self.D = dialect.load()
        self.frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
        self.targets = TargetTruth(sc, np.random.default_rng(np.random.SeedSequence(self.seed).spawn(1)[0]))
        self.destroyed_at: dict[int, tuple[float, float]] = {}
        self._seen_at: dict[int, float] = {}
        self._framer = Framer()
        self._mav = {}  # (sysid, compid) -> encoder, so each source keeps its own sequence
        self._claims: dict[int, tuple[int, float]] = {}  # uav -> (target, t_s)
        self._next_sensor = -math.inf
        self._next_adsb = -math.inf
        self._next_mission = -math.inf
        self._said_step = -1
        self._fingerprint = mission_fingerprint(sc)
        self._out: list[Outgoing] = []
        self._detected: set[tuple[int, int]] = set()
        self.bad_frames = 0
        self.uav_ids = frozenset(u.id for u in sc.uav)
        self.refused_frames = 0  # positions and claims from a sysid that is no UAV of the scenario

    # ------------------------------------------------------------------ input

    def _enc(self, sysid: int, compid: int):
        key = (sysid, compid)
        if key not in self._mav:
            self._mav[key] = self.D.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        return self._mav[key]

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        """Frames from the router on any of the world's links."""
        rx = self._enc(WORLD_SYSID, 0)
        for fr in self._framer.feed(data, datagram=datagram):
            if fr.msgid in (_GLOBAL_POSITION_INT, self.D.MAVLINK_MSG_ID_DISOMP_TARGET_STATUS) and fr.sysid not in self.uav_ids:
                self.refused_frames += 1  # only the scenario's UAVs are placed and strike (the router vouches for sysids)
                continue
            if fr.msgid == _GLOBAL_POSITION_INT and fr.compid == AUTOPILOT_COMPID and len(fr.payload) >= 12:
                lat, lon = np.frombuffer(fr.payload.ljust(12, b"\0")[4:12], dtype="<i4")
                if lat == 0 and lon == 0:
                    continue  # no fix yet: not a place
                self.positions[fr.sysid] = self.frame.to_local(lat / 1e7, lon / 1e7)
                self._seen_at[fr.sysid] = now_s
            elif fr.msgid == self.D.MAVLINK_MSG_ID_DISOMP_TARGET_STATUS and fr.compid == PLANNER_COMPID:
                try:
                    msg = rx.decode(bytearray(fr.raw))
                except self.D.MAVError:
                    self.bad_frames += 1
                    continue
                # only a UAV's own planner claims for it
                if msg.state == self.D.DISOMP_TARGET_STATE_CLAIMED and msg.uav_sysid == fr.sysid:
                    self._claims[msg.uav_sysid] = (msg.target_id, now_s)

    # ------------------------------------------------------------------ time

    def _state(self, now_s: float):
        """The targets at ``now_s``: whole steps taken, then the fraction of this one."""
        step = self.clock.step_at(now_s)
        while step >= self.targets.steps + 1:
            self.targets.move()
        return self.targets.state_at(step - self.targets.steps)

    def _boot_ms(self, now_s: float) -> int:
        return int(max(0.0, now_s) * 1000) & 0xFFFFFFFF

    def _fresh(self, uav: int, now_s: float) -> bool:
        return now_s - self._seen_at.get(uav, -math.inf) <= self.fresh_s

    def _resolve_strikes(self, now_s: float, state) -> None:
        ra = self.scenario.uav_model.attack_radius_m
        claim_s = self.claim_steps * self.clock.step_s
        for uav, (tid, t_claim) in sorted(self._claims.items()):
            if now_s - t_claim > claim_s or uav not in self.positions or not self._fresh(uav, now_s):
                continue
            ux, uy = self.positions[uav]
            if self.targets.strike(tid, ux, uy, ra, state):
                i = self.targets.index(tid)
                self.destroyed_at[tid] = (float(state.x[i]), float(state.y[i]))
                del self._claims[uav]
                self.events.append(WorldEvent(now_s, uav, tid, "destroyed"))
                m = self._enc(WORLD_SYSID, AUTOPILOT_COMPID)
                self._out.append(Outgoing(WORLD_LINK, pack(m.disomp_target_status_encode(
                    uav, PLANNER_COMPID, self._boot_ms(now_s), tid, uav, self.D.DISOMP_TARGET_STATE_DESTROYED, 0.0, 0), m)))
                self._say(f"UAV {uav} destroyed target {tid}", self.D.MAV_SEVERITY_NOTICE)

    def _say(self, text: str, severity: int) -> None:
        m = self._enc(WORLD_SYSID, AUTOPILOT_COMPID)
        self._out.append(Outgoing(WORLD_LINK, pack(m.statustext_encode(severity, text.encode()), m)))

    def _may_strike(self, now_s: float) -> bool:
        """Whether a claim could resolve now: one that :meth:`_resolve_strikes` would try, on
        a live target that can be within the attack radius. A target is at most its speed
        times the time since its last whole step from where that step began, so a UAV
        farther than that plus the radius cannot hit it (and the truth need not be worked out)."""
        ra = self.scenario.uav_model.attack_radius_m
        claim_s = self.claim_steps * self.clock.step_s
        t = self.targets
        travel_s = max(0.0, self.clock.step_at(now_s) - t.steps) * self.scenario.uav_model.step_s  # the truth's step
        for uav, (tid, t_claim) in self._claims.items():
            if now_s - t_claim > claim_s or uav not in self.positions or not self._fresh(uav, now_s):
                continue
            i = t.index(tid)
            if i is None or not t.alive[i]:
                continue
            ux, uy = self.positions[uav]
            if math.hypot(ux - float(t.x[i]), uy - float(t.y[i])) <= ra + float(t.speed[i]) * travel_s + 1.0:
                return True
        return False

    def _sense(self, now_s: float, state) -> None:
        sc = self.scenario
        rs = sc.uav_model.detect_radius_m
        ms = self._boot_ms(now_s)
        for uav in sorted(self.positions):
            if not self._fresh(uav, now_s):
                continue
            ux, uy = self.positions[uav]
            cam = self._enc(uav, CAMERA_COMPID)
            link = camera_link(uav)
            for i in self.targets.seen_from(ux, uy, rs, state):
                lat, lon = self.frame.to_global(float(state.x[i]), float(state.y[i]))
                course = (90.0 - float(state.heading[i])) % 360.0  # scenario heading (ccw from east) -> compass
                self._out.append(Outgoing(link, pack(cam.disomp_target_report_encode(
                    uav, PLANNER_COMPID, ms, self.targets.ids[i], int(round(lat * 1e7)), int(round(lon * 1e7)),
                    course, float(state.speed[i]), float(self.targets.value[i])), cam)))
                if (uav, self.targets.ids[i]) not in self._detected:
                    self._detected.add((uav, self.targets.ids[i]))
                    self.events.append(WorldEvent(now_s, uav, self.targets.ids[i], "detected"))
                    self._say(f"UAV {uav} detected target {self.targets.ids[i]}", self.D.MAV_SEVERITY_INFO)
            for th in sensed_threats(sc, ux, uy):
                lat, lon = self.frame.to_global(th.x_m, th.y_m)
                self._out.append(Outgoing(link, pack(cam.disomp_threat_report_encode(
                    uav, PLANNER_COMPID, ms, th.id, int(round(lat * 1e7)), int(round(lon * 1e7)), th.radius_m), cam)))

    def _adsb(self, state) -> None:
        t = self.targets
        m = self._enc(WORLD_SYSID, AUTOPILOT_COMPID)
        flags = (self.D.ADSB_FLAGS_VALID_COORDS | self.D.ADSB_FLAGS_VALID_ALTITUDE | self.D.ADSB_FLAGS_VALID_HEADING
                 | self.D.ADSB_FLAGS_VALID_VELOCITY | self.D.ADSB_FLAGS_VALID_CALLSIGN)
        alt_mm = int(self.scenario.area.origin_alt_m * 1000)
        for i in np.flatnonzero(t.alive):
            lat, lon = self.frame.to_global(float(state.x[i]), float(state.y[i]))
            course = (90.0 - float(state.heading[i])) % 360.0
            self._out.append(Outgoing(WORLD_LINK, pack(m.adsb_vehicle_encode(
                0xD15000 + t.ids[i], int(round(lat * 1e7)), int(round(lon * 1e7)), self.D.ADSB_ALTITUDE_TYPE_GEOMETRIC, alt_mm,
                int(course * 100) % 36000, int(float(state.speed[i]) * 100), 0, f"TGT{t.ids[i]:02d}".encode(),
                self.D.ADSB_EMITTER_TYPE_SERVICE_SURFACE, 1, flags, 0), m)))

    def _mission(self, now_s: float) -> None:
        a = self.scenario.area
        m = self._enc(WORLD_SYSID, AUTOPILOT_COMPID)
        self._out.append(Outgoing(WORLD_LINK, pack(m.disomp_mission_encode(
            self._boot_ms(now_s), float(self.clock.t0_s), float(self.clock.step_s), self.steps or 0,
            int(round(a.origin_lat_deg * 1e7)), int(round(a.origin_lon_deg * 1e7)), float(a.width_m), float(a.height_m),
            float(a.cell_m), float(self.scenario.uav_model.detect_radius_m), self._fingerprint,
            self.scenario.name.encode("utf-8", errors="replace")[:24]), m)))

    def poll(self, now_s: float) -> list[Outgoing]:
        if now_s >= self._next_mission and now_s >= 0.0:  # before mission time 0 there is no clock reading to give
            self._next_mission = now_s + 1.0
            self._mission(now_s)
        step = math.floor(self.clock.step_at(now_s) + 1e-9)
        if step > self._said_step and step >= 0 and now_s >= 0.0 and (self.steps is None or step <= self.steps):
            self._said_step = step
            m = self._enc(WORLD_SYSID, AUTOPILOT_COMPID)
            self._out.append(Outgoing(WORLD_LINK, pack(m.named_value_float_encode(
                self._boot_ms(now_s), STEP_MARK.encode(), float(step)), m)))
            if self.steps is not None:
                self._out.append(Outgoing(WORLD_LINK, pack(m.named_value_float_encode(
                    self._boot_ms(now_s), LAST_STEP_MARK.encode(), float(self.steps)), m)))
        sense, adsb = now_s >= self._next_sensor, now_s >= self._next_adsb
        strikes = bool(self._claims) and self._may_strike(now_s)
        if strikes or sense or adsb:  # the truth is only worked out when something needs it
            state = self._state(now_s)
            if strikes:
                self._resolve_strikes(now_s, state)
            if sense:
                self._next_sensor = now_s + 1.0 / self.sensor_rate_hz
                self._sense(now_s, state)
            if adsb:
                self._next_adsb = now_s + 1.0 / self.adsb_rate_hz
                self._adsb(state)
        out, self._out = self._out, []
        return out
