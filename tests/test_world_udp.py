"""Vehicle -> router -> world -> a UAV's planner, over UDP on 127.0.0.1."""

import dataclasses
import socket
import threading
import time

from disomp_mav.scenario import Target, load_scenario
from disomp_mav import dialect
from sim_bridge.drivers import Endpoint, RouterConfig, RouterServer, run_world
from sim_bridge.router import SEND_ONLY
from sim_bridge.world import CAMERA_COMPID, World
from disomp_mav.mavlink import UdpLink
from vehicles.drivers import run_realtime
from vehicles.mavlink_face import VehicleMavlink
from vehicles.vehicle import Vehicle


def test_the_planner_hears_its_camera_report_a_target_under_its_vehicle():
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, target=(Target(5, 1000.0, 1000.0, 40.0, 0.0),),
                             target_model=dataclasses.replace(sc.target_model, speed_mps=0.0))
    world = World(sc)
    home_lat, home_lon = world.frame.to_global(1000.0, 1000.0)
    # UAV 1's camera reports go on an onboard link of UAV 1: the router takes sysid 1 from nowhere else
    server = RouterServer(RouterConfig((Endpoint("v1", "udpin:127.0.0.1:0", "onboard", 1),
                                        Endpoint("planner1", "udpin:127.0.0.1:0", "onboard", 1),
                                        Endpoint("camera1", "udpin:127.0.0.1:0", "onboard", 1, out=SEND_ONLY),
                                        Endpoint("world", "udpin:127.0.0.1:0"))))
    vehicle = Vehicle.air_start(1, "disomp_uav", home_lat, home_lon, sc.area.origin_alt_m, heading_deg=0.0)
    face = VehicleMavlink(vehicle)
    vlink = UdpLink(f"udpout:127.0.0.1:{server.port_of('v1')}")
    stop = threading.Event()
    threads = [
        threading.Thread(target=server.run, kwargs={"stop": stop.is_set, "seconds": 60}, daemon=True),
        threading.Thread(target=run_realtime, args=(vehicle, face, vlink, 1.0), kwargs={"stop": stop.is_set, "seconds": 60}, daemon=True),
        threading.Thread(target=run_world, args=(world, f"udpout:127.0.0.1:{server.port_of('world')}"),
                         kwargs={"stop": stop.is_set, "seconds": 60,
                                 "uav_links": {1: f"udpout:127.0.0.1:{server.port_of('camera1')}"}}, daemon=True),
    ]
    for t in threads:
        t.start()
    D = dialect.load()
    mav = D.MAVLink(None, srcSystem=1, srcComponent=191)
    planner = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    planner.settimeout(0.5)
    router_addr = ("127.0.0.1", server.port_of("planner1"))
    try:
        report = None
        t_end = time.monotonic() + 15.0
        while time.monotonic() < t_end and report is None:
            planner.sendto(mav.heartbeat_encode(18, 8, 0, 0, 0).pack(mav), router_addr)  # MAV_TYPE_ONBOARD_CONTROLLER
            try:
                data = planner.recv(65535)
            except socket.timeout:
                continue
            for m in mav.parse_buffer(data) or []:
                if m.get_type() == "DISOMP_TARGET_REPORT":
                    report = m
        assert report is not None, "no camera report reached the planner"
        assert (report.get_srcSystem(), report.get_srcComponent(), report.target_id, report.value) == (1, CAMERA_COMPID, 5, 40.0)
        assert 1 in world.positions
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=10)
        vlink.close()
        planner.close()
        server.close()
