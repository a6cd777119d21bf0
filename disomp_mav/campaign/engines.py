"""Where a campaign's runs are flown: local processes or a dask.distributed cluster, each
result handed back as it ends; and the kinematic run of one job."""

from __future__ import annotations

import os
import re
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from ..kinematic import simulate
from ..pool import quiet_worker, stop_pool, stops_held
from ..scenario import Scenario

from .spec import CampaignError, Job, MEASURES, run_key
from .statistics import statistics

CONNECT_TIMEOUT_S = 10   # how long to look for a dask scheduler before saying it is not there
MAX_RESTARTS = 5          # a local pool whose workers keep dying is given up after this many new pools


def run_kinematic(job: Job) -> dict:
    """One run in the kinematic simulator: its summary.json."""
    return simulate(job.scenario, job.planner, job.steps, job.seed).summary


def cores() -> int:
    """The cores this process may use (its CPU affinity, where the system says it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def worker_count(requested: int | None, jobs: int) -> int:
    """Processes for ``jobs`` runs: as asked (default: one per core), never more than the runs."""
    return max(1, min(requested or cores(), jobs))


def run_local(jobs: list[Job], run, on_result, workers: int | None = None) -> int:
    """Every job on local processes (``workers``, default one per core), ``on_result(job,
    summary, error)`` as each ends. A worker that dies takes its pool's unfinished runs with it:
    they are run again in a new pool; after MAX_RESTARTS deaths in a row with no run ending in
    between, the campaign stops (what ended is kept). Returns how many pools were started again."""
    pending = {j.key: j for j in jobs}
    restarts = in_a_row = 0
    while pending:
        n = worker_count(workers, len(pending))
        if n == 1 and workers == 1:
            for job in list(pending.values()):
                _call(run, job, on_result)
                del pending[job.key]
            return restarts
        ex = ProcessPoolExecutor(max_workers=n, initializer=quiet_worker)
        broken = False
        try:
            futures = {}
            with stops_held():   # the workers are forked here: a stop waits until the pool knows them
                for job in pending.values():
                    futures[ex.submit(run, job)] = job
            for fut in as_completed(futures):
                job = futures[fut]
                try:
                    summary = fut.result()
                except BrokenProcessPool:
                    broken = True
                    continue
                except Exception as e:  # the run itself failed: recorded, not retried
                    on_result(job, None, _one_line(e))
                else:
                    on_result(job, summary, None)
                del pending[job.key]
                in_a_row = 0
            ex.shutdown(wait=True, cancel_futures=True)
        except BrokenProcessPool:
            broken = True
            stop_pool(ex)
        except BaseException:
            stop_pool(ex)
            raise
        if broken:
            restarts += 1
            in_a_row += 1
            if in_a_row > MAX_RESTARTS:
                raise CampaignError(f"local workers died {in_a_row} times in a row with no run ending; {len(pending)} "
                                    "runs left (run again to resume)")
    return restarts


def _call(run, job, on_result) -> None:
    try:
        summary = run(job)
    except Exception as e:
        on_result(job, None, _one_line(e))
    else:
        on_result(job, summary, None)


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    return f"{type(e).__name__}: {text}"[:500]


def _refused_at_once(address: str) -> None:
    """A ``tcp://HOST:PORT`` where nothing listens is said at once (dask's client would try
    again until its timeout)."""
    import socket
    from urllib.parse import urlsplit

    try:
        u = urlsplit(address)
        host, port = u.hostname, u.port
    except ValueError:
        return
    if u.scheme != "tcp" or not host or port is None:
        return
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except ConnectionRefusedError:
        raise CampaignError(f"--scheduler {address}: no dask scheduler there (connection refused)") from None
    except OSError:
        return   # unreachable, or slow: the client says so in its own words


def run_dask(jobs: list[Job], run, on_result, scheduler) -> None:
    """Every job as one task on a dask.distributed cluster (``scheduler``: its address, or a
    ``Client``), ``on_result`` as each ends. The cluster runs a task again when its worker dies
    (its ``allowed-failures``); a task it gives up on is recorded with the error."""
    from concurrent.futures import CancelledError

    from distributed import Client, as_completed as dask_completed
    from distributed.scheduler import KilledWorker

    try:
        from distributed.client import FutureCancelledError
    except ImportError:  # older distributed: a cancelled future raises CancelledError
        FutureCancelledError = CancelledError

    own = not isinstance(scheduler, Client)
    if own:
        _refused_at_once(scheduler)
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S) if own else scheduler
    except (OSError, TimeoutError, ValueError) as e:
        raise CampaignError(f"--scheduler {scheduler}: no dask scheduler there ({_one_line(e)})") from None
    token = os.urandom(4).hex()
    try:
        by_key = {}
        futures = []
        for job in jobs:
            key = f"disomp-run-{token}-{re.sub(r'[^A-Za-z0-9_.=,+-]', '_', job.key)}"
            fut = client.submit(run, job, key=key, pure=False)
            by_key[fut.key] = job
            futures.append(fut)
        lost = 0
        try:
            for fut in dask_completed(futures):
                job = by_key[fut.key]
                try:
                    summary = fut.result()
                except (CancelledError, FutureCancelledError, KilledWorker, OSError):
                    lost += 1  # the cluster's failure, not the run's: left unrecorded, to run again
                except Exception as e:
                    on_result(job, None, _one_line(e))
                else:
                    on_result(job, summary, None)
                fut.release()
        except BaseException:
            client.cancel(futures)
            raise
        if lost:
            raise CampaignError(f"the dask cluster lost {lost} runs (a scheduler gone, or workers killed too often); "
                                "run again to resume")
    finally:
        if own:
            client.close()


def run_campaign(scenario: Scenario, planners: list[str], runs: int, steps: int, workers: int | None = None) -> dict:
    """Seeds 0..runs-1 of every planner on ``scenario``, on local processes, kept in memory:
    {"planners": {p: {measure: statistics, "runs": [summaries]}}}."""
    jobs = [Job(run_key({}, p, seed), 0, {}, scenario, p, seed, steps) for p in planners for seed in range(runs)]
    got: dict[str, dict] = {}

    def keep(job, summary, error):
        if error is not None:
            raise CampaignError(f"{job.key}: {error}")
        got[job.key] = summary

    run_local(jobs, run_kinematic, keep, workers)
    out = {"scenario": scenario.name, "runs": runs, "steps": steps, "planners": {}}
    for p in planners:
        mine = [got[run_key({}, p, seed)] for seed in range(runs)]
        out["planners"][p] = {**{m: statistics([s[m] for s in mine]) for m in MEASURES}, "runs": mine}
    return out
