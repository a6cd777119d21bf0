"""AUTO's mission items, RTL and the lockstep clock, on the real flight model."""

import math


from vehicles.drivers import run_lockstep
from vehicles.mavlink_face import VehicleMavlink
from vehicles.modes import Mode
from vehicles.vehicle import MISSION, NAV, MissionItem, Vehicle

HOME = (-35.363261, 149.165230, 584.0)


class MemoryLink:
    """An in-memory link: what the vehicle sends, decoded by pymavlink."""

    def __init__(self):
        from pymavlink.dialects.v20 import ardupilotmega as M

        self.rx = M.MAVLink(None, 255, 190)
        self.msgs = []
        self.reached_at_s = {}
        self._t_ms = 0

    def recv_all(self):
        return []

    def send(self, frames):
        for f in frames:
            for m in self.rx.parse_buffer(f) or []:
                self.msgs.append(m)
                self._t_ms = getattr(m, "time_boot_ms", self._t_ms)
                if m.get_type() == "MISSION_ITEM_REACHED":
                    self.reached_at_s[m.seq] = self._t_ms / 1000.0

    def reached(self):
        return [m.seq for m in self.msgs if m.get_type() == "MISSION_ITEM_REACHED"]


def _vehicle():
    return Vehicle.air_start(1, "disomp_uav", *HOME, heading_deg=0.0)


def _at(v, seq, n, e, cmd=NAV.WAYPOINT, p1=0.0, p2=0.0, p3=0.0, alt=100.0):
    lat, lon = v.fdm.global_of(n, e)
    return MissionItem(seq, 6, cmd, 0, 1, p1, p2, p3, 0.0, int(lat * 1e7), int(lon * 1e7), alt)


def _fly_until(v, face, pred, limit_s, link=None):
    t_end = v.state.t_s + limit_s
    while v.state.t_s < t_end:
        run_lockstep(v, face, 1.0, link)
        if pred():
            return True
    return False


def test_auto_flies_speed_change_loiter_turns_loiter_time_and_rtl():
    v = _vehicle()
    face = VehicleMavlink(v)
    link = MemoryLink()
    items = [
        _at(v, 0, 0, 0, alt=0.0),
        MissionItem(1, 6, NAV.DO_CHANGE_SPEED, 0, 1, 0.0, 20.0, -1.0, 0.0, 0, 0, 0.0),
        _at(v, 2, 1000, 0),
        _at(v, 3, 1000, 1000, cmd=NAV.LOITER_TURNS, p1=2.0, p3=120.0),
        _at(v, 4, 0, 1000, cmd=NAV.LOITER_TIME, p1=30.0, p3=-120.0),
        MissionItem(5, 6, NAV.RETURN_TO_LAUNCH, 0, 1, 0, 0, 0, 0, 0, 0, 0.0),
    ]
    v.set_mission(MISSION, items)
    assert v.set_mode(Mode.AUTO)
    assert v.airspeed_cmd_mps == 20.0  # DO_CHANGE_SPEED acts at once
    assert _fly_until(v, face, lambda: 4 in link.reached(), 900.0, link), link.reached()
    assert link.reached() == [2, 3, 4]
    t = link.reached_at_s
    # two turns of 120 m at 20 m/s take 2 * 2 pi 120 / 20 = 75 s once on the circle; then
    # a 30 s loiter at the next point, after the leg to it
    assert t[3] - t[2] >= 75.0
    assert t[4] - t[3] >= 30.0 + 1000.0 / 25.0 - 20.0
    assert abs(v.state.airspeed_mps - 20.0) < 1.5
    # two turns of 120 m at 20 m/s take about 2 * 2 pi 120 / 20 = 75 s; the 30 s loiter follows
    assert v.current_seq == 5
    assert _fly_until(v, face, lambda: math.hypot(v.state.north_m, v.state.east_m) < 150.0, 300.0)
    assert abs(v.state.alt_m - (HOME[2] + v.params["RTL_ALTITUDE"])) < 15.0


def test_rtl_mode_returns_home_and_circles_it():
    v = _vehicle()
    face = VehicleMavlink(v)
    v.goto(*v.fdm.global_of(2000.0, 2000.0), HOME[2] + 150.0)
    run_lockstep(v, face, 60.0)
    assert v.set_mode(Mode.RTL)
    assert _fly_until(v, face, lambda: math.hypot(v.state.north_m, v.state.east_m) < 200.0, 300.0)
    run_lockstep(v, face, 60.0)
    r = abs(v.params["WP_LOITER_RAD"])
    assert abs(math.hypot(v.state.north_m, v.state.east_m) - r) < 40.0


def test_lockstep_is_deterministic():
    def run():
        v = _vehicle()
        face = VehicleMavlink(v)
        v.goto(*v.fdm.global_of(1500.0, -800.0))
        frames = []
        for _ in range(300):
            run_lockstep(v, face, 0.1)
            frames.append(len(face.poll(v.state.t_s)))
        s = v.state
        return (s.lat_deg, s.lon_deg, s.alt_m, s.yaw_deg, face.stats.sent)

    assert run() == run()
