"""Missions the project writes, uploaded to the real ArduPlane SITL and read back: verified
against what ArduPlane really stores (``disomp_mav.mavlink.ardupilot_store``). Needs the
executable (``DISOMP_ARDUPLANE``; skipped, saying so, without it)."""

from pathlib import Path

import pytest

from disomp_mav.agent import PLANNERS
from disomp_mav.export.mission import ExportOptions, uav_mission
from disomp_mav.export.run_dir import load_run
from disomp_mav.export.transfer import raw_items
from disomp_mav.kinematic import simulate
from disomp_mav.mavlink.ardupilot_store import ardupilot_stored
from disomp_mav.mavlink.mission import MissionItem
from disomp_mav.mavlink.mission_client import ARDUPILOT, FENCE, MISSION, RALLY
from disomp_mav.outputs import write_run
from disomp_mav.scenario import BUILTIN_NAMES, load_scenario
from sim_bridge.cli import main as cli

from conftest import processes_mentioning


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


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    out = {}
    for name in BUILTIN_NAMES:
        for planner in PLANNERS:
            run_dir = d / f"{name}-{planner}"
            write_run(simulate(load_scenario(name), planner, steps=120, seed=3), run_dir, plot=False)
            out[name, planner] = run_dir
    return out


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_every_export_of_every_planner_uploads_to_arduplane_verified(name, runs, arduplane, tmp_path, capsys):
    for planner in PLANNERS:
        for firmware, fmt in (("ardupilot", "plan"), ("px4", "plan"), ("ardupilot", "wpl")):
            f = tmp_path / f"{planner}-{firmware}.{fmt}"
            assert cli(["export", str(runs[name, planner]), "--uav", "1", "--format", fmt, "--firmware", firmware,
                        "--out", str(f)]) == 0
            capsys.readouterr()
            rc = cli(["upload", str(f), "--connect", arduplane.url, "--timeout-s", "60"])
            said = capsys.readouterr()
            assert rc == 0, f"{name} {planner} {firmware} {fmt}: {said.err.strip()}"
            assert "verified" in said.out


def test_the_stored_form_is_what_arduplane_holds_item_by_item(runs, arduplane, tmp_path, capsys):
    """The model, checked field by field: every item of a downloaded mission is the model's
    stored form of what was sent, exactly (altitudes to float32)."""
    from disomp_mav.export.mission import read_mission

    run = load_run(runs["paper-case4", "disomp+"])
    mission, _, _ = uav_mission(run, 1, ExportOptions(speed_mps=25.0))
    sent = raw_items(mission, ARDUPILOT)[MISSION]
    f = tmp_path / "m.plan"
    assert cli(["export", str(runs["paper-case4", "disomp+"]), "--uav", "1", "--out", str(f)]) == 0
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


CORPUS = sorted((Path(__file__).parent / "fixtures" / "missions").glob("*.txt"))


def _ours(path):
    """``path`` uploaded to our vehicle in memory: the verdict, as ``disomp upload`` gives it."""
    from disomp_mav.export.mission import read_mission
    from disomp_mav.export.transfer import upload_jobs, verify
    from disomp_mav.mavlink.mission_client import MissionClient
    from vehicles.mavlink_face import VehicleMavlink
    from vehicles.vehicle import Vehicle

    mission = read_mission(path)
    pos = mission.home or (mission.fence or mission.rally)[0]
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
    while not client.done and now < 300.0:
        for out in client.poll(now):
            face.receive(out.data, now)
        for frame in face.poll(now):
            client.receive("mavlink", frame, now)
        now += 0.05
    return verify(client)


@pytest.mark.parametrize("path", CORPUS, ids=[p.name for p in CORPUS])
def test_missions_users_have_upload_to_arduplane_and_ours_with_the_same_outcome(path, arduplane, capsys):
    rc = cli(["upload", str(path), "--connect", arduplane.url])
    said = capsys.readouterr()
    ours = _ours(path)
    assert rc == 0, said.err.strip()          # ArduPlane holds it, and the verifier knows how
    assert "verified" in said.out
    assert ours.ok, ours.text                 # and our vehicle takes it the same way


@pytest.mark.parametrize("items, words", [
    ([{"type": "SimpleItem", "command": 16, "frame": 10, "doJumpId": 1, "autoContinue": True, "AltitudeMode": 2,
       "params": [0, 0, 0, None, -35.2560, 149.2544, None]}],
     "mission.items[0].params[6]: no altitude (QGroundControl leaves a terrain-following item's altitude empty"),
    ([{"type": "ComplexItem", "complexItemType": "survey", "version": 5}],
     'mission.items[0]: a QGroundControl "survey" complex item is not supported (QGroundControl expands it'),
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


def test_a_downloaded_plan_says_the_speed_the_autopilot_holds(runs, arduplane, tmp_path, capsys):
    import json

    f = tmp_path / "m.plan"
    assert cli(["export", str(runs["paper", "disomp+"]), "--uav", "1", "--speed-mps", "23", "--out", str(f)]) == 0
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
