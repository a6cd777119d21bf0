"""Eq. 16 kernel, Eq. 17 global update, Eq. 18 transition."""

import numpy as np
import pytest

from disomp_mav.paper.aco import PheromoneMap, choose_candidate, local_kernel, transition_scores
from disomp_mav.grid import Grid


def test_eq16_kernel_values():
    k = local_kernel(30.0, 2.0)
    assert k.shape == (61, 61)
    c = 30
    assert k[c, c] == pytest.approx(2.0)                       # d = 0: the full Delta tau_l0
    assert k[c, c + 15] == pytest.approx(2.0 * (30**4 - 15**4) / 30**4)  # d = R/2: 15/16 of it
    assert k[c + 30, c] == pytest.approx(0.0)                  # d = R: nothing
    assert k[c + 21, c + 22] == 0.0                            # d > R: nothing (sqrt(925) > 30)
    d = np.hypot(*np.mgrid[-30:31, -30:31])
    inside = d <= 30
    np.testing.assert_allclose(k[inside], 2.0 * (30**4 - d[inside] ** 4) / 30**4, rtol=1e-6)


def test_eq15_local_update_subtracts_kernel_and_floors_at_zero():
    g = Grid(100, 80, 20.0)
    tau = PheromoneMap(g, 1.5)
    k = local_kernel(10.0, 2.0)
    tau.local_update(50, 40, k)
    v = tau.values()
    assert v[40, 50] == 0.0                       # 1.5 - 2 floored at 0
    assert v[40, 58] == pytest.approx(1.5 - 2.0 * (1 - (8 / 10) ** 4))
    assert v[40, 61] == pytest.approx(1.5)        # outside R
    tau.local_update(0, 0, k)                     # clipped at the corner, no error
    assert tau.values()[0, 0] == 0.0 and tau.values()[0, 11] == pytest.approx(1.5)


def test_eq17_global_update_adds_f_dtau_g0_everywhere():
    g = Grid(50, 50, 20.0)
    tau = PheromoneMap(g, 1.0)
    tau.local_update(25, 25, local_kernel(5.0, 2.0))
    before = tau.values()
    tau.global_update(0.022, 10.0)
    tau.global_update(0.022, 10.0)
    np.testing.assert_allclose(tau.values(), before + 2 * 0.22, rtol=1e-6)
    # the floor follows the offset: a cell emptied after the update sits at 0 again
    tau.local_update(25, 25, local_kernel(5.0, 50.0))
    assert tau.values()[25, 25] == pytest.approx(0.0, abs=1e-6)


def test_eq18_argmax_on_a_hand_made_map():
    tau = np.array([5.0, 3.0, 4.0, 0.5])
    eta = np.array([0.1, 1.0, 0.5, 1.0])
    s = transition_scores(tau, eta, 2.0, 5.0)
    np.testing.assert_allclose(s, tau**2 * eta**5)
    rng = np.random.default_rng(0)
    assert choose_candidate(s, np.ones(4, bool), rng, 0.0) == 1          # 9 beats 25e-5, 0.5 and 0.25
    assert choose_candidate(s, np.array([1, 0, 1, 1], bool), rng, 0.0) == 2
    assert choose_candidate(s, np.zeros(4, bool), rng, 0.0) is None
    # alpha = 0: pheromone ignored; beta = 0: heuristic ignored
    assert int(np.argmax(transition_scores(tau, eta, 0.0, 5.0))) in (1, 3)
    assert int(np.argmax(transition_scores(tau, eta, 2.0, 0.0))) == 0


def test_ties_and_exploration_use_the_generator():
    s = np.array([1.0, 1.0, 0.0])
    picks = {choose_candidate(s, np.ones(3, bool), np.random.default_rng(seed), 0.0) for seed in range(40)}
    assert picks == {0, 1}
    s = np.array([1.0, 3.0])
    rng = np.random.default_rng(1)
    draws = [choose_candidate(s, np.ones(2, bool), rng, 1.0) for _ in range(4000)]
    assert np.mean(draws) == pytest.approx(0.75, abs=0.03)  # proportional to the scores
