"""SITL: the scenario flown by planner agents over MAVLink on JSBSim vehicles.

:func:`plan_sitl` works out everything both modes share (DESIGN.md section 1, the physical
mapping of :mod:`disomp_mav.physical`):

- the airframe's cruise airspeed V sets the step: ``step_s = d / V``; targets still move one
  cell per step; the vehicles' ROLL_LIMIT_DEG is ``disomp_mav.turn.bank_limit_for_turn(d, phi_max, V)``, and
  the planner plans with the turn per step that bank flies and ``TRACK_MARGIN_M`` of room for
  the aircraft's tracking error; the vehicles' NAVL1_PERIOD makes their L1 distance
  ``L1_STEP_RATIO`` of a step;
- the mission clock: the vehicles air-start at mission time 0, each planner takes control
  and decides step 0 half a step before it starts (at ``SETUP_S``), so step 0 starts at
  ``SETUP_S + lead``;
- each UAV's life: its vehicle and planner start ``SETUP_S + lead`` before its join step (a
  little behind its start point, so that it is there when the step starts) and stop when it
  is lost (the planner before deciding that step, the vehicle at its start).

:func:`run_lockstep` then runs the router core, the link model, the world, the vehicles and
the agents in one process on one virtual clock, linked in memory through the router core
(:class:`MissionHub`, which ``disomp fly`` shares): every flight-model tick (100 Hz) it steps
every vehicle, and every control step of theirs (50 Hz, ArduPlane's main loop, where it
services its MAVLink too) it first delivers what the router let through, then polls every core
and hands their frames to the router. Deterministic for a seed. With ``autopilot="arduplane"`` each vehicle is the
real ArduPlane SITL firmware flying our airframe (:mod:`sim_bridge.firmware`), booted a
pre-roll before its UAV starts, its physics frames exchanged on the same ticks for every
firmware (also deterministic for a seed: measured). The realtime mode (:mod:`sim_bridge.realtime`) runs
the same pieces as processes on UDP. Either way the summary comes from the telemetry the
router saw (:func:`build_result`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from disomp_mav.planners import make_agent
from disomp_mav.agent_link import AgentConfig, AgentLink
from disomp_mav.geodesy import LocalFrame
from disomp_mav.kinematic import RunResult
from disomp_mav.mavlink.ids import VIRTUAL_EPOCH_US
from disomp_mav.mavlink.tlog import TlogWriter
from disomp_mav.physical import MissionClock, flown_at, turn_per_step_deg
from disomp_mav.scenario import Scenario, ScenarioError
from disomp_mav.turn import bank_limit_for_turn
from disomp_mav.world.env import MissionEnv, grid_of, initial_headings
from disomp_mav.world.metrics import coverage_of, summarize
from disomp_mav.world.telemetry import TelemetryRecorder
from disomp_mav.world.truth import TargetTruth
from vehicles.autopilot import CONTROL_HZ
from vehicles.fdm import AIRFRAMES
from vehicles.json_physics import PhysicsError
from vehicles.mavlink_face import VehicleMavlink
from vehicles.vehicle import Vehicle

from .arduplane import ArduPlaneError
from .firmware import FirmwareConfig, FirmwareLost, FirmwareUav
from .linkmodel import LinkModel, LinkSettings
from .hub import Hub, VehicleCore
from .router import SEND_ONLY, OutFilter, Router
from .world import WORLD_LINK, World, camera_link

__all__ = ["SitlPlan", "UavLife", "plan_sitl", "run_lockstep", "SitlResult", "SETUP_S", "link_settings", "sitl_summary",
           "AUTOPILOTS"]

SETUP_S = 3.0           # from a vehicle's air start to its planner's first decision
TRACK_MARGIN_M = 100.0  # room the planner leaves for the aircraft's tracking error (measured: up to ~50 m)
L1_STEP_RATIO = 0.6     # the vehicles' L1 distance as a share of a step (sets their NAVL1_PERIOD)
TICK_S = 0.01          # the flight model's step (100 Hz)
VEHICLE_LOOP_TICKS = round(1.0 / (CONTROL_HZ * TICK_S))  # ticks per control step of our vehicles (50 Hz)

# What each kind of link takes from the router (mavlink-router's AllowMsgIdOut): a planner
# reads heartbeats, SYSTEM_TIME, positions, acknowledgements and the dialect; the world,
# positions and claims; a vehicle, what is addressed to it; a camera link sends only.
PLANNER_IN = OutFilter(frozenset({0, 2, 33, 47, 77, 53100, 53101, 53102, 53103}))
WORLD_IN = OutFilter(frozenset({33, 53101}))
VEHICLE_IN = OutFilter(addressed_only=True)
# a firmware logs what it receives: the world's step marks and words go in its DataFlash log too
FIRMWARE_IN = OutFilter(addressed_only=True, also=frozenset({251, 253}))  # NAMED_VALUE_FLOAT, STATUSTEXT
AUTOPILOTS = ("ours", "arduplane")
BACKOFF = True         # start each vehicle behind its start point, so it is there at its first step


@dataclass(frozen=True)
class UavLife:
    """When one UAV's vehicle and planner run, in mission seconds, and where it starts."""

    uav: int
    first_step: int
    last_step: int                # the step at whose start it is last seen (lost, or the end)
    start_t_s: float              # vehicle and planner start
    agent_stop_t_s: float | None  # planner stops (lost): before deciding last_step
    vehicle_stop_t_s: float | None
    lat_deg: float
    lon_deg: float
    heading_deg: float            # compass, as the vehicle takes it
    slot: int


