"""Campaigns: a scenario's fields swept, times planners, times seeds; run on local processes or
on a dask.distributed cluster, resumable, into one table.

A campaign (:class:`CampaignSpec`) is a scenario, planners, seeds, sweeps and a number of
steps. Its cells are every combination of the swept values (the product, in the order given);
a run is one (cell, planner, seed), with the same seed giving the same run wherever it runs.
A swept field is any scalar field of the scenario by its dotted name (``comm.loss_prob``,
``uav_model.detect_radius_m``, ``steps`` is not one: it is the campaign's), and ``uavs=N``
places N UAVs by :func:`place_uavs`. Each cell's scenario is validated as a scenario file is,
before any run starts.

What a campaign leaves in its folder:

- ``campaign-spec.json``: what it is, with the SHA-256 of its scenario as loaded. Started
  again on the same folder with the same arguments (and the same scenario), it runs only
  what is missing; otherwise it is refused. ``.lock`` keeps a second campaign out of a
  folder while one runs in it.
- ``runs.jsonl``: one line per finished run, appended and flushed as each one ends. It is the
  record of what is done: a line cut short by a killed client is dropped when read back, and
  that run is run again; a run is never recorded twice.
- ``runs.parquet``: the table, a row per run (the swept values, planner, seed, and every scalar
  of the run's ``summary.json``, nested names joined with dots), rewritten whole through a
  temporary file and a rename, so that it is never half-written.
- ``campaign.json``: per cell and planner the mean, standard deviation and 95% interval of each
  measure, and per cell the pairwise tests of the planners (paired by seed); ``sweep-*.png``.

Engines (:func:`run_local`, :func:`run_dask`) take the runs still to do and hand each result
back as it ends. A run that raises is recorded with its error and left out of the statistics.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import tomllib
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .kinematic import simulate
from .outputs import write_json
from .pool import quiet_worker, stop_pool, stops_held
from .scenario import MAX_STEPS, Scenario, ScenarioError, load_scenario, scenario_from_dict, scenario_to_dict

__all__ = ["CampaignSpec", "Sweep", "Job", "CampaignError", "RunStore", "place_uavs", "cell_scenarios", "jobs_of",
           "run_local", "run_dask", "run_kinematic", "row_of", "summarise", "write_results", "statistics",
           "run_campaign", "worker_count", "cores", "check_spec", "scenario_digest", "parse_sweep", "TIMING", "MEASURES", "spec_from_toml", "campaign_table"]

MEASURES = ("targets_destroyed", "coverage", "attack_value")
DEFAULT_PLANNERS = ("disomp", "scan")
DEFAULT_SEEDS = tuple(range(20))
TIMING = ("wall_s", "decision_ms.median", "decision_ms.p99")  # columns that measure the machine, not the run
KINDS = ("kinematic", "sitl")
CONNECT_TIMEOUT_S = 10   # how long to look for a dask scheduler before saying it is not there
MAX_RESTARTS = 5          # a local pool whose workers keep dying is given up after this many new pools
_TABLES = ("area", "uav_model", "aco", "comm", "target_model")


class CampaignError(ValueError):
    """A campaign that cannot run as asked; the message is one line."""


# ---------------------------------------------------------------------------- the campaign


@dataclass(frozen=True)
class Sweep:
    field: str                  # a dotted scenario field, or "uavs"
    values: tuple


@dataclass(frozen=True)
class CampaignSpec:
    scenario: str
    planners: tuple[str, ...]
    seeds: tuple[int, ...]
    steps: int
    sweeps: tuple[Sweep, ...] = ()
    kind: str = "kinematic"

    def cells(self) -> list[dict]:
        """Every combination of the swept values, as {field: value}, in the order given."""
        return [dict(zip([s.field for s in self.sweeps], combo)) for combo in itertools.product(*[s.values for s in self.sweeps])]

    def to_json(self) -> dict:
        d = asdict(self)
        d["sweeps"] = [{"field": s.field, "values": list(s.values)} for s in self.sweeps]
        d["planners"], d["seeds"] = list(self.planners), list(self.seeds)
        return d


def parse_sweep(text: str) -> Sweep:
    """``FIELD=V1,V2,...`` (values as TOML scalars: 0.2, 4, true, "name")."""
    name, eq, values = text.partition("=")
    name = name.strip()
    if not eq or not name or not values.strip():
        raise CampaignError(f"--vary {text!r}: expected FIELD=V1,V2,...")
    out = []
    for v in values.split(","):
        v = v.strip()
        try:
            out.append(tomllib.loads(f"v = {v}")["v"])
        except tomllib.TOMLDecodeError:
            out.append(v)
    _check_field(name)
    if len(set(map(repr, out))) < len(out):
        raise CampaignError(f"--vary {name}: a value given twice")
    return Sweep(name, tuple(out))


def _check_field(name: str) -> None:
    if name == "uavs":
        return
    from dataclasses import fields

    parts = name.split(".")
    if len(parts) != 2 or parts[0] not in _TABLES:
        raise CampaignError(f"--vary {name}: not a scenario field (TABLE.FIELD with TABLE one of {', '.join(_TABLES)}, "
                            "or uavs)")
    cls = {f.name: f.type for f in fields(Scenario)}[parts[0]]
    from . import scenario as _sc

    known = {f.name for f in fields(getattr(_sc, cls) if isinstance(cls, str) else cls)}
    if parts[1] not in known:
        raise CampaignError(f"--vary {name}: {parts[0]} has no field {parts[1]!r}")


def spec_from_toml(path: str | Path) -> CampaignSpec:
    """A campaign file: ``scenario``, ``planners``, ``seeds`` (a list, or "A-B"), ``steps``,
    ``kind`` and a ``[vary]`` table of field = [values]."""
    from .inputs import read_toml

    try:
        d = read_toml(path)
    except ValueError as e:
        raise CampaignError(str(e)) from None
    known = {"scenario", "planners", "seeds", "steps", "kind", "vary"}
    extra = sorted(set(d) - known)
    if extra:
        raise CampaignError(f"{path}: unknown key {extra[0]!r} (known: {', '.join(sorted(known))})")
    try:
        seeds = d.get("seeds", list(DEFAULT_SEEDS))
        if isinstance(seeds, str):
            a, _, b = seeds.partition("-")
            lo, hi = int(a), int(b or a)
            if not 0 <= lo <= hi < lo + MAX_SEEDS:
                raise CampaignError(f"{path}: seeds: {seeds!r} is not A-B with 0 <= A <= B, at most {MAX_SEEDS:,} of them")
            seeds = list(range(lo, hi + 1))
        vary = d.get("vary", {})
        if not isinstance(vary, dict):
            raise CampaignError(f"{path}: vary: expected a table of field = [values]")
        sweeps = []
        for k, v in vary.items():
            if isinstance(v, dict):  # a dotted key makes a nested table: comm.loss_prob = [...]
                for kk, vv in v.items():
                    _check_field(f"{k}.{kk}")
                    sweeps.append(Sweep(f"{k}.{kk}", tuple(vv if isinstance(vv, list) else [vv])))
            else:
                _check_field(k)
                sweeps.append(Sweep(k, tuple(v if isinstance(v, list) else [v])))
        planners = d.get("planners", list(DEFAULT_PLANNERS))
        scenario = str(d.get("scenario", "paper"))
        steps = d.get("steps")
        if steps is None:
            try:
                steps = load_scenario(scenario).steps
            except ScenarioError as e:
                raise CampaignError(str(e)) from None
        if not isinstance(planners, list) or not isinstance(seeds, list):
            raise CampaignError(f"{path}: planners and seeds: expected lists")
        spec = CampaignSpec(scenario, tuple(planners), tuple(seeds), steps, tuple(sweeps), str(d.get("kind", "kinematic")))
        try:
            check_spec(spec)
        except CampaignError as e:
            raise CampaignError(f"{path}: {e}") from None
        return spec
    except (TypeError, ValueError) as e:
        if isinstance(e, CampaignError):
            raise
        raise CampaignError(f"{path}: {e}") from None


def place_uavs(d: dict, n: int) -> dict:
    """The scenario (as data) with UAVs 1..N, starts evenly spaced on the segment from its first
    UAV's start to its last's, both ends included (one UAV in the scenario: a step apart going
    east from it). A UAV whose id the scenario has keeps its join step; events of UAVs beyond N
    are dropped. For ``paper`` (UAVs at (8, 12) and (8, 8) km), N = 2 is the paper's own."""
    if not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 250:
        raise CampaignError(f"--vary uavs: {n!r} is not a number of UAVs (1..250)")
    old = d.get("uav", [])
    if not old:
        raise CampaignError("--vary uavs: the scenario has no UAV to place the others from")
    (x0, y0), (x1, y1) = (old[0]["x_m"], old[0]["y_m"]), (old[-1]["x_m"], old[-1]["y_m"])
    if len(old) == 1 or (x0, y0) == (x1, y1):
        step = d.get("uav_model", {}).get("speed_mps", 200.0) * d.get("uav_model", {}).get("step_s", 1.0)
        x1, y1 = x0 + step * (n - 1), y0
    joins = {u["id"]: u.get("join_step", 0) for u in old}
    uavs = []
    for k in range(n):
        f = k / (n - 1) if n > 1 else 0.0
        u = {"id": k + 1, "x_m": round(x0 + f * (x1 - x0), 3), "y_m": round(y0 + f * (y1 - y0), 3)}
        if joins.get(k + 1):
            u["join_step"] = joins[k + 1]
        uavs.append(u)
    out = dict(d)
    out["uav"] = uavs
    out["event"] = [e for e in d.get("event", []) if e["uav"] <= n]
    return out


