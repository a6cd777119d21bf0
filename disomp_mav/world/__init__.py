"""The world's truth, shared by the kinematic simulator and the SITL world, and the run
metrics computed from what the UAVs flew."""

from .metrics import StepRow, Track, coverage_of, summarize
from .truth import TargetState, TargetTruth, sensed_threats

__all__ = ["StepRow", "TargetState", "TargetTruth", "Track", "coverage_of", "sensed_threats", "summarize"]
