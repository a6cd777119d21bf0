"""Hostile and broken input on the vehicle's MAVLink face: every command, mission item and
parameter checked and refused with the protocol's answer; nothing escapes the face."""

import logging
import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from vehicles.limits import MAX_TARGET_ALT_REL_M, MIN_TARGET_ALT_REL_M
from vehicles.mavlink_face import VehicleMavlink
from vehicles.modes import Mode
from vehicles.vehicle import MISSION, Vehicle

from test_vehicle_mavlink import HOME
from test_vehicle_mavlink import Gcs as MemoryGcs
NAN, INF = float("nan"), float("inf")


class Gcs(MemoryGcs):
    """The in-memory ground station of test_vehicle_mavlink, with commands that may carry NaN
    and inf (pymavlink packs them as IEEE floats, as any client can put them on the wire)."""

    def command(self, command, *p, use_int=False, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        p = list(p) + [0.0] * (7 - len(p))
        if use_int:
            x, y = (int(c * 1e7) if math.isfinite(c) and abs(c) < 214 else 2**31 - 1 for c in p[4:6])
            self.send(self.mav.command_int_encode(7, 1, frame, command, 0, 0, *p[:4], x, y, p[6]))
        else:
            self.send(self.mav.command_long_encode(7, 1, command, 0, *p))
        (ack,) = self.replies("COMMAND_ACK")
        assert ack.command == command
        return ack.result


@pytest.fixture(scope="module")
def base_vehicle():
    return Vehicle.air_start(7, "disomp_uav", *HOME, heading_deg=0.0)


@pytest.fixture
def gcs(base_vehicle):
    base_vehicle.set_mission(MISSION, [])
    base_vehicle.set_mode(Mode.LOITER)
    base_vehicle.airspeed_cmd_mps = base_vehicle.params["AIRSPEED_CRUISE"]
    g = Gcs(VehicleMavlink(base_vehicle))
    g.poll()
    return g


def _state(v):
    return (v.mode, v.armed, v._nav, v.airspeed_cmd_mps, v.current_seq, dict(v.params._held))


@pytest.mark.parametrize("bad", [NAN, INF, -INF])
@pytest.mark.parametrize("command, params, result", [
    # ArduPilot: an arm/disarm parameter that is neither 0 nor 1 is no command it knows
    (M.MAV_CMD_COMPONENT_ARM_DISARM, ("x", 0), M.MAV_RESULT_UNSUPPORTED),
    (M.MAV_CMD_COMPONENT_ARM_DISARM, (0, "x"), M.MAV_RESULT_FAILED),  # not the force magic: no disarm in the air
    (M.MAV_CMD_DO_SET_MODE, ("x", 11), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_DO_SET_MODE, (1, "x"), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_REQUEST_MESSAGE, ("x",), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, ("x", 1000), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (M.MAVLINK_MSG_ID_ATTITUDE, "x"), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_DO_CHANGE_SPEED, (0, "x"), M.MAV_RESULT_FAILED),  # ArduPlane: no airspeed it can fly
    (M.MAV_CMD_MISSION_START, ("x",), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_DO_SET_MISSION_CURRENT, ("x",), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_DO_SET_HOME, (0, 0, 0, 0, "x", HOME[1], 584), M.MAV_RESULT_DENIED),
    (M.MAV_CMD_DO_SET_HOME, (0, 0, 0, 0, HOME[0], HOME[1], "x"), M.MAV_RESULT_DENIED),
])
def test_a_non_finite_command_parameter_is_refused_and_changes_nothing(gcs, command, params, result, bad):
    p = [bad if v == "x" else v for v in params]
    before = _state(gcs.face.vehicle)
    assert gcs.command(command, *p) == result
    assert _state(gcs.face.vehicle) == before
    assert gcs.face.stats.errors == 0


@pytest.mark.parametrize("bad", [NAN, INF, -INF])
@pytest.mark.parametrize("params", [(-1, "x", 0, 0, HOME[0], HOME[1], 100), (-1, 1, 0, 0, "x", HOME[1], 100),
                                    (-1, 1, 0, 0, HOME[0], "x", 100), ("inf", 1, 0, 0, HOME[0], HOME[1], 100),
                                    (-1, 1, "inf", 0, HOME[0], HOME[1], 100)])
def test_a_non_finite_reposition_is_denied_and_changes_nothing(gcs, params, bad):
    # (a NaN speed or radius means "no change", as the command defines it: only infinities there)
    p = [bad if v == "x" else (bad if math.isinf(bad) else INF) if v == "inf" else v for v in params]
    before = _state(gcs.face.vehicle)
    assert gcs.command(M.MAV_CMD_DO_REPOSITION, *p, use_int=True) == M.MAV_RESULT_DENIED
    assert _state(gcs.face.vehicle) == before


@pytest.mark.parametrize("lat, lon, alt", [
    (1000.0, HOME[1], 100.0),          # latitude out of range
    (HOME[0], -200.0, 100.0),          # longitude out of range
    (HOME[0] + 0.01, HOME[1], 1e30),   # flies off for good
    (HOME[0] + 0.01, HOME[1], -10000), # into the ground
    (HOME[0] + 0.01, HOME[1], INF),
    (HOME[0] + 0.01, HOME[1], MIN_TARGET_ALT_REL_M - 1),
    (HOME[0] + 0.01, HOME[1], MAX_TARGET_ALT_REL_M + 1),
])
def test_reposition_outside_the_limits_is_denied(gcs, lat, lon, alt):
    before = _state(gcs.face.vehicle)
    assert gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, lat, lon, alt, use_int=True) == M.MAV_RESULT_DENIED
    assert _state(gcs.face.vehicle) == before


