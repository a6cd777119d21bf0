"""The kinematic simulator: invariants over every scenario and planner, determinism,
convergence of coverage, joining and lost UAVs, and one attacker per target."""

import dataclasses
import functools
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from disomp_mav.planners import PLANNERS
from disomp_mav.kinematic import simulate
from disomp_mav.scenario import BUILTIN_NAMES, Area, Event, Target, Threat, UavStart, load_scenario

SCENARIOS = (*BUILTIN_NAMES, "random-2", "random-7")  # and two of the generated family (3 UAVs; 3 threats)


def _check_invariants(sc, s):
    m = sc.uav_model
    assert s["max_turn_deg"] <= m.max_turn_deg + 1e-9
    assert s["turns_clamped"] == 0, "the planner asked for more than phi_max"
    assert s["min_border_clearance_m"] >= 0.0, "a UAV left the area"
    if sc.threat:
        assert s["min_threat_clearance_m"] >= 0.0, "a UAV entered a threat"
    if s["min_separation_m"] is not None:
        assert s["min_separation_m"] >= m.min_separation_m, "two UAVs closer than d_min"


PAIRS = [(n, p) for n in SCENARIOS for p in PLANNERS]
PAIR_STEPS = 400   # each pair's run: a 2-UAV paper mission covers 40% in it
SEED_OF = {pair: k % 2 for k, pair in enumerate(PAIRS)}   # one run of PAIR_STEPS per pair, seeds 0 and 1 in turn
SQUEEZED = [("random-8", "disomp", 1000, 1), ("random-8", "disomp+", 1000, 3)]
CONFLICTS = [("paper-case4", "disomp", 500, 1019), ("random-2028", "scan", 500, 2028), ("random-2038", "disomp+", 500, 2038)]


def _simulate(job):
    name, planner, steps, seed = job
    return simulate(load_scenario(name), planner, steps, seed)


@functools.lru_cache(maxsize=1)
def _runs() -> dict:
    """Every run this module checks, flown once on every core (each run is the same
    whichever process flies it)."""
    from disomp_mav.pool import quiet_worker

    jobs = [(n, p, PAIR_STEPS, SEED_OF[(n, p)]) for n, p in PAIRS] + SQUEEZED + CONFLICTS
    with ProcessPoolExecutor(max_workers=os.cpu_count() or 1, initializer=quiet_worker) as ex:
        return dict(zip(jobs, ex.map(_simulate, jobs)))


@pytest.fixture(scope="module", params=PAIRS, ids=lambda x: f"{x[0]}-{x[1]}")
def run(request):
    name, planner = request.param
    return load_scenario(name), [_runs()[(name, planner, PAIR_STEPS, SEED_OF[(name, planner)])]]


def test_invariants_hold_over_every_run(run):
    sc, results = run
    for r in results:
        _check_invariants(sc, r.summary)


@pytest.mark.parametrize("job", SQUEEZED, ids=lambda j: f"{j[1]}-{j[3]}")
def test_uavs_squeezed_under_two_overlapping_threats_keep_d_min(job):
    # random-8: eight UAVs, and under the two overlapping keep-outs near (9.5 km, 6.6 km) a
    # notch that a UAV can fly into only one way. These two runs met there head-on (6 m
    # and 12 m apart) while each planner's tiers judged the other's path straight.
    _check_invariants(load_scenario(job[0]), _runs()[job].summary)


@pytest.mark.parametrize("job", CONFLICTS, ids=lambda j: f"{j[0]}-{j[1]}-{j[3]}")
def test_uavs_in_a_conflict_turn_away_instead_of_zig_zagging(job):
    # Three of the benchmark's runs that came within 5.6 m, 7.7 m and 30.3 m while the
    # tiers past the first two still followed the search's preference: two UAVs head-on
    # along the west edge, each free to turn only away from it; one following a keep-out's
    # edge while another crossed it; two side by side turned into each other by a
    # keep-out. In each, both alternated between two headings, each reacting to the
    # other's last one.
    _check_invariants(load_scenario(job[0]), _runs()[job].summary)


def test_trajectory_is_consistent_with_the_summary(run):
    sc, results = run
    r = results[0]
    d = sc.uav_model.step_m
    by_uav = {}
    for row in r.trajectory:
        by_uav.setdefault(row.uav, []).append((row.step, row.x_m, row.y_m, row.heading_deg))
    for uav, rows in by_uav.items():
        steps = [row[0] for row in rows]
        assert steps == list(range(steps[0], steps[0] + len(steps)))
        xy = np.array([(row[1], row[2]) for row in rows])
        np.testing.assert_allclose(np.hypot(*np.diff(xy, axis=0).T), d, rtol=1e-9)
    destroyed = [e for e in r.summary["events"] if e["kind"] == "destroyed"]
    assert r.summary["targets_destroyed"] == len(destroyed) == len({e["target"] for e in destroyed})
    values = {t.id: t.value for t in sc.target}
    assert r.summary["attack_value"] == sum(values[e["target"]] for e in destroyed)


