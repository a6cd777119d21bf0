"""The one socket (and serial port) wrapper per kind of link, for every driver of ours.

Every link has the same small surface, so a driver loop is the same whatever the address:

    link = open_link("udpin:127.0.0.1:14551")
    chunks = link.recv_all()     # bytes that arrived: whole datagrams (link.datagram) or stream pieces
    link.send(frames)            # whole frames; UDP packs them into datagrams of at most MAX_DATAGRAM
    link.close()

- :class:`UdpLink`: ``udpin`` binds and answers whoever sent last, or (``peers="recent"``,
  as a vehicle serves its ground stations) every client heard in the last ``PEER_TIMEOUT_S``;
  ``udpout`` sends to a fixed address and hears its replies.
- :class:`TcpClientLink`: ``tcp``, connects and reconnects (ArduPilot SITL listens on 5760).
- :class:`TcpServerLink`: ``tcpin``, one client at a time; a new client takes the place of
  the old.
- :class:`SerialLink`: a serial device at a baud rate (pyserial).

Nothing here raises on a peer that is not there yet: sends to nobody are dropped (MAVLink
telemetry is periodic), and a refused or reset connection is retried. Opening a link that
cannot be opened (a port in use, a missing device) raises :class:`LinkError`, one line.
"""

from __future__ import annotations

import errno
import os
import socket
import time

from .url import Url, parse_url

__all__ = ["LinkError", "UdpLink", "TcpClientLink", "TcpServerLink", "SerialLink", "open_link", "MAX_DATAGRAM"]

MAX_DATAGRAM = 1400  # bytes: under a typical MTU
PEER_TIMEOUT_S = 10.0  # a udpin client not heard for this long gets no more (peers="recent")


class LinkError(OSError):
    """A link that cannot be opened; the message is one line naming the address."""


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


class UdpLink:
    """One UDP socket: ``udpout`` sends to a fixed address, ``udpin`` answers the last sender
    (``peers="last"``) or every sender heard in the last ``PEER_TIMEOUT_S`` (``peers="recent"``)."""

    datagram = True

    def __init__(self, url: str | Url, rcvbuf_bytes: int = 8 << 20, peers: str = "last"):
        u = parse_url(url) if isinstance(url, str) else url
        if u.kind not in ("udpin", "udpout"):
            raise LinkError(f"{u}: not a UDP address")
        if peers not in ("last", "recent"):
            raise ValueError(f"peers: 'last' or 'recent', not {peers!r}")
        self.url = u
        self.answer_last = u.kind == "udpin"
        self.recent = self.answer_last and peers == "recent"
        self._heard: dict[tuple, float] = {}  # peers="recent": client -> when last heard (monotonic)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf_bytes)  # the kernel caps it (rmem_max)
        except OSError:
            pass  # the kernel's limit applies
        try:
            if self.answer_last:
                self.sock.bind((u.host, u.port))
                self.peer = None
            else:
                self.sock.bind(("127.0.0.1" if u.host in ("127.0.0.1", "localhost") else "0.0.0.0", 0))
                self.peer = (socket.gethostbyname(u.host), u.port)
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"{u}: {exc.strerror or exc}") from None
        self.rx_datagrams = 0
        self.tx_datagrams = 0
        self.last_error: str | None = None  # why nothing comes back (an ICMP refusal), until something does

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        return self.sock.fileno()

    def recv_all(self, limit: int = 256) -> list[bytes]:
        out = []
        for _ in range(limit):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # an ICMP error for an earlier send: keep going
                self.last_error = "connection refused"
                continue
            self.last_error = None
            if self.answer_last:
                self.peer = addr
                if self.recent:
                    self._heard[addr] = time.monotonic()
            out.append(data)
        self.rx_datagrams += len(out)
        return out

    def peers(self) -> list[tuple]:
        """Where a send goes: the fixed address, the last sender, or every recent one."""
        if not self.recent:
            return [] if self.peer is None else [self.peer]
        t_old = time.monotonic() - PEER_TIMEOUT_S
        for addr in [a for a, t in self._heard.items() if t < t_old]:
            del self._heard[addr]
        return list(self._heard)

    def send(self, frames: list[bytes]) -> None:
        peers = self.peers() if frames else []
        if not peers:
            return
        for chunk in _chunks(frames, MAX_DATAGRAM):
            for peer in peers:
                self._sendto(chunk, peer)

    def _sendto(self, chunk: bytes, peer: tuple) -> None:
        try:
            self.sock.sendto(chunk, peer)
            self.tx_datagrams += 1
        except ConnectionRefusedError:
            self.last_error = "connection refused"  # nobody listening yet: MAVLink resends what matters
        except (BlockingIOError, InterruptedError):
            pass  # a full buffer: MAVLink resends what matters
        except OSError as exc:
            if exc.errno not in (errno.ENETUNREACH, errno.EHOSTUNREACH, errno.EPERM):
                raise

    def close(self) -> None:
        self.sock.close()


