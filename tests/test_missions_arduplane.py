"""Missions the project writes, uploaded to the real ArduPlane SITL and read back: verified
against what ArduPlane really stores (``disomp_mav.mavlink.ardupilot_store``). Needs the
executable (``DISOMP_ARDUPLANE``; skipped, saying so, without it)."""

import json
import math
from pathlib import Path

import pytest

from disomp_mav.planners import PLANNERS
from disomp_mav.export.mission import ExportOptions, uav_mission
from disomp_mav.export.run_dir import load_run
from disomp_mav.export.transfer import raw_items
from disomp_mav.mavlink.ardupilot_store import ardupilot_stored
from disomp_mav.mavlink.mission import MissionItem
from disomp_mav.mavlink.mission_client import ARDUPILOT, FENCE, MISSION, RALLY
from disomp_mav.scenario import BUILTIN_NAMES, load_scenario
from sim_bridge.cli import main as cli

from conftest import processes_mentioning
from mission_files import CORPUS, CORPUS_DIR, file_says, held_now, send_one


@pytest.fixture(scope="module")
def arduplane(arduplane_binary, tmp_path_factory):
    """One ArduPlane on its built-in model, flying above the paper scenario's first UAV."""
    from sim_bridge.arduplane import launch_fleet, plane_defaults, stop_fleet
    from sim_bridge.sitl import plan_sitl

    d = tmp_path_factory.mktemp("arduplane")
    u = plan_sitl(load_scenario("paper")).uavs[0]
    fleet = launch_fleet(arduplane_binary, {1: (u.lat_deg, u.lon_deg, 584.0, u.heading_deg)}, d, speedup=10.0,
                         defaults=plane_defaults(arduplane_binary))
    yield fleet[0]
    stop_fleet(fleet)
    assert not processes_mentioning(str(d))


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_every_export_of_every_planner_uploads_to_arduplane_verified(name, export_runs, arduplane, tmp_path, capsys):
    for planner in PLANNERS:
        others = (("px4", "plan"), ("ardupilot", "wpl")) if planner == next(iter(PLANNERS)) else ()  # the same items
        for firmware, fmt in (("ardupilot", "plan"),) + others:
            f = tmp_path / f"{planner}-{firmware}.{fmt}"
            assert cli(["export", str(export_runs[name, planner]), "--uav", "1", "--format", fmt, "--firmware", firmware,
                        "--out", str(f)]) == 0
            capsys.readouterr()
            rc = cli(["upload", str(f), "--connect", arduplane.url, "--timeout-s", "60"])
            said = capsys.readouterr()
            assert rc == 0, f"{name} {planner} {firmware} {fmt}: {said.err.strip()}"
            assert "verified" in said.out


def test_the_stored_form_is_what_arduplane_holds_item_by_item(export_runs, arduplane, tmp_path, capsys):
    """The model, checked field by field: every item of a downloaded mission is the model's
    stored form of what was sent, exactly (altitudes to float32)."""
    from disomp_mav.export.mission import read_mission

    run = load_run(export_runs["paper-case4", "disomp+"])
    mission, _, _ = uav_mission(run, 1, ExportOptions(speed_mps=25.0))
    sent = raw_items(mission, ARDUPILOT)[MISSION]
    f = tmp_path / "m.plan"
    assert cli(["export", str(export_runs["paper-case4", "disomp+"]), "--uav", "1", "--out", str(f)]) == 0
    assert cli(["upload", str(f), "--connect", arduplane.url]) == 0
    back = tmp_path / "back.plan"
    assert cli(["download", "--connect", arduplane.url, "--out", str(back)]) == 0
    held = raw_items(read_mission(back), ARDUPILOT)[MISSION]
    assert len(held) == len(sent)
    for s, h in list(zip(sent, held))[1:]:
        want = ardupilot_stored(s)
        assert (h.command, h.frame, h.x, h.y) == (want.command, want.frame, want.x, want.y), s
        assert (h.param1, h.param2, h.param3, h.param4) == pytest.approx(
            (want.param1, want.param2, want.param3, want.param4), abs=1e-6), s
        assert h.z == pytest.approx(want.z, abs=1e-4), s


