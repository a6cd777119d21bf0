"""Campaigns: sweeps into cells, the local engine and a dask LocalCluster giving the same rows,
a killed worker, an interrupted and a killed client resumed, all runs exactly once."""

import json
import os
import signal
import subprocess
import sys

import pyarrow.parquet as pq
import pytest

from disomp_mav.campaign import (TIMING, CampaignError, CampaignSpec, RunStore, cell_scenarios, jobs_of, parse_sweep,
                                 row_of, run_dask, run_kinematic, run_local, spec_from_toml, summarise)
from disomp_mav.scenario import load_scenario
from sim_bridge.cli import main

from conftest import children_of, ctrl_c_works, processes_mentioning, wait_for

SMALL = ["--scenario", "paper", "--planners", "disomp,random", "--seeds", "0-2", "--vary", "comm.loss_prob=0,0.5",
         "--steps", "30"]


def _rows(out):
    return {r["run"]: r for r in pq.read_table(out / "runs.parquet").to_pylist()}


def _without_timing(row):
    return {k: v for k, v in row.items() if k not in TIMING}


def test_sweeps_make_cells_and_uavs_are_placed_by_the_rule():
    spec = CampaignSpec("paper", ("disomp",), (0,), 10, (parse_sweep("comm.loss_prob=0,0.2"), parse_sweep("uavs=2,4")))
    cells = cell_scenarios(spec)
    assert [p for p, _ in cells] == [{"comm.loss_prob": 0, "uavs": 2}, {"comm.loss_prob": 0, "uavs": 4},
                                     {"comm.loss_prob": 0.2, "uavs": 2}, {"comm.loss_prob": 0.2, "uavs": 4}]
    paper = load_scenario("paper")
    two, four = cells[0][1], cells[3][1]
    assert two.uav == paper.uav and two.comm.loss_prob == 0  # uavs=2 on paper is the paper's own pair
    assert four.comm.loss_prob == 0.2
    assert [(u.id, u.x_m, round(u.y_m, 3)) for u in four.uav] == [(1, 8000.0, 12000.0), (2, 8000.0, 10666.667),
                                                                  (3, 8000.0, 9333.333), (4, 8000.0, 8000.0)]
    case2 = cell_scenarios(CampaignSpec("paper-case2", ("disomp",), (0,), 10, (parse_sweep("uavs=4"),)))[0][1]
    assert [u.join_step for u in case2.uav] == [0, 0, 172, 0]  # UAV 3 keeps its join step
    assert len(jobs_of(spec)) == 4


@pytest.mark.parametrize("flag, said", [
    ("comm.loss_probability=0,1", "--vary comm.loss_probability: comm has no field 'loss_probability'"),
    ("speed=1", "--vary speed: not a scenario field"),
    ("comm.loss_prob", "--vary 'comm.loss_prob': expected FIELD=V1,V2,..."),
    ("uavs=2,2", "--vary uavs: a value given twice"),
])
def test_a_bad_sweep_is_one_line(flag, said):
    with pytest.raises(CampaignError) as err:
        parse_sweep(flag)
    assert str(err.value).startswith(said)


