"""The simulated vehicle: a JSBSim airframe, the autopilot, modes, missions and parameters.

No MAVLink here and no clock: :meth:`Vehicle.step` advances one flight-model step, and every
1 / ``CONTROL_HZ`` (50 Hz, ArduPlane's main loop) first runs the autopilot's attitude loops, and
every 1 / ``NAV_HZ`` (10 Hz, ArduPlane's navigation rate) guidance for the mode before them;
the airframe holds their commands until the next; the state is read from the flight model when
asked for. The MAVLink face (:mod:`vehicles.mavlink_face`) reads and commands the vehicle through its
methods. Positions on the interface are WGS84 (degrees, altitude AMSL in metres), as MAVLink
has them; internally the autopilot flies in metres north/east of where it air-started
(home, until DO_SET_HOME moves home). Parameters are ArduPlane's (:mod:`vehicles.params`);
the geofence is :mod:`vehicles.fence`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from disomp_mav.mavlink.mission import FENCE, MISSION, RALLY, MissionItem

from .autopilot import CONTROL_HZ, NAV_EVERY, Autopilot, NavCommand, turn_radius_m, waypoint_reached
from .fdm import AircraftState, Controls, Fdm
from .fence import fence_breach
from .modes import Mode, can_enter
from .params import PARAM_DEFAULTS, Params

__all__ = ["Battery", "MissionItem", "Params", "Vehicle", "PARAM_DEFAULTS", "NAV", "MISSION", "FENCE", "RALLY"]



class NAV:
    """The MAV_CMD numbers the vehicle flies."""

    WAYPOINT = 16
    LOITER_UNLIM = 17
    LOITER_TURNS = 18
    LOITER_TIME = 19
    RETURN_TO_LAUNCH = 20
    DO_CHANGE_SPEED = 178


SEVERITY_CRITICAL, SEVERITY_INFO = 2, 6  # MAV_SEVERITY
# AP_Mission's short names of the commands, as "Mission: <seq> <name>" shows them
_ITEM_NAMES = {NAV.WAYPOINT: "WP", NAV.LOITER_UNLIM: "LoitUnlim", NAV.LOITER_TURNS: "LoitTurns",
               NAV.LOITER_TIME: "LoitTime", NAV.RETURN_TO_LAUNCH: "RTL", NAV.DO_CHANGE_SPEED: "ChangeSpeed"}

_RELATIVE_FRAMES = {3, 6, 10, 11}  # GLOBAL_RELATIVE_ALT(_INT), GLOBAL_TERRAIN_ALT(_INT)


@dataclass
class Battery:
    """A simulated 3S pack, as ArduPlane SITL simulates one: the current follows the throttle
    (0.5 A idle, 25 A at full), the voltage sags with the current and falls as charge is used."""

    FULL_V = 12.6
    SAG_OHM = 0.03
    current_a: float = 0.5
    consumed_mah: float = 0.0
    consumed_wh: float = 0.0

    @property
    def voltage_v(self) -> float:
        return self.FULL_V - self.SAG_OHM * self.current_a - 0.0002 * self.consumed_mah

    def draw(self, throttle: float, dt_s: float) -> None:
        self.current_a = 0.5 + 24.5 * min(max(throttle, 0.0), 1.0)
        self.consumed_mah += self.current_a * dt_s / 3.6
        self.consumed_wh += self.current_a * self.voltage_v * dt_s / 3600.0

    def remaining_pct(self, capacity_mah: float) -> int:
        return int(max(0.0, min(100.0, 100.0 * (1.0 - self.consumed_mah / capacity_mah)))) if capacity_mah > 0 else -1


@dataclass
class _Nav:
    """Where the vehicle is going: a track to a point, or a loiter around one."""

    prev_ne: tuple[float, float]
    target_ne: tuple[float, float]
    alt_m: float
    loiter: bool = False
    radius_m: float = 0.0


@dataclass
class Vehicle:
    """One air-started aircraft with ArduPlane's modes, missions and parameters."""

    sysid: int
    fdm: Fdm
    params: Params
    autopilot: Autopilot = field(init=False)
    mode: Mode = Mode.LOITER
    armed: bool = True
    missions: dict[int, list[MissionItem]] = field(default_factory=lambda: {MISSION: [], FENCE: [], RALLY: []})
    current_seq: int = 0
    airspeed_cmd_mps: float = 0.0
    controls: Controls | None = None  # what the autopilot last commanded
    reached: list[int] = field(default_factory=list)  # MISSION_ITEM_REACHED to report
    events: list[tuple[int, str]] = field(default_factory=list)  # (MAV_SEVERITY, text): STATUSTEXT to send
    _nav: _Nav | None = None
    _item_state: dict = field(default_factory=dict)
    _home: tuple[float, float, float] | None = None  # set by DO_SET_HOME; else where it air-started
    fence_breach: str = ""  # what the fence found breached, "" inside it
    fence_breaches: int = 0
    fence_breach_ms: int = 0  # flight time of the last breach
    battery: Battery = field(default_factory=Battery)

    @classmethod
    def air_start(cls, sysid: int, airframe: str, home_lat_deg: float, home_lon_deg: float, home_alt_m: float,
                  heading_deg: float, alt_agl_m: float = 100.0, params: dict[str, float] | None = None,
                  rate_hz: float = 100.0) -> "Vehicle":
        fdm = Fdm(airframe, home_lat_deg, home_lon_deg, home_alt_m, heading_deg, alt_agl_m, rate_hz=rate_hz)
        af = fdm.airframe
        p = Params({"MAV_SYSID": sysid, "ROLL_LIMIT_DEG": af.roll_limit_deg, "RLL2SRV_TCONST": af.roll_tau_s,
                    "RLL2SRV_RMAX": af.roll_rate_max_deg_s, "TRIM_THROTTLE": round(100 * af.trim_throttle),
                    "AIRSPEED_CRUISE": af.cruise_airspeed_mps, "AIRSPEED_MIN": af.min_airspeed_mps,
                    "AIRSPEED_MAX": af.max_airspeed_mps, "RTL_ALTITUDE": alt_agl_m,
                    "WP_LOITER_RAD": round(1.5 * turn_radius_m(af.cruise_airspeed_mps, af.roll_limit_deg)),
                    **(params or {})})
        v = cls(sysid, fdm, p)
        v.airspeed_cmd_mps = p["AIRSPEED_CRUISE"]
        s = fdm.state()
        v._nav = _Nav((s.north_m, s.east_m), (s.north_m, s.east_m), s.alt_m, loiter=True, radius_m=p["WP_LOITER_RAD"])
        return v

    def __post_init__(self):
        self.autopilot = Autopilot(self.fdm.airframe)
        self._state = self.fdm.state()
        self._fresh = True             # _state is the flight model's now
        self._control_every = max(1, round(1.0 / (CONTROL_HZ * self.fdm.dt_s)))  # flight-model steps per control step
        self._until_control = 0
        self._nav_every = NAV_EVERY  # control steps per navigation step
        self._until_nav = 0
        self._params_applied = -1      # the parameters' version the autopilot was last given

    # ------------------------------------------------------------------ reading

    @property
    def state(self) -> AircraftState:
        if not self._fresh:
            self._state = self.fdm.state()
            self._fresh = True
        return self._state

    @property
    def home(self) -> tuple[float, float, float]:
        """Home (lat, lon, alt AMSL): where it air-started, until DO_SET_HOME moves it."""
        return self._home or self.fdm.home

    @property
    def home_ne(self) -> tuple[float, float]:
        """Home in the vehicle's local frame (metres north/east of where it air-started)."""
        return self.fdm.local_of(*self.home[:2]) if self._home else (0.0, 0.0)

    def set_home(self, lat_deg: float, lon_deg: float, alt_m: float) -> None:
        """Move home, as DO_SET_HOME does; RTL in progress heads for the new one."""
        self._home = (lat_deg, lon_deg, alt_m)
        if self.mode is Mode.RTL:
            self.set_mode(Mode.RTL)

    def _rtl_nav(self, from_ne: tuple[float, float]) -> _Nav:
        alt = self.params["RTL_ALTITUDE"]
        alt = self.state.alt_m if alt < 0 else self.home[2] + alt  # -1: the altitude it has
        return _Nav(from_ne, self.home_ne, alt, radius_m=self.params["RTL_RADIUS"] or self.params["WP_LOITER_RAD"])

    # ------------------------------------------------------------------ commanding

    def set_mode(self, custom_mode: int) -> bool:
        if not can_enter(custom_mode):
            return False
        mode = Mode(custom_mode)
        s = self.state
        here = (s.north_m, s.east_m)
        if mode is Mode.LOITER:
            self._nav = _Nav(here, here, s.alt_m, loiter=True, radius_m=self.params["WP_LOITER_RAD"])
        elif mode is Mode.RTL:
            self._nav = self._rtl_nav(here)
        elif mode is Mode.AUTO:
            if self.current_seq < 1 or self.current_seq >= len(self.missions[MISSION]):
                self.current_seq = 1
            self.mode = mode
            self._start_item(here)  # with nothing to fly, the mission is complete at once: RTL
            return True
        elif mode is Mode.GUIDED and (self._nav is None or self.mode is not Mode.GUIDED):
            # GUIDED without a target circles where it is, as ArduPlane does
            self._nav = _Nav(here, here, s.alt_m, loiter=True, radius_m=self.params["WP_LOITER_RAD"])
        self.mode = mode
        return True

    def arm(self, arm: bool, force: bool = False) -> bool:
        """Arm, or disarm; in the air, ArduPlane only disarms when forced."""
        if not arm and not force:
            return False
        self.armed = arm
        return True

    def goto(self, lat_deg: float, lon_deg: float, alt_m: float | None = None, loiter_radius_m: float = 0.0) -> None:
        """Guided go-to: fly to the point and loiter there (``loiter_radius_m``, or WP_LOITER_RAD), in GUIDED."""
        s = self.state
        alt = s.alt_m if alt_m is None or not math.isfinite(alt_m) else alt_m
        self._nav = _Nav((s.north_m, s.east_m), self.fdm.local_of(lat_deg, lon_deg), alt, radius_m=loiter_radius_m)
        self.mode = Mode.GUIDED

    def set_speed(self, airspeed_mps: float) -> bool:
        if not self.params["AIRSPEED_MIN"] <= airspeed_mps <= self.params["AIRSPEED_MAX"]:
            return False
        self.airspeed_cmd_mps = airspeed_mps
        return True

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> None:
        self.missions[mission_type] = [replace(it, seq=i, mission_type=mission_type) for i, it in enumerate(items)]
        if mission_type == MISSION:
            if self.mode is Mode.AUTO:  # ArduPlane flies on: the new mission's item at the same index
                s = self.state
                self._start_item((s.north_m, s.east_m))
            else:
                self.current_seq = 0

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.missions[MISSION]):
            return False
        self.current_seq = seq
        if self.mode is Mode.AUTO:
            s = self.state
            self._start_item((s.north_m, s.east_m))
        return True

    # ------------------------------------------------------------------ flying

    def _item_target(self, it: MissionItem) -> tuple[tuple[float, float], float]:
        s = self.state
        if it.x == 0 and it.y == 0:
            ne = (s.north_m, s.east_m)
        else:
            ne = self.fdm.local_of(it.x / 1e7, it.y / 1e7)
        alt = it.z + (self.home[2] if it.frame in _RELATIVE_FRAMES else 0.0)
        if it.z == 0 and it.frame in _RELATIVE_FRAMES:
            alt = s.alt_m
        return ne, alt

    def _start_item(self, from_ne: tuple[float, float]) -> None:
        """Make mission item ``current_seq`` the active one (DO items act at once)."""
        items = self.missions[MISSION]
        while 1 <= self.current_seq < len(items) and items[self.current_seq].command == NAV.DO_CHANGE_SPEED:
            speed = items[self.current_seq].param2
            if speed > 0:
                self.set_speed(speed)
            self.current_seq += 1
        if not 1 <= self.current_seq < len(items):
            self.current_seq = max(0, len(items) - 1)
            if self.mode is Mode.AUTO:
                self.say(SEVERITY_INFO, "Mission complete, changing mode to RTL")
                self.set_mode(Mode.RTL)
            return
        it = items[self.current_seq]
        self.say(SEVERITY_INFO, f"Mission: {self.current_seq} {_ITEM_NAMES.get(it.command, it.command)}")
        self._item_state = {"arrived_t": None, "angle": None, "swept": 0.0}
        if it.command == NAV.RETURN_TO_LAUNCH:
            self._nav = self._rtl_nav(from_ne)
            return
        ne, alt = self._item_target(it)
        if it.command in (NAV.LOITER_UNLIM, NAV.LOITER_TURNS, NAV.LOITER_TIME):
            r = it.param3 if it.param3 else self.params["WP_LOITER_RAD"]
            self._nav = _Nav(from_ne, ne, alt, loiter=False, radius_m=r)  # fly there first
        elif it.command == NAV.WAYPOINT:
            self._nav = _Nav(from_ne, ne, alt)
        else:  # not flown here: skip it
            self.current_seq += 1
            self._start_item(from_ne)

    def _advance(self) -> None:
        self._reached(self.current_seq)
        self.current_seq += 1
        self._start_item(self._nav.target_ne)

    def _check_fence(self, s: AircraftState) -> None:
        breach = fence_breach(self.params, self.home[2], self.home_ne, self.missions[FENCE], self.fdm.local_of, s)
        if breach and not self.fence_breach:
            self.fence_breaches += 1
            self.fence_breach_ms = int(s.t_s * 1000)
            self.say(SEVERITY_CRITICAL, f"Fence breached: {breach}")
            if self.params["FENCE_ACTION"] == 1 and self.mode is not Mode.RTL:
                self.set_mode(Mode.RTL)
        self.fence_breach = breach

    def say(self, severity: int, text: str) -> None:
        """Tell the user, as ArduPlane's STATUSTEXT does."""
        self.events.append((severity, text))

    def _reached(self, seq: int) -> None:
        self.reached.append(seq)
        s = self.state
        d = math.hypot(s.north_m - self._nav.target_ne[0], s.east_m - self._nav.target_ne[1])
        self.say(SEVERITY_INFO, f"Reached waypoint #{seq} dist {d:.0f}m")

    def _update_auto(self, s: AircraftState) -> None:
        items = self.missions[MISSION]
        if not 1 <= self.current_seq < len(items) or self._nav is None:
            return
        it = items[self.current_seq]
        nav, pos = self._nav, (s.north_m, s.east_m)
        if it.command == NAV.WAYPOINT:
            if waypoint_reached(nav.prev_ne, nav.target_ne, pos, self.params["WP_RADIUS"], self.params["WP_MAX_RADIUS"]):
                self._advance()
            return
        if it.command in (NAV.LOITER_UNLIM, NAV.LOITER_TURNS, NAV.LOITER_TIME):
            st = self._item_state
            r = abs(nav.radius_m)
            dist = math.hypot(pos[0] - nav.target_ne[0], pos[1] - nav.target_ne[1])
            if not nav.loiter and dist <= r + self.params["WP_RADIUS"]:
                nav.loiter = True
                st["arrived_t"] = s.t_s
                if it.command == NAV.LOITER_UNLIM:
                    self._reached(self.current_seq)
            if not nav.loiter:
                return
            ang = math.atan2(pos[1] - nav.target_ne[1], pos[0] - nav.target_ne[0])
            if st["angle"] is not None:
                st["swept"] += abs((ang - st["angle"] + math.pi) % (2 * math.pi) - math.pi)
            st["angle"] = ang
            if it.command == NAV.LOITER_TURNS and st["swept"] >= 2 * math.pi * max(it.param1, 0.0):
                self._advance()
            elif it.command == NAV.LOITER_TIME and s.t_s - st["arrived_t"] >= max(it.param1, 0.0):
                self._advance()

    def _nav_command(self, s: AircraftState) -> NavCommand:
        nav = self._nav
        pos = (s.north_m, s.east_m)
        # GUIDED and RTL targets, once reached, are loitered around (at the radius the command
        # or RTL_RADIUS gave, else WP_LOITER_RAD).
        if not nav.loiter and self.mode in (Mode.GUIDED, Mode.RTL):
            radius = nav.radius_m or self.params["WP_LOITER_RAD"]
            if math.hypot(pos[0] - nav.target_ne[0], pos[1] - nav.target_ne[1]) <= abs(radius):
                nav.loiter, nav.radius_m = True, radius
        if nav.loiter:
            r = nav.radius_m or self.params["WP_LOITER_RAD"]
            return NavCommand(nav.target_ne, nav.target_ne, nav.alt_m, self.airspeed_cmd_mps, loiter_radius_m=r)
        return NavCommand(nav.prev_ne, nav.target_ne, nav.alt_m, self.airspeed_cmd_mps)

    def step(self) -> None:
        """One flight-model step; at ``CONTROL_HZ`` (ArduPlane's main loop) first a control
        step: at ``NAV_HZ`` guidance for the mode and the autopilot's navigation (bank, pitch
        and throttle demands), then its attitude loops, whose commands the airframe holds
        until the next."""
        if self._until_control == 0:
            self._control()
            self._until_control = self._control_every
        self._until_control -= 1
        self.fdm.run()
        self._fresh = False

    def _apply_params(self) -> None:
        p = self.params
        self._params_applied = p.version
        self.sysid = int(p["MAV_SYSID"])
        ap = self.autopilot
        ap.roll_limit_deg = p["ROLL_LIMIT_DEG"]
        ap.pitch_limits_deg = (p["PTCH_LIM_MIN_DEG"], p["PTCH_LIM_MAX_DEG"])
        ap.roll_tau_s, ap.roll_rate_max_deg_s = p["RLL2SRV_TCONST"], p["RLL2SRV_RMAX"]
        ap.trim_throttle = p["TRIM_THROTTLE"] / 100.0
        ap.throttle_limits = (p["THR_MIN"] / 100.0, p["THR_MAX"] / 100.0)
        ap.l1_period_s = p["NAVL1_PERIOD"]
        ap.l1_damping = p["NAVL1_DAMPING"]

    def _control(self) -> None:
        s = self.state
        p = self.params
        if p.version != self._params_applied:
            self._apply_params()
        dt = self._control_every * self.fdm.dt_s
        if self._until_nav == 0:  # the navigation step (ArduPlane: 10 Hz)
            self._until_nav = self._nav_every
            if p["FENCE_ENABLE"]:
                self._check_fence(s)
            if self.mode is Mode.AUTO:
                self._update_auto(s)
            cmd = self._nav_command(s)
            if p["MIN_GROUNDSPEED"] > s.groundspeed_mps:  # fly faster through the air to keep the groundspeed
                want = s.airspeed_mps + p["MIN_GROUNDSPEED"] - s.groundspeed_mps  # the airspeed that gives it
                cmd = cmd._replace(airspeed_mps=min(p["AIRSPEED_MAX"], max(cmd.airspeed_mps, want)))
            self.autopilot.navigate(s, cmd, dt * self._nav_every)
        self._until_nav -= 1
        controls = self.autopilot.stabilize(s, dt)
        if not self.armed:
            controls = Controls(controls.aileron, controls.elevator, controls.rudder, 0.0)
        self.controls = controls
        self.battery.draw(controls.throttle, dt)
        self.fdm.set_controls(controls)

