"""DISOMP: distributed intelligent self-organised mission planning for fixed-wing UAVs.

The planner core (scenario model, the four DISOMP modules, baselines), the agent's MAVLink
core (``agent_link``), the world's truth and the run metrics (``world``), the fast kinematic
simulator, and the MAVLink plumbing every package shares (``mavlink``, ``dialect``). The
planner core imports no sockets, no flight model and no clock.
"""

from .agent import PLANNERS, Decision, Observation, make_agent
from .kinematic import RunResult, simulate
from .scenario import BUILTIN_NAMES, Scenario, ScenarioError, load_scenario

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
