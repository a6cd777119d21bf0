"""Fuzzing the vehicle's MAVLink face with Hypothesis: every message it acts on, with any
field values (NaN, inf, extremes, any target), and valid frames mutated byte by byte.
No exception may escape the face or be caught by its last line, and the vehicle's state
stays sane: a flown mode, finite targets within the limits, parameters in range."""

import math
import struct

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as M
from pymavlink.generator.mavcrc import x25crc

from disomp_mav.mavlink.framing import MESSAGE_INFO

from vehicles.limits import MAX_TARGET_ALT_REL_M, MIN_TARGET_ALT_REL_M
from vehicles.mavlink_face import VehicleMavlink
from vehicles.modes import Mode
from vehicles.vehicle import FENCE, MISSION, PARAM_DEFAULTS, RALLY, Vehicle

HOME = (-35.363261, 149.165230, 584.0)
SYSID = 7
VEHICLE = Vehicle.air_start(SYSID, "disomp_uav", *HOME, heading_deg=0.0)
FACE = VehicleMavlink(VEHICLE)
HANDLED = sorted(FACE._handlers)
GCS = M.MAVLink(None, srcSystem=255, srcComponent=190)

_INT_RANGES = {"int8_t": (-2**7, 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-2**15, 2**15 - 1),
               "uint16_t": (0, 2**16 - 1), "int32_t": (-2**31, 2**31 - 1), "uint32_t": (0, 2**32 - 1),
               "int64_t": (-2**63, 2**63 - 1), "uint64_t": (0, 2**64 - 1)}
HOSTILE_FLOATS = st.one_of(
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -1.0, 1e30, -1e30, 3.4e38, HOME[0], HOME[1], 100.0]),
    st.floats(width=32, allow_nan=True, allow_infinity=True),
)


def _field(ftype: str, length: int, name: str):
    if ftype == "char":
        return st.binary(max_size=length or 1)
    if ftype in ("float", "double"):
        one = HOSTILE_FLOATS
    else:
        lo, hi = _INT_RANGES[ftype]
        picks = [lo, hi, 0, 1]
        if name == "target_system":
            picks = [0, SYSID, 1, 255]
        elif name == "target_component":
            picks = [0, 1, 190]
        elif name == "command":
            picks += [16, 20, 176, 178, 179, 192, 246, 400, 410, 511, 512, 300, 31337]
        elif name == "mission_type":
            picks += [MISSION, FENCE, RALLY, 255]
        one = st.one_of(st.sampled_from(picks), st.integers(lo, hi))
    return st.lists(one, min_size=length, max_size=length) if length else one


@st.composite
def hostile_message(draw):
    msgid = draw(st.sampled_from(HANDLED))
    cls = M.mavlink_map[msgid]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    values = [draw(_field(t, lengths[n], n)) for n, t in zip(cls.fieldnames, cls.fieldtypes)]
    return cls(*values).pack(GCS)


def _recrc(frame: bytearray) -> bytes:
    """Give a mutated v2 frame a valid CRC again, so its hostile fields reach the handlers."""
    if len(frame) < 12 or frame[0] != 0xFD:
        return bytes(frame)
    n = min(frame[1], len(frame) - 12)
    frame[1] = n
    del frame[10 + n + 2:]
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16
    info = MESSAGE_INFO.get(msgid)
    if info is None:
        return bytes(frame)
    crc = x25crc(bytes(frame[1:10 + n]))
    crc.accumulate(bytes([info.crc_extra]))
    frame[10 + n:10 + n + 2] = struct.pack("<H", crc.crc)
    return bytes(frame)


