"""Missions uploaded to the real PX4 SITL (1.15, SIH fixed-wing) and read back: verified
against what PX4 really keeps (``disomp_mav.mavlink.px4_store``), for the project's exports and
for other people's files. Needs the PX4 folder (``DISOMP_PX4``; skipped, saying so, without it)."""

import json
import math
from pathlib import Path

import pytest

from disomp_mav.planners import PLANNERS
from disomp_mav.mavlink.mission import MissionItem
from disomp_mav.mavlink.mission_client import FENCE, MISSION, RALLY
from disomp_mav.mavlink.px4_store import px4_refusal, px4_stored
from sim_bridge.cli import main as cli
from sim_bridge.cli.upload import _POSITION_ITEMS

from mission_files import CORPUS, file_says, held_now, send_one

COMMANDS = json.loads((Path(__file__).parent / "fixtures" / "px4_commands.json").read_text())
VALUE_DEPENDENT = {80, 201}  # a region of interest in a global frame: refused on its parameters
_RESULT = {0: None, 1: "MAV_MISSION_ERROR", 2: "MAV_MISSION_UNSUPPORTED_FRAME", 3: "MAV_MISSION_UNSUPPORTED",
           6: "MAV_MISSION_INVALID_PARAM1"}


def _probe(command: int, frame: int, vector: str) -> MissionItem:
    p1, p2, p3, p4, x, y, z = COMMANDS["sent"][vector]
    return MissionItem(0, frame, command, 0, 1, p1, p2, p3, p4, x, y, z)


def _same(model: MissionItem, held: list) -> bool:
    got = [model.frame, model.command, model.param1, model.param2, model.param3, model.param4, model.x, model.y, model.z]
    return got[:2] == held[:2] and got[6:8] == held[6:8] and all(
        a == pytest.approx(b, rel=1e-6, abs=1e-6) for a, b in zip(got[2:6] + got[8:], held[2:6] + held[8:9]))


def test_the_model_holds_every_command_in_every_frame_as_px4_was_measured_to():
    for c, frames in COMMANDS["commands"].items():
        for frame, vectors in frames.items():
            for vector, (result, held) in vectors.items():
                item = _probe(int(c), int(frame), vector)
                if vector == "a" and not (int(c) in VALUE_DEPENDENT and result == 6):
                    assert px4_refusal(item) == _RESULT[result], (c, frame)
                if held is not None:
                    assert _same(px4_stored(item), held), (c, frame, vector, held)


def test_every_command_px4_takes_is_held_as_the_model_says(px4):
    """The same items, sent to the running PX4 now in frames 2 and 3: taken or refused as
    recorded, held as the model says."""
    from pymavlink import mavutil

    link = mavutil.mavlink_connection(px4.url, source_system=255, source_component=190)
    try:
        assert link.wait_heartbeat(timeout=20) is not None
        for c, frames in COMMANDS["commands"].items():
            for frame, vectors in frames.items():
                if frame not in ("2", "3"):  # 0, 5, 6 go as 3 does, 10 is refused whole (the recorded probe has them all)
                    continue
                for vector, (result, _) in vectors.items():
                    item = _probe(int(c), int(frame), vector)
                    got, held = send_one(link, item, home=False)
                    assert got == result, (c, frame, vector, got)
                    if held is not None:
                        assert _same(px4_stored(item), held), (c, frame, vector, held)
    finally:
        link.close()


@pytest.mark.parametrize("name", ["paper-case4"])  # the other scenarios' exports hold the same kinds of item
def test_every_export_of_every_planner_uploads_to_px4_verified(name, export_runs, px4, tmp_path, capsys):
    for planner in PLANNERS:
        for fmt in ("plan", "wpl") if planner == next(iter(PLANNERS)) else ("plan",):  # one WPL: the same items
            f = tmp_path / f"{planner}.{fmt}"
            assert cli(["export", str(export_runs[name, planner]), "--uav", "1", "--format", fmt, "--firmware", "px4",
                        "--out", str(f)]) == 0
            capsys.readouterr()
            rc = cli(["upload", str(f), "--connect", px4.url, "--timeout-s", "60"])
            said = capsys.readouterr()
            assert rc == 0, f"{name} {planner} {fmt}: {said.err.strip()}"
            assert "verified" in said.out


