"""No command waits silently: against an address where nothing answers, each says what it waits
for within a couple of seconds (the interpreter's start aside), or gives up in one line."""

import subprocess
import sys
import threading
import time

import pytest

from conftest import processes_mentioning


def _first_lines(argv, want: int, timeout_s: float = 20.0) -> list[tuple[float, str]]:
    """The first ``want`` lines ``disomp ARGV`` prints (stdout and stderr), with when each came
    (seconds after the first); the process is stopped after."""
    p = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", *argv], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    lines, t_end = [], time.monotonic() + timeout_s
    try:
        while len(lines) < want and time.monotonic() < t_end:
            line = p.stdout.readline()
            if not line:
                break
            lines.append((time.monotonic(), line.rstrip("\n")))
    finally:
        p.terminate()
        p.wait(timeout=10)
    return [(t - lines[0][0], text) for t, text in lines] if lines else []


def test_an_agent_says_it_waits_for_its_autopilots_heartbeat_at_once_and_again(tmp_path):
    from sim_bridge.arduplane import free_udp_port

    port = free_udp_port()   # no TCP listener there either: connections refused
    lines = _first_lines(["agent", "--sysid", "1", "--connect", f"tcp:127.0.0.1:{port}", "--steps", "2"], 3)
    assert lines[0][1].startswith("agent 1 (disomp, scenario paper)")
    said = f"agent 1: waiting for a heartbeat from its autopilot (sysid 1) on tcp:127.0.0.1:{port} (connection refused)"
    assert lines[1][1] == f"{said}, 1 s" and lines[1][0] < 2.0
    assert lines[2][1] == f"{said}, 6 s" and 4.0 < lines[2][0] - lines[1][0] < 7.0
    assert not processes_mentioning(f"127.0.0.1:{port}")


def test_upload_and_download_to_nothing_are_refused_at_once(tmp_path):
    from sim_bridge.arduplane import free_udp_port

    port = free_udp_port()
    (tmp_path / "m.plan").write_text('{"fileType": "Plan", "version": 1, "groundStation": "QGroundControl", '
                                     '"mission": {"version": 2, "items": [], "plannedHomePosition": [0, 0, 0], '
                                     '"firmwareType": 12, "vehicleType": 1, "cruiseSpeed": 15, "hoverSpeed": 5}, '
                                     '"geoFence": {"version": 2, "polygons": [], "circles": []}, '
                                     '"rallyPoints": {"version": 2, "points": []}}')
    for argv in (["upload", str(tmp_path / "m.plan")], ["download", "--out", str(tmp_path / "back.plan")]):
        t0 = time.monotonic()
        done = subprocess.run([sys.executable, "-m", "sim_bridge.cli", *argv, "--connect", f"tcp:127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=30)
        assert done.returncode == 2 and done.stderr.strip() == (
            f"disomp: error: tcp:127.0.0.1:{port}: connection refused (no autopilot listens there)"), done.stderr
        assert time.monotonic() - t0 < 8.0


def _start_s() -> float:
    """How long the interpreter takes to start and import the commands, here and now: what
    a first line's time is measured beyond."""
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", "import sim_bridge.cli.commands"], check=True, timeout=60)
    return time.monotonic() - t0


@pytest.mark.parametrize("argv", [
    ["world", "--connect", "udpout:127.0.0.1:{port}", "--steps", "5"],
    ["router", "--udpout", "gcs=127.0.0.1:{port}"],
    ["vehicle", "--connect", "udpout:127.0.0.1:{port}"],
    ["fly", "--connect", "1=udpout:127.0.0.1:{port}", "--out", "{tmp}/fly"],
    ["sitl", "--realtime", "--steps", "3", "--gcs", "udpout:127.0.0.1:{port}", "--out", "{tmp}/rt"],
], ids=lambda a: a[0] + ("-realtime" if "--realtime" in a else ""))
def test_every_command_that_waits_says_so_at_once(argv, tmp_path):
    """Against an address where nothing listens, the command's first line comes within 2 s of
    its imports, and says what it is doing."""
    from sim_bridge.arduplane import free_udp_port

    port = free_udp_port()
    argv = [a.format(port=port, tmp=tmp_path) for a in argv]
    start = _start_s()
    p = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", *argv], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    t0 = time.monotonic()
    got = []
    reader = threading.Thread(target=lambda: got.append((p.stdout.readline(), time.monotonic() - t0)), daemon=True)
    reader.start()
    try:
        reader.join(20.0)
        assert got, f"disomp {' '.join(argv)} said nothing in 20 s"
        first, first_s = got[0]
    finally:
        p.terminate()
        p.wait(timeout=10)
    # what it starts or waits for, in its own words: our vehicle names itself by its sysid
    assert first.startswith("vehicle 1 (disomp_uav) air-started" if argv[0] == "vehicle" else f"{argv[0]}: "), first
    assert first_s - start < 2.0, (first_s, start, first)
    assert not processes_mentioning(f"127.0.0.1:{port}")
