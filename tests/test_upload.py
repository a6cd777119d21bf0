"""Uploading exported missions to the simulated ArduPlane and reading them back: in memory
over links that lose frames, and with ``disomp upload``/``download`` over UDP; and the
vehicle flying an exported mission in AUTO through every waypoint."""

import dataclasses
import math
import random
import threading
import time

import pytest

from disomp_mav.export.mission import CMD, ExportOptions, read_mission, uav_mission, write_plan, write_wpl
from disomp_mav.export.run_dir import load_run
from disomp_mav.export.transfer import mission_from_raw, raw_items, upload_jobs, verify
from disomp_mav.geodesy import LocalFrame
from disomp_mav.kinematic import simulate
from disomp_mav.mavlink.ardupilot_store import stored_frame
from disomp_mav.mavlink.mission_client import ARDUPILOT, FENCE, MISSION, PX4, RALLY, MissionClient, as_stored
from disomp_mav.outputs import write_run
from disomp_mav.scenario import load_scenario
from sim_bridge.cli import main
from vehicles.mavlink_face import VehicleMavlink
from vehicles.modes import Mode
from vehicles.params import PARAMS
from vehicles.vehicle import Vehicle

RALLY_TOML = 'base = "paper-case4"\n[[rally]]\nid = 1\nx_m = 1000.0\ny_m = 1000.0\n'


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("upload")
    (d / "s.toml").write_text(RALLY_TOML)
    write_run(simulate(load_scenario(d / "s.toml"), "disomp+", steps=200, seed=1), d / "run", plot=False)
    return load_run(d / "run")


def _vehicle(run, uav=1):
    m, _, _ = uav_mission(run, uav, ExportOptions(speed_mps=25.0))
    lat, lon, alt = m.home
    return Vehicle.air_start(7, "disomp_uav", lat, lon, alt, heading_deg=90.0)


_CLOCK = {}


def _transfer(face, client, loss=0.0, seed=0, max_s=600.0, cut_after=None):
    """Run the client against the face in memory, each frame lost with probability ``loss``
    each way; after ``cut_after`` frames from the client, nothing passes any more. Time goes
    on from where the face's last transfer left it."""
    rng = random.Random(seed)
    now = start = _CLOCK.get(id(face), 0.0)
    sent = 0
    while not client.done and now < start + max_s:
        for out in client.poll(now):
            sent += 1
            if rng.random() >= loss and (cut_after is None or sent <= cut_after):
                face.receive(out.data, now)
        for frame in face.poll(now):
            if rng.random() >= loss and (cut_after is None or sent <= cut_after):
                client.receive("mavlink", frame, now)
        now += 0.05
    _CLOCK[id(face)] = now
    return now


def _upload(run, vehicle, loss=0.0, seed=0, types=(MISSION, FENCE, RALLY), **kw):
    mission, _, _ = uav_mission(run, 1, ExportOptions(speed_mps=25.0))
    face = VehicleMavlink(vehicle)
    client = MissionClient()
    client.start([])
    _transfer(face, client, loss, seed, max_s=30.0)  # the heartbeat first: it says ArduPilot
    assert client.ready and client.autopilot == ARDUPILOT and client.target == 7
    lists = raw_items(mission, client.autopilot)
    client.start(upload_jobs(lists, types), _CLOCK[id(face)])
    _transfer(face, client, loss, seed + 1, **kw)
    return mission, lists, client


def test_an_upload_is_verified_by_reading_it_back_as_ardupilot_stores_it(run):
    v = _vehicle(run)
    mission, lists, client = _upload(run, v)
    verdict = verify(client)
    assert verdict.ok, verdict.text
    assert verdict.text == (f"verified: {len(mission.items)} mission items, {len(mission.fence)} fence items, "
                            f"{len(mission.rally)} rally items read back as sent")
    # ArduPilot's convention: home in item 0, then the items
    assert len(v.missions[MISSION]) == len(mission.items) + 1
    assert len(v.missions[FENCE]) == len(run.scenario.threat) == 3 and len(v.missions[RALLY]) == 1
    down = {j.mission_type: j.received for j in client.jobs if j.kind == "download"}
    assert [as_stored(i, ARDUPILOT) for i in lists[MISSION][1:]] == down[MISSION][1:]
    got = mission_from_raw(down, ARDUPILOT)
    assert [(i.command, round(i.lat_deg, 7), round(i.lon_deg, 7)) for i in got.items] == \
        [(i.command, round(i.lat_deg, 7), round(i.lon_deg, 7)) for i in mission.items]