@dataclass(frozen=True)
class SitlPlan:
    scenario: Scenario            # as given
    flown: Scenario               # as flown at the airframe's cruise airspeed
    planner: str
    steps: int
    seed: int
    airframe: str
    airspeed_mps: float
    roll_limit_deg: float
    clock: MissionClock
    lead_steps: float
    slot_s: float
    uavs: tuple[UavLife, ...]
    vehicle_params: dict = field(default_factory=dict)  # more ArduPlane parameters for every vehicle
    autopilot: str = "ours"       # who flies the JSBSim airframes: our autopilot, or "arduplane" (the firmware)

    @property
    def end_t_s(self) -> float:
        return self.clock.time_of(self.steps)

    def life(self, uav: int) -> UavLife:
        return next(u for u in self.uavs if u.uav == uav)

    def spans(self) -> dict[int, tuple[int, int]]:
        return {u.uav: (u.first_step, u.last_step) for u in self.uavs}

    def cut(self, steps: int) -> "SitlPlan":
        """The plan of its first ``steps`` steps: what an interrupted run flew."""
        return replace(self, steps=steps, uavs=tuple(replace(u, last_step=min(u.last_step, steps)) for u in self.uavs))

    def agent_config(self, uav: int) -> AgentConfig:
        return AgentConfig(lead_steps=self.lead_steps, slot_s=self.slot_s, slot=self.life(uav).slot,
                           airspeed_mps=self.airspeed_mps, at_end="loiter")

    def describe(self) -> dict:
        m = self.flown.uav_model
        return {"autopilot": self.autopilot, "airframe": self.airframe, "airspeed_mps": self.airspeed_mps, "step_s": round(self.clock.step_s, 6),
                "step_m": m.step_m, "scenario_max_turn_deg": self.scenario.uav_model.max_turn_deg,
                "planner_max_turn_deg": round(m.max_turn_deg, 3), "roll_limit_deg": round(self.roll_limit_deg, 3),
                "vehicle_params": dict(self.vehicle_params), "track_margin_m": m.track_margin_m,
                "target_speed_mps": round(self.flown.target_model.speed_mps, 6), "t0_s": self.clock.t0_s,
                "lead_steps": self.lead_steps, "slot_s": self.slot_s}


