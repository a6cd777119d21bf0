"""Telemetry logs (tlogs) read back: every record, what was damaged and where, and per
source (sysid, compid) what arrived and what the MAVLink sequence numbers say was lost.

Records are split by the project's :class:`~disomp_mav.mavlink.framing.Framer` (a record is
a frame only when its CRC checks); the messages an analysis needs are decoded by pymavlink
(its ardupilotmega dialect plus ours), every other one is only counted, so a log of a million
messages reads in seconds. A stretch of bytes that is no record (a corrupt or overwritten
part) is reported with its byte offset and length, and reading goes on at the next record; a
record cut short at the end (a writer that was killed) is reported too. Nothing is dropped
without being said.
"""

from __future__ import annotations

import struct
from array import array
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..mavlink.framing import Framer

__all__ = ["Damage", "SourceStats", "LogScan", "scan_tlog", "DECODED", "GAP_US"]

_STAMP = struct.Struct(">Q")
STAMP_MAX_US = 32_503_680_000_000_000   # a tlog stamp (microseconds since 1970) before the year 3000
GAP_US = 1_000_000   # a source silent for longer than this (log time) has a gap
# what an analysis reads field by field; the rest is counted by id
DECODED = frozenset((
    "HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "STATUSTEXT", "PARAM_VALUE", "COMMAND_LONG",
    "COMMAND_INT", "COMMAND_ACK", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ITEM_REACHED",
    "MISSION_ACK", "SYSTEM_TIME", "DISOMP_TARGET_STATUS", "DISOMP_TARGET_REPORT", "GPS_RAW_INT", "EXTENDED_SYS_STATE",
))


@dataclass(frozen=True)
class Damage:
    offset: int      # byte offset in the file where the bytes that are no record begin
    length: int      # how many bytes were skipped
    kind: str        # "corrupt" (the reading went on) or "truncated" (the file ends inside a record)


@dataclass
class SourceStats:
    """What one (sysid, compid) sent, as the log holds it.

    The sequence number counts modulo 256, so across a silence longer than 256 frames' time
    it cannot say how many were lost: where it says some were (it does not follow on), the
    loss is the count that the source's own mean rate (outside its silences) expects, to the
    nearest number the sequence allows, and is counted in ``lost_estimated`` too (:meth:`settle`,
    at the end of the log). A source that went quiet and numbers on lost nothing; one that
    rebooted across a silence (its numbers start again) is counted as if it had lost frames."""

    messages: int = 0
    lost: int = 0                       # frames the sequence numbers skip
    lost_estimated: int = 0             # of which, across silences, from the source's rate
    duplicates: int = 0                 # frames whose number repeats the one before
    losses: list[tuple[int, int]] = field(default_factory=list)  # (stamp_us, frames lost just before it)
    types: Counter = field(default_factory=Counter)
    first_us: int | None = None
    last_us: int | None = None
    longest_gap_us: int = 0             # the longest silence between two of its frames (log time)
    longest_gap_from_us: int | None = None
    gaps: int = 0                       # silences longer than GAP_US
    stamps: array = field(default_factory=lambda: array("q"))  # every frame's stamp, for gaps on another clock
    _seq: int | None = None
    _silences: list[tuple[int, int, int]] = field(default_factory=list)  # (index in losses or -1, stamp_us, length_us)

    def seen(self, seq: int, stamp_us: int, kind: str) -> None:
        dt = 0 if self.last_us is None else stamp_us - self.last_us
        if dt > self.longest_gap_us:
            self.longest_gap_us, self.longest_gap_from_us = dt, self.last_us
        silent = dt > GAP_US
        if silent:
            self.gaps += 1
        if self._seq is not None:
            if seq == self._seq and not silent:
                self.duplicates += 1  # the same frame logged twice (a router's merged log of two links)
            else:
                gap = (seq - self._seq - 1) % 256
                if gap:
                    self.lost += gap
                    self.losses.append((stamp_us, gap))
                if silent:
                    self._silences.append((len(self.losses) - 1 if gap else -1, stamp_us, dt))
        self._seq = seq
        self.stamps.append(stamp_us)
        self.messages += 1
        self.types[kind] += 1
        if self.first_us is None:
            self.first_us = stamp_us
        self.last_us = stamp_us

    def silences(self, rate: float = 1.0, over_us: int = GAP_US) -> int:
        """Silences longer than ``over_us`` of a clock that runs ``rate`` times the log's, and
        longer than twice the source's usual (median) interval: a ground station that
        heartbeats once a second of the host, in a log at speed-up 10, is not silent between."""
        if len(self.stamps) < 2:
            return 0
        dt = np.diff(np.frombuffer(self.stamps, dtype=np.int64)) * rate
        return int((dt > max(over_us, 2.0 * float(np.median(dt)))).sum())

    def settle(self) -> None:
        """Fill in the losses across silences from the source's rate (see the class docstring)."""
        if not self._silences or self.first_us is None:
            return
        quiet = sum(dt for _, _, dt in self._silences)
        talking = (self.last_us - self.first_us - quiet) / 1e6
        frames = self.messages - 1 - len(self._silences)
        if talking <= 0 or frames <= 0:
            return
        rate = frames / talking
        for index, stamp, dt in self._silences:
            if index < 0:
                continue  # the numbers follow on: the source was silent, nothing was lost
            seq_gap = self.losses[index][1]
            wraps = max(0, round((dt / 1e6 * rate - 1 - seq_gap) / 256))
            if wraps:
                extra = 256 * wraps
                self.lost += extra
                self.lost_estimated += extra
                self.losses[index] = (stamp, seq_gap + extra)
        self.losses.sort()
        self._silences = []


