"""Parallel approach (Eq. 19-20) against its closed form and its defining property."""

import math

import pytest
from hypothesis import given, strategies as st

from disomp_mav.paper.attack import clamp_turn, pa_heading
from disomp_mav.geometry import wrap_deg


def test_closed_form_crossing_target():
    # target 1 km east, moving north at 20 m/s; UAV at 200 m/s leads it by asin(0.1)
    cmd = pa_heading(0.0, 0.0, 200.0, 1000.0, 0.0, 90.0, 20.0)
    assert cmd.parallel_approach
    assert cmd.heading_deg == pytest.approx(math.degrees(math.asin(0.1)))


def test_receding_and_approaching_targets_need_no_lead():
    assert pa_heading(0, 0, 200, 1000, 0, 0.0, 20).heading_deg == pytest.approx(0.0)
    assert pa_heading(0, 0, 200, 1000, 0, 180.0, 20).heading_deg == pytest.approx(0.0, abs=1e-9)


@given(
    st.floats(-5000, 5000), st.floats(-5000, 5000), st.floats(-180, 180),
    st.floats(0, 60), st.floats(100, 300),
)
def test_line_of_sight_does_not_rotate(tx, ty, th, vt, vu):
    if math.hypot(tx, ty) < 1.0:
        return
    cmd = pa_heading(0.0, 0.0, vu, tx, ty, th, vt)
    q = math.atan2(ty, tx)
    su = math.radians(cmd.heading_deg)
    # Eq. 19: the velocity components across the line of sight are equal
    assert vu * math.sin(su - q) == pytest.approx(vt * math.sin(math.radians(th) - q), abs=1e-6)
    # and the UAV closes in along it
    assert vu * math.cos(su - q) - vt * math.cos(math.radians(th) - q) > 0


def test_intercepts_a_straight_target_on_a_straight_line():
    """Flying PA's heading, recomputed every 0.1 s, the UAV meets a target 3.2 km away that
    crosses at 20 m/s, on one straight line, at the time the closed form gives."""
    ux, uy, tx, ty = 0.0, 0.0, 3000.0, 1000.0
    vu, vt, th = 200.0, 20.0, math.radians(120.0)
    dt = 0.1
    headings, t = [], 0.0
    while math.hypot(tx - ux, ty - uy) > vu * dt and t < 60.0:
        h = pa_heading(ux, uy, vu, tx, ty, math.degrees(th), vt).heading_deg
        headings.append(h)
        ux += vu * dt * math.cos(math.radians(h))
        uy += vu * dt * math.sin(math.radians(h))
        tx += vt * dt * math.cos(th)
        ty += vt * dt * math.sin(th)
        t += dt
    assert math.hypot(tx - ux, ty - uy) <= vu * dt  # it got there
    assert max(headings) - min(headings) < 1e-6     # parallel approach flies a straight line
    # closing speed along the line of sight is constant: time = range / (V_u cos(a) - V_T cos(b))
    q = math.atan2(1000.0, 3000.0)
    su = math.radians(headings[0])
    closing = vu * math.cos(su - q) - vt * math.cos(th - q)
    assert t == pytest.approx(math.hypot(3000.0, 1000.0) / closing, abs=2 * dt)


def test_no_solution_falls_back_to_pure_pursuit():
    cmd = pa_heading(0.0, 0.0, 10.0, 1000.0, 0.0, 90.0, 50.0)  # V_T sin psi_T > V_u
    assert not cmd.parallel_approach
    assert cmd.heading_deg == pytest.approx(0.0)


@given(st.floats(-180, 180), st.floats(-180, 180), st.floats(1, 90))
def test_clamp_turn_stays_within_limit(cur, want, lim):
    out = clamp_turn(cur, want, lim)
    assert abs(wrap_deg(out - cur)) <= lim + 1e-9
    if abs(wrap_deg(want - cur)) <= lim:
        assert wrap_deg(out - want) == pytest.approx(0.0, abs=1e-9)
