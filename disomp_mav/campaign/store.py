"""The campaign's folder: its spec, the record of the runs done (runs.jsonl) and the table
(runs.parquet), resumable and never half-written."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..outputs import write_json

from .spec import CampaignError, CampaignSpec, Job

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
