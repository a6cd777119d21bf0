"""Reading the files users hand us (scenarios, router configs, signing keys): bounded in
size, so a device such as ``/dev/zero`` or a huge file is refused instead of read forever,
and every failure one line naming the file."""

from __future__ import annotations

import tomllib
from pathlib import Path

__all__ = ["InputError", "MAX_TOML_BYTES", "read_bounded", "read_toml"]

MAX_TOML_BYTES = 16 * 2**20  # far more than any scenario or router config (paper.toml: 2 KiB)


class InputError(ValueError):
    """A file that cannot be used; the message is one line starting with its path."""


def read_bounded(path: str | Path, limit: int) -> bytes:
    """The file's bytes, at most ``limit`` of them; more is an error, as is a missing or
    unreadable file. Reads through pipes and devices too, never more than ``limit`` + 1 bytes."""
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise InputError(f"{path}: larger than {limit:,} bytes; not a file of this kind")
    return data


def read_toml(path: str | Path, limit: int = MAX_TOML_BYTES) -> dict:
    """A TOML file's tables: read within ``limit`` bytes, UTF-8, parsed, or InputError."""
    data = read_bounded(path, limit)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {' '.join(str(exc).split())}") from None
