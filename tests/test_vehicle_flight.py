"""Real JSBSim flights with our autopilot: the airframe checker over every airframe, the
bank limit through a corner and through every manoeuvre of the checker, and a
planner-style polyline flown within the turn limit."""

import math

import pytest

from vehicles.autopilot import Autopilot, NavCommand, bank_limit_for_turn, waypoint_reached
from vehicles.check import ALT_AGL_M, BANK_MARGIN_DEG, HOME, MANOEUVRES, check_airframe, fly_manoeuvre, planner_roll_limit_deg
from vehicles.fdm import AIRFRAMES, Fdm


@pytest.mark.parametrize("name", sorted(AIRFRAMES))
def test_every_airframe_passes_the_checker(name):
    report = check_airframe(name)
    assert report.ok, str(report)
    assert [r.name for r in report.results] == ["trim", "hold", "turn", "polyline", "bank"]


def test_unknown_airframe_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown airframe 'nope'"):
        check_airframe("nope")


def _fly_waypoints(fdm, ap, wps, radius_m, alt_m, v, on_step=None, timeout_s=600.0):
    prev, passed = (fdm.state().north_m, fdm.state().east_m), []
    t_end = fdm.state().t_s + timeout_s
    for wp in wps:
        cmd = NavCommand(prev, wp, alt_m, v)
        while fdm.state().t_s < t_end:
            s = fdm.state()
            c = ap.update(s, cmd, fdm.dt_s)
            if on_step:
                on_step(s)
            fdm.step(c)
            if waypoint_reached(prev, wp, (s.north_m, s.east_m), radius_m):
                passed.append((s.north_m, s.east_m))
                break
        prev = wp
    return passed


@pytest.mark.parametrize("name", sorted(AIRFRAMES))
def test_a_90_degree_corner_never_banks_past_the_limit_plus_2(name):
    fdm = Fdm(name, *HOME, heading_deg=0.0, alt_agl_m=ALT_AGL_M)
    ap = Autopilot(fdm.airframe)
    v = fdm.airframe.cruise_airspeed_mps
    leg = 40.0 * v
    worst = [0.0]
    passed = _fly_waypoints(fdm, ap, [(leg, 0.0), (leg, leg)], 2.0 * v, HOME[2] + ALT_AGL_M, v,
                            on_step=lambda s: worst.__setitem__(0, max(worst[0], abs(s.roll_deg))))
    assert len(passed) == 2
    assert worst[0] <= ap.roll_limit_deg + BANK_MARGIN_DEG
    assert worst[0] >= ap.roll_limit_deg - 5.0  # the corner did need the limit


_LIMITS = {"default": lambda name: AIRFRAMES[name].roll_limit_deg, "sitl": planner_roll_limit_deg}


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
@pytest.mark.parametrize("limit", sorted(_LIMITS))
@pytest.mark.parametrize("name", sorted(AIRFRAMES))
def test_no_manoeuvre_rolls_past_the_limit_plus_2(name, limit, manoeuvre):
    """At the airframe's own bank limit and at the SITL runs' one, every manoeuvre banks to
    the limit and no further than BANK_MARGIN_DEG past it, holding the altitude."""
    lim = _LIMITS[limit](name)
    r = fly_manoeuvre(name, manoeuvre, lim)
    assert r.max_roll_deg <= lim + BANK_MARGIN_DEG, r
    assert r.max_roll_deg >= lim - 5.0, r  # the manoeuvre did need the limit
    assert r.max_alt_error_m <= 10.0, r


def test_unknown_manoeuvre_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown manoeuvre 'barrel_roll'"):
        fly_manoeuvre("c172x", "barrel_roll", 30.0)


def test_bank_limit_formula():
    # d = 200 m, 45 deg per step: radius 261 m; at 25 m/s, atan(625 / (9.80665 * 261.3)) = 13.7 deg
    assert bank_limit_for_turn(200.0, 45.0, 25.0, margin_ratio=0.0) == pytest.approx(13.70, abs=0.01)
    assert bank_limit_for_turn(200.0, 45.0, 25.0) == pytest.approx(0.9 * 13.70, abs=0.01)


