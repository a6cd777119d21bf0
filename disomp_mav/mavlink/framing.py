"""MAVLink frames from a byte stream: v1 and v2, signed or not, known ids or not.

A frame's CRC is checked when its message id is in the dialect's table (the CRC needs the
message's CRC_EXTRA): the table is built from the project's dialect (``disomp_mav.dialect``,
ardupilotmega plus the DISOMP messages), so DISOMP frames are checked too. A frame with an
id the table does not know (someone else's custom dialect) is passed on unchecked, as
mavlink-router does. A frame that fails its check is dropped and
the search for the next one starts one byte after its start byte, so one corrupt frame
never costs the next.

Also here: where ``target_system`` and ``target_component`` sit in each known payload,
computed once from pymavlink's message classes, for routing.
"""

from __future__ import annotations

import re
import struct
import sys
from dataclasses import dataclass
from functools import partial

from pymavlink.generator.mavcrc import x25crc

from .. import dialect as _dialect_loader

__all__ = ["Frame", "Framer", "MESSAGE_INFO", "MessageInfo", "crc_ok", "pack", "peek_msgid"]

STX_V1, STX_V2 = 0xFE, 0xFD
_SIGNED = 0x01


@dataclass(frozen=True)
class MessageInfo:
    crc_extra: int
    min_len: int
    target_system_ofs: int | None
    target_component_ofs: int | None


def _build_info() -> dict[int, MessageInfo]:
    out = {}
    token = re.compile(r"(\d*)([a-zA-Z?])")
    for msgid, cls in _dialect_loader.load().mavlink_map.items():
        fmt = cls.unpacker.format.lstrip("<>!=@")
        offsets, ofs = {}, 0
        for name, (count, code) in zip(cls.ordered_fieldnames, token.findall(fmt)):
            offsets[name] = ofs
            ofs += struct.calcsize("<" + (count or "") + code)
        out[msgid] = MessageInfo(cls.crc_extra, ofs, offsets.get("target_system"), offsets.get("target_component"))
    return out


MESSAGE_INFO: dict[int, MessageInfo] = _build_info()


@dataclass(frozen=True)
class Frame:
    """One frame as it arrived (``raw``), and what routing needs of it."""

    raw: bytes
    version: int
    msgid: int
    sysid: int
    compid: int
    payload: bytes
    signed: bool
    known: bool

    def target(self) -> tuple[int, int]:
        """(target_system, target_component); (0, 0) for a broadcast or an unknown id."""
        info = MESSAGE_INFO.get(self.msgid) if self.known else None
        if info is None or info.target_system_ofs is None:
            return 0, 0
        p = self.payload
        ts = p[info.target_system_ofs] if info.target_system_ofs < len(p) else 0  # v2 trims trailing zeros
        tc = 0
        if info.target_component_ofs is not None and info.target_component_ofs < len(p):
            tc = p[info.target_component_ofs]
        return ts, tc


try:  # pymavlink's own fast CRC, when installed (it is one of its dependencies)
    from fastcrc import crc16 as _fastcrc16

    def crc_ok(header_and_payload: bytes, crc: int, crc_extra: int) -> bool:
        return _fastcrc16.mcrf4xx(bytes([crc_extra]), _fastcrc16.mcrf4xx(header_and_payload, 0xFFFF)) == crc
except ImportError:  # pragma: no cover - pymavlink's pure-Python CRC
    _fastcrc16 = None

    def crc_ok(header_and_payload: bytes, crc: int, crc_extra: int) -> bool:
        c = x25crc(header_and_payload)
        c.accumulate(bytes([crc_extra]))
        return c.crc == crc


