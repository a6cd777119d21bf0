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
import errno
import re
import selectors
import sys
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from disomp_mav.mavlink.clock import Pacer
from disomp_mav.mavlink.drive import run_core
from disomp_mav.mavlink.ids import VIRTUAL_EPOCH_US
from disomp_mav.mavlink.links import LinkError, UdpLink, open_link
from disomp_mav.mavlink.tlog import TlogWriter
from disomp_mav.mavlink.url import UrlError, parse_url
from disomp_mav.inputs import InputError, read_toml
from disomp_mav.scenario import key_name, show

from .linkmodel import LinkModel, LinkSettings
from .router import SEND_ONLY, OutFilter, Router
from .world import WORLD_LINK, camera_link

__all__ = ["ConfigError", "Endpoint", "RouterConfig", "check_endpoints", "config_from_dict", "load_config", "RouterServer",
           "run_world", "MAX_TCP_CLIENTS"]

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")  # names tlog files: never a path
_NAME_RULE = "a name is 1-64 letters, digits, '_', '.' or '-', starting with a letter or digit"
MAX_TCP_CLIENTS = 64  # per tcpin endpoint; one more is accepted and closed at once


class ConfigError(ValueError):
    """A router configuration that cannot be used; one line."""


@dataclass(frozen=True)
class Endpoint:
    name: str
    url: str
    kind: str = "ground"          # "ground" or "onboard"
    owner: int | None = None      # the UAV's sysid, for onboard links
    settings: LinkSettings | None = None
    out: OutFilter | None = None  # what is routed to it (None: everything)


@dataclass(frozen=True)
class RouterConfig:
    endpoints: tuple[Endpoint, ...]
    uav: LinkSettings = LinkSettings()
    ground: LinkSettings = LinkSettings()
    seed: int = 0
    tlog_dir: str | None = None


def _check_url(url, where: str) -> None:
    if not isinstance(url, str):
        raise ConfigError(f"{where}: expected an address string, got {show(url)}")
    try:
        parse_url(url)
    except UrlError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _settings(data, where: str) -> LinkSettings:
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a table")
    names = {f.name: f for f in dataclasses.fields(LinkSettings)}
    for k, v in data.items():
        if k not in names:
            raise ConfigError(f"{where}.{key_name(k)}: unknown field (known: {', '.join(names)})")
        want = bool if names[k].type in ("bool", bool) else float
        if want is bool and not isinstance(v, bool) or want is float and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ConfigError(f"{where}.{k}: expected {'true or false' if want is bool else 'a number'}, got {show(v)}")
    try:
        return LinkSettings(**{k: (v if isinstance(v, bool) else float(v)) for k, v in data.items()})
    except ValueError as exc:
        raise ConfigError(f"{where}.{exc}") from None


_ENDPOINT_KEYS = {"name", "url", "kind", "owner", "settings", "send_only", "allow_msgids_out", "addressed_only",
                  "also_msgids_out"}


def _out_filter(e: dict, where: str) -> OutFilter | None:
    """An endpoint's outbound filter: ``send_only``, ``allow_msgids_out``, ``addressed_only``
    (and the broadcast ids it takes as well, ``also_msgids_out``)."""
    for key in ("send_only", "addressed_only"):
        if not isinstance(e.get(key, False), bool):
            raise ConfigError(f"{where}.{key}: expected true or false, got {show(e[key])}")
    lists = {}
    for key in ("allow_msgids_out", "also_msgids_out"):
        ids = lists[key] = e.get(key)
        if ids is not None and not (isinstance(ids, list) and all(isinstance(i, int) and not isinstance(i, bool)
                                                                   and 0 <= i < 1 << 24 for i in ids)):
            raise ConfigError(f"{where}.{key}: expected a list of message ids, got {show(ids)}")
    ids, also = lists["allow_msgids_out"], lists["also_msgids_out"]
    if also is not None and not e.get("addressed_only"):
        raise ConfigError(f"{where}.also_msgids_out: only with addressed_only = true")
    if e.get("send_only"):
        return SEND_ONLY
    if ids is None and not e.get("addressed_only"):
        return None
    return OutFilter(None if ids is None else frozenset(ids), bool(e.get("addressed_only")), frozenset(also or ()))