def _label(params: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in params.items()) or "base"


def cell_scenarios(spec: CampaignSpec) -> list[tuple[dict, Scenario]]:
    """(params, scenario) of every cell, each validated; a cell that is no valid scenario is
    refused in one line naming it."""
    try:
        base = scenario_to_dict(load_scenario(spec.scenario))
    except ScenarioError as e:
        raise CampaignError(str(e)) from None
    out = []
    for params in spec.cells():
        d = json.loads(json.dumps(base))
        for name, value in params.items():
            if name == "uavs":
                d = place_uavs(d, value)
            else:
                table, key = name.split(".")
                d.setdefault(table, {})[key] = value
        try:
            sc = scenario_from_dict(d, f"cell {_label(params)}")
        except ScenarioError as e:
            raise CampaignError(str(e)) from None
        out.append((params, sc))
    return out


@dataclass(frozen=True)
class Job:
    key: str
    cell: int
    params: dict = field(hash=False)
    scenario: Scenario = field(hash=False)
    planner: str = ""
    seed: int = 0
    steps: int = 0
    kind: str = "kinematic"


def run_key(params: dict, planner: str, seed: int) -> str:
    """A run's name: its swept values, planner and seed (the same on every machine)."""
    return f"{_label(params)}|{planner}|{seed}"


