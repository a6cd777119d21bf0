"""Differential tests: one client script (``tests/client_view.py``) against the real ArduPlane
SITL and against ``disomp vehicle``, both flying in LOITER above the same home at x10, and
what the client saw compared key by key.

Every difference must be one ``docs/arduplane.md`` lists (the key column of its table "Where
ours differs"), and every key listed there must still differ: a fixed difference left in the
list fails as surely as a new one missing from it. Parameter defaults are the one family
listed in code: a ``param.NAME.value`` may differ only where ``vehicles/params.py`` gives
ArduPlane's value (``ardupilot=``), and that value must be the one measured here.
"""

from __future__ import annotations

import fnmatch
import math
import re
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from client_view import differences, view
from conftest import processes_mentioning
from vehicles.params import PARAMS

ROOT = Path(__file__).resolve().parent.parent
SPEEDUP = 10.0
HOME = (-35.25679956477162, 149.25436940534954, 584.0)  # the paper scenario's first UAV, as other ArduPlane tests fly
HEADING = 328.0


def listed_differences(doc: Path = ROOT / "docs" / "arduplane.md") -> dict[str, str]:
    """The key patterns of the differences table, each with its row's first cell."""
    text = doc.read_text(encoding="utf-8")
    section = text.split("## Where ours differs, and why", 1)[1].split("\n## ", 1)[0]
    keys: dict[str, str] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 5 or set(cells[0]) <= set("-: ") or cells[0] == "Behaviour":
            continue
        for pattern in re.findall(r"`([^`]+)`", cells[-1]):
            keys[pattern] = cells[0]
    return keys


@pytest.fixture(scope="module")
def both(arduplane_binary, tmp_path_factory):
    """What the client saw of each: (ours, ArduPlane's)."""
    from sim_bridge.arduplane import free_udp_port, launch_fleet, plane_defaults, stop_fleet

    d = tmp_path_factory.mktemp("differential")
    fleet = launch_fleet(arduplane_binary, {1: (*HOME, HEADING)}, d, speedup=SPEEDUP, defaults=plane_defaults(arduplane_binary))
    port = free_udp_port()
    ours = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "vehicle", "--home", ",".join(map(str, HOME)),
                             "--heading-deg", str(HEADING), "--connect", f"udpout:127.0.0.1:{port}", "--speedup", str(SPEEDUP),
                             "--duration-s", "3000"], cwd=d, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen: dict[str, dict] = {}
    failed: list[str] = []
    names = list(PARAMS)

    def look(who, url):
        try:
            seen[who] = view(url, SPEEDUP, HOME, names)
        except Exception as exc:  # reported by the test, with whose view it was
            failed.append(f"{who}: {type(exc).__name__}: {exc}")

    try:
        threads = [threading.Thread(target=look, args=("ours", f"udpin:127.0.0.1:{port}")),
                   threading.Thread(target=look, args=("ArduPlane", fleet[0].url))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=400)
        assert not any(t.is_alive() for t in threads), "a client view did not finish in 400 s"
        assert not failed, failed
        yield seen["ours"], seen["ArduPlane"]
    finally:
        ours.terminate()
        try:
            ours.wait(timeout=10)
        except subprocess.TimeoutExpired:
            ours.kill()
            ours.wait()
        stop_fleet(fleet)
    assert not processes_mentioning(str(d))


def _default_allowed(key: str, ours, theirs) -> bool:
    m = re.fullmatch(r"param\.(\w+)\.value", key)
    if m is None or m.group(1) not in PARAMS:
        return False
    ap = PARAMS[m.group(1)].ardupilot
    return ap is not None and theirs is not None and math.isclose(ap, theirs, rel_tol=1e-6, abs_tol=1e-6)


def test_every_difference_a_client_sees_is_listed_with_its_reason(both):
    ours, theirs = both
    listed = listed_differences()
    unlisted = {k: v for k, v in differences(ours, theirs).items()
                if not any(fnmatch.fnmatchcase(k, p) for p in listed) and not _default_allowed(k, *v)}
    assert not unlisted, "\n".join(f"{k}: ours {o!r}, ArduPlane {a!r}" for k, (o, a) in unlisted.items())


def test_every_listed_difference_is_still_one(both):
    ours, theirs = both
    found = differences(ours, theirs)
    stale = [p for p in listed_differences() if not any(fnmatch.fnmatchcase(k, p) for k in found)]
    assert not stale, f"listed in docs/arduplane.md but no longer different: {stale}"


def test_every_default_ours_changes_names_arduplanes_value_as_measured(both):
    ours, theirs = both
    wrong = {n: (p.ardupilot, theirs.get(f"param.{n}.value")) for n, p in PARAMS.items()
             if p.ardupilot is not None and not math.isclose(p.ardupilot, theirs.get(f"param.{n}.value", math.nan),
                                                             rel_tol=1e-6, abs_tol=1e-6)}
    assert not wrong, f"ardupilot= in vehicles/params.py against ArduPlane SITL's: {wrong}"
    same = [n for n, p in PARAMS.items() if p.ardupilot is not None
            and math.isclose(p.ardupilot, ours.get(f"param.{n}.value", math.nan), rel_tol=1e-6, abs_tol=1e-6)]
    assert not same, f"ardupilot= given where ours flies ArduPlane's default anyway: {same}"


def test_the_script_looked_at_what_a_client_meets(both):
    """The comparison is only as good as what was looked at: every part of the script ran
    and got answers from both (a view that lost its vehicle would agree on 'no answer')."""
    ours, theirs = both
    for seen in (ours, theirs):
        for part in ("stream.", "heartbeat.", "param.", "command.", "mission.", "param set.", "flight.", "mission flight."):
            assert any(k.startswith(part) for k in seen), part
        assert seen["mission flight.reached"] == [1, 2]
        assert seen["flight.mode after DO_REPOSITION"] == "GUIDED"
        assert seen["stream.HEARTBEAT"] == "1"
        answered = [k for k, v in seen.items() if k.startswith("command.") and v != "no answer"]
        assert len(answered) >= 25, answered
    # every parameter of ours exists in ArduPlane 4.8 under the same name and type
    assert all(theirs.get(f"param.{n}.type") == ours.get(f"param.{n}.type") for n in PARAMS)