def test_an_empty_mission_can_go_first_and_the_upload_is_verified_without_it(run):
    """What ``disomp upload`` does for PX4, which checks a mission only when it differs from what
    it holds: an empty mission, then the mission; the verdict is the mission's."""
    v = _vehicle(run)
    mission, _, _ = uav_mission(run, 1, ExportOptions(speed_mps=25.0))
    lists = raw_items(mission, ARDUPILOT)
    jobs = upload_jobs(lists, (MISSION, FENCE), empty_first=True)
    assert [(j.kind, j.mission_type, len(j.items), j.clearing) for j in jobs] == [
        ("upload", MISSION, 0, True), ("upload", MISSION, len(lists[MISSION]), False), ("download", MISSION, 0, False),
        ("upload", FENCE, len(lists[FENCE]), False), ("download", FENCE, 0, False)]
    face = VehicleMavlink(v)
    client = MissionClient()
    client.start([])
    _transfer(face, client, max_s=30.0)
    client.start(jobs, _CLOCK[id(face)])
    _transfer(face, client)
    assert jobs[0].acknowledged   # the empty one was taken
    verdict = verify(client)
    assert verdict.ok and verdict.text.startswith(f"verified: {len(mission.items)} mission items, "), verdict.text
    assert len(v.missions[MISSION]) == len(mission.items) + 1


@pytest.mark.parametrize("seed", range(4))
def test_a_link_that_drops_30_percent_of_frames_still_ends_in_a_verified_upload(run, seed):
    v = _vehicle(run)
    mission, _, client = _upload(run, v, loss=0.3, seed=10 * seed)
    verdict = verify(client)
    assert verdict.ok, verdict.text
    assert len(v.missions[MISSION]) == len(mission.items) + 1


def test_an_upload_cut_off_midway_says_so_and_the_vehicle_keeps_its_old_mission(run):
    v = _vehicle(run)
    _, _, first = _upload(run, v, types=(MISSION,))
    assert verify(first).ok
    held = list(v.missions[MISSION])
    face = VehicleMavlink(v)
    client = MissionClient(timeout_s=0.5, retries=3)
    client.start([])
    _transfer(face, client, max_s=5.0)
    short = [i for i in raw_items(uav_mission(run, 2, ExportOptions())[0], ARDUPILOT)[MISSION]]
    client.start(upload_jobs({MISSION: short}, (MISSION,)), _CLOCK[id(face)])
    _transfer(face, client, cut_after=40, max_s=120.0)
    verdict = verify(client)
    assert not verdict.ok and "no answer after 3 retries" in verdict.text and "\n" not in verdict.text
    assert v.missions[MISSION] == held


def test_an_upload_the_vehicle_refuses_ends_with_its_reason(run):
    v = _vehicle(run)
    face = VehicleMavlink(v)
    client = MissionClient()
    client.start([])
    _transfer(face, client, max_s=5.0)
    lists = raw_items(uav_mission(run, 1, ExportOptions())[0], ARDUPILOT)
    too_many = [lists[MISSION][0]] + [lists[MISSION][1]] * 800
    client.start(upload_jobs({MISSION: [type(i)(k, *list(vars(i).values())[1:]) for k, i in enumerate(too_many)]},
                             (MISSION,)), _CLOCK[id(face)])
    _transfer(face, client, max_s=30.0)
    verdict = verify(client)
    assert not verdict.ok and verdict.text == ("mission upload refused: MAV_MISSION_NO_SPACE: the autopilot has no room "
                                               "for 801 mission items (it keeps its earlier mission): split the mission")


