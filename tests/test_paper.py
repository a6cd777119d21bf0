"""The paper's comparison (Sec. 4.3, Fig. 9 and 11): 20 runs of 500 steps, seeds 0..19.

Paper: DISOMP 2.5 targets on average with 2 UAVs, Scan-Search 2.0, DISOMP 3.3 with 3 UAVs.
DISOMP+ must beat those figures and the random walk, with a significant difference
(Welch's t-test), and a third UAV must help it; its search must find more of the probe
targets than the lawnmower's and the random walk's, and no planner more than the area its
footprints can sweep. The held-out comparison with every baseline is ``disomp benchmark``
(docs/results.md).
"""

import numpy as np
import pytest

from disomp_mav.benchmark import welch
from disomp_mav.campaign import run_campaign
from disomp_mav.kinematic import simulate
from disomp_mav.scenario import load_scenario
from disomp_mav.world.metrics import probe_detection, swept_area_bound


def _destroyed(result, planner):
    return [r["targets_destroyed"] for r in result[planner]["runs"]]


@pytest.fixture(scope="module")
def two_uavs():
    return run_campaign(load_scenario("paper"), ["disomp+", "random"], runs=20, steps=500, workers=2)["planners"]


def test_disomp_plus_beats_the_paper_and_the_random_walk(two_uavs):
    plus, rand = _destroyed(two_uavs, "disomp+"), _destroyed(two_uavs, "random")
    assert sum(plus) / len(plus) >= 4.0  # the paper's DISOMP: 2.5
    w = welch(plus, rand)
    assert w["diff"] > 0 and w["p"] < 0.05, w


def test_three_uavs_beat_two(two_uavs):
    three = run_campaign(load_scenario("paper-case1"), ["disomp+"], runs=20, steps=500, workers=2)["planners"]
    w = welch(_destroyed(three, "disomp+"), _destroyed(two_uavs, "disomp+"))
    assert three["disomp+"]["targets_destroyed"]["mean"] >= 3.3  # the paper's DISOMP with 3 UAVs
    assert w["diff"] > 0 and w["p"] < 0.05, w


def test_disomp_plus_finds_more_probe_targets_than_the_lawnmower_and_the_random_walk():
    sc = load_scenario("paper")

    def share(planner, seed):
        res = simulate(sc, planner, 500, seed)
        return probe_detection(sc, res.trajectory, 500)

    plus = [share("disomp+", s) for s in range(4)]
    scan = share("scan", 0)  # the same lanes whatever the seed
    rand = [share("random", s) for s in range(4)]
    bound = swept_area_bound(sc, 500)  # what two footprints can sweep in 500 steps: 60.7%
    assert max(plus + rand + [scan]) <= bound
    assert np.mean(plus) >= scan + 0.03, (plus, scan)  # measured: 51% against 46%
    assert np.mean(plus) >= np.mean(rand) + 0.10, (plus, rand)  # and 34%
