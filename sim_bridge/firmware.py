"""A UAV of the SITL flown by the real ArduPlane firmware on our JSBSim airframe.

One :class:`FirmwareUav` is an ArduPlane SITL process (:mod:`sim_bridge.arduplane`) whose
physics is ours (:class:`vehicles.json_physics.JsonPhysics` on the plan's airframe), with two
UDP sockets on 127.0.0.1: the physics frames, and its MAVLink (its SERIAL0, a UDP client of
ours). A physics frame is ``frame_ticks`` ticks of the lockstep (two 10 ms flight-model
steps: SIM_RATE_HZ 50), and every firmware's frames fall on the same ticks. The lockstep
driver owns the clock: on those ticks it waits for every firmware's servo packet
(:meth:`FirmwareUav.wait_frame`), hands their MAVLink to the router, delivers the router's
frames to them, and only then answers the physics (:meth:`FirmwareUav.answer`), so each
firmware reads what was sent to it at the same point of its own time in every run, and the
firmwares compute their next frames in parallel while the driver does the rest. In a
realtime run, :func:`fly_paced` is the same UAV paced to the wall clock in a process of its
own, relaying its MAVLink to the router.

Its life (DESIGN.md's UAV life, :class:`sim_bridge.sitl.UavLife`): the firmware boots
``PREROLL_S`` before the UAV's start, on an aircraft already flying straight and level
toward the start point under our own controller, ``PREROLL_S`` of flight back along its
start heading; it finds GPS, aligns its EKF, is armed (forced: the aircraft is in the air)
and gets its home set on the ground below the start point, all over a private MAVLink
client (:class:`sim_bridge.arduplane.Bringup`). At the start time it is put in LOITER and
the controls are its own from then; then its MAVLink joins the router, as our vehicle's does
at its start. A firmware that stops answering (killed, crashed) is said in one line and the
UAV is lost from then on.
"""

from __future__ import annotations

import math
import shutil
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from disomp_mav.geodesy import LocalFrame
from disomp_mav.mavlink.ids import VIRTUAL_EPOCH_US
from disomp_mav.mavlink.links import UdpLink
from vehicles.autopilot import Autopilot, NavCommand
from vehicles.fdm import Fdm
from vehicles.json_physics import JsonPhysics, PhysicsError

from .arduplane import ArduPlaneError, ArduPlaneProcess, Bringup, airframe_params, params_text

__all__ = ["FirmwareConfig", "FirmwareUav", "FirmwareLost", "PREROLL_S", "FIRMWARE_LOST_EXIT", "fly_paced"]

PREROLL_S = 45.0             # mission seconds from the firmware's boot to its UAV's start
FIRMWARE_LOST_EXIT = 3       # disomp arduplane's exit status when its firmware stopped answering
FIRST_FRAME_WALL_S = 30.0    # wall seconds a starting firmware gets to send its first frame
FRAME_WALL_S = 10.0          # and then each next one
BRINGUP_TIMEOUT_S = 120.0    # mission seconds each step of its bring-up may take


class FirmwareLost(Exception):
    """A firmware stopped answering; the message is one line naming the UAV."""


@dataclass(frozen=True)
class FirmwareConfig:
    """Where the firmware is and where its instances work."""

    binary: Path
    workdir: Path            # uav<N>/ under it for each UAV (logs/, eeprom.bin, the parameter files)
    tick_s: float = 0.01     # the lockstep tick: our flight model's step
    frame_ticks: int = 2     # ticks per physics frame: SIM_RATE_HZ is 1 / (frame_ticks * tick_s)