# What PX4 does with each file of the corpus that we send (those we refuse before sending are
# refused the same way whatever the autopilot, see test_missions_arduplane.py): None, verified;
# else the words of PX4's refusal, named
PX4_OUTCOME = {
    "800Waypoints.waypoints.txt": "mission item 2 (command 206) refused: MAV_MISSION_UNSUPPORTED",  # a DO command in frame 3
    "CMAC-VTOL-ccw.txt": "mission item 5 (command 177) refused: MAV_MISSION_UNSUPPORTED",     # DO_JUMP in frame 0
    "Delay_secs.txt": "mission item 2 (command 94) refused: MAV_MISSION_UNSUPPORTED",         # no payload place
    "MissionPlanner.waypoints.txt": "mission item 6 (command 177) refused: MAV_MISSION_UNSUPPORTED",
    "OldFileFormat.mission": "mission item 0 (command 22) refused: MAV_MISSION_UNSUPPORTED",  # a take-off in frame 2
    "ap-terrain.txt": "mission item 1 (command 16) refused: MAV_MISSION_UNSUPPORTED_FRAME",  # above terrain
    "mission_planner_sample.txt": "mission item 3 (command 20) refused: MAV_MISSION_UNSUPPORTED",  # RTL in frame 5
    "plane-deepstall-mission.txt": "mission item 2 (command 189) refused: MAV_MISSION_UNSUPPORTED",  # in frame 0
    "plane-deepstall-relative-mission.txt": "mission item 2 (command 189) refused: MAV_MISSION_UNSUPPORTED",
}


def _as_px4(row, mission_type: int) -> MissionItem:
    cmd, frame, p1, p2, p3, p4, lat, lon, alt = row
    lat, lon = (0.0 if math.isnan(v) else v for v in (lat, lon))  # MISSION_ITEM_INT's x, y hold no NaN
    x, y = (int(round(lat * 1e7)), int(round(lon * 1e7))) if frame != 2 else (int(lat), int(lon))
    return px4_stored(MissionItem(0, frame, cmd, 0, 1, p1, p2, p3, p4, x, y, alt, mission_type))


def _fields(it: MissionItem) -> tuple:
    """The fields to compare, NaN as a number that sorts (PX4 keeps a NaN yaw)."""
    return (it.frame, it.command, *(round(v, 4) if math.isfinite(v) else 1e30 for v in
                                    (it.param1, it.param2, it.param3, it.param4)), it.x, it.y, round(it.z, 3) if math.isfinite(it.z) else 1e30)


def _readable(path) -> bool:
    from disomp_mav.export.mission import MissionFileError, read_mission

    try:
        read_mission(path)
    except MissionFileError:
        return False
    return True


SENT = [p for p in CORPUS if _readable(p)]


@pytest.mark.parametrize("path", SENT, ids=[p.name for p in SENT])
def test_missions_users_have_upload_to_px4_verified_or_refused_by_it_in_one_line(path, px4, capsys):
    """Each file our reader takes: verified on PX4 and then compared field by field with the
    file (read without our reader), or refused by PX4 in one line naming the item and PX4's
    reason, PX4 then holding its earlier mission as it was (nothing to clear)."""
    want = PX4_OUTCOME.get(path.name)
    before = held_now(px4.url) if want is not None else None  # what a refusal must leave as it was
    rc = cli(["upload", str(path), "--connect", px4.url])
    said = capsys.readouterr()
    held = held_now(px4.url)
    if want is None:
        assert rc == 0 and "verified" in said.out, said.err.strip()
        # MIS_DIST_1WP (900 m; the files are far from this PX4) is checked or said not to be: the
        # module's PX4 streams no GLOBAL_POSITION_INT, and denies it when asked unless it has one
        if any(row[0] in _POSITION_ITEMS for row in file_says(path)[MISSION]):
            checked = "MIS_DIST_1WP is 900 m and the aircraft is" in said.out
            unchecked = "PX4 sent no position (it denied a request for GLOBAL_POSITION_INT)" in said.out
            assert checked != unchecked, said.out
        says = file_says(path)
        for t in (MISSION, FENCE, RALLY):
            if path.suffix not in (".plan", ".mission") and not says[t]:
                continue  # a WPL or list file uploads one type; the others are left as they were
            assert sorted(map(_fields, held[t])) == sorted(_fields(_as_px4(r, t)) for r in says[t]), (path.name, t)
    else:
        err = said.err.strip()
        assert rc != 0 and want in err and "\n" not in err, err
        assert list(map(_fields, held[MISSION])) == list(map(_fields, before[MISSION]))  # PX4 takes a mission only whole
        n = len(before[MISSION])
        assert (f"it keeps its earlier mission of {n} item" if n else "it holds no mission items now") in err, err
