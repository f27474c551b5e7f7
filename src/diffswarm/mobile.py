"""simulate(): the Python front door to mobile adaptive networks."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

from .algorithms import ALGORITHMS
from .config import Config, ConfigError
from .engine import ARRIVAL_RADIUS, simulate_curves
from .results import mobile_dataset


def simulate(config: Config | None = None, algorithms: Sequence[str] | None = None, runs: int | Sequence[int] | None = None,
             iterations: int | None = None, seed: int | None = None, keep_runs: bool = False,
             progress: bool = False, chunk_runs: int | None = None, raise_on_divergence: bool = True) -> xr.Dataset:
    """Simulate a mobile adaptive network and return the run-averaged curves as an xarray Dataset.

    config: a :class:`Config` (default: the paper's setup). algorithms, runs, iterations, seed
    override the config's ``simulation`` section; ``runs`` is a count (runs 0..runs-1) or explicit
    run ids (run j always uses child j of SeedSequence(seed), so ``runs=[7]`` reproduces run 7 of
    any larger study bit for bit). Snapshots at or past ``iterations`` are dropped.
    keep_runs adds per-run curves. A non-finite state raises :class:`SimulationDiverged`, whose
    ``partial`` holds the Dataset computed until then (or, with raise_on_divergence=False, that
    Dataset is returned with attribute ``diverged_at_iteration``).
    """
    cfg = config if config is not None else Config()
    changes = {}
    if algorithms is not None:
        changes["simulation.algorithms"] = list(algorithms)
    if iterations is not None:
        changes["simulation.iterations"] = iterations
        changes["simulation.snapshots"] = [s for s in cfg.simulation.snapshots if isinstance(iterations, int) and s < iterations]
    if seed is not None:
        changes["simulation.seed"] = seed
    if isinstance(runs, (int, np.integer)):
        changes["simulation.runs"] = int(runs)
        run_ids = None
    elif runs is not None:
        run_ids = [int(j) for j in runs]
        if not run_ids or min(run_ids) < 0:
            raise ConfigError("runs", f"run ids must be a non-empty list of integers >= 0, got {list(runs)!r}")
        changes["simulation.runs"] = len(run_ids)
    else:
        run_ids = None
    if changes:
        cfg = cfg.replace(**changes)
    if run_ids is None:
        run_ids = list(range(cfg.simulation.runs))
    algs = list(cfg.simulation.algorithms)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=cfg.simulation.iterations * _n_chunks(cfg, run_ids, chunk_runs, len(algs)),
                   desc="diffswarm", unit="it", delay=1.0, leave=False)
    try:
        curves, pos, vel, diverged = simulate_curves(cfg, algs, run_ids, chunk_runs, bar)
    finally:
        if bar is not None:
            bar.close()
    ds = mobile_dataset(curves, pos, vel, cfg, algs, run_ids, keep_runs, ARRIVAL_RADIUS, diverged)
    if diverged is not None:
        diverged.partial = ds
        if raise_on_divergence:
            raise diverged
    return ds


def _n_chunks(cfg, run_ids, chunk_runs, A):
    from .engine import default_chunk

    c = chunk_runs or default_chunk(cfg, len(run_ids), A)
    return -(-len(run_ids) // c)


__all__ = ["simulate", "ALGORITHMS"]
