"""Dubins paths (all six words) and the threat-avoidance path, as properties."""

import math

import numpy as np
from hypothesis import assume, given, settings, strategies as st

from disomp_mav.paper.avoid import KeepOut, avoidance_path, first_blocking, must_avoid
from disomp_mav.paper.dubins import WORDS, all_paths, shortest_path

coord = st.floats(-2000, 2000)
angle = st.floats(-math.pi, math.pi)
radius = st.floats(20, 500)


def _angdiff(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


@given(coord, coord, angle, coord, coord, angle, radius)
def test_every_word_ends_at_the_goal_and_lengths_add_up(x0, y0, h0, x1, y1, h1, r):
    paths = all_paths((x0, y0, h0), (x1, y1, h1), r)
    assert paths, "some Dubins word always exists"
    for p in paths:
        assert p.word in WORDS
        ex, ey, eh = p.end
        assert math.hypot(ex - x1, ey - y1) < 1e-6 * max(1.0, r)
        assert _angdiff(eh, h1) < 1e-7
        assert p.length_m == sum(p.lengths_m)
        assert all(v >= 0 for v in p.lengths_m)
        # the middle turn of a CCC word is at least a half circle and less than a whole one;
        # a whole one is the same pose as none, and is flown as none (length 0)
        if p.word in ("RLR", "LRL"):
            middle = p.lengths_m[1] if p.lengths_m[1] > 0.0 else 2.0 * math.pi * r
            assert math.pi * r - 1e-6 <= middle <= 2.0 * math.pi * r + 1e-6
    best = shortest_path((x0, y0, h0), (x1, y1, h1), r)
    assert best.length_m == min(p.length_m for p in paths)
    assert best.length_m >= math.hypot(x1 - x0, y1 - y0) - 1e-6


@given(coord, coord, angle, coord, coord, angle, radius)
@settings(max_examples=50)
def test_samples_are_continuous_with_bounded_curvature(x0, y0, h0, x1, y1, h1, r):
    p = shortest_path((x0, y0, h0), (x1, y1, h1), r)
    step = r / 10
    pts = p.sample(step)
    gaps = np.hypot(*np.diff(pts[:, :2], axis=0).T)
    assert gaps.max() <= step + 1e-6
    turns = np.abs((np.diff(pts[:, 2]) + math.pi) % (2 * math.pi) - math.pi)
    assert turns.max() <= step / r + 1e-6  # heading changes by at most 1/r per metre of path


def test_known_lengths():
    r = 100.0
    # straight ahead: pure S
    p = shortest_path((0, 0, 0), (500, 0, 0), r)
    assert math.isclose(p.length_m, 500.0)
    # a U-turn to a point 2r to the left: one half circle
    p = shortest_path((0, 0, 0), (0, 200, math.pi), r)
    assert math.isclose(p.length_m, math.pi * r, rel_tol=1e-9) and p.word[0] == "L"


threat = KeepOut(1, 0.0, 0.0, 1500.0)


# From where a UAV first senses a threat (two turning diameters and a step outside the
# keep-out at the least), heading roughly at it, with the goal on the far side.
@given(st.floats(0, 2 * math.pi), st.floats(1500 + 2 * 261.3 + 200, 4000), st.floats(-60, 60), st.floats(0.3, 1.7))
@settings(max_examples=60, deadline=None)
def test_avoidance_path_clears_the_threat_and_reaches_the_goal(bearing, dist, off_deg, goal_side):
    x, y = dist * math.cos(bearing), dist * math.sin(bearing)
    heading = math.degrees(bearing + math.pi) + off_deg       # roughly at the threat
    gb = bearing + math.pi * goal_side                         # goal on the other side
    gx, gy = 2500 * math.cos(gb), 2500 * math.sin(gb)
    assume(first_blocking(x, y, gx, gy, [threat]) is threat)
    ox, oy = 10000.0, 10000.0  # keep the area out of the way: shift into a 20 km square
    t = KeepOut(1, ox, oy, threat.radius_m)
    path = avoidance_path(x + ox, y + oy, heading, gx + ox, gy + oy, t, [t], 261.3, 200.0, 20000.0, 20000.0)
    assert path is not None
    assert np.hypot(path[0, 0] - x - ox, path[0, 1] - y - oy) < 1e-6
    assert np.hypot(path[-1, 0] - gx - ox, path[-1, 1] - gy - oy) < 1e-6
    assert np.hypot(path[:, 0] - ox, path[:, 1] - oy).min() >= t.radius_m
    # sampled densely enough that the keep-out check on its points is a check of the path
    assert np.hypot(*np.diff(path, axis=0).T).max() <= 200.0 / 4 + 1e-6


def test_threat_judgment_is_the_papers_test_with_the_reach():
    t = KeepOut(1, 0.0, 0.0, 1000.0)
    assert must_avoid(1200.0, 0.0, 200.0, t)        # d >= d_il - lambda R_T: 200 >= 200
    assert not must_avoid(1201.0, 0.0, 200.0, t)
    assert first_blocking(-3000, 0, 3000, 0, [t]) is t
    assert first_blocking(-3000, 1001, 3000, 1001, [t]) is None