def plan_sitl(scenario: Scenario, *, planner: str = "disomp", steps: int | None = None, seed: int = 0,
              airframe: str = "disomp_uav", airspeed_mps: float | None = None, lead_steps: float = 0.5,
              turn_fraction: float = 1.0, track_margin_m: float = TRACK_MARGIN_M,
              vehicle_params: dict | None = None, autopilot: str = "ours") -> SitlPlan:
    """Everything a SITL run of ``scenario`` needs to know before it starts; ``airspeed_mps``
    (default: the airframe's cruise airspeed) is what the aircraft fly at; ``autopilot``
    is who flies them, ``"ours"`` or ``"arduplane"`` (the real firmware, on our airframe)."""
    if autopilot not in AUTOPILOTS:
        raise ScenarioError(f"--autopilot: {autopilot!r} is not one of {', '.join(AUTOPILOTS)}")
    if airframe not in AIRFRAMES:
        raise ScenarioError(f"--airframe: unknown airframe {airframe!r} (known: {', '.join(AIRFRAMES)})")
    steps = scenario.steps if steps is None else steps
    af = AIRFRAMES[airframe]
    v = af.cruise_airspeed_mps if airspeed_mps is None else airspeed_mps
    if not (math.isfinite(v) and v > 0):
        raise ScenarioError(f"--airspeed-mps: must be a positive number, got {v}")
    m0 = scenario.uav_model
    roll = bank_limit_for_turn(m0.step_m, m0.max_turn_deg, v)
    # The vehicle banks at most ``roll``, a little less than phi_max needs (the closed loop's
    # margin), so the planner plans with the turn the aircraft can really fly.
    flown = flown_at(scenario, v, turn_fraction * turn_per_step_deg(m0.step_m, v, roll), track_margin_m)
    # ArduPilot's L1 distance is damping * period * V / pi; a step-sized one keeps the
    # aircraft on each step's line without cutting it short (NAVL1_DAMPING 0.75).
    l1_period = round(min(60.0, max(1.0, math.pi * L1_STEP_RATIO * m0.step_m / (0.75 * v))), 1)
    vehicle_params = {"NAVL1_PERIOD": l1_period, **(vehicle_params or {})}
    m = flown.uav_model
    step_s = m.step_s
    lead_s = lead_steps * step_s
    clock = MissionClock(step_s, t0_s=SETUP_S + lead_s)
    n = len(scenario.uav)
    slot_s = min(0.25, 0.4 * lead_s / max(n, 1))
    frame = LocalFrame(scenario.area.origin_lat_deg, scenario.area.origin_lon_deg)
    env = MissionEnv(scenario, steps)   # the mission's start headings and its UAVs' spans, as the simulator flies them
    heads = initial_headings(scenario, seed)
    ids = env.possible_agents
    lives = []
    spans = env.spans()
    for u in scenario.uav:
        if u.id not in spans:
            continue
        lost = scenario.lost_step(u.id)
        last = spans[u.id][1]
        start_t = clock.time_of(u.join_step) - clock.t0_s  # SETUP_S + lead before its first step
        h = math.radians(heads[u.id])
        back = v * clock.t0_s if BACKOFF else 0.0
        x, y = u.x_m - back * math.cos(h), u.y_m - back * math.sin(h)
        if not (0.0 <= x <= scenario.area.width_m and 0.0 <= y <= scenario.area.height_m):
            x, y = u.x_m, u.y_m  # no room behind it: start on the point
        lat, lon = frame.to_global(x, y)
        lost_here = lost is not None and lost <= steps
        lives.append(UavLife(
            u.id, u.join_step, last, start_t,
            clock.time_of(lost) - lead_s if lost_here else None,
            clock.time_of(lost) if lost_here else None,
            lat, lon, (90.0 - heads[u.id]) % 360.0, ids.index(u.id)))
    return SitlPlan(scenario, flown, planner, steps, seed, airframe, v, roll, clock, lead_steps, slot_s, tuple(lives),
                    dict(vehicle_params or {}), autopilot)


def link_settings(sc: Scenario, step_s: float) -> LinkSettings:
    """The link model between two UAVs, from the scenario's [comm]."""
    c = sc.comm
    return LinkSettings(range_m=c.range_m, loss_prob=c.loss_prob, latency_s=c.delay_steps * step_s + c.latency_s,
                        jitter_s=c.jitter_s)


# ---------------------------------------------------------------------------- results


@dataclass
class SitlResult:
    run: RunResult
    plan: SitlPlan
    recorder: TelemetryRecorder
    decisions: list[dict]
    notes: list[tuple[float, str]]
    truth_max_bank_deg: dict[int, float] = field(default_factory=dict)
    agents: dict[int, AgentLink] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)  # the router's, e.g. a tlog that could not be written
    interrupted: dict | None = None   # Ctrl-C or SIGTERM: {"steps_done", "steps"}; the record is of the steps done


