"""A real MAVSDK client over UDP on 127.0.0.1 against the simulated vehicle (no mocks)."""

import math
import socket
import threading
import time

import pytest

from disomp_mav.mavlink import UdpLink
from vehicles.drivers import run_realtime
from vehicles.mavlink_face import VehicleMavlink
from vehicles.vehicle import MISSION, NAV, Vehicle

from mavsdk import Autopilot, ComponentType, Configuration, Mavsdk
from mavsdk import Vehicle as VehicleType
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission_raw import MissionItem as RawItem
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.param import Param, ParamError, ParamResult
from mavsdk.plugins.telemetry import FlightMode, Telemetry

HOME = (-35.363261, 149.165230, 584.0)
SPEEDUP = 10.0


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _wait(pred, timeout_s: float, what: str):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        value = pred()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@pytest.fixture(scope="module")
def sim():
    port = _free_port()
    # a plain vehicle, as `disomp vehicle` starts one: MAVSDK's ground station (sysid 245) commands it
    vehicle = Vehicle.air_start(1, "disomp_uav", *HOME, heading_deg=90.0)
    face = VehicleMavlink(vehicle)
    link = UdpLink(f"udpout:127.0.0.1:{port}")
    stop = threading.Event()
    thread = threading.Thread(target=run_realtime, args=(vehicle, face, link, SPEEDUP),
                              kwargs={"stop": stop.is_set, "seconds": 3000.0}, daemon=True)
    thread.start()
    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = m.first_autopilot(15.0)
    assert system is not None, "MAVSDK found no autopilot"
    yield vehicle, face, system
    stop.set()
    thread.join(timeout=10)
    link.close()
    m.destroy()


def test_found_as_a_fixed_wing_ardupilot(sim):
    _, _, system = sim
    assert system.has_autopilot()
    assert system.autopilot_type() == Autopilot.ARDUPILOT
    assert system.vehicle_type() == VehicleType.FIXED_WING


def test_telemetry_position_heading_home_and_health(sim):
    vehicle, _, system = sim
    t = Telemetry(system)
    time.sleep(1.0)
    pos = t.position()
    s = vehicle.state
    # the vehicle moves 25 m/s x SPEEDUP while we read: compare loosely, in metres
    d_m = math.hypot((pos.latitude_deg - s.lat_deg) * 111_320, (pos.longitude_deg - s.lon_deg) * 111_320 * math.cos(math.radians(s.lat_deg)))
    assert d_m < 150.0
    assert abs(pos.relative_altitude_m - (s.alt_m - HOME[2])) < 10.0
    home = t.home()
    assert home.latitude_deg == pytest.approx(HOME[0], abs=1e-6)
    assert home.longitude_deg == pytest.approx(HOME[1], abs=1e-6)
    assert home.absolute_altitude_m == pytest.approx(HOME[2], abs=0.01)
    yaw = t.attitude_euler().yaw_deg % 360.0
    # it loiters, turning about 15 deg/s of flight: what MAVSDK last heard is at most a few frames old
    assert abs((yaw - vehicle.state.yaw_deg + 180.0) % 360.0 - 180.0) < 15.0
    h = t.health()
    assert h.is_global_position_ok and h.is_home_position_ok and h.is_gyrometer_calibration_ok and h.is_armable
    assert t.armed()


def _items():
    """Home as item 0 (ArduPilot's convention), then five waypoints 600-900 m apart."""
    from vehicles.fdm import EARTH_RADIUS_M

    def at(n, e, seq, cmd=NAV.WAYPOINT):
        lat = HOME[0] + math.degrees(n / EARTH_RADIUS_M)
        lon = HOME[1] + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(HOME[0]))))
        return RawItem(seq, 6, cmd, 1 if seq == 0 else 0, 1, 0.0, 0.0, 0.0, 0.0, int(lat * 1e7), int(lon * 1e7), 100.0 if seq else 0.0, 0)

    pts = [(900, 0), (900, 900), (0, 900), (-600, 300), (0, -300)]
    return [at(0, 0, 0)] + [at(n, e, i + 1) for i, (n, e) in enumerate(pts)]