def test_reposition_altitude_limits_hold_in_the_amsl_frame_too(gcs):
    v = gcs.face.vehicle
    lat = HOME[0] + 0.01
    # 50 m AMSL is 534 m below home
    assert gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, lat, HOME[1], 50.0, use_int=True,
                       frame=M.MAV_FRAME_GLOBAL_INT) == M.MAV_RESULT_DENIED
    assert gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, lat, HOME[1], HOME[2] + 150.0, use_int=True,
                       frame=M.MAV_FRAME_GLOBAL_INT) == M.MAV_RESULT_ACCEPTED
    assert v._nav.alt_m == pytest.approx(HOME[2] + 150.0)
    # NaN altitude: keep the current one, as the command's definition says
    assert gcs.command(M.MAV_CMD_DO_REPOSITION, -1, 1, 0, 0, lat, HOME[1], NAN, use_int=True) == M.MAV_RESULT_ACCEPTED
    assert v._nav.alt_m == pytest.approx(v.state.alt_m)


def test_the_heartbeat_cannot_be_switched_off(gcs):
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, -1) == M.MAV_RESULT_DENIED
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_HEARTBEAT, 1e12) == M.MAV_RESULT_DENIED
    beats = sum(1 for _ in range(50) for m in gcs.poll(0.1) if m.get_type() == "HEARTBEAT")
    assert 4 <= beats <= 6
    # a stream asked for faster than the main loop runs gets the main loop's rate
    assert gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1) == M.MAV_RESULT_ACCEPTED
    n = sum(1 for _ in range(100) for m in gcs.poll(0.01) if m.get_type() == "ATTITUDE")
    assert 45 <= n <= 55


def _upload(gcs, items, mission_type=MISSION):
    gcs.send(gcs.mav.mission_count_encode(7, 1, len(items), mission_type))
    for it in items:
        reqs = gcs.replies("MISSION_REQUEST_INT")
        if not reqs:
            break
        gcs.send(it)
    acks = gcs.replies("MISSION_ACK")
    return acks[-1].type if acks else None


def _wp(seq, lat, lon, alt, command=M.MAV_CMD_NAV_WAYPOINT, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, params=(0, 0, 0, 0)):
    x, y = (int(c * 1e7) if math.isfinite(c) and abs(c) < 214 else 2**31 - 1 for c in (lat, lon))
    return M.MAVLink_mission_item_int_message(7, 1, seq, frame, command, 0, 1, *params, x, y, alt, MISSION)


def _mission(**last):
    base = dict(lat=HOME[0] + 0.01, lon=HOME[1], alt=100.0)
    base.update(last)
    return [_wp(0, *HOME), _wp(1, HOME[0] + 0.005, HOME[1], 100.0), _wp(2, **base)]


@pytest.mark.parametrize("last, result", [
    (dict(lat=1000.0), M.MAV_MISSION_INVALID_PARAM5_X),
    (dict(lon=NAN), M.MAV_MISSION_INVALID_PARAM6_Y),
    (dict(alt=NAN), M.MAV_MISSION_INVALID_PARAM7),
    (dict(alt=-90000.0), M.MAV_MISSION_INVALID_PARAM7),
    (dict(alt=1e30), M.MAV_MISSION_INVALID_PARAM7),
    (dict(params=(INF, 0, 0, 0)), M.MAV_MISSION_INVALID_PARAM1),
    (dict(command=M.MAV_CMD_NAV_LOITER_TURNS, params=(2, 0, NAN, 0)), M.MAV_MISSION_INVALID_PARAM3),
    (dict(command=31337), M.MAV_MISSION_UNSUPPORTED),
    (dict(frame=M.MAV_FRAME_BODY_NED), M.MAV_MISSION_UNSUPPORTED_FRAME),
])
def test_a_bad_mission_item_ends_the_upload_and_the_items_before_it_are_written_over_the_old_ones(gcs, last, result):
    """As ArduPlane 4.8 does (measured: refused at item 3 of 4, it holds the new items 1-2 and,
    after them, its earlier mission's items up to the count)."""
    v = gcs.face.vehicle
    assert _upload(gcs, [_wp(0, *HOME)] + [_wp(k, HOME[0] + 0.002 * k, HOME[1], 90.0) for k in (1, 2, 3)]) == \
        M.MAV_MISSION_ACCEPTED
    assert len(v.missions[MISSION]) == 4
    assert _upload(gcs, _mission(**last)) == result
    held = v.missions[MISSION]
    # home, the new item 1, then the earlier item 2 (ArduPlane writes over its list, up to the count of 3)
    assert [h.x for h in held[1:]] == [int((HOME[0] + 0.005) * 1e7), int((HOME[0] + 0.004) * 1e7)]
    gcs.poll(5.0)
    assert gcs.replies("MISSION_REQUEST_INT", dt=2.0) == []  # the upload is over: no re-requests


