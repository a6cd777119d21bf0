"""A planner agent behind a MAVLink link to its own vehicle: a core without sockets or clock.

    link = AgentLink(agent, scenario, clock, rng=rng, end_step=500)
    link.receive("mavlink", data, now_s)      # whatever the router (or the autopilot) sent
    link.poll(now_s) -> [Outgoing]            # heartbeats, commands, the dialect's messages

The agent is the same :class:`disomp_mav.planners.Agent` the kinematic simulator runs; this
core turns MAVLink into its :class:`~disomp_mav.planners.Observation` and its
:class:`~disomp_mav.planners.Decision` into a guided waypoint, as a companion computer does
(sysid = the UAV's, compid 191).

What it hears:
- its own vehicle (compid 1): HEARTBEAT (mode, armed), GLOBAL_POSITION_INT (its pose),
  SYSTEM_TIME, COMMAND_ACK and MISSION_ACK for its commands;
- its own camera (compid 100): DISOMP_TARGET_REPORT and DISOMP_THREAT_REPORT;
- the world (sysid 251): DISOMP_TARGET_STATUS DESTROYED for a strike of its own;
- its neighbours: their vehicles' GLOBAL_POSITION_INT and SYSTEM_TIME, and their planners'
  DISOMP_STEP_INTENT and DISOMP_TARGET_STATUS (claims, destructions).

Timing. Step k starts at mission time ``clock.time_of(k)``; one step lasts ``step_s`` =
d / V. The decision for step k is taken ``lead_steps`` of a step before that, plus this UAV's
decision slot (UAVs decide in id order, ``slot_s`` apart, so a later UAV hears an earlier
one's committed step, as in the kinematic simulator), from the pose its vehicle will have at
the start of step k: the latest telemetry, flown on toward the current guided point at the
turn limit (phi_max per step). A neighbour's report is dated by its vehicle's clock
(SYSTEM_TIME maps time_boot_ms to UTC), so its age counts the link's latency and Eq. 14
moves it on by exactly that; without a SYSTEM_TIME yet, by the time it arrived.

The guided waypoint is the decision's next position, pushed ``carry_m`` further along the
step's heading (clipped at the area's edge and at known keep-outs), so that the aircraft
flies on through the step's end instead of starting to circle it as ArduPlane does when it
gets near a GUIDED point; the next decision replaces it before it gets there. It goes as
COMMAND_INT DO_REPOSITION (ArduPlane takes it only so), with the change-mode flag only while
taking control; a vehicle that answers UNSUPPORTED gets MISSION_ITEM_INT with current = 2.
PX4 (its HEARTBEAT says MAV_AUTOPILOT_PX4) has no GUIDED: its guided point is Hold's
(AUTO.LOITER) centre, moved by DO_REPOSITION, which PX4 1.15 takes only with the change-mode
flag (without it the command is refused as UNSUPPORTED, yet its navigator moves the point
anyway) and whose altitude it reads as above mean sea level whatever the frame says; so to
PX4 every step goes with the flag, in MAV_FRAME_GLOBAL, at the home's altitude (its
GLOBAL_POSITION_INT's ``alt - relative_alt``) plus the mission's. It too circles a Hold point
it reaches, which the carried point keeps it from.

Control, as a table (:data:`TRANSITIONS`): the agent waits for its vehicle to be heard,
armed and placed; asks for the telemetry rates it needs, GUIDED and the mission airspeed;
flies; and, when someone else changes the mode (a pilot, a failsafe), stops commanding
until the vehicle is in GUIDED again. It never arms and never takes off.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import Enum

import numpy as np

from . import dialect
from .planners import Agent, Decision, Observation, TargetSighting, ThreatSighting
from .paper.comm import StateReport, StepIntent, TargetClaim, TargetDestroyed
from .geodesy import LocalFrame
from .geometry import wrap_deg
from .mavlink.core import Outgoing
from .mavlink.framing import Framer, pack
from .mavlink.ids import AUTOPILOT_COMPID, CAMERA_COMPID, PLANNER_COMPID, WORLD_SYSID
from .physical import MissionClock
from .scenario import MAX_AREA_M, Scenario

__all__ = ["AgentLink", "AgentConfig", "ControlState", "ControlEvent", "TRANSITIONS", "LINK", "predict_pose"]

LINK = "mavlink"

_GPI = struct.Struct("<IiiiihhhH")
_SYSTEM_TIME = struct.Struct("<QI")
_HEARTBEAT = struct.Struct("<IBBBBB")
_ID_HEARTBEAT, _ID_SYSTEM_TIME, _ID_GPI, _ID_COMMAND_ACK, _ID_MISSION_ACK = 0, 2, 33, 77, 47

# Guided modes by autopilot: ArduPilot's custom mode 15; PX4's AUTO (4) / LOITER (3), which
# its DO_REPOSITION selects.
_ARDUPILOT, _PX4 = 3, 12
_GUIDED_MODE = {_ARDUPILOT: 15, _PX4: (4 << 16) | (3 << 24)}
_GUIDED_NAME = {_ARDUPILOT: "GUIDED", _PX4: "Hold"}


def mode_name(autopilot: int | None, custom_mode: int) -> str:
    """A HEARTBEAT's custom mode as its autopilot names it (pymavlink's tables: ArduPlane's,
    PX4's main / sub mode); the number where neither knows it."""
    from pymavlink import mavutil

    if autopilot == _PX4:
        name = mavutil.interpret_px4_mode(_MODE_FLAG_CUSTOM, custom_mode)
        return name if name.upper() != "UNKNOWN" else f"{custom_mode >> 16 & 0xFF}/{custom_mode >> 24 & 0xFF}"
    return mavutil.mode_mapping_bynumber(1).get(custom_mode, str(custom_mode))


