"""What every ``disomp`` command shares: one-line errors and argument checks."""

from __future__ import annotations

import argparse
import math
import sys

from disomp_mav.mavlink.url import URL_HELP, UrlError, parse_url
from disomp_mav.scenario import MAX_STEPS, ScenarioError

__all__ = ["UserError", "OneLineParser", "positive_int", "steps_int", "seed_int", "speedup", "positive_float",
           "finite_float", "nonnegative_float", "home", "url", "sysid", "gcs_sysid", "sysid_url", "name_address",
           "name_sysid", "name_value", "planner_name", "planner_list", "add_clock_args"]


class UserError(ScenarioError):
    """Bad input from the command line: printed as one line, exit status 2."""


def _with_admits(kwargs: dict) -> dict:
    """An option's keywords, its help ending with what its type admits."""
    admits = getattr(kwargs.get("type"), "admits", None)
    if admits and kwargs.get("help") is not argparse.SUPPRESS:
        kwargs["help"] = f"{kwargs['help']} [{admits}]" if kwargs.get("help") else f"[{admits}]"
    return kwargs


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose refusals are one line on stderr, exit status 2, as the
    command's other errors are (argparse's own prints the whole usage first); each option's
    help ends with what its type admits (the type's ``admits`` text)."""

    def add_argument(self, *args, **kwargs):
        return super().add_argument(*args, **_with_admits(kwargs))

    def add_mutually_exclusive_group(self, **kwargs):
        group = super().add_mutually_exclusive_group(**kwargs)
        plain = group.add_argument
        group.add_argument = lambda *args, **kw: plain(*args, **_with_admits(kw))
        return group

    def error(self, message: str):
        text = " ".join(message.split())  # a value quoted in the message never breaks the line
        self.exit(2, f"{self.prog}: error: {text} (--help for usage)\n")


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


def finite_float(text: str) -> float:
    """A finite number (NaN and inf refused)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = finite_float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return v


speedup = positive_float  # virtual seconds per wall second


def home(text: str) -> tuple[float, float, float]:
    """LAT,LON,ALT_M: a WGS84 position, the altitude AMSL in metres (-500..9000)."""
    parts = text.split(",")
    try:
        lat, lon, alt = (float(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LAT,LON,ALT_M, got {text!r}") from None
    if not (all(math.isfinite(v) for v in (lat, lon, alt)) and -90 <= lat <= 90 and -180 <= lon <= 180
            and -500 <= alt <= 9000):
        raise argparse.ArgumentTypeError(f"{text!r} is not a WGS84 position (latitude -90..90, longitude "
                                         "-180..180, altitude -500..9000 m)")
    return lat, lon, alt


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


def sysid_url(text: str) -> tuple[int, str]:
    """SYSID=URL: a UAV's system id and a link address."""
    sid, sep, addr = text.partition("=")
    if not sep or not addr:
        raise argparse.ArgumentTypeError(f"expected SYSID=URL, got {text!r}")
    return sysid(sid), url(addr)


def name_address(text: str) -> tuple[str, str]:
    """NAME=HOST:PORT: an endpoint's name and where it is (the router checks the name)."""
    name, sep, addr = text.partition("=")
    if not sep or not name or not addr:
        raise argparse.ArgumentTypeError(f"expected NAME=HOST:PORT, got {text!r}")
    return name, addr


def name_sysid(text: str) -> tuple[str, int]:
    """NAME=SYSID: an endpoint and the UAV it is onboard."""
    name, sep, sid = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=SYSID, got {text!r}")
    return name, sysid(sid)


def name_value(text: str) -> tuple[str, float]:
    """NAME=VALUE with a finite number: a parameter at start (the name upper-cased)."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        v = finite_float(value)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with a finite number, got {text!r}") from None
    return name.strip().upper(), v


def planner_name(text: str) -> str:
    """A planner that can be flown: a built-in or installed name, or module:Class."""
    from disomp_mav.planners import PlannerError, planner_class

    name = text.strip()
    try:
        planner_class(name)
    except PlannerError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    return name


def planner_list(text: str) -> list[str]:
    """Comma-separated planners, each one :func:`planner_name` takes."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise argparse.ArgumentTypeError("no planner given")
    return [planner_name(p) for p in names]


def _admits(fn, text: str):
    fn.admits = text
    return fn


for _fn, _text in ((steps_int, f"1..{MAX_STEPS:,}"), (positive_int, ">= 1"), (seed_int, ">= 0"),
                   (finite_float, "a finite number"), (positive_float, "a finite number > 0"),
                   (nonnegative_float, "a finite number >= 0"), (home, "latitude -90..90, longitude -180..180, altitude -500..9000 m"),
                   (sysid, "1..250"), (gcs_sysid, "1..255"), (sysid_url, "SYSID 1..250"), (name_sysid, "SYSID 1..250"),
                   (name_value, "a finite VALUE")):
    _admits(_fn, _text)


def add_clock_args(p: argparse.ArgumentParser) -> None:
    """--speedup, and how a launcher hands its processes one clock: a fixed origin, or a file
    that will hold it once every process has said it is ready (by creating its ready file)."""
    p.add_argument("--speedup", type=speedup, default=1.0, help="virtual seconds per wall second")
    p.add_argument("--wall-origin", type=finite_float, default=None, help=argparse.SUPPRESS)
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


def interrupted_record(result, out, command: str) -> int:
    """An interrupted SITL run or flight (``result.interrupted`` set): the record of the steps
    it flew written (no mission.png: drawing it takes longer than a stop should), one line
    saying so; the status of an interrupt."""
    from ..sitl import write_sitl

    write_sitl(result, out, plot=False)
    stop = result.interrupted
    print(f"{command}: interrupted at step {stop['steps_done']} of {stop['steps']} (t_s {stop['t_s']:g}): "
          f"the record of the steps flown is in {out}", file=sys.stderr)
    return 130


__all__ += ["interrupted_record"]