def test_a_cell_that_is_no_valid_scenario_is_refused_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["campaign", "--scenario", "paper", "--vary", "comm.loss_prob=0,1.5", "--steps", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("disomp: error: cell comm.loss_prob=1.5: comm.loss_prob:") and "\n" not in err
    assert not (out / "runs.jsonl").exists()


def test_a_campaign_file_is_the_same_campaign_as_its_flags(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text('scenario = "paper"\nplanners = ["disomp", "random"]\nseeds = "0-2"\nsteps = 30\n'
                 '[vary]\ncomm.loss_prob = [0, 0.5]\n')
    from sim_bridge.cli.campaign import spec_of
    from sim_bridge.cli import parse_args

    assert spec_from_toml(f) == spec_of(parse_args(["campaign", *SMALL]))
    assert main(["campaign", str(f), "--seeds", "0-1", "--out", str(tmp_path / "o")]) == 2
    assert "the campaign is in the file; --seeds cannot be given with it" in capsys.readouterr().err


def test_the_table_and_statistics_of_a_local_campaign(tmp_path, capsys):
    out = tmp_path / "local"
    assert main(["campaign", *SMALL, "--workers", "2", "--out", str(out)]) == 0
    rows = _rows(out)
    assert len(rows) == 2 * 2 * 3 and {r["error"] for r in rows.values()} == {None}
    assert {(r["vary.comm.loss_prob"], r["planner"], r["seed"]) for r in rows.values()} == {
        (loss, p, s) for loss in (0, 0.5) for p in ("disomp", "random") for s in range(3)}
    one = rows["comm.loss_prob=0.5|disomp|1"]
    alone = run_kinematic(next(j for j in jobs_of(CampaignSpec("paper", ("disomp",), (1,), 30,
                                                               (parse_sweep("comm.loss_prob=0.5"),)))))
    assert one["targets_destroyed"] == alone["targets_destroyed"] and one["coverage"] == alone["coverage"]
    assert one["min_separation_m"] == alone["min_separation_m"] and one["comm.lost"] == alone["comm"]["lost"]
    c = json.loads((out / "campaign.json").read_text())
    assert [cell["params"] for cell in c["cells"]] == [{"comm.loss_prob": 0}, {"comm.loss_prob": 0.5}]
    st = c["cells"][1]["planners"]["random"]["targets_destroyed"]
    mine = [r["targets_destroyed"] for r in rows.values() if r["planner"] == "random" and r["vary.comm.loss_prob"] == 0.5]
    assert st["n"] == 3 and st["mean"] == pytest.approx(sum(mine) / 3) and st["ci95"][0] <= st["mean"] <= st["ci95"][1]
    assert set(c["cells"][0]["pairs"]["disomp - random"]) == {"targets_destroyed", "coverage"}
    assert (out / "sweep-comm.loss_prob.png").read_bytes()[:4] == b"\x89PNG"
    table = (out / "campaign.md").read_text().splitlines()
    assert table[4] == "| comm.loss_prob | disomp | random |"
    m = c["cells"][1]["planners"]["random"]["targets_destroyed"]
    assert table[7].startswith("| 0.5 | ") and f"{m['mean']:.2f} [{m['ci95'][0]:.2f}, {m['ci95'][1]:.2f}]" in table[7]
    said = capsys.readouterr().out
    assert "12 runs (kinematic, 30 steps); 0 done, 12 to run on local" in said
    # the same command again: nothing left to run, nothing run twice
    assert main(["campaign", *SMALL, "--out", str(out)]) == 0
    assert "12 done, 0 to run" in capsys.readouterr().out
    assert len((out / "runs.jsonl").read_text().splitlines()) == 12
    # another campaign in the same folder is refused
    assert main(["campaign", *SMALL[:-2], "--steps", "31", "--out", str(out)]) == 2
    assert "holds another campaign" in capsys.readouterr().err


def _spec(steps=80):
    return CampaignSpec("paper", ("disomp", "random"), tuple(range(6)), steps, (parse_sweep("comm.loss_prob=0,0.5"),))


def test_a_local_worker_killed_midway_and_every_run_still_ends_once(tmp_path):
    spec = _spec()
    store = RunStore(tmp_path / "k", spec)
    jobs = jobs_of(spec)
    got, killed = [], []
    me = open(f"/proc/{os.getpid()}/cmdline", "rb").read().replace(b"\0", b" ").decode(errors="replace")

    def on_result(job, summary, error):
        got.append(job.key)
        store.add(row_of(job, summary, error))
        if len(got) == 3 and not killed:
            workers = [pid for pid, cmd in children_of(os.getpid()).items() if cmd == me]  # the pool's forks of this process
            assert len(workers) == 2, workers
            os.kill(workers[0], signal.SIGKILL)
            killed.append(workers[0])

    restarts = run_local(jobs, run_kinematic, on_result, workers=2)
    assert killed and restarts == 1
    assert sorted(got) == sorted(j.key for j in jobs)  # every run, once
    assert all(r["error"] is None for r in store.rows.values())
    store.close()


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      host="127.0.0.1") as lc, Client(lc) as client:
        yield lc, client


def test_local_and_dask_give_the_same_rows(tmp_path, cluster):
    lc, _ = cluster
    assert main(["campaign", *SMALL, "--out", str(tmp_path / "local")]) == 0
    assert main(["campaign", *SMALL, "--engine", "dask", "--scheduler", lc.scheduler_address,
                 "--out", str(tmp_path / "dask")]) == 0
    local, dask = _rows(tmp_path / "local"), _rows(tmp_path / "dask")
    assert len(local) == 12 and local.keys() == dask.keys()
    for key in local:  # every column but the machine's timings
        assert _without_timing(local[key]) == _without_timing(dask[key]), key
    a = json.loads((tmp_path / "local" / "campaign.json").read_text())
    b = json.loads((tmp_path / "dask" / "campaign.json").read_text())
    assert a["cells"] == b["cells"]


def test_a_dask_worker_killed_midway_and_every_run_still_ends_once(tmp_path, cluster):
    _, client = cluster
    spec = _spec()
    jobs = jobs_of(spec)
    got, killed = [], []

    def on_result(job, summary, error):
        got.append((job.key, error))
        if len(got) == 3 and not killed:
            pids = client.run(os.getpid)
            victim = sorted(pids.values())[0]
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)

    run_dask(jobs, run_kinematic, on_result, client)
    assert killed
    assert sorted(k for k, _ in got) == sorted(j.key for j in jobs)
    assert [e for _, e in got if e is not None] == []
    wait_for(lambda: len(client.scheduler_info()["workers"]) == 2, 60, "the nanny to restart the killed worker")


