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

    def __init__(self, vehicle: Vehicle, sysid: int = 255, compid: int = 190):
        self.v = vehicle
        self.face = VehicleMavlink(vehicle)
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
    assert down[3].frame == M.MAV_FRAME_MISSION and down[3].param2 == 22.0
    assert [(d.x, d.y, d.z) for d in down[1:3]] == [(u[8], u[9], u[10]) for u in uploaded[1:3]]


def test_an_empty_mission_downloads_as_its_home_item():
    g = Gcs(_vehicle())
    (home,) = g.download()
    assert home.seq == 0 and (home.x, home.y) == (int(round(HOME[0] * 1e7)), int(round(HOME[1] * 1e7)))
    # an item beyond the mission: ArduPilot says how many there are, and MAV_MISSION_ERROR
    got = g.send(g.mav.mission_request_int_encode(SYSID, 1, 5, MISSION))
    assert [m.count for m in got if m.get_type() == "MISSION_COUNT"] == [1]
    assert [m.type for m in got if m.get_type() == "MISSION_ACK"] == [M.MAV_MISSION_ERROR]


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
    other = M.MAVLink(None, srcSystem=254, srcComponent=190)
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