_MAX_SPEED_MPS = 1000.0  # a target faster than the scenario allows is no sighting
_MAX_VALUE = 1e6
_finite = math.isfinite


def _real_place(lat_e7: int, lon_e7: int) -> bool:
    """A WGS84 position in degE7 (a hostile frame may hold any int32)."""
    return abs(lat_e7) <= 900_000_000 and abs(lon_e7) <= 1_800_000_000

_MODE_FLAG_CUSTOM, _MODE_FLAG_ARMED = 1, 128


class ControlState(str, Enum):
    WAITING = "waiting"   # for its vehicle: heard, armed, with a position
    TAKING = "taking"     # GUIDED asked for, the course held
    FLYING = "flying"     # deciding every step
    PAUSED = "paused"     # the mode was changed by someone else: not commanding
    DONE = "done"


class ControlEvent(str, Enum):
    READY = "ready"       # the vehicle is heard, armed and placed
    GUIDED = "guided"     # the vehicle reports its guided mode
    LEFT = "left"         # the vehicle reports another mode
    FINISHED = "finished"  # the last step is over


S, E = ControlState, ControlEvent
TRANSITIONS: dict[tuple[ControlState, ControlEvent], ControlState] = {
    (S.WAITING, E.READY): S.TAKING,
    (S.TAKING, E.GUIDED): S.FLYING,
    (S.FLYING, E.LEFT): S.PAUSED,
    (S.PAUSED, E.GUIDED): S.FLYING,
    **{(s, E.FINISHED): S.DONE for s in (S.WAITING, S.TAKING, S.FLYING, S.PAUSED)},
}
del S, E


@dataclass(frozen=True)
class AgentConfig:
    """How the agent drives its vehicle. Times are mission seconds."""

    lead_steps: float = 0.5            # decide this much of a step before the step starts
    slot_s: float = 0.25               # between two UAVs' decisions in a step
    slot: int = 0                      # this UAV's decision slot (its rank among the scenario's ids)
    carry_m: float | None = None       # guided point beyond the step's end; default 2 d
    position_rate_hz: float = 4.0      # GLOBAL_POSITION_INT asked of the vehicle
    command_timeout_s: float = 1.0     # resend a command not acknowledged by then
    command_retries: int = 3
    guided: str = "reposition"         # or "mission_item": MISSION_ITEM_INT with current = 2
    airspeed_mps: float | None = None  # DO_CHANGE_SPEED once in GUIDED (default: the scenario's V)
    at_end: str = "loiter"             # after the last step: "loiter" at its end, "rtl", or "none"


@dataclass
class _Sample:
    """A position report: mission time, local metres, course (deg ccw from east), speed."""

    t_s: float
    x_m: float
    y_m: float
    heading_deg: float
    speed_mps: float


@dataclass
class _Pending:
    frame: bytes
    sent_s: float
    tries: int = 1


@dataclass
class LinkStats:
    received: int = 0
    bad: int = 0
    commands_sent: int = 0
    commands_failed: int = 0
    retries: int = 0
    refused: int = 0  # frames from no UAV of the scenario, or holding no real place or number