class Framer:
    """Splits a byte stream into frames; counts what it had to drop."""

    def __init__(self):
        self._buf = bytearray()
        self.frames = 0
        self.dropped = 0        # corrupt frames (bad CRC)
        self.junk_bytes = 0     # bytes skipped while looking for a start byte

    def feed(self, data: bytes, datagram: bool = False) -> list[Frame]:
        """Frames completed by ``data``. With ``datagram`` (UDP), ``data`` holds whole frames:
        whatever is left over is dropped with it instead of waiting for more bytes.

        A datagram that does not parse cleanly front to back (a corrupt frame in it) is parsed
        again as a whole: the frames kept are the most that fit without overlapping, then the
        most bytes covered, then a last frame that ends the datagram, as senders pack them. So
        a corrupt frame whose CRC happens to check (one in 65536) cannot swallow the start of
        the valid frame after it."""
        if datagram and not self._buf:
            one = _one_frame(data)
            if one is not None:  # the usual datagram: one checked v2 frame, nothing else
                self.frames += 1
                return [one]
            clean = Framer()
            frames = clean._feed(data, True)
            if clean.junk_bytes == 0 and clean.dropped == 0:
                self.frames += len(frames)
                return frames
            frames, junk, dropped = self._best_split(memoryview(bytes(data)))
            self.frames += len(frames)
            self.junk_bytes += junk
            self.dropped += dropped
            return frames
        return self._feed(data, datagram)

    def _best_split(self, buf) -> tuple[list[Frame], int, int]:
        """The best frames of one whole datagram (see :meth:`feed`), its junk bytes and its
        corrupt frames (start bytes whose frame failed its CRC)."""
        n = len(buf)
        cand: dict[int, tuple[Frame, int]] = {}
        failed: list[int] = []  # start bytes whose frame failed its CRC
        for i in range(n):
            if buf[i] in (STX_V1, STX_V2):
                got = self._frame_at(buf, i, n, count=False)
                if got is not None and got[0] is not None:
                    cand[i] = got
                elif got is not None:
                    failed.append(i)
        # best[i]: (frames, covered bytes, the last frame ends the datagram) from i on
        best: list[tuple[int, int, bool]] = [(0, 0, False)] * (n + 1)
        take = [False] * (n + 1)
        for i in range(n - 1, -1, -1):
            best[i] = best[i + 1]
            if i in cand:
                fr, total = cand[i]
                rest = best[i + total]
                # an unchecked frame (an id we do not know) counts less than any checked one
                value = (rest[0] + (1 if fr.known else 0), rest[1] + total, rest[2] if rest[1] else i + total == n)
                if value > best[i]:
                    best[i] = value
                    take[i] = True
        frames, spans, i = [], [], 0
        while i < n:
            if take[i]:
                fr, total = cand[i]
                frames.append(fr)
                spans.append((i, i + total))
                i += total
            else:
                i += 1
        covered = sum(b - a for a, b in spans)
        dropped = sum(1 for j in failed if not any(a <= j < b for a, b in spans))
        return frames, n - covered - dropped, dropped

    def _feed(self, data: bytes, datagram: bool) -> list[Frame]:
        self._buf.extend(data)
        out = []
        buf = self._buf
        i = 0
        n = len(buf)
        while i < n:
            got = self._frame_at(buf, i, n)
            if got is None:  # the frame that starts here runs past the bytes we have
                if not datagram:
                    break  # a stream: wait for the rest
                # a datagram holds whole frames: this start byte was noise, not a frame
                self.junk_bytes += 1
                i += 1
                continue
            frame, total = got
            if frame is None:  # no frame starts here
                i += 1
                continue
            inside = False if frame.known else self._known_frame_inside(buf, i + 1, i + total, n)
            if inside is None and not datagram:
                break  # a frame that may be a checked one starts inside it and runs on: wait for the rest
            if inside:
                # An unknown id cannot be checked; when a checked frame starts inside it,
                # the unknown one was noise that happened to start with a start byte.
                self.junk_bytes += 1
                i += 1
                continue
            out.append(frame)
            self.frames += 1
            i += total
        del buf[:i]
        return out

    def _known_frame_inside(self, buf, start: int, end: int, n: int) -> bool | None:
        """Whether a checked frame starts in ``buf[start:end]``; None when one may, but runs
        past the bytes we have (its id is known, or not yet in them)."""
        undecided = False
        for j in range(start, min(end, n)):
            if buf[j] in (STX_V1, STX_V2):
                got = self._frame_at(buf, j, n, count=False)
                if got is None:
                    head = 10 if buf[j] == STX_V2 else 6
                    if n - j < head:
                        undecided = True
                    else:
                        msgid = buf[j + 7] | (buf[j + 8] << 8) | (buf[j + 9] << 16) if head == 10 else buf[j + 5]
                        undecided = undecided or msgid in MESSAGE_INFO
                elif got[0] is not None and got[0].known:
                    return True
        return None if undecided else False

    def frame_at(self, buf, i: int, n: int):
        """(frame or None, length) for a frame starting at ``buf[i]``, without counting what
        is dropped; None when ``buf[:n]`` ends before the frame does."""
        return self._frame_at(buf, i, n, count=False)

    def _frame_at(self, buf, i: int, n: int, count: bool = True):
        """(frame or None, length) for a frame starting at ``i``; None when more bytes are needed."""
        stx = buf[i]
        if stx not in (STX_V1, STX_V2):
            if count:
                self.junk_bytes += 1
            return None, 1
        if stx == STX_V2:
            if n - i < 10:
                return None
            plen, incompat = buf[i + 1], buf[i + 2]
            if incompat & ~_SIGNED:
                if count:
                    self.junk_bytes += 1  # an incompatibility flag we cannot handle: not a frame
                return None, 1
            total = 10 + plen + 2 + (13 if incompat & _SIGNED else 0)
            if n - i < total:
                return None
            sysid, compid = buf[i + 5], buf[i + 6]
            msgid = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
            payload = bytes(buf[i + 10:i + 10 + plen])
            crc = buf[i + 10 + plen] | (buf[i + 11 + plen] << 8)
            hdr_payload = bytes(buf[i + 1:i + 10 + plen])
            signed, version = bool(incompat & _SIGNED), 2
        else:
            if n - i < 8:
                return None
            plen = buf[i + 1]
            total = 6 + plen + 2
            if n - i < total:
                return None
            sysid, compid, msgid = buf[i + 3], buf[i + 4], buf[i + 5]
            payload = bytes(buf[i + 6:i + 6 + plen])
            crc = buf[i + 6 + plen] | (buf[i + 7 + plen] << 8)
            hdr_payload = bytes(buf[i + 1:i + 6 + plen])
            signed, version = False, 1
        info = MESSAGE_INFO.get(msgid)
        if info is not None and not crc_ok(hdr_payload, crc, info.crc_extra):
            if count:
                self.dropped += 1  # resynchronise just after this false start
            return None, 1
        return Frame(bytes(buf[i:i + total]), version, msgid, sysid, compid, payload, signed, info is not None), total