def test_the_first_autopilot_heard_is_the_target_not_a_ground_station_or_a_companion():
    from pymavlink.dialects.v20 import ardupilotmega as M

    client = MissionClient()
    client.start([])
    for sysid, mav_type, autopilot in ((250, M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID),
                                       (251, M.MAV_TYPE_GENERIC, M.MAV_AUTOPILOT_INVALID),
                                       (4, M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_PX4)):
        enc = M.MAVLink(None, srcSystem=sysid, srcComponent=1)
        client.receive("mavlink", enc.heartbeat_encode(mav_type, autopilot, 0, 0, 4).pack(enc), 0.0)
    assert (client.target, client.autopilot) == (4, PX4)


def test_px4_gets_no_home_item_and_fence_and_rally_start_at_zero(run):
    mission, _, _ = uav_mission(run, 1, ExportOptions(speed_mps=25.0))
    ap, px4 = raw_items(mission, ARDUPILOT), raw_items(mission, PX4)
    assert len(ap[MISSION]) == len(px4[MISSION]) + 1 and ap[MISSION][0].command == CMD.WAYPOINT
    assert [i.seq for i in px4[MISSION]] == list(range(len(mission.items)))
    assert px4[MISSION][0].current == 1
    assert [i.seq for i in ap[FENCE]] == list(range(3)) and [i.seq for i in ap[RALLY]] == [0]


def test_the_stored_form_is_each_autopilots_own():
    from disomp_mav.mavlink.mission import MissionItem

    wp = MissionItem(3, 6, 16, 0, 1, 0.0, 30.0, 0.0, 0.0, -353632610, 1491652300, 100.0)
    assert as_stored(wp, ARDUPILOT).frame == 3  # ArduPilot: the float twin
    assert as_stored(MissionItem(3, 3, 16, 0, 1, 0.0, 30.0, 0.0, 0.0, 1, 2, 100.0), PX4).frame == 6  # PX4: the _INT one
    fence = MissionItem(0, 5, 5004, 0, 0, 500.0, 0.0, 0.0, 0.0, 1, 2, 0.0, FENCE)
    assert as_stored(fence, ARDUPILOT).frame == 0 and as_stored(fence, PX4).frame == 5
    assert as_stored(MissionItem(1, 2, 178, 1, 1, 0.0, 25.0, -1.0, 0.0, 0, 0, 0.0), PX4).frame == 2
    assert as_stored(MissionItem(1, 3, 16, 0, 1, 0.1, 0.0, 0.0, 0.0, 1, 2, 100.1), ARDUPILOT).z == pytest.approx(100.1, abs=1e-5)


def test_the_vehicle_flies_an_exported_mission_in_auto_through_every_waypoint(run):
    """Each waypoint passed within WP_RADIUS, or its perpendicular line crossed, in order."""
    v = _vehicle(run)
    mission, lists, client = _upload(run, v, types=(MISSION,))
    assert verify(client).ok
    wp_radius = v.params["WP_RADIUS"]
    frame = LocalFrame(*mission.home[:2])
    wps = [(k, frame.to_local(i.lat_deg, i.lon_deg)) for k, i in enumerate(mission.items, start=1) if i.command == CMD.WAYPOINT]
    v.set_mode(Mode.AUTO)
    at_reach = {}  # waypoint seq -> where the aircraft was when the vehicle counted it passed
    steps = int(1.3 * sum(math.dist(a[1], b[1]) for a, b in zip(wps, wps[1:])) / 25.0 / v.fdm.dt_s) + 2000
    for _ in range(steps):
        done = len(v.reached)
        v.step()
        if len(v.reached) > done:
            s = v.state
            for seq in v.reached[done:]:
                at_reach.setdefault(seq, frame.to_local(s.lat_deg, s.lon_deg))
        if v.current_seq > wps[-1][0]:
            break
    assert v.reached[:len(wps)] == [k for k, _ in wps]
    prev = frame.to_local(*mission.home[:2])
    for seq, wp in wps:
        p = at_reach[seq]
        within = math.dist(p, wp) <= wp_radius
        ux, uy = wp[0] - prev[0], wp[1] - prev[1]
        past_line = (p[0] - wp[0]) * ux + (p[1] - wp[1]) * uy >= 0  # beyond the perpendicular through the waypoint
        assert within or past_line, (seq, p, wp)
        # and never counted from far away: at most a turn's width off the waypoint
        assert math.dist(p, wp) <= wp_radius + run.scenario.uav_model.turn_radius_m, (seq, p, wp)
        prev = wp


