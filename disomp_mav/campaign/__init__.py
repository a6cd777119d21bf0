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


from .engines import CONNECT_TIMEOUT_S, MAX_RESTARTS, cores, run_campaign, run_dask, run_kinematic, run_local, worker_count
from .report import campaign_table, plot_sweeps, summarise, write_results
from .spec import (DEFAULT_PLANNERS, DEFAULT_SEEDS, KINDS, MAX_SEEDS, MEASURES, TIMING, CampaignError, CampaignSpec, Job,
                   Sweep, cell_scenarios, check_spec, jobs_of, parse_sweep, place_uavs, run_key, scenario_digest,
                   spec_from_toml)
from .statistics import paired, statistics, welch
from .store import RunStore, row_of

__all__ = ["CampaignSpec", "Sweep", "Job", "CampaignError", "RunStore", "place_uavs", "cell_scenarios", "jobs_of",
           "run_local", "run_dask", "run_kinematic", "row_of", "summarise", "write_results", "statistics", "paired",
           "welch", "run_campaign", "worker_count", "cores", "check_spec", "scenario_digest", "parse_sweep", "TIMING",
           "MEASURES", "spec_from_toml", "campaign_table", "plot_sweeps", "run_key", "DEFAULT_PLANNERS", "DEFAULT_SEEDS",
           "KINDS", "MAX_SEEDS", "CONNECT_TIMEOUT_S", "MAX_RESTARTS"]
