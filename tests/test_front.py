"""front: the team cuts the area into one strip per UAV and moves one sweep front across it,
cuts it again when a UAV is lost, waits longer for a neighbour on a lossier link, and with
four UAVs finds more than DISOMP+ and the lawnmower."""

import math

import numpy as np
import pytest

from disomp_mav.campaign.spec import place_uavs
from disomp_mav.grid import Grid
from disomp_mav.kinematic import simulate
from disomp_mav.paper.comm import StateReport
from disomp_mav.planners import FrontAgent, make_agent
from disomp_mav.planners.front import sweep_capacity
from disomp_mav.scenario import load_scenario, scenario_from_dict, scenario_to_dict
from disomp_mav.world.metrics import probe_detection


def _paper(uavs: int, **extra):
    d = place_uavs(scenario_to_dict(load_scenario("paper")), uavs)
    d.update(extra)
    return scenario_from_dict(d, f"paper with {uavs} UAVs")


def _agents(sc):
    grid = Grid(sc.area.nx, sc.area.ny, sc.area.cell_m)
    return {u.id: make_agent("front", u.id, sc, grid) for u in sc.uav}


def test_the_strips_cut_the_area_and_every_front_leaves_the_same_edge():
    sc = load_scenario("random-3002")   # five UAVs spread over the area, one threat
    agents = _agents(sc)
    assert all(a.sweeping for a in agents.values()), f"capacity {sweep_capacity(sc):.2f}"
    team = tuple(sorted(agents))
    cuts = {a._choose_cut() for a in agents.values()}
    assert len(cuts) == 1, "every UAV works out the same cut from the scenario alone"
    axis, direction = cuts.pop()
    rs = sc.uav_model.detect_radius_m
    across = (sc.area.width_m, sc.area.height_m)[axis]
    along = (sc.area.height_m, sc.area.width_m)[axis]
    strips = []
    for u in sc.uav:
        pts = np.array(agents[u.id].lanes(team, u.id, axis, direction, u.x_m, u.y_m))
        a, v = pts[:, axis], pts[:, 1 - axis]
        strips.append((a.min() - rs, a.max() + rs))
        rows = np.unique(np.round(v, 6))
        assert np.diff(rows).max() <= 2 * rs + 1e-6, "lanes 2 R_S apart at most"
        assert rows[0] <= rs + 1e-6 and rows[-1] >= along - rs - 1e-6, "the lanes sweep the strip end to end"
        first = v[0]
        assert first == pytest.approx(rows[0] if direction > 0 else rows[-1]), "the front leaves the team's edge"
        assert (np.diff(v) * direction >= -1e-6).all(), "the front only moves on"
    strips.sort()
    assert strips[0][0] == pytest.approx(0.0) and strips[-1][1] == pytest.approx(across)
    for (_, hi), (lo, _) in zip(strips, strips[1:]):
        assert lo == pytest.approx(hi), "strips meet edge to edge"
    starts = sorted(sc.uav, key=lambda u: ((u.x_m, u.y_m)[axis], u.id))
    mids = [np.mean(agents[u.id].lanes(team, u.id, axis, direction, u.x_m, u.y_m), axis=0)[axis] for u in starts]
    assert mids == sorted(mids), "each UAV's strip is in the order of the starts along the cut"


def test_the_front_is_flown_only_where_the_team_can_sweep_the_area_about_once():
    assert sweep_capacity(_paper(2)) == pytest.approx(0.6)
    kinds = {n: next(iter(_agents(_paper(n)).values())).sweeping for n in (2, 3, 4, 5, 6, 8)}
    assert kinds == {2: False, 3: True, 4: True, 5: True, 6: False, 8: False}


def test_a_neighbour_on_a_lossy_link_is_waited_for_longer():
    sc = _paper(4)
    a = _agents(sc)[1]
    base = sc.comm.neighbour_timeout_steps
    assert a.lost_after_steps() == 3 * base   # nothing heard yet
    for k in range(40):
        a._heard(StateReport(2, k, 0.0, 0.0, 0.0))
    assert a.lost_after_steps() == base
    b = _agents(sc)[1]
    for k in range(0, 200, 5):   # one report in five heard: 0.8^52 < 1e-5
        b._heard(StateReport(2, k, 0.0, 0.0, 0.0))
    assert b.lost_after_steps() == math.ceil(math.log(1e-5) / math.log(1 - 40 / 196))
    last = 195 + b.lost_after_steps()   # UAV 2 last heard at step 195; UAVs 3 and 4 never, since step 0
    assert b.team(last) == (1, 2) and b.team(last + 1) == (1,)


class Recording(FrontAgent):
    """front, keeping each team it cut the area for (step, team)."""

    teams: dict[int, list] = {}

    def search(self, obs, rng, neighbours):
        old = self._team
        heading = super().search(obs, rng, neighbours)
        if self._team != old:
            Recording.teams.setdefault(self.id, []).append((obs.step, self._team))
        return heading


def test_the_others_cut_the_area_again_when_a_uav_is_lost():
    sc = _paper(4, event=[{"step": 60, "uav": 4, "kind": "lost"}])
    Recording.teams = {}
    s = simulate(sc, f"{__name__}:Recording", 160, 0).summary
    assert s["max_turn_deg"] <= sc.uav_model.max_turn_deg + 1e-9
    for uav in (1, 2, 3):
        cuts = Recording.teams[uav]
        assert cuts[0] == (0, (1, 2, 3, 4)), cuts
        later = [(step, team) for step, team in cuts if step > 60]
        assert later and later[-1][1] == (1, 2, 3), cuts
        assert 60 + sc.comm.neighbour_timeout_steps <= later[-1][0] <= 60 + sc.comm.neighbour_timeout_steps + 2


def test_four_uavs_find_more_with_the_front_than_with_disomp_plus_or_the_lawnmower():
    sc = _paper(4)
    share = {p: probe_detection(sc, simulate(sc, p, 500, 0).trajectory, 500, probes=500) for p in ("front", "disomp+", "scan")}
    assert share["front"] > share["disomp+"] + 0.03, share   # measured: 88% against 81%, seeds 0-3 alike
    assert share["front"] > share["scan"] + 0.03, share      # and 75%
