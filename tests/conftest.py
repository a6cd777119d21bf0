"""Helpers the tests share: waiting with a bound, and finding processes a test started."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from disomp_mav.scenario import load_scenario


# A test run started in the background of a non-interactive shell has SIGINT ignored, and every
# command a test starts would inherit that and run on through its Ctrl-C: the run takes it as a
# terminal would, so that what it starts does too.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


# The test files that hold bounds in real time against processes that run in real time (the
# real firmware, realtime SITL, signals, MAVSDK, the waits): marked ``serial``, so that a run can
# take the rest on several workers (``-n 2 -m "not serial"``, pytest-xdist) and these alone.
SERIAL = frozenset({"test_px4", "test_missions_px4", "test_arduplane", "test_missions_arduplane",
                    "test_differential_arduplane", "test_vehicle_arduplane", "test_signals", "test_sitl_realtime",
                    "test_waits", "test_vehicle_mavsdk"})


def pytest_configure(config):
    config.addinivalue_line("markers", "serial: a test held to real time; run it with no other test beside it")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.stem in SERIAL:
            item.add_marker(pytest.mark.serial)


def wait_for(pred, timeout_s: float, what: str, every_s: float = 0.05):
    """``pred()``'s first true value within ``timeout_s``; an AssertionError naming ``what`` after."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        value = pred()
        if value:
            return value
        time.sleep(every_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def ctrl_c_works() -> None:
    """``preexec_fn`` for a process a test will interrupt: a test run started in the background
    of a script inherits SIGINT ignored, and so would the process; start it as a terminal would."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def processes_mentioning(text: str) -> list[tuple[int, str]]:
    """(pid, command line) of every live process whose command line contains ``text``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = next((ln for ln in (d / "status").read_text().splitlines() if ln.startswith("State:")), "")
        except OSError:
            continue
        if text in cmd and "zombie" not in state:
            out.append((int(d.name), cmd))
    return out


def children_of(pid: int) -> dict[int, str]:
    """pid -> command line of the live (not zombie) children of process ``pid``."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            status = (d / "status").read_text().splitlines()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = dict(ln.split(":\t", 1) for ln in status if ":\t" in ln)
        if fields.get("PPid", "").strip() == str(pid) and not fields.get("State", "").startswith("Z"):
            out[int(d.name)] = cmd
    return out


def alive(pids) -> list[int]:
    """Those of ``pids`` that are still running (not zombies)."""
    left = []
    for pid in pids:
        try:
            state = next(ln for ln in Path(f"/proc/{pid}/status").read_text().splitlines() if ln.startswith("State:"))
        except (OSError, StopIteration):
            continue
        if "Z" not in state.split()[1]:
            left.append(pid)
    return left


@pytest.fixture
def paper_home():
    """WGS84 of a scenario point: the paper scenario's local frame."""
    from disomp_mav.geodesy import LocalFrame

    sc = load_scenario("paper")
    frame = LocalFrame(sc.area.origin_lat_deg, sc.area.origin_lon_deg)
    return lambda x, y: (*frame.to_global(x, y), sc.area.origin_alt_m)


@pytest.fixture(scope="session")
def planner_site(tmp_path_factory) -> Path:
    """A folder to put on PYTHONPATH, holding docs/planners.md's planner (module ``least_seen``)
    installed as an installer leaves a package: its dist-info names it ``least-seen`` in the
    ``disomp.planners`` group (and ``broken``, an entry point whose module raises), beside two
    modules that are no planners."""
    import re

    d = tmp_path_factory.mktemp("site")
    text = (Path(__file__).resolve().parent.parent / "docs" / "planners.md").read_text()
    (d / "least_seen.py").write_text(re.search(r"```python\n(.*?)```", text, re.S).group(1))
    (d / "broken_planner.py").write_text("raise RuntimeError('this plug-in is broken')\n")
    (d / "not_a_planner.py").write_text("class Thing:\n    pass\n\nfrom disomp_mav.planners import Agent\n\n"
                                       "class NoSearch(Agent):\n    pass\n")
    info = d / "least_seen-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: least-seen\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[disomp.planners]\nleast-seen = least_seen:LeastSeen\n"
                                           "broken = broken_planner:Nothing\n")
    (info / "top_level.txt").write_text("least_seen\n")
    return d


