"""Helpers the tests share: waiting with a bound, and finding processes a test started."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from disomp_mav.scenario import load_scenario


def wait_for(pred, timeout_s: float, what: str, every_s: float = 0.05):
    """``pred()``'s first true value within ``timeout_s``; an AssertionError naming ``what`` after."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        value = pred()
        if value:
            return value
        time.sleep(every_s)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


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
