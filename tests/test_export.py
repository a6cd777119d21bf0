"""Exported missions and maps, read back by the tools users have: pymavlink's MAVWPLoader for
WPL, MAVSDK's QGroundControl importer for .plan, the geojson and shapely libraries for
GeoJSON, the KML 2.2 schema for KML; the thinning as a property over random turn-limited
paths; bad files refused in one line."""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from disomp_mav.export.mission import (CMD, FENCE, FRAME, RALLY, ExportOptions, MissionFileError, read_mission,
                                       read_plan, read_wpl, uav_mission, write_plan, write_wpl)
from disomp_mav.export.run_dir import RunDirError, load_run
from disomp_mav.export.thin import corner_fits, thin_path
from disomp_mav.kinematic import simulate
from disomp_mav.outputs import write_run
from disomp_mav.scenario import load_scenario
from sim_bridge.cli import main

CASE4_WITH_RALLY = """base = "paper-case4"
[[rally]]
id = 1
x_m = 1000.0
y_m = 1000.0
[[rally]]
id = 2
x_m = 19000.0
y_m = 2000.0
alt_m = 150.0
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    (d / "case4.toml").write_text(CASE4_WITH_RALLY)
    write_run(simulate(load_scenario(d / "case4.toml"), "disomp+", steps=300, seed=3), d / "run", plot=False)
    return d / "run"


def _opts(**kw):
    return ExportOptions(speed_mps=25.0, **kw)


# ---------------------------------------------------------------------- thinning

@st.composite
def turn_limited_path(draw):
    """A path of steps of d metres turning at most phi per step, as the planner flies."""
    d = draw(st.floats(20.0, 400.0))
    phi = draw(st.floats(5.0, 90.0))
    n = draw(st.integers(2, 300))
    turns = draw(st.lists(st.floats(-1.0, 1.0), min_size=n - 1, max_size=n - 1))
    h = draw(st.floats(-math.pi, math.pi))
    pts = [(0.0, 0.0)]
    for u in turns:
        h += math.radians(phi) * u
        pts.append((pts[-1][0] + d * math.cos(h), pts[-1][1] + d * math.sin(h)))
    return np.array(pts), d / (2.0 * math.sin(math.radians(phi) / 2.0))


def _distance_to_segment(p, a, b):
    ab = b - a
    t = 0.0 if not ab.any() else min(1.0, max(0.0, float((p - a) @ ab) / float(ab @ ab)))
    return float(np.hypot(*(p - (a + t * ab))))


@settings(max_examples=200, deadline=None)
@given(path=turn_limited_path(), tolerance_m=st.floats(0.5, 300.0))
def test_a_thinned_path_stays_within_its_tolerance_and_the_turn_limit(path, tolerance_m):
    pts, radius = path
    t = thin_path(pts, tolerance_m, radius)
    keep = t.keep
    assert keep[0] == 0 and keep[-1] == len(pts) - 1 and keep == sorted(set(keep))
    # every point of the path within the tolerance of the leg that replaces it
    for i, j in zip(keep, keep[1:]):
        for k in range(i + 1, j):
            assert _distance_to_segment(pts[k], pts[i], pts[j]) <= tolerance_m + 1e-6
    # every corner flyable: a fly-by turn of the radius fits in both legs
    assert t.corners_fit
    for a, v, b in zip(keep, keep[1:], keep[2:]):
        u, w = pts[v] - pts[a], pts[b] - pts[v]
        theta = math.acos(max(-1.0, min(1.0, float(u @ w) / (np.hypot(*u) * np.hypot(*w)))))
        assert radius * math.tan(theta / 2.0) <= min(np.hypot(*u), np.hypot(*w)) * (1 + 1e-9)


def test_a_corner_that_does_not_fit_is_refused_and_repaired():
    # a 90-degree corner between two 100 m legs needs R tan(45) = R <= 100 m
    assert corner_fits((0, 0), (100, 0), (100, 100), 100.0)
    assert not corner_fits((0, 0), (100, 0), (100, 100), 101.0)
    # a 1 km square's corners are kept with the straight points dropped; with a radius the
    # 1 km legs cannot take, path points are put back beside each corner
    side = [(x, 0.0) for x in range(0, 1001, 50)] + [(1000.0, y) for y in range(50, 1001, 50)]
    assert thin_path(side, 1.0, 500.0).keep == [0, 20, 40]
    t = thin_path(side, 1.0, 1500.0)
    assert not t.corners_fit  # no set of the path's own points makes a right angle fit a 1.5 km turn


def test_a_planned_path_becomes_far_fewer_waypoints_within_the_default_tolerance(run_dir):
    run = load_run(run_dir)
    for uav in run.uavs:
        mission, thinned, kept = uav_mission(run, uav, _opts())
        assert len(kept) < 0.45 * len(run.paths[uav])
        assert thinned.max_cross_track_m <= 0.2 * run.scenario.uav_model.turn_radius_m + 0.1


# ---------------------------------------------------------------------- missions

def test_a_mission_has_speed_waypoints_and_a_loiter_and_threats_become_the_fence(run_dir):
    run = load_run(run_dir)
    sc = run.scenario
    mission, thinned, kept = uav_mission(run, 1, _opts(acceptance_m=30.0))
    first, *wps, last = mission.items
    assert (first.command, first.frame, first.param2) == (CMD.DO_CHANGE_SPEED, FRAME.MISSION, 25.0)
    assert all(w.command == CMD.WAYPOINT and w.frame == FRAME.GLOBAL_RELATIVE_ALT and w.alt_m == sc.uav_model.cruise_alt_m
               and w.param2 == 30.0 for w in wps)
    assert (last.command, last.lat_deg, last.lon_deg) == (CMD.LOITER_UNLIM, wps[-1].lat_deg, wps[-1].lon_deg)
    assert len(wps) == len(kept)
    assert [(f.command, f.param1) for f in mission.fence] == [(CMD.FENCE_CIRCLE_EXCLUSION, t.radius_m) for t in sc.threat]
    assert [(r.command, r.alt_m) for r in mission.rally] == [(CMD.RALLY_POINT, sc.uav_model.cruise_alt_m), (CMD.RALLY_POINT, 150.0)]
    assert mission.home[2] == sc.area.origin_alt_m
    rtl, _, _ = uav_mission(run, 1, _opts(at_end="rtl"))
    assert rtl.items[-1].command == CMD.RETURN_TO_LAUNCH
    none, _, _ = uav_mission(run, 1, ExportOptions(at_end="none"))
    assert none.items[0].command == CMD.WAYPOINT and none.items[-1].command == CMD.WAYPOINT


def test_pymavlinks_loader_reads_every_wpl_we_write_with_the_same_items(run_dir, tmp_path):
    from pymavlink import mavwp

    run = load_run(run_dir)
    for uav in run.uavs:
        mission, _, _ = uav_mission(run, uav, _opts(at_end="rtl"))
        path = write_wpl(mission, tmp_path / f"uav{uav}.waypoints")
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(path)) == len(mission.items) + 1
        home = loader.wp(0)
        assert (home.seq, home.frame, home.command) == (0, 0, 16)
        assert (home.x, home.y, home.z) == pytest.approx(mission.home, abs=1e-8)
        for seq, it in enumerate(mission.items, start=1):
            w = loader.wp(seq)
            assert (w.seq, w.frame, w.command, w.autocontinue) == (seq, it.frame, it.command, int(it.autocontinue))
            assert (w.param1, w.param2, w.param3, w.param4) == pytest.approx(it.params, abs=1e-6)
            assert (w.x, w.y, w.z) == pytest.approx((it.lat_deg, it.lon_deg, it.alt_m), abs=1e-8)
        assert read_wpl(path).items == [_rounded(it) for it in mission.items]


def test_a_mission_without_a_home_keeps_row_0_for_one(tmp_path):
    from disomp_mav.export.mission import Item, Mission

    wp = Item(CMD.WAYPOINT, FRAME.GLOBAL_RELATIVE_ALT, lat_deg=-35.3, lon_deg=149.1, alt_m=100.0)
    path = write_wpl(Mission(None, [Item(CMD.DO_CHANGE_SPEED, FRAME.MISSION, param2=20.0), wp]), tmp_path / "px4.waypoints")
    back = read_wpl(path)
    assert back.home == (-35.3, 149.1, 0.0) and [i.command for i in back.items] == [CMD.DO_CHANGE_SPEED, CMD.WAYPOINT]


@st.composite
def any_mission(draw):
    """Missions of any length with the commands and frames a mission file holds."""
    from disomp_mav.export.mission import Item, Mission

    finite = st.floats(-1e6, 1e6, allow_nan=False)
    items = []
    for _ in range(draw(st.integers(0, 30))):
        cmd = draw(st.sampled_from([CMD.WAYPOINT, CMD.LOITER_UNLIM, CMD.RETURN_TO_LAUNCH, CMD.DO_CHANGE_SPEED, CMD.TAKEOFF]))
        frame = FRAME.MISSION if cmd in (CMD.DO_CHANGE_SPEED, CMD.RETURN_TO_LAUNCH) else draw(st.sampled_from([0, 3, 10]))
        items.append(Item(cmd, frame, *(draw(finite) for _ in range(4)), draw(st.floats(-90, 90)), draw(st.floats(-180, 180)),
                          draw(st.floats(-500, 10000)), draw(st.booleans())))
    return Mission((draw(st.floats(-90, 90)), draw(st.floats(-180, 180)), draw(st.floats(-500, 9000))), items)


@settings(max_examples=100, deadline=None)
@given(mission=any_mission())
def test_every_wpl_we_write_reads_back_in_mavwploader_and_ours_with_the_same_items(tmp_path_factory, mission):
    from pymavlink import mavwp

    path = write_wpl(mission, tmp_path_factory.mktemp("wpl") / "m.waypoints")
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(mission.items) + 1
    for seq, it in enumerate(mission.items, start=1):
        w = loader.wp(seq)
        assert (w.frame, w.command, w.autocontinue) == (it.frame, it.command, int(it.autocontinue))
        assert (w.param1, w.param2, w.param3, w.param4, w.z) == pytest.approx((*it.params, it.alt_m), abs=1e-6)
        assert (w.x, w.y) == pytest.approx((it.lat_deg, it.lon_deg), abs=1e-8)
    back = read_wpl(path)
    assert back.items == [_rounded(it) for it in mission.items]
    assert back.home == pytest.approx(mission.home, abs=1e-6)
    plan = read_plan(write_plan(mission, path.with_suffix(".plan")))
    assert plan.items == mission.items and plan.home == pytest.approx(mission.home)


def _rounded(it):
    """An item as the file keeps it: 8 decimals of degree, 6 of the rest."""
    from dataclasses import replace

    return replace(it, **{f: round(getattr(it, f), 6) for f in ("param1", "param2", "param3", "param4", "alt_m")},
                   lat_deg=round(it.lat_deg, 8), lon_deg=round(it.lon_deg, 8))


def _offline_mavsdk(autopilot):
    """A MAVSDK System with no network: one HEARTBEAT fed through a raw connection."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from pymavlink.dialects.v20 import common as mav

    m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    m.add_any_connection("raw://")
    enc = mav.MAVLink(None, srcSystem=1, srcComponent=1)
    m.pass_received_raw_bytes(bytes(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_FIXED_WING, autopilot, 0, 0,
                                                                   mav.MAV_STATE_STANDBY, 3).pack(enc)))
    system = m.first_autopilot(5.0)
    assert system is not None
    return m, system


