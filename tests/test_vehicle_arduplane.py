"""The vehicle as ArduPlane's clients know it: each behaviour here was measured on ArduPlane
SITL or read in ArduPilot's source, and docs/arduplane.md lists them. The vehicle flies on
the real flight model, in lockstep, and talks real pymavlink framing in memory."""

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from vehicles.mavlink_face import BANNER, CAPACITY, UPLOAD_GIVE_UP_S, UPLOAD_TIMEOUT_S, VehicleMavlink
from vehicles.modes import Mode
from vehicles.vehicle import FENCE, MISSION, Vehicle

HOME = (-35.363261, 149.165230, 584.0)
SYSID = 3


class Gcs:
    """A ground station (sysid 255) talking to a vehicle that flies while it listens."""

    def __init__(self, vehicle: Vehicle, sysid: int = 255, compid: int = 190, **face):
        self.v = vehicle
        self.face = VehicleMavlink(vehicle, **face)
        self.mav = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.rx = M.MAVLink(None)
        self.log: list = []          # every message the vehicle sent, in order, with its time

    def send(self, msg, mav=None):
        self.face.receive(msg.pack(mav or self.mav), self.v.state.t_s)
        return self.drain()

    def drain(self) -> list:
        got = []
        for frame in self.face.poll(self.v.state.t_s):
            got += self.rx.parse_buffer(frame) or []
        self.log += [(self.v.state.t_s, m) for m in got]
        return got

    def fly(self, seconds: float, until=None) -> list:
        got = []
        t_end = self.v.state.t_s + seconds
        while self.v.state.t_s < t_end:
            self.v.step()
            new = self.drain()
            got += new
            if until is not None and until(new):
                break
        return got

    def texts(self) -> list[str]:
        return [m.text for _, m in self.log if m.get_type() == "STATUSTEXT"]

    def command(self, command, *p):
        p = list(p) + [0.0] * (7 - len(p))
        (ack,) = [m for m in self.send(self.mav.command_long_encode(SYSID, 1, command, 0, *p)) if m.get_type() == "COMMAND_ACK"]
        return ack.result

    def upload(self, items, mission_type=MISSION):
        """Upload as a client does: answer each request; the last MISSION_ACK's result."""
        got = self.send(self.mav.mission_count_encode(SYSID, 1, len(items), mission_type))
        for _ in range(len(items) + 1):
            acks = [m for m in got if m.get_type() == "MISSION_ACK"]
            if acks:
                return acks[-1].type
            (req,) = [m for m in got if m.get_type() == "MISSION_REQUEST_INT"]
            it = items[req.seq]
            got = self.send(M.MAVLink_mission_item_int_message(SYSID, 1, req.seq, *it, mission_type))
        raise AssertionError("no MISSION_ACK")

    def download(self, mission_type=MISSION):
        (count,) = [m for m in self.send(self.mav.mission_request_list_encode(SYSID, 1, mission_type)) if m.get_type() == "MISSION_COUNT"]
        out = []
        for seq in range(count.count):
            (it,) = [m for m in self.send(self.mav.mission_request_int_encode(SYSID, 1, seq, mission_type))
                     if m.get_type() == "MISSION_ITEM_INT"]
            out.append(it)
        return out


def _vehicle():
    return Vehicle.air_start(SYSID, "disomp_uav", *HOME, heading_deg=0.0)


def _wp(v, n, e, alt=100.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=M.MAV_CMD_NAV_WAYPOINT):
    lat, lon = v.fdm.global_of(n, e)
    # (frame, command, current, autocontinue, param1..4, x, y, z)
    return (frame, command, 0, 1, 0.0, 0.0, 0.0, 0.0, int(round(lat * 1e7)), int(round(lon * 1e7)), alt)


def _home_item():
    return (M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, int(HOME[0] * 1e7), int(HOME[1] * 1e7), HOME[2])


def test_the_banner_is_the_first_thing_said():
    g = Gcs(_vehicle())
    first = g.drain()
    texts = [m for m in first if m.get_type() == "STATUSTEXT"]
    assert texts and texts[0].text == BANNER and BANNER.startswith("ArduPlane V4.")


def test_mission_complete_changes_mode_to_rtl_and_each_item_is_reached_once():
    v = _vehicle()
    g = Gcs(v)
    items = [_home_item(), _wp(v, 700, 0), _wp(v, 700, 700)]
    assert g.upload(items) == M.MAV_MISSION_ACCEPTED
    assert "Flight plan received" in g.texts()
    assert g.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    g.fly(240.0, until=lambda new: v.mode is Mode.RTL)
    assert v.mode is Mode.RTL
    g.fly(10.0)  # ten seconds more in RTL: nothing reached again
    reached = [m.seq for _, m in g.log if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1, 2]
    texts = g.texts()
    assert texts.count("Mission complete, changing mode to RTL") == 1
    assert "Mission: 1 WP" in texts and "Mission: 2 WP" in texts
    dists = [int(t.split("dist ")[1].rstrip("m")) for t in texts if t.startswith("Reached waypoint #")]
    assert len(dists) == 2 and all(0 <= d <= v.params["WP_RADIUS"] + 30 for d in dists)
    beats = [m for _, m in g.log if m.get_type() == "HEARTBEAT"]
    assert beats[-1].custom_mode == Mode.RTL
    # and RTL flies home
    g.fly(200.0, until=lambda new: math.hypot(v.state.north_m, v.state.east_m) < 300.0)
    assert math.hypot(v.state.north_m, v.state.east_m) < 300.0