MAX_SEEDS = 100_000


def check_spec(spec: CampaignSpec) -> None:
    """What any campaign must be, from flags or a file: one line for the first thing that is not."""
    from .agent import PLANNERS

    if spec.kind not in KINDS:
        raise CampaignError(f"kind: {spec.kind!r} is not one of {', '.join(KINDS)}")
    if not spec.planners or not spec.seeds:
        raise CampaignError("planners and seeds: a campaign needs at least one of each")
    for name, items in (("planners", spec.planners), ("seeds", spec.seeds), ("vary", [w.field for w in spec.sweeps])):
        dup = next((x for i, x in enumerate(items) if x in items[:i]), None)
        if dup is not None:
            raise CampaignError(f"{name}: {dup!r} given twice")
    bad = [p for p in spec.planners if p not in PLANNERS]
    if bad:
        raise CampaignError(f"planners: unknown planner {bad[0]!r} (known: {', '.join(PLANNERS)})")
    if len(spec.seeds) > MAX_SEEDS or not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 2**63
                                              for x in spec.seeds):
        raise CampaignError(f"seeds: at most {MAX_SEEDS:,} whole numbers, each 0..2^63-1")
    if not (isinstance(spec.steps, int) and not isinstance(spec.steps, bool) and 1 <= spec.steps <= MAX_STEPS):
        raise CampaignError(f"steps: {spec.steps!r} is not 1..{MAX_STEPS:,}")
    for w in spec.sweeps:
        if not w.values:
            raise CampaignError(f"vary {w.field}: no values")
        for v in w.values:
            if isinstance(v, float) and not math.isfinite(v):
                raise CampaignError(f"vary {w.field}: {v!r} is not a finite number")
            if not isinstance(v, (int, float, str, bool)):
                raise CampaignError(f"vary {w.field}: {v!r} is not a number, a word or true/false")
        if len(set(map(repr, w.values))) < len(w.values):
            raise CampaignError(f"vary {w.field}: a value given twice")


