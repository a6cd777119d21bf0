"""Ctrl-C and SIGTERM end the long commands within 2 s, with every process they started, and
keep what was done.

Each command is started 20 times (a benchmark or a campaign 12) and signalled once at a
random moment of its life (its life measured first by one run to its end, so that a slower
machine stretches the moments with it; seeded, so a failure is replayed by its try number;
the moments stratified over the life, set-up, work and end): odd tries get SIGINT sent to
the whole process group, as a terminal's Ctrl-C does; even tries SIGTERM to the command
alone, as ``kill`` does. Every process a try starts carries a marker in its environment, so
a worker, a child or a grandchild left behind is found in /proc whatever its session or
parent. "What was done is kept": the runs a benchmark or campaign says it finished are in
its files; a SITL run or a flight interrupted at step k has the record of its first k steps.
"""

from __future__ import annotations

import csv
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest

TRIES = 20
POOL_TRIES = 12    # a benchmark's or campaign's pool: the same life whatever the try, so fewer cover it
EXIT_S = 2.0          # from the signal to the command's exit, its workers and children gone
LIFE_CAP_S = 120.0    # a command that runs longer than this unsignalled is a failure of its own
MARK = "DISOMP_SIGNAL_TRY"


def _marked(token: str) -> list[int]:
    """The live processes whose environment holds ``token``."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            env = (d / "environ").read_bytes()
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if f"{MARK}={token}".encode() in env and state != "Z":
            found.append(int(d.name))
    return found


def _try(argv: list[str], delay_s: float, sig: int, cwd: Path) -> tuple[int, str, float]:
    """``disomp ARGV`` signalled ``delay_s`` after its start: its status, stderr, and how long
    it and everything it started took to end after the signal."""
    token = uuid.uuid4().hex
    env = {**os.environ, MARK: token}
    err = cwd / "stderr.txt"
    with err.open("w") as fh:
        p = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", *argv], cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=fh, start_new_session=True)
    try:
        try:
            p.wait(delay_s)
        except subprocess.TimeoutExpired:
            pass
        t_sig = time.monotonic()
        if p.poll() is None:
            if sig == signal.SIGINT:
                os.killpg(p.pid, signal.SIGINT)
            else:
                p.send_signal(signal.SIGTERM)
        try:
            rc = p.wait(EXIT_S + 10.0)
        except subprocess.TimeoutExpired:
            rc = None
        while _marked(token) and time.monotonic() - t_sig < EXIT_S + 10.0:
            time.sleep(0.02)
        took = time.monotonic() - t_sig
        left = _marked(token)
    finally:
        if p.poll() is None and shutil.which("py-spy"):   # a hung command: where it hangs, for the failure
            subprocess.run(["py-spy", "dump", "--pid", str(p.pid)], timeout=30)
        for pid in _marked(token):   # a failed try still leaves nothing behind
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        if p.poll() is None:
            p.kill()
            p.wait()
    assert rc is not None, f"{signal.Signals(sig).name} at {delay_s:.2f} s: still running {EXIT_S + 10:g} s after"
    assert not left, f"{signal.Signals(sig).name} at {delay_s:.2f} s: processes left behind: {left}"
    return rc, err.read_text(), took


def _life(argv: list[str], cwd: Path) -> float:
    """How long ``disomp ARGV`` takes from its start to its end, unsignalled, on this machine."""
    t0 = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "sim_bridge.cli", *argv], cwd=cwd, stdin=subprocess.DEVNULL,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, timeout=LIFE_CAP_S)
    assert done.returncode == 0, done.stderr
    return time.monotonic() - t0


def _series(name: str, argv_of, kind_of, check, tmp_path: Path, tries: int = TRIES) -> None:
    """``tries`` tries of one command, each signalled at a random moment from 0.2 s to the end of
    its life after its start: the life of each kind of try (``kind_of(try)``) is measured first,
    by one run of it to its end, so that the moments fall on set-up, work and end alike on any
    machine. ``check(try, rc, stderr, out)`` reads what each left, and enough tries must have
    been stopped mid-work."""
    rng = random.Random(f"signals/{name}")
    lives = {}
    for k in range(tries):
        if kind_of(k) not in lives:
            whole = tmp_path / f"{name}-whole-{len(lives)}"
            whole.mkdir()
            lives[kind_of(k)] = _life(argv_of(k, whole), whole)
    life = [lives[kind_of(k)] for k in range(tries)]
    # stratified: the tries of one life share it out in equal slots, each try at a random
    # moment of its own slot, so that the moments cover the whole life
    slot = {}
    for span in set(life):
        ks = [k for k in range(tries) if life[k] == span]
        slot.update(zip(ks, rng.sample(range(len(ks)), len(ks))))
    slow, kept = [], 0
    for k in range(tries):
        sig = signal.SIGINT if k % 2 else signal.SIGTERM
        out = tmp_path / f"{name}{k}"
        out.mkdir()
        n = life.count(life[k])
        delay = 0.2 + (life[k] - 0.2) * (slot[k] + rng.random()) / n
        rc, err, took = _try(argv_of(k, out), delay, sig, out)
        said = f"try {k} ({signal.Signals(sig).name} at {delay:.2f} s)"
        if took > EXIT_S:
            slow.append(f"{said}: {took:.2f} s")
        if not _before_start(rc, err, out):
            assert "Traceback" not in err, f"{said}: {err}"
            kept += bool(check(k, rc, err, out))
        print(f"{name} {said}: status {rc}, ended {took:.2f} s after, {err.strip().splitlines()[-1:] if err.strip() else ''}")
    assert not slow, f"ended later than {EXIT_S} s after the signal: " + "; ".join(slow)
    assert kept >= tries // 4, f"only {kept} of {tries} tries were stopped with work done to keep"


def _interrupted(rc: int, err: str) -> bool:
    """Whether the command was interrupted rather than done (0): status 130, or the
    interpreter's own end by SIGINT, which CPython chooses after an interrupt that passed
    through some extension modules' start (a shell reports both as 130)."""
    assert rc in (0, 130, -signal.SIGINT), f"status {rc}: {err}"
    return rc != 0