@pytest.mark.parametrize("how", ["DO_SET_MODE", "MISSION_START"])
def test_auto_with_no_mission_is_accepted_and_goes_rtl(how):
    g = Gcs(_vehicle())
    g.drain()
    if how == "DO_SET_MODE":
        result = g.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.AUTO)
    else:
        result = g.command(M.MAV_CMD_MISSION_START)
    assert result == M.MAV_RESULT_ACCEPTED
    assert g.v.mode is Mode.RTL
    assert "Mission complete, changing mode to RTL" in g.texts()


def test_download_gives_home_in_item_0_and_the_float_frames():
    v = _vehicle()
    g = Gcs(v)
    uploaded = [(M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0.0),  # a client's placeholder home
                _wp(v, 500, 0), _wp(v, 500, 500, alt=HOME[2] + 120.0, frame=M.MAV_FRAME_GLOBAL_INT),
                (M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, 0.0, 22.0, -1.0, 0.0, 0, 0, 0.0)]
    assert g.upload(uploaded) == M.MAV_MISSION_ACCEPTED
    down = g.download()
    assert len(down) == 4
    home = down[0]
    assert (home.frame, home.command) == (M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT)
    assert (home.x, home.y) == (int(round(HOME[0] * 1e7)), int(round(HOME[1] * 1e7))) and home.z == pytest.approx(HOME[2])
    assert down[1].frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT       # sent as GLOBAL_RELATIVE_ALT_INT (6)
    assert down[2].frame == M.MAV_FRAME_GLOBAL                    # sent as GLOBAL_INT (5)
    # a command without a location comes back in frame GLOBAL with no position, its kept params as sent
    assert (down[3].frame, down[3].x, down[3].y, down[3].z) == (M.MAV_FRAME_GLOBAL, 0, 0, 0.0)
    assert (down[3].param1, down[3].param2, down[3].param3) == (0.0, 22.0, -1.0)
    assert [(d.x, d.y, d.z) for d in down[1:3]] == [(u[8], u[9], u[10]) for u in uploaded[1:3]]


def test_an_empty_mission_has_no_items_yet_home_is_given_when_asked_for():
    """ArduPlane 4.8 (measured): MISSION_COUNT 0 with no mission, after a clear and after an
    empty upload (which it acknowledges with "Flight plan received"); item 0 is still home."""
    v = _vehicle()
    g = Gcs(v)
    assert g.download() == []
    (home,) = [m for m in g.send(g.mav.mission_request_int_encode(SYSID, 1, 0, MISSION)) if m.get_type() == "MISSION_ITEM_INT"]
    assert home.seq == 0 and (home.x, home.y) == (int(round(HOME[0] * 1e7)), int(round(HOME[1] * 1e7)))
    # an item beyond the mission: ArduPilot says how many there are, and MAV_MISSION_ERROR
    got = g.send(g.mav.mission_request_int_encode(SYSID, 1, 5, MISSION))
    assert [m.count for m in got if m.get_type() == "MISSION_COUNT"] == [0]
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_ERROR]
    assert g.upload([_home_item(), _wp(v, 500, 0)]) == M.MAV_MISSION_ACCEPTED
    assert len(g.download()) == 2
    assert [m.type for m in g.send(g.mav.mission_clear_all_encode(SYSID, 1, MISSION))] == [M.MAV_MISSION_ACCEPTED]
    assert g.download() == []
    assert g.upload([_home_item(), _wp(v, 500, 0)]) == M.MAV_MISSION_ACCEPTED
    assert g.upload([]) == M.MAV_MISSION_ACCEPTED
    assert g.download() == [] and g.texts()[-1] == "Flight plan received"


def test_a_download_marks_no_item_current_and_mission_current_counts_without_home():
    v = _vehicle()
    g = Gcs(v)
    assert g.upload([_home_item(), _wp(v, 500, 0), _wp(v, 500, 500)]) == M.MAV_MISSION_ACCEPTED
    assert [it.current for it in g.download()] == [0, 0, 0]
    (cur,) = [m for m in g.send(g.mav.command_long_encode(SYSID, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                                          M.MAVLINK_MSG_ID_MISSION_CURRENT, 0, 0, 0, 0, 0, 0))
              if m.get_type() == "MISSION_CURRENT"]
    assert (cur.total, cur.mission_state) == (2, M.MISSION_STATE_NOT_STARTED)
    assert g.upload([]) == M.MAV_MISSION_ACCEPTED
    (cur,) = [m for m in g.send(g.mav.command_long_encode(SYSID, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                                          M.MAVLINK_MSG_ID_MISSION_CURRENT, 0, 0, 0, 0, 0, 0))
              if m.get_type() == "MISSION_CURRENT"]
    assert (cur.total, cur.mission_state) == (0, M.MISSION_STATE_NO_MISSION)


