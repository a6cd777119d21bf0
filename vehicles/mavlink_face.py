"""The vehicle's MAVLink face, ArduPlane-like, as a core without sockets or clock.

    face.receive(data, now_s)   # raw bytes from the link
    face.poll(now_s) -> [bytes] # frames to send: replies, retries and due telemetry

Identities: the vehicle's sysid, compid 1 (MAV_COMP_ID_AUTOPILOT1), MAV_TYPE_FIXED_WING,
MAV_AUTOPILOT_ARDUPILOTMEGA, ArduPlane custom modes, MAVLink 2. Supported: streamed
telemetry with SET_MESSAGE_INTERVAL and REQUEST_MESSAGE, COMMAND_LONG and COMMAND_INT
(every one answered by COMMAND_ACK; unknown ones MAV_RESULT_UNSUPPORTED), SET_MODE, guided
go-to by MISSION_ITEM_INT with current = 2, the mission protocol for missions, fences and
rally points (MISSION_START; upload with re-requests, download, clear, set-current, item reached; the
legacy MISSION_REQUEST / MISSION_ITEM too), and parameters. A corrupt or unknown frame is
dropped and counted.

Every command, mission item and parameter is checked (:mod:`vehicles.limits`) and refused
with the protocol's answer when a field is NaN, infinite or out of range. As a last line, a
handler that still raises is logged with the frame that caused it and counted
(``stats.errors``), and the vehicle flies on.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from disomp_mav.mavlink.framing import Framer
from disomp_mav.mavlink.ids import AUTOPILOT_COMPID, VIRTUAL_EPOCH_US

from .limits import alt_rel_ok, as_int, latlon_ok, params_ok
from .modes import Mode
from .vehicle import _RELATIVE_FRAMES, FENCE, MISSION, RALLY, MissionItem, Vehicle

__all__ = ["VehicleMavlink", "DEFAULT_RATES_HZ", "FaceStats"]

_log = logging.getLogger(__name__)

M = mavlink
COMPID = AUTOPILOT_COMPID
FORCE_DISARM_MAGIC = 21196
# The ArduPlane version emulated: its parameter names, messages and behaviour (docs/arduplane.md)
ARDUPLANE_VERSION = (4, 5, 7)
FLIGHT_SW_VERSION = (ARDUPLANE_VERSION[0] << 24) | (ARDUPLANE_VERSION[1] << 16) | (ARDUPLANE_VERSION[2] << 8) | 255  # official
BANNER = "ArduPlane V{}.{}.{} (disomp-mav)".format(*ARDUPLANE_VERSION)
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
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

DEFAULT_RATES_HZ = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 4.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
}

MAX_STREAM_HZ = 50.0      # ArduPlane's main loop rate: no stream goes faster
MIN_HEARTBEAT_HZ = 1.0    # a client may speed the heartbeat up, not slow or stop it
_MAV_CMDS = frozenset(M.enums["MAV_CMD"])
_ITEM_FRAMES = frozenset((M.MAV_FRAME_GLOBAL, M.MAV_FRAME_MISSION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT,
                          M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT))
# items whose x, y, z this vehicle never flies to (DO and condition commands, return to launch):
# their positions are not checked. Fence vertices and circles (5001-5004) and rally points (5100) are.
_NO_POSITION = frozenset(c for c in _MAV_CMDS if 93 <= c < 5000 or c == M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
# Items each list holds. A count above is refused with MAV_MISSION_NO_SPACE before any item is sent.
CAPACITY = {MISSION: 700, FENCE: 84, RALLY: 10}
# How ArduPilot stores a frame, and so returns it on download: the _INT frames as their float twins.
_STORED_FRAME = {M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT}
UPLOAD_TIMEOUT_S = 1.0       # an item not received for this long is asked for again
UPLOAD_GIVE_UP_S = 8.0       # and an upload that receives nothing for this long is cancelled (ArduPilot's figures)
_EPOCH_US = VIRTUAL_EPOCH_US  # virtual time 0 is 2026-01-01T00:00:00Z


@dataclass
class FaceStats:
    received: int = 0
    bad: int = 0       # corrupt frames (CRC, length)
    unknown: int = 0   # message ids this dialect does not know
    ignored: int = 0   # addressed to someone else
    sent: int = 0
    errors: int = 0    # frames whose handler raised (logged with the frame), and telemetry that could not be built


@dataclass
class _Upload:
    mission_type: int
    count: int
    peer: tuple[int, int]
    items: list = field(default_factory=list)
    last_s: float = 0.0          # the last request sent
    received_s: float = 0.0      # the last item received (or the count)


def _stored(item: MissionItem) -> MissionItem:
    return replace(item, frame=_STORED_FRAME.get(item.frame, item.frame), current=0)


def _result(ok: bool) -> int:
    return M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_FAILED


class VehicleMavlink:
    """MAVLink for one :class:`vehicles.vehicle.Vehicle`."""

    def __init__(self, vehicle: Vehicle, boot_s: float = 0.0):
        self.vehicle = vehicle
        self.mav = M.MAVLink(None, srcSystem=vehicle.sysid, srcComponent=COMPID)
        self._framer = Framer()
        self._handlers = {getattr(M, f"MAVLINK_MSG_ID_{name[4:].upper()}"): getattr(self, name)
                          for name in dir(self) if name.startswith("_on_")}
        self.stats = FaceStats()
        self._boot_s = boot_s
        self._rates = dict(DEFAULT_RATES_HZ)
        self._next_due = {msgid: boot_s for msgid in self._rates}
        self._next_stream = boot_s  # the soonest of _next_due
        self._queue: list[bytes] = []
        self._upload: _Upload | None = None
        self._last_seq_reported = -1
        self._text_id = 0
        self._statustext(M.MAV_SEVERITY_INFO, BANNER)

    # ------------------------------------------------------------------ plumbing

    def _send(self, msg) -> None:
        self._queue.append(msg.pack(self.mav))

    def _statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-byte chunks sharing an id when the text is longer."""
        data = text.encode("utf-8", errors="replace")
        if len(data) <= 50:
            return self._send(self.mav.statustext_encode(severity, data, 0, 0))
        self._text_id = self._text_id % 0xFFFF + 1
        for k in range(0, len(data) + 1, 50):  # the last chunk is shorter than 50: its NUL ends the text
            self._send(self.mav.statustext_encode(severity, data[k:k + 50], self._text_id, k // 50))

    def _mission_ack(self, peer: tuple[int, int], result: int, mission_type: int) -> None:
        self._send(self.mav.mission_ack_encode(peer[0], peer[1], result, mission_type))

    def _ack(self, command: int, result: int, peer: tuple[int, int]) -> None:
        self._send(self.mav.command_ack_encode(command, result, 0, 0, peer[0], peer[1]))

    def receive(self, data: bytes, now_s: float, datagram: bool = True) -> None:
        """Feed bytes from the link: one datagram (``datagram``), whose leftovers are dropped
        with it, so a corrupt length in one datagram never swallows the next; or a piece of
        a stream (TCP, serial), whose partial frame waits for the rest. Replies are queued
        for :meth:`poll`.

        Frames are split and CRC-checked by the shared :class:`Framer`; only the messages
        this face acts on are decoded, so the telemetry of other systems on a shared link
        costs a header read each.
        """
        fr_ = self._framer
        bad0, junk0 = fr_.dropped, fr_.junk_bytes
        frames = fr_.feed(data, datagram=datagram)
        self.stats.bad += fr_.dropped - bad0 + (1 if fr_.junk_bytes > junk0 else 0)
        me = self.vehicle.sysid
        for fr in frames:
            if not fr.known:
                self.stats.unknown += 1
                continue
            self.stats.received += 1
            ts, tc = fr.target()
            if ts not in (0, me) or tc not in (0, COMPID):
                self.stats.ignored += 1
                continue
            handler = self._handlers.get(fr.msgid)
            if handler is None:
                continue
            try:
                msg = self.mav.decode(bytearray(fr.raw))
            except M.MAVError:  # framed and CRC-checked, yet its fields do not decode
                self.stats.bad += 1
                continue
            try:
                handler(msg, now_s)
            except Exception:  # the last line: every input is checked before this
                self.stats.errors += 1
                _log.exception("vehicle %d: handler for %s raised on frame %s; frame dropped",
                               me, msg.get_type(), fr.raw.hex())

    def poll(self, now_s: float) -> list[bytes]:
        """Frames to send now: queued replies, mission re-requests, due telemetry."""
        v = self.vehicle
        up = self._upload
        if up is not None and now_s - up.received_s > UPLOAD_GIVE_UP_S:
            self._mission_ack(up.peer, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            if up.mission_type == MISSION:
                self._statustext(M.MAV_SEVERITY_WARNING, "Mission upload timeout")
            self._upload = None
        elif up is not None and now_s - up.last_s > UPLOAD_TIMEOUT_S:
            self._request_item(up, now_s)
        while v.reached:
            self._send(self.mav.mission_item_reached_encode(v.reached.pop(0)))
        while v.events:
            self._statustext(*v.events.pop(0))
        if v.current_seq != self._last_seq_reported:
            self._last_seq_reported = v.current_seq
            self._next_due[M.MAVLINK_MSG_ID_MISSION_CURRENT] = now_s
            self._next_stream = now_s
        if now_s >= self._next_stream:  # most flight-model steps send no telemetry at all
            soonest = float("inf")
            for msgid, rate in self._rates.items():
                if rate <= 0.0:
                    continue
                if now_s >= self._next_due[msgid]:
                    self._next_due[msgid] = max(self._next_due[msgid] + 1.0 / rate, now_s)
                    self._send_telemetry(msgid, now_s)
                soonest = min(soonest, self._next_due[msgid])
            self._next_stream = soonest
        out, self._queue = self._queue, []
        self.stats.sent += len(out)
        return out

    # ------------------------------------------------------------------ telemetry

    def _send_telemetry(self, msgid: int, now_s: float) -> None:
        try:
            self._send(self._telemetry(msgid, now_s))
        except Exception:  # a state the message cannot carry (an airframe gone NaN): the rest still goes
            self.stats.errors += 1
            _log.exception("vehicle %d: could not build message %d", self.vehicle.sysid, msgid)

    def _boot_ms(self, now_s: float) -> int:
        return int(max(0.0, now_s - self._boot_s) * 1000) & 0xFFFFFFFF

    def _heartbeat(self):
        v = self.vehicle
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if v.mode in (Mode.AUTO, Mode.GUIDED, Mode.RTL, Mode.LOITER):
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        if v.mode is Mode.AUTO:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        if v.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        status = M.MAV_STATE_ACTIVE if v.armed else M.MAV_STATE_STANDBY
        return self.mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(v.mode), status)

    def _telemetry(self, msgid: int, now_s: float):
        v, s = self.vehicle, self.vehicle.state
        ms = self._boot_ms(now_s)
        lat, lon = int(round(s.lat_deg * 1e7)), int(round(s.lon_deg * 1e7))
        home = v.home
        if msgid == M.MAVLINK_MSG_ID_HEARTBEAT:
            return self._heartbeat()
        if msgid == M.MAVLINK_MSG_ID_SYS_STATUS:
            return self.mav.sys_status_encode(SENSORS, SENSORS, SENSORS, 200, 12600, -1, 100, 0, 0, 0, 0, 0, 0)
        if msgid == M.MAVLINK_MSG_ID_GPS_RAW_INT:
            return self.mav.gps_raw_int_encode(int(now_s * 1e6), M.GPS_FIX_TYPE_3D_FIX, lat, lon, int(s.alt_m * 1000),
                                               100, 150, int(s.groundspeed_mps * 100), int(s.course_deg * 100) % 36000, 14)
        if msgid == M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return self.mav.global_position_int_encode(ms, lat, lon, int(s.alt_m * 1000), int((s.alt_m - home[2]) * 1000),
                                                       int(s.vn_mps * 100), int(s.ve_mps * 100), int(s.vd_mps * 100),
                                                       int(s.yaw_deg * 100) % 36000)
        if msgid == M.MAVLINK_MSG_ID_ATTITUDE:
            yaw = math.radians(s.yaw_deg)
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            return self.mav.attitude_encode(ms, math.radians(s.roll_deg), math.radians(s.pitch_deg), yaw,
                                            s.p_rad_s, s.q_rad_s, s.r_rad_s)
        if msgid == M.MAVLINK_MSG_ID_VFR_HUD:
            return self.mav.vfr_hud_encode(s.airspeed_mps, s.groundspeed_mps, int(round(s.yaw_deg)) % 360,
                                           int(round(100 * s.throttle)), s.alt_m, -s.vd_mps)
        if msgid == M.MAVLINK_MSG_ID_HOME_POSITION:
            return self.mav.home_position_encode(int(round(home[0] * 1e7)), int(round(home[1] * 1e7)), int(home[2] * 1000),
                                                 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(now_s * 1e6))
        if msgid == M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return self.mav.extended_sys_state_encode(M.MAV_VTOL_STATE_UNDEFINED, M.MAV_LANDED_STATE_IN_AIR)
        if msgid == M.MAVLINK_MSG_ID_MISSION_CURRENT:
            n = len(v.missions[MISSION])
            return self.mav.mission_current_encode(v.current_seq, n, M.MISSION_STATE_ACTIVE if v.mode is Mode.AUTO else M.MISSION_STATE_PAUSED,
                                                   1 if v.mode is Mode.AUTO else 0)
        if msgid == M.MAVLINK_MSG_ID_SYSTEM_TIME:
            return self.mav.system_time_encode(_EPOCH_US + int(now_s * 1e6), ms)
        if msgid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.mav.autopilot_version_encode(CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                     0, 0, v.sysid)
        raise KeyError(msgid)

    _ON_REQUEST = set(DEFAULT_RATES_HZ) | {M.MAVLINK_MSG_ID_AUTOPILOT_VERSION}

    # ------------------------------------------------------------------ commands

    def _on_command_long(self, msg, now_s):
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7],
                      None, (msg.get_srcSystem(), msg.get_srcComponent()), now_s)

    def _on_command_int(self, msg, now_s):
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.x / 1e7, msg.y / 1e7, msg.z],
                      msg.frame, (msg.get_srcSystem(), msg.get_srcComponent()), now_s)

    def _alt_amsl(self, alt: float, frame: int | None) -> float:
        relative = frame is None or frame in (M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        return alt + self.vehicle.home[2] if relative else alt

    def _command(self, command: int, p: list[float], frame: int | None, peer, now_s) -> None:
        v = self.vehicle
        denied = M.MAV_RESULT_DENIED  # supported, but a parameter is NaN, infinite or out of range
        if command == M.MAV_CMD_REQUEST_MESSAGE:
            msgid = as_int(p[0], 0, 0xFFFFFF)
            if msgid is None:
                return self._ack(command, denied, peer)
            if msgid not in self._ON_REQUEST:
                return self._ack(command, M.MAV_RESULT_UNSUPPORTED, peer)
            self._ack(command, M.MAV_RESULT_ACCEPTED, peer)
            return self._send_telemetry(msgid, now_s)
        if command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(command, M.MAV_RESULT_ACCEPTED, peer)
            return self._send_telemetry(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, now_s)
        if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid, interval_us = as_int(p[0], 0, 0xFFFFFF), p[1]
            if msgid is None or not math.isfinite(interval_us):
                return self._ack(command, denied, peer)
            if msgid not in self._ON_REQUEST:
                return self._ack(command, M.MAV_RESULT_UNSUPPORTED, peer)
            if interval_us == 0:
                rate = DEFAULT_RATES_HZ.get(msgid, 0.0)
            elif interval_us < 0:
                rate = 0.0
            else:
                rate = min(1e6 / interval_us, MAX_STREAM_HZ)
            if msgid == M.MAVLINK_MSG_ID_HEARTBEAT and rate < MIN_HEARTBEAT_HZ:
                return self._ack(command, denied, peer)  # the link's liveness is not a client's to switch off
            self._rates[msgid] = rate
            self._next_due[msgid] = now_s
            self._next_stream = now_s
            return self._ack(command, M.MAV_RESULT_ACCEPTED, peer)
        if command == M.MAV_CMD_DO_SET_MODE:
            base, custom = as_int(p[0], 0, 255), as_int(p[1], 0, 0xFFFFFFFF)
            if base is None or custom is None:
                return self._ack(command, denied, peer)
            ok = base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and v.set_mode(custom)
            return self._ack(command, _result(bool(ok)), peer)
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0) or not math.isfinite(p[1]):
                return self._ack(command, denied, peer)
            ok = v.arm(p[0] == 1.0, force=p[1] == FORCE_DISARM_MAGIC)
            return self._ack(command, _result(ok), peer)
        if command == M.MAV_CMD_DO_REPOSITION:
            flags = as_int(p[1], 0, 0xFF)
            lat, lon, alt = p[4], p[5], p[6]
            if flags is None or math.isinf(p[0]) or not latlon_ok(lat, lon) or (lat == 0 and lon == 0):
                return self._ack(command, denied, peer)
            alt_amsl = None
            if not math.isnan(alt):  # NaN: keep the altitude, as the command's spec has it
                alt_amsl = self._alt_amsl(alt, frame)
                if not alt_rel_ok(alt_amsl - v.home[2]):
                    return self._ack(command, denied, peer)
            if not flags & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE and v.mode is not Mode.GUIDED:
                return self._ack(command, M.MAV_RESULT_FAILED, peer)  # ArduPlane: only in GUIDED
            if p[0] > 0 and not v.set_speed(p[0]):
                return self._ack(command, denied, peer)
            v.goto(lat, lon, alt_amsl)
            return self._ack(command, M.MAV_RESULT_ACCEPTED, peer)
        if command == M.MAV_CMD_DO_CHANGE_SPEED:
            if not math.isfinite(p[1]):
                return self._ack(command, denied, peer)
            return self._ack(command, _result(v.set_speed(p[1])), peer)
        if command == M.MAV_CMD_MISSION_START:
            first = as_int(p[0], 0, 0xFFFF)
            if first is None:
                return self._ack(command, denied, peer)
            if first > 0 and not v.set_current(first):
                return self._ack(command, M.MAV_RESULT_FAILED, peer)
            return self._ack(command, _result(v.set_mode(Mode.AUTO)), peer)
        if command == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = as_int(p[0], 0, 0xFFFF)
            if seq is None:
                return self._ack(command, denied, peer)
            self._last_seq_reported = -1  # poll() reports MISSION_CURRENT
            return self._ack(command, _result(v.set_current(seq)), peer)
        return self._ack(command, M.MAV_RESULT_UNSUPPORTED, peer)

    def _on_set_mode(self, msg, now_s):
        if msg.target_system == self.vehicle.sysid and msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.vehicle.set_mode(msg.custom_mode)

    # ------------------------------------------------------------------ missions

    def _request_item(self, up: _Upload, now_s: float) -> None:
        up.last_s = now_s
        seq = len(up.items)
        self._send(self.mav.mission_request_int_encode(up.peer[0], up.peer[1], seq, up.mission_type))

    def _on_mission_count(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype not in (MISSION, FENCE, RALLY):
            return self._mission_ack(peer, M.MAV_MISSION_UNSUPPORTED, mtype)
        up = self._upload
        if up is not None and up.mission_type == mtype and up.peer != peer:
            return self._mission_ack(peer, M.MAV_MISSION_DENIED, mtype)  # one uploader at a time, as ArduPilot
        if msg.count > CAPACITY[mtype]:
            self._statustext(M.MAV_SEVERITY_WARNING, f"Only {CAPACITY[mtype]} items are supported")
            return self._mission_ack(peer, M.MAV_MISSION_NO_SPACE, mtype)
        if msg.count == 0:
            self.vehicle.set_mission(mtype, [])
            self._upload = None
            return self._mission_ack(peer, M.MAV_MISSION_ACCEPTED, mtype)
        self._upload = _Upload(mtype, msg.count, peer, received_s=now_s)
        self._request_item(self._upload, now_s)

    def _check_item(self, item: MissionItem) -> int:
        """MAV_MISSION_ACCEPTED, or the MAV_MISSION_RESULT that refuses ``item``."""
        if item.command not in _MAV_CMDS:
            return M.MAV_MISSION_UNSUPPORTED
        if item.frame not in _ITEM_FRAMES:
            return M.MAV_MISSION_UNSUPPORTED_FRAME
        bad = params_ok(item.command, (item.param1, item.param2, item.param3, item.param4))
        if bad is not None:
            return getattr(M, f"MAV_MISSION_INVALID_PARAM{bad}")
        if item.frame == M.MAV_FRAME_MISSION or item.command in _NO_POSITION:
            return M.MAV_MISSION_ACCEPTED  # no position: a DO command, or a NAV one flown where the vehicle is
        lat, lon = item.x / 1e7, item.y / 1e7
        if not abs(lat) <= 90.0:
            return M.MAV_MISSION_INVALID_PARAM5_X
        if not abs(lon) <= 180.0:
            return M.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(item.z):
            return M.MAV_MISSION_INVALID_PARAM7
        if item.mission_type == MISSION and item.seq == 0:
            return M.MAV_MISSION_ACCEPTED  # home: replaced by the vehicle's own
        if item.mission_type == FENCE:
            return M.MAV_MISSION_ACCEPTED  # a fence vertex or circle: z holds nothing
        relative_zero = item.z == 0 and item.frame in _RELATIVE_FRAMES  # "at the current altitude"
        if not relative_zero and not alt_rel_ok(self._alt_amsl(item.z, item.frame) - self.vehicle.home[2]):
            return M.MAV_MISSION_INVALID_PARAM7
        return M.MAV_MISSION_ACCEPTED

    def _take_item(self, item: MissionItem, peer, now_s) -> None:
        up = self._upload
        if up is None or item.mission_type != up.mission_type:
            return  # not uploading that: a stray or late duplicate, dropped
        if item.seq != len(up.items):  # a duplicate or a skip: said so; the re-request on timeout asks again
            return self._mission_ack(peer, M.MAV_MISSION_INVALID_SEQUENCE, item.mission_type)
        if peer != up.peer:
            return self._mission_ack(peer, M.MAV_MISSION_DENIED, item.mission_type)
        result = self._check_item(item)
        if result != M.MAV_MISSION_ACCEPTED:  # the upload ends; what the vehicle held stays
            self._upload = None
            return self._mission_ack(peer, result, item.mission_type)
        up.items.append(_stored(item))
        up.received_s = now_s
        if len(up.items) < up.count:
            return self._request_item(up, now_s)
        self.vehicle.set_mission(up.mission_type, up.items)
        self._upload = None
        self._mission_ack(peer, M.MAV_MISSION_ACCEPTED, item.mission_type)
        if item.mission_type == MISSION:
            self._statustext(M.MAV_SEVERITY_INFO, "Flight plan received")

    def _goto_item(self, item: MissionItem, peer) -> None:
        """A guided go-to (current = 2), checked as a mission item is."""
        result = self._check_item(replace(item, seq=1))
        if result == M.MAV_MISSION_ACCEPTED and item.frame == M.MAV_FRAME_MISSION:
            result = M.MAV_MISSION_UNSUPPORTED_FRAME
        if result == M.MAV_MISSION_ACCEPTED:
            self.vehicle.goto(item.x / 1e7, item.y / 1e7, self._alt_amsl(item.z, item.frame))
        self._send(self.mav.mission_ack_encode(peer[0], peer[1], result, item.mission_type))

    def _on_mission_item_int(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        item = MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, msg.param1, msg.param2,
                           msg.param3, msg.param4, msg.x, msg.y, msg.z, getattr(msg, "mission_type", MISSION))
        if msg.current == 2:  # guided go-to, as ArduPlane
            return self._goto_item(item, peer)
        self._take_item(item, peer, now_s)

    def _on_mission_item(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        x, y = (int(round(c * 1e7)) if abs(c) <= 1000.0 else 2**31 - 1 for c in (msg.x, msg.y))  # NaN and inf: out of range
        item = MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue, msg.param1, msg.param2,
                           msg.param3, msg.param4, x, y, msg.z, getattr(msg, "mission_type", MISSION))
        if msg.current == 2:
            return self._goto_item(item, peer)
        self._take_item(item, peer, now_s)

    def _uploading(self, mtype: int) -> bool:
        return self._upload is not None and self._upload.mission_type == mtype

    def _count(self, mtype: int) -> int:
        """Items a download gets: a mission always has its home item, as in ArduPilot."""
        n = len(self.vehicle.missions.get(mtype, []))
        return max(n, 1) if mtype == MISSION else n

    def _on_mission_request_list(self, msg, now_s):
        mtype = getattr(msg, "mission_type", MISSION)
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._uploading(mtype):
            return self._mission_ack(peer, M.MAV_MISSION_DENIED, mtype)  # no download during an upload
        self._send(self.mav.mission_count_encode(peer[0], peer[1], self._count(mtype), mtype))

    def _item_for(self, msg) -> tuple[MissionItem, int] | None:
        """The stored item a download asks for, and its current flag; home in item 0, as ArduPilot."""
        mtype = getattr(msg, "mission_type", MISSION)
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._uploading(mtype):
            self._mission_ack(peer, M.MAV_MISSION_DENIED, mtype)
            return None
        items = self.vehicle.missions.get(mtype, [])
        if mtype == MISSION and msg.seq == 0 and not items:
            items = [MissionItem(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 0, 0, 0.0)]
        if not 0 <= msg.seq < len(items):
            if mtype == MISSION:  # ArduPilot tells the client how many there are
                self._send(self.mav.mission_count_encode(peer[0], peer[1], self._count(mtype), mtype))
                self._mission_ack(peer, M.MAV_MISSION_ERROR, mtype)
            else:
                self._mission_ack(peer, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return None
        it = replace(items[msg.seq], autocontinue=1)  # ArduPilot stores no autocontinue: every item continues
        if mtype != MISSION:
            return it, 0
        if it.seq == 0:
            lat, lon, alt = self.vehicle.home
            it = replace(it, frame=M.MAV_FRAME_GLOBAL, command=M.MAV_CMD_NAV_WAYPOINT, param1=0.0, param2=0.0, param3=0.0,
                         param4=0.0, x=int(round(lat * 1e7)), y=int(round(lon * 1e7)), z=alt)
        return it, int(it.seq == self.vehicle.current_seq)

    def _on_mission_request_int(self, msg, now_s):
        got = self._item_for(msg)
        if got is not None:
            it, current = got
            self._send(self.mav.mission_item_int_encode(msg.get_srcSystem(), msg.get_srcComponent(), it.seq, it.frame, it.command,
                                                        current, it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                        it.x, it.y, it.z, it.mission_type))

    def _on_mission_request(self, msg, now_s):
        got = self._item_for(msg)
        if got is not None:
            it, current = got
            self._send(self.mav.mission_item_encode(msg.get_srcSystem(), msg.get_srcComponent(), it.seq, it.frame, it.command,
                                                    current, it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                                                    it.x / 1e7, it.y / 1e7, it.z, it.mission_type))

    def _on_mission_clear_all(self, msg, now_s):
        mtype = getattr(msg, "mission_type", MISSION)
        if self._upload is not None and mtype in (self._upload.mission_type, M.MAV_MISSION_TYPE_ALL):
            return self._mission_ack((msg.get_srcSystem(), msg.get_srcComponent()), M.MAV_MISSION_ERROR, mtype)
        if mtype == M.MAV_MISSION_TYPE_ALL:
            for t in (MISSION, FENCE, RALLY):
                self.vehicle.set_mission(t, [])
        elif mtype in (MISSION, FENCE, RALLY):
            self.vehicle.set_mission(mtype, [])
        self._send(self.mav.mission_ack_encode(msg.get_srcSystem(), msg.get_srcComponent(), M.MAV_MISSION_ACCEPTED, mtype))

    def _on_mission_set_current(self, msg, now_s):
        self.vehicle.set_current(msg.seq)
        self._last_seq_reported = -1  # poll() reports MISSION_CURRENT

    # ------------------------------------------------------------------ parameters

    def _param_value(self, name: str):
        names = self.vehicle.params.names()
        return self.mav.param_value_encode(name.encode(), self.vehicle.params[name], M.MAV_PARAM_TYPE_REAL32,
                                           len(names), names.index(name))

    def _on_param_request_list(self, msg, now_s):
        for name in self.vehicle.params.names():
            self._send(self._param_value(name))

    def _on_param_request_read(self, msg, now_s):
        names = self.vehicle.params.names()
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._send(self._param_value(names[msg.param_index]))
        elif name in names:
            self._send(self._param_value(name))

    def _on_param_set(self, msg, now_s):
        name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        if name not in self.vehicle.params.names():
            return
        self.vehicle.params.set(name, msg.param_value)
        self._send(self._param_value(name))  # the value now held: the new one, or the old if refused
