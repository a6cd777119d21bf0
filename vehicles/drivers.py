"""Drivers for a vehicle: a UDP link, and the lockstep and realtime clocks.

The vehicle and its MAVLink face know no sockets and no clock (DESIGN.md section 3); these
loops feed them. ``lockstep`` advances virtual time as fast as the CPU allows; ``realtime``
paces virtual time to the wall clock times ``speedup`` and says so when it falls behind.
"""

from __future__ import annotations

import socket
import sys
import time
from dataclasses import dataclass

from .mavlink_face import VehicleMavlink
from .vehicle import Vehicle

__all__ = ["UdpLink", "parse_url", "run_lockstep", "run_realtime", "UrlError"]


class UrlError(ValueError):
    """A connection address that cannot be used."""


@dataclass(frozen=True)
class _Url:
    mode: str  # "udpin" (wait for a client) or "udpout" (send to a fixed address)
    host: str
    port: int


def parse_url(url: str) -> _Url:
    """A pymavlink-style address: ``udpout:HOST:PORT`` or ``udpin:HOST:PORT``."""
    try:
        mode, host, port = url.split(":")
        port_n = int(port)
    except ValueError:
        raise UrlError(f"{url}: expected udpin:HOST:PORT or udpout:HOST:PORT") from None
    if mode not in ("udpin", "udpout"):
        raise UrlError(f"{url}: unknown link type {mode!r} (udpin or udpout)")
    if not 0 < port_n < 65536:
        raise UrlError(f"{url}: port {port_n} out of range")
    return _Url(mode, host, port_n)


class UdpLink:
    """One UDP socket. ``udpout`` sends to the fixed address and hears its replies;
    ``udpin`` binds and answers whoever sent last."""

    def __init__(self, url: str):
        u = parse_url(url)
        self.url = url
        self._answer_last = u.mode == "udpin"
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        if u.mode == "udpin":
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((u.host, u.port))
            self.peer = None
        else:
            self.sock.bind(("127.0.0.1" if u.host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
            self.peer = (u.host, u.port)

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def recv_all(self, limit: int = 64) -> list[bytes]:
        out = []
        for _ in range(limit):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # the peer's port is closed: keep going
                continue
            if self._answer_last:
                self.peer = addr
            out.append(data)
        return out

    def send(self, frames: list[bytes]) -> None:
        if self.peer is None or not frames:
            return
        for f in frames:
            try:
                self.sock.sendto(f, self.peer)
            except (BlockingIOError, ConnectionRefusedError):
                pass  # nobody listening yet: telemetry is periodic, it will be sent again

    def close(self) -> None:
        self.sock.close()


def _step(vehicle: Vehicle, face: VehicleMavlink, link, now_s: float) -> None:
    if link is not None:
        for data in link.recv_all():
            face.receive(data, now_s)
    vehicle.step()
    frames = face.poll(now_s)
    if link is not None:
        link.send(frames)


def run_lockstep(vehicle: Vehicle, face: VehicleMavlink, seconds: float, link=None) -> float:
    """Fly ``seconds`` of virtual time as fast as the CPU allows; returns the virtual time."""
    steps = int(round(seconds / vehicle.fdm.dt_s))
    for _ in range(steps):
        _step(vehicle, face, link, vehicle.state.t_s)
    return vehicle.state.t_s


def run_realtime(vehicle: Vehicle, face: VehicleMavlink, link, speedup: float = 1.0,
                 seconds: float | None = None, stop=None, report=None, report_every_s: float = 10.0) -> float:
    """Fly paced to the wall clock times ``speedup`` until ``seconds`` of virtual time pass
    or ``stop()`` is true. ``report(vehicle)`` is called every ``report_every_s`` of virtual
    time. Warns on stderr, at most every 5 s of wall time, when it cannot keep up."""
    if speedup <= 0:
        raise ValueError(f"speedup must be positive, got {speedup}")
    dt = vehicle.fdm.dt_s
    wall0, sim0 = time.monotonic(), vehicle.state.t_s
    next_report, last_warn = sim0, -1e9
    while (seconds is None or vehicle.state.t_s - sim0 < seconds) and not (stop and stop()):
        now = vehicle.state.t_s
        _step(vehicle, face, link, now)
        if report is not None and now >= next_report:
            report(vehicle)
            next_report = now + report_every_s
        ahead = (now + dt - sim0) / speedup - (time.monotonic() - wall0)
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -0.5 and time.monotonic() - last_warn > 5.0:
            last_warn = time.monotonic()
            print(f"vehicle {vehicle.sysid}: {-ahead:.1f} s behind real time x{speedup:g}", file=sys.stderr)
    return vehicle.state.t_s
