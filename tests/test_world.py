"""The world: sensing at R_S, threats, strikes resolved once, ADSB_VEHICLE for ground stations."""

import dataclasses

import numpy as np

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from disomp_mav.geodesy import LocalFrame
from disomp_mav.scenario import Target, Threat, load_scenario
from disomp_mav.physical import MissionClock, flown_at
from disomp_mav.world.truth import TargetTruth
from sim_bridge.world import CAMERA_COMPID, WORLD_LINK, WORLD_SYSID, World, camera_link


def _scenario(**kw):
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, target_model=dataclasses.replace(sc.target_model, speed_mps=0.0), **kw)
    return sc


def _pos_frame(world, sysid, x, y, compid=1):
    lat, lon = world.frame.to_global(x, y)
    m = M.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    return m.global_position_int_encode(0, int(round(lat * 1e7)), int(round(lon * 1e7)), 0, 0, 0, 0, 0, 0).pack(m)


def _decode(world, frames):
    rx = world.D.MAVLink(None)
    return [(link, m) for link, f in frames for m in rx.parse_buffer(f)]


def test_target_at_rs_minus_1_m_is_reported_and_at_rs_plus_1_m_is_not():
    sc = _scenario(target=(Target(1, 10000.0, 10000.0, 30.0, 0.0), Target(2, 10000.0, 12000.0, 20.0, 0.0)))
    w = World(sc)
    rs = sc.uav_model.detect_radius_m
    w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0 + rs - 1.0, 10000.0), 0.0)
    w.receive(WORLD_LINK, _pos_frame(w, 2, 10000.0 + rs + 1.0, 12000.0), 0.0)
    reports = [(ch, m) for ch, m in _decode(w, w.poll(0.0)) if m.get_type() == "DISOMP_TARGET_REPORT"]
    assert [(ch, m.target_id, m.get_srcSystem(), m.get_srcComponent(), m.target_system, m.target_component) for ch, m in reports] \
        == [(camera_link(1), 1, 1, CAMERA_COMPID, 1, 191)]
    r = reports[0][1]
    assert r.value == 30.0
    lat, lon = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg).to_global(10000.0, 10000.0)
    assert r.lat == round(lat * 1e7) and r.lon == round(lon * 1e7)
    assert [(e.uav, e.target, e.kind) for e in w.events] == [(1, 1, "detected")]


def test_only_the_autopilots_position_counts():
    sc = _scenario(target=(Target(1, 10000.0, 10000.0, 30.0, 0.0),))
    w = World(sc)
    w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0, 10000.0, compid=191), 0.0)  # a planner's own report: ignored
    assert w.positions == {}


def test_threat_reported_within_sensing_range():
    sc = _scenario(target=(), threat=(Threat(1, 10000.0, 10000.0, 1000.0),))
    w = World(sc)
    reach = 1000.0 * sc.uav_model.threat_margin_ratio + sc.uav_model.threat_sense_m
    w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0 + reach - 5.0, 10000.0), 0.0)
    w.receive(WORLD_LINK, _pos_frame(w, 2, 10000.0 + reach + 5.0, 10000.0), 0.0)
    threats = [(ch, m) for ch, m in _decode(w, w.poll(0.0)) if m.get_type() == "DISOMP_THREAT_REPORT"]
    assert [(ch, m.threat_id, m.radius_m) for ch, m in threats] == [(camera_link(1), 1, 1000.0)]


def _claim(world, uav, target, cost=0.0, sender=None):
    D = world.D
    m = D.MAVLink(None, srcSystem=sender or uav, srcComponent=191)
    return m.disomp_target_status_encode(0, 0, 0, target, uav, D.DISOMP_TARGET_STATE_CLAIMED, cost, 0).pack(m)