def test_an_item_after_the_upload_ended_gets_mission_error():
    v = _vehicle()
    g = Gcs(v)
    assert g.upload([_home_item(), _wp(v, 500, 0)]) == M.MAV_MISSION_ACCEPTED
    got = g.send(M.MAVLink_mission_item_int_message(SYSID, 1, 1, *_wp(v, 600, 0), MISSION))
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_ERROR]
    assert len(g.download()) == 2  # the mission held is untouched


def test_a_wrong_sequence_number_gets_invalid_sequence():
    v = _vehicle()
    g = Gcs(v)
    g.send(g.mav.mission_count_encode(SYSID, 1, 3, MISSION))
    got = g.send(M.MAVLink_mission_item_int_message(SYSID, 1, 2, *_wp(v, 100, 0), MISSION))  # 0 was asked for
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_INVALID_SEQUENCE]
    # the upload is still open: item 0 is still wanted, and taken
    got = g.send(M.MAVLink_mission_item_int_message(SYSID, 1, 0, *_home_item(), MISSION))
    assert [m.seq for m in got if m.get_type() == "MISSION_REQUEST_INT"] == [1]


def test_a_count_beyond_capacity_is_refused_with_no_space_at_once():
    g = Gcs(_vehicle())
    got = g.send(g.mav.mission_count_encode(SYSID, 1, CAPACITY[MISSION] + 1, MISSION))
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_NO_SPACE]
    assert f"Only {CAPACITY[MISSION]} items are supported" in g.texts()
    assert not [m for m in g.fly(3.0) if m.get_type().startswith("MISSION_REQUEST")]
    got = g.send(g.mav.mission_count_encode(SYSID, 1, CAPACITY[FENCE] + 1, FENCE))
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_NO_SPACE]


def test_one_uploader_at_a_time_and_no_download_during_an_upload():
    v = _vehicle()
    g = Gcs(v)
    other = M.MAVLink(None, srcSystem=255, srcComponent=191)  # another program on the ground station
    g.send(g.mav.mission_count_encode(SYSID, 1, 2, MISSION))
    got = g.send(other.mission_count_encode(SYSID, 1, 2, MISSION), mav=other)
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_DENIED]
    got = g.send(M.MAVLink_mission_item_int_message(SYSID, 1, 0, *_home_item(), MISSION), mav=other)
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_DENIED]
    got = g.send(other.mission_request_list_encode(SYSID, 1, MISSION), mav=other)
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_DENIED]
    got = g.send(other.mission_clear_all_encode(SYSID, 1, MISSION), mav=other)
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_ERROR]
    # the first uploader finishes
    g.send(M.MAVLink_mission_item_int_message(SYSID, 1, 0, *_home_item(), MISSION))
    got = g.send(M.MAVLink_mission_item_int_message(SYSID, 1, 1, *_wp(v, 300, 0), MISSION))
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_ACCEPTED]


def test_an_upload_that_stops_is_re_requested_every_second_then_cancelled_with_a_warning():
    v = _vehicle()
    g = Gcs(v)
    t0 = v.state.t_s
    g.send(g.mav.mission_count_encode(SYSID, 1, 3, MISSION))
    got = g.fly(UPLOAD_GIVE_UP_S + 1.0)
    reqs = [m for m in got if m.get_type() == "MISSION_REQUEST_INT"]
    assert UPLOAD_GIVE_UP_S / UPLOAD_TIMEOUT_S - 2 <= len(reqs) <= UPLOAD_GIVE_UP_S / UPLOAD_TIMEOUT_S
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_OPERATION_CANCELLED]
    assert "Mission upload timeout" in g.texts()
    cancelled_at = [t for t, m in g.log if m.get_type() == "MISSION_ACK"][0]
    assert cancelled_at - t0 == pytest.approx(UPLOAD_GIVE_UP_S, abs=0.05)


# ---------------------------------------------------------------------- identity and parameters

def test_heartbeat_base_mode_is_arduplanes():
    g = Gcs(_vehicle())
    (hb,) = [m for m in g.drain() if m.get_type() == "HEARTBEAT"]
    assert hb.custom_mode == Mode.LOITER and hb.base_mode == 217  # ArduPlane armed in LOITER
    assert hb.system_status == M.MAV_STATE_ACTIVE


def test_autopilot_version_states_the_firmware_emulated_and_our_build():
    g = Gcs(_vehicle())
    got = g.send(g.mav.command_long_encode(SYSID, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                           0, 0, 0, 0, 0, 0))
    (ver,) = [m for m in got if m.get_type() == "AUTOPILOT_VERSION"]
    assert ver.flight_sw_version == 0x04080000  # 4.8.0, dev: ArduPlane 4.8 SITL's, measured
    assert bytes(ver.flight_custom_version).rstrip(b"\0").decode() in BANNER
    assert not ver.capabilities & M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT  # not handled here


