"""The paper's comparison (Sec. 4.3, Fig. 9 and 11): 20 runs of 500 steps, seeds 0..19.

Paper: DISOMP 2.5 targets on average with 2 UAVs, Scan-Search 2.0, DISOMP 3.3 with 3 UAVs.
DISOMP+ must beat those figures and the random walk, with a significant difference
(Welch's t-test), and a third UAV must help it. The held-out comparison with every
baseline is ``disomp benchmark`` (README).
"""

import pytest

from disomp_mav.benchmark import welch
from disomp_mav.campaign import run_campaign
from disomp_mav.scenario import load_scenario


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
