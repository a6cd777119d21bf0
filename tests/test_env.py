"""The mission environment: a ParallelEnv-like reset/step over the world's truth, the UAVs that
join and are lost, the turn limit the vehicle enforces, strikes, and the kinematic simulator
flying through it."""

import dataclasses
import math

import numpy as np
import pytest

from disomp_mav.kinematic import simulate
from disomp_mav.planners import Decision, make_agent
from disomp_mav.planners.phases import Phase
from disomp_mav.scenario import Event, load_scenario
from disomp_mav.world.env import MissionEnv, initial_headings


def _straight(obs) -> dict:
    return {uid: Decision(o.heading_deg, 0.0, 0.0, Phase.SEARCH, None) for uid, o in obs.items()}


def test_the_agents_are_those_flying_with_joins_and_losses_at_their_steps():
    sc = dataclasses.replace(load_scenario("paper-case2"), event=(Event(step=100, uav=2, kind="lost"),))
    env = MissionEnv(sc, 200)
    assert env.possible_agents == [1, 2, 3]
    obs = env.reset(seed=0)
    assert env.agents == [1, 2] == sorted(obs) and env.joined == [1, 2]
    seen = {}
    for k in range(200):
        obs, rewards, term, trunc, infos = env.step(_straight(obs))
        seen[k + 1] = (list(env.agents) if k + 1 < 200 else None, {u for u, t in term.items() if t}, env.joined)
        assert set(infos) == set(rewards) == set(trunc)
    assert seen[100] == ([1], {2}, []) and seen[99][0] == [1, 2]
    assert seen[172] == ([1, 3], set(), [3])
    assert all(trunc.values()) and obs == {}
    assert env.spans() == {1: (0, 200), 2: (0, 100), 3: (172, 200)}


def test_the_vehicle_turns_at_most_phi_max_whatever_is_asked():
    sc = load_scenario("paper")
    env = MissionEnv(sc, 3)
    obs = env.reset(seed=1)
    h0 = {u: o.heading_deg for u, o in obs.items()}
    asked = {uid: Decision(o.heading_deg + 120.0, 0.0, 0.0, Phase.SEARCH, None) for uid, o in obs.items()}
    obs, _, _, _, infos = env.step(asked)
    phi = sc.uav_model.max_turn_deg
    for uid, p in infos.items():
        turned = (p["heading_deg"] - h0[uid] + 180.0) % 360.0 - 180.0
        assert turned == pytest.approx(phi)
        assert obs[uid].x_m == pytest.approx(env.rows[0 if uid == 1 else 1].x_m + sc.uav_model.step_m * math.cos(math.radians(p["heading_deg"])))
    assert env.turns_clamped == 2
    with pytest.raises(ValueError, match="no decision for UAV 2"):
        env.step({1: asked[1]})


def test_a_strike_within_ra_destroys_the_target_and_rewards_its_value():
    sc = load_scenario("paper")
    env = MissionEnv(sc, 5)
    obs = env.reset(seed=0)
    t = env.targets
    i = 0
    tid = t.ids[i]
    # UAV 1 put where its next step ends on the target's next position
    nx, ny = t.x[i] + t.speed[i] * sc.uav_model.step_s * math.cos(t.heading[i]), t.y[i] + t.speed[i] * sc.uav_model.step_s * math.sin(t.heading[i])
    v = env._flying[1]
    v.x, v.y, v.heading = nx - sc.uav_model.step_m, ny, 0.0
    decisions = {uid: Decision(0.0 if uid == 1 else o.heading_deg, 0.0, 0.0, Phase.ATTACK, tid if uid == 1 else None)
                 for uid, o in obs.items()}
    obs, rewards, _, _, _ = env.step(decisions)
    assert rewards == {1: float(t.value[i]), 2: 0.0}
    assert env.events[-1] == {"step": 1, "t_s": sc.uav_model.step_s, "uav": 1, "target": tid, "kind": "destroyed"}
    assert obs[1].destroyed == (tid,) and obs[2].destroyed == ()


def test_the_simulator_is_the_env_flown_by_the_agents_in_their_slots():
    """Without communication the simulator's run is the env stepped by each agent's decision
    on its own observation: the same trajectory and events."""
    sc = load_scenario("paper")
    sc = dataclasses.replace(sc, comm=dataclasses.replace(sc.comm, range_m=1.0))   # nobody hears anybody
    r = simulate(sc, "disomp+", 80, 4)
    env = MissionEnv(sc, 80)
    obs = env.reset(seed=4)
    agents = {u: (make_agent("disomp+", u, sc, env.grid), np.random.default_rng([4, 7919, u])) for u in env.agents}
    for _ in range(80):
        obs, *_ = env.step({u: agents[u][0].decide(o, agents[u][1]) for u, o in obs.items()})
    assert env.rows == r.trajectory and env.events == r.summary["events"]
    assert initial_headings(sc, 4) == {row.uav: row.heading_deg for row in r.trajectory if row.step == 0}