def _strip_timing(summary):
    s = json.loads(json.dumps(summary))
    s.pop("decision_ms")
    s.pop("wall_s")
    return s


@pytest.mark.parametrize("name", ["paper-case3", "paper-case4"])
def test_same_seed_same_summary(name):
    sc = load_scenario(name)
    a = _strip_timing(simulate(sc, "disomp", 300, 5).summary)
    b = _strip_timing(simulate(sc, "disomp", 300, 5).summary)
    c = _strip_timing(simulate(sc, "disomp", 300, 6).summary)
    assert a == b
    assert a != c


def _small(**uav_model):
    sc = load_scenario("paper")
    return dataclasses.replace(
        sc,
        name="small",
        area=Area(width_m=4000.0, height_m=4000.0, cell_m=20.0),
        uav_model=dataclasses.replace(sc.uav_model, **uav_model),
        uav=(UavStart(1, 1000.0, 2000.0), UavStart(2, 3000.0, 2000.0)),
        target=(),
    )


def test_coverage_converges_to_100_percent_on_a_small_grid():
    sc = _small()
    s = simulate(sc, "disomp", 3000, 0).summary
    assert s["coverage"] == 1.0
    curve = [c for _, c in s["coverage_curve"]]
    assert all(b >= a for a, b in zip(curve, curve[1:]))
    _check_invariants(sc, s)


def test_escape_heads_for_the_nearest_unsearched_cell_after_the_stall_threshold():
    from disomp_mav.planners import DisompAgent, Observation
    from disomp_mav.kinematic import grid_of
    from disomp_mav.planners.phases import Phase

    sc = load_scenario("paper")
    agent = DisompAgent(1, sc, grid_of(sc))
    agent.coverage.covered[:] = True
    agent.coverage.covered[180:185, 20:25] = False  # one unsearched patch, 20 km away: too far to stumble on
    agent.coverage.count = int(agent.coverage.covered.sum())
    rng = np.random.default_rng(0)
    x, y, h = 18000.0, 18000.0, 0.0
    for step in range(sc.aco.stall_steps + 1):
        dec = agent.decide(Observation(step, x, y, h), rng)
        if agent.phase is Phase.ESCAPE:
            break
        x, y, h = dec.x_m, dec.y_m, dec.heading_deg
    assert agent.phase is Phase.ESCAPE and step == sc.aco.stall_steps - 1
    gx, gy = agent._escape_goal
    assert 20 * 20 <= gx <= 25 * 20 and 180 * 20 <= gy <= 185 * 20
    for step in range(step + 1, step + 160):  # it flies there and, once it is searched, searches again
        x, y, h = dec.x_m, dec.y_m, dec.heading_deg
        dec = agent.decide(Observation(step, x, y, h), rng)
        if agent.phase is Phase.SEARCH:
            break
    ix, iy = agent.grid.cell_of(gx, gy)
    assert agent.phase is Phase.SEARCH and agent.coverage.covered[iy, ix]
    assert math.hypot(x - gx, y - gy) <= sc.uav_model.detect_radius_m + sc.uav_model.step_m


def test_disomp_covers_more_than_random_walk():
    sc = load_scenario("paper")
    cov = {p: np.mean([simulate(sc, p, 400, seed).summary["coverage"] for seed in range(3)]) for p in ("disomp", "random")}
    assert cov["disomp"] > 1.2 * cov["random"]


def test_joining_and_lost_uavs():
    sc = load_scenario("paper-case2")
    sc = dataclasses.replace(sc, event=(Event(step=100, uav=2, kind="lost"),))
    r = simulate(sc, "disomp", 300, 0)
    steps = {}
    for row in r.trajectory:
        steps.setdefault(row.uav, []).append(row.step)
    assert steps[1][0] == 0 and steps[1][-1] == 300
    assert steps[2][-1] == 100  # the position it had reached when it was lost at step 100
    assert steps[3][0] == 172 and steps[3][-1] == 300


def test_a_target_seen_by_several_uavs_is_attacked_by_one():
    sc = load_scenario("paper")
    # both UAVs start 600 m from a slow target that sits between them
    sc = dataclasses.replace(
        sc,
        uav=(UavStart(1, 9000.0, 10500.0, heading_deg=0.0), UavStart(2, 9000.0, 9500.0, heading_deg=0.0)),
        target=(Target(1, 9400.0, 10000.0, 10.0, 90.0),),
        target_model=dataclasses.replace(sc.target_model, speed_mps=0.0),
    )
    attackers = set()
    r = simulate(sc, "disomp", 30, 0)
    for e in r.summary["events"]:
        if e["kind"] == "destroyed":
            attackers.add(e["uav"])
    assert r.summary["targets_destroyed"] == 1
    phases = {u["uav"]: u["phase_steps"].get("attack", 0) for u in r.summary["uavs"]}
    # the claim settles it: one UAV attacks, the other at most for the step before it heard the claim
    assert sorted(phases.values())[0] <= 1 and len(attackers) == 1