def check_endpoints(eps: list[Endpoint], where: str = "endpoint") -> None:
    """Names usable as file names (they name tlogs) and unique; owners UAV sysids (1..250)."""
    seen = set()
    for e in eps:
        if not isinstance(e.name, str) or not _NAME.fullmatch(e.name):
            raise ConfigError(f"{where} {show(e.name)}: {_NAME_RULE}")
        if e.name in seen:
            raise ConfigError(f"{where} {show(e.name)}: two endpoints share the name")
        seen.add(e.name)
        if e.kind == "onboard" and (isinstance(e.owner, bool) or not isinstance(e.owner, int) or not 1 <= e.owner <= 250):
            raise ConfigError(f"{where} {show(e.name)}: an onboard link needs the sysid (1..250) of its UAV, got {show(e.owner)}")


def load_config(path: str | Path) -> RouterConfig:
    """A router configuration from TOML: [uav], [ground], seed, tlog_dir, [[endpoint]]."""
    p = Path(path)
    try:
        data = read_toml(p)
    except InputError as exc:
        raise ConfigError(str(exc)) from None
    try:
        return config_from_dict(data)
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def config_from_dict(data: dict) -> RouterConfig:
    known = {"endpoint", "uav", "ground", "seed", "tlog_dir"}
    for k in data:
        if k not in known:
            raise ConfigError(f"{key_name(k)}: unknown field (known: {', '.join(sorted(known))})")
    eps = []
    endpoints = data.get("endpoint", [])
    if not isinstance(endpoints, list):
        raise ConfigError(f"endpoint: expected a list of [[endpoint]] tables, got {show(endpoints)}")
    for i, e in enumerate(endpoints):
        where = f"endpoint[{i}]"
        if not isinstance(e, dict) or "url" not in e or "name" not in e:
            raise ConfigError(f"{where}: needs name and url")
        unknown = sorted(set(e) - _ENDPOINT_KEYS)
        if unknown:
            raise ConfigError(f"{where}.{key_name(unknown[0])}: unknown field (known: {', '.join(sorted(_ENDPOINT_KEYS))})")
        if not isinstance(e["name"], str) or not _NAME.fullmatch(e["name"]):
            raise ConfigError(f"{where}.name: {_NAME_RULE}, not {show(e['name'])}")
        _check_url(e["url"], f"{where}.url")
        kind = e.get("kind", "ground")
        if kind not in ("ground", "onboard"):
            raise ConfigError(f"{where}.kind: must be 'ground' or 'onboard', got {show(kind)}")
        owner = e.get("owner")
        if kind == "onboard" and (isinstance(owner, bool) or not isinstance(owner, int) or not 1 <= owner <= 250):
            raise ConfigError(f"{where}.owner: an onboard link needs the sysid (1..250) of its UAV, got {show(owner)}")
        if kind == "ground" and owner is not None:
            raise ConfigError(f"{where}.owner: only an onboard link has an owner")
        settings = _settings(e["settings"], f"{where}.settings") if "settings" in e else None
        eps.append(Endpoint(e["name"], e["url"], kind, owner, settings, _out_filter(e, where)))
    check_endpoints(eps)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        raise ConfigError(f"seed: expected an integer 0..2^63-1, got {show(seed)}")
    tlog_dir = data.get("tlog_dir")
    if tlog_dir is not None and not (isinstance(tlog_dir, str) and tlog_dir and "\x00" not in tlog_dir):
        raise ConfigError(f"tlog_dir: expected a folder name, got {show(tlog_dir)}")
    return RouterConfig(tuple(eps), _settings(data.get("uav", {}), "uav"), _settings(data.get("ground", {}), "ground"),
                        seed, tlog_dir)


@dataclass
class _TcpClient:
    link: int
    sock: socket.socket
    out: bytearray = dataclasses.field(default_factory=bytearray)  # what the socket has not taken yet
    dropped: int = 0  # frames not queued while ``out`` was over its cap (a client that cannot keep up)


_TCP_OUT_CAP = 256 * 1024


