"""The vehicle's MAVLink face, as ArduPlane 4.8's clients know it, as a core without sockets or clock.

    face.receive(data, now_s)   # raw bytes from the link
    face.poll(now_s) -> [bytes] # frames to send: replies, retries and due telemetry

Identities: the vehicle's sysid, compid 1 (MAV_COMP_ID_AUTOPILOT1), MAV_TYPE_FIXED_WING,
MAV_AUTOPILOT_ARDUPILOTMEGA, ArduPlane custom modes, MAVLink 2. Supported: telemetry in
ArduPlane's stream groups (the MAV1_ parameters, REQUEST_DATA_STREAM) and per message
(SET_MESSAGE_INTERVAL, GET_MESSAGE_INTERVAL, REQUEST_MESSAGE), COMMAND_LONG and COMMAND_INT
(every one answered by COMMAND_ACK with ArduPlane's result), SET_MODE, the mission protocol
(:mod:`vehicles.mission_protocol`), parameters (ArduPlane 4.8's names and types, or 4.5's
with ``param_names="4.5"``, :mod:`vehicles.params`; PARAM_ERROR for an unknown name), FTP
(refused: no files), TIMESYNC and STATUSTEXT.
docs/arduplane.md lists what matches ArduPlane and what does not.

Who may command: anyone by default, as ArduPlane (so MAVSDK, sysid 245, and MAVProxy scripts
with any sysid work out of the box); with MAV_OPTIONS bit 0 (what ``disomp sitl`` gives its
own vehicles), only the ground stations (MAV_GCS_SYSID, up to MAV_GCS_SYSID_HI when that is
above it) and the vehicle's own system (its planner) are heard, and frames
from any other sysid are dropped and counted by sysid (``stats.refused_sysids``), as ArduPilot
drops them. Telemetry goes to every client the link reaches. MAVLink 2 signing is the real
protection.

Every command and mission item is checked (:mod:`vehicles.limits`) and refused with the
protocol's answer when a field is NaN, infinite or out of range; a parameter is held as
ArduPlane holds it and flown within the vehicle's range (:mod:`vehicles.params`). As a last line, a
handler that still raises is logged with the frame that caused it and counted
(``stats.errors``), and the vehicle flies on. A corrupt or unknown frame is dropped and counted.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from disomp_mav.mavlink.framing import Framer, pack
from disomp_mav.mavlink.ids import AUTOPILOT_COMPID, VIRTUAL_EPOCH_US
from disomp_mav.mavlink.signing import SigningState, Verdict, timestamp_at

from .limits import alt_rel_ok, as_int, latlon_ok
from .messages import (BANNER, BUILT, CAPABILITIES, FLIGHT_SW_VERSION, HEARTBEAT_HZ, STREAM_IDS, STREAM_MESSAGES,
                       TIMESYNC_EVERY_S, Telemetry)
from .params import MAV_OPTIONS_ENFORCE, NAMES_45, TYPES_45
from .mission_protocol import CAPACITY, UPLOAD_GIVE_UP_S, UPLOAD_TIMEOUT_S, MissionProtocol
from .modes import ARDUPLANE_MODES, Mode
from .vehicle import _RELATIVE_FRAMES, Vehicle

__all__ = ["VehicleMavlink", "FaceStats", "BANNER", "CAPABILITIES", "CAPACITY", "FLIGHT_SW_VERSION",
           "UPLOAD_TIMEOUT_S", "UPLOAD_GIVE_UP_S", "MAX_STREAM_HZ", "MIN_HEARTBEAT_HZ"]

_log = logging.getLogger(__name__)

M = mavlink
COMPID = AUTOPILOT_COMPID
FORCE_DISARM_MAGIC = 21196
MAX_STREAM_HZ = 50.0      # ArduPlane's main loop rate: no stream goes faster
MIN_HEARTBEAT_HZ = 1.0    # a client may speed the heartbeat up, not slow or stop it
_POSITION_FRAMES = frozenset((M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                              M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT, M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT))
MAX_HOME_MOVE_M = 100_000.0   # DO_SET_HOME farther than this from the vehicle fails (ArduPilot: too far from the EKF origin)
MAX_HOME_MOVE_ALT_M = 5000.0  # or this far above or below the current home
_ALWAYS_HEARD = frozenset((M.MAVLINK_MSG_ID_RADIO_STATUS, M.MAVLINK_MSG_ID_RADIO))  # ArduPilot's exceptions
# MAVLink FTP opcodes: acknowledged (terminate session, reset sessions), those naming a path,
# those needing an open session; the reply opcodes and error codes
_FTP_ACKED = frozenset((0, 1, 2))
_FTP_PATH_OPS = frozenset((3, 4, 6, 8, 9, 10, 11, 12, 13, 14, 16))
_FTP_SESSION_OPS = frozenset((5, 7, 15))
_FTP_ACK, _FTP_NAK = 128, 129
_FTP_INVALID_SESSION, _FTP_UNKNOWN_COMMAND, _FTP_FILE_NOT_FOUND = 4, 7, 10
# ArduPlane refuses these with FAILED in flight: calibrating the sensors, taking off again
_FAILED_IN_THE_AIR = frozenset((M.MAV_CMD_PREFLIGHT_CALIBRATION, M.MAV_CMD_NAV_TAKEOFF))
_GROUP_OF = {msgid: group for group, ids in STREAM_MESSAGES.items() for msgid in ids}
_ON_REQUEST = BUILT - {M.MAVLINK_MSG_ID_TIMESYNC}
# the messages the scheduler streams: every group's, and the heartbeat
_STREAMED = tuple([M.MAVLINK_MSG_ID_HEARTBEAT] + [m for ids in STREAM_MESSAGES.values() for m in ids])


@dataclass
class FaceStats:
    received: int = 0
    bad: int = 0       # corrupt frames (CRC, length)
    unknown: int = 0   # message ids this dialect does not know
    ignored: int = 0   # addressed to someone else
    refused: int = 0   # from a sysid that may not command it (MAV_OPTIONS)
    unsigned: int = 0  # signing on: unsigned frames dropped
    bad_signature: int = 0
    replays: int = 0   # signing on: a timestamp not later than its stream's, or a new stream over a minute old
    sent: int = 0
    errors: int = 0    # frames whose handler raised (logged with the frame), and telemetry that could not be built
    refused_sysids: Counter = field(default_factory=Counter)


def _result(ok: bool) -> int:
    return M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_FAILED


class VehicleMavlink(MissionProtocol):
    """MAVLink for one :class:`vehicles.vehicle.Vehicle`."""

    def __init__(self, vehicle: Vehicle, boot_s: float = 0.0, signing_key: bytes | None = None,
                 epoch_us: float = VIRTUAL_EPOCH_US, param_names: str = "4.8"):
        """``signing_key`` (32 bytes) turns MAVLink 2 signing on; ``epoch_us`` is the
        Unix time (us) the face's time 0 is, for the signing timestamps and SYSTEM_TIME (a
        realtime driver gives the wall clock's, as ArduPilot's clock is GPS time);
        ``param_names`` "4.5" presents ArduPlane 4.5's parameter names (``NAMES_45``)."""
        if param_names not in ("4.8", "4.5"):
            raise ValueError(f"param_names: {param_names!r} is neither 4.8 nor 4.5")
        self.vehicle = vehicle
        self._names = NAMES_45 if param_names == "4.5" else {}
        self._from_shown = {shown: name for name, shown in self._names.items() if shown}
        self._types = TYPES_45 if param_names == "4.5" else {}
        self.mav = M.MAVLink(None, srcSystem=vehicle.sysid, srcComponent=COMPID)
        self._rx = M.MAVLink(None)  # decodes; signatures are checked by self.signing, before
        self.epoch_us = epoch_us
        self.signing: SigningState | None = None
        if signing_key is not None:
            self._set_signing(signing_key, timestamp_at(epoch_us + boot_s * 1e6))
        self.telemetry = Telemetry(self.mav, vehicle, boot_s, epoch_us)
        self._framer = Framer()
        self._handlers = {getattr(M, f"MAVLINK_MSG_ID_{name[4:].upper()}"): getattr(self, name)
                          for name in dir(self) if name.startswith("_on_")}
        self.stats = FaceStats()
        self._boot_s = boot_s
        self._overrides: dict[int, float] = {M.MAVLINK_MSG_ID_HEARTBEAT: HEARTBEAT_HZ}  # SET_MESSAGE_INTERVAL, Hz
        self._streamed = set(_STREAMED)  # and what SET_MESSAGE_INTERVAL adds
        self._next_due = {msgid: boot_s for msgid in _STREAMED}
        self._refresh_rates()
        self._next_timesync = boot_s
        self._queue: list[bytes] = []
        self._upload = None
        self._last_seq_reported = -1
        self._home_sent = vehicle.home
        self._text_id = 0
        self._statustext(M.MAV_SEVERITY_INFO, BANNER)

    # ------------------------------------------------------------------ plumbing

    def _send(self, msg) -> None:
        sg = self.signing
        if sg is None:
            return self._queue.append(pack(msg, self.mav))
        self.mav.signing.timestamp = sg.timestamp
        self._queue.append(pack(msg, self.mav))
        sg.timestamp = self.mav.signing.timestamp  # one more per frame signed

    def _set_signing(self, key: bytes | None, timestamp: int = 0) -> None:
        """Sign with ``key`` from now on, or stop signing (None)."""
        if key is None:
            self.signing = None
            self.mav.signing.secret_key = None
            self.mav.signing.sign_outgoing = False
            return
        old = self.signing.timestamp if self.signing else 0
        self.signing = SigningState(key, link_id=0, timestamp=max(timestamp, old))
        self.mav.signing.secret_key = key
        self.mav.signing.link_id = 0
        self.mav.signing.sign_outgoing = True

    def _statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-byte chunks sharing an id when the text is longer."""
        data = text.encode("utf-8", errors="replace")
        if len(data) <= 50:
            return self._send(self.mav.statustext_encode(severity, data, 0, 0))
        self._text_id = self._text_id % 0xFFFF + 1
        for k in range(0, len(data) + 1, 50):  # the last chunk is shorter than 50: its NUL ends the text
            self._send(self.mav.statustext_encode(severity, data[k:k + 50], self._text_id, k // 50))

    def _ack(self, command: int, result: int, peer: tuple[int, int]) -> None:
        self._send(self.mav.command_ack_encode(command, result, 0, 0, peer[0], peer[1]))

    def _heard(self, sysid: int, msgid: int) -> bool:
        """ArduPilot's GCS check: with MAV_OPTIONS bit 0, only its own system and the ground
        stations (MAV_GCS_SYSID, or MAV_GCS_SYSID up to MAV_GCS_SYSID_HI when that is above it)."""
        p = self.vehicle.params
        if not int(p.held("MAV_OPTIONS")) & MAV_OPTIONS_ENFORCE or sysid == self.vehicle.sysid or msgid in _ALWAYS_HEARD:
            return True
        lo, hi = p["MAV_GCS_SYSID"], p["MAV_GCS_SYSID_HI"]
        return sysid == lo or lo <= sysid <= hi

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
            if self.signing is not None and not self._signed_ok(fr):
                continue
            if not self._heard(fr.sysid, fr.msgid):
                self.stats.refused += 1
                self.stats.refused_sysids[fr.sysid] += 1
                continue
            try:
                msg = self._rx.decode(bytearray(fr.raw))
            except M.MAVError:  # framed and CRC-checked, yet its fields do not decode
                self.stats.bad += 1
                continue
            try:
                handler(msg, now_s)
            except Exception:  # the last line: every input is checked before this
                self.stats.errors += 1
                _log.exception("vehicle %d: handler for %s raised on frame %s; frame dropped",
                               me, msg.get_type(), fr.raw.hex())

    def _signed_ok(self, fr) -> bool:
        """With signing on: a rightly signed frame, not a replay; or RADIO_STATUS / RADIO,
        which ArduPilot takes unsigned."""
        verdict = self.signing.check(fr.raw, fr.signed, fr.sysid, fr.compid)
        if verdict == Verdict.OK:
            return True
        if verdict == Verdict.UNSIGNED and fr.msgid in _ALWAYS_HEARD:
            return True
        if verdict == Verdict.UNSIGNED:
            self.stats.unsigned += 1
        elif verdict == Verdict.BAD_SIGNATURE:
            self.stats.bad_signature += 1
        else:
            self.stats.replays += 1
        return False

    def _on_setup_signing(self, msg, now_s):
        """SETUP_SIGNING from the ground station (signed, once signing is on): the new key;
        an all-zero key with timestamp 0 turns signing off, as in ArduPilot. A timestamp the
        frames' 48-bit field cannot carry is refused (counted ``bad``): every frame signed
        after it would go out wrapped, a replay to its receivers."""
        if msg.target_system != self.vehicle.sysid:
            return
        if msg.initial_timestamp >= 1 << 48:
            self.stats.bad += 1
            return
        key = bytes(msg.secret_key)
        if not any(key) and msg.initial_timestamp == 0:
            return self._set_signing(None)
        self._set_signing(key, max(msg.initial_timestamp, timestamp_at(self.epoch_us + now_s * 1e6)))

    def poll(self, now_s: float) -> list[bytes]:
        """Frames to send now: queued replies, mission re-requests, STATUSTEXT, due telemetry."""
        v = self.vehicle
        if self.signing is not None:
            self.signing.advance(timestamp_at(self.epoch_us + now_s * 1e6))
        self._mission_poll(now_s)
        while v.events:
            self._statustext(*v.events.pop(0))
        if v.home != self._home_sent:  # ArduPilot tells its clients at once when home moves
            self._home_sent = v.home
            self._send_telemetry(M.MAVLINK_MSG_ID_HOME_POSITION, now_s)
        if v.current_seq != self._last_seq_reported:
            self._last_seq_reported = v.current_seq
            self._next_due[M.MAVLINK_MSG_ID_MISSION_CURRENT] = now_s
            self._next_stream = now_s
        if now_s >= self._next_timesync:
            self._next_timesync = now_s + TIMESYNC_EVERY_S
            self._send(self.telemetry.timesync_request(now_s))
        if now_s >= self._next_stream:  # most flight-model steps send no telemetry at all
            soonest = float("inf")
            for msgid, rate in self._rates.items():
                if now_s >= self._next_due[msgid]:
                    self._next_due[msgid] = max(self._next_due[msgid] + 1.0 / rate, now_s)
                    if msgid != M.MAVLINK_MSG_ID_FENCE_STATUS or v.params["FENCE_ENABLE"]:
                        self._send_telemetry(msgid, now_s)
                soonest = min(soonest, self._next_due[msgid])
            self._next_stream = soonest
        out, self._queue = self._queue, []
        self.stats.sent += len(out)
        return out

    # ------------------------------------------------------------------ telemetry

    def _group_rate(self, msgid: int) -> float:
        group = _GROUP_OF.get(msgid)
        return float(self.vehicle.params[f"MAV1_{group}"]) if group else 0.0

    def rate_hz(self, msgid: int) -> float:
        """The rate ``msgid`` streams at: its SET_MESSAGE_INTERVAL, else its group's MAV1_ rate."""
        return self._overrides.get(msgid, self._group_rate(msgid))

    def _refresh_rates(self) -> None:
        """The streamed messages and their rates, after a parameter or an interval changed."""
        self._rates = {m: min(self.rate_hz(m), MAX_STREAM_HZ) for m in self._streamed if self.rate_hz(m) > 0.0}
        self._next_stream = min(self._next_due.get(m, 0.0) for m in self._rates) if self._rates else float("inf")

    def _send_telemetry(self, msgid: int, now_s: float) -> None:
        try:
            self._send(self.telemetry.build(msgid, now_s))
        except Exception:  # a state the message cannot carry (an airframe gone NaN): the rest still goes
            self.stats.errors += 1
            _log.exception("vehicle %d: could not build message %d", self.vehicle.sysid, msgid)

    def _on_request_data_stream(self, msg, now_s):
        """ArduPilot's way: the rate goes into the group's MAV1_ parameter (ALL: every group);
        start_stop 0 stops it; no answer is sent."""
        if msg.start_stop not in (0, 1):
            return
        rate = msg.req_message_rate if msg.start_stop == 1 else 0
        if msg.req_stream_id == M.MAV_DATA_STREAM_ALL:
            groups = list(STREAM_MESSAGES)
        elif msg.req_stream_id in STREAM_IDS:
            groups = [STREAM_IDS[msg.req_stream_id]]
        else:
            return
        for g in groups:
            if self.vehicle.params.set(f"MAV1_{g}", min(rate, 50)):
                self._restart_group(g, now_s)
        self._refresh_rates()

    def _restart_group(self, group: str, now_s: float) -> None:
        """A group's new rate: its messages lose their own intervals and are sent from now on."""
        for m in STREAM_MESSAGES[group]:
            self._overrides.pop(m, None)
            self._next_due[m] = min(self._next_due.get(m, now_s), now_s)

    def _on_timesync(self, msg, now_s):
        if msg.tc1 == 0:  # a request: answered with our clock, as ArduPilot does
            self._send(self.mav.timesync_encode(int(now_s * 1e9), msg.ts1))

    # ------------------------------------------------------------------ commands

    def _on_command_long(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.command == M.MAV_CMD_DO_REPOSITION:  # ArduPlane takes it only as COMMAND_INT
            return self._ack(msg.command, M.MAV_RESULT_UNSUPPORTED, peer)
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7],
                      M.MAV_FRAME_GLOBAL, peer, now_s)

    def _on_command_int(self, msg, now_s):
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.x / 1e7, msg.y / 1e7, msg.z],
                      msg.frame, (msg.get_srcSystem(), msg.get_srcComponent()), now_s)

    def _alt_amsl(self, alt: float, frame: int | None) -> float:
        """Altitude AMSL of ``alt`` in ``frame``; terrain frames are relative to home, the
        simulated ground being flat at home's altitude."""
        return alt + self.vehicle.home[2] if frame in _RELATIVE_FRAMES else alt

    def _set_mode(self, base: int, custom: int) -> int:
        """DO_SET_MODE and SET_MODE, as ArduPilot's _set_mode_common answers them."""
        if not base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_DENIED
        if custom not in ARDUPLANE_MODES:
            self._statustext(M.MAV_SEVERITY_WARNING, f"No such mode {custom}")
            return M.MAV_RESULT_FAILED
        if not self.vehicle.set_mode(custom):
            self._statustext(M.MAV_SEVERITY_WARNING, f"Mode {ARDUPLANE_MODES[custom]} is not flown by this vehicle")
            return M.MAV_RESULT_FAILED
        return M.MAV_RESULT_ACCEPTED

    def _command(self, command: int, p: list[float], frame: int, peer, now_s) -> None:
        v = self.vehicle
        denied = M.MAV_RESULT_DENIED  # supported, but a parameter is NaN, infinite or out of range
        ack = self._ack
        if command == M.MAV_CMD_REQUEST_MESSAGE:
            msgid = as_int(p[0], 0, 0xFFFFFF)
            if msgid is None:
                return ack(command, denied, peer)
            if msgid not in _ON_REQUEST:
                return ack(command, M.MAV_RESULT_FAILED, peer)  # ArduPilot: FAILED for an id it does not send
            ack(command, M.MAV_RESULT_ACCEPTED, peer)
            return self._send_telemetry(msgid, now_s)
        if command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            if p[0] != 1:
                return ack(command, denied, peer)
            ack(command, M.MAV_RESULT_ACCEPTED, peer)
            return self._send_telemetry(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, now_s)
        if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid, interval_us = as_int(p[0], 0, 0xFFFFFF), p[1]
            if msgid is None or not math.isfinite(interval_us):
                return ack(command, denied, peer)
            if msgid not in _STREAMED and msgid not in _ON_REQUEST:
                return ack(command, denied, peer)  # ArduPlane: DENIED for an id it does not send
            if interval_us == 0:  # back to the default: its group's rate
                rate = HEARTBEAT_HZ if msgid == M.MAVLINK_MSG_ID_HEARTBEAT else self._group_rate(msgid)
            elif interval_us == -1:
                rate = 0.0
            elif interval_us < 1000:  # ArduPilot: any other value below 1 ms is 1 ms, as fast as it can
                rate = MAX_STREAM_HZ
            else:
                rate = 1e6 / min(interval_us, 60e6)
            if msgid == M.MAVLINK_MSG_ID_HEARTBEAT and rate < MIN_HEARTBEAT_HZ:
                return ack(command, denied, peer)  # the link's liveness is not a client's to switch off
            self._streamed.add(msgid)
            self._overrides[msgid] = rate
            self._next_due[msgid] = now_s
            self._refresh_rates()
            return ack(command, M.MAV_RESULT_ACCEPTED, peer)
        if command == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            msgid = as_int(p[0], 0, 0xFFFF)
            if msgid is None or (msgid not in _STREAMED and msgid not in _ON_REQUEST):
                self._send(self.mav.message_interval_encode(msgid or 0, 0))
                return ack(command, M.MAV_RESULT_FAILED, peer)
            rate = min(self.rate_hz(msgid), MAX_STREAM_HZ)
            self._send(self.mav.message_interval_encode(msgid, int(round(1e6 / rate)) if rate > 0 else -1))
            return ack(command, M.MAV_RESULT_ACCEPTED, peer)
        if command == M.MAV_CMD_DO_SET_MODE:
            base, custom = as_int(p[0], 0, 255), as_int(p[1], 0, 0xFFFFFFFF)
            if base is None or custom is None:
                return ack(command, denied, peer)
            return ack(command, self._set_mode(base, custom), peer)
        if command == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ack(command, _result(v.set_mode(Mode.RTL)), peer)
        if command == M.MAV_CMD_NAV_LOITER_UNLIM:
            return ack(command, _result(v.set_mode(Mode.LOITER)), peer)
        if command == M.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):
                return ack(command, M.MAV_RESULT_UNSUPPORTED, peer)  # ArduPilot: neither arm nor disarm
            return ack(command, _result(v.arm(p[0] == 1.0, force=p[1] == FORCE_DISARM_MAGIC)), peer)
        if command == M.MAV_CMD_DO_REPOSITION:
            return ack(command, self._reposition(p, frame), peer)
        if command == M.MAV_CMD_DO_CHANGE_SPEED:
            return ack(command, self._change_speed(p), peer)
        if command == M.MAV_CMD_DO_SET_HOME:
            return ack(command, self._set_home(p, frame), peer)
        if command == M.MAV_CMD_GET_HOME_POSITION:
            ack(command, M.MAV_RESULT_ACCEPTED, peer)
            return self._send_telemetry(M.MAVLINK_MSG_ID_HOME_POSITION, now_s)
        if command == M.MAV_CMD_MISSION_START:
            if p[0] != 0 or p[1] != 0:  # ArduPlane flies the whole mission: no first and last item
                return ack(command, denied, peer)
            v.set_mode(Mode.AUTO)  # with no mission, complete at once: RTL; ArduPlane still accepts
            return ack(command, M.MAV_RESULT_ACCEPTED, peer)
        if command == M.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = as_int(p[0], 0, 0xFFFF)
            if seq is None:
                return ack(command, denied, peer)
            self._last_seq_reported = -1  # poll() reports MISSION_CURRENT
            return ack(command, M.MAV_RESULT_ACCEPTED if v.set_current(seq) else denied, peer)  # none such: DENIED
        if command in _FAILED_IN_THE_AIR:  # ArduPlane: FAILED while flying, which this vehicle always is
            return ack(command, M.MAV_RESULT_FAILED, peer)
        return ack(command, M.MAV_RESULT_UNSUPPORTED, peer)

    def _reposition(self, p: list[float], frame: int) -> int:
        """DO_REPOSITION (COMMAND_INT), ArduPlane's checks in its order; then the limits of this vehicle."""
        v = self.vehicle
        flags = as_int(p[1], 0, 0xFF)
        lat, lon, alt = p[4], p[5], p[6]
        if flags is None or math.isinf(p[0]) or math.isinf(p[2]) or not latlon_ok(lat, lon) or (lat == 0 and lon == 0):
            return M.MAV_RESULT_DENIED
        if frame not in _POSITION_FRAMES:
            return M.MAV_RESULT_DENIED
        alt_amsl = None
        if not math.isnan(alt):  # NaN: keep the altitude, as the command's spec has it
            alt_amsl = self._alt_amsl(alt, frame)
            if not alt_rel_ok(alt_amsl - v.home[2]):
                return M.MAV_RESULT_DENIED
        if not flags & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE and v.mode is not Mode.GUIDED:
            return M.MAV_RESULT_FAILED  # ArduPlane: only in GUIDED, unless asked to change mode
        if p[0] > 0 and not v.set_speed(p[0]):
            return M.MAV_RESULT_DENIED
        radius = p[2] if p[2] > 0 else 0.0  # > 0: the loiter radius; param4 != 0: counter-clockwise
        if radius and not math.isnan(p[3]) and p[3] != 0:
            radius = -radius
        v.goto(lat, lon, alt_amsl, loiter_radius_m=radius)
        return M.MAV_RESULT_ACCEPTED

    def _change_speed(self, p: list[float]) -> int:
        """DO_CHANGE_SPEED as ArduPlane takes it: in AUTO and GUIDED only; airspeed within
        AIRSPEED_MIN..MAX, or -2 for the default; a groundspeed sets MIN_GROUNDSPEED; else a
        throttle (0-100%) sets TRIM_THROTTLE."""
        v = self.vehicle
        if v.mode not in (Mode.AUTO, Mode.GUIDED):
            return M.MAV_RESULT_FAILED
        kind, speed = p[0], p[1]
        if kind == M.SPEED_TYPE_AIRSPEED:
            if speed == -2:
                v.airspeed_cmd_mps = v.params["AIRSPEED_CRUISE"]
                return M.MAV_RESULT_ACCEPTED
            if v.set_speed(speed):
                self._statustext(M.MAV_SEVERITY_INFO, f"Set airspeed {speed:.0f} m/s")
                return M.MAV_RESULT_ACCEPTED
        elif kind == M.SPEED_TYPE_GROUNDSPEED and v.params.set("MIN_GROUNDSPEED", speed):
            self._statustext(M.MAV_SEVERITY_INFO, f"Set groundspeed {v.params['MIN_GROUNDSPEED']:.0f}")
            return M.MAV_RESULT_ACCEPTED
        if 0 < p[2] <= 100 and v.params.set("TRIM_THROTTLE", p[2]):  # no speed it can fly: a throttle, as ArduPlane
            self._statustext(M.MAV_SEVERITY_INFO, f"Set throttle {v.params['TRIM_THROTTLE']:.0f}")
            return M.MAV_RESULT_ACCEPTED
        return M.MAV_RESULT_FAILED

    def _set_home(self, p: list[float], frame: int) -> int:
        """DO_SET_HOME: param1 = 1 for here, else the position given."""
        v = self.vehicle
        s = v.state
        if p[0] == 1:
            v.set_home(s.lat_deg, s.lon_deg, s.alt_m)
            return M.MAV_RESULT_ACCEPTED
        lat, lon, alt = p[4], p[5], p[6]
        if frame not in _POSITION_FRAMES or not latlon_ok(lat, lon) or not math.isfinite(alt):
            return M.MAV_RESULT_DENIED
        alt_amsl = self._alt_amsl(alt, frame)
        if abs(alt_amsl - v.home[2]) > MAX_HOME_MOVE_ALT_M or math.dist(v.fdm.local_of(lat, lon), (s.north_m, s.east_m)) > MAX_HOME_MOVE_M:
            return M.MAV_RESULT_FAILED  # ArduPilot: too far from the EKF origin
        v.set_home(lat, lon, alt_amsl)
        return M.MAV_RESULT_ACCEPTED

    def _on_file_transfer_protocol(self, msg, now_s):
        """MAVLink FTP with no files: session resets acknowledged, everything else refused
        (FileNotFound for a path, InvalidSession for a read or write, UnknownCommand), so a
        ground station gives up on FTP at once and uses the parameter and mission protocols."""
        if msg.target_system not in (0, self.vehicle.sysid):
            return
        req = bytes(msg.payload)  # always 251 bytes: MAVLink 2 restores the zeros it trims
        seq, session, opcode = int.from_bytes(req[0:2], "little"), req[2], req[3]
        if opcode in _FTP_ACKED:
            reply_op, body = _FTP_ACK, b""
        elif opcode in _FTP_PATH_OPS:
            reply_op, body = _FTP_NAK, bytes([_FTP_FILE_NOT_FOUND])
        elif opcode in _FTP_SESSION_OPS:
            reply_op, body = _FTP_NAK, bytes([_FTP_INVALID_SESSION])
        else:
            reply_op, body = _FTP_NAK, bytes([_FTP_UNKNOWN_COMMAND])
        header = ((seq + 1) & 0xFFFF).to_bytes(2, "little") + bytes([session, reply_op, len(body), opcode, 0, 0]) + bytes(4)
        payload = (header + body).ljust(251, b"\0")
        self._send(self.mav.file_transfer_protocol_encode(0, msg.get_srcSystem(), msg.get_srcComponent(), list(payload)))

    def _on_set_mode(self, msg, now_s):
        if msg.target_system == self.vehicle.sysid:
            self._set_mode(msg.base_mode, msg.custom_mode)

    # ------------------------------------------------------------------ parameters

    def _shown(self, name: str) -> str | None:
        """A parameter's name as this face presents it (None: not presented)."""
        return self._names.get(name, name)

    def _param_names(self) -> list[str]:
        """The presented parameters, canonical names, in index order."""
        return [n for n in self.vehicle.params.names() if self._shown(n) is not None]

    def _param_value(self, name: str, index: int | None = None):
        params = self.vehicle.params
        names = self._param_names()
        index = names.index(name) if index is None else index
        shown = self._shown(name)
        ptype = self._types.get(shown, params.type_of(name))
        return self.mav.param_value_encode(shown.encode(), params.held(name), ptype, len(names), index)

    def _param_error(self, peer, name: str, index: int, error: int) -> None:
        self._send(self.mav.param_error_encode(peer[0], peer[1], name.encode(errors="replace")[:16], index, error))

    def _canonical(self, msg) -> tuple[str, str | None]:
        """The name a client sent, and the parameter it names (None: none presented by it)."""
        shown = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        shown = shown.split("\x00", 1)[0]
        name = self._from_shown.get(shown, shown)
        ok = name in self.vehicle.params and self._shown(name) == shown
        return shown, name if ok else None

    def _on_param_request_list(self, msg, now_s):
        self._statustext(M.MAV_SEVERITY_INFO, BANNER)  # ArduPilot says who it is before its parameters
        for name in self._param_names():
            self._send(self._param_value(name))

    def _on_param_request_read(self, msg, now_s):
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        names = self._param_names()
        shown, name = self._canonical(msg)
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                return self._send(self._param_value(names[msg.param_index]))
        elif name is not None:
            return self._send(self._param_value(name))
        self._param_error(peer, shown, msg.param_index, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)

    def _on_param_set(self, msg, now_s):
        """Held as ArduPlane 4.8 holds it (vehicles.params); a NaN or an infinity is refused
        with PARAM_ERROR alone, as ArduPlane does."""
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        shown, name = self._canonical(msg)
        if name is None:
            return self._param_error(peer, shown, -1, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
        if not self.vehicle.params.set(name, msg.param_value):
            return self._param_error(peer, shown, -1, M.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE)
        if name == "MAV_SYSID":
            self.vehicle.sysid = self.mav.srcSystem = int(self.vehicle.params[name])
        elif name.startswith("MAV1_"):  # at once (ArduPlane: after a reboot)
            self._restart_group(name[len("MAV1_"):], now_s)
            self._refresh_rates()
        # the value now held, to every client (index 65535, as ArduPilot)
        self._send(self._param_value(name, index=0xFFFF))
