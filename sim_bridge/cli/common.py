"""What every ``disomp`` command shares: one-line errors and argument checks."""

from __future__ import annotations

import argparse
import math

from disomp_mav.mavlink.url import URL_HELP, UrlError, parse_url
from disomp_mav.scenario import MAX_STEPS, ScenarioError

__all__ = ["UserError", "positive_int", "steps_int", "seed_int", "speedup", "url", "sysid", "gcs_sysid", "add_clock_args"]


class UserError(ScenarioError):
    """Bad input from the command line: printed as one line, exit status 2."""


def _whole(text: str, lo: int, hi: int | None = None) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < lo:
        raise argparse.ArgumentTypeError(f"must be >= {lo}, got {v}")
    if hi is not None and v > hi:
        raise argparse.ArgumentTypeError(f"must be <= {hi:,}, got {v:,}")
    return v


def steps_int(text: str) -> int:
    """A run's steps: 1..MAX_STEPS."""
    return _whole(text, 1, MAX_STEPS)


def positive_int(text: str) -> int:
    return _whole(text, 1)


def seed_int(text: str) -> int:
    return _whole(text, 0)


def speedup(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def _system_id(text: str, hi: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a system id, got {text!r}") from None
    if not 1 <= v <= hi:
        raise argparse.ArgumentTypeError(f"must be 1..{hi}, got {v}")
    return v


def sysid(text: str) -> int:
    """A UAV's system id: 1..250."""
    return _system_id(text, 250)


def gcs_sysid(text: str) -> int:
    """A ground station's system id: 1..255."""
    return _system_id(text, 255)


def url(text: str) -> str:
    try:
        parse_url(text)
    except UrlError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def add_clock_args(p: argparse.ArgumentParser) -> None:
    """--speedup, and how a launcher hands its processes one clock: a fixed origin, or a file
    that will hold it once every process has said it is ready (by creating its ready file)."""
    p.add_argument("--speedup", type=speedup, default=1.0, help="virtual seconds per wall second")
    p.add_argument("--wall-origin", type=float, default=None, help=argparse.SUPPRESS)
    p.add_argument("--wall-origin-file", default=None, help=argparse.SUPPRESS)
    p.add_argument("--ready-file", default=None, help=argparse.SUPPRESS)


def shared_pacer(args, name: str, timeout_s: float = 120.0):
    """The pacer of this process: say it is ready, then wait for the clock's origin if a
    launcher is to give it (see :func:`add_clock_args`)."""
    import time
    from pathlib import Path

    from disomp_mav.mavlink.clock import Pacer

    if args.ready_file:
        Path(args.ready_file).touch()
    origin = args.wall_origin
    if args.wall_origin_file:
        f = Path(args.wall_origin_file)
        t_end = time.monotonic() + timeout_s
        while not f.exists():
            if time.monotonic() > t_end:
                raise UserError(f"--wall-origin-file: {f} did not appear within {timeout_s:g} s")
            time.sleep(0.02)
        origin = float(f.read_text())
    return Pacer(args.speedup, origin, name=name)


__all__ += ["shared_pacer"]


__all__ += ["URL_HELP"]


def stop_on_sigterm() -> None:
    """Let SIGTERM end a long-running command as Ctrl-C does: cleanly, through its finally blocks."""
    import signal

    def _term(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _term)


__all__ += ["stop_on_sigterm"]
