"""The planner agent over MAVLink, driven in memory with real pymavlink framing: taking
control as ArduPlane wants it, guided waypoints, pilot override, and Eq. 14 on late reports."""

import math

import numpy as np
import pytest

from disomp_mav import dialect
from disomp_mav.planners import make_agent
from disomp_mav.agent_link import AgentConfig, AgentLink, ControlState, predict_pose
from disomp_mav.geodesy import LocalFrame
from disomp_mav.kinematic import grid_of
from disomp_mav.mavlink.ids import VIRTUAL_EPOCH_US
from disomp_mav.physical import MissionClock, flown_at
from disomp_mav.scenario import load_scenario

D = dialect.load()
GUIDED, LOITER, RTL = 15, 12, 11


class FakeAutopilot:
    """What an ArduPlane-like autopilot and a neighbour put on the link, from pymavlink."""

    def __init__(self, sc, sysid):
        self.frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
        self.mav = {}
        self.sysid = sysid

    def enc(self, sysid, compid=1):
        return self.mav.setdefault((sysid, compid), D.MAVLink(None, srcSystem=sysid, srcComponent=compid))

    def heartbeat(self, mode, armed=True, sysid=None, autopilot=D.MAV_AUTOPILOT_ARDUPILOTMEGA):
        m = self.enc(sysid or self.sysid)
        base = D.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (D.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return m.heartbeat_encode(D.MAV_TYPE_FIXED_WING, autopilot, base, mode, D.MAV_STATE_ACTIVE).pack(m)

    def position(self, x, y, heading_deg, speed, boot_ms=0, sysid=None):
        m = self.enc(sysid or self.sysid)
        lat, lon = self.frame.to_global(x, y)
        h = math.radians(heading_deg)
        vn, ve = speed * math.sin(h), speed * math.cos(h)
        return m.global_position_int_encode(boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), 684000, 100000,
                                            int(vn * 100), int(ve * 100), 0, 0).pack(m)

    def system_time(self, utc_s, boot_ms, sysid=None):
        m = self.enc(sysid or self.sysid)
        return m.system_time_encode(int(utc_s * 1e6), boot_ms).pack(m)

    def ack(self, command, result):
        m = self.enc(self.sysid)
        return m.command_ack_encode(command, result, 0, 0, self.sysid, 191).pack(m)


def _decode(outs):
    rx = D.MAVLink(None)
    return [m for o in outs for m in rx.parse_buffer(o.data)]


def _setup(planner="disomp", **cfg):
    sc = flown_at(load_scenario("paper"), 25.0)
    clock = MissionClock(sc.uav_model.step_s, t0_s=6.0)
    agent = make_agent(planner, 1, sc, grid_of(sc))
    link = AgentLink(agent, sc, clock, rng=np.random.default_rng(0), end_step=20, config=AgentConfig(**cfg))
    return sc, clock, link, FakeAutopilot(sc, 1)


def _feed(link, frames, now):
    for f in frames:
        link.receive("mavlink", f, now)


