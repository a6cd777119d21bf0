"""The planners a run can fly: the built-in ones by name, and any other as a plug-in.

A planner is a subclass of :class:`~disomp_mav.planners.base.Agent` (docs/planners.md shows
one written outside the project): ``base`` holds what every planner shares (with ``safety``,
``targets`` and ``observation``), one module each the built-in ones (``disomp``,
``disomp_plus``, ``front``, ``scan``, ``random_walk``). Every command's ``--planner`` (``run``, ``sitl``, ``fly``,
``agent``, ``plan``, and ``benchmark``/``campaign``'s ``--planners``) takes

- a built-in name: ``disomp``, ``disomp+``, ``front``, ``scan``, ``scan-full``, ``random``;
- the name of an entry point in the ``disomp.planners`` group of an installed package
  (in its pyproject.toml: ``[project.entry-points."disomp.planners"]`` ``mine = "mypkg.planner:MyAgent"``);
- or ``module:Class``, the class in any importable module (``mypkg.planner:MyAgent``).

A name that is none of these, a module that does not import, or a class that is no Agent is
refused in one line. The name given is what the run's outputs call the planner.
"""

from __future__ import annotations

import importlib
from importlib.metadata import EntryPoint, entry_points

from .base import Agent, Decision, Observation, TargetSighting, ThreatSighting
from .disomp import DisompAgent
from .disomp_plus import DisompPlusAgent
from .front import FrontAgent
from .random_walk import RandomAgent
from .scan import ScanAgent, ScanFullAgent

__all__ = ["ENTRY_POINT_GROUP", "PLANNERS", "PlannerError", "installed", "known", "planner_class", "make_agent", "Agent",
           "Decision", "Observation", "TargetSighting", "ThreatSighting", "DisompAgent", "DisompPlusAgent", "ScanAgent",
           "ScanFullAgent", "RandomAgent", "FrontAgent"]

ENTRY_POINT_GROUP = "disomp.planners"
PLANNERS: dict[str, type[Agent]] = {"disomp": DisompAgent, "disomp+": DisompPlusAgent, "front": FrontAgent,
                                    "scan": ScanAgent, "scan-full": ScanFullAgent, "random": RandomAgent}


class PlannerError(ValueError):
    """A planner that cannot be flown; the message is one line."""


def installed() -> dict[str, EntryPoint]:
    """The planners installed packages declare, by entry-point name (a built-in name wins)."""
    return {ep.name: ep for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name not in PLANNERS}


def known() -> list[str]:
    """Every planner name this installation knows: the built-in ones, then the installed."""
    return [*PLANNERS, *sorted(installed())]


def _why(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def planner_class(name: str) -> type[Agent]:
    """The Agent subclass ``name`` stands for (see the module docstring)."""
    if name in PLANNERS:
        return PLANNERS[name]
    eps = installed()
    if name in eps:
        where = f"entry point {name!r} ({eps[name].value})"
        try:
            cls = eps[name].load()
        except Exception as e:  # a plug-in's own import error, said in one line
            raise PlannerError(f"planner {name!r}: {where} does not load: {_why(e)}") from None
    elif ":" in name:
        module, _, attr = name.partition(":")
        where = f"{attr!r} of module {module!r}"
        if not module or not attr:
            raise PlannerError(f"planner {name!r}: give it as module:Class")
        try:
            obj = importlib.import_module(module)
        except Exception as e:
            raise PlannerError(f"planner {name!r}: module {module!r} does not import: {_why(e)}") from None
        for part in attr.split("."):
            obj = getattr(obj, part, None)
            if obj is None:
                raise PlannerError(f"planner {name!r}: module {module!r} has no {attr!r}")
        cls = obj
    else:
        raise PlannerError(f"unknown planner {name!r} (known: {', '.join(known())}; or module:Class)")
    if not (isinstance(cls, type) and issubclass(cls, Agent)):
        raise PlannerError(f"planner {name!r}: {where} is not a subclass of disomp_mav.planners.Agent")
    if getattr(cls, "__abstractmethods__", None):
        raise PlannerError(f"planner {name!r}: {where} does not define {', '.join(sorted(cls.__abstractmethods__))}")
    return cls


def make_agent(planner: str, uav_id: int, scenario, grid) -> Agent:
    """A fresh agent of the named planner for one UAV."""
    agent = planner_class(planner)(uav_id, scenario, grid)
    agent.planner = planner
    return agent
