"""The vehicle's telemetry messages, and ArduPlane's stream groups that schedule them.

:class:`Telemetry` builds each message the vehicle sends from its state, as ArduPlane fills
it. The battery is simulated (:class:`vehicles.vehicle.Battery`: a 3S pack drawn by the
throttle, against BATT_CAPACITY), as ArduPlane SITL simulates one; the board's 5 V rail and
free memory are the figures ArduPlane SITL reports for its simulated board. What the
simulation does not have is sent as the message's "unknown" value, never as a made-up
reading: no RC receiver (RC_CHANNELS with no channels), no wind (WIND 0 m/s), no sensor noise
(VIBRATION 0); its state is the flight model's truth, so the EKF reports healthy with zero
variances and the IMUs and AHRS2 read the truth.

Stream groups (``STREAM_MESSAGES``) are ArduPlane 4.8's (each measured on its SITL: one group
on, the others off), each at the rate of its ``MAV1_<group>`` parameter; SET_MESSAGE_INTERVAL
overrides one message. HEARTBEAT (1 Hz) and TIMESYNC (a request every 10 s) are in no group,
as in ArduPlane; EXTENDED_SYS_STATE, HOME_POSITION and AUTOPILOT_VERSION are sent when asked
for (HOME_POSITION also when home changes).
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

# The ArduPlane version emulated, the one whose SITL the differential tests compare with:
# its parameter names, messages and behaviour (docs/arduplane.md)
ARDUPLANE_VERSION = (4, 8, 0)
FLIGHT_SW_VERSION = (ARDUPLANE_VERSION[0] << 24) | (ARDUPLANE_VERSION[1] << 16) | (ARDUPLANE_VERSION[2] << 8) | M.FIRMWARE_VERSION_TYPE_DEV
try:
    _BUILD = metadata.version("disomp-mav")
except metadata.PackageNotFoundError:  # run from a source tree that was never installed
    _BUILD = "source"
BANNER = "ArduPlane V{}.{}.{}-dev (disomp-mav {})".format(*ARDUPLANE_VERSION, _BUILD)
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
    "AHRS", "SCALED_PRESSURE", "FENCE_STATUS", "TIMESYNC", "AIRSPEED", "RAW_IMU", "SCALED_IMU2", "SCALED_IMU3",
    "SCALED_PRESSURE2", "MEMINFO", "POSITION_TARGET_GLOBAL_INT", "POWER_STATUS", "AHRS2", "AOA_SSA", "SIMSTATE",
    "VIBRATION")}

# ArduPlane 4.8's groups, with the messages of each this vehicle has (measured: not its
# ESC_TELEMETRY_1_TO_4, TERRAIN_REPORT and TERRAIN_REQUEST, for an ESC and terrain it lacks)
STREAM_MESSAGES: dict[str, tuple[int, ...]] = {
    "RAW_SENS": tuple(_ID[n] for n in ("RAW_IMU", "SCALED_IMU2", "SCALED_IMU3", "SCALED_PRESSURE", "SCALED_PRESSURE2",
                                       "AIRSPEED")),
    "EXT_STAT": tuple(_ID[n] for n in ("SYS_STATUS", "POWER_STATUS", "MEMINFO", "MISSION_CURRENT", "GPS_RAW_INT",
                                       "NAV_CONTROLLER_OUTPUT", "FENCE_STATUS", "POSITION_TARGET_GLOBAL_INT")),
    "RC_CHAN": (_ID["SERVO_OUTPUT_RAW"], _ID["RC_CHANNELS"]),
    "POSITION": (_ID["GLOBAL_POSITION_INT"], _ID["LOCAL_POSITION_NED"]),
    "EXTRA1": (_ID["ATTITUDE"], _ID["SIMSTATE"], _ID["AHRS2"], _ID["AOA_SSA"]),
    "EXTRA2": (_ID["VFR_HUD"],),
    "EXTRA3": tuple(_ID[n] for n in ("AHRS", "WIND", "SYSTEM_TIME", "BATTERY_STATUS", "EKF_STATUS_REPORT", "VIBRATION")),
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

    def __init__(self, mav, vehicle: Vehicle, boot_s: float, epoch_us: float = VIRTUAL_EPOCH_US):
        """``epoch_us``: the Unix time (us) of the face's time 0, SYSTEM_TIME's clock."""
        self.mav = mav
        self.v = vehicle
        self.boot_s = boot_s
        self.epoch_us = epoch_us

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
        """Message ``msgid`` as the vehicle is now (KeyError for one it does not build)."""
        return _BUILDERS[msgid](self, msgid, now_s)

    def _heartbeat(self, msgid: int, now_s: float):
        return self.heartbeat()

    def _sys_status(self, msgid: int, now_s: float):
        v = self.v
        mav = self.mav
        b = v.battery
        return mav.sys_status_encode(SENSORS, SENSORS, SENSORS, 200, int(b.voltage_v * 1000), int(b.current_a * 100),
                                     b.remaining_pct(v.params["BATT_CAPACITY"]), 0, 0, 0, 0, 0, 0)

    def _gps_raw_int(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        lat, lon = int(round(s.lat_deg * 1e7)), int(round(s.lon_deg * 1e7))
        return mav.gps_raw_int_encode(int(now_s * 1e6), M.GPS_FIX_TYPE_3D_FIX, lat, lon, int(s.alt_m * 1000),
                                      100, 150, int(s.groundspeed_mps * 100), int(s.course_deg * 100) % 36000, 14)

    def _global_position_int(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        ms = self.boot_ms(now_s)
        lat, lon = int(round(s.lat_deg * 1e7)), int(round(s.lon_deg * 1e7))
        home = v.home
        return mav.global_position_int_encode(ms, lat, lon, int(s.alt_m * 1000), int((s.alt_m - home[2]) * 1000),
                                              int(s.vn_mps * 100), int(s.ve_mps * 100), int(s.vd_mps * 100),
                                              int(s.yaw_deg * 100) % 36000)

    def _local_position_ned(self, msgid: int, now_s: float):
        # from the EKF origin, where it air-started
        v = self.v
        s = v.state
        mav = self.mav
        ms = self.boot_ms(now_s)
        return mav.local_position_ned_encode(ms, s.north_m, s.east_m, -(s.alt_m - v.fdm.home[2]), s.vn_mps, s.ve_mps, s.vd_mps)

    def _attitude(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        ms = self.boot_ms(now_s)
        yaw = math.radians(s.yaw_deg)
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        return mav.attitude_encode(ms, math.radians(s.roll_deg), math.radians(s.pitch_deg), yaw, s.p_rad_s, s.q_rad_s, s.r_rad_s)

    def _vfr_hud(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        return mav.vfr_hud_encode(s.airspeed_mps, s.groundspeed_mps, int(round(s.yaw_deg)) % 360,
                                  int(round(100 * s.throttle)), s.alt_m, -s.vd_mps)

    def _home_position(self, msgid: int, now_s: float):
        return self.home_position(now_s)

    def _extended_sys_state(self, msgid: int, now_s: float):
        mav = self.mav
        return mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_IN_AIR)

    def _mission_current(self, msgid: int, now_s: float):
        v = self.v
        mav = self.mav
        n = len(v.missions[MISSION]) - 1  # home is not counted (ArduPlane: 0 with no mission)
        auto = v.mode is Mode.AUTO
        if n <= 0:
            state = M.MISSION_STATE_NO_MISSION
        elif auto:
            state = M.MISSION_STATE_ACTIVE
        else:  # ArduPlane: not started until it has flown past the first item, then paused
            state = M.MISSION_STATE_NOT_STARTED if v.current_seq <= 1 else M.MISSION_STATE_PAUSED
        return mav.mission_current_encode(v.current_seq, max(n, 0), state, int(auto))

    def _system_time(self, msgid: int, now_s: float):
        mav = self.mav
        ms = self.boot_ms(now_s)
        return mav.system_time_encode(int(self.epoch_us + now_s * 1e6), ms)

    def _autopilot_version(self, msgid: int, now_s: float):
        v = self.v
        mav = self.mav
        return mav.autopilot_version_encode(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, FLIGHT_CUSTOM_VERSION, [0] * 8,
                                            [0] * 8, 0, 0, v.sysid)

    def _nav_controller_output(self, msgid: int, now_s: float):
        ms = self.boot_ms(now_s)
        return self._nav_output(ms)

    def _ekf_status_report(self, msgid: int, now_s: float):
        mav = self.mav
        flags = (M.EKF_ATTITUDE | M.EKF_VELOCITY_HORIZ | M.EKF_VELOCITY_VERT | M.EKF_POS_HORIZ_REL | M.EKF_POS_HORIZ_ABS
                 | M.EKF_POS_VERT_ABS | M.EKF_PRED_POS_HORIZ_REL | M.EKF_PRED_POS_HORIZ_ABS)
        return mav.ekf_status_report_encode(flags, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def _rc_channels(self, msgid: int, now_s: float):
        # no RC receiver
        mav = self.mav
        ms = self.boot_ms(now_s)
        return mav.rc_channels_encode(ms, 0, *([_U16_NONE] * 18), 255)

    def _servo_output_raw(self, msgid: int, now_s: float):
        # ArduPlane's outputs: 1 aileron, 2 elevator, 3 throttle, 4 rudder
        v = self.v
        mav = self.mav
        c = v.controls
        pwm = [0] * 8
        if c is not None:
            pwm[:4] = [_pwm(c.aileron), _pwm(c.elevator), _pwm(c.throttle, lo=0.0), _pwm(c.rudder)]
        return mav.servo_output_raw_encode(int(now_s * 1e6) & 0xFFFFFFFF, 0, *pwm)

    def _battery_status(self, msgid: int, now_s: float):
        # the simulated pack, one cell voltage for the whole (as ArduPlane)
        v = self.v
        mav = self.mav
        b = v.battery
        return mav.battery_status_encode(0, M.MAV_BATTERY_FUNCTION_UNKNOWN, M.MAV_BATTERY_TYPE_UNKNOWN, 0x7FFF,
                                         [int(b.voltage_v * 1000)] + [_U16_NONE] * 9, int(b.current_a * 100),
                                         int(b.consumed_mah), int(b.consumed_wh * 36),
                                         b.remaining_pct(v.params["BATT_CAPACITY"]), 0, M.MAV_BATTERY_CHARGE_STATE_OK)

    def _wind(self, msgid: int, now_s: float):
        # the flight model flies in still air
        mav = self.mav
        return mav.wind_encode(0.0, 0.0, 0.0)

    def _ahrs(self, msgid: int, now_s: float):
        mav = self.mav
        return mav.ahrs_encode(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def _scaled_pressure(self, msgid: int, now_s: float):
        # SCALED_PRESSURE and SCALED_PRESSURE2: the same sensor twice
        s = self.v.state
        p_hpa, t_c, rho = _isa(s.alt_m)
        q_hpa = 0.5 * rho * s.airspeed_mps**2 / 100.0
        enc = self.mav.scaled_pressure_encode if msgid == _ID["SCALED_PRESSURE"] else self.mav.scaled_pressure2_encode
        return enc(self.boot_ms(now_s), p_hpa, q_hpa, int(round(t_c * 100)))

    def _airspeed(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        p_hpa, t_c, rho = _isa(s.alt_m)
        return mav.airspeed_encode(0, s.airspeed_mps, 0x7FFF, 0.5 * rho * s.airspeed_mps**2, M.AIRSPEED_SENSOR_USING)

    def _imu(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        ms = self.boot_ms(now_s)
        ax, ay, az = (int(round(1000 * g)) for g in v.fdm.load_factors())  # mG, specific force (level: z -1000)
        gx, gy, gz = (int(round(1000 * r)) for r in (s.p_rad_s, s.q_rad_s, s.r_rad_s))  # mrad/s
        if msgid == _ID["RAW_IMU"]:
            return mav.raw_imu_encode(int(now_s * 1e6), ax, ay, az, gx, gy, gz, 0, 0, 0)
        enc = mav.scaled_imu2_encode if msgid == _ID["SCALED_IMU2"] else mav.scaled_imu3_encode
        return enc(ms, ax, ay, az, gx, gy, gz, 0, 0, 0)

    def _meminfo(self, msgid: int, now_s: float):
        mav = self.mav
        return mav.meminfo_encode(0, 0xFFFF, 524288)

    def _power_status(self, msgid: int, now_s: float):
        mav = self.mav
        return mav.power_status_encode(5000, 0, 0)

    def _position_target_global_int(self, msgid: int, now_s: float):
        # the point it navigates to, as a GCS draws it
        v = self.v
        mav = self.mav
        ms = self.boot_ms(now_s)
        nav = v._nav
        tlat, tlon = v.fdm.global_of(*nav.target_ne)
        return mav.position_target_global_int_encode(ms, M.MAV_FRAME_GLOBAL, 0xFDF8, int(round(tlat * 1e7)),
                                                     int(round(tlon * 1e7)), nav.alt_m, 0, 0, 0, 0, 0, 0, 0, 0)

    def _ahrs2_or_simstate(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        lat, lon = int(round(s.lat_deg * 1e7)), int(round(s.lon_deg * 1e7))
        yaw = math.radians(s.yaw_deg)
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        if msgid == _ID["AHRS2"]:
            return mav.ahrs2_encode(math.radians(s.roll_deg), math.radians(s.pitch_deg), yaw, s.alt_m, lat, lon)
        ax, ay, az = (9.80665 * g for g in v.fdm.load_factors())
        return mav.simstate_encode(math.radians(s.roll_deg), math.radians(s.pitch_deg), yaw, ax, ay, az,
                                   s.p_rad_s, s.q_rad_s, s.r_rad_s, lat, lon)

    def _aoa_ssa(self, msgid: int, now_s: float):
        v = self.v
        s = v.state
        mav = self.mav
        return mav.aoa_ssa_encode(int(now_s * 1e6), v.fdm.alpha_deg(), math.degrees(s.beta_rad))

    def _vibration(self, msgid: int, now_s: float):
        # the flight model has no sensor noise
        mav = self.mav
        return mav.vibration_encode(int(now_s * 1e6), 0.0, 0.0, 0.0, 0, 0, 0)

    def _fence_status(self, msgid: int, now_s: float):
        v = self.v
        mav = self.mav
        return mav.fence_status_encode(int(bool(v.fence_breach)), v.fence_breaches & 0xFFFF,
                                       _FENCE_BREACH.get(v.fence_breach, M.FENCE_BREACH_NONE), v.fence_breach_ms & 0xFFFFFFFF)



# message id -> the Telemetry method that builds it
_BUILDERS = {
    _ID["HEARTBEAT"]: Telemetry._heartbeat,
    _ID["SYS_STATUS"]: Telemetry._sys_status,
    _ID["GPS_RAW_INT"]: Telemetry._gps_raw_int,
    _ID["GLOBAL_POSITION_INT"]: Telemetry._global_position_int,
    _ID["LOCAL_POSITION_NED"]: Telemetry._local_position_ned,
    _ID["ATTITUDE"]: Telemetry._attitude,
    _ID["VFR_HUD"]: Telemetry._vfr_hud,
    _ID["HOME_POSITION"]: Telemetry._home_position,
    _ID["EXTENDED_SYS_STATE"]: Telemetry._extended_sys_state,
    _ID["MISSION_CURRENT"]: Telemetry._mission_current,
    _ID["SYSTEM_TIME"]: Telemetry._system_time,
    _ID["AUTOPILOT_VERSION"]: Telemetry._autopilot_version,
    _ID["NAV_CONTROLLER_OUTPUT"]: Telemetry._nav_controller_output,
    _ID["EKF_STATUS_REPORT"]: Telemetry._ekf_status_report,
    _ID["RC_CHANNELS"]: Telemetry._rc_channels,
    _ID["SERVO_OUTPUT_RAW"]: Telemetry._servo_output_raw,
    _ID["BATTERY_STATUS"]: Telemetry._battery_status,
    _ID["WIND"]: Telemetry._wind,
    _ID["AHRS"]: Telemetry._ahrs,
    _ID["SCALED_PRESSURE"]: Telemetry._scaled_pressure,
    _ID["SCALED_PRESSURE2"]: Telemetry._scaled_pressure,
    _ID["AIRSPEED"]: Telemetry._airspeed,
    _ID["RAW_IMU"]: Telemetry._imu,
    _ID["SCALED_IMU2"]: Telemetry._imu,
    _ID["SCALED_IMU3"]: Telemetry._imu,
    _ID["MEMINFO"]: Telemetry._meminfo,
    _ID["POWER_STATUS"]: Telemetry._power_status,
    _ID["POSITION_TARGET_GLOBAL_INT"]: Telemetry._position_target_global_int,
    _ID["AHRS2"]: Telemetry._ahrs2_or_simstate,
    _ID["SIMSTATE"]: Telemetry._ahrs2_or_simstate,
    _ID["AOA_SSA"]: Telemetry._aoa_ssa,
    _ID["VIBRATION"]: Telemetry._vibration,
    _ID["FENCE_STATUS"]: Telemetry._fence_status,
}

_FENCE_BREACH = {"min altitude": M.FENCE_BREACH_MINALT, "max altitude": M.FENCE_BREACH_MAXALT,
                 "circle": M.FENCE_BREACH_BOUNDARY, "exclusion polygon": M.FENCE_BREACH_BOUNDARY,
                 "exclusion circle": M.FENCE_BREACH_BOUNDARY, "inclusion polygon": M.FENCE_BREACH_BOUNDARY,
                 "inclusion circle": M.FENCE_BREACH_BOUNDARY}