def test_the_model_packs_parameters_as_arduplane_does():
    wp = MissionItem(1, 6, 16, 0, 1, 5.0, 30.7, -20.0, float("nan"), 1, 2, 100.537)
    got = ardupilot_stored(wp)
    assert (got.frame, got.param1, got.param2, got.param3, got.param4) == (3, 0.0, 30.0, 255.0, 0.0)
    assert got.z == pytest.approx(100.53, abs=1e-5)  # whole centimetres, truncated
    speed = ardupilot_stored(MissionItem(2, 2, 178, 0, 1, 0.0, 22.5, -1.0, 7.0, 5, 6, 9.0))
    assert (speed.frame, speed.x, speed.y, speed.z, speed.param2, speed.param3, speed.param4) == (0, 0, 0, 0.0, 22.5, -1.0, 0.0)
    land = ardupilot_stored(MissionItem(3, 3, 21, 0, 1, 0.0, 0.0, 0.0, float("nan"), 1, 2, 0.0))
    assert land.param4 == 1.0
    loiter = ardupilot_stored(MissionItem(4, 3, 19, 0, 1, 30.9, 0.0, -80.0, 1.0, 1, 2, 100.0))
    assert (loiter.param1, loiter.param3, loiter.param4) == (30.0, -1.0, 1.0)


COMMANDS = json.loads((Path(__file__).parent / "fixtures" / "ardupilot_commands.json").read_text())
UNMODELLED = {42703}  # taken, compared as float32 (see ardupilot_store)


def _probe_item(command: int, vector: str) -> MissionItem:
    p1, p2, p3, p4, x, y, z = COMMANDS["sent"][vector]
    return MissionItem(1, 2, command, 0, 1, p1, p2, p3, p4, x, y, z)


def _held_as_list(h: MissionItem) -> list:
    return [h.frame, h.command, h.param1, h.param2, h.param3, h.param4, h.x, h.y, h.z]


def _same_held(model: MissionItem, held: list) -> bool:
    got = _held_as_list(model)
    return got[:2] == held[:2] and got[6:8] == held[6:8] and all(
        a == pytest.approx(b, rel=1e-6, abs=1e-6) or (math.isinf(a) and a == b) for a, b in zip(got[2:6] + got[8:], held[2:6] + held[8:]))


def test_the_model_holds_every_command_as_arduplane_was_measured_to():
    """Every command of the dialect, as ArduPlane 4.8 took or refused it and gave it back
    (recorded in ``fixtures/ardupilot_commands.json`` by the live test below)."""
    from disomp_mav.mavlink.ardupilot_store import PLANE_MISSION_COMMANDS

    taken = {int(c) for c, r in COMMANDS["commands"].items() if r["a"][0] == 0}
    assert taken == set(PLANE_MISSION_COMMANDS)
    for c, r in COMMANDS["commands"].items():
        for vector in ("a", "b"):
            result, held = r[vector]
            if held is None or int(c) in UNMODELLED:
                continue
            model = ardupilot_stored(_probe_item(int(c), vector))
            assert _same_held(model, held), (c, vector, _held_as_list(model), held)


def test_every_command_arduplane_takes_is_held_as_the_model_says(arduplane):
    """The same two items of every command, sent to the running ArduPlane now: taken or
    refused as recorded, and held as the model says."""
    from pymavlink import mavutil

    link = mavutil.mavlink_connection(arduplane.url, source_system=255, source_component=190)
    try:
        assert link.wait_heartbeat(timeout=20) is not None
        for c, r in COMMANDS["commands"].items():
            for vector in ("a", "b"):
                result, held = send_one(link, _probe_item(int(c), vector))
                assert result == r[vector][0], (c, vector, result)
                if held is not None and int(c) not in UNMODELLED:
                    assert _same_held(ardupilot_stored(_probe_item(int(c), vector)), held), (c, vector, held)
    finally:
        link.close()


