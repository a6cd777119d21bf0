"""The real ArduPlane SITL as a component of ours: found, configured, started, brought up,
stopped.

ArduPlane SITL is a third-party executable (``build/sitl/bin/arduplane`` of an ArduPilot
build); the project never copies it. It is found by ``--arduplane PATH`` or the
``DISOMP_ARDUPLANE`` environment variable (:func:`find_arduplane`, which says in one line what
to set when neither names a runnable file).

Each instance (:class:`ArduPlaneProcess`) runs in a working folder of its own, fresh for the
run (it writes ``eeprom.bin`` and DataFlash logs under ``logs/`` there), with every serial port
either off or a UDP *client* of a port of ours on 127.0.0.1: nothing of it listens on a TCP
port or on another interface. Its physics is either its own built-in model (``--model
plane``: it takes off from a runway) or ours (``--model JSON``: our JSBSim airframe answers its
frames, :mod:`vehicles.json_physics`, and the firmware steps only when it is answered). It is
stopped with SIGTERM and, a moment later, SIGKILL (the JSON build does not end on SIGTERM
while it waits for physics), and it dies with the process that started it (the kernel's
parent-death signal), so none is left behind.

:class:`Bringup` is the MAVLink client (sans-IO, sysid ``MONITOR_SYSID``) that gets one
instance airborne: it waits for GPS and the EKF, then either arms an aircraft already flying
(air start on our physics: home set on the ground below the start point, LOITER at the
release time) or takes off (TAKEOFF, then LOITER above ``takeoff_alt_m``). ``params_text``
writes the run's parameter file on top of the airframe's own (``vehicles/airframes/NAME/
arduplane.parm``, the tuning, with the reason for each value).
"""

from __future__ import annotations

import math
import os
import signal
import struct
import subprocess
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

from disomp_mav.mavlink.core import Outgoing
from disomp_mav.mavlink.framing import Framer, pack
from disomp_mav.mavlink.ids import AUTOPILOT_COMPID, MONITOR_SYSID
from disomp_mav.scenario import ScenarioError

from .children import die_with_parent, stops_held

__all__ = ["ArduPlaneError", "ArduPlaneProcess", "Airborne", "Bringup", "BringupState", "ENV", "find_arduplane",
           "launch_fleet", "stop_fleet", "free_udp_port", "plane_defaults",
           "airframe_params", "params_text"]

ENV = "DISOMP_ARDUPLANE"
STOP_GRACE_S = 0.5          # wall seconds between SIGTERM and SIGKILL
_AIRFRAMES = Path(__file__).resolve().parent.parent / "vehicles" / "airframes"


class ArduPlaneError(ScenarioError):
    """ArduPlane could not be found, started or kept running (one line, naming the UAV)."""


def find_arduplane(path: str | os.PathLike | None = None, flag: str = "--arduplane") -> Path:
    """The ArduPlane SITL executable: ``path``, else ``$DISOMP_ARDUPLANE``; one line if it is
    not set, missing, not a file or not executable."""
    given = str(path) if path else os.environ.get(ENV, "")
    source = flag if path else ENV
    if not given:
        raise ArduPlaneError(f"no ArduPlane SITL executable: set {ENV}=PATH or give {flag} PATH "
                             "(ArduPilot's ./waf plane builds build/sitl/bin/arduplane)")
    p = Path(given).expanduser()
    if not p.exists():
        raise ArduPlaneError(f"{source}: {p}: no such file")
    if not p.is_file():
        raise ArduPlaneError(f"{source}: {p}: not a file")
    if not os.access(p, os.X_OK):
        raise ArduPlaneError(f"{source}: {p}: not executable")
    return p.resolve()


def plane_defaults(binary: Path) -> tuple[Path, ...]:
    """ArduPilot's defaults for its built-in ``plane`` model: ``plane.parm`` beside the
    executable, or in the ArduPilot tree it was built in (``build/sitl/bin/arduplane`` ->
    ``Tools/autotest/models/plane.parm``); none if neither is there."""
    b = Path(binary).resolve()
    for p in (b.parent / "plane.parm", b.parents[3] / "Tools" / "autotest" / "models" / "plane.parm"
              if len(b.parents) > 3 else None):
        if p is not None and p.is_file():
            return (p,)
    return ()


def airframe_params(airframe: str) -> Path:
    """The project's ArduPlane parameter file for one of our airframes."""
    p = _AIRFRAMES / airframe / "arduplane.parm"
    if not p.is_file():
        raise ArduPlaneError(f"airframe {airframe!r} has no ArduPlane parameter file ({p.name})")
    return p