def target_history(plan: SitlPlan, destroyed: dict[int, int]):
    """The targets' start, end and per-step path, replayed from the truth for the run's seed,
    each stopping at the step it was destroyed (``destroyed``: target -> step)."""
    sc = plan.flown
    truth = TargetTruth(sc, np.random.default_rng(np.random.SeedSequence(plan.seed).spawn(1)[0]))
    start = {tid: (float(truth.x[i]), float(truth.y[i])) for i, tid in enumerate(truth.ids)}
    paths = {tid: [start[tid]] for tid in truth.ids}
    at = {}
    for k in range(1, plan.steps + 1):
        truth.move()
        for i, tid in enumerate(truth.ids):
            if not truth.alive[i]:
                continue
            paths[tid].append((float(truth.x[i]), float(truth.y[i])))
            if destroyed.get(tid) == k:
                truth.alive[i] = False
                at[tid] = (float(truth.x[i]), float(truth.y[i]))
    end = {tid: (float(truth.x[i]), float(truth.y[i])) for i, tid in enumerate(truth.ids)}
    return start, end, paths, at


def build_result(plan: SitlPlan, recorder: TelemetryRecorder, decisions: list[dict], comm: dict, wall_s: float,
                 extra: dict | None = None) -> RunResult:
    """summary.json and the trajectory from the telemetry, the same way for both modes."""
    clock = plan.clock
    spans = plan.spans()
    rows = recorder.rows(clock, spans)
    tracks = recorder.tracks(clock, spans)
    events = recorder.events(clock)
    phase_steps: dict[int, dict[str, int]] = {}
    for d in decisions:
        ps = phase_steps.setdefault(d["uav"], {})
        ps[d["phase"]] = ps.get(d["phase"], 0) + 1
    dec_ms = [d["decision_ms"] for d in decisions if d.get("decision_ms") is not None]
    vehicles = {str(u): {"max_bank_deg": round(t.max_bank_deg, 3), "modes": [m for _, m in t.modes]}
                for u, t in sorted(recorder.uavs.items())}
    pred = [d["prediction_error_m"] for d in decisions if d.get("prediction_error_m") is not None]
    xtrack = cross_track_m(decisions, recorder, clock)
    summary = summarize(
        plan.scenario, planner=plan.planner, seed=plan.seed, steps=plan.steps, rows=rows, tracks=tracks, events=events,
        decision_ms=dec_ms, phase_steps=phase_steps, comm=comm, sim_time_s=plan.steps * clock.step_s, wall_s=wall_s,
        grid_dt_s=0.25,
        extra={"kind": "sitl", "sitl": {**plan.describe(), "vehicles": vehicles,
                                        "decisions": len(decisions),
                                        "pose_prediction_error_m": {
                                            "median": round(float(np.median(pred)), 3) if pred else None,
                                            "max": round(float(np.max(pred)), 3) if pred else None},
                                        "cross_track_m": xtrack},
               **(extra or {})},
    )
    destroyed = {e["target"]: e["step"] for e in events if e["kind"] == "destroyed"}
    start, end, paths, at = target_history(plan, destroyed)
    return RunResult(plan.scenario, summary, rows, start, end, at, paths, tracks, step_s=clock.step_s)


def cross_track_m(decisions: list[dict], recorder: TelemetryRecorder, clock) -> dict:
    """How far the aircraft strayed from the planned steps: every telemetry position during
    step k (from ``clock.time_of(k)`` to ``time_of(k + 1)``), its distance from that step's
    planned segment (the end of step k - 1 to the end of step k, as the agent sent them);
    the median, 95th percentile and largest over every UAV, in metres."""
    ends: dict[int, dict[int, tuple[float, float]]] = {}
    for d in decisions:
        if d.get("to_x_m") is not None:
            ends.setdefault(d["uav"], {})[d["step"]] = (d["to_x_m"], d["to_y_m"])
    errs = []
    for uav, by_step in ends.items():
        u = recorder.uavs.get(uav)
        if u is None or not u.t_s:
            continue
        t, x, y = np.asarray(u.t_s), np.asarray(u.x_m), np.asarray(u.y_m)
        for k, b in by_step.items():
            a = by_step.get(k - 1)
            if a is None:
                continue
            sel = (t >= clock.time_of(k)) & (t < clock.time_of(k + 1))
            if not sel.any():
                continue
            ax, ay = a
            dx, dy = b[0] - ax, b[1] - ay
            L2 = dx * dx + dy * dy
            px, py = x[sel] - ax, y[sel] - ay
            f = np.clip((px * dx + py * dy) / L2, 0.0, 1.0) if L2 > 0 else np.zeros_like(px)
            errs.append(np.hypot(px - f * dx, py - f * dy))
    if not errs:
        return {"median": None, "p95": None, "max": None}
    e = np.concatenate(errs)
    return {"median": round(float(np.median(e)), 2), "p95": round(float(np.percentile(e, 95)), 2),
            "max": round(float(e.max()), 2)}