PACKED_WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t-35.2568\t149.2544\t584.000000\t1
1\t0\t3\t22\t15.7\t0\t0\t0\t-35.2560\t149.2544\t80.123456\t1
2\t0\t3\t16\t5\t30.7\t-20\t45\t-35.2550\t149.2550\t100.537000\t1
3\t0\t2\t178\t0\t22.5\t-1\t7\t0\t0\t0\t1
4\t0\t3\t19\t30.9\t0\t-80\t1\t-35.2540\t149.2560\t100\t1
5\t0\t3\t18\t2.6\t0\t1234\t1\t-35.2530\t149.2570\t100\t1
6\t0\t6\t17\t0\t0\t-75.4\t0\t-35.2520\t149.2580\t110\t1
7\t0\t3\t31\t0\t-90.2\t0\t1\t-35.2510\t149.2590\t120\t1
8\t0\t0\t177\t2\t3\t0\t0\t0\t0\t0\t1
9\t0\t5\t21\t12.5\t0\t0\t-3\t-35.2500\t149.2600\t584\t1
"""


def test_commands_whose_parameters_arduplane_packs_upload_verified(arduplane, tmp_path, capsys):
    """Radii, turns, times, directions and flags that ArduPlane truncates, caps or reduces to a
    sign: the verifier expects what it holds, so the upload verifies."""
    f = tmp_path / "packed.waypoints"
    f.write_text(PACKED_WPL)
    rc = cli(["upload", str(f), "--connect", arduplane.url])
    said = capsys.readouterr()
    assert rc == 0, said.err
    assert "verified: 9 mission items" in said.out


SPLINE_WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t-35.2568\t149.2544\t584.000000\t1
1\t0\t3\t16\t0\t0\t0\t0\t-35.2560\t149.2544\t100\t1
2\t0\t3\t16\t0\t0\t0\t0\t-35.2550\t149.2550\t100\t1
3\t0\t3\t82\t0\t0\t0\t0\t-35.2540\t149.2560\t100\t1
4\t0\t3\t16\t0\t0\t0\t0\t-35.2530\t149.2570\t100\t1
"""