def test_a_strike_resolves_at_ra_and_only_once():
    sc = _scenario(target=(Target(4, 10000.0, 10000.0, 20.0, 0.0),))
    w = World(sc)
    ra = sc.uav_model.attack_radius_m
    w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0 + ra + 10.0, 10000.0), 0.0)
    w.receive(WORLD_LINK, _claim(w, 1, 4), 0.0)
    assert not any(m.get_type() == "DISOMP_TARGET_STATUS" for _, m in _decode(w, w.poll(0.1)))
    w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0 + ra - 10.0, 10000.0), 0.2)
    out = _decode(w, w.poll(0.3))
    status = [(ch, m) for ch, m in out if m.get_type() == "DISOMP_TARGET_STATUS"]
    assert [(ch, m.target_id, m.uav_sysid, m.state, m.get_srcSystem(), m.target_system) for ch, m in status] == \
        [(WORLD_LINK, 4, 1, w.D.DISOMP_TARGET_STATE_DESTROYED, WORLD_SYSID, 1)]
    assert [m.text for ch, m in out if m.get_type() == "STATUSTEXT"] == ["UAV 1 destroyed target 4"]
    w.receive(WORLD_LINK, _claim(w, 1, 4), 0.4)  # a second claim on a destroyed target
    w.receive(WORLD_LINK, _pos_frame(w, 2, 10000.0, 10000.0), 0.4)
    w.receive(WORLD_LINK, _claim(w, 2, 4), 0.4)
    assert not any(m.get_type() == "DISOMP_TARGET_STATUS" for _, m in _decode(w, w.poll(5.0)))
    assert [e.kind for e in w.events if e.kind == "destroyed"] == ["destroyed"]
    # and it is no longer sensed nor shown
    kinds = [m.get_type() for _, m in _decode(w, w.poll(10.0))]
    assert "DISOMP_TARGET_REPORT" not in kinds and "ADSB_VEHICLE" not in kinds


@pytest.mark.parametrize("gap_m", [100.0, 260.0])  # closed within the first step (8 s), and in the second
def test_a_claim_on_a_moving_target_resolves_the_first_moment_it_is_within_ra(gap_m):
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, target_model=dataclasses.replace(sc.target_model, speed_mps=20.0),
                             target=(Target(4, 10000.0, 10000.0, 20.0, 0.0),))
    w = World(sc)
    ra = sc.uav_model.attack_radius_m
    ux = 10000.0 + ra + gap_m  # on the target's path (it drives east at 20 m/s)
    w.receive(WORLD_LINK, _claim(w, 1, 4), 0.0)
    hit = None
    for k in range(1, 1000):  # 50 Hz
        t = k * 0.02
        if k % 25 == 1:
            w.receive(WORLD_LINK, _pos_frame(w, 1, ux, 10000.0), t)
            w.receive(WORLD_LINK, _claim(w, 1, 4), t)
        if any(m.get_type() == "DISOMP_TARGET_STATUS" for _, m in _decode(w, w.poll(t))):
            hit = t
            break
    # the target is within ra once it has driven gap_m (the position is sent rounded to 1e-7 deg)
    assert hit == pytest.approx(gap_m / 20.0, abs=0.03)
    x, _ = w.destroyed_at[4]
    assert abs(ux - x) <= ra and abs(ux - x) > ra - 20.0 * 0.02 - 0.05


def test_targets_move_in_simulation_time_and_show_as_adsb():
    sc = load_scenario("paper")  # Table 1: target 1 at (3, 3) km moving east at 20 m/s
    w = World(sc)
    adsb = {m.ICAO_address - 0xD15000: m for _, m in _decode(w, w.poll(0.0)) if m.get_type() == "ADSB_VEHICLE"}
    assert sorted(adsb) == list(range(1, 10)) and adsb[1].callsign == "TGT01"
    lat0, lon0 = adsb[1].lat, adsb[1].lon
    later = {m.ICAO_address - 0xD15000: m for _, m in _decode(w, w.poll(10.0)) if m.get_type() == "ADSB_VEHICLE"}
    x0, y0 = w.frame.to_local(lat0 / 1e7, lon0 / 1e7)
    x1, y1 = w.frame.to_local(later[1].lat / 1e7, later[1].lon / 1e7)
    assert x1 - x0 == pytest.approx(200.0, abs=0.5) and y1 - y0 == pytest.approx(0.0, abs=0.5)
    assert later[1].heading == 9000  # east, compass