class RouterServer:
    """Sockets around a :class:`Router`; :meth:`run` loops until ``stop()`` or ``seconds``.

    Endpoints by address kind: ``udpin`` and ``udpout`` are one link each; ``tcpin`` listens
    and makes every client a link of its own; ``tcp`` (a TCP server elsewhere, e.g. ArduPilot
    SITL) and a serial device are one link each. Time is the router's wall clock since it
    started, or, given a ``clock`` (:class:`disomp_mav.mavlink.clock.Pacer`), that clock's
    virtual time, which then also stamps the tlogs (from the virtual epoch).
    """

    def __init__(self, config: RouterConfig, clock=None, virtual_time: bool | None = None):
        """``virtual_time`` (default: whether a ``clock`` is given) stamps the tlogs from the
        virtual epoch; the clock itself may come later (:meth:`use_clock`), before :meth:`run`."""
        self.config = config
        self._clock = clock
        self._t0 = time.monotonic()
        tdir = Path(config.tlog_dir) if config.tlog_dir else None
        virtual = clock is not None if virtual_time is None else virtual_time
        epoch_us = VIRTUAL_EPOCH_US if virtual else int(time.time() * 1e6)
        self._epoch_us = epoch_us
        self._tdir = tdir
        merged = TlogWriter(tdir / "merged.tlog", epoch_us) if tdir else None
        self.router = Router(LinkModel(config.uav, config.ground, config.seed), merged_tlog=merged)
        self._sel = selectors.DefaultSelector()
        self._udp: dict[int, UdpLink] = {}
        self._streams: dict[int, object] = {}  # tcp clients of ours and serial ports
        self._tcp: dict[int, _TcpClient] = {}
        self._tcp_endpoint: dict[int, str] = {}  # client link -> its tcpin endpoint
        self._listeners: list[tuple[socket.socket, Endpoint]] = []
        self._clients_of: dict[str, int] = {}           # tcpin endpoint -> clients connected
        self._paused: dict[socket.socket, float] = {}   # listeners out of descriptors: until when
        self.refused_clients = 0                          # over MAX_TCP_CLIENTS, or out of descriptors
        self._warned = 0
        self.warn = lambda text: print(f"router: {text}", file=sys.stderr, flush=True)
        try:
            for ep in config.endpoints:
                self._open(ep)
        except (LinkError, OSError) as exc:
            self.close()
            raise ConfigError(f"endpoint {ep.name}: {exc}") from None

    def use_clock(self, clock) -> None:
        """Run on ``clock`` (a :class:`disomp_mav.mavlink.clock.Pacer`) from now on."""
        self._clock = clock

    def _open(self, ep: Endpoint) -> None:
        u = parse_url(ep.url)
        if u.kind == "tcpin":
            ls = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                ls.bind((u.host, u.port))
            except OSError:
                ls.close()
                raise
            ls.listen(64)
            ls.setblocking(False)
            self._listeners.append((ls, ep))
            self._sel.register(ls, selectors.EVENT_READ, ("listen", ep))
            return
        link_obj = open_link(u)
        link = self._add_link(ep.name, ep)
        if isinstance(link_obj, UdpLink):
            self._udp[link] = link_obj
            self._sel.register(link_obj.sock, selectors.EVENT_READ, ("udp", link))
        else:
            self._streams[link] = link_obj

    def _add_link(self, name: str, ep: Endpoint) -> int:
        tlog = TlogWriter(self._tdir / f"{name}.tlog", self._epoch_us) if self._tdir else None
        return self.router.add_link(name, ep.kind, ep.owner, ep.settings, tlog=tlog, out=ep.out)

    def now_s(self) -> float:
        return self._clock.now() if self._clock is not None else time.monotonic() - self._t0

    def port_of(self, name: str) -> int:
        """The local port an endpoint is bound to (useful with port 0)."""
        for link, ep in self._udp.items():
            if self.router.name_of(link) == name:
                return ep.local_port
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
            for _ in range(64):  # drain the backlog: a burst of clients is taken in one wake-up
                if not self._accept(key.fileobj, ref):
                    break
        else:
            client = self._tcp.get(ref)
            if client is None:  # let go earlier in this same wake-up
                return
            try:
                data = client.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                data = b""
            if not data:
                self._drop_client(ref)
                return
            self.router.receive(ref, data, now, datagram=False)

    def _accept(self, ls: socket.socket, ep: Endpoint) -> bool:
        """Take one waiting client; False when there is none (or the listener must rest)."""
        try:
            conn, addr = ls.accept()
        except (BlockingIOError, InterruptedError):
            return False  # nothing (more) to accept
        except ConnectionAbortedError:
            return True   # that one gave up before it was taken: the next may be there
        except OSError as exc:  # out of descriptors, or anything else: rest the listener a moment
            if exc.errno in (errno.EMFILE, errno.ENFILE):
                self.refused_clients += 1
            self._sel.unregister(ls)
            self._paused[ls] = time.monotonic() + 0.2
            return False
        if self._clients_of.get(ep.name, 0) >= MAX_TCP_CLIENTS:
            self.refused_clients += 1
            conn.close()
            return True
        conn.setblocking(False)
        link = self._add_link(f"{ep.name}-{addr[0]}:{addr[1]}", ep)
        self._tcp[link] = _TcpClient(link, conn)
        self._clients_of[ep.name] = self._clients_of.get(ep.name, 0) + 1
        self._tcp_endpoint[link] = ep.name
        self._sel.register(conn, selectors.EVENT_READ, ("tcp", link))
        return True

    def _drop_client(self, link: int) -> None:
        """A TCP client that left: its socket, its link, its tlog and its routes released."""
        client = self._tcp.pop(link)
        try:
            self._sel.unregister(client.sock)
        except (KeyError, ValueError):
            pass
        client.sock.close()
        name = self._tcp_endpoint.pop(link)
        self._clients_of[name] -= 1
        self.router.remove_link(link)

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
            elif link in self._streams:
                self._streams[link].send(frames)
            elif link in self._tcp:
                client = self._tcp[link]
                for f in frames:  # whole frames only, so the stream stays in step
                    if len(client.out) < _TCP_OUT_CAP:
                        client.out += f
                    else:
                        client.dropped += 1
                self._flush_client(client)

    def _flush_client(self, client: _TcpClient) -> None:
        if not client.out:
            return
        try:
            sent = client.sock.send(client.out)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return self._drop_client(client.link)
        del client.out[:sent]

    def step(self, timeout_s: float = 0.01) -> None:
        now = self.now_s()
        due = self.router.next_due_s()
        if self._streams:
            timeout_s = min(timeout_s, 0.005)  # stream links are polled, not selected
        wait = timeout_s if due is None else max(0.0, min(timeout_s, (due - now) / self._speedup))
        for key, _ in self._sel.select(wait):
            self._read(key, self.now_s())
        for link, stream in self._streams.items():
            for data in stream.recv_all():
                self.router.receive(link, data, self.now_s(), datagram=False)
        self._send(self.now_s())
        for client in [c for c in self._tcp.values() if c.out]:  # what a slow client's socket had no room for
            self._flush_client(client)
        self.router.flush_tlogs(self.now_s())
        while self._warned < len(self.router.warnings):
            self.warn(self.router.warnings[self._warned])
            self._warned += 1
        if self._paused:
            t = time.monotonic()
            for ls, until in list(self._paused.items()):
                if t >= until:
                    del self._paused[ls]
                    self._sel.register(ls, selectors.EVENT_READ, next(("listen", ep) for s_, ep in self._listeners if s_ is ls))

    @property
    def _speedup(self) -> float:
        return self._clock.speedup if self._clock is not None else 1.0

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
        for st in self._streams.values():
            st.close()
        for c in self._tcp.values():
            c.sock.close()
        for ls, _ in self._listeners:
            ls.close()
        self._sel.close()
        self.router.close()


def run_world(world, connect: str, uav_links: dict[int, str] | None = None, speedup: float = 1.0,
              seconds: float | None = None, stop=None, report=None, report_every_s: float = 10.0,
              pacer: Pacer | None = None) -> None:
    """Drive a :class:`sim_bridge.world.World` in real time (times ``speedup``, or on a shared
    ``pacer``): its own frames, and any UAV's camera frames without a link of their own, go
    out on ``connect``; a UAV listed in ``uav_links`` gets its camera frames on its own link
    (an onboard link of that UAV at the router)."""
    pacer = pacer or Pacer(speedup, name="world")
    links = {WORLD_LINK: open_link(connect)}
    try:
        for sysid, url in (uav_links or {}).items():
            links[camera_link(sysid)] = open_link(url)
        next_report = [-float("inf")]

        def tick(now):
            if report is not None and now >= next_report[0]:
                report(world, now)
                next_report[0] = now + report_every_s

        t0 = pacer.now()
        run_core(world, links, pacer, default_link=WORLD_LINK, stop=stop,
                 until_s=None if seconds is None else t0 + seconds, on_tick=tick)
    finally:
        for link in links.values():
            link.close()