class FirmwareUav:
    """One UAV: an ArduPlane process, our physics for it, and its two sockets."""

    def __init__(self, plan, life, config: FirmwareConfig, instance: int):
        self.life = life
        self.uav = life.uav
        self.config = config
        sc = plan.flown
        tick = config.tick_s
        # the firmware boots on a tick that starts a frame of every firmware (a multiple of
        # frame_ticks), so that all of them exchange their frames on the same ticks
        self.boot_tick = int(math.floor((life.start_t_s - PREROLL_S) / tick / config.frame_ticks)) * config.frame_ticks
        self.boot_t_s = self.boot_tick * tick
        lead_m = plan.airspeed_mps * (life.start_t_s - self.boot_t_s)
        h = math.radians(life.heading_deg)  # compass
        alt = sc.area.origin_alt_m + sc.uav_model.cruise_alt_m
        lat0, lon0 = LocalFrame(life.lat_deg, life.lon_deg).to_global(-lead_m * math.sin(h), -lead_m * math.cos(h))
        self.fdm = Fdm(plan.airframe, lat0, lon0, sc.area.origin_alt_m, life.heading_deg, sc.uav_model.cruise_alt_m,
                       airspeed_mps=plan.airspeed_mps, rate_hz=1.0 / tick)
        far = lead_m + 1e5
        self._line = NavCommand((0.0, 0.0), (far * math.cos(h), far * math.sin(h)), alt, plan.airspeed_mps)
        self._hold_ap = Autopilot(self.fdm.airframe, roll_limit_deg=plan.roll_limit_deg)
        self.frame_ticks = config.frame_ticks
        self.physics = JsonPhysics(self.fdm, hold=self._hold, substeps=config.frame_ticks)
        self.dir = Path(config.workdir).resolve() / f"uav{self.uav}"
        self._phys_sock: socket.socket | None = None
        self.link: UdpLink | None = None
        self._peer = None
        self.bringup = Bringup(self.uav, "air", (life.lat_deg, life.lon_deg, sc.area.origin_alt_m),
                               release_t_s=life.start_t_s, timeout_s=BRINGUP_TIMEOUT_S)
        self.params = {"SIM_RATE_HZ": round(1.0 / (tick * config.frame_ticks)), "ROLL_LIMIT_DEG": round(plan.roll_limit_deg, 3),
                       "AIRSPEED_CRUISE": plan.airspeed_mps, **plan.vehicle_params}
        self.proc: ArduPlaneProcess | None = None
        self._wait_s = FRAME_WALL_S
        self._instance = instance
        self.attached = False        # its MAVLink is on the router
        self.on = False              # started and answering
        self.max_bank_deg = 0.0      # the airframe's, once the firmware flies it

    def _hold(self, state, dt_s):
        return self._hold_ap.update(state, self._line, dt_s)

    # ------------------------------------------------------------------ process

    def start(self) -> None:
        """A fresh working folder, the sockets, the parameter files, the process."""
        if self.dir.exists():
            shutil.rmtree(self.dir)
        self.dir.mkdir(parents=True)
        run_parm = self.dir / "run.parm"
        run_parm.write_text(params_text(self.params, "this run's values, on top of the airframe's file"))
        self._phys_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._phys_sock.bind(("127.0.0.1", 0))
        self.link = UdpLink("udpin:127.0.0.1:0")
        sc_home = self.bringup.home
        self.proc = ArduPlaneProcess(
            self.config.binary, self.dir, self.uav, self._instance,
            (sc_home[0], sc_home[1], sc_home[2], self.life.heading_deg),
            (airframe_params(self.fdm.airframe.name), run_parm), serial=(self.link.local_port,), model="JSON",
            physics_port=self._phys_sock.getsockname()[1], speedup=1000.0,
            start_time_s=VIRTUAL_EPOCH_US / 1e6 + self.boot_t_s)
        self.proc.start()
        self.on = True
        try:
            self.wait_frame(first=True)
        except FirmwareLost as exc:
            self.stop()
            raise ArduPlaneError(str(exc).replace("stopped answering", "did not start")) from None

    def stop(self) -> None:
        self.on = False
        if self.proc is not None:
            self.proc.stop()
        if self._phys_sock is not None:
            self._phys_sock.close()
            self._phys_sock = None
        if self.link is not None:
            self.link.close()
            self.link = None

    # ------------------------------------------------------------------ frames

    def wait_frame(self, first: bool = False) -> None:
        """Block until the firmware's next new servo packet is in (FirmwareLost if it
        ends or is silent for ``FRAME_WALL_S``); at once if one is in already."""
        if self.physics.waiting:
            return
        sock = self._phys_sock
        self._wait_s = FIRST_FRAME_WALL_S if first else FRAME_WALL_S
        t_end = time.monotonic() + self._wait_s
        sock.settimeout(0.25)
        got = False
        while not got:
            try:
                data, self._peer = sock.recvfrom(512)
            except socket.timeout:
                if not self.proc.running or time.monotonic() > t_end:
                    raise FirmwareLost(self._lost_words()) from None
                continue
            except OSError as exc:
                raise FirmwareLost(f"UAV {self.uav}: ArduPlane's physics socket failed: {exc}") from None
            resent = self.physics.stats.resent
            try:
                self.physics.receive("physics", data, 0.0)
            except PhysicsError:
                continue  # counted; a real packet follows
            got = self.physics.stats.resent == resent

    def _lost_words(self) -> str:
        how = self.proc.ended() if not self.proc.running else f"silent for {self._wait_s:g} s"
        last = "" if self.proc.killed else self.proc.last_words()
        return (f"UAV {self.uav}: ArduPlane stopped answering ({how})"
                + (f"; it last said: {last}" if last else "") + f" (log: {self.proc.log})")

    def answer(self) -> None:
        """Step our physics one frame and answer the packet."""
        for out in self.physics.poll(0.0):
            try:
                self._phys_sock.sendto(out.data, self._peer)
            except OSError as exc:
                raise FirmwareLost(f"UAV {self.uav}: could not answer ArduPlane's physics: {exc}") from None
        if not self.physics.held:
            self.max_bank_deg = max(self.max_bank_deg, abs(self.physics.state.roll_deg))

    # ------------------------------------------------------------------ bring-up

    def bring_up(self, now_s: float) -> None:
        """Before it joins the router: the bring-up client talks to it; once it is in LOITER
        at its start time, the controls are handed over."""
        for data in self.link.recv_all():
            self.bringup.receive("mavlink", data, now_s)
        out = self.bringup.poll(now_s)
        self.link.send([o.data for o in out])
        if self.bringup.failed:
            raise ArduPlaneError(self.bringup.error + f" (log: {self.proc.log})")
        if self.bringup.ready and self.physics.held:
            self.physics.release()


