"""DISOMP: distributed intelligent self-organised mission planning for fixed-wing UAVs.

The planner core (the scenario model, the paper's modules in ``paper``, the planners and
their plug-in registry in ``planners``), the agent's MAVLink core (``agent_link``), the
world's truth and the run metrics (``world``), the fast kinematic simulator, the MAVLink
plumbing every package shares (``mavlink``, ``dialect``), missions for autopilots
(``export``), log analysis (``analysis``), campaigns (``campaign``) and the benchmark. The
planner core imports no sockets, no flight model and no clock. The names below are imported
when first used, so that importing one module of the package costs only that module.
"""

__all__ = [
    "PLANNERS",
    "BUILTIN_NAMES",
    "Decision",
    "Observation",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "make_agent",
    "simulate",
]
__version__ = "0.1.0"

_FROM = {"PLANNERS": "planners", "Decision": "planners", "Observation": "planners", "make_agent": "planners",
         "RunResult": "kinematic", "simulate": "kinematic",
         "BUILTIN_NAMES": "scenario", "Scenario": "scenario", "ScenarioError": "scenario", "load_scenario": "scenario"}


def __getattr__(name: str):
    if name in _FROM:
        import importlib

        return getattr(importlib.import_module(f".{_FROM[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
