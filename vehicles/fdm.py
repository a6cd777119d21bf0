"""JSBSim flight model wrapper: an air-started aircraft, its state, its controls.

Frames: positions are reported as WGS84 lat/lon and altitude AMSL, and as local metres
north/east of the home point (a flat-earth projection about home, good to centimetres over
the tens of kilometres a mission covers, the same projection as
:class:`disomp_mav.geodesy.LocalFrame` with the axes swapped); velocities are NED; attitude is roll/pitch/yaw
in degrees, yaw a compass heading (0 = north, 90 = east), as MAVLink has them.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import jsbsim

from disomp_mav.geodesy import EARTH_RADIUS_M

__all__ = ["Airframe", "AIRFRAMES", "AircraftState", "Controls", "Fdm", "EARTH_RADIUS_M"]

_FT = 0.3048
_CONTROL_PROPS = ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/rudder-cmd-norm", "fcs/throttle-cmd-norm")
# what AircraftState is built from, in its field order
_STATE_PROPS = ("simulation/sim-time-sec", "position/lat-geod-deg", "position/long-gc-deg", "position/h-sl-ft",
                "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps", "velocities/vt-fps",
                "attitude/phi-deg", "attitude/theta-deg", "attitude/psi-deg", "velocities/p-rad_sec",
                "velocities/q-rad_sec", "velocities/r-rad_sec", "aero/beta-rad", "fcs/throttle-pos-norm")
_AIRFRAME_DIR = Path(__file__).resolve().parent / "airframes"


@dataclass(frozen=True)
class Airframe:
    """One airframe: where its JSBSim model is and how the autopilot should fly it."""

    name: str
    model: str
    path: Path | None  # None: JSBSim's own aircraft folder
    cruise_airspeed_mps: float
    min_airspeed_mps: float
    max_airspeed_mps: float
    trim_throttle: float
    roll_limit_deg: float
    # Bank loop: the bank error asks for a roll rate, error / roll_tau_s and at most
    # roll_rate_max_deg_s, which a rate loop flies on the Euler roll rate (surface commands
    # are normalised; rates in rad/s).
    roll_tau_s: float
    roll_rate_max_deg_s: float
    roll_rate_ff: float     # aileron per rad/s of demanded roll rate: 1 / (roll rate per unit aileron)
    roll_rate_kp: float     # aileron per rad/s of roll-rate error
    roll_rate_ki: float     # aileron per rad of integrated roll-rate error
    # pitch-attitude loop (per radian of error, per rad/s of pitch rate)
    pitch_kp: float
    pitch_kd: float
    elevator_per_g: float   # nose-up elevator for each g of load factor above 1, at cruise
    yaw_damper: float
    sideslip_k: float
    throttle_kp: float
    throttle_ki: float
    climb_kp: float = 1.0   # deg of pitch per m/s of climb-rate error
    climb_ki: float = 1.5   # deg of pitch per m of climb error


AIRFRAMES: dict[str, Airframe] = {
    "disomp_uav": Airframe(
        name="disomp_uav", model="disomp_uav", path=_AIRFRAME_DIR,
        cruise_airspeed_mps=25.0, min_airspeed_mps=16.0, max_airspeed_mps=32.0, trim_throttle=0.2, roll_limit_deg=45.0,
        roll_tau_s=0.35, roll_rate_max_deg_s=45.0, roll_rate_ff=0.5, roll_rate_kp=0.15, roll_rate_ki=1.0,
        pitch_kp=2.0, pitch_kd=0.25, elevator_per_g=0.22, yaw_damper=0.3, sideslip_k=1.0,
        throttle_kp=0.08, throttle_ki=0.03,
    ),
    "c172x": Airframe(
        name="c172x", model="c172x", path=None,
        cruise_airspeed_mps=50.0, min_airspeed_mps=32.0, max_airspeed_mps=60.0, trim_throttle=0.7, roll_limit_deg=35.0,
        roll_tau_s=0.35, roll_rate_max_deg_s=30.0, roll_rate_ff=0.5, roll_rate_kp=1.5, roll_rate_ki=3.0,
        pitch_kp=8.0, pitch_kd=3.0, elevator_per_g=0.33, yaw_damper=0.6, sideslip_k=6.0,
        throttle_kp=0.06, throttle_ki=0.02, climb_kp=1.0, climb_ki=0.3,
    ),
}


class Controls(NamedTuple):
    """Normalised commands: surfaces in [-1, 1], throttle in [0, 1]. (Records built every
    control step are named tuples: immutable, and built in a tenth of a frozen dataclass's time.)"""

    aileron: float = 0.0
    elevator: float = 0.0
    rudder: float = 0.0
    throttle: float = 0.0


class AircraftState(NamedTuple):
    t_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float          # AMSL
    north_m: float        # from home
    east_m: float
    vn_mps: float
    ve_mps: float
    vd_mps: float
    airspeed_mps: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float        # compass heading of the nose
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float
    beta_rad: float
    throttle: float

    @property
    def groundspeed_mps(self) -> float:
        return math.hypot(self.vn_mps, self.ve_mps)

    @property
    def course_deg(self) -> float:
        """Compass direction of the ground track."""
        return math.degrees(math.atan2(self.ve_mps, self.vn_mps)) % 360.0


@contextlib.contextmanager
def _quiet_stdout():
    """Hold back what C++ code prints on file descriptor 1 (JSBSim's banner and load log)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):  # no real stdout (embedded, some test runners): nothing to hide
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


class Fdm:
    """One JSBSim aircraft, air-started at a home point, heading, altitude and airspeed."""

    def __init__(
        self,
        airframe: str,
        home_lat_deg: float,
        home_lon_deg: float,
        home_alt_m: float,
        heading_deg: float,
        alt_agl_m: float,
        airspeed_mps: float | None = None,
        rate_hz: float = 120.0,
    ):
        try:
            self.airframe = AIRFRAMES[airframe]
        except KeyError:
            raise ValueError(f"unknown airframe {airframe!r} (known: {', '.join(AIRFRAMES)})") from None
        af = self.airframe
        self.home = (home_lat_deg, home_lon_deg, home_alt_m)
        with _quiet_stdout():
            fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir(), None)
            fdm.set_debug_level(0)
            if af.path is not None:
                fdm.set_aircraft_path(str(af.path))
            loaded = fdm.load_model(af.model)
        if not loaded:
            raise RuntimeError(f"JSBSim could not load airframe {af.model!r}")
        fdm.set_dt(1.0 / rate_hz)
        v = af.cruise_airspeed_mps if airspeed_mps is None else airspeed_mps
        fdm["ic/lat-geod-deg"] = home_lat_deg
        fdm["ic/long-gc-deg"] = home_lon_deg
        fdm["ic/terrain-elevation-ft"] = home_alt_m / _FT
        fdm["ic/h-sl-ft"] = (home_alt_m + alt_agl_m) / _FT
        fdm["ic/vt-fps"] = v / _FT
        fdm["ic/psi-true-deg"] = heading_deg
        fdm["ic/gamma-deg"] = 0.0
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm["fcs/mixture-cmd-norm"] = 1.0
        fdm["fcs/throttle-cmd-norm"] = af.trim_throttle
        # Spin the propeller up, then restart the flight from the initial conditions: an
        # engine delivering power into a stopped propeller gives JSBSim an enormous torque
        # (power / rpm), which would flick the airframe over at the first step. The
        # propeller keeps its speed through run_ic; the airframe does not keep the tumble.
        for _ in range(int(2.0 * rate_hz)):
            fdm.run()
        fdm.run_ic()
        self._t0 = fdm["simulation/sim-time-sec"]
        self._fdm = fdm
        self.dt_s = fdm.get_delta_t()
        self._cos_lat = math.cos(math.radians(home_lat_deg))
        # property nodes: a read or write through one skips the name lookup (a write by name
        # costs a tenth of a bare JSBSim step)
        pm = fdm.get_property_manager()
        self._controls = [pm.get_node(n).set_double_value for n in _CONTROL_PROPS]
        self._reads = [pm.get_node(n).get_double_value for n in _STATE_PROPS]
        self._load_factors = [pm.get_node(f"accelerations/n-pilot-{a}-norm").get_double_value for a in "xyz"]
        self._alpha = pm.get_node("aero/alpha-deg").get_double_value

    @property
    def raw(self):
        """The JSBSim ``FGFDMExec`` itself, for properties the state does not carry."""
        return self._fdm

    def set_controls(self, controls: Controls) -> None:
        """Commands held from now on (surfaces clamped to [-1, 1], throttle to [0, 1])."""
        ail, elev, rud, thr = self._controls
        a, e, r, t = controls
        # max(lo, min(1, x)) spelt out (a tenth of this method's time): a NaN goes to 1 alike
        ail(a if -1.0 <= a <= 1.0 else (-1.0 if a < -1.0 else 1.0))
        elev(e if -1.0 <= e <= 1.0 else (-1.0 if e < -1.0 else 1.0))
        rud(r if -1.0 <= r <= 1.0 else (-1.0 if r < -1.0 else 1.0))
        thr(t if 0.0 < t <= 1.0 else (1.0 if t > 1.0 or t != t else 0.0))

    def run(self) -> None:
        """Advance one flight-model step on the commands held."""
        self._fdm.run()

    def step(self, controls: Controls) -> None:
        """Advance one flight-model step with the given commands."""
        self.set_controls(controls)
        self._fdm.run()

    def roll_deg(self) -> float:
        """The bank now, without building the whole state."""
        return self._reads[8]()

    def load_factors(self) -> tuple[float, float, float]:
        """Specific force at the pilot, body axes, in g (level flight: z = -1), as an IMU reads it."""
        x, y, z = self._load_factors
        return x(), y(), z()

    def alpha_deg(self) -> float:
        return self._alpha()

    def local_of(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north_m, east_m) of a point from home."""
        n = math.radians(lat_deg - self.home[0]) * EARTH_RADIUS_M
        e = math.radians(lon_deg - self.home[1]) * EARTH_RADIUS_M * self._cos_lat
        return n, e

    def global_of(self, north_m: float, east_m: float) -> tuple[float, float]:
        """(lat_deg, lon_deg) of a point given in metres from home."""
        lat = self.home[0] + math.degrees(north_m / EARTH_RADIUS_M)
        lon = self.home[1] + math.degrees(east_m / (EARTH_RADIUS_M * self._cos_lat))
        return lat, lon

    def state(self) -> AircraftState:
        (t, lat, lon, h_ft, vn, ve, vd, vt, phi, theta, psi, p, q, r, beta, thr) = [g() for g in self._reads]
        n, e = self.local_of(lat, lon)
        return AircraftState(t - self._t0, lat, lon, h_ft * _FT, n, e, vn * _FT, ve * _FT, vd * _FT, vt * _FT,
                             phi, theta, psi % 360.0, p, q, r, beta, thr)
