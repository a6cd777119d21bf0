"""The separation model: reach bounds hold for every turn sequence and nest step to step."""

import math

from hypothesis import given, strategies as st

from disomp_mav.planners.safety import _reach

D = 200.0
PHI = math.radians(45.0)
SPREAD = 2 * D * math.sin(PHI / 2)

turns = st.lists(st.floats(-PHI, PHI), min_size=3, max_size=3)


def _fly(h, ts, steps):
    """Position after ``steps`` (fractional) steps turning by ``ts[k]`` before step k."""
    x = y = 0.0
    k = 0
    while steps > 0:
        h += ts[k]
        run = min(1.0, steps)
        x += run * D * math.cos(h)
        y += run * D * math.sin(h)
        steps -= run
        k += 1
    return x, y, h


@given(turns, st.floats(0.0, 3.0))
def test_reach_bounds_every_turn_sequence(ts, s):
    x, y, _ = _fly(0.0, ts, s)
    assert math.hypot(x - s * D, y) <= _reach(s) * SPREAD + 1e-6


@given(st.floats(-PHI, PHI), st.floats(1.0, 3.0))
def test_next_steps_disk_lies_inside_this_steps_disk(t1, s):
    # after one step turned by t1, the new straight-on prediction and its bound for s - 1
    # more steps stay inside the bound for s steps made now
    nx, ny, h = _fly(0.0, [t1, 0.0, 0.0], 1.0)
    cx, cy = nx + (s - 1) * D * math.cos(h), ny + (s - 1) * D * math.sin(h)
    assert math.hypot(cx - s * D, cy) + _reach(s - 1) * SPREAD <= _reach(s) * SPREAD + 1e-6