def predict_pose(x_m: float, y_m: float, heading_deg: float, speed_mps: float, dt_s: float,
                 goal: tuple[float, float] | None, max_rate_deg_s: float, substep_s: float = 0.25):
    """Where an aircraft at (x, y) on ``heading_deg`` (ccw from east) at ``speed_mps`` is
    ``dt_s`` later when it turns toward ``goal`` at no more than ``max_rate_deg_s`` (flies
    straight on without a goal): (x, y, heading)."""
    if dt_s <= 0.0:
        return x_m, y_m, heading_deg
    n = max(1, int(math.ceil(dt_s / substep_s)))
    h = dt_s / n
    hd = heading_deg
    for _ in range(n):
        if goal is not None and math.hypot(goal[0] - x_m, goal[1] - y_m) > speed_mps * h:
            want = math.degrees(math.atan2(goal[1] - y_m, goal[0] - x_m))
            hd += max(-max_rate_deg_s * h, min(max_rate_deg_s * h, wrap_deg(want - hd)))
        r = math.radians(hd)
        x_m += speed_mps * h * math.cos(r)
        y_m += speed_mps * h * math.sin(r)
    return x_m, y_m, wrap_deg(hd)


class AgentLink:
    """One planner agent over MAVLink (see the module docstring)."""

    def __init__(self, agent: Agent, scenario: Scenario, clock: MissionClock, *, rng: np.random.Generator,
                 first_step: int = 0, end_step: int | None = None, config: AgentConfig = AgentConfig(),
                 timer=None):
        self.agent = agent
        self.sysid = agent.id
        self.sc = scenario
        self.clock = clock
        self.cfg = config
        self.rng = rng
        self.first_step = first_step
        self.end_step = scenario.steps if end_step is None else end_step
        self.timer = timer
        self.D = dialect.load()
        self.mav = self.D.MAVLink(None, srcSystem=self.sysid, srcComponent=PLANNER_COMPID)
        self._rx = self.D.MAVLink(None)
        self._framer = Framer()
        self.frame = LocalFrame(scenario.area.origin_lat_deg, scenario.area.origin_lon_deg)
        self.peers = frozenset(u.id for u in scenario.uav) - {self.sysid}  # who may be a neighbour
        m = scenario.uav_model
        self.step_s = clock.step_s
        self.lead_s = config.lead_steps * self.step_s
        self.carry_m = 2.0 * m.step_m if config.carry_m is None else config.carry_m
        self.max_rate_deg_s = m.max_turn_deg / self.step_s
        self.state = ControlState.WAITING
        self.stats = LinkStats()
        self.log: list[tuple[float, str]] = []          # what happened, for the process log
        self.decisions: list[dict] = []                 # one row per decision
        self.last_observation: Observation | None = None
        self.last_neighbours = []                       # the neighbours as the last decision used them
        self.guided_mode = config.guided
        self._out: list[bytes] = []
        self._next_heartbeat = -math.inf
        self._next_take = -math.inf
        # poll does nothing before _wake_s unless its vehicle was heard since (_heard): what
        # it does is either due at a time or follows from what the vehicle said
        self._heard = True
        self._wake_s = -math.inf
        self._pending: dict[tuple[int, float], _Pending] = {}  # (command id or -1 for a guided item, param1)
        # what the vehicle says
        self._autopilot: int | None = None
        self._mode: int | None = None
        self._armed = False
        self._own: _Sample | None = None
        self._boot_utc: dict[int, float] = {}           # sysid -> UTC seconds of its time_boot_ms 0
        self._utc_minus_mission: float | None = None     # UTC seconds at mission time 0
        # what arrived since the last decision
        self._neighbours: dict[int, tuple] = {}          # sysid -> (mission time, lat, lon, vx, vy) of its latest
        self._targets: dict[int, tuple[float, TargetSighting]] = {}
        self._threats: dict[int, ThreatSighting] = {}
        self._intents: list[StepIntent] = []
        self._claims: list = []
        self._destroyed_mine: list[int] = []
        self._next_step = first_step
        self._goal: tuple[float, float] | None = None    # local metres of the guided point
        self._last_wp: tuple[float, float] | None = None
        self._alt_m = m.cruise_alt_m
        self._home_amsl_m: float | None = None           # its home's altitude above mean sea level
        self._finished_sent = False

    # ------------------------------------------------------------------ helpers

    def _note(self, now_s: float, text: str) -> None:
        self.log.append((now_s, f"UAV {self.sysid}: {text}"))

    def _event(self, event: ControlEvent, now_s: float) -> None:
        new = TRANSITIONS.get((self.state, event))
        if new is not None and new is not self.state:
            self._note(now_s, f"{self.state.value} -> {new.value}")
            self.state = new

    def _send(self, msg) -> bytes:
        raw = pack(msg, self.mav)
        self._out.append(raw)
        return raw

    def _command(self, now_s: float, command: int, *params: float) -> None:
        """COMMAND_LONG to the vehicle, resent until acknowledged. Two pending commands of one
        id (two message intervals) are told apart by their first parameter; an ACK, which
        names only the command, settles the older one."""
        p = list(params) + [0.0] * (7 - len(params))
        raw = self._send(self.mav.command_long_encode(self.sysid, AUTOPILOT_COMPID, command, 0, *p))
        self._pending[(command, p[0])] = _Pending(raw, now_s)
        self.stats.commands_sent += 1

    def _settle(self, command: int) -> bool:
        """Forget the oldest pending command ``command``; False when none was pending."""
        keys = [k for k in self._pending if k[0] == command]
        if not keys:
            return False
        del self._pending[min(keys, key=lambda k: self._pending[k].sent_s)]
        return True

    @property
    def _guided(self) -> bool:
        want = _GUIDED_MODE.get(self._autopilot, _GUIDED_MODE[_ARDUPILOT])
        return self._mode == want

    def _mission_time(self, sysid: int, time_boot_ms: int, arrived_s: float) -> float:
        """When a sample of ``sysid`` was taken, in mission time: by its clock when known."""
        boot = self._boot_utc.get(sysid)
        if boot is None or self._utc_minus_mission is None:
            return arrived_s
        return min(arrived_s, boot + time_boot_ms / 1000.0 - self._utc_minus_mission)

    # ------------------------------------------------------------------ input

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        bad0 = self._framer.dropped
        frames = self._framer.feed(data, datagram=datagram)
        self.stats.bad += self._framer.dropped - bad0
        me = self.sysid
        D = self.D
        for fr in frames:
            self.stats.received += 1
            mid, src, comp = fr.msgid, fr.sysid, fr.compid
            if comp == AUTOPILOT_COMPID and src != WORLD_SYSID:
                if src == me:
                    self._heard = True
                if mid == _ID_GPI:
                    self._on_position(fr, now_s)
                elif mid == _ID_SYSTEM_TIME:
                    utc_us, boot_ms = _SYSTEM_TIME.unpack(fr.payload.ljust(_SYSTEM_TIME.size, b"\0"))
                    if utc_us > 0:
                        self._boot_utc[src] = utc_us / 1e6 - boot_ms / 1000.0
                        if src == me:
                            self._utc_minus_mission = utc_us / 1e6 - now_s
                elif src == me and mid == _ID_HEARTBEAT:
                    custom, _, autopilot, base, _, _ = _HEARTBEAT.unpack(fr.payload.ljust(_HEARTBEAT.size, b"\0"))
                    self._autopilot, self._mode, self._armed = autopilot, custom, bool(base & _MODE_FLAG_ARMED)
                elif src == me and mid in (_ID_COMMAND_ACK, _ID_MISSION_ACK):
                    self._on_ack(fr, now_s)
                continue
            if mid < 53100 or mid > 53199:
                continue
            try:
                msg = self._rx.decode(bytearray(fr.raw))
            except D.MAVError:
                self.stats.bad += 1
                continue
            kind = msg.get_type()
            if kind == "DISOMP_TARGET_REPORT" and src == me and comp == CAMERA_COMPID and msg.target_system == me:
                if not (_real_place(msg.lat, msg.lon) and _finite(msg.course_deg) and 0.0 <= msg.speed_mps <= _MAX_SPEED_MPS
                        and 0.0 <= msg.value <= _MAX_VALUE):
                    self.stats.refused += 1
                    continue
                lx, ly = self.frame.to_local(msg.lat / 1e7, msg.lon / 1e7)
                self._targets[msg.target_id] = (now_s, TargetSighting(msg.target_id, lx, ly, 90.0 - msg.course_deg,
                                                                       msg.speed_mps, msg.value))
            elif kind == "DISOMP_THREAT_REPORT" and src == me and comp == CAMERA_COMPID and msg.target_system == me:
                if not (_real_place(msg.lat, msg.lon) and 0.0 < msg.radius_m <= MAX_AREA_M):
                    self.stats.refused += 1
                    continue
                lx, ly = self.frame.to_local(msg.lat / 1e7, msg.lon / 1e7)
                self._threats[msg.threat_id] = ThreatSighting(msg.threat_id, lx, ly, msg.radius_m)
            elif kind == "DISOMP_TARGET_STATUS":
                if src == WORLD_SYSID:
                    if msg.state == D.DISOMP_TARGET_STATE_DESTROYED and msg.uav_sysid == me and msg.target_system == me:
                        self._destroyed_mine.append(msg.target_id)
                elif comp == PLANNER_COMPID and src in self.peers and msg.uav_sysid == src:
                    if msg.state == D.DISOMP_TARGET_STATE_CLAIMED:
                        if not 0.0 <= msg.cost_m < math.inf:
                            self.stats.refused += 1
                            continue
                        self._claims.append(TargetClaim(src, msg.step, msg.target_id, msg.cost_m))
                    elif msg.state == D.DISOMP_TARGET_STATE_DESTROYED:
                        self._claims.append(TargetDestroyed(src, msg.step, msg.target_id))
                elif src not in self.peers and src != me:
                    self.stats.refused += 1
            elif kind == "DISOMP_STEP_INTENT" and comp == PLANNER_COMPID and src != me:
                if src not in self.peers or not (_real_place(msg.lat, msg.lon) and _finite(msg.course_deg)):
                    self.stats.refused += 1
                    continue
                lx, ly = self.frame.to_local(msg.lat / 1e7, msg.lon / 1e7)
                self._intents.append(StepIntent(src, msg.step, lx, ly, 90.0 - msg.course_deg))

    def _on_position(self, fr, now_s: float) -> None:
        boot_ms, lat, lon, alt_mm, rel_mm, vx, vy, _, _ = _GPI.unpack(fr.payload.ljust(_GPI.size, b"\0"))
        if lat == 0 and lon == 0:
            return  # no fix yet: not a place
        if not _real_place(lat, lon):
            self.stats.refused += 1
            return
        if fr.sysid == self.sysid:
            if abs(alt_mm - rel_mm) < 20_000_000:  # within 20 km of sea level: a home's altitude
                self._home_amsl_m = (alt_mm - rel_mm) / 1000.0
            x, y = self.frame.to_local(lat / 1e7, lon / 1e7)
            vn, ve = vx / 100.0, vy / 100.0
            speed = math.hypot(vn, ve)
            heading = math.degrees(math.atan2(vn, ve)) if speed > 0.5 else (self._own.heading_deg if self._own else 0.0)
            self._own = _Sample(now_s, x, y, heading, speed)
            return
        if fr.sysid not in self.peers:
            self.stats.refused += 1  # no UAV of the scenario: not a neighbour
            return
        # only a neighbour's latest report goes into the decision: it is placed when taken
        self._neighbours[fr.sysid] = (self._mission_time(fr.sysid, boot_ms, now_s), lat, lon, vx, vy)

    def _neighbour(self, report: tuple) -> _Sample:
        t_s, lat, lon, vx, vy = report
        x, y = self.frame.to_local(lat / 1e7, lon / 1e7)
        vn, ve = vx / 100.0, vy / 100.0
        return _Sample(t_s, x, y, math.degrees(math.atan2(vn, ve)), math.hypot(vn, ve))

    def _on_ack(self, fr, now_s: float) -> None:
        try:
            msg = self._rx.decode(bytearray(fr.raw))
        except self.D.MAVError:
            self.stats.bad += 1
            return
        if getattr(msg, "target_system", self.sysid) not in (0, self.sysid):
            return
        if msg.get_type() == "MISSION_ACK":
            if self._settle(-1) and msg.type != self.D.MAV_MISSION_ACCEPTED:
                self.stats.commands_failed += 1
                self._note(now_s, f"guided waypoint refused (MISSION_ACK {msg.type})")
            return
        if not self._settle(msg.command):
            return
        if msg.result == self.D.MAV_RESULT_ACCEPTED:
            if self.state is ControlState.TAKING and msg.command in (self.D.MAV_CMD_DO_SET_MODE, self.D.MAV_CMD_DO_REPOSITION):
                # the vehicle took GUIDED (ArduPlane acknowledges the change-mode flag so); its
                # next heartbeat says so too, but the first step may not wait for it
                self._mode = _GUIDED_MODE.get(self._autopilot, _GUIDED_MODE[_ARDUPILOT])
            return
        self.stats.commands_failed += 1
        if msg.command == self.D.MAV_CMD_DO_REPOSITION and msg.result == self.D.MAV_RESULT_UNSUPPORTED:
            self.guided_mode = "mission_item"
            self._note(now_s, "DO_REPOSITION unsupported: guided waypoints go as MISSION_ITEM_INT current=2")
            if self._goal is not None:
                self._go(self._goal, now_s)
        elif msg.command == self.D.MAV_CMD_DO_REPOSITION:
            self._note(now_s, f"DO_REPOSITION refused (result {msg.result}); mode {self._mode}")
        else:
            self._note(now_s, f"command {msg.command} refused (result {msg.result})")

    # ------------------------------------------------------------------ commands

    def _go(self, goal_xy: tuple[float, float], now_s: float, change_mode: bool = False) -> None:
        """Send the guided point ``goal_xy`` (local metres) at the mission altitude."""
        lat, lon = self.frame.to_global(*goal_xy)
        x, y = int(round(lat * 1e7)), int(round(lon * 1e7))
        D = self.D
        if self._autopilot == _PX4 and self.guided_mode != "mission_item":
            if self._home_amsl_m is None:  # its altitude is above sea level: without the home's, no point
                self._note(now_s, "no home altitude from GLOBAL_POSITION_INT yet: guided point not sent")
                return
            raw = self._send(self.mav.command_int_encode(self.sysid, AUTOPILOT_COMPID, D.MAV_FRAME_GLOBAL,
                                                         D.MAV_CMD_DO_REPOSITION, 0, 0, -1.0,
                                                         float(D.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, math.nan,
                                                         x, y, (self._home_amsl_m or 0.0) + self._alt_m))
            self._pending[(D.MAV_CMD_DO_REPOSITION, -1.0)] = _Pending(raw, now_s)
        elif self.guided_mode == "mission_item":
            raw = self._send(self.mav.mission_item_int_encode(self.sysid, AUTOPILOT_COMPID, 0, D.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                              D.MAV_CMD_NAV_WAYPOINT, 2, 0, 0, 0, 0, 0, x, y, self._alt_m))
            self._pending[(-1, 0.0)] = _Pending(raw, now_s)
        else:
            flags = D.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE if change_mode else 0
            raw = self._send(self.mav.command_int_encode(self.sysid, AUTOPILOT_COMPID, D.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                         D.MAV_CMD_DO_REPOSITION, 0, 0, -1.0, float(flags), 0.0, 0.0,
                                                         x, y, self._alt_m))
            self._pending[(D.MAV_CMD_DO_REPOSITION, -1.0)] = _Pending(raw, now_s)
        self.stats.commands_sent += 1
        self._goal = goal_xy

    def _take_control(self, now_s: float) -> None:
        """Rates, GUIDED, and a point straight ahead until the first decision."""
        D = self.D
        interval_us = 1e6 / self.cfg.position_rate_hz
        self._command(now_s, D.MAV_CMD_SET_MESSAGE_INTERVAL, D.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, interval_us)
        self._command(now_s, D.MAV_CMD_SET_MESSAGE_INTERVAL, D.MAVLINK_MSG_ID_SYSTEM_TIME, 1e6)
        if self._autopilot == _PX4:  # PX4's custom mode is two numbers: AUTO (4), its sub-mode LOITER (3)
            self._command(now_s, D.MAV_CMD_DO_SET_MODE, _MODE_FLAG_CUSTOM, 4.0, 3.0)
        else:
            self._command(now_s, D.MAV_CMD_DO_SET_MODE, _MODE_FLAG_CUSTOM, float(_GUIDED_MODE[_ARDUPILOT]))
        own = self._own
        h = math.radians(own.heading_deg)
        ahead = self._clip(own.x_m, own.y_m, h, self.carry_m + self.sc.uav_model.step_m)
        self._go((own.x_m + ahead * math.cos(h), own.y_m + ahead * math.sin(h)), now_s, change_mode=True)

    def _retry(self, now_s: float) -> None:
        if not self._pending:
            return
        for key, p in list(self._pending.items()):
            if now_s - p.sent_s < self.cfg.command_timeout_s:
                continue
            if p.tries > self.cfg.command_retries:
                del self._pending[key]
                self.stats.commands_failed += 1
                self._note(now_s, f"no answer to command {key[0]} after {p.tries} tries")
                continue
            self._out.append(p.frame)
            p.sent_s, p.tries = now_s, p.tries + 1
            self.stats.retries += 1

    # ------------------------------------------------------------------ the decision

    def _clip(self, x: float, y: float, h_rad: float, want_m: float) -> float:
        """How far (up to ``want_m``) from (x, y) along ``h_rad`` stays out of every keep-out
        the agent knows. The area's edge does not clip it: the next decision turns the
        aircraft long before it gets there, and a guided point cut short would make it
        start circling near the edge instead."""
        c, s = math.cos(h_rad), math.sin(h_rad)
        t = want_m
        for k in self.agent.know.keepouts.values():
            # first entry of the ray into the circle
            fx, fy = x - k.x_m, y - k.y_m
            b = fx * c + fy * s
            disc = b * b - (fx * fx + fy * fy - k.radius_m * k.radius_m)
            if disc >= 0.0:
                t_in = -b - math.sqrt(disc)
                if t_in >= 0.0:
                    t = min(t, t_in)
        return max(0.0, t)

    def _observation(self, step: int) -> Observation:
        t_k = self.clock.time_of(step)
        own = self._own
        x, y, h = predict_pose(own.x_m, own.y_m, own.heading_deg, own.speed_mps or self.sc.uav_model.speed_mps,
                               t_k - own.t_s, self._goal, self.max_rate_deg_s)
        sights = []
        for tid in sorted(self._targets):
            t_seen, s = self._targets[tid]
            ahead = s.speed_mps * (t_k - t_seen)
            hr = math.radians(s.heading_deg)
            sights.append(TargetSighting(s.id, s.x_m + ahead * math.cos(hr), s.y_m + ahead * math.sin(hr),
                                         s.heading_deg, s.speed_mps, s.value))
        reports = [StateReport(j, self.clock.step_at(n.t_s), n.x_m, n.y_m, n.heading_deg)
                   for j, n in ((j, self._neighbour(r)) for j, r in sorted(self._neighbours.items()))]
        messages = tuple(reports + self._intents + self._claims)
        return Observation(step, x, y, h, tuple(sights), tuple(self._threats[i] for i in sorted(self._threats)),
                           messages, tuple(self._destroyed_mine))

    def _decide(self, step: int, now_s: float) -> None:
        obs = self._observation(step)
        self._neighbours.clear()
        self._targets.clear()
        self._threats.clear()
        self._intents, self._claims, self._destroyed_mine = [], [], []
        t0 = self.timer() if self.timer else None
        dec: Decision = self.agent.decide(obs, self.rng)
        ms = (self.timer() - t0) * 1000.0 if self.timer else None
        self.last_observation = obs
        self.last_neighbours = self.agent.neighbours.predicted(step)
        h = math.radians(dec.heading_deg)
        carry = self._clip(dec.x_m, dec.y_m, h, self.carry_m)
        goal = (dec.x_m + carry * math.cos(h), dec.y_m + carry * math.sin(h))
        self._go(goal, now_s)
        self._last_wp = (dec.x_m, dec.y_m)
        ms_boot = int(max(0.0, now_s) * 1000) & 0xFFFFFFFF
        lat, lon = self.frame.to_global(dec.x_m, dec.y_m)
        course = (90.0 - dec.heading_deg) % 360.0
        self._send(self.mav.disomp_step_intent_encode(ms_boot, int(round(lat * 1e7)), int(round(lon * 1e7)), course, step))
        D = self.D
        for msg in dec.messages:
            if isinstance(msg, TargetClaim):
                self._send(self.mav.disomp_target_status_encode(0, 0, ms_boot, msg.target, self.sysid,
                                                                D.DISOMP_TARGET_STATE_CLAIMED, msg.cost_m, step))
            elif isinstance(msg, TargetDestroyed):
                self._send(self.mav.disomp_target_status_encode(0, 0, ms_boot, msg.target, self.sysid,
                                                                D.DISOMP_TARGET_STATE_DESTROYED, 0.0, step))
        own = self._own
        self.decisions.append({
            "step": step, "t_s": round(now_s, 3), "pose_t_s": round(own.t_s, 3),
            "x_m": round(obs.x_m, 2), "y_m": round(obs.y_m, 2), "heading_deg": round(obs.heading_deg, 3),
            "to_x_m": round(dec.x_m, 2), "to_y_m": round(dec.y_m, 2), "to_heading_deg": round(dec.heading_deg, 3),
            "phase": dec.phase.value, "target": dec.attack_target, "decision_ms": None if ms is None else round(ms, 4),
            "neighbours": len(self.last_neighbours),
        })

    def _decision_time(self, step: int) -> float:
        return self.clock.time_of(step) - self.lead_s + self.cfg.slot * self.cfg.slot_s

    # ------------------------------------------------------------------ output

    def poll(self, now_s: float) -> list[Outgoing]:
        if now_s < self._wake_s and not self._heard and not self._out:
            return []
        self._heard = False
        out = self._poll(now_s)
        self._wake_s = self._next_wake()
        return out

    def _next_wake(self) -> float:
        """When :meth:`_poll` next has something to do that no frame from the vehicle brings:
        a heartbeat, the mission's end, a retry of control, a decision, a command's retry."""
        t = self._next_heartbeat
        if self.state is not ControlState.DONE:
            t = min(t, self.clock.time_of(self.end_step))
        if self.state is ControlState.TAKING:
            t = min(t, self._next_take)
        if self._next_step < self.end_step:
            t = min(t, self._decision_time(self._next_step))
        timeout = self.cfg.command_timeout_s - 1e-9  # _retry compares now - sent: no later than it would
        for p in self._pending.values():
            t = min(t, p.sent_s + timeout)
        return t

    def _poll(self, now_s: float) -> list[Outgoing]:
        D = self.D
        if now_s >= self._next_heartbeat:
            self._next_heartbeat = now_s + 1.0
            self._send(self.mav.heartbeat_encode(D.MAV_TYPE_ONBOARD_CONTROLLER, D.MAV_AUTOPILOT_INVALID, 0, 0,
                                                 D.MAV_STATE_ACTIVE))
        if now_s >= self.clock.time_of(self.end_step) and self.state is not ControlState.DONE:
            self._finish(now_s)
        st = self.state
        if st is ControlState.WAITING:
            if self._autopilot is not None and self._armed and self._own is not None:
                self._event(ControlEvent.READY, now_s)
                self._take_control(now_s)
                self._next_take = now_s + 2.0
        elif st is ControlState.TAKING:
            if self._guided:
                self._event(ControlEvent.GUIDED, now_s)
                speed = self.cfg.airspeed_mps or self.sc.uav_model.speed_mps
                self._command(now_s, D.MAV_CMD_DO_CHANGE_SPEED, 0.0, speed, -1.0)
            elif now_s >= self._next_take:
                self._take_control(now_s)
                self._next_take = now_s + 2.0
        elif st is ControlState.FLYING:
            if self._mode is not None and not self._guided:
                self._event(ControlEvent.LEFT, now_s)
                self._pending.clear()
                guided = _GUIDED_NAME.get(self._autopilot, "GUIDED")
                self._note(now_s, f"the vehicle left {guided} (for {mode_name(self._autopilot, self._mode)}): "
                                  f"not commanding until it is back in {guided}")
        elif st is ControlState.PAUSED and self._guided:
            self._event(ControlEvent.GUIDED, now_s)
        self._step_decisions(now_s)
        self._retry(now_s)
        if not self._out:
            return []
        out, self._out = self._out, []
        return [Outgoing(LINK, f) for f in out]

    def _step_decisions(self, now_s: float) -> None:
        while self._next_step < self.end_step and now_s >= self._decision_time(self._next_step):
            k = self._next_step
            # a decision more than a step late is skipped: the world has moved on
            late = now_s - self._decision_time(k) > self.step_s
            self._next_step += 1
            if late:
                self._note(now_s, f"step {k} skipped: {now_s - self._decision_time(k):.1f} s late")
                continue
            if self.state is ControlState.FLYING and self._own is not None:
                self._decide(k, now_s)

    def _finish(self, now_s: float) -> None:
        was_flying = self.state is ControlState.FLYING
        self._event(ControlEvent.FINISHED, now_s)
        if not was_flying or self._finished_sent:
            return
        self._finished_sent = True
        if self.cfg.at_end == "rtl":
            self._command(now_s, self.D.MAV_CMD_NAV_RETURN_TO_LAUNCH)
            self._note(now_s, "mission over: RTL")
        elif self.cfg.at_end == "loiter" and self._last_wp is not None:
            self._go(self._last_wp, now_s)
            self._note(now_s, "mission over: circling the last step's end in " + ("Hold" if self._autopilot == _PX4 else "GUIDED"))

    @property
    def waiting_for(self) -> str | None:
        """What it waits for before it takes its vehicle (None once it has, or is not waiting)."""
        if self.state is not ControlState.WAITING:
            return None
        if self._autopilot is None:
            return f"a heartbeat from its autopilot (sysid {self.sysid})"
        if not self._armed:
            return "its autopilot to be armed and flying (it arms nothing itself)"
        if self._own is None:
            return "its autopilot's position (GLOBAL_POSITION_INT)"
        return None

    @property
    def done(self) -> bool:
        return self.state is ControlState.DONE
