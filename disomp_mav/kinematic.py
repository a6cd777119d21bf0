"""The fast kinematic mission simulator.

The mission environment (:class:`disomp_mav.world.env.MissionEnv`: the world's truth, the
UAVs' poses, the turn limit, strikes), the communication channel and the decision slots.
One step: deliver the messages due, let every flying UAV's agent decide from its own
observation and what it heard, in its decision slot (id order), step the environment with
the decisions, and send each UAV's messages through the channel. Ground truth is
:mod:`disomp_mav.world.truth` and the summary :func:`disomp_mav.world.metrics.summarize`, the
same ones the SITL runs use. Deterministic for a seed: every random draw comes from
generators derived from it.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .paper.comm import CommChannel, StateReport, StepIntent
from .planners import Decision, make_agent
from .scenario import Scenario
from .world.env import MissionEnv, grid_of, initial_headings
from .world.metrics import StepRow, summarize

__all__ = ["RunResult", "simulate", "grid_of", "initial_headings"]


@dataclass
class RunResult:
    """Everything a run produced: the summary and the data behind the plot."""

    scenario: Scenario
    summary: dict
    trajectory: list[StepRow]
    target_start: dict[int, tuple[float, float]]
    target_end: dict[int, tuple[float, float]]
    target_destroyed_at: dict[int, tuple[float, float]] = field(default_factory=dict)
    target_paths: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    tracks: dict | None = None  # uav -> metrics.Track of the flown path, when denser than the steps (SITL)
    step_s: float | None = None  # a step in simulated seconds (None: the scenario's, as the kinematic run flies it)


def _comm_delay_steps(sc: Scenario) -> int:
    """Whole steps a message waits: ``delay_steps`` plus the steps ``latency_s`` spans."""
    return sc.comm.delay_steps + int(math.floor(sc.comm.latency_s / sc.uav_model.step_s + 1e-9))


def simulate(
    scenario: Scenario,
    planner: str = "disomp",
    steps: int | None = None,
    seed: int = 0,
    progress: bool = False,
) -> RunResult:
    """Run one mission and return its summary and trajectory."""
    wall0 = time.perf_counter()
    sc = scenario
    env = MissionEnv(sc, steps)
    steps = env.steps
    m = sc.uav_model
    obs = env.reset(seed)
    channel = CommChannel(sc.comm, env.comm_rng, delay_steps=_comm_delay_steps(sc))
    agents: dict[int, tuple[object, np.random.Generator]] = {}
    decision_ms: list[float] = []

    bar = None
    if progress:
        from .progress import Progress

        bar = Progress(steps, f"{sc.name}/{planner}", step_s=m.step_s)

    for k in range(steps):
        for uid in env.joined:
            agents[uid] = (make_agent(planner, uid, sc, env.grid), np.random.default_rng([seed, 7919, uid]))
        inbox = channel.deliver(k)
        now = env.poses()
        decisions: dict[int, Decision] = {}
        # Decision slots in id order: each UAV's committed next step goes out at once and
        # reaches the UAVs whose slot is later in this step, if the link has no delay.
        for uid in env.agents:
            for rcv, msgs in channel.deliver(k).items():
                inbox.setdefault(rcv, []).extend(msgs)
            agent, rng = agents[uid]
            o = dataclasses.replace(obs[uid], messages=tuple(inbox.get(uid, ())))
            t0 = time.perf_counter()
            decisions[uid] = dec = agent.decide(o, rng)
            decision_ms.append((time.perf_counter() - t0) * 1000.0)
            intent = [StepIntent(uid, k, dec.x_m, dec.y_m, dec.heading_deg)]
            channel.send(k, uid, intent, {j: p for j, p in now.items() if j >= uid}, same_step=True)
            # UAVs that have decided hear it at their next decision (a step late, or later)
            earlier = {j: p for j, p in now.items() if j <= uid}
            if len(earlier) > 1:
                channel.send(k, uid, intent, earlier, same_step=channel.delay_steps > 0)

        obs, _, _, _, flown = env.step(decisions)
        positions = {uid: (p["x_m"], p["y_m"]) for uid, p in flown.items()}
        report = (k + 1) % sc.comm.interval_steps == 0
        for uid, p in flown.items():
            msgs = list(decisions[uid].messages)
            if report:
                msgs.append(StateReport(uid, k + 1, p["x_m"], p["y_m"], p["heading_deg"]))
            channel.send(k, uid, msgs, positions)
        if bar is not None:
            bar.update_to(k + 1)
    if bar is not None:
        bar.close()

    summary = summarize(
        sc, planner=planner, seed=seed, steps=steps, rows=env.rows, tracks=env.tracks(), events=env.events,
        decision_ms=decision_ms, phase_steps=env.phase_steps(),
        comm={"sent": channel.sent, "delivered": channel.delivered, "lost": channel.lost, "out_of_range": channel.out_of_range},
        sim_time_s=steps * m.step_s, wall_s=time.perf_counter() - wall0,
        extra={"turns_clamped": env.turns_clamped, "kind": "kinematic"},
    )
    return RunResult(sc, summary, env.rows, env.target_start, env.target_end(), env.destroyed_at, env.target_paths)
