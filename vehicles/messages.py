"""The vehicle's telemetry messages, and ArduPlane's stream groups that schedule them.

:class:`Telemetry` builds each message the vehicle sends from its state, as ArduPlane fills
it. What the simulation does not model is sent as the message's "unknown" value, never as a
made-up reading: the vehicle has no battery model (voltages UINT16_MAX, current and
remaining -1), no RC receiver (RC_CHANNELS with no channels) and no wind (WIND 0 m/s); its
state is the flight model's truth, so the EKF reports healthy with zero variances.

Stream groups (``STREAM_MESSAGES``) are ArduPlane's SRx_ groups, each at the rate of its
``SR0_<group>`` parameter; SET_MESSAGE_INTERVAL overrides one message. HEARTBEAT (1 Hz) and
TIMESYNC (a request every 10 s) are in no group, as in ArduPlane; EXTENDED_SYS_STATE,
HOME_POSITION and AUTOPILOT_VERSION are sent when asked for (HOME_POSITION also when home
changes).
"""

from __future__ import annotations

import math
from importlib import metadata

from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav.mavlink.ids import VIRTUAL_EPOCH_US

from .modes import Mode
from .vehicle import MISSION, Vehicle

__all__ = ["Telemetry", "STREAM_MESSAGES", "STREAM_IDS", "BUILT", "ARDUPLANE_VERSION", "FLIGHT_SW_VERSION",
           "BANNER", "CAPABILITIES", "HEARTBEAT_HZ", "TIMESYNC_EVERY_S"]

# The ArduPlane version emulated: its parameter names, messages and behaviour (docs/arduplane.md)
ARDUPLANE_VERSION = (4, 5, 7)
FLIGHT_SW_VERSION = (ARDUPLANE_VERSION[0] << 24) | (ARDUPLANE_VERSION[1] << 16) | (ARDUPLANE_VERSION[2] << 8) | 255  # official
try:
    _BUILD = metadata.version("disomp-mav")
except metadata.PackageNotFoundError:  # run from a source tree that was never installed
    _BUILD = "source"
BANNER = "ArduPlane V{}.{}.{} (disomp-mav {})".format(*ARDUPLANE_VERSION, _BUILD)
# flight_custom_version: ArduPilot puts 8 characters of its git hash there; this is our own build
FLIGHT_CUSTOM_VERSION = list(_BUILD.encode()[:8].ljust(8, b"\0"))
# what the face really does: missions as MISSION_ITEM and MISSION_ITEM_INT, float parameters,
# COMMAND_INT, MAVLink 2, fence and rally lists
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_PREARM_CHECK
)
HEARTBEAT_HZ = 1.0
TIMESYNC_EVERY_S = 10.0

_ID = {name: getattr(M, f"MAVLINK_MSG_ID_{name}") for name in (
    "HEARTBEAT", "SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "VFR_HUD",
    "HOME_POSITION", "EXTENDED_SYS_STATE", "MISSION_CURRENT", "SYSTEM_TIME", "AUTOPILOT_VERSION",
    "NAV_CONTROLLER_OUTPUT", "EKF_STATUS_REPORT", "RC_CHANNELS", "SERVO_OUTPUT_RAW", "BATTERY_STATUS", "WIND",
    "AHRS", "SCALED_PRESSURE", "FENCE_STATUS", "TIMESYNC")}

# ArduPlane's groups (GCS_MAVLink_Plane.cpp), with the messages of each this vehicle has
STREAM_MESSAGES: dict[str, tuple[int, ...]] = {
    "RAW_SENS": (_ID["SCALED_PRESSURE"],),
    "EXT_STAT": (_ID["SYS_STATUS"], _ID["MISSION_CURRENT"], _ID["GPS_RAW_INT"], _ID["NAV_CONTROLLER_OUTPUT"],
                 _ID["FENCE_STATUS"]),
    "RC_CHAN": (_ID["SERVO_OUTPUT_RAW"], _ID["RC_CHANNELS"]),
    "POSITION": (_ID["GLOBAL_POSITION_INT"], _ID["LOCAL_POSITION_NED"]),
    "EXTRA1": (_ID["ATTITUDE"],),
    "EXTRA2": (_ID["VFR_HUD"],),
    "EXTRA3": (_ID["AHRS"], _ID["WIND"], _ID["SYSTEM_TIME"], _ID["BATTERY_STATUS"], _ID["EKF_STATUS_REPORT"]),
}
# REQUEST_DATA_STREAM's stream ids -> group (MAV_DATA_STREAM)
STREAM_IDS = {1: "RAW_SENS", 2: "EXT_STAT", 3: "RC_CHAN", 6: "POSITION", 10: "EXTRA1", 11: "EXTRA2", 12: "EXTRA3"}
BUILT = frozenset(_ID.values())

