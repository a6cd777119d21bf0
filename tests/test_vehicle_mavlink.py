"""The vehicle's MAVLink face, driven in memory with real pymavlink framing, and the
QGC WPL 110 path through pymavlink's waypoint loader over UDP on 127.0.0.1."""

import random
import socket
import threading
import time

import pytest
from pymavlink import mavutil, mavwp
from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav.mavlink import UdpLink
from vehicles.drivers import run_realtime
from vehicles.mavlink_face import CAPABILITIES, UPLOAD_TIMEOUT_S, VehicleMavlink
from vehicles.vehicle import MISSION, FENCE, Vehicle

HOME = (-35.363261, 149.165230, 584.0)


@pytest.fixture(scope="module")
def base_vehicle():
    return Vehicle.air_start(7, "disomp_uav", *HOME, heading_deg=0.0)


class Gcs:
    """A ground station made of pymavlink's encoder and parser, talking to a face in memory."""

    def __init__(self, face):
        self.face = face
        self.mav = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx = M.MAVLink(None, srcSystem=255, srcComponent=190)
        self.rx.robust_parsing = True
        self.now = 0.0

    def send(self, msg):
        self.face.receive(msg.pack(self.mav), self.now)

    def poll(self, dt=0.0):
        self.now += dt
        out = []
        for frame in self.face.poll(self.now):
            out += self.rx.parse_buffer(frame) or []
        return out

    def replies(self, kind, dt=0.0):
        return [m for m in self.poll(dt) if m.get_type() == kind]


@pytest.fixture
def gcs(base_vehicle):
    base_vehicle.set_mission(MISSION, [])
    base_vehicle.set_mode(12)
    face = VehicleMavlink(base_vehicle)
    g = Gcs(face)
    g.poll()  # drain the first telemetry burst
    return g


def test_heartbeat_and_streams(gcs):
    kinds = {}
    for _ in range(40):  # 4 s of virtual time
        for m in gcs.poll(0.1):
            kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    hb = [m for m in gcs.poll(1.0) if m.get_type() == "HEARTBEAT"][0]
    assert hb.type == M.MAV_TYPE_FIXED_WING and hb.autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.custom_mode == 12 and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.get_srcSystem() == 7 and hb.get_srcComponent() == 1
    # ArduPlane's 1 Hz of every group until a client asks for more
    assert 3 <= kinds["HEARTBEAT"] <= 5 and 3 <= kinds["GLOBAL_POSITION_INT"] <= 5 and 3 <= kinds["ATTITUDE"] <= 5
    for k in ("SYS_STATUS", "GPS_RAW_INT", "ATTITUDE", "VFR_HUD", "MISSION_CURRENT", "SYSTEM_TIME", "NAV_CONTROLLER_OUTPUT",
              "EKF_STATUS_REPORT", "RC_CHANNELS", "SERVO_OUTPUT_RAW", "BATTERY_STATUS", "WIND", "AHRS", "AHRS2", "AIRSPEED",
              "POSITION_TARGET_GLOBAL_INT", "POWER_STATUS", "RAW_IMU", "SCALED_IMU2", "SCALED_IMU3", "SCALED_PRESSURE2",
              "VIBRATION", "MEMINFO", "SIMSTATE", "AOA_SSA"):
        assert 3 <= kinds.get(k, 0) <= 5, k
    assert "EXTENDED_SYS_STATE" not in kinds  # ArduPlane sends it only when asked: MAVSDK's in-air is then unknown


