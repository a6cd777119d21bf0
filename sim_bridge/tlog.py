"""tlog files: each record an 8-byte big-endian timestamp in microseconds since the Unix
epoch, then one raw MAVLink frame, as QGroundControl and MAVProxy write them and pymavlink's
``mavlogdump.py`` reads them."""

from __future__ import annotations

import struct
from pathlib import Path

__all__ = ["TlogWriter", "read_tlog", "VIRTUAL_EPOCH_US"]

VIRTUAL_EPOCH_US = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z: where virtual time 0 falls
_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends records; flushes to the OS at least every ``flush_every_s`` of the times it
    is given, so a killed process loses at most that much."""

    def __init__(self, path: str | Path, epoch_us: int = VIRTUAL_EPOCH_US, flush_every_s: float = 0.5):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("ab")
        self._epoch_us = epoch_us
        self._flush_every_s = flush_every_s
        self._last_flush_s: float | None = None
        self.records = 0

    def write(self, now_s: float, frame: bytes) -> None:
        self._fh.write(_STAMP.pack(self._epoch_us + int(now_s * 1e6)) + frame)
        self.records += 1
        self.maybe_flush(now_s)

    def maybe_flush(self, now_s: float) -> None:
        if self._last_flush_s is None or now_s - self._last_flush_s >= self._flush_every_s:
            self._fh.flush()
            self._last_flush_s = now_s

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.flush()
            self._fh.close()


def read_tlog(path: str | Path) -> list[tuple[int, bytes]]:
    """(timestamp_us, frame) records, splitting frames by their own length fields."""
    data = Path(path).read_bytes()
    out, i = [], 0
    while i + 8 < len(data):
        (stamp,) = _STAMP.unpack_from(data, i)
        i += 8
        stx = data[i]
        if stx == 0xFD:
            n = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
        elif stx == 0xFE:
            n = 8 + data[i + 1]
        else:
            raise ValueError(f"{path}: no MAVLink frame at byte {i}")
        out.append((stamp, data[i:i + n]))
        i += n
    return out