_U16_NONE = 0xFFFF


def _isa(alt_m: float) -> tuple[float, float, float]:
    """Pressure (hPa), temperature (deg C) and density (kg/m^3) of the standard atmosphere."""
    h = max(-500.0, min(alt_m, 11000.0))
    t_k = 288.15 - 0.0065 * h
    p_hpa = 1013.25 * (t_k / 288.15) ** 5.25588
    return p_hpa, t_k - 273.15, p_hpa * 100.0 / (287.053 * t_k)


def _pwm(x: float, lo: float = -1.0) -> int:
    """A normalised command as a servo pulse (1000-2000 us)."""
    x = max(lo, min(1.0, x))
    return int(round(1500 + 500 * x)) if lo < 0 else int(round(1000 + 1000 * x))


class Telemetry:
    """Builds the vehicle's messages; ``now_s`` is the face's clock."""

    def __init__(self, mav, vehicle: Vehicle, boot_s: float):
        self.mav = mav
        self.v = vehicle
        self.boot_s = boot_s

    def boot_ms(self, now_s: float) -> int:
        return int(max(0.0, now_s - self.boot_s) * 1000) & 0xFFFFFFFF

    def heartbeat(self):
        v = self.v
        # ArduPlane: custom mode, stabilised, stick mixing on (manual input), guided in the
        # modes that fly to a target, and armed
        base = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
                | M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED)
        if v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        return self.mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(v.mode),
                                         M.MAV_STATE_ACTIVE)  # air-started: always flying

    def timesync_request(self, now_s: float):
        return self.mav.timesync_encode(0, int(now_s * 1e9))

    def home_position(self, now_s: float):
        lat, lon, alt = self.v.home
        hn, he = self.v.home_ne
        return self.mav.home_position_encode(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
                                             hn, he, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(now_s * 1e6))

    def _nav_output(self, ms: int):
        v, s, ap = self.v, self.v.state, self.v.autopilot
        nav = v._nav
        dn, de = nav.target_ne[0] - s.north_m, nav.target_ne[1] - s.east_m
        dist = math.hypot(dn, de)
        bearing = int(round(math.degrees(math.atan2(de, dn)))) % 360
        if nav.loiter:
            xtrack = dist - abs(nav.radius_m or v.params["WP_LOITER_RAD"])
        else:
            tn, te = nav.target_ne[0] - nav.prev_ne[0], nav.target_ne[1] - nav.prev_ne[1]
            leg = math.hypot(tn, te)
            xtrack = (tn * -de - te * -dn) / leg if leg > 1e-6 else 0.0
        # both bearings are the compass bearing to the target (ArduPlane's nav_bearing is its L1 point's)
        return self.mav.nav_controller_output_encode(ap.bank_cmd_deg, ap.pitch_cmd_deg, bearing, bearing,
                                                     min(int(dist), 0xFFFF), nav.alt_m - s.alt_m,
                                                     v.airspeed_cmd_mps - s.airspeed_mps, xtrack)

    def build(self, msgid: int, now_s: float):
        v, s = self.v, self.v.state
        mav = self.mav
        ms = self.boot_ms(now_s)
        lat, lon = int(round(s.lat_deg * 1e7)), int(round(s.lon_deg * 1e7))
        home = v.home
        if msgid == _ID["HEARTBEAT"]:
            return self.heartbeat()
        if msgid == _ID["SYS_STATUS"]:
            return mav.sys_status_encode(SENSORS, SENSORS, SENSORS, 200, _U16_NONE, -1, -1, 0, 0, 0, 0, 0, 0)
        if msgid == _ID["GPS_RAW_INT"]:
            return mav.gps_raw_int_encode(int(now_s * 1e6), M.GPS_FIX_TYPE_3D_FIX, lat, lon, int(s.alt_m * 1000),
                                          100, 150, int(s.groundspeed_mps * 100), int(s.course_deg * 100) % 36000, 14)
        if msgid == _ID["GLOBAL_POSITION_INT"]:
            return mav.global_position_int_encode(ms, lat, lon, int(s.alt_m * 1000), int((s.alt_m - home[2]) * 1000),
                                                  int(s.vn_mps * 100), int(s.ve_mps * 100), int(s.vd_mps * 100),
                                                  int(s.yaw_deg * 100) % 36000)
        if msgid == _ID["LOCAL_POSITION_NED"]:  # from the EKF origin, where it air-started
            return mav.local_position_ned_encode(ms, s.north_m, s.east_m, -(s.alt_m - v.fdm.home[2]), s.vn_mps, s.ve_mps, s.vd_mps)
        if msgid == _ID["ATTITUDE"]:
            yaw = math.radians(s.yaw_deg)
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            return mav.attitude_encode(ms, math.radians(s.roll_deg), math.radians(s.pitch_deg), yaw, s.p_rad_s, s.q_rad_s, s.r_rad_s)
        if msgid == _ID["VFR_HUD"]:
            return mav.vfr_hud_encode(s.airspeed_mps, s.groundspeed_mps, int(round(s.yaw_deg)) % 360,
                                      int(round(100 * s.throttle)), s.alt_m, -s.vd_mps)
        if msgid == _ID["HOME_POSITION"]:
            return self.home_position(now_s)
        if msgid == _ID["EXTENDED_SYS_STATE"]:
            return mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_IN_AIR)
        if msgid == _ID["MISSION_CURRENT"]:
            n = len(v.missions[MISSION])
            auto = v.mode is Mode.AUTO
            return mav.mission_current_encode(v.current_seq, n, M.MISSION_STATE_ACTIVE if auto else M.MISSION_STATE_PAUSED, int(auto))
        if msgid == _ID["SYSTEM_TIME"]:
            return mav.system_time_encode(VIRTUAL_EPOCH_US + int(now_s * 1e6), ms)
        if msgid == _ID["AUTOPILOT_VERSION"]:
            return mav.autopilot_version_encode(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, FLIGHT_CUSTOM_VERSION, [0] * 8,
                                                [0] * 8, 0, 0, v.sysid)
        if msgid == _ID["NAV_CONTROLLER_OUTPUT"]:
            return self._nav_output(ms)
        if msgid == _ID["EKF_STATUS_REPORT"]:
            flags = (M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT | M.EKF_POS_HORIZ_REL | M.EKF_POS_HORIZ_ABS
                     | M.EKF_POS_VERT_ABS | M.EKF_PRED_POS_HORIZ_REL | M.EKF_PRED_POS_HORIZ_ABS)
            return mav.ekf_status_report_encode(flags, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if msgid == _ID["RC_CHANNELS"]:  # no RC receiver
            return mav.rc_channels_encode(ms, 0, *([_U16_NONE] * 18), 255)
        if msgid == _ID["SERVO_OUTPUT_RAW"]:  # ArduPlane's outputs: 1 aileron, 2 elevator, 3 throttle, 4 rudder
            c = v.controls
            pwm = [0] * 8
            if c is not None:
                pwm[:4] = [_pwm(c.aileron), _pwm(c.elevator), _pwm(c.throttle, lo=0.0), _pwm(c.rudder)]
            return mav.servo_output_raw_encode(int(now_s * 1e6) & 0xFFFFFFFF, 0, *pwm)
        if msgid == _ID["BATTERY_STATUS"]:  # no battery model: every reading unknown
            return mav.battery_status_encode(0, M.MAV_BATTERY_FUNCTION_ALL, M.MAV_BATTERY_TYPE_UNKNOWN, 0x7FFF,
                                             [_U16_NONE] * 10, -1, -1, -1, -1)
        if msgid == _ID["WIND"]:  # the flight model flies in still air
            return mav.wind_encode(0.0, 0.0, 0.0)
        if msgid == _ID["AHRS"]:
            return mav.ahrs_encode(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if msgid == _ID["SCALED_PRESSURE"]:
            p_hpa, t_c, rho = _isa(s.alt_m)
            q_hpa = 0.5 * rho * s.airspeed_mps**2 / 100.0
            return mav.scaled_pressure_encode(ms, p_hpa, q_hpa, int(round(t_c * 100)))
        if msgid == _ID["FENCE_STATUS"]:
            return mav.fence_status_encode(int(bool(v.fence_breach)), v.fence_breaches & 0xFFFF,
                                           _FENCE_BREACH.get(v.fence_breach, M.FENCE_BREACH_NONE), v.fence_breach_ms & 0xFFFFFFFF)
        raise KeyError(msgid)


_FENCE_BREACH = {"min altitude": M.FENCE_BREACH_MINALT, "max altitude": M.FENCE_BREACH_MAXALT,
                 "circle": M.FENCE_BREACH_BOUNDARY, "exclusion polygon": M.FENCE_BREACH_BOUNDARY,
                 "exclusion circle": M.FENCE_BREACH_BOUNDARY, "inclusion polygon": M.FENCE_BREACH_BOUNDARY,
                 "inclusion circle": M.FENCE_BREACH_BOUNDARY}