def test_parameters_go_with_arduplanes_types_and_the_banner():
    from vehicles.params import INT8, INT16, REAL32

    g = Gcs(_vehicle())
    g.drain()
    got = g.send(g.mav.param_request_list_encode(SYSID, 1))
    assert [m.text for m in got if m.get_type() == "STATUSTEXT"] == [BANNER]
    types = {m.param_id: m.param_type for m in got if m.get_type() == "PARAM_VALUE"}
    for name in ("WP_RADIUS", "WP_LOITER_RAD", "AIRSPEED_MIN", "AIRSPEED_MAX", "RTL_RADIUS", "MAV_SYSID",
                 "MAV_GCS_SYSID", "MAV1_POSITION", "MAV1_EXTRA1"):
        assert types[name] == INT16, name
    assert types["MAV_OPTIONS"] == INT16 and types["FENCE_ENABLE"] == INT8
    for name in ("ROLL_LIMIT_DEG", "AIRSPEED_CRUISE", "RTL_ALTITUDE", "PTCH_LIM_MAX_DEG", "FENCE_RADIUS"):
        assert types[name] == REAL32, name
    # an integer parameter holds integers, cut toward zero, as ArduPilot stores it
    got = g.send(g.mav.param_set_encode(SYSID, 1, b"WP_RADIUS", 70.6, INT16))
    (pv,) = [m for m in got if m.get_type() == "PARAM_VALUE"]
    assert (pv.param_value, pv.param_type, pv.param_index) == (70.0, INT16, 65535)


def test_an_unknown_parameter_gets_param_error_does_not_exist():
    g = Gcs(_vehicle())
    for msg in (g.mav.param_request_read_encode(SYSID, 1, b"NO_SUCH_PARAM", -1),
                g.mav.param_set_encode(SYSID, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)):
        got = g.send(msg)
        (err,) = [m for m in got if m.get_type() == "PARAM_ERROR"]
        assert err.param_id == "NO_SUCH_PARAM" and err.error == M.MAV_PARAM_ERROR_DOES_NOT_EXIST
        assert not [m for m in got if m.get_type() == "PARAM_VALUE"]


def test_a_plain_vehicle_takes_commands_from_any_sysid_as_arduplane_does():
    v = _vehicle()
    g = Gcs(v)
    assert v.params["MAV_OPTIONS"] == 0
    for sysid in (245, 42, 1):  # MAVSDK's ground station, a script's, another vehicle's
        mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
        got = g.send(mav.command_long_encode(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0), mav=mav)
        assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED], sysid
    assert not g.face.stats.refused_sysids


def test_only_the_ground_station_and_the_vehicles_own_system_may_command():
    v = _vehicle()
    assert v.params.set("MAV_OPTIONS", 1)  # as disomp sitl gives its vehicles
    g = Gcs(v)
    stranger = M.MAVLink(None, srcSystem=42, srcComponent=190)
    planner = M.MAVLink(None, srcSystem=SYSID, srcComponent=191)
    for mav in (stranger,):
        got = g.send(mav.command_long_encode(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0), mav=mav)
        assert not [m for m in got if m.get_type() == "COMMAND_ACK"] and v.mode is Mode.LOITER
        g.send(mav.command_long_encode(SYSID, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0), mav=mav)
        assert v.armed
        g.send(mav.param_set_encode(SYSID, 1, b"ROLL_LIMIT_DEG", 80.0, M.MAV_PARAM_TYPE_REAL32), mav=mav)
        assert v.params["ROLL_LIMIT_DEG"] != 80.0
    assert g.face.stats.refused_sysids[42] == 3
    got = g.send(planner.command_long_encode(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0), mav=planner)
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED] and v.mode is Mode.RTL
    # MAV_GCS_SYSID names the ground station; MAV_OPTIONS 0 hears everyone, as ArduPlane's default
    g.send(g.mav.param_set_encode(SYSID, 1, b"MAV_GCS_SYSID", 42.0, M.MAV_PARAM_TYPE_INT16))
    got = g.send(stranger.command_long_encode(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.LOITER, 0, 0, 0, 0, 0), mav=stranger)
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]
    got = g.send(g.mav.command_long_encode(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0))
    assert not [m for m in got if m.get_type() == "COMMAND_ACK"]  # 255 is no longer the ground station
    other = M.MAVLink(None, srcSystem=99, srcComponent=190)
    g.send(stranger.param_set_encode(SYSID, 1, b"MAV_OPTIONS", 0.0, M.MAV_PARAM_TYPE_INT8), mav=stranger)
    got = g.send(other.command_long_encode(SYSID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0), mav=other)
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]


def test_ground_stations_may_be_a_range_of_sysids():
    v = _vehicle()
    for name, value in (("MAV_OPTIONS", 1), ("MAV_GCS_SYSID", 240), ("MAV_GCS_SYSID_HI", 250)):
        assert v.params.set(name, value)
    g = Gcs(v)
    for sysid, heard in ((239, False), (240, True), (245, True), (250, True), (251, False), (255, False)):
        mav = M.MAVLink(None, srcSystem=sysid, srcComponent=190)
        got = g.send(mav.command_long_encode(SYSID, 1, M.MAV_CMD_NAV_LOITER_UNLIM, 0, 0, 0, 0, 0, 0, 0, 0), mav=mav)
        assert bool([m for m in got if m.get_type() == "COMMAND_ACK"]) == heard, sysid


