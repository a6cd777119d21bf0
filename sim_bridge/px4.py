"""The real PX4 SITL (its SIH fixed-wing) as a component of ours: found, started in a network
namespace of its own, reached over a loopback UDP port, stopped.

PX4 SITL is a third-party executable (``bin/px4`` with its start-up scripts in ``etc/``, of a
``px4_sitl_default`` build); the project never copies it. It is found by ``--px4 DIR`` or the
``DISOMP_PX4`` environment variable (:func:`find_px4`, one line saying what to set otherwise).

PX4 binds its MAVLink UDP ports on every interface and sends its ground-station link to port
14550, so each instance (:class:`Px4Process`) runs in a private network namespace
(``unshare -n``, or ``-rn`` when not root; only its loopback up) and a working folder of its own, fresh for the run
(it writes ``parameters.bson``, ``dataman`` and ``eeprom/`` there; logging is off unless its
``params`` set SDLOG_MODE, and its MAV_SYS_ID is ``instance + 1`` unless given). Its
ground-station link is carried out, datagram for datagram, by the namespace's first process
itself: it holds a socket at 127.0.0.1:14550 of the namespace, where PX4 sends, and a UDP
socket the caller made in its own namespace (inherited; a socket stays in the namespace it
was made in), from which it sends what PX4 says to ``udpin:127.0.0.1:PORT`` of the caller's
choice, and takes back whatever answers it. So a client reaches PX4 as it reaches ArduPlane
SITL, nothing of PX4 is reachable from anywhere else, and no thread of the caller's (which
a busy interpreter would hold back) stands in the way.

The ``px4-*`` command links PX4's start-up scripts call are made in the working folder
(symbolic links to ``bin/px4``), and ``px4-rc.params`` there sets where SIH starts
(``SIH_LOC_LAT0``/``LON0`` in 1e-7 degrees, ``SIH_LOC_H0`` in metres). An instance is stopped by
SIGTERM to its namespace's process group and, a moment later, SIGKILL; it dies with the
process that started it.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import struct
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from disomp_mav.scenario import ScenarioError

from .children import die_with_parent, stops_held

__all__ = ["Px4Error", "Px4Process", "Px4Bringup", "Px4Airborne", "ENV", "find_px4", "free_instance", "unshare_argv",
           "GCS_PORT", "launch_px4_fleet", "stop_px4_fleet", "px4_mode"]

ENV = "DISOMP_PX4"
GCS_PORT = 14550             # where PX4's ground-station link sends, inside its namespace
AIRFRAME = 10041             # sihsim_airplane
STOP_GRACE_S = 1.0


class Px4Error(ScenarioError):
    """PX4 could not be found, started or kept running (one line)."""


def find_px4(path: str | os.PathLike | None = None, flag: str = "--px4") -> Path:
    """The PX4 SITL folder (``bin/px4`` and ``etc/``): ``path``, else ``$DISOMP_PX4``; one line
    if neither names one."""
    given = path if path is not None else os.environ.get(ENV)
    if not given:
        raise Px4Error(f"no PX4 SITL: give {flag} DIR or set {ENV} to the folder holding bin/px4 and etc/ "
                       "(a px4_sitl_default build)")
    d = Path(given).expanduser().resolve()
    exe = d / "bin" / "px4"
    if not (exe.is_file() and os.access(exe, os.X_OK) and (d / "etc" / "init.d-posix" / "rcS").is_file()):
        raise Px4Error(f"{given}: not a PX4 SITL folder (expected an executable bin/px4 and etc/init.d-posix/rcS)")
    return d


def unshare_argv() -> list[str]:
    """The command that runs the rest in a new network namespace: ``unshare -n`` as root, else
    ``unshare -rn`` (in a user namespace of its own, where the kernel allows them)."""
    return ["unshare", "-n"] if os.geteuid() == 0 else ["unshare", "-rn"]


def free_instance(first: int = 0) -> int:
    """An instance number no PX4 of this machine holds: PX4 keeps ``/tmp/px4_lock-N`` while
    instance N runs (outside any network namespace: two at once need two numbers) and refuses
    to start beside it; the ``/tmp/px4-sock-N`` it leaves behind does not stop it."""
    n = first
    while Path(f"/tmp/px4_lock-{n}").exists():
        n += 1
    return n


@dataclass
class Px4Process:
    """One PX4 SITL instance on SIH, in its own namespace and ``workdir``, its ground-station
    link relayed to ``udpin:127.0.0.1:port``. ``instance`` gives the sysid (``instance + 1``)."""

    px4_dir: Path
    workdir: Path
    port: int
    home: tuple[float, float, float]          # lat, lon (deg), ground altitude AMSL (m)
    instance: int = 0
    speed_factor: float = 1.0
    sysid_override: int | None = None         # MAV_SYS_ID (default: instance + 1, as PX4 sets it)
    params: dict[str, float] = field(default_factory=dict)   # set at start, after the airframe's
    _proc: subprocess.Popen | None = field(default=None, repr=False)

    @property
    def sysid(self) -> int:
        return self.sysid_override if self.sysid_override is not None else self.instance + 1

    @property
    def url(self) -> str:
        return f"udpin:127.0.0.1:{self.port}"

    def _prepare(self) -> dict:
        w = self.workdir
        (w / "bin").mkdir(parents=True, exist_ok=True)
        (w / "rc").mkdir(exist_ok=True)
        for f in (self.px4_dir / "bin").iterdir():
            if f.name.startswith("px4-") and not f.name.endswith(".sh") and not (w / "bin" / f.name).exists():
                (w / "bin" / f.name).symlink_to(self.px4_dir / "bin" / "px4")
        lat, lon, alt = self.home
        values = {"SIH_LOC_LAT0": round(lat * 1e7), "SIH_LOC_LON0": round(lon * 1e7), "SIH_LOC_H0": f"{alt:.2f}",
                  "SDLOG_MODE": -1, **({"MAV_SYS_ID": self.sysid} if self.sysid_override is not None else {}),
                  **self.params}
        (w / "rc" / "px4-rc.params").write_text("".join(f"param set {k} {v}\n" for k, v in values.items()))
        env = dict(os.environ, PATH=f"{w / 'rc'}:{w / 'bin'}:{os.environ.get('PATH', '')}",
                   PX4_SIM_SPEED_FACTOR=f"{self.speed_factor:g}", PX4_SYS_AUTOSTART=str(AIRFRAME),
                   PX4_SIMULATOR="sihsim", PX4_SIM_MODEL="sihsim_airplane")
        return env

    def start(self) -> None:
        env = self._prepare()
        theirs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # in our namespace, used from inside theirs
        theirs.bind(("127.0.0.1", 0))
        argv = [*unshare_argv(), "--", sys.executable, "-m", "sim_bridge.px4", str(self.px4_dir), str(self.workdir),
                str(self.instance), str(theirs.fileno()), str(self.port)]
        log = open(self.workdir / "px4.log", "wb")
        try:
            with stops_held():
                self._proc = subprocess.Popen(argv, cwd=self.workdir, env=env, stdin=subprocess.DEVNULL, stdout=log,
                                              stderr=subprocess.STDOUT, start_new_session=True,
                                              preexec_fn=die_with_parent, pass_fds=(theirs.fileno(),))
        except OSError as exc:
            raise Px4Error(f"PX4 sysid {self.sysid}: could not start unshare: {exc.strerror}") from None
        finally:
            theirs.close()
            log.close()

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def last_words(self) -> str:
        try:
            lines = (self.workdir / "px4.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return ""
        return lines[-1][:200] if lines else ""

    def stop(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                try:
                    os.killpg(self._proc.pid, sig)
                except ProcessLookupError:
                    break
                try:
                    self._proc.wait(timeout=STOP_GRACE_S)
                    break
                except subprocess.TimeoutExpired:
                    continue
            if self._proc.poll() is None:
                self._proc.wait(timeout=5.0)


# ---------------------------------------------------------------------------- up and flying

_PX4_TAKEOFF = (4, 2)     # AUTO.TAKEOFF: (main, sub) of PX4's custom mode
_PX4_LOITER = (4, 3)      # AUTO.LOITER, which QGroundControl calls Hold


def px4_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 HEARTBEAT's custom mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


class Px4Bringup:
    """Gets one PX4 SIH airplane from boot to circling in Hold ``takeoff_alt_m`` above home, as
    a pilot would from a ground station: AUTO.TAKEOFF, then arm (PX4 refuses until its
    estimator is ready, about 35 s of its clock after boot: asked again every 2 s), its own
    runway take-off and Hold; then a DO_REPOSITION over home at that altitude (PX4 takes it
    with the change-mode flag, the altitude above sea level), until it is there. A core of
    ours (``receive``/``poll``, times the caller's clock); past ``timeout_s`` :attr:`error`
    says what it waited for."""

    def __init__(self, sysid: int, home: tuple[float, float, float], *, takeoff_alt_m: float = 100.0,
                 timeout_s: float = 300.0):
        from disomp_mav import dialect
        from disomp_mav.mavlink.framing import Framer
        from disomp_mav.mavlink.ids import MONITOR_SYSID

        self.sysid, self.home, self.takeoff_alt_m, self.timeout_s = sysid, home, takeoff_alt_m, timeout_s
        self.D = dialect.load()
        self.mav = self.D.MAVLink(None, srcSystem=MONITOR_SYSID, srcComponent=190)
        self._rx = self.D.MAVLink(None)
        self._framer = Framer()
        self.mode: tuple[int, int] | None = None
        self.armed = False
        self.rel_alt_m: float | None = None
        self.home_amsl_m: float | None = None
        self.phase = "boot"
        self.error: str | None = None
        self.texts: list[str] = []
        self._t0: float | None = None
        self._next = -1e18
        self._out: list[bytes] = []

    @property
    def ready(self) -> bool:
        return self.phase == "ready"

    def receive(self, link: str, data: bytes, now_s: float, datagram: bool = True) -> None:
        for fr in self._framer.feed(data, datagram=datagram):
            if fr.sysid != self.sysid or fr.compid != 1 or fr.msgid not in (0, 33, 253):
                continue
            try:
                msg = self._rx.decode(bytearray(fr.raw))
            except self.D.MAVError:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                self.mode, self.armed = px4_mode(msg.custom_mode), bool(msg.base_mode & 128)
            elif kind == "GLOBAL_POSITION_INT" and (msg.lat or msg.lon):
                self.rel_alt_m = msg.relative_alt / 1000.0
                self.home_amsl_m = (msg.alt - msg.relative_alt) / 1000.0
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text)

    def _command(self, command: int, *p: float) -> None:
        p = list(p) + [0.0] * (7 - len(p))
        self._out.append(self.mav.command_long_encode(self.sysid, 1, command, 0, *p).pack(self.mav))

    def poll(self, now_s: float):
        from disomp_mav.mavlink.core import Outgoing

        D = self.D
        if self._t0 is None:
            self._t0 = now_s
        if self.phase in ("ready", "failed"):
            return self._flush(Outgoing)
        if now_s - self._t0 > self.timeout_s:
            self.phase, self.error = "failed", (f"PX4 sysid {self.sysid}: not flying after {self.timeout_s:g} s waiting for "
                                                f"{self._waiting_for()}" + (f"; it last said: {self.texts[-1]}" if self.texts else ""))
            return self._flush(Outgoing)
        if now_s < self._next:
            return self._flush(Outgoing)
        self._next = now_s + 2.0
        self._out.append(self.mav.heartbeat_encode(D.MAV_TYPE_GCS, D.MAV_AUTOPILOT_INVALID, 0, 0, D.MAV_STATE_ACTIVE).pack(self.mav))
        if self.phase == "boot" and self.mode is not None and self.home_amsl_m is not None:
            self.phase = "takeoff"
        if self.phase == "takeoff":
            if self.armed and self.mode == _PX4_LOITER:
                self.phase = "climb"
            elif self.mode != _PX4_TAKEOFF and not self.armed:
                self._command(D.MAV_CMD_DO_SET_MODE, 1.0, *map(float, _PX4_TAKEOFF))
            elif not self.armed:
                self._command(D.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        if self.phase == "climb":
            if self.rel_alt_m is not None and self.rel_alt_m >= self.takeoff_alt_m - 10.0 and self.mode == _PX4_LOITER:
                self.phase = "ready"
            else:
                lat, lon, _ = self.home
                self._out.append(self.mav.command_int_encode(
                    self.sysid, 1, D.MAV_FRAME_GLOBAL, D.MAV_CMD_DO_REPOSITION, 0, 0, -1.0,
                    float(D.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE), 0.0, float("nan"), int(round(lat * 1e7)),
                    int(round(lon * 1e7)), self.home_amsl_m + self.takeoff_alt_m).pack(self.mav))
        return self._flush(Outgoing)

    def _waiting_for(self) -> str:
        if self.phase == "boot":
            return "its first HEARTBEAT and position"
        if self.phase == "takeoff":
            return f"AUTO.TAKEOFF and arming (mode {self.mode}, armed {self.armed})"
        return f"the climb to {self.takeoff_alt_m:g} m in Hold (at {self.rel_alt_m} m, mode {self.mode})"

    def _flush(self, Outgoing):
        out, self._out = self._out, []
        return [Outgoing("mavlink", f) for f in out]


@dataclass
class Px4Airborne:
    """One PX4 of :func:`launch_px4_fleet`, circling in Hold above its home; a client listens
    at :attr:`url` (``disomp fly --connect N=URL``, QGroundControl, MAVProxy)."""

    uav: int
    process: Px4Process
    bringup: Px4Bringup

    @property
    def url(self) -> str:
        return self.process.url


def launch_px4_fleet(px4_dir: Path, homes: dict[int, tuple[float, float, float]], workdir: Path, *,
                     speed_factor: float = 5.0, params: dict[int, dict[str, float]] | None = None,
                     takeoff_alt_m: float = 100.0, timeout_wall_s: float = 180.0) -> list[Px4Airborne]:
    """PX4 SIH airplanes, one per ``homes`` entry (sysid -> lat, lon, ground altitude AMSL),
    each in ``workdir/uavN`` with MAV_SYS_ID N and ``params[N]``, taken off and circling in Hold
    ``takeoff_alt_m`` above home. On any failure every instance started is stopped and
    Px4Error says which and why, in one line."""
    import time

    from disomp_mav.mavlink.links import UdpLink
    from .arduplane import free_udp_port

    fleet: list[Px4Airborne] = []
    links: list[UdpLink] = []
    try:
        instance = 0
        for uav, home in sorted(homes.items()):
            instance = free_instance(instance)
            port = free_udp_port()
            proc = Px4Process(Path(px4_dir), Path(workdir) / f"uav{uav}", port, home, instance=instance,
                              speed_factor=speed_factor, sysid_override=uav, params=dict((params or {}).get(uav, {})))
            proc.workdir.mkdir(parents=True, exist_ok=True)
            links.append(UdpLink(proc.url))
            proc.start()
            fleet.append(Px4Airborne(uav, proc, Px4Bringup(uav, home, takeoff_alt_m=takeoff_alt_m,
                                                          timeout_s=timeout_wall_s * speed_factor)))
            instance += 1
        t0 = time.monotonic()
        while not all(a.bringup.ready for a in fleet):
            now = (time.monotonic() - t0) * speed_factor
            for a, link in zip(fleet, links):
                if not a.process.running:
                    raise Px4Error(f"UAV {a.uav}: PX4 ended at start; it last said: {a.process.last_words()} "
                                   f"(log: {a.process.workdir / 'px4.log'})")
                for data in link.recv_all():
                    a.bringup.receive("mavlink", data, now)
                link.send([o.data for o in a.bringup.poll(now)])
                if a.bringup.error:
                    raise Px4Error(f"UAV {a.uav}: {a.bringup.error} (log: {a.process.workdir / 'px4.log'})")
            time.sleep(0.01)
    except BaseException:
        stop_px4_fleet(fleet)
        raise
    finally:
        for link in links:
            link.close()
    return fleet


def stop_px4_fleet(fleet: list[Px4Airborne]) -> None:
    """Every instance stopped and waited for."""
    for a in fleet:
        a.process.stop()


def _loopback_up() -> None:  # pragma: no cover - runs inside the namespace
    """Bring ``lo`` up (SIOCGIFFLAGS / SIOCSIFFLAGS): a new namespace's loopback starts down."""
    import fcntl

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        req = struct.pack("16sH14s", b"lo", 0, b"")
        flags = struct.unpack("16sH14s", fcntl.ioctl(s, 0x8913, req))[1]
        fcntl.ioctl(s, 0x8914, struct.pack("16sH14s", b"lo", flags | 0x1, b""))  # IFF_UP
    finally:
        s.close()


def _namespace_main(px4_dir: str, workdir: str, instance: str, fd: str, port: str) -> int:  # pragma: no cover
    """Inside the namespace: loopback up, PX4 started, its ground-station link relayed to
    127.0.0.1:``port`` of the caller's namespace from the inherited socket ``fd`` (and back);
    PX4 stopped when this is."""
    _loopback_up()
    outside = socket.socket(fileno=int(fd))
    inside = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    inside.bind(("127.0.0.1", GCS_PORT))
    px4_port, client = ("127.0.0.1", 18570 + int(instance)), ("127.0.0.1", int(port))
    proc = subprocess.Popen([str(Path(px4_dir) / "bin" / "px4"), "-i", instance, "-d", "-w", workdir,
                             str(Path(px4_dir) / "etc")], cwd=workdir, stdin=subprocess.DEVNULL,
                            preexec_fn=die_with_parent)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        while not stop and proc.poll() is None:
            ready, _, _ = select.select([inside, outside], [], [], 0.2)
            for s in ready:
                try:
                    data = s.recv(65536)
                    if s is inside:
                        outside.sendto(data, client)
                    else:
                        inside.sendto(data, px4_port)
                except OSError:
                    pass  # nobody on the other side yet, or it is gone: that datagram is lost, as UDP's would be
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return 0 if stop else (proc.returncode or 1)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_namespace_main(*sys.argv[1:6]))
