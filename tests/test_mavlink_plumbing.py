"""The shared MAVLink plumbing: one address parser, one link per kind, the tlog reader, the pacer."""

import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as M

from conftest import wait_for
from disomp_mav.mavlink import (Pacer, TcpClientLink, TcpServerLink, TlogWriter, UdpLink, UrlError, iter_tlog, open_link,
                                parse_url, read_tlog)
from disomp_mav.mavlink.links import LinkError


@pytest.mark.parametrize("text,kind,where", [
    ("udpin:0.0.0.0:14550", "udpin", ("0.0.0.0", 14550)),
    ("udp:127.0.0.1:14551", "udpin", ("127.0.0.1", 14551)),      # pymavlink's spelling of udpin
    ("udpout:127.0.0.1:14550", "udpout", ("127.0.0.1", 14550)),
    ("tcp:127.0.0.1:5760", "tcp", ("127.0.0.1", 5760)),          # ArduPilot SITL's first serial port
    ("tcpin:0.0.0.0:5760", "tcpin", ("0.0.0.0", 5760)),
    ("udpin://0.0.0.0:14540", "udpin", ("0.0.0.0", 14540)),     # MAVSDK's spelling
    ("tcp://localhost:5770", "tcp", ("localhost", 5770)),
])
def test_network_addresses(text, kind, where):
    u = parse_url(text)
    assert (u.kind, (u.host, u.port)) == (kind, where)


@pytest.mark.parametrize("text,device,baud", [
    ("/dev/ttyUSB0,57600", "/dev/ttyUSB0", 57600),                # MAVProxy's --master spelling
    ("/dev/ttyACM0:115200", "/dev/ttyACM0", 115200),
    ("/dev/ttyUSB1", "/dev/ttyUSB1", 57600),
    ("COM3,921600", "COM3", 921600),
    ("serial:///dev/ttyAMA0:57600", "/dev/ttyAMA0", 57600),
])
def test_serial_devices(text, device, baud):
    u = parse_url(text)
    assert (u.kind, u.device, u.baud) == ("serial", device, baud)


@pytest.mark.parametrize("text,says", [
    ("", "empty address"),
    ("udpout:127.0.0.1:0", "port 0 out of range"),
    ("udpin:127.0.0.1:99999", "port 99999 out of range"),
    ("udpin:127.0.0.1", "expected udpin:HOST:PORT"),
    ("carrier-pigeon:a:1", "unknown link type 'carrier-pigeon'"),
    ("udpin:127.0.0.1:ab", "port 'ab' is not a number"),
    ("/dev/ttyUSB0,fast", "baud rate 'fast'"),
])
def test_bad_addresses_are_one_line(text, says):
    with pytest.raises(UrlError) as exc:
        parse_url(text)
    assert says in str(exc.value) and "\n" not in str(exc.value)


def _hb(sysid=1):
    m = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return m.heartbeat_encode(1, 3, 0, 0, 0).pack(m)


def test_udpin_answers_the_last_sender_and_udpout_hears_replies():
    server = UdpLink("udpin:127.0.0.1:0")
    client = UdpLink(f"udpout:127.0.0.1:{server.local_port}")
    try:
        client.send([_hb(1), _hb(2)])
        got = wait_for(server.recv_all, 2.0, "the datagram")
        assert got == [_hb(1) + _hb(2)]  # frames for one peer share a datagram
        server.send([_hb(3)])
        assert wait_for(client.recv_all, 2.0, "the reply") == [_hb(3)]
    finally:
        server.close()
        client.close()


def test_tcp_client_and_server_links_exchange_frames_and_reconnect():
    server = TcpServerLink("tcpin:127.0.0.1:0")
    client = TcpClientLink(f"tcp:127.0.0.1:{server.local_port}", retry_s=0.05)
    try:
        def exchange():
            client.send([_hb(1)])
            return b"".join(server.recv_all())

        assert wait_for(exchange, 3.0, "a frame client -> server").startswith(_hb(1))
        server.send([_hb(2)])
        assert b"".join(wait_for(client.recv_all, 2.0, "a frame server -> client")) == _hb(2)
        assert not server.datagram and not client.datagram
        server.close()  # the server goes away; the client keeps trying
        client.recv_all()  # the reset: nothing to read, and no error
        server = TcpServerLink(f"tcpin:127.0.0.1:{client.url.port}")

        def again():
            client.send([_hb(4)])
            return b"".join(server.recv_all())

        assert _hb(4) in wait_for(again, 5.0, "a frame after the reconnect")
    finally:
        server.close()
        client.close()


def test_opening_a_link_that_cannot_be_opened_is_one_line():
    a = UdpLink("udpin:127.0.0.1:0")
    try:
        with pytest.raises(LinkError) as exc:
            open_link(f"udpin:127.0.0.1:{a.local_port}")
        assert "Address already in use" in str(exc.value) and "\n" not in str(exc.value)
    finally:
        a.close()
    with pytest.raises(LinkError, match="/dev/nonexistent-radio"):
        open_link("/dev/nonexistent-radio,57600")


