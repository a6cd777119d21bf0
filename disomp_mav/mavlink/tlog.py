"""tlog files: each record an 8-byte big-endian timestamp in microseconds since the Unix
epoch, then one raw MAVLink frame, as QGroundControl and MAVProxy write them and pymavlink's
``mavlogdump.py`` reads them.

The reader splits records with the :class:`~disomp_mav.mavlink.framing.Framer`'s own frame
parser, so a record is a frame only when its CRC checks (for the ids the dialect knows); a
corrupt record is skipped and the reader finds the next one.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

from .framing import Frame, Framer
from .ids import VIRTUAL_EPOCH_US

__all__ = ["TlogWriter", "iter_tlog", "read_tlog", "VIRTUAL_EPOCH_US"]

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends records (to a new file with ``truncate``); flushes to the OS at least every
    ``flush_every_s`` of the times it is given, so a killed process loses at most that much.

    A write that fails (a full disk, a file gone away) never raises: the writer stops,
    ``error`` says why ("PATH: reason"), and ``on_error(error)`` is called once, so the
    program it logs for goes on."""

    def __init__(self, path: str | Path, epoch_us: int = VIRTUAL_EPOCH_US, flush_every_s: float = 0.5,
                 truncate: bool = False, on_error=None):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("wb" if truncate else "ab")
        self._epoch_us = epoch_us
        self._flush_every_s = flush_every_s
        self._last_flush_s: float | None = None
        self.records = 0
        self.error: str | None = None
        self.on_error = on_error

    def _failed(self, exc: OSError) -> None:
        self.error = f"{self.path}: {exc.strerror or exc}"
        try:
            self._fh.close()
        except OSError:
            pass  # what the buffer held is lost with the disk that refused it
        if self.on_error is not None:
            self.on_error(self.error)

    def write(self, now_s: float, frame: bytes) -> None:
        if self.error is not None:
            return
        try:
            self._fh.write(_STAMP.pack(self._epoch_us + int(now_s * 1e6)) + frame)
        except OSError as exc:
            return self._failed(exc)
        self.records += 1
        self.maybe_flush(now_s)

    def maybe_flush(self, now_s: float) -> None:
        if self.error is not None:
            return
        if self._last_flush_s is None or now_s - self._last_flush_s >= self._flush_every_s:
            try:
                self._fh.flush()
            except OSError as exc:
                return self._failed(exc)
            self._last_flush_s = now_s

    def close(self) -> None:
        if self.error is None and not self._fh.closed:
            try:
                self._fh.flush()
                self._fh.close()
            except OSError as exc:
                self._failed(exc)


def iter_tlog(path: str | Path) -> Iterator[tuple[int, Frame]]:
    """(timestamp_us, frame) for every record whose frame parses; a truncated last record
    (a killed writer) and corrupt records are skipped."""
    data = memoryview(Path(path).read_bytes())
    framer = Framer()
    n, i = len(data), 0
    while i + 8 < n:
        got = framer.frame_at(data, i + 8, n)
        if got is None:  # the last record was cut short
            return
        frame, total = got
        if frame is None:  # not a record here: look for the next one a byte further
            i += 1
            continue
        (stamp,) = _STAMP.unpack_from(data, i)
        yield stamp, frame
        i += 8 + total


def read_tlog(path: str | Path) -> list[tuple[int, bytes]]:
    """(timestamp_us, raw frame) records."""
    return [(stamp, frame.raw) for stamp, frame in iter_tlog(path)]