def prediction_errors(decisions: list[dict], rows) -> None:
    """Add to each decision how far its predicted pose was from where telemetry put the UAV."""
    at = {(r.uav, r.step): (r.x_m, r.y_m) for r in rows}
    for d in decisions:
        p = at.get((d["uav"], d["step"]))
        d["prediction_error_m"] = None if p is None else round(math.hypot(p[0] - d["x_m"], p[1] - d["y_m"]), 3)


# ---------------------------------------------------------------------------- lockstep


class _UavNode:
    """One UAV in the lockstep loop: its vehicle (ours, as a core, or a firmware flying our
    physics) and its agent."""

    def __init__(self, plan: SitlPlan, life: UavLife, timer, firmware=None):
        self.life = life
        self.firmware = firmware      # a sim_bridge.firmware.FirmwareUav, or None: our vehicle
        self.vehicle = None if firmware else make_vehicle(plan, life)
        self.vcore = None if firmware else VehicleCore(self.vehicle, VehicleMavlink(self.vehicle, boot_s=life.start_t_s))
        self.agent = make_agent_link(plan, life.uav, timer=timer)
        self.agent_on = True
        self.vehicle_on = True
        self.max_bank_deg = 0.0


def make_vehicle(plan: SitlPlan, life: UavLife) -> Vehicle:
    """UAV ``life.uav``'s simulated aircraft, air-started where and as the plan says."""
    sc = plan.flown
    return Vehicle.air_start(life.uav, plan.airframe, life.lat_deg, life.lon_deg, sc.area.origin_alt_m,
                             life.heading_deg, sc.uav_model.cruise_alt_m,
                             params={"ROLL_LIMIT_DEG": plan.roll_limit_deg, "MAV_OPTIONS": 1, **plan.vehicle_params})


def make_agent_link(plan: SitlPlan, uav: int, timer=None) -> AgentLink:
    """UAV ``uav``'s planner agent behind its MAVLink core, for the steps of its life."""
    sc, life = plan.flown, plan.life(uav)
    return AgentLink(make_agent(plan.planner, uav, sc, grid_of(sc)), sc, plan.clock,
                     rng=np.random.default_rng([plan.seed, 7919, uav]), first_step=life.first_step,
                     end_step=life.last_step, config=plan.agent_config(uav), timer=timer)


def new_router(plan: SitlPlan, tlog_dir: Path | None, tap=None) -> Router:
    """The router core with the scenario's link model, recording a merged tlog in ``tlog_dir``."""
    merged = TlogWriter(tlog_dir / "merged.tlog", VIRTUAL_EPOCH_US, truncate=True) if tlog_dir else None
    model = LinkModel(link_settings(plan.flown, plan.clock.step_s), LinkSettings(), plan.seed)
    return Router(model, merged_tlog=merged, tap=tap)


def comm_stats(router: Router) -> dict:
    """What the link model did to the traffic into the planners."""
    stats = router.stats()
    into = [st for name, st in stats.items() if name.startswith("planner")]
    return {"delivered_to_planners": sum(st.tx_msgs for st in into),
            "lost": sum(st.dropped_loss for st in into), "out_of_range": sum(st.dropped_range for st in into),
            "dropped_bandwidth": sum(st.dropped_bandwidth for st in into),
            "unroutable": sum(st.unroutable for st in stats.values())}


class MissionHub:
    """What a lockstep run and ``disomp fly`` share: the router core with the scenario's link
    model, the world on it, a telemetry recorder tapping everything it takes in, and a tlog
    per link (in ``out_dir/tlogs``, when given). ``vehicle_clock``: the recorder dates
    positions by the vehicles' own clocks (a host that may fall behind them)."""

    def __init__(self, plan: SitlPlan, out_dir: str | Path | None = None, vehicle_clock: bool = False):
        self.plan = plan
        self.tlog_dir = Path(out_dir) / "tlogs" if out_dir is not None else None
        self.recorder = TelemetryRecorder(LocalFrame(plan.flown.area.origin_lat_deg, plan.flown.area.origin_lon_deg),
                                          vehicle_clock=vehicle_clock)
        self.hub = Hub(new_router(plan, self.tlog_dir, tap=self.recorder.feed))
        self.world = World(plan.flown, seed=plan.seed, clock=plan.clock, steps=plan.steps)
        self.hub.add_core(WORLD_LINK, self.world, "ground", core_link=WORLD_LINK, tlog=self.tlog(WORLD_LINK), out=WORLD_IN)

    def tlog(self, name: str) -> TlogWriter | None:
        return TlogWriter(self.tlog_dir / f"{name}.tlog", VIRTUAL_EPOCH_US, truncate=True) if self.tlog_dir else None

    def add_planner(self, uav: int, agent: AgentLink) -> None:
        """UAV ``uav``'s planner link, and its camera's link from the world."""
        self.hub.add_core(f"planner{uav}", agent, "onboard", uav, tlog=self.tlog(f"planner{uav}"), out=PLANNER_IN)
        self.hub.add_core(f"camera{uav}", self.world, "onboard", uav, core_link=camera_link(uav), out=SEND_ONLY,
                          tlog=self.tlog(f"camera{uav}"))