@pytest.mark.parametrize("firmware", ["ardupilot", "px4"])
def test_mavsdk_imports_every_plan_we_write_with_its_items_fence_and_rally(run_dir, tmp_path, firmware):
    from mavsdk.plugins.mission_raw import MissionRaw
    from pymavlink.dialects.v20 import common as mav

    run = load_run(run_dir)
    mission, _, _ = uav_mission(run, 2, _opts(firmware=firmware))
    path = write_plan(mission, tmp_path / "m.plan")
    m, system = _offline_mavsdk(mav.MAV_AUTOPILOT_ARDUPILOTMEGA if firmware == "ardupilot" else mav.MAV_AUTOPILOT_PX4)
    try:
        data = MissionRaw(system).import_qgroundcontrol_mission(str(path))
    finally:
        m.destroy()
    items = list(data.mission_items)
    if firmware == "ardupilot":  # MAVSDK puts the planned home in item 0, as ArduPilot keeps it
        home = items.pop(0)
        assert (home.command, home.x, home.y) == (16, round(mission.home[0] * 1e7), round(mission.home[1] * 1e7))
    assert [(i.command, i.frame, bool(i.autocontinue)) for i in items] == [(it.command, it.frame, it.autocontinue)
                                                                           for it in mission.items]
    for i, it in zip(items, mission.items):
        assert (i.param1, i.param2, i.param3, i.param4) == pytest.approx(it.params)
        if it.frame != FRAME.MISSION:
            assert (i.x, i.y) == (round(it.lat_deg * 1e7), round(it.lon_deg * 1e7)) and i.z == pytest.approx(it.alt_m)
    assert [(f.command, f.param1, f.x, f.y, f.mission_type) for f in data.geofence_items] == [
        (CMD.FENCE_CIRCLE_EXCLUSION, pytest.approx(f.param1), round(f.lat_deg * 1e7), round(f.lon_deg * 1e7), FENCE)
        for f in mission.fence]
    assert [(r.command, r.frame, r.z, r.mission_type) for r in data.rally_items] == [
        (CMD.RALLY_POINT, FRAME.GLOBAL_RELATIVE_ALT, pytest.approx(r.alt_m), RALLY) for r in mission.rally]
    back = read_plan(path)
    assert (back.items, back.fence, back.rally, back.firmware) == (mission.items, mission.fence, mission.rally, firmware)


