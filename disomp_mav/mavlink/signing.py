"""MAVLink 2 message signing (the MAVLink spec's, as ArduPilot and pymavlink do it), without sockets or clock.

A signed frame carries 13 bytes after its CRC: the link id (1), a timestamp (6, little
endian, units of 10 us since 2015-01-01 00:00:00 UTC) and a signature, the first 6 bytes of
SHA-256(secret key + the frame up to and including the timestamp). :class:`SigningState`
checks incoming frames and keeps the timestamp outgoing frames are signed with:

- a frame is accepted only when its signature is right, and then only when its timestamp
  is later than the last one accepted from the same (link id, sysid, compid) stream, or, for
  a stream not seen yet, at most one minute behind our own timestamp (a replay is refused);
- our timestamp never goes back: it is the larger of the clock's and the last accepted
  frame's, and each signed frame sent adds one;
- the signature is checked before anything is learnt from the timestamp, so a forged frame
  cannot push a stream's timestamp ahead (pymavlink updates it first).

``SIGNING_EPOCH_US`` is 2015-01-01 in Unix microseconds; ``timestamp_at(unix_us)`` converts.
"""

from __future__ import annotations

import hashlib
import hmac
from dataclasses import dataclass, field
from pathlib import Path

from ..inputs import read_bounded

__all__ = ["SigningState", "SIGNING_EPOCH_US", "KEY_BYTES", "SIGNATURE_BYTES", "timestamp_at", "read_key", "Verdict"]

SIGNING_EPOCH_US = 1_420_070_400_000_000
KEY_BYTES = 32
SIGNATURE_BYTES = 13  # link id, timestamp, signature
_NEW_STREAM_SLACK = 6000 * 1000  # one minute, in 10 us


def timestamp_at(unix_us: float) -> int:
    """A signing timestamp (10 us since 2015-01-01) for a Unix time in microseconds."""
    return max(0, int((unix_us - SIGNING_EPOCH_US) // 10))


def read_key(path: str | Path) -> bytes:
    """A 32-byte secret key from a file: 32 raw bytes, or 64 hexadecimal digits on one line.
    Raises ValueError with one line naming the file and what is wrong."""
    data = read_bounded(path, 4096)  # InputError (a ValueError) naming the file
    if len(data) == KEY_BYTES:
        return data
    text = data.strip()
    try:
        key = bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        key = b""
    if len(key) != KEY_BYTES:
        raise ValueError(f"{path}: a signing key is 32 bytes, or 64 hexadecimal digits; this file has {len(data)} bytes")
    return key


class Verdict:
    OK = "ok"
    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad signature"
    REPLAY = "replay"   # not later than its stream's last, or a new stream over a minute old


@dataclass
class SigningState:
    key: bytes
    link_id: int = 0
    timestamp: int = 0
    streams: dict[tuple[int, int, int], int] = field(default_factory=dict)

    def __post_init__(self):
        if len(self.key) != KEY_BYTES:
            raise ValueError(f"a signing key is {KEY_BYTES} bytes, not {len(self.key)}")

    def advance(self, timestamp: int) -> None:
        """The clock has reached ``timestamp``: ours is never behind it."""
        self.timestamp = max(self.timestamp, timestamp)

    def check(self, raw: bytes, signed: bool, sysid: int, compid: int) -> str:
        """The verdict on one whole frame (``raw`` as it arrived, signature included)."""
        if not signed or len(raw) < 12 + SIGNATURE_BYTES:
            return Verdict.UNSIGNED
        want = hashlib.sha256(self.key + raw[:-6]).digest()[:6]
        if not hmac.compare_digest(want, raw[-6:]):
            return Verdict.BAD_SIGNATURE
        link_id = raw[-13]
        ts = int.from_bytes(raw[-12:-6], "little")
        stream = (link_id, sysid, compid)
        last = self.streams.get(stream)
        if (last is not None and ts <= last) or (last is None and ts + _NEW_STREAM_SLACK < self.timestamp):
            return Verdict.REPLAY
        self.streams[stream] = ts
        self.timestamp = max(self.timestamp, ts)
        return Verdict.OK
