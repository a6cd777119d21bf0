"""MAVLink 2 signing on the vehicle, against pymavlink's own signing: with a key, only
rightly signed, fresh frames command it, and everything it sends is signed."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav.mavlink.ids import VIRTUAL_EPOCH_US
from disomp_mav.mavlink.signing import read_key, timestamp_at
from vehicles.mavlink_face import VehicleMavlink
from vehicles.modes import Mode
from vehicles.vehicle import Vehicle

HOME = (-35.363261, 149.165230, 584.0)
SYSID = 5
KEY = bytes(range(32))
T0 = timestamp_at(VIRTUAL_EPOCH_US)


def _gcs(key=KEY, link_id=1, timestamp=T0 + 100):
    mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = timestamp
    return mav


def _face(key=KEY):
    v = Vehicle.air_start(SYSID, "disomp_uav", *HOME, heading_deg=0.0)
    return VehicleMavlink(v, signing_key=key)


def _acks(face, raw, now=0.5):
    face.receive(raw, now)
    rx = M.MAVLink(None)
    return [m for f in face.poll(now) for m in (rx.parse_buffer(f) or []) if m.get_type() == "COMMAND_ACK"]


def _rtl(mav):
    return mav.command_long_encode(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0).pack(mav)


def test_a_rightly_signed_command_is_taken():
    face = _face()
    (ack,) = _acks(face, _rtl(_gcs()))
    assert ack.result == M.MAV_RESULT_ACCEPTED and face.vehicle.mode is Mode.RTL


@pytest.mark.parametrize("sender", ["wrong key", "unsigned", "replay", "stale new stream"])
def test_no_command_is_taken_from_a_wrong_key_an_unsigned_sender_or_a_replay(sender):
    face = _face()
    good = _gcs()
    if sender == "replay":
        first = _rtl(good)
        assert [a.result for a in _acks(face, first)] == [M.MAV_RESULT_ACCEPTED]
        face.vehicle.set_mode(Mode.LOITER)
        frames = [first] * 20  # the same frame again and again: never fresh
    else:
        mav = {"wrong key": _gcs(key=bytes(32 * [7])), "unsigned": _gcs(key=None),
               "stale new stream": _gcs(link_id=9, timestamp=T0 - 2 * 6000 * 1000)}[sender]
        face.signing.advance(T0 + 100)
        frames = [_rtl(mav) for _ in range(20)]
    before = face.stats.unsigned + face.stats.bad_signature + face.stats.replays
    for raw in frames:
        assert _acks(face, raw) == []
    assert face.vehicle.mode is Mode.LOITER
    assert face.stats.unsigned + face.stats.bad_signature + face.stats.replays - before == 20
    # the rightful ground station still commands it
    assert [a.result for a in _acks(face, _rtl(_gcs(link_id=2, timestamp=T0 + 10**6)))] == [M.MAV_RESULT_ACCEPTED]


def test_a_forged_frame_cannot_push_a_stream_ahead():
    face = _face()
    good = _gcs()
    forged = bytearray(_rtl(_gcs(key=bytes(32 * [9]), timestamp=T0 + 10**9)))  # same stream, far future, bad signature
    assert _acks(face, bytes(forged)) == []
    assert [a.result for a in _acks(face, _rtl(good))] == [M.MAV_RESULT_ACCEPTED]


def test_everything_sent_is_signed_and_verifies_with_pymavlink():
    face = _face()
    frames = face.poll(0.0) + face.poll(1.0)
    assert frames and all(f[0] == 0xFD and f[2] & M.MAVLINK_IFLAG_SIGNED for f in frames)
    rx = _gcs()
    rx.signing.timestamp = 0
    msgs = [m for f in frames for m in (rx.parse_buffer(f) or [])]
    assert msgs and all(m.get_type() != "BAD_DATA" for m in msgs) and all(m._signed for m in msgs)
    assert rx.signing.goodsig_count == len(frames)
    wrong = _gcs(key=bytes(32 * [1]))
    wrong.signing.timestamp = 0
    wrong.robust_parsing = True
    bad = [m for f in face.poll(2.0) for m in (wrong.parse_buffer(f) or [])]
    assert not [m for m in bad if m.get_type() == "HEARTBEAT"]


def test_setup_signing_turns_signing_on_and_an_all_zero_key_turns_it_off():
    face = _face(key=None)
    plain = _gcs(key=None)
    face.receive(plain.setup_signing_encode(SYSID, 1, KEY, T0 + 50).pack(plain), 0.1)
    assert face.signing is not None and face.signing.key == KEY
    assert _acks(face, _rtl(plain)) == []          # unsigned: no longer heard
    assert [a.result for a in _acks(face, _rtl(_gcs()))] == [M.MAV_RESULT_ACCEPTED]
    # a new key: only on the signed link
    face.receive(plain.setup_signing_encode(SYSID, 1, bytes(32 * [3]), 0).pack(plain), 0.6)
    assert face.signing.key == KEY
    signed = _gcs(timestamp=T0 + 10**6)
    face.receive(signed.setup_signing_encode(SYSID, 1, bytes(32), 0).pack(signed), 0.7)
    assert face.signing is None
    face.vehicle.set_mode(Mode.LOITER)
    assert [a.result for a in _acks(face, _rtl(plain))] == [M.MAV_RESULT_ACCEPTED]


def test_a_setup_signing_timestamp_beyond_48_bits_is_refused_and_the_vehicle_talks_on():
    """The fuzz found it: a SETUP_SIGNING at 2^64 - 1 made every frame after it unsendable."""
    face = _face(key=None)
    plain = _gcs(key=None)
    for stamp in ((1 << 64) - 1, 1 << 48):
        face.receive(plain.setup_signing_encode(SYSID, 1, KEY, stamp).pack(plain), 0.1)
    assert face.signing is None and face.stats.bad == 2
    assert [a.result for a in _acks(face, _rtl(plain))] == [M.MAV_RESULT_ACCEPTED]
    face.receive(plain.setup_signing_encode(SYSID, 1, KEY, (1 << 48) - 1).pack(plain), 0.6)
    assert face.signing is not None and face.signing.key == KEY
    assert face.poll(1.0) and face.stats.errors == 0


def test_a_signing_key_file_is_32_bytes_or_64_hex_digits(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    hexfile = tmp_path / "hex.key"
    hexfile.write_text(KEY.hex() + "\n")
    assert read_key(raw) == KEY and read_key(hexfile) == KEY
    bad = tmp_path / "bad.key"
    bad.write_text("not a key")
    with pytest.raises(ValueError, match="bad.key: a signing key is 32 bytes"):
        read_key(bad)
    with pytest.raises(ValueError, match="missing.key"):
        read_key(tmp_path / "missing.key")