class _StreamLink:
    """What the TCP links share: a connected socket, read in pieces, written whole."""

    datagram = False

    def __init__(self):
        self.sock: socket.socket | None = None
        self._out = bytearray()
        self.last_error: str | None = None  # why it is not connected (the last refusal), until it is

    def fileno(self) -> int:
        return self.sock.fileno() if self.sock is not None else -1

    def _drop(self) -> None:
        if self.sock is not None:
            self.sock.close()
        self.sock = None
        self._out.clear()

    def _read(self) -> list[bytes]:
        out = []
        while self.sock is not None:
            try:
                data = self.sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                self.last_error = (exc.strerror or str(exc)).lower()
                data = b""
            if not data:  # the peer left
                self.last_error = self.last_error or "the connection was closed"
                self._drop()
                break
            out.append(data)
        return out

    def send(self, frames: list[bytes]) -> None:
        if self.sock is None:
            return
        self._out += b"".join(frames)
        if len(self._out) > 1 << 20:  # a peer that does not read: keep the newest megabyte
            del self._out[: len(self._out) - (1 << 20)]
        try:
            sent = self.sock.send(self._out)
            del self._out[:sent]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self._drop()

    def close(self) -> None:
        self._drop()


class TcpClientLink(_StreamLink):
    """``tcp:HOST:PORT``: connects, and reconnects every ``retry_s`` while the server is away."""

    def __init__(self, url: str | Url, retry_s: float = 1.0):
        super().__init__()
        u = parse_url(url) if isinstance(url, str) else url
        if u.kind != "tcp":
            raise LinkError(f"{u}: not a tcp: address")
        self.url = u
        self._retry_s = retry_s
        self._next_try = 0.0
        self._connecting = False
        self._connect()

    def _connect(self) -> None:
        now = time.monotonic()
        if now < self._next_try:
            return
        self._next_try = now + self._retry_s
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setblocking(False)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        err = s.connect_ex((self.url.host, self.url.port))
        if err not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
            s.close()
            self.last_error = os.strerror(err).lower()
            return
        self.sock, self._connecting = s, err != 0

    def _ready(self) -> bool:
        if self.sock is None:
            self._connect()
            return False
        if self._connecting:
            err = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
            if err == 0:
                try:
                    self.sock.getpeername()
                except OSError:
                    return False  # still connecting
                self._connecting = False
                self.last_error = None
                return True
            self.last_error = os.strerror(err).lower()
            self._drop()
            return False
        return True

    def recv_all(self) -> list[bytes]:
        return self._read() if self._ready() else []

    def send(self, frames: list[bytes]) -> None:
        if self._ready():
            super().send(frames)


class TcpServerLink(_StreamLink):
    """``tcpin:HOST:PORT``: listens; the latest client to connect is the peer."""

    def __init__(self, url: str | Url):
        super().__init__()
        u = parse_url(url) if isinstance(url, str) else url
        if u.kind != "tcpin":
            raise LinkError(f"{u}: not a tcpin: address")
        self.url = u
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((u.host, u.port))
        except OSError as exc:
            self._listener.close()
            raise LinkError(f"{u}: {exc.strerror or exc}") from None
        self._listener.listen(4)
        self._listener.setblocking(False)

    @property
    def local_port(self) -> int:
        return self._listener.getsockname()[1]

    def recv_all(self) -> list[bytes]:
        while True:
            try:
                conn, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break  # e.g. too many open files: try again at the next call
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._drop()
            self.sock = conn
        return self._read()

    def close(self) -> None:
        super().close()
        self._listener.close()


class SerialLink:
    """A serial device at a baud rate (a telemetry radio, a USB autopilot)."""

    datagram = False

    def __init__(self, url: str | Url):
        u = parse_url(url) if isinstance(url, str) else url
        if u.kind != "serial":
            raise LinkError(f"{u}: not a serial device")
        import serial  # pyserial

        self.url = u
        self._errors = (serial.SerialException, OSError)
        try:
            self.port = serial.Serial(u.device, u.baud, timeout=0, write_timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(f"{u}: {exc}") from None

    def fileno(self) -> int:
        return self.port.fileno()

    def recv_all(self) -> list[bytes]:
        waiting = self.port.in_waiting
        return [self.port.read(waiting)] if waiting else []

    def send(self, frames: list[bytes]) -> None:
        if frames:
            try:
                self.port.write(b"".join(frames))
            except self._errors:  # a full buffer (pyserial's timeout type) or a device gone: drop
                pass

    def close(self) -> None:
        self.port.close()


_KINDS = {"udpin": UdpLink, "udpout": UdpLink, "tcp": TcpClientLink, "tcpin": TcpServerLink, "serial": SerialLink}


def open_link(url: str | Url, udp_peers: str = "last"):
    """The link for an address (see :mod:`disomp_mav.mavlink.url`); ``udp_peers`` is
    :class:`UdpLink`'s ``peers`` for a ``udpin`` address."""
    u = parse_url(url) if isinstance(url, str) else url
    if u.kind == "udpin":
        return UdpLink(u, peers=udp_peers)
    return _KINDS[u.kind](u)
