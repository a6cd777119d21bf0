"""Communication: link model of the kinematic channel, and Eq. 14 prediction."""

import math

import numpy as np
import pytest

from disomp_mav.paper.comm import CommChannel, NeighbourTable, StateReport
from disomp_mav.scenario import CommParams


def _report(uav, step, x=0.0, y=0.0, h=0.0):
    return StateReport(uav, step, x, y, h)


def test_perfect_link_delivers_next_step_to_everyone_else():
    ch = CommChannel(CommParams(), np.random.default_rng(0))
    pos = {1: (0.0, 0.0), 2: (100.0, 0.0), 3: (5e4, 0.0)}
    ch.send(4, 1, [_report(1, 5)], pos)
    assert ch.deliver(4) == {}
    got = ch.deliver(5)
    assert set(got) == {2, 3} and got[2][0].uav == 1


def test_range_delay_and_loss():
    rng = np.random.default_rng(3)
    ch = CommChannel(CommParams(range_m=1000.0, delay_steps=2, loss_prob=0.3), rng)
    pos = {1: (0.0, 0.0), 2: (999.0, 0.0), 3: (1001.0, 0.0)}
    for k in range(10000):
        ch.send(k, 1, [_report(1, k)], pos)
    delivered = 0
    for k in range(10003):
        got = ch.deliver(k)
        assert 3 not in got                    # beyond range: never
        for m in got.get(2, []):
            assert k == m.step + 3             # sent at step k, it arrives at k + 1 + delay
            delivered += 1
    assert delivered / 10000 == pytest.approx(0.7, abs=0.03)
    assert ch.lost + ch.delivered + ch.out_of_range == ch.sent


def test_eq14_prediction_of_a_late_neighbour():
    nt = NeighbourTable(step_m=200.0, timeout_steps=10)
    assert nt.update(_report(2, 7, 1000.0, 500.0, 90.0))
    assert not nt.update(_report(2, 6, 0.0, 0.0, 0.0))        # older report ignored
    (nb,) = nt.predicted(7)
    assert (nb.x_m, nb.y_m, nb.age_steps) == (1000.0, 500.0, 0)
    (nb,) = nt.predicted(10)                                    # 3 steps late: 600 m north
    assert nb.x_m == pytest.approx(1000.0) and nb.y_m == pytest.approx(1100.0) and nb.age_steps == 3
    nt.update(_report(3, 10, 0.0, 0.0, 45.0))
    nb3 = [n for n in nt.predicted(12) if n.uav == 3][0]
    assert math.hypot(nb3.x_m, nb3.y_m) == pytest.approx(400.0)
    assert [n.uav for n in nt.predicted(18)] == [3]             # uav 2 timed out (age 11)


def test_intent_is_used_only_for_the_step_it_was_committed_in():
    from disomp_mav.paper.comm import StepIntent

    nt = NeighbourTable(step_m=200.0, timeout_steps=10)
    nt.update(_report(2, 5, 100.0, 100.0, 0.0))
    nt.intend(StepIntent(2, 5, 300.0, 100.0, 0.0))
    (nb,) = nt.predicted(5)
    assert nb.next_xy == (300.0, 100.0)
    (nb,) = nt.predicted(6)  # the report is a step old: the old intent no longer applies
    assert nb.next_xy is None and nb.age_steps == 1


def test_a_committed_step_heard_late_is_where_the_neighbour_is_now():
    from disomp_mav.planners.safety import _neighbour_at, _reach
    from disomp_mav.paper.comm import StepIntent

    nt = NeighbourTable(step_m=200.0, timeout_steps=10)
    nt.update(_report(2, 5, 100.0, 100.0, 0.0))
    nt.intend(StepIntent(2, 5, 241.4, 241.4, 45.0))   # sent in step 5, heard in step 6
    (nb,) = nt.predicted(6)
    # the search keeps Eq. 14 (one step straight on from the report) ...
    assert (nb.x_m, nb.y_m, nb.age_steps) == (pytest.approx(300.0), pytest.approx(100.0), 1)
    # ... the safety filter starts from the committed step, as uncertain as a fresh report
    assert nb.now_xy == (241.4, 241.4) and nb.now_heading_deg == 45.0
    qx, qy, unc = _neighbour_at(nb, 1.0, 200.0, 150.0)
    assert (qx, qy) == (pytest.approx(241.4 + 141.42, abs=0.01), pytest.approx(241.4 + 141.42, abs=0.01))
    assert unc == pytest.approx(_reach(1.0) * 150.0)
    # a report newer than the intent's start wins; an intent two steps old is ignored
    nt.update(_report(2, 5.5, 170.0, 120.0, 10.0))
    assert nt.predicted(6)[0].now_xy is None
    nt2 = NeighbourTable(step_m=200.0, timeout_steps=10)
    nt2.update(_report(2, 5, 100.0, 100.0, 0.0))
    nt2.intend(StepIntent(2, 5, 241.4, 241.4, 45.0))
    assert nt2.predicted(7)[0].now_xy is None