def test_the_tlog_reader_skips_a_corrupt_record_and_a_cut_last_one(tmp_path):
    path = tmp_path / "x.tlog"
    w = TlogWriter(path, truncate=True)
    frames = [_hb(i) for i in range(1, 6)]
    for i, f in enumerate(frames):
        w.write(float(i), f)
    w.close()
    data = bytearray(path.read_bytes())
    rec = 8 + len(frames[0])
    data[2 * rec + 8 + 12] ^= 0x5A      # corrupt the third record's payload: its CRC fails
    data += data[:8] + frames[0][:6]     # and a record cut short, as a killed writer leaves it
    path.write_bytes(bytes(data))
    got = [raw for _, raw in read_tlog(path)]
    assert got == [frames[0], frames[1], frames[3], frames[4]]
    stamps = [stamp for stamp, _ in iter_tlog(path)]
    assert stamps == sorted(stamps) and stamps[1] - stamps[0] == 1_000_000
    # pymavlink reads what we wrote
    m = mavutil.mavlink_connection(str(path))
    kinds = []
    while (msg := m.recv_match()) is not None:
        kinds.append(msg.get_type())
    assert kinds.count("HEARTBEAT") == 4


def test_a_tlog_writer_truncates_or_appends(tmp_path):
    path = tmp_path / "t.tlog"
    for _ in range(2):
        w = TlogWriter(path)
        w.write(0.0, _hb())
        w.close()
    assert len(read_tlog(path)) == 2
    w = TlogWriter(path, truncate=True)
    w.write(0.0, _hb())
    w.close()
    assert len(read_tlog(path)) == 1


def test_the_pacer_keeps_virtual_time_and_says_when_it_falls_behind(capsys):
    import io

    stream = io.StringIO()
    p = Pacer(10.0, name="test", stream=stream)
    t0 = time.monotonic()
    p.sleep_until(1.0)  # one virtual second at x10: 0.1 s of wall time
    assert 0.09 <= time.monotonic() - t0 < 0.5 and p.now() >= 1.0
    p.sleep_until(p.now() - 5.0)  # a deadline 5 virtual seconds in the past
    assert "test: 5.0 s behind real time x10" in stream.getvalue()
    for bad in (0, -1, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            Pacer(bad)


def _sample_args(cls, k: int) -> list:
    """Arguments for ``cls``'s encoder, in its declared order: every field non-zero where k is
    odd, the last ones zero where it is even (MAVLink 2 trims trailing zero bytes)."""
    args = []
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))  # array lengths are in wire order
    for i, (name, ftype) in enumerate(zip(cls.fieldnames, cls.fieldtypes)):
        alen = lengths[name]
        zero = k % 2 == 0 and i >= len(cls.fieldtypes) // 2
        if ftype == "char":
            args.append(b"" if zero else b"disomp-mav"[:alen or 1])
            continue
        if ftype in ("float", "double"):
            v = 0.0 if zero else 1.5 + i + k
        else:
            bits = int("".join(c for c in ftype if c.isdigit()))
            v = 0 if zero else (i * 37 + k) % (2 ** (bits - 1))
        args.append([v] * alen if alen else v)
    return args


def test_pack_frames_every_dialect_message_byte_for_byte_as_pymavlink():
    """Our fast framing of unsigned MAVLink 2 against pymavlink's own, for every message of
    the project's dialect, with trailing zeros to trim and without, and the sequence moving."""
    from disomp_mav import dialect
    from disomp_mav.mavlink import framing
    from disomp_mav.mavlink.framing import Framer, pack

    D = dialect.load()
    ours, theirs = D.MAVLink(None, srcSystem=42, srcComponent=191), D.MAVLink(None, srcSystem=42, srcComponent=191)
    checked = 0
    for msgid, cls in sorted(D.mavlink_map.items()):
        encode = getattr(D.MAVLink, cls.msgname.lower() + "_encode")
        for k in range(2):
            raw = pack(encode(ours, *_sample_args(cls, k)), ours)
            want = encode(theirs, *_sample_args(cls, k)).pack(theirs)
            theirs.seq = (theirs.seq + 1) % 256
            assert raw == want, cls.msgname
            (fr,) = Framer().feed(raw, datagram=True)  # the frame pack left for readers in this process
            framing._PARSED.clear()
            assert Framer().feed(raw, datagram=True) == [fr]  # what a parse of the bytes gives
            assert (fr.msgid, fr.sysid, fr.compid, fr.known, fr.raw) == (msgid, 42, 191, True, raw)
            checked += 1
    assert checked == 2 * len(D.mavlink_map) and ours.seq == checked % 256


def test_pack_signs_through_pymavlink_when_signing_is_on():
    from disomp_mav.mavlink.framing import pack

    mav = M.MAVLink(None, srcSystem=3, srcComponent=1)
    mav.signing.secret_key = bytes(range(32))
    mav.signing.sign_outgoing = True
    mav.signing.link_id, mav.signing.timestamp = 0, 1000
    raw = pack(mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4), mav)
    assert raw[2] & 0x01 and len(raw) == 12 + 9 + 13  # the signed flag, and the 13-byte signature
    reader = M.MAVLink(None)
    reader.signing.secret_key = bytes(range(32))
    assert reader.decode(bytearray(raw)).get_type() == "HEARTBEAT"  # pymavlink checks the signature


def test_a_frame_routed_to_many_readers_parses_the_same_and_a_corrupt_copy_does_not():
    from disomp_mav.mavlink.framing import Framer, pack

    mav = M.MAVLink(None, srcSystem=9, srcComponent=1)
    raw = pack(mav.global_position_int_encode(1000, -353600000, 1491700000, 600000, 100000, 100, 0, 0, 9000), mav)
    first = [Framer().feed(raw, datagram=True) for _ in range(3)]
    assert first[0] == first[1] == first[2] and first[0][0].raw == raw
    bad = bytearray(raw)
    bad[12] ^= 0xFF  # one payload byte flipped: the CRC fails
    f = Framer()
    assert f.feed(bytes(bad), datagram=True) == [] and f.dropped == 1
    assert Framer().feed(raw, datagram=True) == first[0]