def test_a_claim_counts_only_from_the_uavs_own_planner():
    sc = _scenario(target=(Target(4, 10000.0, 10000.0, 20.0, 0.0),))
    w = World(sc)
    w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0, 10000.0), 0.0)
    w.receive(WORLD_LINK, _claim(w, 1, 4, sender=2), 0.0)  # UAV 2 claims in UAV 1's name
    w.poll(0.1)
    assert w.targets.alive.all() and not any(e.kind == "destroyed" for e in w.events)
    w.receive(WORLD_LINK, _claim(w, 1, 4), 0.2)
    w.poll(0.3)
    assert [e.kind for e in w.events if e.kind == "destroyed"] == ["destroyed"]


def test_targets_meet_the_kinematic_positions_at_every_step_and_move_smoothly_between():
    sc = flown_at(load_scenario("paper-case3"), 25.0)  # random movers; a step lasts 8 s
    clock = MissionClock(sc.uav_model.step_s, t0_s=5.0)
    w = World(sc, seed=3, clock=clock)
    truth = TargetTruth(sc, np.random.default_rng(np.random.SeedSequence(3).spawn(1)[0]))
    for k in range(1, 40):
        truth.move()
        state = w._state(clock.time_of(k))
        np.testing.assert_allclose(state.x, truth.x, atol=1e-9)
        np.testing.assert_allclose(state.y, truth.y, atol=1e-9)
        mid = w._state(clock.time_of(k + 0.5))
        # halfway through a step a target is about half a step (10 m) from both ends
        step_m = sc.target_model.speed_mps * sc.uav_model.step_s
        assert np.all(np.hypot(mid.x - truth.x, mid.y - truth.y) <= 0.5 * step_m + 1e-6)


def test_the_world_takes_positions_and_claims_only_from_its_uavs():
    sc = _scenario(target=(Target(4, 10000.0, 10000.0, 20.0, 0.0),))
    assert 99 not in {u.id for u in sc.uav}
    w = World(sc)
    w.receive(WORLD_LINK, _pos_frame(w, 99, 10000.0, 10000.0), 0.0)  # no UAV of the scenario
    w.receive(WORLD_LINK, _claim(w, 99, 4), 0.0)
    out = _decode(w, w.poll(0.1))
    assert 99 not in w.positions and w.targets.alive.all()
    assert not any(m.get_type() == "DISOMP_TARGET_REPORT" for _, m in out)  # nothing sensed for it
    assert w.refused_frames == 2


def test_each_step_start_and_each_first_sighting_is_said_for_the_autopilots_logs():
    """NAMED_VALUE_FLOAT DISOMPSTEP once per step, the first moment its start has passed, with
    the mission time in time_boot_ms (never before mission time 0, never past the last step),
    each with DISOMPLAST, the last step; a STATUSTEXT on each UAV's first sight of each target."""
    sc = _scenario(target=(Target(1, 10000.0, 10000.0, 30.0, 0.0),))
    w = World(sc, clock=MissionClock(8.0, t0_s=7.0), steps=3)
    w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0, 10000.0), 0.0)
    marks, words = [], []
    for k in range(0, 500):
        now = -1.0 + 0.1 * k
        if k % 10 == 0:
            w.receive(WORLD_LINK, _pos_frame(w, 1, 10000.0, 10000.0), now)
        for link, m in _decode(w, w.poll(now)):
            if m.get_type() == "NAMED_VALUE_FLOAT":
                marks.append((link, m.get_srcSystem(), m.name, m.value, m.time_boot_ms))
            elif m.get_type() == "STATUSTEXT":
                words.append(m.text)
    assert [(link, sysid, name, value) for link, sysid, name, value, _ in marks] == [
        (WORLD_LINK, WORLD_SYSID, name, value) for k in range(4) for name, value in (("DISOMPSTEP", float(k)),
                                                                                   ("DISOMPLAST", 3.0))]
    marks = [m for m in marks if m[2] == "DISOMPSTEP"]
    for (_, _, _, value, ms) in marks:
        start_ms = 1000 * (7.0 + 8.0 * value)
        assert start_ms <= ms <= start_ms + 100 + 1   # the first poll at or after the step's start (0.1 s apart)
    assert words == ["UAV 1 detected target 1"]