def _before_start(rc: int, err: str, out: Path) -> bool:
    """The signal came while the interpreter itself started, before the command's first line
    of code: SIGTERM ends it at once; SIGINT while ``site`` runs a .pth file the machine
    installed is CPython's own "Fatal Python error: init_import_site". Either way the process
    has started and written nothing."""
    in_site = err.startswith("Fatal Python error: init_import_site") and "sim_bridge" not in err
    if rc != -signal.SIGTERM and not in_site:
        return False
    assert (in_site or not err) and [p.name for p in out.iterdir()] == ["stderr.txt"], \
        f"killed by {'SIGINT' if in_site else 'SIGTERM'} after it began: {err}"
    return True


def test_benchmark_ends_at_a_signal_with_its_workers_and_keeps_the_runs_done(tmp_path, fly_series):
    def argv(k, out):
        return ["benchmark", "--scenarios", "paper", "--planners", "disomp,random", "--seeds", "0-7", "--family", "none",
                "--steps", "150", "--workers", "2", "--out", str(out / "b")]

    def check(k, rc, err, out):
        if not _interrupted(rc, err):
            assert (out / "b" / "benchmark.md").exists()
            return False
        said = re.search(r"benchmark: interrupted with (\d+) of (\d+) runs done", err)
        if said is None:   # before the runs, or while writing their table: nothing half written
            assert err.strip().endswith("disomp: interrupted"), err
            if (out / "b" / "benchmark.json").exists():
                assert len(json.loads((out / "b" / "benchmark.json").read_text())["runs"]) == 16
            return False
        got = json.loads((out / "b" / "benchmark.json").read_text())
        assert got["interrupted"] == {"runs_done": int(said[1]), "runs": int(said[2])}
        assert len(got["runs"]) == int(said[1])
        assert all(r["seed"] in range(8) and r["planner"] in ("disomp", "random") for r in got["runs"])
        assert int(said[2]) == 16 and not (out / "b" / "benchmark.md").exists()
        return int(said[1]) > 0

    _series("benchmark", argv, lambda k: "benchmark", check, tmp_path, POOL_TRIES)


def test_campaign_ends_at_a_signal_with_its_workers_and_keeps_the_runs_done(tmp_path, fly_series):
    pq = pytest.importorskip("pyarrow.parquet")

    def argv(k, out):
        return ["campaign", "--scenario", "paper", "--planners", "disomp,random", "--seeds", "0-7", "--steps", "150",
                "--workers", "2", "--no-plot", "--out", str(out / "c")]

    def check(k, rc, err, out):
        if not _interrupted(rc, err):
            assert pq.read_table(out / "c" / "runs.parquet").num_rows == 16
            return False
        said = re.search(r"campaign: interrupted with (\d+) of (\d+) runs done", err)
        if said is None:
            assert err.strip().endswith("disomp: interrupted"), err
            return False
        assert pq.read_table(out / "c" / "runs.parquet").num_rows == int(said[1]) and int(said[2]) == 16
        return int(said[1]) > 0

    _series("campaign", argv, lambda k: "campaign", check, tmp_path, POOL_TRIES)