def firmware_config(plan: SitlPlan, out_dir: str | Path | None, binary):
    """Where a run's firmware works: ``out_dir/arduplane`` (each UAV's logs and parameter
    files stay there), or a temporary folder when the run writes no output."""
    import tempfile

    work = Path(out_dir) / "arduplane" if out_dir is not None else Path(tempfile.mkdtemp(prefix="disomp-arduplane-"))
    return FirmwareConfig(Path(binary), work, TICK_S)


def run_lockstep(plan: SitlPlan, out_dir: str | Path | None = None, progress: bool = False, timer=time.perf_counter,
                 on_tick=None, arduplane=None) -> SitlResult:
    """Fly ``plan`` in one process on a virtual clock (see the module docstring).

    ``out_dir`` gets the router's tlogs (``tlogs/``); ``on_tick(now_s, nodes)`` runs after
    every tick (tests use it to watch the vehicles). With ``plan.autopilot == "arduplane"``
    each UAV is the ArduPlane SITL executable ``arduplane`` flying our airframe
    (:mod:`sim_bridge.firmware`); its firmware boots ``PREROLL_S`` before the UAV starts, so
    the clock begins that much before mission time 0."""
    wall0 = time.perf_counter()
    mh = MissionHub(plan, out_dir)
    hub, recorder = mh.hub, mh.recorder
    pending = sorted(plan.uavs, key=lambda u: (u.start_t_s, u.uav))
    nodes: dict[int, _UavNode] = {}
    notes: list[tuple[float, str]] = []
    firmware: dict[int, object] = {}   # uav -> FirmwareUav, from its boot
    fw_waiting = []                    # not booted yet, by boot time
    config = None
    fw_lost: list[str] = []            # a firmware that stopped answering, in one line each
    if plan.autopilot == "arduplane":
        config = firmware_config(plan, out_dir, arduplane)
        fw_waiting = sorted((FirmwareUav(plan, life, config, i) for i, life in enumerate(pending)),
                            key=lambda f: (f.boot_tick, f.uav))

    def add(life: UavLife) -> None:
        i = life.uav
        node = nodes[i] = _UavNode(plan, life, timer, firmware.get(i))
        if node.vcore is not None:
            hub.add_core(f"vehicle{i}", node.vcore, "onboard", i, tlog=mh.tlog(f"vehicle{i}"), out=VEHICLE_IN)
        mh.add_planner(i, node.agent)

    def lose(node: _UavNode, now: float, why: str) -> None:
        if node.agent_on:
            node.agent_on = False
            hub.remove_core(node.agent)
        if node.vehicle_on:
            node.vehicle_on = False
            if node.vcore is not None:
                hub.remove_core(node.vcore)
        notes.append((now, why))

    bar = None
    if progress:
        from disomp_mav.progress import Progress

        bar = Progress(plan.steps, f"{plan.scenario.name}/{plan.planner} SITL", step_s=plan.clock.step_s)
    shown_step = 0
    end_t = plan.end_t_s + TICK_S
    first_tick = min([0] + [f.boot_tick for f in fw_waiting])
    now = first_tick * TICK_S
    try:
        ours = plan.autopilot != "arduplane"
        for tick in range(first_tick, int(math.ceil(end_t / TICK_S)) + 1):
            now = tick * TICK_S
            if ours and tick % VEHICLE_LOOP_TICKS:  # between two control steps only the flight models move
                for node in nodes.values():
                    if node.vehicle_on:
                        v = node.vehicle
                        v.step()
                        node.max_bank_deg = max(node.max_bank_deg, abs(v.fdm.roll_deg()))
                if on_tick is not None:
                    on_tick(now, nodes)
                continue
            while fw_waiting and fw_waiting[0].boot_tick <= tick:
                fw = fw_waiting.pop(0)
                firmware[fw.uav] = fw
                fw.start()
                notes.append((now, f"UAV {fw.uav}: ArduPlane started (pid {fw.proc.pid}, in {fw.dir})"))
            while pending and pending[0].start_t_s <= now + 1e-9:
                add(pending.pop(0))
            for node in nodes.values():
                life = node.life
                if node.agent_on and life.agent_stop_t_s is not None and now >= life.agent_stop_t_s - 1e-9:
                    node.agent_on = False
                    hub.remove_core(node.agent)
                    notes.append((now, f"UAV {life.uav}: lost at step {life.last_step} (planner stopped)"))
                if node.vehicle_on and life.vehicle_stop_t_s is not None and now >= life.vehicle_stop_t_s - 1e-9:
                    lose(node, now, f"UAV {life.uav}: lost at step {life.last_step} (vehicle stopped)")
                    if node.firmware is not None:
                        _stop_firmware(hub, node.firmware)
            # Every firmware's next frame, then its MAVLink to the router (or its bring-up),
            # the router's frames to it, and only then the physics' answer (the module
            # docstring of sim_bridge.firmware says why).
            # Frames come every frame_ticks ticks, on the same ticks for every firmware; the
            # router takes their MAVLink and gives them its own only on those ticks, while
            # each firmware waits for its answer, so that it reads them at the same point of
            # its own time in every run.
            # Our vehicles' MAVLink is serviced at their control loop's rate, as ArduPlane's is
            # at its main loop's.
            exchange = tick % (config.frame_ticks if firmware else VEHICLE_LOOP_TICKS) == 0
            for i, fw in sorted(firmware.items()):
                if not fw.on or not exchange:
                    continue
                try:
                    fw.wait_frame()
                except FirmwareLost as exc:
                    _stop_firmware(hub, fw)
                    node = nodes.get(i)
                    if node is not None:
                        lose(node, now, f"{exc}: UAV {i} is lost, the others fly on")
                        fw_lost.append(notes[-1][1])
                    else:
                        raise ArduPlaneError(str(exc)) from None
            if exchange:
                hub.read(now)
            for i, fw in sorted(firmware.items()):
                if fw.on and not fw.attached and exchange:
                    fw.bring_up(now)
                    if fw.bringup.ready:
                        fw.attached = True
                        hub.add_link(f"vehicle{i}", fw.link, "onboard", i, tlog=mh.tlog(f"vehicle{i}"), out=FIRMWARE_IN)
                        notes.append((now, f"UAV {i}: ArduPlane armed, in LOITER, flying our {plan.airframe}"))
            if now >= 0.0 and exchange:
                hub.deliver(now)
            for fw in firmware.values():
                if fw.on and exchange:
                    try:
                        fw.answer()
                    except (FirmwareLost, PhysicsError) as exc:
                        _stop_firmware(hub, fw)
                        why = str(exc) if isinstance(exc, FirmwareLost) else f"UAV {fw.uav}: our physics: {exc}"
                        node = nodes.get(fw.uav)
                        if node is None:
                            raise ArduPlaneError(why) from None
                        lose(node, now, f"{why}: UAV {fw.uav} is lost, the others fly on")
                        fw_lost.append(notes[-1][1])
            for node in nodes.values():
                if node.vehicle_on and node.vehicle is not None:
                    node.vehicle.step()
                    node.max_bank_deg = max(node.max_bank_deg, abs(node.vehicle.fdm.roll_deg()))
                elif node.firmware is not None:
                    node.max_bank_deg = node.firmware.max_bank_deg
            if now >= 0.0 and (exchange or firmware):
                hub.poll(now)
            if on_tick is not None:
                on_tick(now, nodes)
            if bar is not None:
                step = int(max(0.0, min(plan.steps, plan.clock.step_at(now))))
                if step > shown_step:
                    shown_step = step
                    said = None
                    if step % 10 == 0 or step == plan.steps:
                        cov, _ = coverage_of(plan.scenario, recorder.rows(plan.clock, plan.spans()), step)
                        said = f"coverage {100 * cov:.1f}%, destroyed {len(recorder.destructions)}"
                    bar.update_to(step, said)
    except KeyboardInterrupt:
        stopped_t = now
    else:
        stopped_t = None
    finally:
        for fw in list(firmware.values()) + fw_waiting:
            fw.stop()
    if bar is not None:
        bar.close()
    hub.router.flush_tlogs(end_t if stopped_t is None else stopped_t)
    comm = comm_stats(hub.router)
    hub.close()
    warnings = list(hub.router.warnings)
    notes += [(end_t, f"router: {w}") for w in warnings]
    warnings += fw_lost

    decisions = []
    for i, node in sorted(nodes.items()):
        decisions += [{"uav": i, **d} for d in node.agent.decisions]
        notes += node.agent.log
    notes.sort(key=lambda n: n[0])
    extra = {"mode": "lockstep"}
    plan, decisions, stop = cut_interrupted(plan, decisions, stopped_t, extra)
    prediction_errors(decisions, recorder.rows(plan.clock, plan.spans()))
    if firmware:
        extra["firmware"] = {str(i): _firmware_record(fw) for i, fw in sorted(firmware.items())}
    run = build_result(plan, recorder, decisions, comm, time.perf_counter() - wall0, extra=extra)
    return SitlResult(run, plan, recorder, decisions, notes, {i: n.max_bank_deg for i, n in nodes.items()},
                      {i: n.agent for i, n in nodes.items()}, warnings, interrupted=stop)


