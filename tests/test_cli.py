"""The disomp command as a user runs it."""

import csv
import json
import subprocess
import sys

import pytest

from sim_bridge.cli import main


def test_run_writes_summary_trajectory_and_plot(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--scenario", "paper-case4", "--steps", "120", "--seed", "3", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "planner", "seed", "steps", "targets_destroyed", "attack_value", "coverage", "events",
                "min_separation_m", "min_threat_clearance_m", "max_turn_deg", "decision_ms"):
        assert key in s
    assert (s["scenario"], s["planner"], s["seed"], s["steps"]) == ("paper-case4", "disomp", 3, 120)
    assert set(s["decision_ms"]) == {"median", "p99"}
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    assert list(rows[0]) == ["step", "t_s", "uav", "x_m", "y_m", "heading_deg"]
    assert [float(r["t_s"]) for r in rows if r["uav"] == "1"][:3] == [0.0, 1.0, 2.0]
    assert len(rows) == 2 * 121
    png = (out / "mission.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    assert "paper-case4 / disomp seed 3" in capsys.readouterr().out


def test_campaign_writes_statistics_for_each_planner(tmp_path):
    out = tmp_path / "camp"
    assert main(["campaign", "--scenario", "paper", "--planners", "disomp,scan", "--runs", "3", "--steps", "60",
                 "--workers", "2", "--out", str(out)]) == 0
    c = json.loads((out / "campaign.json").read_text())
    import pyarrow.parquet as pq

    rows = pq.read_table(out / "runs.parquet").to_pylist()
    (cell,) = c["cells"]
    for p in ("disomp", "scan"):
        t = cell["planners"][p]["targets_destroyed"]
        mine = sorted((r for r in rows if r["planner"] == p), key=lambda r: r["seed"])
        assert [r["seed"] for r in mine] == [0, 1, 2]
        assert t["mean"] == pytest.approx(sum(r["targets_destroyed"] for r in mine) / 3)
        assert t["ci95"][0] <= t["mean"] <= t["ci95"][1]
    assert (out / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_bad_scenario_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[uav_model]\nmax_turn_deg = 'lots'\n")
    proc = subprocess.run([sys.executable, "-m", "sim_bridge.cli", "run", "--scenario", str(bad), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "uav_model.max_turn_deg: expected a number" in lines[0] and str(bad) in lines[0]
    assert not (tmp_path / "o").exists()  # nothing ran


def test_unknown_planner_in_campaign(tmp_path, capsys):
    assert main(["campaign", "--planners", "disomp,nope", "--out", str(tmp_path)]) == 2
    assert "unknown planner 'nope'" in capsys.readouterr().err


def test_scenario_listing_and_printing(capsys):
    assert main(["scenario"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[:5] == ["paper", "paper-case1", "paper-case2", "paper-case3", "paper-case4"]
    assert len(lines) == 6 and lines[5].startswith("random-N ")
    assert main(["scenario", "paper-case4"]) == 0
    text = capsys.readouterr().out
    assert "radius_m = 3600.0" in text and "max_turn_deg = 45.0" in text


def test_sitl_writes_a_run_and_says_what_it_flew(tmp_path, capsys):
    out = tmp_path / "sitl"
    assert main(["sitl", "--scenario", "paper", "--steps", "15", "--seed", "2", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert (s["scenario"], s["seed"], s["steps"], s["kind"], s["mode"]) == ("paper", 2, 15, "sitl", "lockstep")
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    assert len(rows) == 2 * 16 and [float(r["t_s"]) for r in rows if r["uav"] == "1"][:2] == [0.0, 8.0]
    said = capsys.readouterr().out
    assert "paper / disomp SITL (disomp_uav, lockstep, our autopilot) seed 2: 15 steps (120 s of flight" in said
    assert "max bank 12.3 deg (limit 12.3)" in said


@pytest.mark.parametrize("argv,says", [
    (["sitl", "--airframe", "zeppelin"], "--airframe: unknown airframe 'zeppelin'"),
    (["agent", "--sysid", "9", "--connect", "udpout:127.0.0.1:14551"], "scenario paper has no UAV 9"),
    (["fly", "--connect", "3=udpout:127.0.0.1:14551"], "scenario paper has no UAV 3"),
    (["fly", "--connect", "1=udpout:127.0.0.1:14551", "--connect", "1=udpout:127.0.0.1:14552"], "UAV 1 given twice"),
    (["vehicle", "--home=-35.36,149.16,nan"], "--home: '-35.36,149.16,nan' is not a WGS84 position"),
    (["vehicle", "--param", "ROLL_LIMIT_DEG=nan"], "expected NAME=VALUE with a finite number"),
    (["vehicle", "--param", "WARP_DRIVE=1"], "unknown parameter 'WARP_DRIVE'"),
    (["vehicle", "--alt-agl-m", "-5"], "--alt-agl-m: must be a positive number"),
    (["vehicle", "--signing-key", "/nonexistent/signing.key"], "--signing-key: /nonexistent/signing.key: no such file"),
    (["router", "--onboard", "ghost=3"], "--onboard: no endpoint named 'ghost'"),
    # a device that never ends is refused after a bounded read, not read until memory runs out
    (["run", "--scenario", "/dev/zero", "--out", "/nonexistent/never"], "/dev/zero: larger than 16,777,216 bytes"),
    (["router", "--config", "/dev/zero"], "/dev/zero: larger than 16,777,216 bytes"),
    (["vehicle", "--signing-key", "/dev/zero"], "--signing-key: /dev/zero: larger than 4,096 bytes"),
    (["run", "--scenario", "/"], "/: Is a directory"),
    (["run", "--steps", "1", "--out", "/dev/null"], "/dev/null: exists and is not a folder"),
])
def test_bad_input_is_one_line_and_exit_2(argv, says, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]


@pytest.mark.parametrize("argv", [
    ["sitl", "--speedup", "0"], ["sitl", "--speedup", "nan"], ["sitl", "--seed", "-1"], ["sitl", "--gcs", "bogus"],
    ["sitl", "--steps", "0"], ["vehicle", "--connect", "udpin:127.0.0.1"], ["world", "--duration-s", "nan"],
    ["vehicle", "--gcs-sysid", "0"], ["vehicle", "--gcs-sysid", "x"],
])
def test_bad_arguments_are_refused_by_the_parser_in_one_line(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(f"disomp {argv[0]}: error: argument {argv[1]}")


@pytest.mark.parametrize("kind", ["udpin", "tcpin"])
def test_a_vehicle_on_a_taken_port_is_one_line_and_exit_2(kind, capsys):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM if kind == "udpin" else socket.SOCK_STREAM)
    try:
        s.bind(("127.0.0.1", 0))
        if kind == "tcpin":
            s.listen()
        port = s.getsockname()[1]
        assert main(["vehicle", "--connect", f"{kind}:127.0.0.1:{port}", "--duration-s", "1"]) == 2
    finally:
        s.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"disomp: error: {kind}:127.0.0.1:{port}: Address already in use"]


def test_a_negative_home_is_taken_as_written(capsys):
    assert main(["vehicle", "--home", "-35.36,149.16,584", "--connect", "udpin:127.0.0.1:0", "--duration-s", "0.5",
                 "--speedup", "50"]) == 0
    assert "air-started at -35.3600000,149.1600000" in capsys.readouterr().out


def test_a_parameter_beyond_what_the_vehicle_flies_is_held_and_the_user_told_what_is_flown(capsys):
    assert main(["vehicle", "--param", "ROLL_LIMIT_DEG=500", "--connect", "udpin:127.0.0.1:0", "--duration-s", "0.5",
                 "--speedup", "50"]) == 0
    assert "ROLL_LIMIT_DEG 500 is held, and flown as 80" in capsys.readouterr().out


def test_the_4_5_parameter_names_are_taken_at_start_and_presented(capsys):
    assert main(["vehicle", "--param-names", "4.5", "--param", "SYSID_ENFORCE=1", "--connect", "udpin:127.0.0.1:0",
                 "--duration-s", "0.5", "--speedup", "50"]) == 0
    assert "commands from sysid 255 and its own" in capsys.readouterr().out
    assert main(["vehicle", "--param", "SYSID_ENFORCE=1", "--duration-s", "0.5"]) == 2  # a 4.5 name, 4.8 presented
    assert "unknown parameter 'SYSID_ENFORCE'" in capsys.readouterr().err


def test_steps_beyond_the_limit_are_refused_by_the_parser(capsys):
    assert main(["run", "--scenario", "paper", "--steps", "1000000000000", "--out", "x"]) == 2
    assert "must be <= 1,000,000" in capsys.readouterr().err


def test_a_run_leaves_no_earlier_runs_file_beside_its_own(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "--scenario", "paper", "--steps", "5", "--out", str(out), "--quiet"]) == 0
    assert (out / "mission.png").exists()
    (out / "notes.txt").write_text("mine")  # not a file of ours: kept
    assert main(["run", "--scenario", "paper", "--steps", "5", "--out", str(out), "--quiet", "--no-plot"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "scenario.toml", "summary.json", "targets.csv", "trajectory.csv"]


def test_an_unusable_out_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    import disomp_mav.kinematic

    def no_run(*a, **k):
        raise AssertionError("the simulation ran before --out was checked")

    monkeypatch.setattr(disomp_mav.kinematic, "simulate", no_run)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", "--scenario", "paper", "--steps", "1000", "--out", str(blocker / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(blocker) in err[0]


def test_a_campaign_never_starts_more_processes_than_runs():
    from disomp_mav.campaign import worker_count

    assert worker_count(10000, 1) == 1 and worker_count(10000, 6) == 6
    assert 1 <= worker_count(None, 3) <= 3
