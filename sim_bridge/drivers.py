"""Socket drivers for the router: UDP endpoints, a TCP server, the realtime loop.

Endpoints:
- ``udpin:HOST:PORT`` waits for a client on its own port and answers whoever sent last:
  one port per client, so two simulators never take each other's session.
- ``udpout:HOST:PORT`` sends to a fixed address (and hears its replies).
- ``tcp:HOST:PORT`` listens; every client that connects is a link of its own.

Configuration (flags or TOML) is loaded into :class:`RouterConfig`; a bad one raises
:class:`ConfigError` with one line naming the file and the field.
"""

from __future__ import annotations

import dataclasses
import selectors
import socket
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .linkmodel import LinkModel, LinkSettings
from .router import Router
from .tlog import TlogWriter

__all__ = ["ConfigError", "Endpoint", "RouterConfig", "config_from_dict", "load_config", "RouterServer", "run_world"]


MAX_DATAGRAM = 1400  # bytes: under a typical MTU


def _chunks(frames: list[bytes], limit: int):
    buf, size = [], 0
    for f in frames:
        if buf and size + len(f) > limit:
            yield b"".join(buf)
            buf, size = [], 0
        buf.append(f)
        size += len(f)
    if buf:
        yield b"".join(buf)


class ConfigError(ValueError):
    """A router configuration that cannot be used; one line."""


@dataclass(frozen=True)
class Endpoint:
    name: str
    url: str
    kind: str = "ground"          # "ground" or "onboard"
    owner: int | None = None      # the UAV's sysid, for onboard links
    settings: LinkSettings | None = None


@dataclass(frozen=True)
class RouterConfig:
    endpoints: tuple[Endpoint, ...]
    uav: LinkSettings = LinkSettings()
    ground: LinkSettings = LinkSettings()
    seed: int = 0
    tlog_dir: str | None = None


def _split_url(url: str, where: str) -> tuple[str, str, int]:
    try:
        mode, host, port = url.split(":")
        port_n = int(port)
    except ValueError:
        raise ConfigError(f"{where}: {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT or tcp:HOST:PORT") from None
    if mode not in ("udpin", "udpout", "tcp"):
        raise ConfigError(f"{where}: {url!r}: unknown endpoint type {mode!r}")
    if not 0 <= port_n < 65536:
        raise ConfigError(f"{where}: {url!r}: port out of range")
    return mode, host, port_n


def _settings(data, where: str) -> LinkSettings:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table")
    names = {f.name: f for f in dataclasses.fields(LinkSettings)}
    for k, v in data.items():
        if k not in names:
            raise ConfigError(f"{where}.{k}: unknown field (known: {', '.join(names)})")
        want = bool if names[k].type in ("bool", bool) else float
        if want is bool and not isinstance(v, bool) or want is float and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ConfigError(f"{where}.{k}: expected {'true or false' if want is bool else 'a number'}, got {v!r}")
    try:
        return LinkSettings(**{k: (v if isinstance(v, bool) else float(v)) for k, v in data.items()})
    except ValueError as exc:
        raise ConfigError(f"{where}.{exc}") from None