def with_site(site: Path) -> dict:
    """The environment of a command that finds the planners in ``site``."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), *filter(None, [os.environ.get("PYTHONPATH")])])}


# ---------------------------------------------------------------------------- real ArduPlane

ARDUPLANE_SKIP = ("set DISOMP_ARDUPLANE to an ArduPlane SITL executable (ArduPilot's build/sitl/bin/arduplane) "
                  "to run the tests against the real ArduPlane")


@pytest.fixture(scope="session")
def arduplane_binary():
    """The ArduPlane SITL executable named by DISOMP_ARDUPLANE; the test is skipped, saying
    what to set, when it is not set (a set but unusable one fails the test)."""
    from sim_bridge.arduplane import ENV, find_arduplane

    if not os.environ.get(ENV):
        pytest.skip(ARDUPLANE_SKIP)
    return find_arduplane()


@pytest.fixture(scope="session")
def export_runs(tmp_path_factory):
    """A run folder of every built-in scenario and planner (120 steps, seed 3), for the tests
    that export and upload them: {(scenario, planner): folder}."""
    from disomp_mav.planners import PLANNERS
    from disomp_mav.kinematic import simulate
    from disomp_mav.outputs import write_run
    from disomp_mav.scenario import BUILTIN_NAMES

    d = tmp_path_factory.mktemp("runs")
    out = {}
    for name in BUILTIN_NAMES:
        for planner in PLANNERS:
            run_dir = d / f"{name}-{planner}"
            write_run(simulate(load_scenario(name), planner, steps=120, seed=3), run_dir, plot=False)
            out[name, planner] = run_dir
    return out


PX4_SKIP = ("set DISOMP_PX4 to a PX4 SITL folder (bin/px4 and etc/ of a px4_sitl_default build) to run the tests "
            "against the real PX4")


@pytest.fixture(scope="session")
def px4_dir():
    """The PX4 SITL folder named by DISOMP_PX4; the test is skipped, saying what to set, when it
    is not set (a set but unusable one fails the test)."""
    from sim_bridge.px4 import ENV, find_px4, unshare_argv

    if not os.environ.get(ENV):
        pytest.skip(PX4_SKIP)
    found = find_px4()
    probe = [*unshare_argv(), "true"]
    if subprocess.run(probe, capture_output=True).returncode != 0:
        pytest.skip(f"PX4 runs in a private network namespace (it listens on every interface), and this machine "
                    f"refuses one (`{' '.join(probe)}` fails): run the tests as root or enable user namespaces")
    return found


# what PX4's ground-station link streams at 50 Hz (ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
# GLOBAL_POSITION_INT, POSITION_TARGET_LOCAL_NED, ATTITUDE_TARGET, SERVO_OUTPUT_RAW, RC_CHANNELS, OPTICAL_FLOW_RAD)
_PX4_FAST_STREAMS = (30, 31, 32, 33, 85, 83, 36, 65, 106)


@pytest.fixture(scope="module")
def px4(px4_dir, tmp_path_factory):
    """One PX4 SITL on SIH in its own network namespace, its ground-station link on a loopback
    port (``.url``), heard from before the test starts; stopped with the module, none left."""
    import time

    from pymavlink import mavutil

    from sim_bridge.arduplane import free_udp_port
    from sim_bridge.px4 import Px4Process, free_instance

    d = tmp_path_factory.mktemp("px4")
    proc = Px4Process(px4_dir, d, free_udp_port(), (-35.2554630, 149.2533540, 584.0), instance=free_instance(),
                      speed_factor=5.0)
    proc.start()
    try:
        link = mavutil.mavlink_connection(proc.url, source_system=255, source_component=190)
        t0 = time.monotonic()
        hb = link.wait_heartbeat(timeout=60)
        assert hb is not None, f"no HEARTBEAT from PX4 within {time.monotonic() - t0:.0f} s: {proc.last_words()}"
        for msgid in _PX4_FAST_STREAMS:  # off: these tests need the mission protocol, not 50 Hz telemetry
            link.mav.command_long_send(link.target_system, 1, 511, 0, msgid, -1, 0, 0, 0, 0, 0)  # SET_MESSAGE_INTERVAL
        link.close()
        yield proc
    finally:
        proc.stop()
    assert not proc.running
    assert not processes_mentioning(str(d)), f"PX4 left running: {processes_mentioning(str(d))}"


@pytest.fixture
def arduplane_fleet(arduplane_binary, tmp_path):
    """``start(homes, params=None, speedup=10)``: real ArduPlanes on their built-in model, each
    in its own folder under the test's tmp_path, every serial port a UDP client on loopback,
    flying in LOITER above their homes (:func:`sim_bridge.arduplane.launch_fleet`); all
    stopped with the test, and none left running."""
    from sim_bridge.arduplane import launch_fleet, plane_defaults, stop_fleet

    fleets = []
    root = tmp_path / "arduplane"

    def start(homes, params=None, speedup=10.0, takeoff_alt_m=100.0):
        fleet = launch_fleet(arduplane_binary, homes, root / f"fleet{len(fleets)}", speedup=speedup, params=params,
                             takeoff_alt_m=takeoff_alt_m, defaults=plane_defaults(arduplane_binary))
        fleets.append(fleet)
        return fleet

    yield start
    for fleet in fleets:
        stop_fleet(fleet)
    left = processes_mentioning(str(root))
    assert not left, f"ArduPlane left running: {left}"