# whole frames already parsed: a frame routed to several readers in one process is the same
# bytes object each time, checked once (parsing is a function of the bytes alone); bounded
_PARSED: dict[bytes, Frame] = {}
_PARSED_MAX = 1024


def _one_frame(data: bytes) -> Frame | None:
    """``data`` as a frame when it is exactly one v2 frame of a known id whose CRC checks;
    None for anything else (which the general parse then takes apart)."""
    if type(data) is not bytes:
        data = bytes(data)
    got = _PARSED.get(data)
    if got is not None:
        return got
    n = len(data)
    if n < 12 or data[0] != STX_V2 or data[2] & ~_SIGNED:
        return None
    plen, signed = data[1], data[2] & _SIGNED
    if n != 12 + plen + (13 if signed else 0):
        return None
    msgid = data[7] | (data[8] << 8) | (data[9] << 16)
    info = MESSAGE_INFO.get(msgid)
    if info is None or not crc_ok(data[1:10 + plen], data[10 + plen] | (data[11 + plen] << 8), info.crc_extra):
        return None
    frame = Frame(data, 2, msgid, data[5], data[6], data[10:10 + plen], bool(signed), True)
    if len(_PARSED) >= _PARSED_MAX:
        _PARSED.clear()
    _PARSED[data] = frame
    return frame


_V2_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_IS_V2: dict[type, bool] = {}  # message class -> its dialect frames MAVLink 2 (and the fast CRC is here)


def pack(msg, mav) -> bytes:
    """``msg`` as a frame from ``mav`` (a pymavlink MAVLink object), its sequence number then
    advanced, as ``MAVLink.send`` does: ``msg.pack`` alone leaves it, so every frame of a
    sender would carry the same number and a reader would count 255 lost between any two.

    An unsigned MAVLink 2 frame is framed here, byte for byte as pymavlink frames it (the
    message class still lays out its payload) in under half the time; signed frames and
    MAVLink 1 go through pymavlink."""
    cls = type(msg)
    v2 = _IS_V2.get(cls)
    if v2 is None:
        v2 = _IS_V2[cls] = _fastcrc16 is not None and sys.modules[cls.__module__].WIRE_PROTOCOL_VERSION == "2.0"
    if not v2 or mav.signing.sign_outgoing:
        raw = msg.pack(mav)
    else:
        msg._pack = partial(_frame_v2, mav.seq, mav.srcSystem, mav.srcComponent, msg._header.msgId)
        raw = cls.pack(msg, mav)
        del msg._pack
    mav.seq = (mav.seq + 1) % 256
    return raw


def _frame_v2(seq: int, sysid: int, compid: int, msgid: int, mav, crc_extra: int, payload: bytes,
              force_mavlink1: bool = False) -> bytes:
    """Stands in for pymavlink's ``MAVLink_message._pack`` on one message: the payload with
    its trailing zeros trimmed (one byte at least), the header, the CRC. The frame is what a
    parse of these bytes gives, so a reader in this process finds it parsed already."""
    plen = len(payload)
    while plen > 1 and payload[plen - 1] == 0:
        plen -= 1
    payload = payload[:plen]
    body = _V2_HEADER.pack(STX_V2, plen, 0, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16)[1:] + payload
    crc = _fastcrc16.mcrf4xx(bytes((crc_extra,)), _fastcrc16.mcrf4xx(body, 0xFFFF))
    raw = b"\xfd" + body + _CRC.pack(crc)
    info = MESSAGE_INFO.get(msgid)
    if info is not None and info.crc_extra == crc_extra:  # the id as our dialect checks it
        if len(_PARSED) >= _PARSED_MAX:
            _PARSED.clear()
        _PARSED[raw] = Frame(raw, 2, msgid, sysid, compid, payload, False, True)
    return raw


def peek_msgid(raw: bytes) -> int | None:
    """The message id of a whole frame from its header alone (no CRC check)."""
    if len(raw) >= 10 and raw[0] == STX_V2:
        return raw[7] | (raw[8] << 8) | (raw[9] << 16)
    if len(raw) >= 6 and raw[0] == STX_V1:
        return raw[5]
    return None
