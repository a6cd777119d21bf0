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
from disomp_mav.mavlink.core import Outgoing
from disomp_mav.mavlink.framing import Framer, pack
from disomp_mav.mavlink.ids import AUTOPILOT_COMPID, MONITOR_SYSID
from disomp_mav.mavlink.links import open_link
from disomp_mav.scenario import ScenarioError

from .sitl import (MissionHub, SitlPlan, SitlResult, build_result, comm_stats, cut_interrupted, make_agent_link,
                   prediction_errors)

__all__ = ["run_fly", "VehicleCheck", "SILENT_FIRST_S", "SILENT_WALL_S"]

SILENT_FIRST_S = 1.0   # wall seconds before an autopilot not yet heard is said to be waited for
SILENT_WALL_S = 5.0    # and then again each; for one heard before, the silence that is said
ROLL_PARAM = "ROLL_LIMIT_DEG"
PX4_ROLL_PARAM = "FW_R_LIM"       # PX4's roll limit; its range is 35..65 deg
# the path follower's period, which sets how sharply it turns onto a new line: ArduPlane's L1
# controller, PX4's NPFG
PERIOD_PARAM, PX4_PERIOD_PARAM = "NAVL1_PERIOD", "NPFG_PERIOD"
PARAM_TRIES = 5                   # asks (a second apart) before a parameter is taken as absent
_PX4 = 12                         # MAV_AUTOPILOT_PX4


class VehicleCheck:
    """A ground core of ``disomp fly`` (sysid ``MONITOR_SYSID``): which autopilots heartbeat,
    and each one's roll limit (ArduPilot's ``ROLL_LIMIT_DEG``, PX4's ``FW_R_LIM``, by the
    autopilot its HEARTBEAT names) and its path follower's period (``NAVL1_PERIOD``,
    ``NPFG_PERIOD``), asked with PARAM_REQUEST_READ once it is heard (again each second, at most
    ``PARAM_TRIES`` times; one not answered is None). :attr:`warnings` gets one line for a
    vehicle allowed to bank more than ``roll_limit_deg``, the bank the scenario's turn limit
    needs; :attr:`said` one line per vehicle with what was read."""

    def __init__(self, uavs, roll_limit_deg: float, airspeed_mps: float):
        from disomp_mav import dialect

        self.D = dialect.load()
        self.mav = self.D.MAVLink(None, srcSystem=MONITOR_SYSID, srcComponent=191)
        self._rx = self.D.MAVLink(None)
        self._framer = Framer()
        self.uavs = set(uavs)
        self.roll_limit_deg = roll_limit_deg
        self.airspeed_mps = airspeed_mps
        self.heard_s: dict[int, float] = {}           # sysid -> when its last HEARTBEAT came (driver's clock)
        self.params: dict[int, dict[str, float | None]] = {}  # sysid -> parameter -> value (None: not answered)
        self.autopilots: dict[int, int] = {}          # sysid -> MAV_AUTOPILOT of its HEARTBEAT
        self.warnings: list[str] = []
        self.said: list[str] = []
        self._asked: dict[tuple[int, str], tuple[float, int]] = {}   # (sysid, name) -> (when, how many times)

    @property
    def roll_limits(self) -> dict[int, float]:
        """sysid -> its roll limit, for those that gave it."""
        return {i: v[self.roll_param(i)] for i, v in self.params.items() if v.get(self.roll_param(i)) is not None}

    def wanted(self, sysid: int) -> tuple[str, str]:
        """The parameters read from ``sysid``: its roll limit, its path follower's period."""
        return (PX4_ROLL_PARAM, PX4_PERIOD_PARAM) if self.autopilots.get(sysid) == _PX4 else (ROLL_PARAM, PERIOD_PARAM)

    def roll_param(self, sysid: int) -> str:
        return self.wanted(sysid)[0]

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        for fr in self._framer.feed(data, datagram=datagram):
            if fr.sysid not in self.uavs or fr.compid != AUTOPILOT_COMPID:
                continue
            if fr.msgid == 0:
                self.heard_s[fr.sysid] = now_s
                if len(fr.payload) >= 6:
                    self.autopilots[fr.sysid] = fr.payload[5]
            elif fr.msgid == 22:  # PARAM_VALUE
                try:
                    msg = self._rx.decode(bytearray(fr.raw))
                except self.D.MAVError:
                    continue
                name = msg.param_id.rstrip("\0") if isinstance(msg.param_id, str) else ""
                got = self.params.setdefault(fr.sysid, {})
                if name in self.wanted(fr.sysid) and name not in got and math.isfinite(msg.param_value):
                    got[name] = float(msg.param_value)
                    self._settled(fr.sysid)

    def _settled(self, sysid: int) -> None:
        """Once every wanted parameter of ``sysid`` is in (or given up), what they mean, said."""
        got = self.params.get(sysid, {})
        roll_name, period_name = self.wanted(sysid)
        if any(n not in got for n in (roll_name, period_name)):
            return
        roll, period = got[roll_name], got[period_name]
        self.said.append(f"UAV {sysid}: {roll_name} " + ("not answered" if roll is None else f"{roll:g} deg") +
                         f", {period_name} " + ("not answered" if period is None else f"{period:g} s"))
        if roll is None or roll <= self.roll_limit_deg + 0.05:
            return
        said = (f"UAV {sysid}: {roll_name} is {roll:g}: it lets the aircraft bank more than the "
                f"{self.roll_limit_deg:.1f} deg that the scenario's turn limit allows at {self.airspeed_mps:g} m/s")
        if roll_name == PX4_ROLL_PARAM:  # PX4 takes no roll limit under 35 deg
            said += ("; PX4 takes no FW_R_LIM under 35, so the turn per step holds only as it follows the planner's "
                     "steps (the run's max_turn_deg, from its telemetry, says whether it did)")
        else:
            said += f" (set {roll_name} {self.roll_limit_deg:.1f})"
        self.warnings.append(said)

    def poll(self, now_s: float) -> list[Outgoing]:
        out = []
        for sysid in sorted(self.heard_s):
            got = self.params.setdefault(sysid, {})
            for name in self.wanted(sysid):
                if name in got:
                    continue
                when, tries = self._asked.get((sysid, name), (-math.inf, 0))
                if now_s < when + 1.0:
                    continue
                if tries >= PARAM_TRIES:
                    got[name] = None
                    self._settled(sysid)
                    continue
                self._asked[(sysid, name)] = (now_s, tries + 1)
                msg = self.mav.param_request_read_encode(sysid, AUTOPILOT_COMPID, name.encode(), -1)
                out.append(Outgoing("mavlink", pack(msg, self.mav)))
        return out


