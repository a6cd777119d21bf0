"""The router core against hostile and broken input: spoofed sysids, a flood of systems,
a tlog that cannot be written, links that go away, mixed garbage in datagrams."""

import random
from collections import Counter

import pytest

from disomp_mav.mavlink.tlog import TlogWriter, read_tlog
from sim_bridge.router import MAX_SEEN_PER_LINK, Router

from test_router import cmd, hb, pos


def _out(r, now=1.0):
    got = {}
    for link, raw in r.poll(now):
        got.setdefault(link, []).append(raw)
    return got


def test_an_onboard_link_may_only_originate_its_own_uavs_sysid():
    r = Router()
    gcs, v1, v2 = r.add_link("gcs"), r.add_link("v1", "onboard", owner=1), r.add_link("v2", "onboard", owner=2)
    r.receive(v2, hb(2), 0.0)
    r.receive(v2, pos(2, 100.0), 0.0)
    r.receive(v1, hb(1), 0.0)
    _out(r)
    where = r.model.positions[2]
    # UAV 1's link pretends to be UAV 2: to the ground, to take its commands, to move it in the link model
    r.receive(v1, hb(2), 0.0)
    r.receive(v1, pos(2, 5000.0), 0.0)
    assert _out(r) == {}
    assert r.stats()["v1"].spoofed == 2
    assert r.links_seeing(2) == [v2]          # not learnt: commands for 2 still go to 2 alone
    assert r.model.positions[2] == where      # UAV 2 stays where its own link put it
    r.receive(gcs, cmd(255, 2), 0.0)
    assert list(_out(r)) == [v2]


def test_a_ground_link_may_not_originate_a_uavs_sysid():
    r = Router()
    gcs, v1 = r.add_link("gcs"), r.add_link("v1", "onboard", owner=1)
    r.receive(gcs, hb(1), 0.0)                # a ground station posing as UAV 1
    r.receive(gcs, hb(255, 190), 0.0)         # and as itself
    assert _out(r) == {v1: [hb(255, 190)]}
    assert r.stats()["gcs"].spoofed == 1


def test_the_table_of_seen_systems_is_bounded_and_targets_still_route():
    r = Router()
    flood, v1, v2 = r.add_link("flood"), r.add_link("v1", "onboard", owner=1), r.add_link("v2", "onboard", owner=2)
    r.receive(v1, hb(1), 0.0)
    r.receive(v2, hb(2), 0.0)
    for k in range(20_000):
        r.receive(flood, hb(3 + k % 240, k // 240 % 256), 0.0)
    _out(r)
    st = r.stats()["flood"]
    assert r.seen_count(flood) <= MAX_SEEN_PER_LINK and st.unlearnt == 20_000 - r.seen_count(flood)
    r.receive(flood, cmd(255, 2), 0.0)
    assert list(_out(r)) == [v2]


def test_a_tlog_that_cannot_be_written_is_reported_once_and_routing_goes_on(tmp_path):
    full = TlogWriter("/dev/full", flush_every_s=0.0)
    ok = TlogWriter(tmp_path / "b.tlog", truncate=True)
    r = Router()
    a = r.add_link("a", tlog=full)
    b = r.add_link("b", tlog=ok)
    for k in range(50):
        r.receive(a, hb(1 + k % 9), k * 0.1)
        assert r.poll(k * 0.1) == [(b, hb(1 + k % 9))]
    assert len(r.warnings) == 1
    assert "/dev/full" in r.warnings[0] and "No space left on device" in r.warnings[0]
    r.close()
    assert len(read_tlog(tmp_path / "b.tlog")) == 50  # the other tlog lost nothing


def test_a_removed_link_is_released():
    r = Router()
    a, b, c = r.add_link("a"), r.add_link("b"), r.add_link("c")
    r.receive(b, hb(5), 0.0)
    _out(r)
    r.remove_link(b)
    assert r.links_seeing(5) == [] and "b" not in r.stats()
    r.receive(a, hb(6), 0.0)
    assert _out(r) == {c: [hb(6)]}
    r.receive(a, cmd(255, 5), 0.0)
    assert _out(r) == {}


def test_valid_frames_mixed_with_garbage_in_datagrams_are_never_lost():
    rng = random.Random(1)
    r = Router()
    a, b = r.add_link("a"), r.add_link("b")
    lost = sent = 0
    for _ in range(2000):
        parts, valid = [], []
        for _ in range(rng.randint(1, 6)):
            if rng.random() < 0.5:
                f = [hb(rng.randint(1, 250)), pos(rng.randint(1, 250), rng.uniform(-1e4, 1e4)), cmd(255, 0, 0)][rng.randrange(3)]
                parts.append(f)
                valid.append(f)
            else:  # a corrupt frame: a few bytes anywhere, its length or its id among them
                f = bytearray([hb(7), pos(5, 100.0)][rng.randrange(2)])
                for _ in range(rng.randint(1, 3)):
                    f[rng.randrange(len(f))] = rng.randrange(256)
                parts.append(bytes(f))
        r.receive(a, b"".join(parts), 0.0, datagram=True)
        got = Counter(raw for link, raw in r.poll(1.0) if link == b)
        for v in valid:
            sent += 1
            if got[v]:
                got[v] -= 1
            else:
                lost += 1
    assert sent > 2500 and lost == 0


def test_a_tlog_holds_only_frames_pymavlink_reads_so_it_loses_none(tmp_path):
    r = Router()
    a = r.add_link("a", tlog=TlogWriter(tmp_path / "a.tlog", truncate=True))
    r.add_link("b")
    unknown = bytearray(hb(9))
    unknown[7:10] = (60001).to_bytes(3, "little")  # an id no dialect of ours has: passed on, not logged
    frames = [hb(1), bytes(unknown), hb(2), bytes(unknown), hb(3)]
    for f in frames:
        r.receive(a, f, 0.0)
    assert len(r.poll(1.0)) == 5  # all forwarded
    r.close()
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tmp_path / "a.tlog"), dialect="ardupilotmega")
    got = []
    while (m := log.recv_match()) is not None:
        if m.get_type() != "BAD_DATA":
            got.append(m.get_srcSystem())
    assert got == [1, 2, 3]
    assert r.stats()["a"].not_logged == 2