def test_lossy_delayed_comm_still_safe_and_deterministic():
    sc = load_scenario("paper-case1")
    sc = dataclasses.replace(sc, comm=dataclasses.replace(sc.comm, loss_prob=0.3, delay_steps=1, range_m=8000.0))
    a = simulate(sc, "disomp", 400, 2).summary
    assert a["comm"]["lost"] > 0 and a["comm"]["out_of_range"] > 0
    assert _strip_timing(a) == _strip_timing(simulate(sc, "disomp", 400, 2).summary)
    assert a["max_turn_deg"] <= 45.0 + 1e-9 and a["min_border_clearance_m"] >= 0


def test_a_target_inside_a_threat_is_waited_for_where_it_comes_out():
    """A target crosses a threat; the UAV that saw it go in keeps its track, waits where the
    track leaves the threat, and destroys it there, without entering the threat."""
    sc = load_scenario("paper")
    sc = dataclasses.replace(
        sc,
        uav=(UavStart(1, 10300.0, 9000.0, heading_deg=90.0),),
        # seen at once, already inside the keep-out (lambda R_T = 1650 m), heading east through the threat at 20 m/s
        target=(Target(1, 10900.0, 9000.0, 30.0, 0.0),),
        threat=(Threat(1, 12500.0, 9000.0, 1500.0),),
    )
    out_step = (12500.0 + 1650.0 - 10900.0) / 20.0  # when it leaves the keep-out: step 162.5
    for planner in ("scan", "disomp+"):
        r = simulate(sc, planner, 300, 0)
        s = r.summary
        assert s["min_threat_clearance_m"] >= 0.0
        (kill,) = [e for e in s["events"] if e["kind"] == "destroyed"]
        x, _ = r.target_destroyed_at[1]
        assert x > 12500.0 + 1500.0  # on the far side: where it came out
        assert out_step - 10 < kill["step"] < out_step + 15, kill


def test_scan_splits_the_area_again_when_a_uav_joins(monkeypatch):
    """In paper-case2 the third UAV joins at step 172: until then UAV 2 sweeps the east half
    of the area (two strips, not three with a gap), then the middle third."""
    from disomp_mav.planners import ScanAgent

    plans = []
    real = ScanAgent._plan

    def spy(self, team, x_m, y_m):
        real(self, team, x_m, y_m)
        if self.id == 2:
            plans.append((team, [x for x, _ in self._waypoints]))

    monkeypatch.setattr(ScanAgent, "_plan", spy)
    simulate(load_scenario("paper-case2"), "scan", 200, 0)
    assert [team for team, _ in plans] == [(1, 2), (1, 2, 3)]
    (_, two), (_, three) = plans
    assert 10000.0 < min(two) and max(two) < 20000.0
    assert 20000.0 / 3 < min(three) and max(three) < 40000.0 / 3


def test_scan_does_not_fly_its_first_lane_twice():
    """Every one of the first 30 steps of paper's lawnmower sweeps new ground."""
    from disomp_mav.grid import CoverageMap
    from disomp_mav.kinematic import grid_of

    sc = load_scenario("paper")
    r = simulate(sc, "scan", 30, 0)
    for uav in (1, 2):
        cov = CoverageMap(grid_of(sc), sc.uav_model.detect_radius_m)
        rows = [row for row in r.trajectory if row.uav == uav]
        cov.mark(rows[0].x_m, rows[0].y_m)
        new = [cov.mark(row.x_m, row.y_m) for row in rows[1:]]
        assert min(new) > 0, f"UAV {uav} flew over its own footprint"


def test_late_reports_are_predicted_by_eq14(monkeypatch):
    """The built-in [comm] delays every report by a step: each UAV predicts its neighbour
    from a report one step old (Eq. 14), and the prediction is nearer to where the
    neighbour really is than the report it came from."""
    from disomp_mav.paper.comm import NeighbourTable

    sc = load_scenario("paper")
    assert sc.comm.delay_steps == 1
    seen = []
    real = NeighbourTable.predicted

    def spy(self, step):
        out = real(self, step)
        seen.extend((step, nb, self._latest[nb.uav]) for nb in out)
        return out

    monkeypatch.setattr(NeighbourTable, "predicted", spy)
    r = simulate(sc, "disomp", 60, 0)
    where = {(row.step, row.uav): (row.x_m, row.y_m) for row in r.trajectory}
    late = [(k, nb, rep) for k, nb, rep in seen if nb.age_steps >= 1]
    assert len(late) >= 100 and all(nb.age_steps == 1 for _, nb, _ in late)
    for k, nb, rep in late:
        tx, ty = where[(k, nb.uav)]
        err_pred = math.hypot(nb.x_m - tx, nb.y_m - ty)
        err_raw = math.hypot(rep.x_m - tx, rep.y_m - ty)
        assert err_pred < err_raw
        # one step flown up to phi_max off the reported heading: a chord of 2 d sin(phi_max / 2)
        assert err_pred <= 2 * sc.uav_model.step_m * math.sin(math.radians(sc.uav_model.max_turn_deg) / 2) + 1e-6