# ---------------------------------------------------------------------------- realtime

def fly_paced(fw: FirmwareUav, router_link, start_pacer, say=print, now_pacer=None) -> None:
    """One firmware UAV of a realtime run, until interrupted or lost (FirmwareLost).

    The pre-roll runs as fast as the firmware answers, up to the UAV's start (its bring-up
    READY); then ``start_pacer()`` (the launcher's clock: this process says it is ready and
    waits for the origin) paces every next frame to the wall clock: a frame of mission time
    T is answered once the clock reaches T. A UAV that joins when the clock already runs
    (``now_pacer``, the clock given at once) is paced from its boot. From READY on, the
    firmware's MAVLink and the router's (``router_link``) are relayed both ways."""
    fw.start()
    pacer = now_pacer
    frame_s = fw.config.tick_s * fw.frame_ticks
    while True:
        t_next = fw.boot_t_s + fw.physics.firmware_time_s + frame_s   # the mission time the answer will give
        if pacer is None and fw.bringup.ready:
            pacer = start_pacer()
        if pacer is not None:
            while True:
                lag = t_next - pacer.now()
                if lag <= 0.0:
                    break
                _relay(fw, router_link)
                time.sleep(min(lag / pacer.speedup, 0.002))
        fw.wait_frame()
        if not fw.attached:
            fw.bring_up(fw.boot_t_s + fw.physics.firmware_time_s)
            if fw.bringup.ready:
                fw.attached = True
                say(f"UAV {fw.uav}: ArduPlane armed, in LOITER, flying our {fw.fdm.airframe.name}; "
                    f"its MAVLink now goes to the router")
        else:
            _relay(fw, router_link)
        fw.answer()


def _relay(fw: FirmwareUav, router_link) -> None:
    if not fw.attached:
        return
    frames = fw.link.recv_all()
    if frames:
        router_link.send(frames)
    back = router_link.recv_all()
    if back:
        fw.link.send(back)