@st.composite
def mutated_frames(draw):
    data = bytearray(draw(hostile_message()))
    for _ in range(draw(st.integers(1, 6))):
        kind = draw(st.sampled_from(["flip", "cut", "insert", "len"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if kind == "flip" and data:
            data[i] ^= draw(st.integers(1, 255))
        elif kind == "cut":
            del data[i:]
        elif kind == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif kind == "len" and len(data) > 1:
            data[1] = draw(st.integers(0, 255))
    return _recrc(data) if draw(st.booleans()) else bytes(data)


def assert_sane(v: Vehicle) -> None:
    assert v.mode in set(Mode)
    assert isinstance(v.armed, bool)
    nav = v._nav
    assert nav is not None and all(math.isfinite(c) for c in (*nav.prev_ne, *nav.target_ne, nav.alt_m, nav.radius_m))
    if v.home == v.fdm.home:  # (a DO_SET_HOME moves the frame the targets were set in: see _start)
        # every target, and "keep the altitude" ones (the aircraft's own, 100 m up), within the limits
        rel = nav.alt_m - v.home[2]
        assert MIN_TARGET_ALT_REL_M - 1.0 <= rel <= MAX_TARGET_ALT_REL_M, rel
    assert v.params["AIRSPEED_MIN"] <= v.airspeed_cmd_mps <= v.params["AIRSPEED_MAX"]
    for name, (_, lo, hi) in PARAM_DEFAULTS.items():
        assert lo <= v.params[name] <= hi, name
    items = v.missions[MISSION]
    assert 0 <= v.current_seq <= max(0, len(items) - 1)
    for it in items[1:]:
        assert all(math.isfinite(p) for p in (it.param1, it.param2, it.param3, it.z)), it
    for rate in FACE._rates.values():
        assert math.isfinite(rate) and rate >= 0.0
    assert FACE._rates[M.MAVLINK_MSG_ID_HEARTBEAT] > 0.0


def _start() -> None:
    """Each example flies on from the last one's state, except a home an earlier example moved:
    that one is put back (with a fresh loiter), so the altitude limits are checked against it."""
    if VEHICLE.home != VEHICLE.fdm.home:
        VEHICLE._home = None
        VEHICLE.set_mode(Mode.LOITER)


FUZZ = settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(st.lists(hostile_message(), min_size=1, max_size=8))
def test_hostile_messages_raise_nothing_and_leave_the_vehicle_sane(frames):
    _start()
    for raw in frames:
        FACE.receive(raw, VEHICLE.state.t_s)
    FACE.poll(VEHICLE.state.t_s)
    VEHICLE.step()
    assert FACE.stats.errors == 0
    assert_sane(VEHICLE)


@FUZZ
@given(st.lists(mutated_frames(), min_size=1, max_size=8), st.booleans())
def test_mutated_frames_raise_nothing_and_leave_the_vehicle_sane(frames, as_stream):
    _start()
    data = b"".join(frames)
    FACE.receive(data, VEHICLE.state.t_s, datagram=not as_stream)
    FACE.poll(VEHICLE.state.t_s)
    VEHICLE.step()
    assert FACE.stats.errors == 0
    assert_sane(VEHICLE)


def test_after_the_fuzzing_a_clean_client_still_gets_answers():
    # The fuzzing may have changed who the vehicle is and whom it hears (MAV_SYSID,
    # MAV_GCS_SYSID, a SETUP_SIGNING key): a client that knows that must still be answered.
    FACE.receive(b"", 0.0, datagram=False)  # whatever a stream left half-parsed is flushed by the next frames
    me = M.MAVLink(None, srcSystem=int(VEHICLE.params["MAV_GCS_SYSID"]), srcComponent=190)
    if FACE.signing is not None:
        me.signing.secret_key, me.signing.sign_outgoing = FACE.signing.key, True
        me.signing.link_id, me.signing.timestamp = 77, FACE.signing.timestamp + 1000
    rx = M.MAVLink(None)
    got = []
    for _ in range(3):
        FACE.receive(me.command_long_encode(VEHICLE.sysid, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 12, 0, 0, 0, 0, 0).pack(me),
                     VEHICLE.state.t_s, datagram=True)
        for fr in FACE.poll(VEHICLE.state.t_s + 2.0):
            got += rx.parse_buffer(fr) or []
    acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[-1].result == M.MAV_RESULT_ACCEPTED
    assert VEHICLE.mode is Mode.LOITER
    assert any(m.get_type() == "HEARTBEAT" for m in got)