# ---------------------------------------------------------------------- configuration

@pytest.mark.parametrize("text, says", [
    ("[[endpoint]]\nname = '../../x'\nurl = 'udpin:127.0.0.1:0'\n", "endpoint[0].name: a name is"),
    ("[[endpoint]]\nname = 'a'\nurl = 'udpin:127.0.0.1:0'\n[[endpoint]]\nname = 'a'\nurl = 'udpin:127.0.0.1:0'\n",
     "two endpoints share the name"),
    ("[[endpoint]]\nname = 'a'\nurl = 'udpin:127.0.0.1:0'\nkind = 'onboard'\nowner = true\n", "endpoint[0].owner"),
    ("[[endpoint]]\nname = 'a'\nurl = 'udpin:127.0.0.1:0'\nkind = 'onboard'\nowner = 999\n", "(1..250)"),
    ("[uav]\nlatency_s = nan\n", "uav.latency_s: expected a number, got nan"),
    ("[uav]\njitter_s = inf\n", "uav.jitter_s: must be finite"),
    ("endpoint = 5\n", "endpoint: expected a list"),
    ("[[endpoint]]\nname = 'a'\nurl = 5\n", "endpoint[0].url: expected an address string"),
    ("tlog_dir = 5\n", "tlog_dir: expected a folder name"),
    ("seed = -1\n", "seed: expected an integer"),
])
def test_a_bad_router_config_is_one_line_naming_the_file_and_field(tmp_path, text, says):
    from sim_bridge.drivers import ConfigError, load_config

    p = tmp_path / "r.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    msg = str(exc.value)
    assert msg.startswith(str(p)) and says in msg and "\n" not in msg


def test_a_router_config_that_is_not_utf8_is_one_line(tmp_path):
    from sim_bridge.drivers import ConfigError, load_config

    p = tmp_path / "r.toml"
    p.write_bytes(b"seed = 1\n\xff\xfe\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_config(p)


@pytest.mark.parametrize("argv, says", [
    (["router", "--no-gcs", "--udpin", "../../x=127.0.0.1:0"], "endpoint '../../x': a name is"),
    (["router", "--no-gcs", "--udpin", "a=127.0.0.1:0", "--udpout", "a=127.0.0.1:9"], "two endpoints share the name"),
    (["router", "--no-gcs", "--udpin", "a=127.0.0.1:0", "--onboard", "a=0"], "must be 1..250, got 0"),
    (["router", "--no-gcs", "--udpin", "a=127.0.0.1:0", "--onboard", "a=999"], "must be 1..250, got 999"),
])
def test_bad_router_flags_are_one_line(argv, says, capsys):
    from sim_bridge.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]


# ---------------------------------------------------------------------- the server

def _open_fds() -> int:
    import os

    return len(os.listdir("/proc/self/fd"))


def test_tcp_clients_that_leave_are_released_and_a_cap_holds(tmp_path):
    import socket
    import time

    from sim_bridge.drivers import MAX_TCP_CLIENTS, Endpoint, RouterConfig, RouterServer

    server = RouterServer(RouterConfig((Endpoint("tcp", "tcpin:127.0.0.1:0"), Endpoint("u", "udpin:127.0.0.1:0"))))
    try:
        port = server.port_of("tcp")
        base = None
        for k in range(300):
            c = socket.create_connection(("127.0.0.1", port), timeout=5)
            c.sendall(hb(200 + k % 40))
            for _ in range(3):
                server.step(0.002)
            c.close()
            for _ in range(3):
                server.step(0.002)
            if k == 10:
                base = _open_fds()
        for _ in range(20):
            server.step(0.002)
        assert _open_fds() <= base + 2               # every client's socket, link and tlog let go
        assert len(server.router.stats()) <= 3          # the two endpoints, and at most one client not yet gone
        # the cap: clients over MAX_TCP_CLIENTS are refused, those under it routed
        clients = []
        for _ in range(MAX_TCP_CLIENTS + 5):
            clients.append(socket.create_connection(("127.0.0.1", port), timeout=5))
            for _ in range(3):
                server.step(0.002)
        t_end = time.monotonic() + 5.0
        while time.monotonic() < t_end and server.refused_clients < 5:
            server.step(0.005)
        assert server.refused_clients >= 5
        assert sum(1 for name in server.router.stats() if name.startswith("tcp-")) == MAX_TCP_CLIENTS
        for c in clients:
            c.close()
    finally:
        server.close()


def test_a_corrupt_frame_whose_crc_happens_to_check_does_not_swallow_the_next():
    # found by benchmarks/bench_router_robust.py: a position report cut short by a byte, whose
    # CRC, completed by the next frame's start byte, checks (one chance in 65536)
    data = bytes.fromhex("fd09000000e40100000000003c0600000103000003db31"
                         "fd0c0000004e012100005ae5594f9c94eaeacccee8585c"
                         "fd0c000000d20121000017aa9e8cc12feceacccee858fab4")
    valid = data[-24:]
    r = Router()
    a, b = r.add_link("a"), r.add_link("b")
    r.receive(a, data, 0.0, datagram=True)
    assert valid in [raw for link, raw in r.poll(1.0) if link == b]