def _record_is_of_the_steps_flown(rc: int, err: str, out: Path, command: str, steps: int) -> bool:
    """Checks what an interrupted (or finished) SITL run or flight left; whether it was
    stopped with steps flown."""
    if not _interrupted(rc, err):
        assert json.loads((out / "summary.json").read_text())["steps"] == steps
        return False
    said = re.search(rf"{command}: interrupted at step (\d+) of (\d+)", err)
    if said is None:   # before the first step ended: nothing flown to keep
        assert err.strip().endswith(("disomp: interrupted", f"{command}: interrupted")), err
        return False
    done = int(said[1])
    s = json.loads((out / "summary.json").read_text())
    assert s["steps"] == done and s["interrupted"]["steps_done"] == done and int(said[2]) == steps
    with (out / "trajectory.csv").open() as fh:
        assert max(int(r["step"]) for r in csv.DictReader(fh)) == done
    with (out / "decisions.csv").open() as fh:
        assert all(int(r["step"]) < done for r in csv.DictReader(fh))
    return True


def test_sitl_lockstep_and_realtime_end_at_a_signal_with_their_processes_and_keep_the_steps_flown(tmp_path):
    def realtime(k):   # half the tries in realtime: router, world, vehicles and agents as processes
        return k % 4 in (1, 2)

    one = tmp_path / "one.toml"   # the paper's mission with one UAV: the same code, fewer processes to start
    one.write_text('base = "paper"\n[[uav]]\nid = 1\nx_m = 8000.0\ny_m = 12000.0\n')

    def argv(k, out):
        mode = ["--realtime", "--speedup", "40"] if realtime(k) else []
        return ["sitl", "--scenario", str(one), "--steps", str(steps(k)), *mode, "--no-plot", "--quiet", "--out", str(out)]

    def steps(k):   # lockstep: a few seconds of stepping after 1 s of set-up; realtime: 6 s after 4-6 s of set-up,
        return 30 if realtime(k) else 40   # which a loaded machine stretches more than the life measured once

    kept_realtime = []

    def check(k, rc, err, out):
        kept = _record_is_of_the_steps_flown(rc, err, out, "sitl", steps(k))
        if kept and realtime(k):
            kept_realtime.append(k)
        return kept

    _series("sitl", argv, realtime, check, tmp_path)
    assert len(kept_realtime) >= 2, f"realtime stopped mid-run only in tries {kept_realtime}"


@pytest.fixture(scope="module")
def fly_series(tmp_path_factory):
    """The fly series, begun in a thread of its own when first asked for: a flight is light,
    so it runs beside the benchmark's and the campaign's series (which ask for it first), and
    its test waits for it. Our vehicle on loopback is flown by every try."""
    from sim_bridge.arduplane import free_udp_port

    port = free_udp_port()
    vehicle = subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "vehicle", "--sysid", "1",
                                "--home=-35.363261,149.165230,584", "--connect", f"udpin:127.0.0.1:{port}",
                                "--speedup", "16"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    url = f"udpout:127.0.0.1:{port}"

    def argv(k, out):
        return ["fly", "--connect", f"1={url}", "--steps", "24", "--speedup", "16", "--no-plot", "--out", str(out)]

    def check(k, rc, err, out):
        return _record_is_of_the_steps_flown(rc, err, out, "fly", 24)

    failed = []

    def series():
        try:
            _series("fly", argv, lambda k: "fly", check, tmp_path_factory.mktemp("fly"))
        except BaseException as e:   # re-raised by the test
            failed.append(e)

    thread = threading.Thread(target=series, name="fly-series", daemon=True)
    thread.start()
    try:
        yield thread, failed
    finally:
        thread.join(300)
        vehicle.terminate()
        try:
            vehicle.wait(10)
        finally:
            if vehicle.poll() is None:   # never left behind, whatever happened to the series
                vehicle.kill()
                vehicle.wait()


def test_fly_ends_at_a_signal_and_keeps_the_steps_flown(fly_series):
    thread, failed = fly_series
    thread.join(300)
    assert not thread.is_alive(), "the fly series did not end in 300 s"
    if failed:
        raise failed[0]
