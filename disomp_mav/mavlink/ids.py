"""MAVLink identities and epochs used across the project (DESIGN.md section 4).

UAV i has sysid i (1..250): its autopilot is compid 1, its planner compid 191 (onboard
computer), its camera compid 100. The world is sysid 251, the SITL launcher's monitor 252.
Ground stations use 255; nothing of ours does.
"""

from __future__ import annotations

__all__ = [
    "AUTOPILOT_COMPID",
    "CAMERA_COMPID",
    "PLANNER_COMPID",
    "WORLD_SYSID",
    "MONITOR_SYSID",
    "GCS_SYSID",
    "MAX_UAV_SYSID",
    "VIRTUAL_EPOCH_US",
    "STEP_MARK",
    "LAST_STEP_MARK",
]

AUTOPILOT_COMPID = 1      # MAV_COMP_ID_AUTOPILOT1
CAMERA_COMPID = 100       # MAV_COMP_ID_CAMERA
PLANNER_COMPID = 191      # MAV_COMP_ID_ONBOARD_COMPUTER
WORLD_SYSID = 251
MONITOR_SYSID = 252       # the SITL launcher's own ground link (progress), never a vehicle
GCS_SYSID = 255
MAX_UAV_SYSID = 250

# the world's NAMED_VALUE_FLOAT at the start of each step (the step; time_boot_ms the mission
# time), which autopilot logs keep (ArduPilot's NVAL) to put themselves on the mission's steps
STEP_MARK = "DISOMPSTEP"
LAST_STEP_MARK = "DISOMPLAST"  # beside each: the mission's last step (a log may end before its mark)

VIRTUAL_EPOCH_US = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z: where virtual time 0 falls