def cut_interrupted(plan: SitlPlan, decisions: list[dict], stopped_t: float | None, extra: dict):
    """An interrupted run (``stopped_t`` the mission time it stopped at, else None) as the run
    of the steps it had flown: the plan cut there, the decisions of those steps, and
    ``extra["interrupted"]`` saying so. None flown: the interrupt goes on."""
    if stopped_t is None:
        return plan, decisions, None
    done = int(max(0.0, min(plan.steps, math.floor(plan.clock.step_at(stopped_t)))))
    if done < 1:
        raise KeyboardInterrupt
    stop = extra["interrupted"] = {"steps_done": done, "steps": plan.steps, "t_s": round(stopped_t - plan.clock.t0_s, 3)}
    return plan.cut(done), [d for d in decisions if d["step"] < done], stop


def _stop_firmware(hub: Hub, fw) -> None:
    """A firmware's process and sockets stopped, its link off the router."""
    if fw.attached:
        hub.remove_link(f"vehicle{fw.uav}")
    fw.stop()


def _firmware_record(fw) -> dict:
    st = fw.physics.stats
    return {"frame_rate_hz": round(1.0 / (fw.config.tick_s * fw.frame_ticks), 3), "frames": st.frames, "resent": st.resent, "restarts": st.restarts, "bad_packets": st.bad,
            "max_bank_deg": round(fw.max_bank_deg, 3), "workdir": str(fw.dir)}