def test_the_4_5_names_are_presented_when_asked_for():
    """ArduPlane 4.5's SYSID_THISMAV, SYSID_MYGCS, SYSID_ENFORCE (INT8), SR0_*; no MAV_GCS_SYSID_HI."""
    from vehicles.params import INT8, INT16

    v = _vehicle()
    g = Gcs(v, param_names="4.5")
    got = g.send(g.mav.param_request_list_encode(SYSID, 1))
    listed = {m.param_id: (m.param_type, m.param_index, m.param_count) for m in got if m.get_type() == "PARAM_VALUE"}
    assert {"SYSID_THISMAV", "SYSID_MYGCS", "SYSID_ENFORCE", "SR0_POSITION", "SR0_EXTRA1"} <= set(listed)
    assert not {"MAV_SYSID", "MAV_GCS_SYSID", "MAV_GCS_SYSID_HI", "MAV_OPTIONS", "MAV1_POSITION"} & set(listed)
    assert listed["SYSID_ENFORCE"][0] == INT8 and listed["SYSID_THISMAV"][0] == INT16
    assert sorted(i for _, i, _ in listed.values()) == list(range(len(listed))) and {n for _, _, n in listed.values()} == {len(listed)}
    got = g.send(g.mav.param_set_encode(SYSID, 1, b"SR0_POSITION", 5.0, M.MAV_PARAM_TYPE_INT16))
    assert [(m.param_id, m.param_value) for m in got if m.get_type() == "PARAM_VALUE"] == [("SR0_POSITION", 5.0)]
    assert v.params["MAV1_POSITION"] == 5
    for name in (b"MAV1_POSITION", b"MAV_GCS_SYSID_HI"):  # 4.8's names are unknown to a 4.5 face
        got = g.send(g.mav.param_request_read_encode(SYSID, 1, name, -1))
        assert [m.error for m in got if m.get_type() == "PARAM_ERROR"] == [M.MAV_PARAM_ERROR_DOES_NOT_EXIST]
    with pytest.raises(ValueError):
        VehicleMavlink(v, param_names="4.6")


def test_a_simulated_battery_drains_with_the_throttle():
    v = _vehicle()
    g = Gcs(v)
    got = g.fly(60.0)
    bat = [m for m in got if m.get_type() == "BATTERY_STATUS"]
    sys_ = [m for m in got if m.get_type() == "SYS_STATUS"]
    assert len(bat) >= 50 and len(sys_) >= 50
    first, last = bat[0], bat[-1]
    assert 12000 < last.voltages[0] < first.voltages[0] <= 12600  # sagging under load, falling as it is used
    assert 0 < last.current_battery < 2500 and last.current_consumed > first.current_consumed >= 0
    assert 90 <= last.battery_remaining <= 100 and last.battery_remaining == sys_[-1].battery_remaining
    assert sys_[-1].voltage_battery == last.voltages[0] and last.energy_consumed > 0
    # the capacity is BATT_CAPACITY's: a tenth of it reads a tenth as full
    g.send(g.mav.param_set_encode(SYSID, 1, b"BATT_CAPACITY", 33.0, M.MAV_PARAM_TYPE_INT32))
    bat = [m for m in g.fly(2.0) if m.get_type() == "BATTERY_STATUS"]
    assert bat[-1].battery_remaining < last.battery_remaining


def test_system_time_runs_from_the_epoch_it_is_given():
    v = _vehicle()
    g = Gcs(v, epoch_us=1_800_000_000e6)
    (st,) = [m for m in g.fly(1.5) if m.get_type() == "SYSTEM_TIME"][-1:]
    assert st.time_unix_usec == pytest.approx(1_800_000_000e6 + st.time_boot_ms * 1e3, abs=2e4)


def test_commands_arduplane_refuses_in_the_air_or_without_a_mission():
    g = Gcs(_vehicle())
    assert g.command(M.MAV_CMD_DO_SET_MISSION_CURRENT, 1) == M.MAV_RESULT_DENIED  # no such item
    assert g.command(M.MAV_CMD_PREFLIGHT_CALIBRATION, 0, 0, 1) == M.MAV_RESULT_FAILED
    assert g.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 50) == M.MAV_RESULT_FAILED


@pytest.mark.parametrize("opcode, reply", [(1, (128, None)), (2, (128, None)), (3, (129, 10)), (4, (129, 10)),
                                           (5, (129, 4)), (99, (129, 7))])
def test_ftp_has_no_files_and_says_so_at_once(opcode, reply):
    g = Gcs(_vehicle())
    req = (bytes([7, 0, 0, opcode, 1, 0, 0, 0]) + bytes(4) + b"/").ljust(251, b"\0")
    got = g.send(g.mav.file_transfer_protocol_encode(0, SYSID, 1, list(req)))
    (ftp,) = [m for m in got if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    p = bytes(ftp.payload)
    assert (ftp.target_system, int.from_bytes(p[0:2], "little"), p[5]) == (255, 8, opcode)  # seq + 1, the request's opcode
    assert (p[3], p[12] if p[4] else None) == reply


def test_sysid_thismav_takes_effect():
    v = _vehicle()
    g = Gcs(v)
    g.send(g.mav.param_set_encode(SYSID, 1, b"MAV_SYSID", 9.0, M.MAV_PARAM_TYPE_INT16))
    v.step()
    beats = [m for m in g.fly(1.5) if m.get_type() == "HEARTBEAT"]
    assert beats and all(m.get_srcSystem() == 9 for m in beats)
    got = g.send(g.mav.command_long_encode(9, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, Mode.RTL, 0, 0, 0, 0, 0))
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]


