"""One task of a study, run in whatever process the executor chose: simulate a group of points
for a chunk of runs on one batch, and reduce each run to the study's per-run values.

Per run and algorithm, at every point (model.md 1.5 for the curves):
    msd_at[at]   MSD at the chosen iterations
    msd_steady   time mean of the MSD over the last ``steady_fraction`` of the iterations
    msd_final    MSD at the last iteration
    messages     scalars transmitted per iteration, time mean          (mobile)
    neighbors    mean number of nodes combined from, time mean         (mobile)
    capture      first iteration with the centroid within the capture radius (NaN: never; mobile)
    diverged_at  the iteration at which the run's state became non-finite (NaN: it did not; 0: a
                 static scenario that the theory shows mean-square unstable, not simulated)
and, when curves are kept, the per-run curves themselves.

A batch in which any row diverges is re-run point by point, and a diverging point row by row, so
that a diverged row never cuts short the other rows of its batch: every row's values are those it
gets when simulated alone, whichever points, algorithms and runs shared its task. After
divergence the MSD values of a row are +inf and its other values NaN.
"""

from __future__ import annotations

import os

import numpy as np

from ..core import threads as threads_setting
from ..core.stats import run_mean
from .plan import groups
from .spec import Study

#: per-run scalar values, by kind
SCALARS = {"mobile": ("msd_steady", "msd_final", "messages", "neighbors", "capture", "diverged_at"),
           "static": ("msd_steady", "msd_final", "diverged_at")}


def init_worker(threads: int, parent: int) -> None:
    """A process-pool worker: its numba threads, and a watch that ends it when its parent is gone
    (a parent killed with -9 cannot shut the pool down, and the worker would wait forever)."""
    import threading
    import time

    threads_setting.set_default(threads)

    def watch():
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="diffswarm-parent-watch").start()


def run_task(study: Study, group: int, runs: tuple, threads: int | None = None) -> dict:
    """{name: array of shape (*region, A, runs[1]-runs[0], ...)} for one task (pure: the same
    arguments give the same bits in any process, with any number of threads). ``threads``: numba
    threads while it runs (None: this process's setting, :mod:`diffswarm.core.threads`)."""
    with threads_setting.use(threads):
        return _run(study, group, runs)


def _run(study: Study, group: int, runs: tuple) -> dict:
    g = groups(study)[group]
    points = [study.point(ix) for ix in g.indices(study)]
    run_ids = list(range(*runs))
    out = _simulate(study, points, run_ids)
    region = tuple(b - a for a, b in g.region(study))
    return {k: v.reshape(region + v.shape[1:]) for k, v in out.items()}


# ----------------------------------------------------------------------------------------------


def _simulate(study: Study, points, run_ids) -> dict:
    """Per-run values (P, A, R, ...) of ``points``: one batch, or the fallback ladder on divergence."""
    try:
        curves, capture, diverged = _batch(study, points, run_ids)
    except _Unstable:
        diverged = True
    if diverged is False:  # (a divergence at iteration 0 is diverged = 0)
        return _values(study, points, curves, capture)
    if len(points) > 1:  # point by point: the points that do not diverge keep their batch's bits
        parts = [_simulate(study, [p], run_ids) for p in points]
        return {k: np.concatenate([part[k] for part in parts]) for k in parts[0]}
    return _row_by_row(study, points[0], run_ids)


def _row_by_row(study: Study, point, run_ids) -> dict:
    algs = study.algorithms
    field = "strategy.names" if study.kind == "static" else "simulation.algorithms"
    rows = []
    for a in algs:
        cfg = point.replace(**{field: [a]})
        per_run = []
        for j in run_ids:
            try:
                curves, capture, diverged = _batch(study, [cfg], [j])
                per_run.append(_values(study, [cfg], curves, capture, diverged_at=diverged))
            except _Unstable:
                per_run.append(_unstable(study, cfg))
        rows.append({k: np.concatenate([r[k] for r in per_run], axis=2) for k in per_run[0]})
    return {k: np.concatenate([r[k] for r in rows], axis=1) for k in rows[0]}


class _Unstable(Exception):
    """A static point that the theory shows mean-square unstable (refused before simulating)."""


def _batch(study: Study, points, run_ids):
    """(curves {name: (P, A, R, T)}, capture (P, A, R) or None, diverged iteration or False)."""
    base_dir = study.base_dir
    if study.kind == "static":
        from ..static import simulate_static_batch
        from ..theory import UnstableError

        try:
            ds = simulate_static_batch(points, runs=run_ids, keep_runs=True, raise_on_divergence=False, base_dir=base_dir)
        except UnstableError:
            raise _Unstable() from None
        ds = ds.rename(strategy="algorithm")
        capture = None
    else:
        from ..mobile import simulate_batch

        ds = simulate_batch(points, runs=run_ids, keep_runs=True, raise_on_divergence=False, base_dir=base_dir)
        capture = ds["capture"].values
    names = {"msd"} | ({"messages", "neighbors"} if study.kind == "mobile" else set())
    if study.settings.keep == "curves":
        names |= set(study.settings.curves)
    curves = {n: ds[f"{n}_run"].transpose("point", "algorithm", "run", "iteration").values for n in names}
    return curves, capture, ds.attrs.get("diverged_at_iteration", False)


def _values(study: Study, points, curves, capture, diverged_at=False) -> dict:
    """Reduce per-run curves (P, A, R, T) to the study's per-run values."""
    msd = curves["msd"]
    P, A, R, T = msd.shape
    if diverged_at is not False:
        msd = msd.copy()
        msd[..., diverged_at:] = np.inf
    tail = slice(int(T * (1 - study.steady_fraction())), T)
    out = {"msd_steady": run_mean(msd[..., tail], axis=-1), "msd_final": msd[..., T - 1],
           "diverged_at": np.full((P, A, R), np.nan if diverged_at is False else float(diverged_at))}
    if study.settings.msd_at:
        out["msd_at"] = msd[..., list(study.settings.msd_at)]
    if diverged_at is not False:
        out["msd_steady"] = np.full((P, A, R), np.inf)
    if study.kind == "mobile":
        for n in ("messages", "neighbors"):
            v = run_mean(curves[n], axis=-1)
            out[n] = np.full_like(v, np.nan) if diverged_at is not False else v
        out["capture"] = capture.astype(float)
    if study.settings.keep == "curves":
        for n in study.settings.curves:
            c = curves[n]
            if n == "msd":
                c = msd
            pad = np.full((P, A, R, study.max_iterations), np.nan)
            pad[..., :T] = c
            out[f"curve_{n}"] = pad
    return out


def _unstable(study: Study, cfg) -> dict:
    out = {"msd_steady": np.full((1, 1, 1), np.inf), "msd_final": np.full((1, 1, 1), np.inf),
           "diverged_at": np.zeros((1, 1, 1))}
    if study.settings.msd_at:
        out["msd_at"] = np.full((1, 1, 1, len(study.settings.msd_at)), np.inf)
    if study.settings.keep == "curves":
        for n in study.settings.curves:
            out[f"curve_{n}"] = np.full((1, 1, 1, study.max_iterations), np.inf if n == "msd" else np.nan)
    return out


__all__ = ["SCALARS", "run_task"]