def sitl_summary(job) -> dict:
    """One campaign run (a :class:`disomp_mav.campaign.Job`) flown in lockstep SITL: its summary.json."""
    return run_lockstep(plan_sitl(job.scenario, planner=job.planner, steps=job.steps, seed=job.seed)).run.summary


def write_sitl(result: SitlResult, out_dir: str | Path, plot: bool = True) -> Path:
    """The run's record (summary.json, trajectory.csv, targets.csv, scenario.toml), decisions.csv,
    mission.png and sitl.log in ``out_dir``."""
    import csv

    from disomp_mav.outputs import plot_run, write_record

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_record(result.run, out)
    cols = ["uav", "step", "t_s", "pose_t_s", "x_m", "y_m", "heading_deg", "to_x_m", "to_y_m", "to_heading_deg",
            "phase", "target", "decision_ms", "neighbours", "prediction_error_m"]
    tmp = out / "decisions.csv.tmp"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, cols, extrasaction="ignore")
        w.writeheader()
        t0 = result.plan.clock.t0_s   # to the one clock of every output: seconds from step 0's start
        for d in result.decisions:
            w.writerow({**d, **{k: round(d[k] - t0, 3) for k in ("t_s", "pose_t_s") if d.get(k) is not None}})
    tmp.replace(out / "decisions.csv")
    with (out / "sitl.log").open("w", encoding="utf-8") as fh:
        fh.write(json.dumps(result.plan.describe()) + "\n")
        for t, text in result.notes:
            fh.write(f"t {t:9.2f} s  {text}\n")
    if plot:
        plot_run(result.run, out / "mission.png")
    return out
