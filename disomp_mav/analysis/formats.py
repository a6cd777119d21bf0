"""What kind of log a file is, from its first bytes: a tlog, an ArduPilot DataFlash log (binary
``.bin`` or text ``.log``), a PX4 ULog, or none of these, said in one line with what it looks like.

    kind = sniff("00000001.BIN")     # "tlog", "dataflash", "dataflash-text" or "ulog"

The name's extension is not trusted (a ``.log`` may be DataFlash text or a tlog renamed);
the content decides. A tlog is a record (an 8-byte big-endian microsecond stamp, then one
MAVLink frame whose CRC checks) at the start of the file or within its first 4 KiB (a log
whose head was damaged); DataFlash binary starts with its FMT record (0xA3 0x95 0x80);
DataFlash text with an ``FMT,`` line; ULog with its magic ``ULog\\x01\\x12\\x35``.
"""

from __future__ import annotations

import contextlib
import io
import string
from pathlib import Path

from ..mavlink.framing import Framer

__all__ = ["LogFormatError", "sniff", "quiet", "KINDS"]

KINDS = ("tlog", "dataflash", "dataflash-text", "ulog")
ULOG_MAGIC = b"ULog\x01\x12\x35"
DATAFLASH_FMT = b"\xa3\x95\x80"
HEAD_BYTES = 4096
_PRINTABLE = set(string.printable.encode())
# other files a user may hand over by mistake, by their magic
_MAGIC = ((b"\x89PNG", "a PNG image"), (b"\x1f\x8b", "gzip-compressed data (decompress it first)"),
          (b"PK\x03\x04", "a zip archive (unpack it first)"), (b"%PDF", "a PDF document"),
          (b"\x7fELF", "an executable (ELF)"), (b"BZh", "bzip2-compressed data (decompress it first)"),
          (b"\xfd7zXZ", "xz-compressed data (decompress it first)"), (b"SQLite format 3", "an SQLite database"))


class LogFormatError(ValueError):
    """A file that is no log of a kind :func:`sniff` knows; the message is one line."""


def _is_tlog(head: bytes) -> bool:
    framer = Framer()
    n = len(head)
    for i in range(0, max(0, n - 8 - 12) + 1):
        if head[i + 8] not in (0xFD, 0xFE):
            continue
        got = framer.frame_at(memoryview(head), i + 8, n)
        if got is not None and got[0] is not None:
            return True
    return False


def sniff(path: str | Path) -> str:
    """The kind of log ``path`` holds (one of :data:`KINDS`); :class:`LogFormatError` when it is
    none, saying what it looks like; OSError when it cannot be read."""
    p = Path(path)
    with p.open("rb") as fh:
        head = fh.read(HEAD_BYTES)
    if not head:
        raise LogFormatError(f"{p}: an empty file, no log")
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head.startswith(DATAFLASH_FMT):
        return "dataflash"
    if head.lstrip(b"\xef\xbb\xbf").startswith(b"FMT,"):
        return "dataflash-text"
    if len(head) >= 8 + 12 and _is_tlog(head):
        return "tlog"
    if DATAFLASH_FMT in head:
        return "dataflash"  # a head damaged before its first format record
    for magic, what in _MAGIC:
        if head.startswith(magic):
            raise LogFormatError(f"{p}: {what}, not a tlog, DataFlash log or ULog")
    if all(b in _PRINTABLE for b in head[:512]):
        line = head.strip().splitlines()[0][:60].decode("ascii", errors="replace") if head.strip() else ""
        raise LogFormatError(f"{p}: {_text_kind(line)} (it starts {line!r}), not a tlog, DataFlash log or ULog")
    raise LogFormatError(f"{p}: {len(head) if len(head) < HEAD_BYTES else 'over 4 KiB of'} bytes that are no tlog record, "
                         f"DataFlash or ULog header (it starts {head[:8].hex(' ')})")


def _text_kind(line: str) -> str:
    if line.lstrip().startswith(("{", "[")):
        return "a JSON text"
    if line.count(",") >= 2:
        return "a CSV text"
    return "a text file"


@contextlib.contextmanager
def quiet(said: io.StringIO):
    """What a reader of a log prints (pymavlink's DataFlash index is compiled code that writes
    to the process's own stdout; pyulog prints its warnings), caught into ``said`` instead of
    the user's terminal."""
    import os
    import sys
    import tempfile

    with tempfile.TemporaryFile(mode="w+b") as tmp, contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
        for f in (sys.__stdout__, sys.__stderr__):
            if f is not None:
                f.flush()
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(tmp.fileno(), 1)
            os.dup2(tmp.fileno(), 2)
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            said.write(tmp.read(1 << 20).decode("utf-8", errors="replace"))
