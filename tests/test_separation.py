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


def _limits():
    from disomp_mav.planners.safety import Limits
    from disomp_mav.scenario import load_scenario

    return Limits.of(load_scenario("paper"))


def test_the_filter_is_functions_of_the_pose_the_neighbours_and_the_keepouts():
    """No agent needed: a keep-out ahead refuses the straight step, a neighbour committed to the
    straight step's end takes its margin below zero, and ``toward`` gives the safe heading
    nearest the wanted one, the same for the same arguments."""
    import numpy as np

    from disomp_mav.paper.avoid import KeepOut
    from disomp_mav.paper.comm import Neighbour
    from disomp_mav.planners.observation import Observation
    from disomp_mav.planners.safety import evaluate, pick, toward

    lim = _limits()
    x, y, d = 10_000.0, 10_000.0, lim.step_m  # the middle of the 20 km area
    heads = np.array([0.0, 45.0, -45.0])
    clear = evaluate(lim, [], x, y, heads, [])
    assert clear.ok.all() and np.isinf(clear.m1).all()
    ahead = [KeepOut(1, x + 1.5 * d, y, 0.8 * d)]
    blocked = evaluate(lim, ahead, x, y, heads, [])
    assert not blocked.ok[0] and blocked.room[0] < 0
    nb = Neighbour(2, x + 2 * d, y, 180.0, 0, (x + d, y), 180.0)  # it steps to where we would
    near = evaluate(lim, [], x, y, heads, [nb])
    assert near.m1[0] < 0 and near.m1[0] < min(near.m1[1], near.m1[2])
    assert pick(near, np.array([1.0, 0.0, 0.0])) != 0  # the preferred heading is not the safe one
    obs = Observation(step=0, x_m=x, y_m=y, heading_deg=0.0)
    got = toward(lim, ahead, obs, 0.0, [])
    assert got != 0.0 and abs(got) <= lim.turn_deg
    assert toward(lim, ahead, obs, 0.0, []) == got
    assert toward(lim, [], obs, 10.0, []) == 10.0  # nothing in the way: what was wanted