# ---------------------------------------------------------------------- streams

def _rates(g, seconds=4.0):
    counts = {}
    for m in g.fly(seconds):
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    return {k: n / seconds for k, n in counts.items()}


def test_request_data_stream_sets_the_mav1_parameters_and_their_groups():
    v = _vehicle()
    g = Gcs(v)
    g.fly(1.0)
    g.send(g.mav.request_data_stream_encode(SYSID, 1, M.MAV_DATA_STREAM_ALL, 4, 1))
    r = _rates(g)
    for name in ("GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "SYS_STATUS", "SERVO_OUTPUT_RAW", "EKF_STATUS_REPORT",
                 "NAV_CONTROLLER_OUTPUT", "WIND"):
        assert 3.5 <= r[name] <= 4.5, (name, r[name])
    assert v.params["MAV1_POSITION"] == 4 and v.params["MAV1_EXTRA3"] == 4
    assert 0.75 <= r["HEARTBEAT"] <= 1.25
    g.send(g.mav.request_data_stream_encode(SYSID, 1, M.MAV_DATA_STREAM_POSITION, 0, 0))  # stop one group
    r = _rates(g)
    assert "GLOBAL_POSITION_INT" not in r and 3.5 <= r["ATTITUDE"] <= 4.5
    # and a PARAM_SET of an MAV1_ parameter takes effect at once
    g.send(g.mav.param_set_encode(SYSID, 1, b"MAV1_POSITION", 2.0, M.MAV_PARAM_TYPE_INT16))
    r = _rates(g)
    assert 1.5 <= r["GLOBAL_POSITION_INT"] <= 2.5


def test_message_intervals_as_arduplane_answers_them():
    g = Gcs(_vehicle())

    def interval(msgid):
        got = g.send(g.mav.command_long_encode(SYSID, 1, M.MAV_CMD_GET_MESSAGE_INTERVAL, 0, msgid, 0, 0, 0, 0, 0, 0))
        (ack,) = [m for m in got if m.get_type() == "COMMAND_ACK"]
        (mi,) = [m for m in got if m.get_type() == "MESSAGE_INTERVAL"]
        return ack.result, mi.interval_us

    assert interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == (M.MAV_RESULT_ACCEPTED, 1000000)  # MAV1_POSITION 1 Hz
    assert interval(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE) == (M.MAV_RESULT_ACCEPTED, -1)       # not streamed
    assert interval(60001)[0] == M.MAV_RESULT_FAILED
    assert g.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 500000) == M.MAV_RESULT_ACCEPTED
    assert interval(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE) == (M.MAV_RESULT_ACCEPTED, 500000)
    r = _rates(g)
    assert 1.5 <= r["EXTENDED_SYS_STATE"] <= 2.5
    assert g.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 60001, 100000) == M.MAV_RESULT_DENIED
    assert g.command(M.MAV_CMD_REQUEST_MESSAGE, 60001) == M.MAV_RESULT_FAILED


def test_timesync_requests_are_sent_and_answered():
    g = Gcs(_vehicle())
    reqs = [m for m in g.fly(25.0) if m.get_type() == "TIMESYNC"]
    assert 2 <= len(reqs) <= 3 and all(m.tc1 == 0 for m in reqs)
    got = g.send(g.mav.timesync_encode(0, 123456789))
    (ans,) = [m for m in got if m.get_type() == "TIMESYNC"]
    assert ans.ts1 == 123456789 and ans.tc1 == pytest.approx(g.v.state.t_s * 1e9, abs=1e7)


def test_nav_controller_output_gives_the_waypoint_distance():
    v = _vehicle()
    g = Gcs(v)
    lat, lon = v.fdm.global_of(2000.0, 0.0)
    got = g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                          -1, 1, 0, 0, int(lat * 1e7), int(lon * 1e7), 100.0))
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]
    outs = [m for m in g.fly(2.0) if m.get_type() == "NAV_CONTROLLER_OUTPUT"]
    assert outs
    d = math.hypot(2000.0 - v.state.north_m, v.state.east_m)
    assert outs[-1].wp_dist == pytest.approx(d, abs=30.0)
    want = math.degrees(math.atan2(-v.state.east_m, 2000.0 - v.state.north_m)) % 360.0
    assert abs((outs[-1].target_bearing - want + 180.0) % 360.0 - 180.0) < 5.0


# ---------------------------------------------------------------------- commands

def test_rtl_and_loiter_unlim_commands_change_mode():
    g = Gcs(_vehicle())
    assert g.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED and g.v.mode is Mode.RTL
    assert g.command(M.MAV_CMD_NAV_LOITER_UNLIM) == M.MAV_RESULT_ACCEPTED and g.v.mode is Mode.LOITER