def _campaign_proc(out, *extra):
    return subprocess.Popen([sys.executable, "-m", "sim_bridge.cli", "campaign", "--scenario", "paper", "--planners",
                             "disomp,random", "--seeds", "0-5", "--vary", "comm.loss_prob=0,0.5", "--steps", "150",
                             "--workers", "2", "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=ctrl_c_works)


def _lines(out):
    p = out / "runs.jsonl"
    return p.read_bytes().count(b"\n") if p.exists() else 0  # whole lines only


@pytest.mark.parametrize("how", ["ctrl-c", "kill"])
def test_an_interrupted_campaign_started_again_runs_every_run_exactly_once(tmp_path, how):
    out = tmp_path / how
    proc = _campaign_proc(out)
    try:
        wait_for(lambda: _lines(out) >= 4, 120, "four runs to be recorded")
        proc.send_signal(signal.SIGINT if how == "ctrl-c" else signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    wait_for(lambda: not processes_mentioning(str(out)), 30, "the campaign's workers to go")
    before = _lines(out)
    if how == "ctrl-c":
        assert proc.returncode == 130
        assert "campaign: interrupted with" in err and "the same command again runs the rest" in err
        assert "Traceback" not in err
        assert len(_rows(out)) == before  # the table holds what was done, whole
        first = _rows(out)
    else:
        with (out / "runs.jsonl").open("ab") as fh:  # a write the kill cut short
            fh.write(b'{"run": "comm.loss_prob=0|disomp|5", "cell"')
        first = None
    assert 4 <= before < 24
    again = _campaign_proc(out)
    o, e = again.communicate(timeout=300)
    assert again.returncode == 0, e
    assert f"{before} done, {24 - before} to run" in o
    rows = _rows(out)
    lines = [json.loads(x) for x in (out / "runs.jsonl").read_text().splitlines()]
    assert len(lines) == 24 and len({x["run"] for x in lines}) == 24  # every run once
    assert len(rows) == 24 and {r["error"] for r in rows.values()} == {None}
    if first is not None:
        assert all(rows[k] == v for k, v in first.items())  # nothing finished was lost or changed
    assert summarise(_spec(150), list(rows.values()))["runs"] == 24
    assert not processes_mentioning(str(out))


def test_a_scheduler_that_is_not_there_is_one_line(tmp_path, capsys):
    import socket

    with socket.socket() as s:  # a loopback port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert main(["campaign", "--scenario", "paper", "--runs", "1", "--steps", "5", "--engine", "dask",
                 "--scheduler", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"disomp: error: --scheduler tcp://127.0.0.1:{port}: no dask scheduler there") and "\n" not in err


def test_a_sitl_campaign_flies_each_run_in_lockstep_sitl(tmp_path):
    from sim_bridge.sitl import plan_sitl, run_lockstep

    out = tmp_path / "sitl"
    assert main(["campaign", "--scenario", "paper", "--planners", "disomp", "--seeds", "0-1", "--vary",
                 "comm.loss_prob=0,0.5", "--steps", "12", "--kind", "sitl", "--out", str(out), "--no-plot"]) == 0
    rows = _rows(out)
    assert len(rows) == 4 and {r["kind"] for r in rows.values()} == {"sitl"} and {r["error"] for r in rows.values()} == {None}
    one = rows["comm.loss_prob=0.5|disomp|1"]
    job = next(j for j in jobs_of(CampaignSpec("paper", ("disomp",), (1,), 12, (parse_sweep("comm.loss_prob=0.5"),),
                                               "sitl")))
    alone = run_lockstep(plan_sitl(job.scenario, planner="disomp", steps=12, seed=1)).run.summary
    assert one["sitl.step_s"] == alone["sitl"]["step_s"] and one["mode"] == "lockstep"
    for key in ("targets_destroyed", "coverage", "min_separation_m", "max_turn_deg"):
        assert one[key] == alone[key], key


def test_what_no_campaign_may_be_is_one_line(tmp_path, capsys):
    for flags, said in ((["--seeds", "1,1"], "--seeds: 1 given twice"), (["--planners", "disomp,disomp"], "--planners: 'disomp' given twice"),
                        (["--vary", "comm.loss_prob=nan"], "--vary comm.loss_prob: nan is not a finite number")):
        assert main(["campaign", "--steps", "5", *flags, "--out", str(tmp_path / "x")]) == 2
        assert capsys.readouterr().err.strip() == f"disomp: error: {said}"
    f = tmp_path / "c.toml"
    f.write_text('steps = 0\n')
    assert main(["campaign", str(f), "--out", str(tmp_path / "y")]) == 2
    assert capsys.readouterr().err.strip() == f"disomp: error: {f}: steps: 0 is not 1..1,000,000"
    f.write_text('seeds = "0-99999999999"\n')
    assert main(["campaign", str(f), "--out", str(tmp_path / "y")]) == 2
    assert "at most 100,000 of them" in capsys.readouterr().err
    f.write_text('planners = ["disomp"]\nseeds = [3]\nsteps = 5\n')  # one run: no spread, no interval
    assert main(["campaign", str(f), "--out", str(tmp_path / "z"), "--no-plot"]) == 0
    st = json.loads((tmp_path / "z" / "campaign.json").read_text())["cells"][0]["planners"]["disomp"]["targets_destroyed"]
    assert st["n"] == 1 and st["std"] is None and st["ci95"] is None
    assert "(one run)" in capsys.readouterr().out


def test_one_folder_holds_one_campaign_at_a_time_and_an_edited_scenario_is_another(tmp_path, capsys):
    spec = CampaignSpec("paper", ("disomp",), (0,), 5)
    first = RunStore(tmp_path / "a", spec)
    with pytest.raises(CampaignError, match="another campaign is running in it"):
        RunStore(tmp_path / "a", spec)
    first.close()
    RunStore(tmp_path / "a", spec).close()  # free again once the first has closed
    sc = tmp_path / "mine.toml"
    sc.write_text('base = "paper"\n[comm]\nloss_prob = 0.1\n')
    args = ["campaign", "--scenario", str(sc), "--planners", "disomp", "--seeds", "0", "--steps", "5", "--out",
            str(tmp_path / "b"), "--no-plot"]
    assert main(args) == 0
    sc.write_text('base = "paper"\n[comm]\nloss_prob = 0.2\n')
    assert main(args) == 2
    assert "holds another campaign" in capsys.readouterr().err


def test_the_campaigns_pages_file_is_its_command(pytestconfig, tmp_path):
    text = (pytestconfig.rootpath / "docs" / "campaigns.md").read_text()
    section = text.split("# Campaigns", 1)[1]
    block = next(b.split("```", 1)[0] for b in section.split("```toml\n")[1:] if "[vary]" in b)
    command = section.split("    disomp campaign ", 1)[1].split("\n\n", 1)[0].replace("\\\n", " ").split()
    f = tmp_path / "sweep.toml"
    f.write_text(block)
    from sim_bridge.cli import parse_args
    from sim_bridge.cli.campaign import spec_of

    assert spec_from_toml(f) == spec_of(parse_args(["campaign", *command]))
