"""The router over UDP on 127.0.0.1 with real endpoints: two simulated vehicles (both
compid 1), a pymavlink ground station that reconnects, and a MAVSDK client."""

import threading
import time

import pytest
from pymavlink import mavutil

from sim_bridge.drivers import Endpoint, RouterConfig, RouterServer
from disomp_mav.mavlink import UdpLink
from vehicles.drivers import run_realtime
from vehicles.mavlink_face import VehicleMavlink
from vehicles.vehicle import Vehicle

HOME = (-35.363261, 149.165230, 584.0)


@pytest.fixture(scope="module")
def net():
    cfg = RouterConfig((Endpoint("v1", "udpin:127.0.0.1:0", "onboard", 1),
                        Endpoint("v2", "udpin:127.0.0.1:0", "onboard", 2),
                        Endpoint("gcs", "udpin:127.0.0.1:0"),
                        Endpoint("sdk", "udpin:127.0.0.1:0")))
    server = RouterServer(cfg)
    stop = threading.Event()
    threads = [threading.Thread(target=server.run, kwargs={"stop": stop.is_set, "seconds": 300}, daemon=True)]
    vehicles = []
    for sysid, name in ((1, "v1"), (2, "v2")):
        v = Vehicle.air_start(sysid, "disomp_uav", HOME[0] + 0.01 * sysid, HOME[1], HOME[2], heading_deg=0.0)
        face = VehicleMavlink(v)
        link = UdpLink(f"udpout:127.0.0.1:{server.port_of(name)}")
        vehicles.append((v, face, link))
        threads.append(threading.Thread(target=run_realtime, args=(v, face, link, 2.0),
                                        kwargs={"stop": stop.is_set, "seconds": 600}, daemon=True))
    for t in threads:
        t.start()
    yield server, vehicles
    stop.set()
    for t in threads:
        t.join(timeout=10)
    for _, _, link in vehicles:
        link.close()
    server.close()


def _gcs(server):
    c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{server.port_of('gcs')}", source_system=255, source_component=190,
                                   dialect="ardupilotmega")
    c.mav.heartbeat_send(6, 8, 0, 0, 0)  # let the router learn where we are
    return c


def _collect(conn, seconds, kinds):
    got = []
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        m = conn.recv_match(type=kinds, blocking=True, timeout=0.2)
        if m is not None:
            got.append(m)
    return got


def test_broadcast_reaches_the_ground_from_both_vehicles(net):
    server, _ = net
    c = _gcs(server)
    try:
        hbs = _collect(c, 2.0, ["HEARTBEAT"])
        assert {m.get_srcSystem() for m in hbs} >= {1, 2}
        assert all(m.get_srcComponent() == 1 for m in hbs)
    finally:
        c.close()


def test_targeted_command_reaches_only_its_vehicle(net):
    server, vehicles = net
    c = _gcs(server)
    try:
        _collect(c, 1.0, ["HEARTBEAT"])
        c.mav.command_long_send(2, 1, 176, 0, 1, 11, 0, 0, 0, 0, 0)  # DO_SET_MODE RTL to vehicle 2 only
        acks = _collect(c, 1.5, ["COMMAND_ACK"])
        assert [a.get_srcSystem() for a in acks] == [2]
        assert vehicles[1][0].mode.name == "RTL"
        assert vehicles[0][0].mode.name != "RTL"
    finally:
        c.close()


def test_a_client_that_reconnects_from_a_new_port_is_answered(net):
    server, _ = net
    first = _gcs(server)
    assert _collect(first, 1.0, ["HEARTBEAT"])
    first.close()
    second = _gcs(server)  # a new socket, a new source port, the same router port
    try:
        assert {m.get_srcSystem() for m in _collect(second, 1.5, ["HEARTBEAT"])} >= {1, 2}
    finally:
        second.close()


def test_mavsdk_finds_both_vehicles_through_the_router(net):
    from mavsdk import ComponentType, Configuration, Mavsdk

    server, _ = net
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        m.add_any_connection(f"udpout://127.0.0.1:{server.port_of('sdk')}")
        t_end = time.monotonic() + 10.0
        while time.monotonic() < t_end and m.system_count() < 2:
            time.sleep(0.1)
        ids = sorted(s.get_system_id() for s in m.get_systems())
        assert ids == [1, 2]
    finally:
        m.destroy()
    stats = server.router.stats()
    assert stats["v1"].rx_msgs > 0 and stats["sdk"].tx_msgs > 0


def test_tcp_clients_are_links_of_their_own():
    cfg = RouterConfig((Endpoint("tcp", "tcpin:127.0.0.1:0"), Endpoint("udp", "udpin:127.0.0.1:0")))
    server = RouterServer(cfg)
    stop = threading.Event()
    th = threading.Thread(target=server.run, kwargs={"stop": stop.is_set, "seconds": 30}, daemon=True)
    th.start()
    import socket as so

    from pymavlink.dialects.v20 import ardupilotmega as M

    a = so.create_connection(("127.0.0.1", server.port_of("tcp")), timeout=5)
    b = so.create_connection(("127.0.0.1", server.port_of("tcp")), timeout=5)
    try:
        mav = M.MAVLink(None, srcSystem=9, srcComponent=1)
        frame = mav.heartbeat_encode(1, 3, 0, 0, 0).pack(mav)
        time.sleep(0.3)
        a.sendall(frame[:7])  # a stream: one frame in two pieces
        time.sleep(0.05)
        a.sendall(frame[7:])
        b.settimeout(5)
        got = b""
        t_end = time.monotonic() + 5
        while len(got) < len(frame) and time.monotonic() < t_end:
            got += b.recv(4096)
        assert got == frame
        assert len([n for n in server.router.stats() if n.startswith("tcp-")]) == 2
    finally:
        a.close()
        b.close()
        stop.set()
        th.join(timeout=10)
        server.close()


def test_a_killed_router_keeps_its_tlog_but_the_last_second(tmp_path):
    import os
    import signal
    import socket as so
    import subprocess
    import sys

    from pymavlink.dialects.v20 import ardupilotmega as M

    from disomp_mav.mavlink.tlog import read_tlog

    s = so.socket(so.AF_INET, so.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "router", "--no-gcs", "--udpin", f"in=127.0.0.1:{port}",
                             "--tlog-dir", str(tmp_path), "--duration-s", "30"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)
        mav = M.MAVLink(None, srcSystem=4, srcComponent=1)
        tx = so.socket(so.AF_INET, so.SOCK_DGRAM)
        sent_early = 0
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.5:  # 50 frames a second for 2.5 s
            tx.sendto(mav.system_time_encode(int(time.monotonic() * 1e6), 0).pack(mav), ("127.0.0.1", port))
            if time.monotonic() - t0 < 1.4:
                sent_early += 1
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)  # no chance to flush or close
        proc.wait(timeout=10)
        tx.close()
    finally:
        if proc.poll() is None:
            proc.kill()
    records = read_tlog(tmp_path / "merged.tlog")
    assert len(records) >= sent_early  # everything older than a second before the kill is on disk