def test_planner_polyline_is_flown_within_the_turn_limit():
    """Steps of d = 250 m turning by phi_max = 45 deg, left and right, flown at the bank
    limit the formula gives: sampled every d metres of flown path, the heading change
    between consecutive steps stays within phi_max plus 5 deg (the closed loop's
    tolerance: the roll response lags the bank demand)."""
    name, d, phi = "disomp_uav", 250.0, 45.0
    fdm = Fdm(name, *HOME, heading_deg=0.0, alt_agl_m=ALT_AGL_M)
    v = fdm.airframe.cruise_airspeed_mps
    ap = Autopilot(fdm.airframe, roll_limit_deg=bank_limit_for_turn(d, phi, v))
    headings = [0.0, 45.0, 90.0, 45.0, 0.0, -45.0, -45.0, 0.0, 45.0, 45.0, 0.0]
    wps, n, e = [], 0.0, 0.0
    for h in headings:
        n += d * math.cos(math.radians(h))
        e += d * math.sin(math.radians(h))
        wps.append((n, e))
    samples = [(0.0, 0.0)]
    flown = [0.0, (0.0, 0.0)]

    def sample(s):
        last = flown[1]
        flown[0] += math.hypot(s.north_m - last[0], s.east_m - last[1])
        flown[1] = (s.north_m, s.east_m)
        if flown[0] >= d * len(samples):
            samples.append(flown[1])

    passed = _fly_waypoints(fdm, ap, wps, 0.1 * d, HOME[2] + ALT_AGL_M, v, on_step=sample)
    assert len(passed) == len(wps)
    assert len(samples) >= len(wps)
    chords = [math.degrees(math.atan2(b[1] - a[1], b[0] - a[0])) for a, b in zip(samples, samples[1:])]
    changes = [abs((b - a + 180.0) % 360.0 - 180.0) for a, b in zip(chords, chords[1:])]
    assert max(changes) <= phi + 5.0, changes
    assert max(changes) >= phi - 15.0  # the course did make the aircraft turn hard


def test_the_vehicles_frame_is_the_scenarios_with_its_axes_swapped():
    """One projection: metres north/east of a vehicle's home (vehicles.fdm) and metres
    east/north of a scenario's origin (disomp_mav.geodesy) agree to the millimetre."""
    from disomp_mav.geodesy import LocalFrame

    fdm = Fdm("disomp_uav", *HOME, heading_deg=0.0, alt_agl_m=ALT_AGL_M)
    frame = LocalFrame(HOME[0], HOME[1])
    for east, north in ((0.0, 0.0), (20000.0, 0.0), (0.0, 20000.0), (-7300.5, 12345.6)):
        lat, lon = frame.to_global(east, north)
        n, e = fdm.local_of(lat, lon)
        assert (n, e) == pytest.approx((north, east), abs=1e-3)
        assert fdm.global_of(north, east) == pytest.approx((lat, lon), abs=1e-12)


def test_the_vehicle_navigates_at_10_hz_and_flies_its_attitude_at_50_hz():
    """ArduPlane's split: the bank, pitch and throttle demands change only on navigation steps
    (every fifth control step), the surfaces on every control step."""
    from vehicles.autopilot import CONTROL_HZ, NAV_HZ
    from vehicles.vehicle import Vehicle

    v = Vehicle.air_start(1, "disomp_uav", *HOME, heading_deg=0.0, alt_agl_m=ALT_AGL_M)
    s = v.state
    lat, lon = v.fdm.global_of(s.north_m + 300.0, s.east_m + 2000.0)  # a turn to the right, and a climb
    v.goto(lat, lon, s.alt_m + 30.0)
    per_control = round(1.0 / (CONTROL_HZ * v.fdm.dt_s))
    demands, surfaces = [], []
    for _ in range(200):  # 4 s of control steps
        for _ in range(per_control):
            v.step()
        ap = v.autopilot
        demands.append((ap.bank_cmd_deg, ap.pitch_cmd_deg, ap.throttle_cmd))
        surfaces.append(v.controls[:3])
    every = round(CONTROL_HZ / NAV_HZ)
    assert every == 5
    changed = [k for k in range(1, len(demands)) if demands[k] != demands[k - 1]]
    assert changed and all(k % every == 0 for k in changed), changed[:10]
    assert len(changed) >= 0.9 * len(demands) / every        # they do move on (nearly) every navigation step
    moved = sum(surfaces[k] != surfaces[k - 1] for k in range(1, len(surfaces)))
    assert moved >= 0.9 * len(surfaces)                      # the surfaces on every control step
