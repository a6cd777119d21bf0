"""The ``disomp`` command: one module per subcommand, each a thin wrapper over a library
function (pyulog's way); this module assembles them and turns bad input into one line."""

from __future__ import annotations

import argparse
import sys

from disomp_mav.mavlink.links import LinkError
from disomp_mav.mavlink.url import UrlError
from disomp_mav.scenario import ScenarioError

from ..drivers import ConfigError
from . import agent, benchmark, campaign, fly, router, run, scenario, sitl, vehicle, world

__all__ = ["main"]

_COMMANDS = (run, campaign, benchmark, sitl, fly, agent, vehicle, router, world, scenario)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="disomp", description="DISOMP cooperative search-and-attack planning for fixed-wing UAVs.")
    sub = ap.add_subparsers(dest="command", required=True)
    for mod in _COMMANDS:
        mod.add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, ConfigError, UrlError, LinkError) as exc:
        print(f"disomp: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = exc.filename or ""
        print(f"disomp: error: {where}{': ' if where else ''}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("disomp: interrupted", file=sys.stderr)
        return 130