def test_set_mode_answers_as_arduplane():
    g = Gcs(_vehicle())
    assert g.command(M.MAV_CMD_DO_SET_MODE, 0, Mode.RTL) == M.MAV_RESULT_DENIED          # no custom-mode flag
    assert g.command(M.MAV_CMD_DO_SET_MODE, 1, 9) == M.MAV_RESULT_FAILED                 # no such mode
    assert "No such mode 9" in g.texts()
    assert g.command(M.MAV_CMD_DO_SET_MODE, 1, 5) == M.MAV_RESULT_FAILED                 # FBWA: not flown here
    assert g.v.mode is Mode.LOITER


def test_change_speed_default_and_groundspeed():
    v = _vehicle()
    g = Gcs(v)
    assert g.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20) == M.MAV_RESULT_FAILED  # in LOITER
    lat, lon = v.fdm.global_of(3000.0, 0.0)
    g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                    -1, 1, 0, 0, int(lat * 1e7), int(lon * 1e7), 100.0))
    assert g.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, 20) == M.MAV_RESULT_ACCEPTED and v.airspeed_cmd_mps == 20
    assert "Set airspeed 20 m/s" in g.texts()
    assert g.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, -2) == M.MAV_RESULT_ACCEPTED
    assert v.airspeed_cmd_mps == v.params["AIRSPEED_CRUISE"]
    # a groundspeed is a minimum groundspeed: the airspeed demand rises to keep it
    assert g.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, 29) == M.MAV_RESULT_ACCEPTED
    assert v.params["MIN_GROUNDSPEED"] == 29 and v.airspeed_cmd_mps == v.params["AIRSPEED_CRUISE"]
    g.fly(25.0)
    assert v.state.groundspeed_mps == pytest.approx(29.0, abs=1.5)


def test_set_home_and_get_home_position():
    v = _vehicle()
    g = Gcs(v)
    lat, lon = v.fdm.global_of(1000.0, 1000.0)
    got = g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0,
                                          int(lat * 1e7), int(lon * 1e7), HOME[2] + 10.0))
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]
    (hp,) = [m for m in got if m.get_type() == "HOME_POSITION"]  # told at once
    assert (hp.latitude, hp.longitude, hp.altitude) == (int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((HOME[2] + 10) * 1000)))
    assert g.command(M.MAV_CMD_GET_HOME_POSITION) == M.MAV_RESULT_ACCEPTED
    # RTL goes to the new home, at RTL_ALTITUDE above it
    assert g.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    g.fly(200.0, until=lambda new: math.hypot(v.state.north_m - 1000.0, v.state.east_m - 1000.0) < 250.0)
    assert math.hypot(v.state.north_m - 1000.0, v.state.east_m - 1000.0) < 250.0
    assert g.command(M.MAV_CMD_DO_SET_HOME, 1) == M.MAV_RESULT_ACCEPTED  # here
    assert v.home[:2] == (v.state.lat_deg, v.state.lon_deg)
    far_lat, far_lon = v.fdm.global_of(500_000.0, 0.0)
    got = g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0,
                                          int(far_lat * 1e7), int(far_lon * 1e7), HOME[2]))
    assert [m.result for m in got if m.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_FAILED]


def test_mission_start_with_a_range_is_denied():
    g = Gcs(_vehicle())
    assert g.command(M.MAV_CMD_MISSION_START, 2, 3) == M.MAV_RESULT_DENIED
    assert g.v.mode is Mode.LOITER


# ---------------------------------------------------------------------- parameters that act

def test_rtl_radius_and_altitude_minus_one():
    v = _vehicle()
    g = Gcs(v)
    g.send(g.mav.param_set_encode(SYSID, 1, b"RTL_RADIUS", 250.0, M.MAV_PARAM_TYPE_INT16))
    g.send(g.mav.param_set_encode(SYSID, 1, b"RTL_ALTITUDE", -1.0, M.MAV_PARAM_TYPE_REAL32))
    alt0 = v.state.alt_m
    assert g.command(M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    assert v._nav.alt_m == pytest.approx(alt0)
    g.fly(120.0)
    r = math.hypot(v.state.north_m, v.state.east_m)
    assert abs(r - 250.0) < 40.0


def test_pitch_limit_bounds_the_climb():
    v = _vehicle()
    g = Gcs(v)
    g.send(g.mav.param_set_encode(SYSID, 1, b"PTCH_LIM_MAX_DEG", 3.0, M.MAV_PARAM_TYPE_REAL32))
    lat, lon = v.fdm.global_of(3000.0, 0.0)
    g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                    -1, 1, 0, 0, int(lat * 1e7), int(lon * 1e7), 400.0))
    pitch = []
    for _ in range(30):
        g.fly(0.5)
        pitch.append(v.autopilot.pitch_cmd_deg)
    assert max(pitch) <= 3.0 + 1e-9