def scenario_digest(spec: CampaignSpec) -> str:
    """SHA-256 of the campaign's scenario as loaded: a scenario file edited between two starts
    is another campaign."""
    import hashlib

    return hashlib.sha256(json.dumps(scenario_to_dict(load_scenario(spec.scenario)), sort_keys=True).encode()).hexdigest()


def jobs_of(spec: CampaignSpec) -> list[Job]:
    check_spec(spec)
    return [Job(run_key(params, p, seed), i, params, sc, p, seed, spec.steps, spec.kind)
            for i, (params, sc) in enumerate(cell_scenarios(spec)) for p in spec.planners for seed in spec.seeds]


def run_kinematic(job: Job) -> dict:
    """One run in the kinematic simulator: its summary.json."""
    return simulate(job.scenario, job.planner, job.steps, job.seed).summary


# ---------------------------------------------------------------------------- rows and the store


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, name + "."))
        elif v is None or isinstance(v, (bool, int, float, str)):
            out[name] = v
    return out


def row_of(job: Job, summary: dict | None, error: str | None = None) -> dict:
    """A run's row: its name, cell, swept values, planner, seed, then every scalar of its summary."""
    row = {"run": job.key, "cell": job.cell, **{f"vary.{k}": v for k, v in job.params.items()},
           "planner": job.planner, "seed": job.seed, "kind": job.kind, "steps": job.steps, "error": error}
    if summary is not None:
        for k, v in _flat(summary).items():
            if k not in ("planner", "seed", "steps"):
                row[k] = v
    return row


