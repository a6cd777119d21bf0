"""The paper's comparison (Sec. 4.3, Fig. 9 and 11): 20 runs of 500 steps.

Paper: DISOMP 2.5 targets on average with 2 UAVs, Scan-Search 2.0, DISOMP 3.3 with 3 UAVs.
Ours must not be worse. Deterministic: seeds 0..19.
"""

import pytest

from disomp_mav.campaign import run_campaign
from disomp_mav.scenario import load_scenario


@pytest.fixture(scope="module")
def two_uavs():
    return run_campaign(load_scenario("paper"), ["disomp", "scan"], runs=20, steps=500, workers=2)["planners"]


def test_disomp_beats_the_paper_and_scan_search(two_uavs):
    disomp = two_uavs["disomp"]["targets_destroyed"]["mean"]
    scan = two_uavs["scan"]["targets_destroyed"]["mean"]
    assert disomp >= 2.5
    assert disomp > scan


def test_three_uavs_beat_two(two_uavs):
    three = run_campaign(load_scenario("paper-case1"), ["disomp"], runs=20, steps=500, workers=2)["planners"]["disomp"]
    assert three["targets_destroyed"]["mean"] >= 3.3
    assert three["targets_destroyed"]["mean"] > two_uavs["disomp"]["targets_destroyed"]["mean"]