def test_nan_yaw_of_a_waypoint_is_allowed_as_in_ardupilot(gcs):
    assert _upload(gcs, _mission(params=(0, 0, 0, NAN))) == M.MAV_MISSION_ACCEPTED


def test_a_guided_goto_item_with_bad_coordinates_is_refused(gcs):
    v = gcs.face.vehicle
    before = _state(v)
    for lat, alt, result in ((NAN, 100.0, M.MAV_MISSION_INVALID_PARAM5_X), (HOME[0], NAN, M.MAV_MISSION_INVALID_PARAM7),
                             (HOME[0], -10000.0, M.MAV_MISSION_INVALID_PARAM7)):
        it = _wp(0, lat, HOME[1], alt)
        it.current = 2
        gcs.send(it)
        assert gcs.replies("MISSION_ACK")[0].type == result
        assert _state(v) == before
    # the legacy float item too
    gcs.send(M.MAVLink_mission_item_message(7, 1, 0, 3, 16, 2, 1, 0, 0, 0, 0, NAN, HOME[1], 100.0, MISSION))
    assert gcs.replies("MISSION_ACK")[0].type == M.MAV_MISSION_INVALID_PARAM5_X
    assert _state(v) == before


def test_a_non_finite_parameter_value_is_refused_with_param_error_alone(gcs):
    """ArduPlane 4.8 (measured): PARAM_ERROR VALUE_OUT_OF_RANGE, no PARAM_VALUE, nothing held."""
    v = gcs.face.vehicle
    before = v.params.held("WP_RADIUS")
    for bad in (NAN, INF, -INF):
        gcs.send(gcs.mav.param_set_encode(7, 1, b"WP_RADIUS", bad, M.MAV_PARAM_TYPE_REAL32))
        got = gcs.poll()
        assert [m.error for m in got if m.get_type() == "PARAM_ERROR"] == [M.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE]
        assert not [m for m in got if m.get_type() == "PARAM_VALUE"]
        assert v.params.held("WP_RADIUS") == before


def test_a_value_beyond_what_the_vehicle_flies_is_held_as_arduplane_holds_it_and_flown_within_its_range(gcs):
    """ArduPlane 4.8 holds what it is given (an integer cut toward zero and saturated at its
    type); the vehicle flies the value brought into its range and made consistent."""
    v = gcs.face.vehicle
    cases = [("WP_RADIUS", 1e30, 32767.0, 32767.0), ("WP_RADIUS", -5.0, -5.0, 1.0), ("TRIM_THROTTLE", 300.0, 127.0, 100.0),
             ("ROLL_LIMIT_DEG", 200.0, 200.0, 80.0), ("RTL_ALTITUDE", 0.0, 0.0, MIN_TARGET_ALT_REL_M),
             ("RTL_ALTITUDE", -7.0, -7.0, -1.0), ("AIRSPEED_CRUISE", 90.0, 90.0, v.params["AIRSPEED_MAX"])]
    for name, value, held, flown in cases:
        old = v.params.held(name)
        gcs.send(gcs.mav.param_set_encode(7, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32))
        (pv,) = gcs.replies("PARAM_VALUE")
        assert (pv.param_id, pv.param_value, pv.param_index) == (name, held, 65535)
        assert v.params[name] == flown, name
        gcs.send(gcs.mav.param_set_encode(7, 1, name.encode(), old, M.MAV_PARAM_TYPE_REAL32))
        gcs.poll()
    v.step()
    assert v.autopilot.roll_limit_deg == v.params["ROLL_LIMIT_DEG"] <= 80.0


def test_a_handler_that_raises_is_logged_with_its_frame_counted_and_the_vehicle_flies_on(gcs, monkeypatch, caplog):
    v = gcs.face.vehicle

    def broken(*_):
        raise RuntimeError("broken on purpose")

    monkeypatch.setattr(v, "set_mode", broken)
    msg = gcs.mav.command_long_encode(7, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 11, 0, 0, 0, 0, 0)
    raw = msg.pack(gcs.mav)
    with caplog.at_level(logging.ERROR, logger="vehicles.mavlink_face"):
        gcs.face.receive(raw, gcs.now)
    assert gcs.face.stats.errors == 1
    assert raw.hex() in caplog.text and "COMMAND_LONG" in caplog.text
    t0 = v.state.t_s
    for _ in range(200):
        v.step()
    assert v.state.t_s > t0
    assert any(m.get_type() == "HEARTBEAT" for m in gcs.poll(1.5))