def test_mission_raw_upload_downloads_back_as_ardupilot_stores_it_and_is_flown_in_order(sim):
    vehicle, face, system = sim
    mr = MissionRaw(system)
    items = _items()
    mr.upload_mission(items)
    down = mr.download_mission()
    fields = ("seq", "frame", "command", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z", "mission_type")
    # ArduPlane's way: its own home in item 0 (frame GLOBAL, altitude AMSL), and the items
    # sent as GLOBAL_RELATIVE_ALT_INT (6) back as GLOBAL_RELATIVE_ALT (3)
    home = (0, 0, 16, 1, 0.0, 0.0, 0.0, 0.0, int(round(HOME[0] * 1e7)), int(round(HOME[1] * 1e7)), HOME[2], 0)
    want = [home] + [tuple(3 if f == "frame" else getattr(i, f) for f in fields) for i in items[1:]]
    assert [tuple(getattr(i, f) for f in fields) for i in down] == want
    assert len(vehicle.missions[MISSION]) == 6
    reached = []
    orig = face.poll

    def spy(now_s, _orig=orig):
        reached.extend(vehicle.reached)
        return _orig(now_s)

    face.poll = spy
    try:
        mr.start_mission()
        _wait(lambda: Telemetry(system).flight_mode() == FlightMode.MISSION, 10.0, "MISSION mode")
        _wait(lambda: len(reached) >= 5, 60.0, "every waypoint reached")
    finally:
        face.poll = orig
    assert reached[:5] == [1, 2, 3, 4, 5]
    prog = mr.mission_progress()
    assert prog.current >= 5


def test_a_plan_we_export_imports_in_mavsdk_and_its_mission_fence_and_rally_upload(sim, tmp_path):
    """MAVSDK's own QGroundControl importer reads the .plan, and what it makes of it uploads."""
    from disomp_mav.export.mission import CMD, ExportOptions, uav_mission, write_plan
    from disomp_mav.export.run_dir import load_run
    from disomp_mav.kinematic import simulate
    from disomp_mav.outputs import write_run
    from disomp_mav.scenario import load_scenario
    from vehicles.vehicle import FENCE, RALLY

    vehicle, _, system = sim
    (tmp_path / "s.toml").write_text('base = "paper-case4"\n[[rally]]\nx_m = 2000.0\ny_m = 2000.0\n')
    write_run(simulate(load_scenario(tmp_path / "s.toml"), "disomp", steps=80, seed=0), tmp_path / "run", plot=False)
    mission, _, _ = uav_mission(load_run(tmp_path / "run"), 1, ExportOptions(speed_mps=25.0))
    plan = write_plan(mission, tmp_path / "m.plan")
    mr = MissionRaw(system)
    data = mr.import_qgroundcontrol_mission(str(plan))
    assert len(data.mission_items) == len(mission.items) + 1  # MAVSDK adds the planned home for ArduPilot
    assert [i.command for i in data.geofence_items] == [CMD.FENCE_CIRCLE_EXCLUSION] * 3
    assert [i.command for i in data.rally_items] == [CMD.RALLY_POINT]
    mr.upload_mission(data.mission_items)
    mr.upload_geofence(data.geofence_items)
    mr.upload_rally_points(data.rally_items)
    stored = vehicle.missions
    assert [i.command for i in stored[MISSION][1:]] == [i.command for i in mission.items]
    assert [(i.command, i.param1) for i in stored[FENCE]] == [(f.command, pytest.approx(f.param1)) for f in mission.fence]
    assert [(i.command, i.x, i.y) for i in stored[RALLY]] == [(CMD.RALLY_POINT, round(r.lat_deg * 1e7), round(r.lon_deg * 1e7))
                                                             for r in mission.rally]
    assert [i.command for i in mr.download_mission()][1:] == [i.command for i in mission.items]


def test_goto_location_flies_there_and_loiters(sim):
    vehicle, _, system = sim
    from vehicles.fdm import EARTH_RADIUS_M

    n, e = 1500.0, -1200.0
    lat = HOME[0] + math.degrees(n / EARTH_RADIUS_M)
    lon = HOME[1] + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(HOME[0]))))
    Action(system).goto_location(lat, lon, HOME[2] + 120.0, 0.0)
    radius = abs(vehicle.params["WP_LOITER_RAD"])

    def dist():
        s = vehicle.state
        return math.hypot(s.north_m - n, s.east_m - e)

    _wait(lambda: dist() < radius + 30.0, 60.0, "arrival at the go-to point")
    time.sleep(3.0)  # 30 s of flight at x10 to settle onto the circle
    samples = []
    t_end = time.monotonic() + 4.0  # 40 s of flight at x10: more than one loiter circle
    while time.monotonic() < t_end:
        samples.append(dist())
        time.sleep(0.05)
    assert vehicle.mode.name == "GUIDED"
    assert max(samples) < radius + 40.0 and min(samples) > radius - 40.0
    assert abs(vehicle.state.alt_m - (HOME[2] + 120.0)) < 10.0


def test_parameters_have_arduplanes_types_and_an_unknown_name_does_not_exist(sim):
    vehicle, face, system = sim
    param = Param(system)
    assert param.get_param_int("WP_RADIUS") == vehicle.params["WP_RADIUS"]      # INT16, as ArduPlane
    assert param.get_param_int("MAV_SYSID") == 1
    assert param.get_param_float("AIRSPEED_CRUISE") == pytest.approx(vehicle.params["AIRSPEED_CRUISE"])  # REAL32
    with pytest.raises(ParamError) as wrong_type:
        param.get_param_float("WP_RADIUS")
    assert wrong_type.value.result in (ParamResult.WRONG_TYPE, ParamResult.TYPE_MISMATCH)
    with pytest.raises(ParamError) as unknown:
        param.get_param_float("NO_SUCH_PARAM")
    assert unknown.value.result == ParamResult.DOES_NOT_EXIST
    param.set_param_int("WP_RADIUS", 70)
    assert vehicle.params["WP_RADIUS"] == 70
    param.set_param_int("WP_RADIUS", 0)  # below what it flies: held, as ArduPlane 4.8 holds it
    assert param.get_param_int("WP_RADIUS") == 0 and vehicle.params.held("WP_RADIUS") == 0
    assert vehicle.params["WP_RADIUS"] == 1  # and flown at the least it flies
    param.set_param_int("WP_RADIUS", 70)