# ---------------------------------------------------------------------- maps

def test_the_geojson_follows_rfc_7946(run_dir, tmp_path):
    import geojson
    from shapely.geometry import LinearRing, shape

    out = tmp_path / "run.geojson"
    assert main(["export", str(run_dir), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    fc = geojson.loads(out.read_text())
    assert fc.is_valid and fc["type"] == "FeatureCollection" and "crs" not in doc
    kinds = {}
    for f in doc["features"]:
        kinds[f["properties"]["kind"]] = kinds.get(f["properties"]["kind"], 0) + 1
        g = shape(f["geometry"])
        assert g.is_valid and not g.is_empty
        lon, lat = f["geometry"]["coordinates"][0][0] if f["geometry"]["type"] == "Polygon" else (
            f["geometry"]["coordinates"][0] if f["geometry"]["type"] == "LineString" else f["geometry"]["coordinates"])
        assert -36.0 < lat < -35.0 and 149.0 < lon < 150.0  # longitude first, as RFC 7946 orders them
        if f["geometry"]["type"] == "Polygon":
            assert LinearRing(f["geometry"]["coordinates"][0]).is_ccw  # the right-hand rule
    run = load_run(run_dir)
    assert kinds["uav_path"] == kinds["uav_waypoints"] == len(run.uavs)
    assert kinds["threat"] == len(run.scenario.threat) and kinds["target_track"] == len(run.scenario.target)
    assert kinds.get("detected", 0) + kinds.get("destroyed", 0) == len(run.summary["events"]) > 0


def test_the_kml_is_valid_kml_2_2(run_dir, tmp_path):
    from fastkml import kml
    from fastkml.validator import validate

    out = tmp_path / "run.kml"
    assert main(["export", str(run_dir), "--format", "kml", "--out", str(out)]) == 0
    assert validate(file_to_validate=out) is True  # against OGC's KML 2.2 schema
    doc = kml.KML.parse(out)
    placemarks = [p for f in doc.features[0].features for p in f.features]
    run = load_run(run_dir)
    assert len(placemarks) == 2 * len(run.uavs) + len(run.scenario.threat) + len(run.scenario.target) + len(run.summary["events"])


# ---------------------------------------------------------------------- the commands

def test_export_writes_a_mission_per_uav_and_says_what_it_kept(run_dir, tmp_path, capsys):
    out = tmp_path / "m.waypoints"
    assert main(["export", str(run_dir), "--out", str(out), "--tolerance-m", "30", "--at-end", "rtl"]) == 0
    said = capsys.readouterr().out
    for uav in load_run(run_dir).uavs:
        m = read_mission(tmp_path / f"m_uav{uav}.waypoints")
        assert m.items[-1].command == CMD.RETURN_TO_LAUNCH and m.home is not None
        assert f"UAV {uav}: 301 path points -> {len(m.items) - 2} waypoints (within" in said
    assert main(["export", str(run_dir), "--uav", "2", "--out", str(tmp_path / "two.plan")]) == 0
    assert read_mission(tmp_path / "two.plan").fence  # by content: JSON


def test_a_sitl_run_exports_at_the_airspeed_it_flew(tmp_path):
    from sim_bridge.sitl import plan_sitl, run_lockstep, write_sitl

    out = tmp_path / "sitl"
    write_sitl(run_lockstep(plan_sitl(load_scenario("paper"), steps=15, seed=2, airframe="c172x")), out, plot=False)
    assert main(["export", str(out), "--out", str(tmp_path / "m.plan")]) == 0
    m = read_mission(tmp_path / "m_uav1.plan")
    assert (m.items[0].command, m.items[0].param2) == (CMD.DO_CHANGE_SPEED, 50.0)  # the c172x's cruise, not the default
    assert m.cruise_speed_mps == 50.0


def test_plan_runs_the_planner_and_writes_the_run_and_every_uavs_missions(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", "--scenario", "paper-case1", "--steps", "60", "--out", str(out)]) == 0
    run = load_run(out)
    assert run.summary["steps"] == 60 and run.uavs == [1, 2, 3]
    for uav in run.uavs:
        assert read_mission(out / f"mission_uav{uav}.waypoints").items
        assert read_mission(out / f"mission_uav{uav}.plan").items
    assert json.loads((out / "mission.geojson").read_text())["type"] == "FeatureCollection"


@pytest.mark.parametrize("text, says", [
    ("QGC WPL 120\n", "line 1: expected the header 'QGC WPL 110', got 'QGC WPL 120'"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-35.3\t149.1\t584\n", "line 2: expected 12 columns"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-35.3\tx\t584\t1\n", "line 2: LON is not a number: 'x'"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-35.3\t149.1\t584\t1\n1\t0\t3\t31337\t0\t0\t0\t0\t-35.3\t149.1\t100\t1\n",
     "line 3: unknown command 31337"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-35.3\t149.1\t584\t1\n1\t0\t3\t16\tnan\t0\t0\t0\t-35.3\t149.1\t100\t1\n",
     "line 3: param1 is NaN"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t-95.3\t149.1\t584\t1\n", "line 2: latitude -95.3 is outside -90..90"),
    ("{not json", "not JSON: "),
    ('{"fileType": "Plan", "version": 1}', "no mission, fence or rally points: nothing to upload"),
    ('{"fileType": "Mission", "version": 1}', 'fileType: expected "Plan", got "Mission"'),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "plannedHomePosition": [0, 0, 0], "items": '
     '[{"type": "ComplexItem"}]}}', "mission.items[0]: a QGroundControl null complex item is not supported"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "plannedHomePosition": [0, 0, 0], "items": '
     '[{"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": true, "params": [0, 0, 0]}]}}',
     "mission.items[0].params: expected 7 values in all, got 3"),
    ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, "plannedHomePosition": [0, 0, 0], "items": []}, '
     '"geoFence": []}', "geoFence: expected an object, got []"),
])
def test_a_bad_mission_file_is_one_line_naming_the_file_and_the_line_or_key(tmp_path, text, says):
    path = tmp_path / ("bad.plan" if text.startswith("{") else "bad.waypoints")
    path.write_text(text)
    with pytest.raises(MissionFileError) as exc:
        read_mission(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: ") and says in msg and "\n" not in msg, msg


@pytest.mark.parametrize("files, says", [
    ({}, "summary.json: no such file (is"),
    ({"summary.json": "[1, 2]"}, "summary.json: not a run summary"),
    ({"summary.json": '{"scenario": "mine.toml"}'}, "scenario.toml: no such file, and the run's scenario 'mine.toml' is no built-in"),
    ({"summary.json": '{"scenario": "paper"}', "trajectory.csv": "step,t_s,uav,x_m\n"}, "trajectory.csv: line 1: no column 'y_m'"),
    ({"summary.json": '{"scenario": "paper"}', "trajectory.csv": "step,t_s,uav,x_m,y_m\n0,0,1,5,oops\n"},
     "trajectory.csv: line 2: y_m is not a number: 'oops'"),
])
def test_a_bad_run_folder_is_one_line(tmp_path, files, says, capsys):
    d = tmp_path / "run"
    d.mkdir()
    for name, text in files.items():
        (d / name).write_text(text)
    with pytest.raises(RunDirError) as exc:
        load_run(d)
    assert says in str(exc.value) and "\n" not in str(exc.value)
    assert main(["export", str(d), "--out", str(tmp_path / "x.plan")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and says in err[0]