@pytest.fixture
def udp_vehicle(run):
    """The vehicle flying in real time (x5) on a udpin port of its own: (vehicle, port). Its
    mission timers run in its own time, as ArduPilot's do in SITL: at x5 an item is asked for
    again after 0.2 s of wall time and an upload that stalls 1.6 s is cancelled, which a
    loaded machine's MAVProxy still meets."""
    from disomp_mav.mavlink import UdpLink
    from vehicles.drivers import run_realtime

    v = _vehicle(run)
    face = VehicleMavlink(v)
    link = UdpLink("udpin:127.0.0.1:0", peers="recent")
    stop = threading.Event()
    thread = threading.Thread(target=run_realtime, args=(v, face, link, 5.0),
                              kwargs={"stop": stop.is_set, "seconds": 3000.0}, daemon=True)
    thread.start()
    yield v, link.local_port
    stop.set()
    thread.join(timeout=10)
    link.close()


def test_disomp_upload_and_download_over_udp(run, udp_vehicle, tmp_path, capsys):
    v, port = udp_vehicle
    mission, _, _ = uav_mission(run, 1, ExportOptions(speed_mps=25.0))
    plan = write_plan(mission, tmp_path / "m.plan")
    assert main(["upload", str(plan), "--connect", f"udpout:127.0.0.1:{port}", "--timeout-s", "60"]) == 0
    said = capsys.readouterr().out
    assert f"verified: {len(mission.items)} mission items, 3 fence items, 1 rally items read back as sent" in said
    assert len(v.missions[MISSION]) == len(mission.items) + 1 and len(v.missions[FENCE]) == 3
    assert main(["download", "--connect", f"udpout:127.0.0.1:{port}", "--out", str(tmp_path / "back.plan")]) == 0
    back = read_mission(tmp_path / "back.plan")
    assert [i.command for i in back.items] == [i.command for i in mission.items]
    assert len(back.fence) == 3 and len(back.rally) == 1
    wpl = write_wpl(mission, tmp_path / "m.waypoints")
    assert main(["upload", str(wpl), "--connect", f"udpout:127.0.0.1:{port}", "--sysid", "7"]) == 0
    assert main(["upload", str(wpl), "--connect", f"udpout:127.0.0.1:{port}", "--sysid", "9", "--timeout-s", "3"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == f"disomp: error: no HEARTBEAT from sysid 9 on udpout:127.0.0.1:{port} within 3 s"


class _MavProxy:
    """MAVProxy itself, as a user runs it, on the vehicle's port; ``say`` a command, ``wait_for`` its words."""

    def __init__(self, port: int, tmp_path, *args: str):
        import queue
        import shutil
        import subprocess

        exe = shutil.which("mavproxy.py")
        assert exe is not None, "MAVProxy is a test dependency (pyproject.toml [test])"
        self.proc = subprocess.Popen([exe, "--master", f"udpout:127.0.0.1:{port}", "--state-basedir", str(tmp_path), *args],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=lambda: [self.lines.put(ln) for ln in self.proc.stdout], daemon=True).start()

    def say(self, command: str) -> None:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def wait_for(self, text: str, timeout_s: float) -> list[str]:
        import queue

        t_end = time.monotonic() + timeout_s
        seen = []
        while time.monotonic() < t_end:
            try:
                ln = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            seen.append(ln.strip())
            if text in ln:
                return seen
        raise AssertionError(f"MAVProxy never said {text!r}; it said: {seen[-10:]}")

    def close(self) -> None:
        import subprocess

        try:
            self.say("exit")
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def test_mavproxy_wp_load_takes_our_wpl(run, udp_vehicle, tmp_path):
    """MAVProxy itself, as a user runs it: 'wp load FILE' once it has found the vehicle."""
    v, port = udp_vehicle
    mission, _, _ = uav_mission(run, 2, ExportOptions(speed_mps=25.0, at_end="rtl"))
    wpl = write_wpl(mission, tmp_path / "uav2.waypoints")
    mp = _MavProxy(port, tmp_path)
    try:
        mp.wait_for("Detected vehicle 7:1", 30)
        mp.say(f"wp load {wpl}")
        said = mp.wait_for("Got MISSION_ACK: TYPE_MISSION: ACCEPTED", 60)
        assert any(f"Loaded {len(mission.items) + 1} waypoints" in ln for ln in said)
    finally:
        mp.close()
    stored = v.missions[MISSION]
    assert len(stored) == len(mission.items) + 1
    for got, it in zip(stored[1:], mission.items):
        # held as ArduPlane holds it: a command without a location in frame 0
        assert (got.command, got.frame) == (it.command, stored_frame(dataclasses.replace(got, frame=it.frame)))
        if it.frame != 2:  # MAVProxy truncates degrees x 1e7, as its wp_to_mission_item_int does
            assert abs(got.x - it.lat_deg * 1e7) <= 1 and abs(got.y - it.lon_deg * 1e7) <= 1


def test_mavproxy_with_a_sysid_of_its_own_sets_a_parameter_and_a_mode_as_on_arduplane(udp_vehicle, tmp_path):
    """A MAVProxy script that is not sysid 255: heard, as ArduPlane (MAV_OPTIONS 0) hears it."""
    v, port = udp_vehicle
    mp = _MavProxy(port, tmp_path, "--source-system", "42")
    try:
        mp.wait_for(f"Received {len(PARAMS)} parameters", 60)  # it fetches them first, as from ArduPlane
        mp.say("param set WP_RADIUS 77")
        mp.say("mode RTL")
        t_end = time.monotonic() + 20
        while (v.params["WP_RADIUS"] != 77 or v.mode.name != "RTL") and time.monotonic() < t_end:
            time.sleep(0.1)
    finally:
        mp.close()
    assert v.params["WP_RADIUS"] == 77 and v.mode.name == "RTL"
    v.set_mode(Mode.LOITER)
    v.params.set("WP_RADIUS", 60)


@pytest.mark.parametrize("scheme", ["tcp"])  # UDP has no refusal to hear: an unconnected socket gets no ICMP error
def test_an_upload_where_nothing_listens_says_connection_refused_at_once(run, tmp_path, capsys, scheme):
    from sim_bridge.arduplane import free_udp_port

    wpl = tmp_path / "m.waypoints"
    write_wpl(uav_mission(run, 1, ExportOptions(speed_mps=25.0))[0], wpl)
    port = free_udp_port()  # on loopback nothing holds it, for TCP either
    t0 = time.monotonic()
    assert main(["upload", str(wpl), "--connect", f"{scheme}:127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"disomp: error: {scheme}:127.0.0.1:{port}: connection refused (no autopilot listens there)"
    assert time.monotonic() - t0 < 5.0


def test_a_download_from_a_silent_udp_port_says_no_heartbeat_there(tmp_path, capsys):
    from sim_bridge.arduplane import free_udp_port

    port = free_udp_port()
    assert main(["download", "--connect", f"udpin:127.0.0.1:{port}", "--out", str(tmp_path / "m.plan"),
                 "--timeout-s", "2"]) == 2
    assert capsys.readouterr().err.strip() == (f"disomp: error: no HEARTBEAT from an autopilot on "
                                               f"udpin:127.0.0.1:{port} within 2 s")


@pytest.mark.parametrize("tamper, words", [
    (lambda it: dataclasses.replace(it, param3=it.param3 + 1.0) if it.command == 178 else it,
     "mission item 1 (command 178): the autopilot holds param3 0 (sent as -1); its copy flies the same positions, "
     "but that parameter differs: check it before flying"),
    (lambda it: dataclasses.replace(it, z=it.z + 5.0) if it.command == 16 and it.seq == 2 else it,
     "mission item 2 (command 16): the autopilot holds z 105 (sent as 100); its copy is not the mission sent: "
     "do not fly it"),
])
def test_a_held_item_that_differs_is_named_with_the_field_both_values_and_whether_it_flies_the_same(
        run, monkeypatch, tamper, words):
    import vehicles.mission_protocol as mp

    stored = mp.ardupilot_stored
    monkeypatch.setattr(mp, "ardupilot_stored", lambda it: tamper(stored(it)))
    _, _, client = _upload(run, _vehicle(run), types=(MISSION,))
    verdict = verify(client)
    assert not verdict.ok and verdict.text == words


@pytest.mark.parametrize("requirement, commands, unmet", [
    (0, {16}, None), (None, {16}, None), (2, {16, 17}, "a landing item required"), (2, {16, 21}, None),
    (2, {16, 189}, None), (1, {16}, "a take-off item required"), (3, {22, 16}, "a take-off and a landing required"),
    (4, {22, 16}, "a take-off and a landing, or neither"), (4, {16}, None), (4, {22, 21}, None),
])
def test_px4s_take_off_and_landing_requirement_is_read_as_px4_reads_it(requirement, commands, unmet):
    from sim_bridge.cli.upload import _takeoff_landing_unmet

    assert _takeoff_landing_unmet(requirement, commands) == unmet


def test_px4s_distance_to_the_first_waypoint_is_said_when_it_is_over_mis_dist_1wp():
    """PX4 will not start a mission whose first position item is over MIS_DIST_1WP from the
    aircraft (0: no limit): 1 km north is over 900 m, not over 1500 m; a speed change before
    the first waypoint is no position."""
    from disomp_mav.export.mission import Item
    from disomp_mav.geodesy import LocalFrame
    from sim_bridge.cli.upload import _px4_mission_unstartable

    here = (-35.25, 149.25)
    lat, lon = LocalFrame(*here).to_global(0.0, 1000.0)
    items = [Item(178, 2, 0.0, 15.0), Item(16, 3, lat_deg=lat, lon_deg=lon, alt_m=100.0), Item(16, 3, lat_deg=here[0],
                                                                                              lon_deg=here[1])]
    (said,) = _px4_mission_unstartable({"MIS_DIST_1WP": 900.0, "position": here, "MIS_TKO_LAND_REQ": 0}, items)
    assert said.startswith("PX4's MIS_DIST_1WP is 900 m and the aircraft is 1000 m from the mission's first waypoint: "
                           "it will not start this mission in AUTO.MISSION")
    assert said.endswith("set MIS_DIST_1WP 0 (no limit) and upload it again")
    for px4 in ({"MIS_DIST_1WP": 1500.0, "position": here}, {"MIS_DIST_1WP": 0.0, "position": here}):
        assert _px4_mission_unstartable({**px4, "MIS_TKO_LAND_REQ": 0}, items) == [], px4
    # what PX4 did not answer is said, never taken for a mission it will start
    (said,) = _px4_mission_unstartable({"MIS_DIST_1WP": 900.0, "position": None, "MIS_TKO_LAND_REQ": 0}, items)
    assert said.startswith("PX4 sent no position (it denied a request for GLOBAL_POSITION_INT)")
    (said,) = _px4_mission_unstartable({"MIS_DIST_1WP": 900.0, "MIS_TKO_LAND_REQ": 0}, items)
    assert said.startswith("PX4 sent no position (none in 10 s)") and said.endswith("is not checked")
    (said,) = _px4_mission_unstartable({}, items)
    assert said == ("PX4 did not answer for MIS_TKO_LAND_REQ and MIS_DIST_1WP in 10 s: whether it will start this "
                    "mission in AUTO.MISSION is not checked against them")
    both = _px4_mission_unstartable({"MIS_DIST_1WP": 900.0, "position": here, "MIS_TKO_LAND_REQ": 2}, items)
    assert len(both) == 2 and both[0].startswith("PX4's MIS_TKO_LAND_REQ is 2 (a landing item required)")