def load_config(path: str | Path) -> RouterConfig:
    """A router configuration from TOML: [uav], [ground], seed, tlog_dir, [[endpoint]]."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    try:
        return config_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def config_from_dict(data: dict) -> RouterConfig:
    known = {"endpoint", "uav", "ground", "seed", "tlog_dir"}
    for k in data:
        if k not in known:
            raise ConfigError(f"{k}: unknown field (known: {', '.join(sorted(known))})")
    eps = []
    for i, e in enumerate(data.get("endpoint", [])):
        where = f"endpoint[{i}]"
        if not isinstance(e, dict) or "url" not in e or "name" not in e:
            raise ConfigError(f"{where}: needs name and url")
        _split_url(e["url"], f"{where}.url")
        kind = e.get("kind", "ground")
        if kind not in ("ground", "onboard"):
            raise ConfigError(f"{where}.kind: must be 'ground' or 'onboard', got {kind!r}")
        owner = e.get("owner")
        if kind == "onboard" and not (isinstance(owner, int) and 1 <= owner <= 255):
            raise ConfigError(f"{where}.owner: an onboard link needs the sysid (1..255) of its UAV")
        settings = _settings(e["settings"], f"{where}.settings") if "settings" in e else None
        eps.append(Endpoint(e["name"], e["url"], kind, owner, settings))
    names = [e.name for e in eps]
    if len(set(names)) != len(names):
        raise ConfigError("endpoint: two endpoints share a name")
    seed = data.get("seed", 0)
    if not isinstance(seed, int):
        raise ConfigError(f"seed: expected an integer, got {seed!r}")
    return RouterConfig(tuple(eps), _settings(data.get("uav", {}), "uav"), _settings(data.get("ground", {}), "ground"),
                        seed, data.get("tlog_dir"))


class _UdpClient:
    """A single UDP socket for ``udpout`` (fixed peer) or ``udpin`` (answer the last sender)."""

    def __init__(self, url: str, where: str):
        mode, host, port = _split_url(url, where)
        if mode == "tcp":
            raise ConfigError(f"{where}: {url!r}: a UDP link must be udpin or udpout")
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        if mode == "udpin":
            self.sock.bind((host, port))
            self.peer, self.answer_last = None, True
        else:
            self.sock.bind(("127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
            self.peer, self.answer_last = (host, port), False

    def recv_all(self) -> list[bytes]:
        out = []
        for _ in range(256):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                break
            if self.answer_last:
                self.peer = addr
            out.append(data)
        return out

    def send(self, frames: list[bytes]) -> None:
        if self.peer is None:
            return
        for chunk in _chunks(frames, MAX_DATAGRAM):
            try:
                self.sock.sendto(chunk, self.peer)
            except OSError:
                pass

    def close(self) -> None:
        self.sock.close()


@dataclass
class _TcpClient:
    link: int
    sock: socket.socket
    out: bytearray = field(default_factory=bytearray)


class RouterServer:
    """Sockets around a :class:`Router`; :meth:`run` loops until ``stop()`` or ``seconds``."""

    def __init__(self, config: RouterConfig):
        self.config = config
        self.t0_wall = time.time()
        self._t0 = time.monotonic()
        tdir = Path(config.tlog_dir) if config.tlog_dir else None
        epoch_us = int(self.t0_wall * 1e6)
        merged = TlogWriter(tdir / "merged.tlog", epoch_us) if tdir else None
        self.router = Router(LinkModel(config.uav, config.ground, config.seed), merged_tlog=merged)
        self._sel = selectors.DefaultSelector()
        self._udp: dict[int, _UdpClient] = {}
        self._tcp: dict[int, _TcpClient] = {}
        self._listeners: list[tuple[socket.socket, Endpoint]] = []
        self._epoch_us = epoch_us
        self._tdir = tdir
        for ep in config.endpoints:
            mode, host, port = _split_url(ep.url, ep.name)
            if mode == "tcp":
                ls = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                ls.bind((host, port))
                ls.listen(8)
                ls.setblocking(False)
                self._listeners.append((ls, ep))
                self._sel.register(ls, selectors.EVENT_READ, ("listen", ep))
                continue
            link = self._add_link(ep.name, ep)
            self._udp[link] = _UdpClient(ep.url, ep.name)
            self._sel.register(self._udp[link].sock, selectors.EVENT_READ, ("udp", link))

    def _add_link(self, name: str, ep: Endpoint) -> int:
        tlog = TlogWriter(self._tdir / f"{name}.tlog", self._epoch_us) if self._tdir else None
        return self.router.add_link(name, ep.kind, ep.owner, ep.settings, tlog=tlog)

    def now_s(self) -> float:
        return time.monotonic() - self._t0

    def port_of(self, name: str) -> int:
        """The local port an endpoint is bound to (useful with port 0)."""
        for link, ep in self._udp.items():
            if self.router.name_of(link) == name:
                return ep.sock.getsockname()[1]
        for ls, ep in self._listeners:
            if ep.name == name:
                return ls.getsockname()[1]
        raise KeyError(name)

    def _read(self, key, now):
        kind, ref = key.data
        if kind == "udp":
            for data in self._udp[ref].recv_all():
                self.router.receive(ref, data, now, datagram=True)
        elif kind == "listen":
            ls = key.fileobj
            try:
                conn, addr = ls.accept()
            except BlockingIOError:
                return
            conn.setblocking(False)
            link = self._add_link(f"{ref.name}-{addr[0]}:{addr[1]}", ref)
            self._tcp[link] = _TcpClient(link, conn)
            self._sel.register(conn, selectors.EVENT_READ, ("tcp", link))
        else:
            client = self._tcp[ref]
            try:
                data = client.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                data = b""
            if not data:
                self._sel.unregister(client.sock)
                client.sock.close()
                del self._tcp[ref]
                return
            self.router.receive(ref, data, now, datagram=False)

    def _send(self, now):
        """Send what is due; frames for one endpoint share datagrams of up to
        ``MAX_DATAGRAM`` bytes (MAVLink readers take several frames per datagram), which
        saves a system call per frame."""
        batches: dict[int, list[bytes]] = {}
        for link, raw in self.router.poll(now):
            batches.setdefault(link, []).append(raw)
        for link, frames in batches.items():
            if link in self._udp:
                self._udp[link].send(frames)
            elif link in self._tcp:
                try:
                    self._tcp[link].sock.sendall(b"".join(frames))
                except OSError:
                    pass

    def step(self, timeout_s: float = 0.01) -> None:
        now = self.now_s()
        due = self.router.next_due_s()
        wait = timeout_s if due is None else max(0.0, min(timeout_s, due - now))
        for key, _ in self._sel.select(wait):
            self._read(key, self.now_s())
        self._send(self.now_s())
        self.router.flush_tlogs(self.now_s())

    def run(self, stop=None, seconds: float | None = None) -> None:
        t_end = None if seconds is None else self.now_s() + seconds
        while not (stop and stop()) and (t_end is None or self.now_s() < t_end):
            self.step()

    def stats_table(self) -> str:
        rows = [f"{'link':<24} {'rx msgs':>9} {'rx bytes':>10} {'tx msgs':>9} {'tx bytes':>10} {'drops':>7}  (corrupt/loss/range/bandwidth/unroutable)"]
        for name, st in self.router.stats().items():
            rows.append(f"{name:<24} {st.rx_msgs:>9} {st.rx_bytes:>10} {st.tx_msgs:>9} {st.tx_bytes:>10} {st.drops:>7}  "
                        f"({st.corrupt}/{st.dropped_loss}/{st.dropped_range}/{st.dropped_bandwidth}/{st.unroutable})")
        return "\n".join(rows)

    def close(self) -> None:
        for ep in self._udp.values():
            ep.close()
        for c in self._tcp.values():
            c.sock.close()
        for ls, _ in self._listeners:
            ls.close()
        self._sel.close()
        self.router.close()


def run_world(world, connect: str, uav_links: dict[int, str] | None = None, speedup: float = 1.0,
              seconds: float | None = None, stop=None, report=None, report_every_s: float = 10.0) -> None:
    """Drive a :class:`sim_bridge.world.World` in real time (times ``speedup``): its own frames,
    and any UAV's camera frames without a link of their own, go out on ``connect``; a UAV
    listed in ``uav_links`` gets its camera frames on its own link (an onboard link of that UAV
    at the router)."""
    if speedup <= 0:
        raise ValueError(f"speedup must be positive, got {speedup}")
    main = _UdpClient(connect, "--connect")
    cams = {sysid: _UdpClient(url, f"--uav-link {sysid}") for sysid, url in (uav_links or {}).items()}
    t0 = time.monotonic()
    next_report = 0.0
    try:
        while not (stop and stop()):
            now = (time.monotonic() - t0) * speedup
            if seconds is not None and now >= seconds:
                break
            for link in (main, *cams.values()):
                for data in link.recv_all():
                    world.receive(data, now)
            out: dict[int, list[bytes]] = {}
            for sysid, frame in world.poll(now):
                out.setdefault(sysid if sysid in cams else 0, []).append(frame)
            for sysid, frames in out.items():
                (cams[sysid] if sysid in cams else main).send(frames)
            if report is not None and now >= next_report:
                report(world, now)
                next_report = now + report_every_s
            time.sleep(0.01)
    finally:
        main.close()
        for c in cams.values():
            c.close()