class RunStore:
    """The campaign's folder (see the module docstring)."""

    def __init__(self, out: str | Path, spec: CampaignSpec, digest: str | None = None):
        self.out = Path(out)
        if self.out.exists() and not self.out.is_dir():
            raise CampaignError(f"--out {self.out}: exists and is not a folder")
        self.out.mkdir(parents=True, exist_ok=True)
        self._lock = (self.out / ".lock").open("a")
        try:
            import fcntl

            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:
            pass
        except OSError:
            self._lock.close()
            raise CampaignError(f"--out {self.out}: another campaign is running in it") from None
        self.spec_path = self.out / "campaign-spec.json"
        self.log_path = self.out / "runs.jsonl"
        want = {**spec.to_json(), "scenario_sha256": digest}
        if self.spec_path.exists():
            try:
                have = json.loads(self.spec_path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as e:
                raise CampaignError(f"{self.spec_path}: unreadable ({e}); use another --out") from None
            if have != want:
                self._lock.close()
                raise CampaignError(f"--out {self.out}: holds another campaign ({self.spec_path}); "
                                    "give the same arguments to resume it, or another --out")
        elif self.log_path.exists():
            self._lock.close()
            raise CampaignError(f"--out {self.out}: holds runs.jsonl but no campaign-spec.json; use another --out")
        else:
            write_json(self.spec_path, want)
        self.rows: dict[str, dict] = {}
        self.torn = 0
        if self.log_path.exists():
            with self.log_path.open("rb") as fh:
                data = fh.read()
            good_end = 0
            for line in data.splitlines(keepends=True):
                try:
                    row = json.loads(line)
                    if not line.endswith(b"\n") or not isinstance(row, dict) or "run" not in row:
                        raise ValueError
                except ValueError:
                    self.torn += 1  # cut short by a kill: that run is run again
                    break
                self.rows.setdefault(row["run"], row)
                good_end += len(line)
            if good_end < len(data):
                with self.log_path.open("r+b") as fh:
                    fh.truncate(good_end)
        self._fh = self.log_path.open("a", encoding="utf-8")

    def done(self, key: str) -> bool:
        return key in self.rows

    def add(self, row: dict) -> None:
        if row["run"] in self.rows:
            return
        self._fh.write(json.dumps(row, allow_nan=True) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.rows[row["run"]] = row  # only once it is on disk

    def close(self) -> None:
        self._fh.close()
        self._catch_up()
        self._lock.close()  # and with it the lock

    def _catch_up(self) -> None:
        """Rows on disk that :attr:`rows` lacks: a run whose line was written when an interrupt
        stopped :meth:`add` before it noted it. The table then holds every run the log holds."""
        with self.log_path.open("rb") as fh:
            for line in fh.read().splitlines(keepends=True):
                try:
                    row = json.loads(line)
                except ValueError:
                    break
                if line.endswith(b"\n") and isinstance(row, dict) and "run" in row:
                    self.rows.setdefault(row["run"], row)

    def write_table(self) -> Path:
        """runs.parquet, whole, through a temporary file and a rename."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = list(self.rows.values())
        names = list(dict.fromkeys(k for r in rows for k in r))
        columns = {}
        for name in names:
            values = [r.get(name) for r in rows]
            try:
                columns[name] = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError):  # mixed kinds (1 and "a"), or beyond int64: as text
                columns[name] = pa.array([None if v is None else str(v) for v in values])
        path = self.out / "runs.parquet"
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        pq.write_table(pa.table(columns), tmp)
        os.replace(tmp, path)
        return path


# ---------------------------------------------------------------------------- engines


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


# ---------------------------------------------------------------------------- results


def statistics(values: list[float]) -> dict:
    """Mean, sample standard deviation and a 95% confidence interval of the mean (Student t).
    One value has no spread and no interval (None), and no value no mean either."""
    a = np.asarray(values, dtype=float)
    n = len(a)
    if n < 2:
        return {"mean": float(a.mean()) if n else None, "std": None, "ci95": None, "n": n}
    mean = float(a.mean())
    std = float(a.std(ddof=1))
    half = _t95(n - 1) * std / math.sqrt(n)
    return {"mean": mean, "std": std, "ci95": [mean - half, mean + half], "n": n}


def _t95(dof: int) -> float:
    """Two-sided 95% quantile of Student's t."""
    from scipy.stats import t

    return float(t.ppf(0.975, dof))


def summarise(spec: CampaignSpec, rows: list[dict]) -> dict:
    """campaign.json: per cell, per planner the statistics of each measure, and the pairwise
    paired-by-seed tests of targets destroyed and coverage."""
    from .benchmark import paired

    out = {"campaign": spec.to_json(), "runs": len(rows), "errors": sum(r.get("error") is not None for r in rows),
           "cells": []}
    for i, params in enumerate(spec.cells()):
        mine = [r for r in rows if r["cell"] == i and r.get("error") is None]
        cell = {"cell": i, "params": params, "planners": {}, "pairs": {}}
        by = {p: {r["seed"]: r for r in mine if r["planner"] == p} for p in spec.planners}
        for p in spec.planners:
            rs = [by[p][s] for s in sorted(by[p])]
            cell["planners"][p] = {m: statistics([r[m] for r in rs]) for m in MEASURES}
        for a, b in itertools.combinations(spec.planners, 2):
            seeds = sorted(set(by[a]) & set(by[b]))
            if len(seeds) > 1:
                cell["pairs"][f"{a} - {b}"] = {m: paired([by[a][s][m] for s in seeds], [by[b][s][m] for s in seeds])
                                               for m in ("targets_destroyed", "coverage")}
        out["cells"].append(cell)
    return out


def write_results(spec: CampaignSpec, store: RunStore, plot: bool = True) -> dict:
    """runs.parquet, campaign.json and the sweep plots, from what the store holds."""
    store.write_table()
    result = summarise(spec, list(store.rows.values()))
    write_json(store.out / "campaign.json", result)
    (store.out / "campaign.md").write_text(campaign_table(result), encoding="utf-8")
    if plot:
        plot_sweeps(spec, result, store.out)
    return result


def campaign_table(result: dict) -> str:
    """campaign.md: per cell, each planner's mean targets destroyed and coverage with their 95%
    intervals, the best mean in bold (and any whose interval reaches it)."""
    spec = result["campaign"]
    planners = spec["planners"]
    fields = [s["field"] for s in spec["sweeps"]]
    lines = [f"{spec['scenario']}, {len(spec['seeds'])} seeds per cell ({spec['seeds'][0]}..{spec['seeds'][-1]}), "
             f"{spec['steps']} steps, {spec['kind']}; mean [95% interval]", ""]
    for measure, scale, fmt in (("targets_destroyed", 1.0, "{:.2f}"), ("coverage", 100.0, "{:.1f}")):
        lines.append(f"{'targets destroyed' if measure == 'targets_destroyed' else 'coverage (%)'}:")
        lines.append("")
        lines.append("| " + " | ".join(fields or ["cell"]) + " | " + " | ".join(planners) + " |")
        lines.append("|" + "---|" * len(fields or ["cell"]) + "---:|" * len(planners))
        for cell in result["cells"]:
            st = {p: cell["planners"][p][measure] for p in planners}
            best = max((v["mean"] for v in st.values() if v["n"]), default=math.nan)
            row = []
            for p in planners:
                v = st[p]
                if not v["n"]:
                    row.append("-")
                    continue
                if v["ci95"] is None:  # one run: no interval to compare
                    row.append(f"{fmt.format(v['mean'] * scale)} (n=1)")
                    continue
                text = f"{fmt.format(v['mean'] * scale)} [{fmt.format(v['ci95'][0] * scale)}, {fmt.format(v['ci95'][1] * scale)}]"
                row.append(f"**{text}**" if v["ci95"][1] >= best else text)
            lines.append("| " + " | ".join(str(cell["params"][f]) for f in fields) + (" | " if fields else "all | ")
                         + " | ".join(row) + " |")
        lines.append("")
    return "\n".join(lines)


def plot_sweeps(spec: CampaignSpec, result: dict, out: Path) -> list[Path]:
    """sweep-FIELD.png for each swept field (sweep.png without one): targets destroyed and
    coverage against it, a line per planner, the 95% interval as a band; one column per
    combination of the other swept values (up to four; beyond that, their runs pooled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    cells = result["cells"]
    axes_fields = [s.field for s in spec.sweeps] or [None]
    for fld in axes_fields:
        others = [s for s in spec.sweeps if s.field != fld]
        combos = list(itertools.product(*[s.values for s in others])) if others else [()]
        pooled = len(combos) > 4
        if pooled:
            combos = [None]
        xs = next(s.values for s in spec.sweeps if s.field == fld) if fld else (0,)
        fig, axes = plt.subplots(2, len(combos), figsize=(3.6 * len(combos) + 1, 6), dpi=100, squeeze=False)
        for col, combo in enumerate(combos):
            for row, measure in enumerate(("targets_destroyed", "coverage")):
                ax = axes[row][col]
                for p in spec.planners:
                    mean, lo, hi = [], [], []
                    for x in xs:
                        picked = [c for c in cells if (fld is None or c["params"][fld] == x)
                                  and (combo is None or all(c["params"][o.field] == v for o, v in zip(others, combo)))]
                        stats = [c["planners"][p][measure] for c in picked if c["planners"][p][measure]["n"]]
                        if not stats:
                            mean.append(math.nan), lo.append(math.nan), hi.append(math.nan)
                            continue
                        n = sum(s["n"] for s in stats)
                        m = sum(s["mean"] * s["n"] for s in stats) / n
                        halves = [(s["ci95"][1] - s["ci95"][0]) / 2 if s["ci95"] else math.nan for s in stats]
                        # pooled cells: the interval of the mean of independent means, weighted by runs
                        half = math.sqrt(sum((h * s["n"]) ** 2 for h, s in zip(halves, stats))) / n
                        scale = 100.0 if measure == "coverage" else 1.0
                        mean.append(m * scale), lo.append((m - half) * scale), hi.append((m + half) * scale)
                    xv = [float(x) if isinstance(x, (int, float)) else i for i, x in enumerate(xs)]
                    line, = ax.plot(xv, mean, "o-", ms=3, lw=1.2, label=p)
                    ax.fill_between(xv, lo, hi, color=line.get_color(), alpha=0.18, lw=0)
                if fld == "uavs" and min(xv) > 0 and max(xv) >= 4 * min(xv):
                    ax.set_xscale("log", base=2)  # swarm sizes double
                if fld is not None:
                    ax.set_xticks(xv, [str(x) for x in xs])
                    ax.minorticks_off()
                ax.set_ylabel("targets destroyed" if measure == "targets_destroyed" else "coverage (%)")
                ax.set_xlabel(fld or "")
                ax.grid(alpha=0.3)
                if row == 0:
                    title = "all runs" if combo is None else ", ".join(f"{o.field}={v}" for o, v in zip(others, combo)) or spec.scenario
                    ax.set_title(title, fontsize=9)
        axes[0][0].legend(fontsize=8)
        fig.suptitle(f"{spec.scenario}: {len(spec.seeds)} seeds per point, {spec.steps} steps ({spec.kind}); band: 95% interval",
                     fontsize=10)
        fig.tight_layout()
        path = out / (f"sweep-{re.sub(r'[^A-Za-z0-9_.-]', '_', fld)}.png" if fld else "sweep.png")
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written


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
