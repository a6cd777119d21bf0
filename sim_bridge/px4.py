"""The real PX4 SITL (its SIH fixed-wing) as a component of ours: found, started in a network
namespace of its own, reached over a loopback UDP port, stopped.

PX4 SITL is a third-party executable (``bin/px4`` with its start-up scripts in ``etc/``, of a
``px4_sitl_default`` build); the project never copies it. It is found by ``--px4 DIR`` or the
``DISOMP_PX4`` environment variable (:func:`find_px4`, one line saying what to set otherwise).

PX4 binds its MAVLink UDP ports on every interface and sends its ground-station link to port
14550, so each instance (:class:`Px4Process`) runs in a private network namespace
(``unshare -n``, or ``-rn`` when not root; only its loopback up) and a working folder of its own, fresh for the run
(it writes ``parameters.bson``, ``dataman`` and ``eeprom/`` there; logging is off). Two small
relays carry its ground-station link out, datagram for datagram, through a pair of Unix
datagram sockets in that folder (the one thing both namespaces see): inside, one stands at
127.0.0.1:14550 of the namespace; outside, a thread of ours sends what PX4 says to
``udpin:127.0.0.1:PORT`` of the caller's choice and hands back whatever answers it. So a client
reaches PX4 as it reaches ArduPlane SITL, and nothing of PX4 is reachable from anywhere else.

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
import threading
from dataclasses import dataclass, field
from pathlib import Path

from disomp_mav.scenario import ScenarioError

from .children import die_with_parent

__all__ = ["Px4Error", "Px4Process", "ENV", "find_px4", "free_instance", "unshare_argv", "GCS_PORT"]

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
    _proc: subprocess.Popen | None = field(default=None, repr=False)
    _relay: "_HostRelay | None" = field(default=None, repr=False)

    @property
    def sysid(self) -> int:
        return self.instance + 1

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
        (w / "rc" / "px4-rc.params").write_text(
            f"param set SIH_LOC_LAT0 {round(lat * 1e7)}\nparam set SIH_LOC_LON0 {round(lon * 1e7)}\n"
            f"param set SIH_LOC_H0 {alt:.2f}\nparam set SDLOG_MODE -1\n")
        env = dict(os.environ, PATH=f"{w / 'rc'}:{w / 'bin'}:{os.environ.get('PATH', '')}",
                   PX4_SIM_SPEED_FACTOR=f"{self.speed_factor:g}", PX4_SYS_AUTOSTART=str(AIRFRAME),
                   PX4_SIMULATOR="sihsim", PX4_SIM_MODEL="sihsim_airplane")
        return env

    def start(self) -> None:
        env = self._prepare()
        inner, outer = self.workdir / "ns.sock", self.workdir / "host.sock"
        self._relay = _HostRelay(outer, inner, self.port)
        argv = [*unshare_argv(), "--", sys.executable, "-m", "sim_bridge.px4", str(self.px4_dir), str(self.workdir),
                str(self.instance), str(inner), str(outer)]
        log = open(self.workdir / "px4.log", "wb")
        try:
            self._proc = subprocess.Popen(argv, cwd=self.workdir, env=env, stdin=subprocess.DEVNULL, stdout=log,
                                          stderr=subprocess.STDOUT, start_new_session=True, preexec_fn=die_with_parent)
        except OSError as exc:
            self._relay.close()
            raise Px4Error(f"PX4 sysid {self.sysid}: could not start unshare: {exc.strerror}") from None
        finally:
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
        if self._relay is not None:
            self._relay.close()
            self._relay = None


class _HostRelay:
    """Outside the namespace: datagrams from the Unix socket ``mine`` go to 127.0.0.1:``port``
    (from one UDP socket of ours), and what answers that socket goes to ``theirs``."""

    def __init__(self, mine: Path, theirs: Path, port: int):
        for p in (mine, theirs):
            p.unlink(missing_ok=True)
        self._unix = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._unix.bind(str(mine))
        self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._udp.bind(("127.0.0.1", 0))
        self._theirs, self._to = str(theirs), ("127.0.0.1", port)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"px4-relay-{port}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._unix, self._udp], [], [], 0.2)
            for s in ready:
                try:
                    data = s.recv(65536)
                    if s is self._unix:
                        self._udp.sendto(data, self._to)
                    else:
                        self._unix.sendto(data, self._theirs)
                except OSError:
                    pass  # nobody on the other side yet, or it is gone: that datagram is lost, as UDP's would be

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._unix.close()
        self._udp.close()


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


def _namespace_main(px4_dir: str, workdir: str, instance: str, mine: str, theirs: str) -> int:  # pragma: no cover
    """Inside the namespace: loopback up, PX4 started, its ground-station link relayed to the
    Unix socket ``theirs`` (and back from ``mine``); PX4 stopped when this is."""
    _loopback_up()
    Path(mine).unlink(missing_ok=True)
    unix = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    unix.bind(mine)
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", GCS_PORT))
    px4_port = ("127.0.0.1", 18570 + int(instance))
    proc = subprocess.Popen([str(Path(px4_dir) / "bin" / "px4"), "-i", instance, "-d", "-w", workdir,
                             str(Path(px4_dir) / "etc")], cwd=workdir, stdin=subprocess.DEVNULL,
                            preexec_fn=die_with_parent)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        while not stop and proc.poll() is None:
            ready, _, _ = select.select([unix, udp], [], [], 0.2)
            for s in ready:
                try:
                    data, addr = s.recvfrom(65536)
                    if s is udp:
                        unix.sendto(data, theirs)
                    else:
                        udp.sendto(data, px4_port)
                except OSError:
                    pass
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
