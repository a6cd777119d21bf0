"""The telemetry recorder: positions dated by the vehicle's own clock when the host reads them
late, so a burst read in one go keeps each sample's moment and the step rows stay on the path."""

import math

from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav.geodesy import LocalFrame
from disomp_mav.mavlink.framing import Framer
from disomp_mav.physical import MissionClock
from disomp_mav.world.metrics import mission_metrics
from disomp_mav.scenario import load_scenario
from disomp_mav.world.telemetry import CLOCK_WINDOW_S, TelemetryRecorder

FRAME = LocalFrame(31.0, 121.0)
SPEED = 20.0     # m/s, along a circle of radius R
R = 300.0


def _gpi(boot_ms: int, x: float, y: float, heading: float, sysid: int = 1) -> bytes:
    lat, lon = FRAME.to_global(x, y)
    vn, ve = SPEED * math.sin(heading), SPEED * math.cos(heading)  # heading ccw from east
    m = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return m.global_position_int_encode(boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), 0, 0,
                                        int(round(vn * 100)), int(round(ve * 100)), 0, 0).pack(m)


def _circle(t: float) -> tuple[float, float, float]:
    a = SPEED * t / R
    return R * math.cos(a), R * math.sin(a), a + math.pi / 2


def _feed(rec: TelemetryRecorder, arrivals: list[tuple[float, float]]) -> None:
    """Each (vehicle time, arrival time) sample of the circle, fed at its arrival."""
    framer = Framer()
    for t_vehicle, t_arrival in arrivals:
        x, y, h = _circle(t_vehicle)
        for fr in framer.feed(_gpi(int(round(t_vehicle * 1000)), x, y, h), datagram=True):
            rec.feed(t_arrival, fr)


def _bursty(seconds: float, rate_hz: float = 4.0, lag_s: float = 0.05, stall_every_s: float = 6.0,
            stall_s: float = 2.5) -> list[tuple[float, float]]:
    """Samples sent at ``rate_hz`` that arrive ``lag_s`` late, except that every ``stall_every_s``
    from then on the host stalls for ``stall_s`` and reads what queued up all at the same moment
    (the first stall comes after samples on time: the recorder has seen the link's delay)."""
    out = []
    for k in range(int(seconds * rate_hz)):
        t = k / rate_hz
        phase = t % stall_every_s
        arrival = t + lag_s if phase >= stall_s or t < stall_every_s else t - phase + stall_s + lag_s
        out.append((t, arrival))
    return out


def test_a_burst_read_late_keeps_each_samples_own_moment():
    rec = TelemetryRecorder(FRAME, vehicle_clock=True)
    _feed(rec, _bursty(60.0))
    u = rec.uavs[1]
    assert len(u.t_s) == 240, "every sample of a burst is kept"
    # each position is dated by its own send time plus the smallest delay seen: 0.05 s
    for t, x, y in zip(u.t_s, u.x_m, u.y_m):
        xt, yt, _ = _circle(t - 0.05)
        assert math.hypot(x - xt, y - yt) < 0.5


def test_dated_on_arrival_a_burst_is_one_sample_stamped_late():
    rec = TelemetryRecorder(FRAME)
    _feed(rec, _bursty(60.0))
    u = rec.uavs[1]
    assert len(u.t_s) < 240 - 50, "samples of one arrival moment are taken as one"
    worst = max(math.hypot(x - _circle(t - 0.05)[0], y - _circle(t - 0.05)[1]) for t, x, y in zip(u.t_s, u.x_m, u.y_m))
    assert worst > SPEED * 2.0, "a stale position dated at its read"


def test_the_step_rows_turn_no_more_than_the_circle_when_the_host_falls_behind():
    """On a circle of radius R, 8 s steps turn SPEED * 8 / R rad each: a row built from
    positions dated by the vehicle says so, whatever bursts the host read them in."""
    sc = load_scenario("paper")
    step_s = 8.0
    clock = MissionClock(step_s, t0_s=0.0)
    rec = TelemetryRecorder(FRAME, vehicle_clock=True)
    _feed(rec, _bursty(200.0, stall_every_s=7.3, stall_s=3.1))
    rows = rec.rows(clock, {1: (0, 20)})
    m = mission_metrics(sc, steps=20, rows=rows, tracks={}, events=[], grid_dt_s=step_s)
    assert m["max_turn_deg"] < math.degrees(SPEED * step_s / R) + 1.0


def test_a_vehicle_that_reboots_is_dated_again_from_its_new_clock():
    rec = TelemetryRecorder(FRAME, vehicle_clock=True)
    before = [(t / 4, t / 4 + 0.1) for t in range(40)]             # boot clock 0-9.75 s, arriving at 0.1-9.85 s
    after = [(t / 4, 20.0 + t / 4 + 0.1) for t in range(40)]       # rebooted: its clock starts at 0 again at 20 s
    _feed(rec, before + after)
    u = rec.uavs[1]
    assert len(u.t_s) == 80
    assert all(b > a for a, b in zip(u.t_s, u.t_s[1:]))
    assert abs(u.t_s[-1] - (20.0 + 9.75 + 0.1)) < 1e-6


def test_the_same_sample_heard_twice_is_taken_once():
    rec = TelemetryRecorder(FRAME, vehicle_clock=True)
    _feed(rec, [(1.0, 1.1), (1.0, 1.2), (1.25, 1.3)])
    assert len(rec.uavs[1].t_s) == 2
    assert CLOCK_WINDOW_S > 1.0
