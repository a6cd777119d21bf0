"""The ``disomp`` command: one module per subcommand, each a thin wrapper over a library
function (pyulog's way); this module assembles them and turns bad input into one line."""

from __future__ import annotations

import argparse
import sys

from disomp_mav.mavlink.links import LinkError
from disomp_mav.mavlink.url import UrlError
from disomp_mav.scenario import ScenarioError

from ..drivers import ConfigError
from .common import OneLineParser
from . import agent, analyze, arduplane, benchmark, campaign, export, fly, plan, router, run, scenario, sitl, upload, vehicle, world

__all__ = ["main", "parse_args"]

_COMMANDS = (run, campaign, benchmark, plan, export, upload, analyze, sitl, fly, agent, vehicle, arduplane, router, world, scenario)


def _parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="disomp", description="DISOMP cooperative search-and-attack planning for fixed-wing UAVs.")
    sub = ap.add_subparsers(dest="command", required=True)
    for mod in _COMMANDS:
        mod.add_parser(sub)
    return ap


# Options whose value may start with '-' (a southern latitude): argparse would take
# "--home -35.36,149.16,584" for two options; written as "--home=-35.36,..." it is one.
_SIGNED_VALUE_OPTIONS = ("--home",)


def _join_signed_values(argv: list[str]) -> list[str]:
    out, i = [], 0
    while i < len(argv):
        tok = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if tok in _SIGNED_VALUE_OPTIONS and nxt is not None and len(nxt) > 1 and nxt[0] == "-" and (nxt[1].isdigit() or nxt[1] == "."):
            out.append(f"{tok}={nxt}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The command line as the commands get it: every value typed and checked, or SystemExit
    (2 after one line on stderr; 0 after --help)."""
    return _parser().parse_args(_join_signed_values(list(argv)))


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exc:  # --help (0), or a refusal already said in one line (2)
        return exc.code if isinstance(exc.code, int) else 2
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
