"""The ``disomp`` command's parser and dispatch: one module per subcommand, each a thin wrapper
over a library function (pyulog's way); this module assembles them and turns bad input into
one line."""

from __future__ import annotations

import argparse
import importlib
import sys

from disomp_mav.pool import stops_held

from disomp_mav.mavlink.links import LinkError
from disomp_mav.mavlink.url import UrlError
from disomp_mav.scenario import ScenarioError

from ..drivers import ConfigError
from .common import OneLineParser
from . import agent, analyze, arduplane, benchmark, campaign, export, fly, plan, router, run, scenario, sitl, upload, vehicle, world

__all__ = ["run", "parse_args", "EXAMPLES"]

_COMMANDS = (run, campaign, benchmark, plan, export, upload, analyze, sitl, fly, agent, vehicle, arduplane, router, world, scenario)


# One or two ways to call each command, as its --help ends.
EXAMPLES = {
    "run": ["disomp run --scenario paper-case4 --planner disomp+ --steps 500 --out runs/case4"],
    "campaign": ["disomp campaign --scenario paper --planners disomp,disomp+,random --seeds 0-9 --steps 200 "
                 "--out runs/campaign"],
    "benchmark": ["disomp benchmark --scenarios paper --seeds 1000-1004 --steps 200 --out runs/benchmark"],
    "plan": ["disomp plan --scenario paper-case4 --planner disomp+ --steps 300 --out runs/plan"],
    "export": ["disomp export runs/case4 --uav 1 --format plan --firmware ardupilot --out uav1.plan",
               "disomp export runs/case4 --format geojson --out case4.geojson"],
    "upload": ["disomp upload uav1.plan --connect tcp:127.0.0.1:5760"],
    "download": ["disomp download --connect tcp:127.0.0.1:5760 --out held.plan"],
    "analyze": ["disomp analyze runs/paper/tlogs/merged.tlog --out runs/paper/analysis",
                "disomp analyze logs/00000001.BIN --scenario paper --out analysis"],
    "sitl": ["disomp sitl --scenario paper --steps 500 --out runs/paper",
             "disomp sitl --realtime --speedup 10 --steps 100 --gcs udpout:127.0.0.1:14550 --out runs/rt"],
    "fly": ["disomp fly --connect 1=udpin:127.0.0.1:14551 --connect 2=udpin:127.0.0.1:14561 --steps 30 --out runs/fly",
            "disomp fly --launch-arduplane --steps 30 --speedup 10 --out runs/fly"],
    "agent": ["disomp agent --sysid 1 --connect udpout:127.0.0.1:14601 --steps 100"],
    "vehicle": ["disomp vehicle --sysid 1 --home=-35.363261,149.165230,584 --connect udpin:127.0.0.1:14551"],
    "arduplane": ["disomp arduplane --sysid 1 --connect udpout:127.0.0.1:14601 --steps 100"],
    "router": ["disomp router --udpin uav1=127.0.0.1:14601 --onboard uav1=1"],
    "world": ["disomp world --connect udpout:127.0.0.1:14600 --steps 100"],
    "scenario": ["disomp scenario paper-case4", "disomp scenario --fields"],
}


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """--help with each option's default where it has one (not for a flag, nor where its help
    says its default itself), and the examples kept as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        if (not action.option_strings or any(action.default is v for v in (None, False, argparse.SUPPRESS))
                or "%(default)" in text
                or "default" in text):
            return text
        return f"{text} (default: %(default)s)"


def _parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="disomp", description="DISOMP cooperative search-and-attack planning for fixed-wing UAVs.",
                       formatter_class=HelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    for mod in _COMMANDS:
        mod.add_parser(sub)
    said = {a.dest: a.help for a in sub._choices_actions}
    for name, p in sub.choices.items():
        p.formatter_class = HelpFormatter
        if not p.description and said.get(name):
            p.description = said[name][0].upper() + said[name][1:] + "."
        if name in EXAMPLES and not p.epilog:
            p.epilog = "examples:\n" + "\n".join(f"  {e}" for e in EXAMPLES[name])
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


# What each long-running command imports as it starts, imported first, where a stop ends the
# program at once (or, called in another program, is held): a library that catches every
# exception while it loads (pymavlink's mavutil, around its curses import) would swallow an
# interrupt that came then, and the command would run on.
_MAVLINK = ("pymavlink.mavutil",)
PRELOAD = {
    "sitl": ("sim_bridge.sitl", "sim_bridge.realtime", "disomp_mav.progress", *_MAVLINK),
    "fly": ("sim_bridge.fly", *_MAVLINK),
    "agent": ("sim_bridge.fly", *_MAVLINK),
    # scipy.stats for the tests of differences at the end, which an interrupt must not wait on
    "benchmark": ("disomp_mav.benchmark", "disomp_mav.progress", "scipy.stats"),
    "campaign": ("disomp_mav.campaign", "scipy.stats"),
    "world": ("sim_bridge.world", "sim_bridge.drivers", *_MAVLINK),
    "vehicle": ("vehicles.vehicle", "vehicles.drivers", *_MAVLINK),
    "router": ("sim_bridge.drivers", *_MAVLINK),
    "arduplane": ("sim_bridge.firmware", *_MAVLINK),
    "upload": _MAVLINK, "download": _MAVLINK, "analyze": _MAVLINK,
}


def run(argv: list[str], hold=stops_held) -> int:
    """One command line, parsed and run: its exit status (2 after a one-line refusal).
    ``hold`` is what a stop does while the command's modules import (see PRELOAD)."""
    try:
        args = parse_args(argv)
    except SystemExit as exc:  # --help (0), or a refusal already said in one line (2)
        return exc.code if isinstance(exc.code, int) else 2
    with hold():   # see PRELOAD
        for name in PRELOAD.get(args.command, ()):
            importlib.import_module(name)
    try:
        return args.func(args)
    except (ScenarioError, ConfigError, UrlError, LinkError) as exc:
        print(f"disomp: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = exc.filename or ""
        print(f"disomp: error: {where}{': ' if where else ''}{exc.strerror or exc}", file=sys.stderr)
        return 2