def test_every_command_is_answered(gcs):
    def cmd(command, *p):
        p = list(p) + [0.0] * (7 - len(p))
        gcs.send(gcs.mav.command_long_encode(7, 1, command, 0, *p))
        (ack,) = gcs.replies("COMMAND_ACK")
        assert ack.command == command
        return ack.result

    assert cmd(M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_FAILED                       # in the air, as ArduPlane
    assert cmd(31337) == M.MAV_RESULT_UNSUPPORTED
    assert cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_FAILED           # no disarm in the air
    assert cmd(M.MAV_CMD_DO_SET_MODE, 1, 10) == M.MAV_RESULT_ACCEPTED             # AUTO without a mission:
    assert gcs.face.vehicle.mode.name == "RTL"                                     # complete at once, as ArduPlane
    assert cmd(M.MAV_CMD_DO_SET_MODE, 1, 2) == M.MAV_RESULT_FAILED                # a mode not flown here
    assert cmd(M.MAV_CMD_DO_SET_MODE, 1, 11) == M.MAV_RESULT_ACCEPTED             # RTL
    assert cmd(M.MAV_CMD_DO_CHANGE_SPEED, 0, 28) == M.MAV_RESULT_FAILED            # ArduPlane: only in AUTO and GUIDED
    # DO_REPOSITION outside GUIDED needs the change-mode flag, as in ArduPlane, and COMMAND_INT
    assert cmd(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, HOME[0] + 0.01, HOME[1], 50) == M.MAV_RESULT_UNSUPPORTED
    gcs.send(gcs.mav.command_int_encode(7, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                        -1, 0, 0, 0, int((HOME[0] + 0.01) * 1e7), int(HOME[1] * 1e7), 50.0))
    assert gcs.replies("COMMAND_ACK")[0].result == M.MAV_RESULT_FAILED
    gcs.send(gcs.mav.command_int_encode(7, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                        -1, 1, 0, 0, int((HOME[0] + 0.01) * 1e7), int(HOME[1] * 1e7), 50.0))
    assert gcs.replies("COMMAND_ACK")[0].result == M.MAV_RESULT_ACCEPTED
    assert gcs.face.vehicle.mode.name == "GUIDED"
    assert cmd(M.MAV_CMD_DO_CHANGE_SPEED, 0, 28) == M.MAV_RESULT_ACCEPTED
    assert gcs.face.vehicle.airspeed_cmd_mps == 28
    assert cmd(M.MAV_CMD_DO_CHANGE_SPEED, 0, 99) == M.MAV_RESULT_FAILED           # above AIRSPEED_MAX
    assert cmd(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED


def test_command_int_reposition_and_autopilot_version(gcs):
    gcs.send(gcs.mav.command_int_encode(7, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                        -1, 1, 0, 0, int((HOME[0] - 0.01) * 1e7), int(HOME[1] * 1e7), 80.0))
    msgs = gcs.poll()
    ack = [m for m in msgs if m.get_type() == "COMMAND_ACK"][0]
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert gcs.face.vehicle._nav.alt_m == pytest.approx(HOME[2] + 80.0)
    gcs.send(gcs.mav.command_long_encode(7, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0))
    (ver,) = gcs.replies("AUTOPILOT_VERSION")
    for bit in (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT, M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT, M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE,
                M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY, M.MAV_PROTOCOL_CAPABILITY_MAVLINK2):
        assert ver.capabilities & bit
    assert ver.capabilities == CAPABILITIES and ver.flight_sw_version >> 24 == 4


def test_set_message_interval(gcs):
    gcs.send(gcs.mav.command_long_encode(7, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_ATTITUDE, 500000, 0, 0, 0, 0, 0))
    gcs.poll()
    n = sum(1 for _ in range(40) for m in gcs.poll(0.1) if m.get_type() == "ATTITUDE")
    assert 7 <= n <= 9  # 2 Hz over 4 s
    gcs.send(gcs.mav.command_long_encode(7, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, M.MAVLINK_MSG_ID_ATTITUDE, -1, 0, 0, 0, 0, 0))
    gcs.poll()
    assert not any(m.get_type() == "ATTITUDE" for _ in range(20) for m in gcs.poll(0.1))


def _item(seq, mission_type=MISSION, lat=HOME[0], current=0):
    return M.MAVLink_mission_item_int_message(7, 1, seq, 6, 16, current, 1, 0, 0, 0, 0, int(lat * 1e7) + seq * 1000,
                                              int(HOME[1] * 1e7), 100.0, mission_type)


def test_upload_tolerates_duplicates_and_re_requests_on_timeout(gcs):
    gcs.send(gcs.mav.mission_count_encode(7, 1, 3, FENCE))
    (req,) = gcs.replies("MISSION_REQUEST_INT")
    assert (req.seq, req.mission_type) == (0, FENCE)
    gcs.send(_item(0, FENCE))
    (req,) = gcs.replies("MISSION_REQUEST_INT")
    assert req.seq == 1
    gcs.send(_item(0, FENCE))                   # a duplicate: said so, as ArduPilot does, and the upload goes on
    msgs = gcs.poll()
    assert [(m.get_type(), m.type) for m in msgs if m.get_type() == "MISSION_ACK"] == [("MISSION_ACK", M.MAV_MISSION_INVALID_SEQUENCE)]
    assert not [m for m in msgs if m.get_type() == "MISSION_REQUEST_INT"]
    assert gcs.replies("MISSION_REQUEST_INT", dt=UPLOAD_TIMEOUT_S / 2) == []
    assert [r.seq for r in gcs.replies("MISSION_REQUEST_INT", dt=UPLOAD_TIMEOUT_S)] == [1]  # re-request on timeout
    gcs.send(_item(1, FENCE))
    gcs.send(_item(2, FENCE))
    msgs = gcs.poll()
    ack = [m for m in msgs if m.get_type() == "MISSION_ACK"][0]
    assert ack.type == M.MAV_MISSION_ACCEPTED and ack.mission_type == FENCE
    assert [i.seq for i in gcs.face.vehicle.missions[FENCE]] == [0, 1, 2]
    assert gcs.face.vehicle.missions[MISSION] == []  # the mission itself is untouched


def test_download_clear_and_set_current(gcs):
    gcs.send(gcs.mav.mission_count_encode(7, 1, 3, MISSION))
    for seq in range(3):
        gcs.replies("MISSION_REQUEST_INT")
        gcs.send(_item(seq))
    gcs.poll()
    gcs.send(gcs.mav.mission_request_list_encode(7, 1, MISSION))
    (count,) = gcs.replies("MISSION_COUNT")
    assert count.count == 3
    gcs.send(gcs.mav.mission_request_int_encode(7, 1, 2, MISSION))
    (it,) = gcs.replies("MISSION_ITEM_INT")
    assert (it.seq, it.x, it.command) == (2, int(HOME[0] * 1e7) + 2000, 16)
    gcs.send(gcs.mav.mission_request_encode(7, 1, 1, MISSION))  # legacy, float degrees
    (old,) = gcs.replies("MISSION_ITEM")
    assert old.x == pytest.approx((int(HOME[0] * 1e7) + 1000) / 1e7)
    gcs.send(gcs.mav.mission_set_current_encode(7, 1, 2))
    (cur,) = gcs.replies("MISSION_CURRENT")
    assert cur.seq == 2
    gcs.send(gcs.mav.mission_clear_all_encode(7, 1, MISSION))
    assert gcs.replies("MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert gcs.face.vehicle.missions[MISSION] == []


def test_guided_goto_by_mission_item_current_2(gcs):
    gcs.send(_item(0, lat=HOME[0] + 0.02, current=2))
    assert gcs.replies("MISSION_ACK")[0].type == M.MAV_MISSION_ACCEPTED
    assert gcs.face.vehicle.mode.name == "GUIDED"
    assert gcs.face.vehicle.missions[MISSION] == []  # a go-to is not a mission item


def test_parameters(gcs):
    gcs.send(gcs.mav.param_request_list_encode(7, 1))
    values = {m.param_id: m.param_value for m in gcs.replies("PARAM_VALUE")}
    for name in ("MAV_SYSID", "ROLL_LIMIT_DEG", "WP_RADIUS", "WP_LOITER_RAD", "AIRSPEED_CRUISE"):
        assert name in values
    assert values["MAV_SYSID"] == 7
    gcs.send(gcs.mav.param_set_encode(7, 1, b"WP_RADIUS", 75.0, M.MAV_PARAM_TYPE_REAL32))
    assert gcs.replies("PARAM_VALUE")[0].param_value == 75.0
    # inconsistent: a cruise speed above AIRSPEED_MAX is held, and flown at AIRSPEED_MAX
    gcs.send(gcs.mav.param_set_encode(7, 1, b"AIRSPEED_CRUISE", 90.0, M.MAV_PARAM_TYPE_REAL32))
    assert gcs.replies("PARAM_VALUE")[0].param_value == 90.0
    assert gcs.face.vehicle.params["AIRSPEED_CRUISE"] == values["AIRSPEED_MAX"]
    gcs.send(gcs.mav.param_request_read_encode(7, 1, b"WP_RADIUS", -1))
    assert gcs.replies("PARAM_VALUE")[0].param_value == 75.0


def test_corrupt_and_unknown_frames_are_dropped_and_counted(gcs):
    rng = random.Random(3)
    good = gcs.mav.command_long_encode(7, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 12, 0, 0, 0, 0, 0).pack(gcs.mav)
    bad = bytearray(good)
    bad[-3] ^= 0xFF  # payload byte: CRC no longer matches
    gcs.face.receive(bytes(bad), gcs.now)
    # a frame of a message id this dialect does not have (a custom dialect's)
    unknown = bytearray(gcs.mav.heartbeat_encode(6, 8, 0, 0, 0).pack(gcs.mav))
    unknown[7:10] = (60001).to_bytes(3, "little")
    gcs.face.receive(bytes(unknown), gcs.now)
    noise = bytes(rng.randrange(256) for _ in range(300))
    gcs.face.receive(noise, gcs.now)
    before = gcs.face.vehicle.state.t_s
    for _ in range(50):
        gcs.face.vehicle.step()
    assert gcs.face.vehicle.state.t_s > before  # it keeps flying
    assert gcs.face.stats.bad >= 1
    for _ in range(3):  # valid traffic gets through again
        gcs.face.receive(good, gcs.now)
    acks = gcs.replies("COMMAND_ACK")
    assert acks and acks[-1].result == M.MAV_RESULT_ACCEPTED


QGC_WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t{lat0:.7f}\t{lon0:.7f}\t584.000000\t1
1\t0\t3\t16\t0\t0\t0\t0\t{lat1:.7f}\t{lon0:.7f}\t100.000000\t1
2\t0\t3\t16\t0\t0\t0\t0\t{lat1:.7f}\t{lon1:.7f}\t100.000000\t1
3\t0\t3\t178\t0\t22\t-1\t0\t0.000000\t0.000000\t0.000000\t1
4\t0\t3\t17\t0\t0\t0\t0\t{lat0:.7f}\t{lon1:.7f}\t120.000000\t1
"""


def test_qgc_wpl_file_through_pymavlinks_loader_over_udp(tmp_path):
    path = tmp_path / "mission.txt"
    path.write_text(QGC_WPL.format(lat0=HOME[0], lon0=HOME[1], lat1=HOME[0] + 0.01, lon1=HOME[1] + 0.01))
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == 5
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, dialect="ardupilotmega")
    vehicle = Vehicle.air_start(3, "disomp_uav", *HOME, heading_deg=0.0)
    face = VehicleMavlink(vehicle)
    link = UdpLink(f"udpout:127.0.0.1:{port}")
    stop = threading.Event()
    th = threading.Thread(target=run_realtime, args=(vehicle, face, link, 5.0), kwargs={"stop": stop.is_set, "seconds": 600.0}, daemon=True)
    th.start()
    try:
        assert gcs.wait_heartbeat(timeout=10) is not None
        gcs.target_system, gcs.target_component = 3, 1
        gcs.mav.mission_count_send(3, 1, loader.count())
        t_end = time.monotonic() + 20.0
        ack = None
        while time.monotonic() < t_end and ack is None:
            msg = gcs.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=1.0)
            if msg is None:
                continue
            if msg.get_type() == "MISSION_ACK":
                ack = msg
            else:
                wp = loader.wp(msg.seq)
                wp.target_system, wp.target_component = 3, 1
                gcs.mav.send(wp)
        assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
        got = vehicle.missions[MISSION]
        assert [i.command for i in got] == [16, 16, 16, 178, 17]
        # the legacy MISSION_ITEM carries float32 degrees: about 1e-6 deg (0.1 m) of rounding
        assert [i.x / 1e7 for i in got] == pytest.approx([loader.wp(k).x for k in range(5)], abs=5e-6)
        assert got[3].param2 == 22
    finally:
        stop.set()
        th.join(timeout=10)
        link.close()
        gcs.close()


def test_every_client_on_a_udpin_port_gets_telemetry_and_a_taken_port_is_an_error():
    from disomp_mav.mavlink.links import LinkError, open_link

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    vehicle = Vehicle.air_start(4, "disomp_uav", *HOME, heading_deg=0.0)
    face = VehicleMavlink(vehicle)
    link = open_link(f"udpin:127.0.0.1:{port}", udp_peers="recent")
    with pytest.raises(LinkError, match="in use"):
        open_link(f"udpin:127.0.0.1:{port}", udp_peers="recent")  # a second vehicle on the same port
    stop = threading.Event()
    th = threading.Thread(target=run_realtime, args=(vehicle, face, link, 5.0), kwargs={"stop": stop.is_set, "seconds": 600.0},
                          daemon=True)
    th.start()
    clients = [mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190 + k,
                                          dialect="ardupilotmega") for k in range(2)]
    try:
        heard = [0, 0]
        clients[0].mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # heard once, then only listens
        t_end = time.monotonic() + 8.0
        while time.monotonic() < t_end and min(heard) < 3:
            clients[1].mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # the last sender, always
            for k, c in enumerate(clients):
                while (m := c.recv_match(type="HEARTBEAT", blocking=False)) is not None:
                    heard[k] += m.get_srcSystem() == 4
            time.sleep(0.05)
        assert min(heard) >= 3, heard  # the second client did not take the telemetry from the first
    finally:
        stop.set()
        th.join(timeout=10)
        link.close()
        for c in clients:
            c.close()
