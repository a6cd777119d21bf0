"""The one parser of MAVLink connection addresses, written as pymavlink and MAVProxy write them.

- ``udpin:HOST:PORT``: bind HOST:PORT and wait for a peer; answer whoever sent last
  (``udp:HOST:PORT`` is the same, as in pymavlink). Port 0 binds any free port.
- ``udpout:HOST:PORT``: send to HOST:PORT (and hear its replies).
- ``tcp:HOST:PORT``: connect to a TCP server (ArduPilot SITL listens on 5760 + 10 * instance).
- ``tcpin:HOST:PORT``: listen for TCP clients. Port 0 binds any free port.
- a serial device and its baud rate: ``/dev/ttyUSB0,57600`` (or ``/dev/ttyUSB0:57600``,
  ``COM3,115200``); without a baud rate, 57600.

MAVSDK's spellings (``udpin://0.0.0.0:14540``, ``tcp://host:5760``, ``serial:///dev/ttyACM0:57600``)
are accepted too. A bad address raises :class:`UrlError` with one line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["Url", "UrlError", "parse_url", "URL_HELP"]

URL_HELP = "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or DEVICE,BAUD"

_NET_KINDS = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcp": "tcp", "tcpin": "tcpin"}
_LISTENING = ("udpin", "tcpin")
_DEFAULT_BAUD = 57600


class UrlError(ValueError):
    """A connection address that cannot be used; the message is one line."""


@dataclass(frozen=True)
class Url:
    """A parsed address: ``kind`` is udpin, udpout, tcp, tcpin or serial."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0

    @property
    def listens(self) -> bool:
        """True when this end waits for its peer (udpin, tcpin)."""
        return self.kind in _LISTENING

    def __str__(self) -> str:
        if self.kind == "serial":
            return f"{self.device},{self.baud}"
        return f"{self.kind}:{self.host}:{self.port}"


def _serial(text: str, device: str, baud: str | None) -> Url:
    if baud is None or baud == "":
        return Url("serial", device=device, baud=_DEFAULT_BAUD)
    if not (baud.isascii() and baud.isdigit()) or int(baud) <= 0:
        raise UrlError(f"{text}: baud rate {baud!r} is not a positive integer")
    return Url("serial", device=device, baud=int(baud))


def parse_url(text: str) -> Url:
    """Parse ``text`` (see the module docstring)."""
    if not isinstance(text, str) or not text.strip():
        raise UrlError(f"{text!r}: empty address (expected {URL_HELP})")
    raw = text.strip()
    if not raw.isprintable():
        raise UrlError(f"{text!r}: an address holds no control characters (expected {URL_HELP})")
    s = raw
    if s.startswith("serial://"):
        s = s[len("serial://"):]
        dev, sep, baud = s.rpartition(":")
        return _serial(raw, dev, baud) if sep else _serial(raw, s, None)
    m = re.fullmatch(r"([A-Za-z]+)://(.*)", s)
    if m:  # MAVSDK style: kind://host:port
        s = f"{m.group(1)}:{m.group(2)}"
    if s.startswith("/") or re.match(r"(?i)com\d+", s):
        m = re.fullmatch(r"([^,:]+)(?:[,:](.*))?", s)
        if m is None:
            raise UrlError(f"{raw}: expected DEVICE,BAUD")
        return _serial(raw, m.group(1), m.group(2))
    parts = s.split(":")
    if len(parts) != 3:
        raise UrlError(f"{raw}: expected {URL_HELP}")
    kind, host, port = parts
    if kind not in _NET_KINDS:
        raise UrlError(f"{raw}: unknown link type {kind!r} (expected {URL_HELP})")
    kind = _NET_KINDS[kind]
    if not (port.isascii() and port.isdigit()):
        raise UrlError(f"{raw}: port {port!r} is not a number")
    port_n = int(port)
    if port_n > 65535 or (port_n == 0 and kind not in _LISTENING):
        raise UrlError(f"{raw}: port {port_n} out of range (1..65535{'; 0 binds any free port' if kind in _LISTENING else ''})")
    if not host:
        host = "0.0.0.0" if kind in _LISTENING else "127.0.0.1"
    return Url(kind, host=host, port=port_n)