def params_text(values: dict[str, float], comment: str = "") -> str:
    """A parameter file (``NAME VALUE`` per line, as ``--defaults`` reads it)."""
    lines = [f"# {line}" for line in comment.splitlines()]
    for name, v in values.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise ArduPlaneError(f"parameter {name}: {v!r} is not a finite number")
        lines.append(f"{name} {v:.7g}")
    return "\n".join(lines) + "\n"


@dataclass
class ArduPlaneProcess:
    """One ArduPlane SITL instance (see the module docstring)."""

    binary: Path
    workdir: Path
    sysid: int
    instance: int
    home: tuple[float, float, float, float]   # lat, lon, alt AMSL (m), heading (compass deg)
    defaults: tuple[Path, ...]
    serial: tuple[str | None, ...] = ()      # SERIALn: a UDP port of ours on 127.0.0.1, or None (off)
    model: str = "plane"                      # "plane" (its own physics) or "JSON"
    physics_port: int | None = None           # JSON: where its servo packets go
    speedup: float = 1.0
    start_time_s: float | None = None         # its UTC at boot (UNIX seconds); default: the wall clock
    name: str = ""
    popen: subprocess.Popen | None = None
    log: Path = field(init=False)

    def __post_init__(self):
        self.workdir = Path(self.workdir).resolve()  # it runs there: every path it is given must not depend on it
        self.log = self.workdir / "arduplane.log"
        self.name = self.name or f"UAV {self.sysid}"

    def argv(self) -> list[str]:
        lat, lon, alt, hdg = self.home
        model = "JSON:127.0.0.1" if self.model == "JSON" else self.model
        a = [str(self.binary), "--model", model, "--speedup", f"{self.speedup:g}", "-w",
             "--defaults", ",".join(str(Path(p).resolve()) for p in self.defaults), "--sim-address=127.0.0.1",
             "--home", f"{lat:.8f},{lon:.8f},{alt:.2f},{hdg:.1f}", "--sysid", str(self.sysid), "-I", str(self.instance)]
        for n in range(3):  # SERIAL0-2 are TCP servers on every interface unless told otherwise
            port = self.serial[n] if n < len(self.serial) else None
            a += [f"--serial{n}", f"udpclient:127.0.0.1:{port}" if port else "none"]
        if self.physics_port is not None:
            a += ["--sim-port-out", str(self.physics_port)]
        if self.start_time_s is not None:
            a += ["--start-time", str(int(self.start_time_s))]
        return a

    def start(self) -> None:
        self.workdir.mkdir(parents=True, exist_ok=True)
        with self.log.open("w", encoding="utf-8") as fh:
            try:
                with stops_held():
                    self.popen = subprocess.Popen(self.argv(), cwd=self.workdir, stdout=fh, stderr=subprocess.STDOUT,
                                                  stdin=subprocess.DEVNULL, start_new_session=True,
                                                  preexec_fn=die_with_parent)
            except OSError as exc:
                raise ArduPlaneError(f"{self.name}: ArduPlane {self.binary} did not start: {exc.strerror or exc}") from None

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    @property
    def pid(self) -> int | None:
        return None if self.popen is None else self.popen.pid

    @property
    def killed(self) -> bool:
        """It ended by a signal (its last words are then only what it said before)."""
        return self.popen is not None and (self.popen.poll() or 0) < 0

    def last_words(self) -> str:
        """The last line it printed, for a one-line error."""
        try:
            lines = [ln.strip() for ln in self.log.read_text(errors="replace").splitlines() if ln.strip()]
        except OSError:
            return ""
        return lines[-1][:160] if lines else ""

    def ended(self) -> str:
        """Why it is no longer running, in words: 'exit code N' or 'killed by SIGNAME'."""
        rc = None if self.popen is None else self.popen.poll()
        if rc is None:
            return "still running"
        if rc < 0:
            try:
                return f"killed by {signal.Signals(-rc).name}"
            except ValueError:
                return f"killed by signal {-rc}"
        return f"exit code {rc}"

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after ``STOP_GRACE_S``; waits for it."""
        p = self.popen
        if p is None or p.poll() is not None:
            return
        for sig, wait_s in ((signal.SIGTERM, STOP_GRACE_S), (signal.SIGKILL, 5.0)):
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                break
            try:
                p.wait(timeout=wait_s)
                break
            except subprocess.TimeoutExpired:
                continue


# ---------------------------------------------------------------------------- bring-up

class BringupState(str, Enum):
    BOOT = "boot"          # waiting for its heartbeat, GPS and EKF
    ARM = "arm"            # arming (air start: flying already; take-off: in TAKEOFF)
    HOME = "home"          # setting home on the ground below the start point
    WAIT = "wait"          # air start: armed, home set, until the release time
    MODE = "mode"          # asking for LOITER (air start) or TAKEOFF (take-off)
    CLIMB = "climb"        # take-off: climbing to takeoff_alt_m
    READY = "ready"        # in LOITER, flying: hand it over
    FAILED = "failed"


# Transitions of the two ways up, as a table: (state, event) -> next state.
_AIR, _TAKEOFF = "air", "takeoff"
_NEXT = {
    _AIR: {BringupState.BOOT: BringupState.ARM, BringupState.ARM: BringupState.HOME,
           BringupState.HOME: BringupState.WAIT, BringupState.WAIT: BringupState.MODE,
           BringupState.MODE: BringupState.READY},
    _TAKEOFF: {BringupState.BOOT: BringupState.MODE, BringupState.MODE: BringupState.ARM,
               BringupState.ARM: BringupState.CLIMB, BringupState.CLIMB: BringupState.READY},
}

_LOITER, _TAKEOFF_MODE = 12, 13
_EKF_NEEDS = 0x01 | 0x02 | 0x04 | 0x10 | 0x20   # attitude, horizontal and vertical velocity, absolute position
_EKF_BAD = 0x80 | 0x400                          # constant-position mode, uninitialised
_HEARTBEAT = struct.Struct("<IBBBBB")
_ARM_FORCE = 2989.0                              # COMPONENT_ARM_DISARM param2: skip the pre-arm checks


class Bringup:
    """Gets one ArduPlane from boot to flying in LOITER (see the module docstring).

    ``how``: ``"air"`` (our physics holds it in the air; :attr:`state` READY once it is in
    LOITER at ``release_t_s`` or later, which is when the driver hands the controls over) or
    ``"takeoff"`` (its own physics; READY once it has climbed to ``takeoff_alt_m`` above home
    and is in LOITER). Times are the driver's clock; a phase that takes longer than
    ``timeout_s`` ends in FAILED with :attr:`error` saying what it waited for.
    """

    def __init__(self, sysid: int, how: str, home: tuple[float, float, float], *, release_t_s: float = 0.0,
                 takeoff_alt_m: float = 100.0, timeout_s: float = 120.0, name: str = ""):
        from disomp_mav import dialect

        if how not in _NEXT:
            raise ValueError(f"how: 'air' or 'takeoff', not {how!r}")
        self.sysid = sysid
        self.how = how
        self.home = home
        self.release_t_s = release_t_s
        self.takeoff_alt_m = takeoff_alt_m
        self.timeout_s = timeout_s
        self.name = name or f"UAV {sysid}"
        self.D = dialect.load()
        self.mav = self.D.MAVLink(None, srcSystem=MONITOR_SYSID, srcComponent=190)
        self._rx = self.D.MAVLink(None)
        self._framer = Framer()
        self.state = BringupState.BOOT
        self.error: str | None = None
        self.texts: list[tuple[float, str]] = []   # its STATUSTEXT, with the time
        self.mode: int | None = None
        self.armed = False
        self.ekf_flags = 0
        self.gps_fix = 0
        self.rel_alt_m: float | None = None
        self.heard = False
        self._since: float | None = None
        self._next_send = -math.inf
        self._next_heartbeat = -math.inf
        self._acked: set[int] = set()
        self._out: list[bytes] = []

    @property
    def ready(self) -> bool:
        return self.state is BringupState.READY

    @property
    def failed(self) -> bool:
        return self.state is BringupState.FAILED

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        for fr in self._framer.feed(data, datagram=datagram):
            if fr.sysid != self.sysid or fr.compid != AUTOPILOT_COMPID:
                continue
            if fr.msgid == 0:
                custom, _, _, base, _, _ = _HEARTBEAT.unpack(fr.payload.ljust(_HEARTBEAT.size, b"\0"))
                self.heard, self.mode, self.armed = True, custom, bool(base & 128)
                continue
            if fr.msgid not in (24, 33, 77, 193, 253):
                continue
            try:
                msg = self._rx.decode(bytearray(fr.raw))
            except self.D.MAVError:
                continue
            kind = msg.get_type()
            if kind == "EKF_STATUS_REPORT":
                self.ekf_flags = msg.flags
            elif kind == "GPS_RAW_INT":
                self.gps_fix = msg.fix_type
            elif kind == "GLOBAL_POSITION_INT":
                self.rel_alt_m = msg.relative_alt / 1000.0
            elif kind == "COMMAND_ACK" and msg.result == self.D.MAV_RESULT_ACCEPTED:
                self._acked.add(msg.command)
            elif kind == "STATUSTEXT":
                self.texts.append((now_s, msg.text))

    def _send(self, msg) -> None:
        self._out.append(pack(msg, self.mav))

    def _command(self, command: int, *p: float) -> None:
        p = list(p) + [0.0] * (7 - len(p))
        self._acked.discard(command)
        self._send(self.mav.command_long_encode(self.sysid, AUTOPILOT_COMPID, command, 0, *p))

    def _advance(self, now_s: float) -> None:
        self.state = _NEXT[self.how][self.state]
        self._since = now_s
        self._next_send = -math.inf

    def _ekf_ready(self) -> bool:
        return (self.gps_fix >= 3 and self.ekf_flags & _EKF_NEEDS == _EKF_NEEDS
                and not self.ekf_flags & _EKF_BAD)

    def _waiting_for(self) -> str:
        s = self.state
        if s is BringupState.BOOT:
            if not self.heard:
                return "its first HEARTBEAT"
            return f"GPS and EKF (GPS fix {self.gps_fix}, EKF flags {self.ekf_flags:#x})"
        if s is BringupState.ARM:
            return "arming"
        if s is BringupState.HOME:
            return "DO_SET_HOME to be accepted"
        if s is BringupState.MODE:
            return f"mode {_LOITER if self.how == _AIR else _TAKEOFF_MODE} (it is in {self.mode})"
        if s is BringupState.CLIMB:
            return f"the climb to {self.takeoff_alt_m:g} m (at {self.rel_alt_m} m)"
        return s.value

    def poll(self, now_s: float) -> list[Outgoing]:
        D = self.D
        if self._since is None:
            self._since = now_s
        if now_s >= self._next_heartbeat:
            self._next_heartbeat = now_s + 1.0
            self._send(self.mav.heartbeat_encode(D.MAV_TYPE_GCS, D.MAV_AUTOPILOT_INVALID, 0, 0, D.MAV_STATE_ACTIVE))
        s = self.state
        if s in (BringupState.READY, BringupState.FAILED):
            return self._flush()
        if s is not BringupState.WAIT and now_s - self._since > self.timeout_s:
            self.state = BringupState.FAILED
            self.error = f"{self.name}: ArduPlane not ready after {self.timeout_s:g} s waiting for {self._waiting_for()}"
            return self._flush()
        resend = now_s >= self._next_send
        if resend:
            self._next_send = now_s + 1.0
        if s is BringupState.BOOT:
            if resend:  # the telemetry the bring-up reads, at 2 Hz (ArduPlane sends 1 Hz until asked)
                for msgid in (24, 33, 193):
                    self._command(D.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 5e5)
            if self.heard and self._ekf_ready():
                self._advance(now_s)
        elif s is BringupState.ARM:
            if self.armed:
                self._advance(now_s)
            elif resend:
                self._command(D.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, _ARM_FORCE)
        elif s is BringupState.HOME:
            if D.MAV_CMD_DO_SET_HOME in self._acked:
                self._advance(now_s)
            elif resend:
                lat, lon, alt = self.home
                self._acked.discard(D.MAV_CMD_DO_SET_HOME)
                self._send(self.mav.command_int_encode(self.sysid, AUTOPILOT_COMPID, D.MAV_FRAME_GLOBAL,
                                                       D.MAV_CMD_DO_SET_HOME, 0, 0, 0.0, 0.0, 0.0, 0.0,
                                                       int(round(lat * 1e7)), int(round(lon * 1e7)), float(alt)))
        elif s is BringupState.WAIT:
            if now_s >= self.release_t_s:
                self._advance(now_s)
                return self.poll(now_s)
        elif s is BringupState.MODE:
            want = _LOITER if self.how == _AIR else _TAKEOFF_MODE
            if self.mode == want:
                self._advance(now_s)
            elif resend:
                self._command(D.MAV_CMD_DO_SET_MODE, 1.0, float(want))
        elif s is BringupState.CLIMB:
            if self.rel_alt_m is not None and self.rel_alt_m >= self.takeoff_alt_m - 10.0:
                if self.mode == _LOITER:
                    self._advance(now_s)
                elif resend:
                    self._command(D.MAV_CMD_DO_SET_MODE, 1.0, float(_LOITER))
        return self._flush()

    def _flush(self) -> list[Outgoing]:
        out, self._out = self._out, []
        return [Outgoing("mavlink", f) for f in out]



# ---------------------------------------------------------------------------- a flying fleet

@dataclass
class Airborne:
    """One ArduPlane of :func:`launch_fleet`, in LOITER above its home: its SERIAL0 sends
    to ``port`` on 127.0.0.1, where a client (``disomp fly --connect N=udpin:...``, MAVProxy
    ``--master udpin:...``) listens."""

    uav: int
    process: ArduPlaneProcess
    port: int
    bringup: Bringup

    @property
    def url(self) -> str:
        return f"udpin:127.0.0.1:{self.port}"


def free_udp_port() -> int:
    """A UDP port of 127.0.0.1 that nothing holds now."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def launch_fleet(binary: Path, homes: dict[int, tuple[float, float, float, float]], workdir: Path, *,
                 speedup: float = 10.0, params: dict[int, dict[str, float]] | None = None,
                 takeoff_alt_m: float = 100.0, timeout_wall_s: float = 120.0, defaults: tuple[Path, ...] = ()
                 ) -> list[Airborne]:
    """ArduPlanes on their built-in ``plane`` model, one per ``homes`` entry (sysid -> lat, lon,
    alt AMSL, runway heading), each in ``workdir/uavN``, taken off and in LOITER above
    ``takeoff_alt_m``. ``defaults``: parameter files loaded first (ArduPilot's ``plane.parm``
    for the model, say); ``params[sysid]`` on top of them. Their SERIAL1 is the bring-up
    client's, closed once they fly; SERIAL0 is left for the user. On any failure every
    instance started is stopped and ArduPlaneError says which UAV and why, in one line."""
    import socket
    import time

    from disomp_mav.mavlink.links import UdpLink

    fleet: list[Airborne] = []
    links: list[UdpLink] = []
    try:
        for k, (uav, home) in enumerate(sorted(homes.items())):
            d = Path(workdir) / f"uav{uav}"
            d.mkdir(parents=True, exist_ok=True)
            extra = {"TKOFF_ALT": takeoff_alt_m, "THR_FAILSAFE": 0, **((params or {}).get(uav, {}))}
            run_parm = d / "run.parm"
            run_parm.write_text(params_text(extra, "this fleet's values"))
            link = UdpLink("udpin:127.0.0.1:0")
            links.append(link)
            port = free_udp_port()
            proc = ArduPlaneProcess(binary, d, uav, k, home, tuple(defaults) + (run_parm,),
                                    serial=(port, link.local_port), model="plane", speedup=speedup)
            proc.start()
            up = Bringup(uav, "takeoff", home[:3], takeoff_alt_m=takeoff_alt_m, timeout_s=timeout_wall_s * speedup)
            fleet.append(Airborne(uav, proc, port, up))
        t0 = time.monotonic()
        while not all(a.bringup.ready for a in fleet):
            t = time.monotonic() - t0
            if t > timeout_wall_s:
                late = next(a for a in fleet if not a.bringup.ready)
                raise ArduPlaneError(f"UAV {late.uav}: ArduPlane not flying after {timeout_wall_s:g} s "
                                     f"(log: {late.process.log})")
            for a, link in zip(fleet, links):
                if not a.process.running:
                    raise ArduPlaneError(f"UAV {a.uav}: ArduPlane ended at start ({a.process.ended()})"
                                         + (f"; it last said: {a.process.last_words()}" if a.process.last_words() else "")
                                         + f" (log: {a.process.log})")
                now = t * speedup
                for data in link.recv_all():
                    a.bringup.receive("mavlink", data, now)
                link.send([o.data for o in a.bringup.poll(now)])
                if a.bringup.failed:
                    raise ArduPlaneError(f"{a.bringup.error} (log: {a.process.log})")
            time.sleep(0.01)
    except BaseException:
        stop_fleet(fleet)
        raise
    finally:
        for link in links:
            try:
                link.close()
            except socket.error:
                pass
    return fleet


def stop_fleet(fleet: list[Airborne]) -> None:
    """Every instance stopped and waited for."""
    for a in fleet:
        a.process.stop()