END_WAIT_S = 10.0   # mission seconds past the end to wait, at most, for a vehicle's telemetry to reach it


def _telemetry_to(recorder, running, end_t: float) -> bool:
    """Whether every running UAV's telemetry, on its own clock, has reached ``end_t``: an
    autopilot that keeps less than the speed-up asked for is behind the mission's clock, and
    its pose at the last step's end comes later."""
    return all(i in recorder.uavs and recorder.uavs[i].t_s and recorder.uavs[i].t_s[-1] >= end_t for i in running)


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
    mh = MissionHub(plan, out_dir, vehicle_clock=True)
    hub, recorder = mh.hub, mh.recorder
    agents = {}
    check = VehicleCheck(connects, plan.roll_limit_deg, plan.airspeed_mps)
    links = {}
    said = told = 0
    try:
        for i, url in sorted(connects.items()):
            link = links[i] = open_link(url)
            hub.add_link(f"vehicle{i}", link, "onboard", i, tlog=mh.tlog(f"vehicle{i}"))
        hub.add_core("check", check, "ground")
        silent = _SilenceWatch(connects, time.monotonic())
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
            for text in check.said[told:]:
                say(f"fly: {text}")
            told = len(check.said)
            for text in check.warnings[said:]:
                say(f"fly: warning: {text}")
            said = len(check.warnings)
            for i, t_hb in check.heard_s.items():
                if silent.seen.get(i) != t_hb:
                    silent.seen[i] = t_hb
                    silent.heard(i, time.monotonic())
            for text in silent.due(time.monotonic(), links):
                say(f"fly: {text}")
            for i, a in agents.items():
                for t, text in a.log[shown.get(i, 0):]:
                    say(f"t {t:8.1f} s  {text}")
                shown[i] = len(a.log)
            if now >= end_t + 2.0 and all(a.done for a in running.values()) and (
                    now >= end_t + END_WAIT_S or _telemetry_to(recorder, running, end_t)):
                break
            time.sleep(tick_s)
    except KeyboardInterrupt:
        stopped_t = pacer.now()
    else:
        stopped_t = None
    finally:
        hub.router.flush_tlogs(math.inf)
        comm = comm_stats(hub.router)
        hub.close()
    decisions = [{"uav": i, **d} for i, a in sorted(agents.items()) for d in a.decisions]
    notes = sorted(n for a in agents.values() for n in a.log)
    extra = {"mode": "fly", "speedup": speedup}
    plan, decisions, stop = cut_interrupted(plan, decisions, stopped_t, extra)
    prediction_errors(decisions, recorder.rows(plan.clock, plan.spans()))
    extra.update({
             "roll_limit_deg": {str(i): (None if check.roll_limits.get(i) is None else round(check.roll_limits[i], 3))
                                for i in sorted(connects)},
             "roll_limit_param": {str(i): check.roll_param(i) for i in sorted(connects)},
             "guidance_period_s": {str(i): check.params.get(i, {}).get(check.wanted(i)[1]) for i in sorted(connects)},
             "guidance_period_param": {str(i): check.wanted(i)[1] for i in sorted(connects)}})
    run = build_result(plan, recorder, decisions, comm, time.perf_counter() - wall0, extra=extra)
    return SitlResult(run, plan, recorder, decisions, notes, agents=agents, warnings=list(check.warnings),
                      interrupted=stop)


class _SilenceWatch:
    """Says which autopilot it is waiting for: one never heard after ``SILENT_FIRST_S`` wall
    seconds and then every ``SILENT_WALL_S``; one heard before once it has been silent for
    ``SILENT_WALL_S`` and then as often; each time with its link's last error."""

    def __init__(self, connects: dict[int, str], t0: float):
        self.connects = connects
        self.last = {i: t0 for i in connects}
        self.ever: set[int] = set()
        self.seen: dict[int, float] = {}   # sysid -> the heartbeat time last taken
        self.next_say = {i: t0 + SILENT_FIRST_S for i in connects}

    def heard(self, sysid: int, t: float) -> None:
        self.last[sysid] = t
        self.ever.add(sysid)
        self.next_say[sysid] = t + SILENT_WALL_S

    def due(self, t: float, links: dict) -> list[str]:
        out = []
        for i, url in sorted(self.connects.items()):
            if t < self.next_say[i]:
                continue
            self.next_say[i] = t + SILENT_WALL_S
            quiet = t - self.last[i]
            err = getattr(links.get(i), "last_error", None)
            why = f" ({err})" if err else ""
            if i not in self.ever:
                out.append(f"UAV {i}: waiting for a heartbeat on {url}{why}, {quiet:.0f} s")
            else:
                out.append(f"UAV {i}: no heartbeat on {url} for {quiet:.0f} s{why}")
        return out
