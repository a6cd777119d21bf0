"""``disomp fly``: the agents and the world against autopilots that are already flying.

One process: the router core (with the scenario's link model between UAVs), the world and
one planner agent per UAV as cores in memory, and each autopilot on a link of its own
(UDP, TCP, serial: ours, ArduPilot or PX4 SITL, or a real aircraft through a radio), paced
to the wall clock times ``speedup`` (ArduPilot SITL's ``--speedup``). The agents sense from
the autopilots' telemetry, take GUIDED only once their aircraft is armed and flying, and
never arm or take off an aircraft themselves. The summary is computed from the telemetry,
as for a SITL run.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from disomp_mav.mavlink.clock import Pacer
from disomp_mav.mavlink.links import open_link
from disomp_mav.scenario import ScenarioError

from .sitl import MissionHub, SitlPlan, SitlResult, build_result, comm_stats, make_agent_link, prediction_errors

__all__ = ["run_fly"]


def run_fly(plan: SitlPlan, connects: dict[int, str], out_dir: str | Path | None = None, speedup: float = 1.0,
            gcs: str | None = None, log=None, tick_s: float = 0.01, agent_options: dict | None = None) -> SitlResult:
    """Fly ``plan`` with the UAVs in ``connects`` (sysid -> address) until its last step."""
    import dataclasses

    missing = sorted(set(connects) - {u.uav for u in plan.uavs})
    if missing:
        raise ScenarioError(f"--connect: scenario {plan.scenario.name} has no UAV {missing[0]}")
    say = log or (lambda *_: None)
    wall0 = time.perf_counter()
    pacer = Pacer(speedup, name="fly")
    mh = MissionHub(plan, out_dir)
    hub, recorder = mh.hub, mh.recorder
    agents = {}
    try:
        for i, url in sorted(connects.items()):
            link = open_link(url)
            hub.add_link(f"vehicle{i}", link, "onboard", i, tlog=mh.tlog(f"vehicle{i}"))
        if gcs:
            hub.add_link("gcs", open_link(gcs), "ground", tlog=mh.tlog("gcs"))
        for u in plan.uavs:
            if u.uav not in connects:
                say(f"fly: UAV {u.uav} of the scenario has no --connect: not flown")
        pending = sorted((plan.life(i).start_t_s, i) for i in connects)
        running = {}
        shown = {}
        end_t = plan.end_t_s
        while True:
            now = pacer.now()
            while pending and pending[0][0] <= now:
                _, i = pending.pop(0)
                a = agents[i] = running[i] = make_agent_link(plan, i, timer=time.perf_counter)
                if agent_options:
                    a.cfg = dataclasses.replace(a.cfg, **agent_options)
                    a.guided_mode = a.cfg.guided
                mh.add_planner(i, a)
            for i, a in list(running.items()):
                stop = plan.life(i).agent_stop_t_s
                if stop is not None and now >= stop:
                    hub.remove_core(a)
                    del running[i]
                    say(f"t {now:8.1f} s  UAV {i}: lost at step {plan.life(i).last_step}: its planner stops")
            hub.step(now)
            for i, a in agents.items():
                for t, text in a.log[shown.get(i, 0):]:
                    say(f"t {t:8.1f} s  {text}")
                shown[i] = len(a.log)
            if now >= end_t + 2.0 and all(a.done for a in running.values()):
                break
            time.sleep(tick_s)
    finally:
        hub.router.flush_tlogs(math.inf)
        comm = comm_stats(hub.router)
        hub.close()
    decisions = [{"uav": i, **d} for i, a in sorted(agents.items()) for d in a.decisions]
    notes = sorted(n for a in agents.values() for n in a.log)
    prediction_errors(decisions, recorder.rows(plan.clock, plan.spans()))
    run = build_result(plan, recorder, decisions, comm, time.perf_counter() - wall0, extra={"mode": "fly", "speedup": speedup})
    return SitlResult(run, plan, recorder, decisions, notes, agents=agents)