def test_takes_control_as_arduplane_wants_then_decides_every_step():
    sc, clock, link, ap = _setup()
    out = _decode(link.poll(0.0))
    assert [m.get_type() for m in out] == ["HEARTBEAT"] and out[0].get_srcComponent() == 191
    assert link.state is ControlState.WAITING
    _feed(link, [ap.heartbeat(LOITER, armed=False), ap.position(8000, 12000, 0.0, 25.0)], 0.1)
    assert not any(m.get_type() == "COMMAND_INT" for m in _decode(link.poll(0.1)))  # never a disarmed aircraft
    _feed(link, [ap.heartbeat(LOITER)], 0.2)
    out = _decode(link.poll(0.2))
    intervals = {int(m.param1): m.param2 for m in out if m.get_type() == "COMMAND_LONG" and m.command == D.MAV_CMD_SET_MESSAGE_INTERVAL}
    assert intervals == {D.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 250000.0, D.MAVLINK_MSG_ID_SYSTEM_TIME: 1e6}
    mode = [m for m in out if m.get_type() == "COMMAND_LONG" and m.command == D.MAV_CMD_DO_SET_MODE]
    assert [(m.param1, m.param2, m.target_system, m.target_component) for m in mode] == [(1.0, GUIDED, 1, 1)]
    (rep,) = [m for m in out if m.get_type() == "COMMAND_INT"]
    # ArduPlane: DO_REPOSITION only as COMMAND_INT, the change-mode flag to enter GUIDED,
    # param4 0 (clockwise), relative altitude
    assert (rep.command, rep.param2, rep.param4, rep.frame) == (D.MAV_CMD_DO_REPOSITION, 1.0, 0.0, D.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    x, y = ap.frame.to_local(rep.x / 1e7, rep.y / 1e7)
    assert y == pytest.approx(12000.0, abs=1.0) and x > 8000.0 + sc.uav_model.step_m  # straight on, east
    assert rep.z == sc.uav_model.cruise_alt_m and link.state is ControlState.TAKING
    _feed(link, [ap.heartbeat(GUIDED)], 1.0)
    out = _decode(link.poll(1.0))
    assert link.state is ControlState.FLYING
    assert [(m.command, m.param2) for m in out if m.get_type() == "COMMAND_LONG"] == [(D.MAV_CMD_DO_CHANGE_SPEED, 25.0)]
    # step 0 starts at 6 s; its decision is due half a step (4 s) earlier
    t = 1.1
    while t < 6.0 - 4.0 - 1e-9:
        _feed(link, [ap.position(8000 + 25 * t, 12000, 0.0, 25.0)], t)
        assert not any(m.get_type() == "DISOMP_STEP_INTENT" for m in _decode(link.poll(t)))
        t += 0.1
    _feed(link, [ap.position(8000 + 25 * t, 12000, 0.0, 25.0)], t)
    out = _decode(link.poll(t))
    (intent,) = [m for m in out if m.get_type() == "DISOMP_STEP_INTENT"]
    (rep,) = [m for m in out if m.get_type() == "COMMAND_INT"]
    assert intent.step == 0 and rep.param2 == 0.0  # no mode change once in GUIDED
    d0 = link.decisions[0]
    # the pose at the start of step 0, 4 s on along the course: 100 m east of the report
    assert d0["x_m"] == pytest.approx(8000 + 25 * t + 100.0, abs=0.5) and d0["y_m"] == pytest.approx(12000.0, abs=0.5)
    wx, wy = ap.frame.to_local(intent.lat / 1e7, intent.lon / 1e7)
    assert math.hypot(wx - d0["x_m"], wy - d0["y_m"]) == pytest.approx(sc.uav_model.step_m, abs=0.5)
    gx, gy = ap.frame.to_local(rep.x / 1e7, rep.y / 1e7)
    # the guided point is on the step's line, further on, so the aircraft flies through the step's end
    assert math.hypot(gx - d0["x_m"], gy - d0["y_m"]) == pytest.approx(3 * sc.uav_model.step_m, abs=1.0)
    h = math.atan2(wy - d0["y_m"], wx - d0["x_m"])
    assert math.atan2(gy - d0["y_m"], gx - d0["x_m"]) == pytest.approx(h, abs=1e-3)
    # one decision per step, on time
    for k in range(1, 4):
        td = clock.time_of(k) - 4.0
        _feed(link, [ap.position(8000, 12000, 0.0, 25.0)], td - 0.01)
        link.poll(td - 0.01)
        assert len(link.decisions) == k
        link.poll(td)
        assert len(link.decisions) == k + 1 and link.decisions[-1]["step"] == k


def test_a_pilot_takes_over_and_gives_back():
    sc, clock, link, ap = _setup()
    _feed(link, [ap.heartbeat(LOITER), ap.position(8000, 12000, 0.0, 25.0)], 0.0)
    link.poll(0.0)
    _feed(link, [ap.heartbeat(GUIDED)], 1.0)
    link.poll(1.0)
    link.poll(clock.time_of(0) - 4.0)
    assert len(link.decisions) == 1
    _feed(link, [ap.heartbeat(RTL)], 3.0)  # the pilot switched to RTL
    link.poll(3.0)
    assert link.state is ControlState.PAUSED
    out = _decode(link.poll(clock.time_of(1) - 4.0))
    assert not any(m.get_type() in ("COMMAND_INT", "MISSION_ITEM_INT") for m in out) and len(link.decisions) == 1
    _feed(link, [ap.heartbeat(GUIDED)], clock.time_of(2) - 5.0)
    link.poll(clock.time_of(2) - 5.0)
    assert link.state is ControlState.FLYING
    out = _decode(link.poll(clock.time_of(2) - 4.0))
    assert [m.param2 for m in out if m.get_type() == "COMMAND_INT"] == [0.0] and link.decisions[-1]["step"] == 2


def _px4_mode(main, sub=0):
    return (main << 16) | (sub << 24)


PX4_HOLD, PX4_MISSION = _px4_mode(4, 3), _px4_mode(4, 4)


def test_px4_is_flown_in_hold_by_repositions_with_the_change_mode_flag_above_sea_level():
    """PX4 (its HEARTBEAT says so): Hold asked for as AUTO (4) / LOITER (3); every step a
    DO_REPOSITION with the change-mode flag, in MAV_FRAME_GLOBAL, at the home's altitude above
    sea level (GLOBAL_POSITION_INT alt - relative_alt: 684 - 100 m) plus the mission's; a pilot's
    Mission mode is left alone until Hold is back."""
    sc, clock, link, ap = _setup()
    _feed(link, [ap.heartbeat(PX4_HOLD, autopilot=D.MAV_AUTOPILOT_PX4), ap.position(8000, 12000, 0.0, 25.0)], 0.0)
    out = _decode(link.poll(0.0))
    (mode,) = [m for m in out if m.get_type() == "COMMAND_LONG" and m.command == D.MAV_CMD_DO_SET_MODE]
    assert (mode.param1, mode.param2, mode.param3) == (1.0, 4.0, 3.0)
    (rep,) = [m for m in out if m.get_type() == "COMMAND_INT"]
    assert (rep.command, rep.param2, rep.frame) == (D.MAV_CMD_DO_REPOSITION, 1.0, D.MAV_FRAME_GLOBAL)
    assert rep.z == pytest.approx(584.0 + sc.uav_model.cruise_alt_m) and math.isnan(rep.param4)
    _feed(link, [ap.ack(D.MAV_CMD_DO_REPOSITION, D.MAV_RESULT_ACCEPTED), ap.heartbeat(PX4_HOLD, autopilot=D.MAV_AUTOPILOT_PX4)], 0.5)
    link.poll(0.5)
    assert link.state is ControlState.FLYING
    out = _decode(link.poll(clock.time_of(0) - 4.0))
    (rep,) = [m for m in out if m.get_type() == "COMMAND_INT"]
    assert (rep.param2, rep.frame) == (1.0, D.MAV_FRAME_GLOBAL) and link.decisions[-1]["step"] == 0
    _feed(link, [ap.heartbeat(PX4_MISSION, autopilot=D.MAV_AUTOPILOT_PX4)], clock.time_of(0))
    link.poll(clock.time_of(0))
    assert link.state is ControlState.PAUSED
    out = _decode(link.poll(clock.time_of(1) - 4.0))
    assert not any(m.get_type() == "COMMAND_INT" for m in out)


def test_unsupported_reposition_falls_back_to_mission_item_current_2():
    sc, clock, link, ap = _setup()
    _feed(link, [ap.heartbeat(LOITER), ap.position(8000, 12000, 0.0, 25.0)], 0.0)
    link.poll(0.0)
    _feed(link, [ap.ack(D.MAV_CMD_DO_REPOSITION, D.MAV_RESULT_UNSUPPORTED)], 0.1)
    out = _decode(link.poll(0.1))
    (item,) = [m for m in out if m.get_type() == "MISSION_ITEM_INT"]
    assert (item.current, item.command, item.frame) == (2, D.MAV_CMD_NAV_WAYPOINT, D.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    assert link.guided_mode == "mission_item"


def test_an_unanswered_waypoint_is_resent_then_given_up():
    sc, clock, link, ap = _setup(command_timeout_s=1.0, command_retries=2)
    _feed(link, [ap.heartbeat(LOITER), ap.position(8000, 12000, 0.0, 25.0)], 0.0)
    link.poll(0.0)
    _feed(link, [ap.heartbeat(GUIDED)], 0.5)
    link.poll(0.5)
    td = clock.time_of(0) - 4.0
    first = [m for m in _decode(link.poll(td)) if m.get_type() == "COMMAND_INT"]
    resent = [m for m in _decode(link.poll(td + 1.05)) if m.get_type() == "COMMAND_INT"]
    assert len(first) == len(resent) == 1 and (resent[0].x, resent[0].y) == (first[0].x, first[0].y)
    assert not any("no answer" in text for _, text in link.log)
    link.poll(td + 2.1)
    link.poll(td + 3.2)
    assert any("no answer to command 192 after 3 tries" in text for _, text in link.log)


def test_a_late_neighbour_is_predicted_by_eq14_from_its_own_clock():
    """The link model delays UAV 2's report by 10 steps (80 s): the agent dates the report by
    UAV 2's clock (SYSTEM_TIME), not by its arrival, and the planner uses the Eq. 14
    prediction: its pheromone falls around the predicted position, not around the report."""
    sc, clock, link, ap = _setup()
    epoch = VIRTUAL_EPOCH_US / 1e6
    now = clock.time_of(12) - 4.0 - 0.5  # just before step 12's decision
    _feed(link, [ap.heartbeat(GUIDED), ap.system_time(epoch + now, int(now * 1000)), ap.position(8000, 12000, 0.0, 25.0)], now)
    link.state = ControlState.FLYING
    link._next_step = 12
    t_sample = clock.time_of(2)  # UAV 2 sampled at step 2: 80 s before step 12
    boot2 = 5.0                  # UAV 2 booted at mission time 5 s
    x2, y2 = 4000.0, 4000.0
    _feed(link, [ap.system_time(epoch + boot2 + 10.0, 10_000, sysid=2),
                 ap.position(x2, y2, 0.0, 25.0, boot_ms=int((t_sample - boot2) * 1000), sysid=2)], now)
    link.poll(now + 0.5)
    assert link.decisions[-1]["step"] == 12
    (nb,) = link.last_neighbours
    age = 12 - clock.step_at(t_sample)
    assert age == pytest.approx(10.0)
    assert nb.age_steps == pytest.approx(age, abs=1e-6)
    assert (nb.x_m, nb.y_m) == pytest.approx((x2 + age * sc.uav_model.step_m, y2), abs=0.5)
    g = link.agent.grid
    tau = link.agent.tau
    predicted = tau.at([g.cell_of(nb.x_m, nb.y_m)])[0]
    raw = tau.at([g.cell_of(x2, y2)])[0]
    assert predicted < sc.aco.initial_pheromone - 1.0 and raw == pytest.approx(sc.aco.initial_pheromone)


def test_predict_pose_turns_at_the_limit_toward_the_goal():
    # heading east at 25 m/s, goal due north: after 4 s at 5 deg/s it has turned 20 deg
    x, y, h = predict_pose(0.0, 0.0, 0.0, 25.0, 4.0, (0.0, 5000.0), 5.0)
    assert h == pytest.approx(20.0, abs=1e-6) and math.hypot(x, y) == pytest.approx(100.0, rel=0.01) and y > 0
    assert predict_pose(0.0, 0.0, 90.0, 25.0, 2.0, None, 5.0)[:2] == pytest.approx((0.0, 50.0), abs=1e-9)
