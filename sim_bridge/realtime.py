"""Realtime SITL: the router, the world, and one vehicle and one agent per UAV, each its own
process on loopback UDP, on one clock paced to the wall clock times ``speedup``.

The launcher writes the router's configuration (``router.toml``) and the resolved scenario
(``scenario.toml``) into the output folder, starts ``disomp router`` (every endpoint on a
port of its own choosing, written to ``ports.json``), then the world, the vehicles and the
agents, each as a ``disomp`` command with its log in ``logs/``. All share one clock origin,
so their virtual times agree whenever each started: the launcher writes the origin (mission
time 0, half a second ahead) to ``clock`` only once every process has said it is ready, so
no process misses the start however long it took to load. A UAV that joins later is started
in time for its first step; a UAV lost at a step has its processes killed then. With the
real ArduPlane (``--autopilot arduplane``) each vehicle process is ``disomp arduplane``,
started its pre-roll earlier; one whose firmware stops answering ends with
``FIRMWARE_LOST_EXIT`` and its UAV is lost from then, the others flying on.

It stops everything on completion, on Ctrl-C, and when any process ends that should not
have (saying which, with its log); children also die with the launcher (the kernel's
parent-death signal), so none is left behind. The summary is then computed from the router's
merged tlog (stamped in virtual time), the agents' decision records and the router's link
statistics, as in lockstep.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from disomp_mav.geodesy import LocalFrame
from disomp_mav.mavlink.clock import Pacer
from disomp_mav.mavlink.framing import pack
from disomp_mav.mavlink.ids import MONITOR_SYSID, VIRTUAL_EPOCH_US
from disomp_mav.mavlink.links import UdpLink
from disomp_mav.mavlink.tlog import iter_tlog
from disomp_mav.mavlink.url import parse_url
from disomp_mav.scenario import ScenarioError, scenario_to_toml
from disomp_mav.world.metrics import coverage_of
from disomp_mav.world.telemetry import TelemetryRecorder

from .children import die_with_parent, stops_held
from .firmware import FIRMWARE_LOST_EXIT, PREROLL_S
from .router import SEND_ONLY
from .sitl import (FIRMWARE_IN, PLANNER_IN, VEHICLE_IN, WORLD_IN, SitlPlan, SitlResult, build_result, cut_interrupted,
                   link_settings, prediction_errors)

__all__ = ["run_realtime", "SitlProcessError"]

READY_TIMEOUT_S = 60.0  # wall seconds every process gets to start and say it is ready
JOIN_LEAD_WALL_S = 5.0  # a UAV that joins later is started this long (wall) before it is due
WAIT_SAY_S = 5.0       # wall seconds between two lines saying what the launcher waits for
STOP_WAIT_S = 5.0      # wall seconds a process gets to end after SIGTERM, before SIGKILL


class SitlProcessError(ScenarioError):
    """A process of the run ended when it should not have (one line, naming it and its log)."""


@dataclass
class _Proc:
    name: str
    argv: list[str]
    log: Path
    popen: subprocess.Popen | None = None
    expected_end: bool = False  # killed by us (lost UAV, the end), or allowed to finish (agents)

    def start(self) -> None:
        fh = self.log.open("w", encoding="utf-8")
        with stops_held():   # a stop arriving now is taken once self.popen is set, so _stop_all knows it
            self.popen = subprocess.Popen(self.argv, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                          start_new_session=True, preexec_fn=die_with_parent)
        fh.close()

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None


def _disomp(*args: str) -> list[str]:
    return [sys.executable, "-m", "sim_bridge.cli", *args]


def _router_toml(plan: SitlPlan, out: Path, gcs: str) -> str:
    lines = [f"seed = {plan.seed}", f'tlog_dir = "{(out / "tlogs").as_posix()}"', "[uav]"]
    st = link_settings(plan.flown, plan.clock.step_s)
    for k in ("range_m", "loss_prob", "latency_s", "jitter_s"):
        v = getattr(st, k)
        lines.append(f"{k} = {'inf' if math.isinf(v) else repr(float(v))}")
    eps = [("world", "udpin:127.0.0.1:0", None, WORLD_IN), ("monitor", "udpin:127.0.0.1:0", None, None),
           ("gcs", gcs, None, None)]
    for u in plan.uavs:
        eps += [(f"vehicle{u.uav}", "udpin:127.0.0.1:0", u.uav, FIRMWARE_IN if plan.autopilot == "arduplane" else VEHICLE_IN),
                (f"planner{u.uav}", "udpin:127.0.0.1:0", u.uav, PLANNER_IN),
                (f"camera{u.uav}", "udpin:127.0.0.1:0", u.uav, SEND_ONLY)]
    for name, url, owner, out in eps:
        lines += ["[[endpoint]]", f'name = "{name}"', f'url = "{url}"']
        if owner is not None:
            lines += ['kind = "onboard"', f"owner = {owner}"]
        if out is SEND_ONLY:
            lines.append("send_only = true")
        elif out is not None:
            if out.msgids is not None:
                lines.append(f"allow_msgids_out = [{', '.join(str(i) for i in sorted(out.msgids))}]")
            if out.addressed_only:
                lines.append("addressed_only = true")
            if out.also:
                lines.append(f"also_msgids_out = [{', '.join(str(i) for i in sorted(out.also))}]")
    return "\n".join(lines) + "\n"


def _wait_for(path: Path, proc: _Proc, timeout_s: float) -> dict:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if path.exists():
            return json.loads(path.read_text())
        if not proc.running:
            raise SitlProcessError(f"the router ended at start (exit {proc.popen.returncode}): see {proc.log}")
        time.sleep(0.05)
    raise SitlProcessError(f"the router did not report its ports within {timeout_s:g} s: see {proc.log}")


def _wait_ready(procs: list[_Proc], logs: Path, say=lambda *_: None) -> None:
    """Until every process in ``procs`` has created its ready file; one that ends first, or
    a wait past READY_TIMEOUT_S, is an error naming it. Says which it waits for after a
    second, and again every WAIT_SAY_S."""
    t0 = time.monotonic()
    t_end = t0 + READY_TIMEOUT_S
    t_say = t0 + 1.0
    waiting = list(procs)
    while waiting:
        if time.monotonic() >= t_say:
            t_say += WAIT_SAY_S
            say(f"sitl: waiting for {', '.join(p.name for p in waiting)} to be ready, {time.monotonic() - t0:.0f} s")
        for p in list(waiting):
            if (logs / f"{p.name}.ready").exists():
                waiting.remove(p)
            elif not p.running:
                raise SitlProcessError(f"the {p.name} process ended at start (exit {p.popen.returncode}): see {p.log}")
        if time.monotonic() > t_end:
            raise SitlProcessError(f"the {waiting[0].name} process was not ready within {READY_TIMEOUT_S:g} s: see {waiting[0].log}")
        time.sleep(0.05)


def run_realtime(plan: SitlPlan, out_dir: str | Path, speedup: float = 1.0, gcs: str = "udpout:127.0.0.1:14550",
                 progress: bool = False, log=None, arduplane=None) -> SitlResult:
    """Fly ``plan`` as processes on loopback UDP (see the module docstring). With
    ``plan.autopilot == "arduplane"`` each vehicle process is ``disomp arduplane``: the
    ArduPlane SITL executable ``arduplane`` on our airframe, booted ``PREROLL_S`` before its
    UAV starts, its folder under ``out_dir/arduplane``."""
    wall0 = time.perf_counter()
    parse_url(gcs)
    out = Path(out_dir).resolve()
    logs = out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    (out / "tlogs").mkdir(exist_ok=True)
    for old in list((out / "tlogs").glob("*.tlog")) + list(logs.glob("*")) + [out / "ports.json"]:
        if old.exists():
            old.unlink()
    scen = out / "scenario.toml"
    scen.write_text(scenario_to_toml(plan.scenario), encoding="utf-8")
    (out / "router.toml").write_text(_router_toml(plan, out, gcs), encoding="utf-8")
    origin_file = logs / "clock"
    common = ["--scenario", str(scen), "--seed", str(plan.seed), "--steps", str(plan.steps), "--airframe", plan.airframe]
    say = log or (lambda *_: None)

    def clock(name: str) -> list[str]:
        return ["--speedup", repr(speedup), "--wall-origin-file", str(origin_file), "--ready-file", str(logs / f"{name}.ready")]

    router = _Proc("router", _disomp("router", "--config", str(out / "router.toml"), "--no-gcs", "--ports-file",
                                     str(out / "ports.json"), "--stats-file", str(out / "router-stats.json"), *clock("router")),
                   logs / "router.log")
    procs: list[_Proc] = [router]
    pending: list[tuple[float, _Proc]] = []
    kills: list[tuple[float, _Proc]] = []
    monitor = None
    lost: list[str] = []   # a firmware that stopped answering: one line each
    recorder = TelemetryRecorder(LocalFrame(plan.flown.area.origin_lat_deg, plan.flown.area.origin_lon_deg),
                                 vehicle_clock=True)
    pacer = None
    say(f"sitl: starting the router, the world and {len(plan.uavs)} vehicles and agents as processes on 127.0.0.1 "
        f"(logs in {logs})")
    try:
        router.start()
        ports = _wait_for(out / "ports.json", router, 30.0)
        world = _Proc("world", _disomp("world", "--connect", f"udpout:127.0.0.1:{ports['world']}", *common, *clock("world"),
                                       *[a for u in plan.uavs for a in ("--uav-link", f"{u.uav}=udpout:127.0.0.1:{ports[f'camera{u.uav}']}")]),
                      logs / "world.log")
        procs.append(world)
        world.start()
        for u in plan.uavs:
            i = u.uav
            lead_s = JOIN_LEAD_WALL_S * speedup
            if plan.autopilot == "arduplane":
                lead_s += PREROLL_S
                veh = _Proc(f"vehicle{i}", _disomp(
                    "arduplane", "--sysid", str(i), *common, "--connect", f"udpout:127.0.0.1:{ports[f'vehicle{i}']}",
                    "--arduplane", str(arduplane), "--workdir", str(out / "arduplane"), *clock(f"vehicle{i}")),
                    logs / f"vehicle{i}.log")
            else:
                veh = _Proc(f"vehicle{i}", _disomp(
                    "vehicle", "--sysid", str(i), "--airframe", plan.airframe,
                    f"--home={u.lat_deg!r},{u.lon_deg!r},{plan.flown.area.origin_alt_m!r}", "--heading-deg", repr(u.heading_deg),
                    "--alt-agl-m", repr(plan.flown.uav_model.cruise_alt_m), "--connect", f"udpout:127.0.0.1:{ports[f'vehicle{i}']}",
                    "--param", f"ROLL_LIMIT_DEG={plan.roll_limit_deg!r}",
                    *[a for k, v in plan.vehicle_params.items() for a in ("--param", f"{k}={v!r}")],
                    "--start-s", repr(u.start_t_s), *clock(f"vehicle{i}")), logs / f"vehicle{i}.log")
            boot_s = u.start_t_s - lead_s
            agt = _Proc(f"agent{i}", _disomp(
                "agent", "--sysid", str(i), "--planner", plan.planner, "--connect", f"udpout:127.0.0.1:{ports[f'planner{i}']}",
                "--record", str(logs / f"agent{i}.jsonl"), *common, *clock(f"agent{i}")), logs / f"agent{i}.log")
            agt.expected_end = True  # an agent ends by itself when its steps are over
            for p, t_start in ((veh, boot_s), (agt, u.start_t_s - JOIN_LEAD_WALL_S * speedup)):
                procs.append(p)
                if u.start_t_s <= 0.0:
                    p.start()
                else:
                    pending.append((t_start, p))
            if u.agent_stop_t_s is not None:
                kills.append((u.agent_stop_t_s, agt))
                kills.append((u.vehicle_stop_t_s, veh))
        _wait_ready([p for p in procs if p.popen is not None], logs, say)
        origin = time.monotonic() + 0.5
        tmp = origin_file.with_suffix(".tmp")
        tmp.write_text(repr(origin))
        tmp.replace(origin_file)
        pacer = Pacer(speedup, origin, name="sitl")
        gcs_note = f"udpin port {ports['gcs']}" if parse_url(gcs).listens else gcs
        say(f"sitl: router, world, {len(plan.uavs)} vehicles and agents on 127.0.0.1, x{speedup:g} real time; "
            f"ground station on {gcs_note}; logs in {logs}")
        monitor = UdpLink(f"udpout:127.0.0.1:{ports['monitor']}")
        _supervise(plan, pacer, procs, pending, kills, monitor, recorder, progress, lost)
    except KeyboardInterrupt:
        if pacer is None:
            raise
        stopped_t = pacer.now()
    else:
        stopped_t = None
    finally:
        if monitor is not None:
            monitor.close()
        _stop_all(procs, logs)
    return _result(plan, out, logs, time.perf_counter() - wall0, speedup, lost, stopped_t)


def _supervise(plan: SitlPlan, pacer: Pacer, procs, pending, kills, monitor: UdpLink, recorder, progress: bool,
               lost: list[str]) -> None:
    from disomp_mav import dialect

    D = dialect.load()
    mav = D.MAVLink(None, srcSystem=MONITOR_SYSID, srcComponent=190)
    from disomp_mav.mavlink.framing import Framer

    framer = Framer()
    bar = None
    if progress:
        from disomp_mav.progress import Progress

        bar = Progress(plan.steps, f"{plan.scenario.name}/{plan.planner} SITL realtime", step_s=plan.clock.step_s)
    shown, next_hb = 0, -math.inf
    end_t = plan.end_t_s + 1.0
    try:
        while True:
            now = pacer.now()
            for t_start, p in list(pending):
                if now >= t_start:
                    p.start()
                    pending.remove((t_start, p))
            for t_kill, p in list(kills):
                if now >= t_kill and p.running:
                    p.expected_end = True
                    p.popen.kill()
                    kills.remove((t_kill, p))
            for p in procs:
                if (p.popen is not None and not p.running and not p.expected_end
                        and p.popen.returncode == FIRMWARE_LOST_EXIT and p.name.startswith("vehicle")):
                    # its firmware stopped answering: the UAV is lost, its agent stops, the others fly on
                    p.expected_end = True
                    agent = next(q for q in procs if q.name == "agent" + p.name[len("vehicle"):])
                    if agent.running:
                        agent.expected_end = True
                        agent.popen.kill()
                    kills[:] = [(t, q) for t, q in kills if q is not agent and q is not p]
                    pending[:] = [(t, q) for t, q in pending if q is not agent]
                    said = [ln for ln in p.log.read_text(errors="replace").splitlines() if "error: " in ln]
                    why = said[-1].split("error: ", 1)[1] if said else f"the {p.name} process ended"
                    lost.append(f"{why}: UAV {p.name[len('vehicle'):]} is lost, the others fly on")
                if p.popen is not None and not p.running and not p.expected_end:
                    raise SitlProcessError(f"the {p.name} process ended (exit {p.popen.returncode}) at mission time "
                                           f"{now:.1f} s: see {p.log}")
            if now >= end_t:
                return
            if time.monotonic() >= next_hb:
                next_hb = time.monotonic() + 1.0
                monitor.send([pack(mav.heartbeat_encode(D.MAV_TYPE_GCS, D.MAV_AUTOPILOT_INVALID, 0, 0, D.MAV_STATE_ACTIVE), mav)])
            for data in monitor.recv_all():
                for fr in framer.feed(data, datagram=True):
                    recorder.feed(now, fr)
            if bar is not None:
                step = int(max(0.0, min(plan.steps, plan.clock.step_at(now))))
                if step > shown:
                    shown = step
                    cov, _ = coverage_of(plan.scenario, recorder.rows(plan.clock, plan.spans()), max(step, 1))
                    bar.update_to(step, f"coverage {100 * cov:.1f}%, destroyed {len(recorder.destructions)}")
            time.sleep(0.05)
    finally:
        if bar is not None:
            bar.close()


def _stop_all(procs: list[_Proc], logs: Path) -> None:
    """SIGKILL to every process not yet ready (it has done nothing to keep, and may be
    importing with its stop signals held); SIGTERM to the others still running (the router
    last, so it logs everything), then SIGKILL to whatever has not ended within STOP_WAIT_S."""
    for p in procs:
        if p.running and not (logs / f"{p.name}.ready").exists():
            p.expected_end = True
            p.popen.kill()
            p.popen.wait()
    order = [p for p in procs if p.name != "router"] + [p for p in procs if p.name == "router"]
    for group in (order[:-1], order[-1:]):
        live = [p for p in group if p.running]
        for p in live:
            p.expected_end = True
            p.popen.send_signal(signal.SIGTERM)
        t_end = time.monotonic() + STOP_WAIT_S
        for p in live:
            try:
                p.popen.wait(max(0.0, t_end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.popen.kill()
                p.popen.wait()


def _result(plan: SitlPlan, out: Path, logs: Path, wall_s: float, speedup: float, lost: list[str],
            stopped_t: float | None = None) -> SitlResult:
    recorder = TelemetryRecorder(LocalFrame(plan.flown.area.origin_lat_deg, plan.flown.area.origin_lon_deg),
                                 vehicle_clock=True)
    merged = out / "tlogs" / "merged.tlog"
    if merged.exists():
        for stamp, fr in iter_tlog(merged):
            recorder.feed((stamp - VIRTUAL_EPOCH_US) / 1e6, fr)
    decisions = []
    for u in plan.uavs:
        rec = logs / f"agent{u.uav}.jsonl"
        if rec.exists():
            for line in rec.read_text(encoding="utf-8").splitlines():
                if line.strip():
                    decisions.append(json.loads(line))
    decisions.sort(key=lambda d: (d["uav"], d["step"]))
    comm = {}
    stats_file = out / "router-stats.json"
    if stats_file.exists():
        stats = json.loads(stats_file.read_text())
        into = [st for name, st in stats.items() if name.startswith("planner")]
        comm = {"delivered_to_planners": sum(st["tx_msgs"] for st in into), "lost": sum(st["dropped_loss"] for st in into),
                "out_of_range": sum(st["dropped_range"] for st in into),
                "dropped_bandwidth": sum(st["dropped_bandwidth"] for st in into),
                "unroutable": sum(st["unroutable"] for st in stats.values())}
    extra = {"mode": "realtime", "speedup": speedup}
    plan, decisions, stop = cut_interrupted(plan, decisions, stopped_t, extra)
    prediction_errors(decisions, recorder.rows(plan.clock, plan.spans()))
    run = build_result(plan, recorder, decisions, comm, wall_s, extra=extra)
    notes = []
    for f in sorted(logs.glob("*.log")):
        notes.append((0.0, f"log {f.name}: {f.stat().st_size} bytes"))
    notes += [(0.0, text) for text in lost]
    return SitlResult(run, plan, recorder, decisions, notes, warnings=list(lost), interrupted=stop)