@dataclass
class LogScan:
    path: str
    records: int = 0
    bytes: int = 0
    damage: list[Damage] = field(default_factory=list)
    sources: dict[tuple[int, int], SourceStats] = field(default_factory=dict)
    undecoded: int = 0                  # frames of ids no dialect we read knows


def _dialect():
    from .. import dialect

    return dialect.load()


def scan_tlog(path: str | Path, on_message=None, progress=None, on_frame=None, frame_ids=None) -> LogScan:
    """Read ``path`` record by record. ``on_message(stamp_us, msg)`` gets every decoded message
    of the :data:`DECODED` types (pymavlink objects, with ``get_srcSystem()``...);
    ``on_frame(stamp_us, frame)`` every record's frame (:class:`~disomp_mav.mavlink.framing.Frame`)
    whose message id is in ``frame_ids`` (default: every one);
    ``progress(bytes_done)`` is called now and then."""
    p = Path(path)
    data = memoryview(p.read_bytes())
    n = len(data)
    scan = LogScan(str(p), bytes=n)
    framer = Framer()
    D = _dialect()
    rx = D.MAVLink(None)
    rx.robust_parsing = True
    names = {msgid: cls.msgname for msgid, cls in D.mavlink_map.items()}
    decode_ids = {msgid for msgid, name in names.items() if name in DECODED}
    i = 0
    bad_from = None
    last_stamp = None
    next_progress = 1 << 20
    while i < n:
        got = framer.frame_at(data, i + 8, n) if i + 8 < n else None
        if got is None:
            scan.damage.append(Damage(bad_from if bad_from is not None else i, n - (bad_from if bad_from is not None else i),
                                      "truncated" if bad_from is None else "corrupt"))
            bad_from = None
            break
        frame, total = got
        stamp = _STAMP.unpack_from(data, i)[0] if frame is not None else None
        # a record also needs a timestamp of this era (before the year 3000) that follows the
        # last one (within a day): a frame-like run of bytes inside a damaged stretch is not
        # taken for a record
        if frame is None or stamp > STAMP_MAX_US or (
                last_stamp is not None and not last_stamp - 1_000_000 <= stamp <= last_stamp + 86_400_000_000):
            if bad_from is None:
                bad_from = i
            i += 1
            continue
        if bad_from is not None:
            scan.damage.append(Damage(bad_from, i - bad_from, "corrupt"))
            bad_from = None
        last_stamp = stamp
        raw = frame.raw
        seq = raw[4] if frame.version == 2 else raw[2]
        kind = names.get(frame.msgid)
        key = (frame.sysid, frame.compid)
        src = scan.sources.get(key)
        if src is None:
            src = scan.sources[key] = SourceStats()
        src.seen(seq, stamp, kind or f"ID_{frame.msgid}")
        if on_frame is not None and (frame_ids is None or frame.msgid in frame_ids):
            on_frame(stamp, frame)
        if kind is None:
            scan.undecoded += 1
        elif on_message is not None and frame.msgid in decode_ids:
            try:
                msg = rx.decode(bytearray(raw))
            except D.MAVError:
                msg = None
            if msg is not None:
                on_message(stamp, msg)
        scan.records += 1
        i += 8 + total
        if progress is not None and i >= next_progress:
            progress(i)
            next_progress = i + (1 << 20)
    for src in scan.sources.values():
        src.settle()
    if progress is not None:
        progress(n)
    return scan