def test_fence_breach_changes_mode_to_rtl_and_is_reported():
    v = _vehicle()
    g = Gcs(v)
    for name, value in ((b"FENCE_RADIUS", 600.0), (b"FENCE_TYPE", 2.0), (b"FENCE_ENABLE", 1.0)):
        g.send(g.mav.param_set_encode(SYSID, 1, name, value, M.MAV_PARAM_TYPE_REAL32))
    lat, lon = v.fdm.global_of(3000.0, 0.0)
    g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                    -1, 1, 0, 0, int(lat * 1e7), int(lon * 1e7), 100.0))
    g.fly(120.0, until=lambda new: v.mode is Mode.RTL)
    assert v.mode is Mode.RTL and 550.0 < math.hypot(v.state.north_m, v.state.east_m) < 700.0
    g.fly(1.0)
    assert "Fence breached: circle" in g.texts()
    status = [m for _, m in g.log if m.get_type() == "FENCE_STATUS"]
    assert status and status[-1].breach_count == 1 and status[-1].breach_type == M.FENCE_BREACH_BOUNDARY


def test_an_uploaded_exclusion_circle_is_a_fence():
    from vehicles.fence import CIRCLE_OUT

    v = _vehicle()
    g = Gcs(v)
    lat, lon = v.fdm.global_of(1500.0, 0.0)
    circle = (M.MAV_FRAME_GLOBAL, CIRCLE_OUT, 0, 1, 400.0, 0.0, 0.0, 0.0, int(lat * 1e7), int(lon * 1e7), 0.0)
    assert g.upload([circle], mission_type=FENCE) == M.MAV_MISSION_ACCEPTED
    for name, value in ((b"FENCE_TYPE", 4.0), (b"FENCE_ENABLE", 1.0)):
        g.send(g.mav.param_set_encode(SYSID, 1, name, value, M.MAV_PARAM_TYPE_INT8))
    tlat, tlon = v.fdm.global_of(3000.0, 0.0)
    g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                    -1, 1, 0, 0, int(tlat * 1e7), int(tlon * 1e7), 100.0))
    g.fly(120.0, until=lambda new: v.mode is Mode.RTL)
    assert v.mode is Mode.RTL and "Fence breached: exclusion circle" in g.texts()
    assert math.hypot(v.state.north_m - 1500.0, v.state.east_m) <= 420.0


def test_a_mission_uploaded_in_auto_is_flown_from_the_same_index():
    v = _vehicle()
    g = Gcs(v)
    assert g.upload([_home_item(), _wp(v, 2000, 0), _wp(v, 2000, 2000)]) == M.MAV_MISSION_ACCEPTED
    assert g.command(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    g.fly(5.0)
    assert v.current_seq == 1
    assert g.upload([_home_item(), _wp(v, 0, 2000), _wp(v, -2000, 0)]) == M.MAV_MISSION_ACCEPTED
    assert v.mode is Mode.AUTO and v.current_seq == 1
    assert v._nav.target_ne == pytest.approx(v.fdm.local_of(*v.fdm.global_of(0, 2000)), abs=1.0)


def test_throttle_limits_and_trim_throttle_act():
    v = _vehicle()
    g = Gcs(v)
    assert v.params["TRIM_THROTTLE"] == round(100 * v.fdm.airframe.trim_throttle)
    g.send(g.mav.param_set_encode(SYSID, 1, b"THR_MAX", 30.0, M.MAV_PARAM_TYPE_INT8))
    lat, lon = v.fdm.global_of(3000.0, 0.0)
    g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                    32.0, 1, 0, 0, int(lat * 1e7), int(lon * 1e7), 300.0))  # fast and climbing: full throttle wanted
    servo = [m.servo3_raw for m in g.fly(20.0) if m.get_type() == "SERVO_OUTPUT_RAW"]
    assert servo and max(servo) <= 1300 and max(servo) >= 1290
    # no airspeed it can fly, a throttle: TRIM_THROTTLE, as ArduPlane
    assert g.command(M.MAV_CMD_DO_CHANGE_SPEED, 0, 0, 55) == M.MAV_RESULT_ACCEPTED
    assert v.params["TRIM_THROTTLE"] == 55 and "Set throttle 55" in g.texts()
    v.step()
    assert v.autopilot.trim_throttle == pytest.approx(0.55)


def test_the_roll_rate_limit_acts():
    v = _vehicle()
    g = Gcs(v)
    g.send(g.mav.param_set_encode(SYSID, 1, b"RLL2SRV_RMAX", 8.0, M.MAV_PARAM_TYPE_INT16))
    lat, lon = v.fdm.global_of(-3000.0, 0.0)  # behind it: a hard turn
    g.send(g.mav.command_int_encode(SYSID, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
                                    -1, 1, 0, 0, int(lat * 1e7), int(lon * 1e7), 100.0))
    rolls = []
    for _ in range(400):
        v.step()
        rolls.append(v.state.roll_deg)
    dt = v.fdm.dt_s
    rates = [abs(rolls[k + 10] - rolls[k]) / (10 * dt) for k in range(0, len(rolls) - 10, 10)]
    assert max(rates) <= 8.0 + 3.0


def test_wp_max_radius_limits_the_finish_line():
    from vehicles.autopilot import waypoint_reached

    prev, wp = (0.0, 0.0), (1000.0, 0.0)
    past_but_far = (1010.0, 500.0)
    assert waypoint_reached(prev, wp, past_but_far, 60.0)
    assert not waypoint_reached(prev, wp, past_but_far, 60.0, max_radius_m=200.0)
    assert waypoint_reached(prev, wp, (1010.0, 150.0), 60.0, max_radius_m=200.0)