def test_a_mission_refused_midway_names_the_item_and_is_cleared_unless_kept(arduplane, tmp_path, capsys):
    """ArduPlane refuses a spline waypoint (Plane flies none) after taking the items before it:
    the one line names the item and what the autopilot held; by default the partial mission is
    cleared, with --keep-partial it stays."""
    from disomp_mav.mavlink.mission_client import Job, MissionClient
    from disomp_mav.mavlink.links import open_link
    from sim_bridge.cli.upload import run_client

    def held():
        c = MissionClient()
        c.start([Job("download", MISSION)])
        link = open_link(arduplane.url)
        try:
            run_client(c, link, 20.0)
        finally:
            link.close()
        return c.jobs[0].received

    earlier = tmp_path / "earlier.waypoints"
    earlier.write_text(PACKED_WPL)  # 9 items: ArduPlane writes the new items over these
    assert cli(["upload", str(earlier), "--connect", arduplane.url]) == 0
    f = tmp_path / "spline.waypoints"
    f.write_text(SPLINE_WPL)
    assert cli(["upload", str(f), "--connect", arduplane.url, "--keep-partial"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"disomp: error: {f}: mission item 3 (command 82) refused: MAV_MISSION_UNSUPPORTED; the "
                          "autopilot holds ")
    assert ": the first 2 of the 4 sent" in err and err.endswith("(--keep-partial): the upload is not done")
    kept = held()
    assert [it.command for it in kept[:3]] == [16, 16, 16]  # home and this upload's items 1-2
    assert [it.command for it in kept[3:]] == [int(r.split()[3]) for r in PACKED_WPL.splitlines()[4:4 + len(kept) - 3]]
    assert cli(["upload", str(f), "--connect", arduplane.url]) == 2
    err = capsys.readouterr().err.strip()
    assert ": the first 2 of the 4 sent" in err
    assert err.endswith(": cleared, so that none of it is flown (--keep-partial keeps them); the upload is not done")
    assert len(held()) <= 1  # nothing but, perhaps, home


def _plan(rally_points=(), circles=(), items=None, rally_version=3):
    """A QGroundControl .plan: one waypoint unless ``items``, and the fence and rally given."""
    import json

    if items is None:
        items = [{"type": "SimpleItem", "command": 16, "frame": 3, "doJumpId": 1, "autoContinue": True,
                  "params": [0, 0, 0, None, -35.2560, 149.2544, 100]}]
    return json.dumps({
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "mission": {"version": 2, "firmwareType": 3, "vehicleType": 1, "cruiseSpeed": 25, "hoverSpeed": 5,
                    "plannedHomePosition": [-35.2568, 149.2544, 584], "items": items},
        "geoFence": {"version": 2, "circles": list(circles), "polygons": []},
        "rallyPoints": {"version": rally_version, "points": list(rally_points)}})


def test_a_rally_point_keeps_its_frame_amsl_stays_amsl(arduplane, tmp_path, capsys):
    from disomp_mav.export.mission import read_mission

    f = tmp_path / "rally.plan"
    f.write_text(_plan([{"coordinate": [-35.2570, 149.2550, 650.5], "frame": 0},
                        {"coordinate": [-35.2575, 149.2555, 80], "frame": 3}]))
    m = read_mission(f)
    assert [(r.frame, r.alt_m) for r in m.rally] == [(0, 650.5), (3, 80.0)]
    assert cli(["upload", str(f), "--connect", arduplane.url]) == 0
    assert "2 rally items read back as sent" in capsys.readouterr().out
    back = tmp_path / "back.plan"
    assert cli(["download", "--connect", arduplane.url, "--out", str(back)]) == 0
    got = read_mission(back)
    assert [(r.frame, r.alt_m) for r in got.rally] == [(0, 650.0), (3, 80.0)]  # whole metres, AMSL still AMSL


@pytest.mark.parametrize("doc, words", [
    (_plan([{"coordinate": [-35.2570, 149.2550, 650.5], "frame": 2}]), "rallyPoints.points[0].frame: 2 is not a rally frame"),
    (_plan([], circles=[{"circle": {"center": [-35.25, 149.25], "radius": 300}, "inclusion": True, "version": 1,
                         "homeCentered": True}]), "geoFence.circles[0].homeCentered: a circle centred on the vehicle's home"),
])
def test_plan_fields_we_cannot_honour_are_refused_in_one_line(doc, words, tmp_path, capsys):
    _refused_in_one_line(tmp_path / "m.plan", doc, words, capsys)


# What becomes of each file: None, verified; else the words of its one-line refusal, by us before
# anything is sent (the file's own problem) or by the autopilot (then the same from ours)
OUTCOME = {
    "ArduPilotSITL-ArduPlane.plan": "mission.items[3].params[6]: no altitude (QGroundControl computes this item's altitude from terrain data",
    "TerrainTest-ArduCopter.plan": "mission.items[5].params[6]: no altitude (QGroundControl computes",
    "qgroundcontrol_sample_with_structured_scan.plan": 'mission.items[1]: a QGroundControl "StructureScan" complex item is not supported',
    "qgroundcontrol_sample_with_survey_missing_items.plan": "mission.items[1].TransectStyleComplexItem.Items: this survey keeps no items",
    "qgroundcontrol_sample_with_survey_wrong_version.plan": "mission.items[1].version: a survey of version 9; QGroundControl reads versions 4, 5",
    "qgroundcontrol_sample_without_mission.plan": "no mission, fence or rally points: nothing to upload",
    "qgroundcontrol_sample_wrong_mission_version.plan": "mission.version: expected 2, got 7",
    "qgroundcontrol_sample_wrong_overall_version.plan": "version: expected 1, got 42",
    # refused by ArduPlane: a PX4 plan's camera-mode item with NaN parameters, and more items than it has room for
    "qgroundcontrol_sample_with_survey.plan": "mission item 1 (command 530) refused: MAV_MISSION_INVALID_PARAM3",
    "800Waypoints.waypoints.txt": "mission upload refused: MAV_MISSION_NO_SPACE: the autopilot has no room for 829 mission items",
}


def _ours(path):
    """``path`` uploaded to our vehicle in memory: the verdict, as ``disomp upload`` gives it."""
    from disomp_mav.export.mission import read_mission
    from disomp_mav.export.transfer import upload_jobs, verify
    from disomp_mav.mavlink.mission_client import MissionClient
    from vehicles.mavlink_face import VehicleMavlink
    from vehicles.vehicle import Vehicle

    mission = read_mission(path)
    pos = mission.home or (mission.fence or mission.rally or mission.items)[0]
    lat, lon, alt = (pos.lat_deg, pos.lon_deg, 100.0) if not isinstance(pos, tuple) else pos
    face = VehicleMavlink(Vehicle.air_start(1, "disomp_uav", lat, lon, alt, heading_deg=0.0))
    client = MissionClient()
    client.start([])
    now = 0.0
    while not client.ready and now < 30.0:
        for out in client.poll(now):
            face.receive(out.data, now)
        for frame in face.poll(now):
            client.receive("mavlink", frame, now)
        now += 0.05
    types = {"fence": (FENCE,), "rally": (RALLY,)}.get(mission.source, (MISSION,))
    client.start(upload_jobs(raw_items(mission, client.autopilot), types), now)
    while not client.done and now < 600.0:
        for out in client.poll(now):
            face.receive(out.data, now)
        for frame in face.poll(now):
            client.receive("mavlink", frame, now)
        now += 0.05
    return verify(client)


def _as_held(row, mission_type: int) -> MissionItem:
    """A file's row as ArduPilot keeps it (the stored form, itself checked against ArduPlane above)."""
    cmd, frame, p1, p2, p3, p4, lat, lon, alt = row
    scaled = frame != 2
    x, y = (int(round(lat * 1e7)), int(round(lon * 1e7))) if scaled else (int(lat), int(lon))
    return ardupilot_stored(MissionItem(0, frame, cmd, 0, 1, p1, p2, p3, p4, x, y, alt, mission_type))


def _fields(it: MissionItem) -> tuple:
    return (it.frame, it.command, *(round(v, 4) if math.isfinite(v) else v for v in
                                    (it.param1, it.param2, it.param3, it.param4)), it.x, it.y, round(it.z, 2))


@pytest.mark.parametrize("path", CORPUS, ids=[p.name for p in CORPUS])
def test_missions_users_have_upload_to_arduplane_and_ours_with_the_same_outcome(path, arduplane, capsys):
    """Each file: verified on ArduPlane, and what ArduPlane then holds is the file, field by field
    (read by pymavlink or from the JSON, not by our reader); or refused in one line naming the
    item and why. Our vehicle gives the same outcome."""
    from disomp_mav.export.mission import MissionFileError

    want = OUTCOME.get(path.name)
    rc = cli(["upload", str(path), "--connect", arduplane.url])
    said = capsys.readouterr()
    try:
        ours = _ours(path)
    except MissionFileError as exc:
        ours = exc
    if want is None:
        assert rc == 0 and "verified" in said.out, said.err.strip()
        assert not isinstance(ours, Exception) and ours.ok, str(ours)
        held, says = held_now(arduplane.url), file_says(path)
        for t in (MISSION, FENCE, RALLY):
            got = held[t][1:] if t == MISSION else held[t]  # item 0: ArduPlane's own home
            if t == MISSION and not says[MISSION] and not says[FENCE] and not says[RALLY]:
                continue
            if path.suffix != ".plan" and path.suffix != ".mission" and not says[t]:
                continue  # a WPL or list file uploads one type; the others are left as they were
            assert sorted(map(_fields, got)) == sorted(_fields(_as_held(r, t)) for r in says[t]), (path.name, t)
    else:
        err = said.err.strip()
        assert rc != 0 and want in err and "\n" not in err, err
        assert want in str(ours), str(ours)   # ours: the same refusal, by the reader or by the vehicle


def test_a_mission_as_large_as_arduplane_holds_verifies_and_one_more_is_refused_by_both(arduplane, tmp_path, capsys):
    """QGroundControl's 829-item survey cut to 654 items after home (655 in all: ArduPlane
    SITL's room, measured) verifies on ArduPlane and ours; one item more is refused by both
    at the count, saying so."""
    from disomp_mav.export.mission import read_mission

    rows = (CORPUS_DIR / "800Waypoints.waypoints.txt").read_text().splitlines()
    for n, words in ((654, "verified: 654 mission items"), (655, "no room for 656 mission items")):
        f = tmp_path / f"first{n}.waypoints"
        f.write_text("\n".join(rows[:n + 2]) + "\n")
        assert len(read_mission(f).items) == n
        rc = cli(["upload", str(f), "--connect", arduplane.url])
        said = capsys.readouterr()
        assert (rc == 0) == (n == 654) and words in said.out + said.err, said.err
        ours = _ours(f)
        if n == 654:
            assert ours.ok, ours.text
        else:
            assert not ours.ok and words in ours.text, ours.text


@pytest.mark.parametrize("items, words", [
    ([{"type": "SimpleItem", "command": 16, "frame": 10, "doJumpId": 1, "autoContinue": True, "AltitudeMode": 2,
       "params": [0, 0, 0, None, -35.2560, 149.2544, None]}],
     "mission.items[0].params[6]: no altitude (QGroundControl computes this item's altitude from terrain data when it uploads)"),
    ([{"type": "ComplexItem", "complexItemType": "survey", "version": 5}],
     "mission.items[0].TransectStyleComplexItem.Items: this survey keeps no items, which QGroundControl would build"),
    ([{"type": "ComplexItem", "complexItemType": "fwLandingPattern", "version": 2}],
     'mission.items[0]: a QGroundControl "fwLandingPattern" complex item is not supported (QGroundControl builds'),
])
def test_qgc_items_only_qgroundcontrol_can_resolve_are_refused_saying_why(items, words, tmp_path, capsys):
    _refused_in_one_line(tmp_path / "m.plan", _plan(items=items, rally_version=2), words, capsys)


def test_mavproxys_rally_list_uploads_to_arduplane_verified(arduplane, tmp_path, capsys):
    """A rally list as pymavlink's MAVRallyLoader saves it (MAVProxy's ``rally save``)."""
    from pymavlink import mavwp

    loader = mavwp.MAVRallyLoader(1, 1)
    for k, (lat, lon) in enumerate(((-35.2570, 149.2550), (-35.2580, 149.2560))):
        loader.create_and_append_rally_point(lat * 1e7, lon * 1e7, 90 + 10 * k, 0, 0, 0)
    f = tmp_path / "rally.txt"
    loader.save(str(f))
    assert cli(["upload", str(f), "--connect", arduplane.url]) == 0
    assert "verified: 2 rally items read back as sent" in capsys.readouterr().out
    assert _ours(f).ok


@pytest.mark.parametrize("text, words", [
    ("RALLY -35.25 149.25 90 30 0 0\n", "line 1: break_alt 30, land_dir 0, flags 0: the mission protocol carries only"),
    ("RALLY -35.25 nan 90 0 0 0\n", "line 1: longitude 'nan' is not a finite number"),
    ("-35.25 149.25\n-35.26 149.25\n", "a fence list needs a return point and at least 3 vertices, got 2 points"),
    ("-35.25 149.25\n-35.26 x\n", "line 2: longitude 'x' is not a number"),
])
def test_a_bad_fence_or_rally_list_is_refused_in_one_line(text, words, tmp_path, capsys):
    _refused_in_one_line(tmp_path / "list.txt", text, words, capsys)


def test_a_downloaded_plan_says_the_speed_the_autopilot_holds(export_runs, arduplane, tmp_path, capsys):
    import json

    f = tmp_path / "m.plan"
    assert cli(["export", str(export_runs["paper", "disomp+"]), "--uav", "1", "--speed-mps", "23", "--out", str(f)]) == 0
    assert cli(["upload", str(f), "--connect", arduplane.url]) == 0
    back = tmp_path / "back.plan"
    assert cli(["download", "--connect", arduplane.url, "--out", str(back)]) == 0
    assert json.loads(back.read_text())["mission"]["cruiseSpeed"] == 23.0


def _refused_in_one_line(path, text, words, capsys):
    """``text`` written to ``path`` and uploaded: refused before any link is used, in one line saying ``words``."""
    path.write_text(text)
    assert cli(["upload", str(path), "--connect", "udpin:127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err
