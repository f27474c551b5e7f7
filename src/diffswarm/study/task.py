"""One task of a study, run in whatever process the executor chose: simulate a group of points
for a chunk of runs on one batch, and reduce each run to the study's per-run values.

Per run and algorithm, at every point (model.md 1.5 for the curves)::

    msd_at[at]   MSD at the chosen iterations
    msd_steady   time mean of the MSD over the last steady_fraction of the iterations
    msd_final    MSD at the last iteration
    messages     scalars transmitted per iteration, time mean          (mobile)
    neighbors    mean number of nodes combined from, time mean         (mobile)
    transmissions_broadcast, transmissions_unicast, scalars_broadcast, scalars_unicast,
    bits_broadcast, bits_unicast
                 the traffic per iteration (TRAFFIC, stages/channel.py), time means,
                 in transmissions, scalars and bits per iteration (both kinds)
    capture      first iteration with the centroid within the capture radius (NaN: never; mobile)
    diverged_at  the iteration at which the run's state became non-finite (NaN: it did not; 0: a
                 static scenario that the theory shows mean-square unstable, not simulated)

and, when curves are kept, the per-run curves themselves.

A diverged row never cuts short the other rows of its batch (the engine stops rows alone), so every
row's values are those it gets when simulated alone, whichever points, algorithms and runs shared
its task. After divergence the MSD values of a row are +inf and its other values NaN. Only a static
point that the theory refuses as unstable is re-run alone, algorithm by algorithm.
"""

from __future__ import annotations

import os

import numpy as np

from ..core import threads as threads_setting
from ..core.stats import run_mean
from ..stages import channel as _channel
from .plan import Task
from .spec import Study

#: the traffic curves a study keeps as time means (transmissions, scalars and bits per iteration,
#: broadcast and unicast links; stages/channel.py): the cost axis of an error-against-bits front
TRAFFIC = _channel.TRAFFIC


def traffic(study: Study) -> tuple:
    """The traffic curves of :data:`TRAFFIC` that the study's kind records (both kinds do).

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    tuple of str
        The curve names, kept per run as time means.
    """
    return tuple(n for n in TRAFFIC if n in study.network.metrics and n not in study.network.study_curves)



def init_worker(threads: int, parent: int) -> None:
    """A process-pool worker: its numba threads, and a watch that ends it when its parent is gone
    (a parent killed with -9 cannot shut the pool down, and the worker would wait forever).

    Parameters
    ----------
    threads : int
        Numba threads of the worker.
    parent : int
        The parent's process id.
    """
    import threading
    import time

    threads_setting.set_default(threads)

    def watch():
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True, name="diffswarm-parent-watch").start()


def run_task(study: Study, task: Task, threads: int | None = None) -> dict:
    """``{name: array of shape (*region, A, runs[1]-runs[0], ...)}`` for one task of the study's plan
    (pure: the same arguments give the same bits in any process, with any number of threads).
    ``threads``: numba threads while it runs (None: this process's setting, :mod:`diffswarm.core.threads`).

    Parameters
    ----------
    study : Study
        The study.
    task : Task
        The task (its group's points and runs).
    threads : int, optional
        Numba threads while it runs.

    Returns
    -------
    dict
        {variable: array} as :func:`diffswarm.study.store.write_task` stores it.
    """
    with threads_setting.use(threads):
        return _run(study, task)


def _run(study: Study, task: Task) -> dict:
    g = task.group
    points = [study.point(ix) for ix in g.indices()]
    out = _simulate(study, points, list(range(*task.runs)))
    region = tuple(b - a for a, b in g.region)
    return {k: v.reshape(region + v.shape[1:]) for k, v in out.items()}


# ----------------------------------------------------------------------------------------------


def _simulate(study: Study, points, run_ids) -> dict:
    """Per-run values (P, A, R, ...) of ``points``: one batch; a static batch that the theory
    refuses is split until the unstable (point, algorithm) pairs stand alone."""
    try:
        return _values(study, *_batch(study, points, run_ids))
    except _Unstable:
        pass
    if len(points) > 1:
        parts = [_simulate(study, [p], run_ids) for p in points]
        return {k: np.concatenate([part[k] for part in parts]) for k in parts[0]}
    rows = []
    for a in study.algorithms:
        cfg = points[0].replace(**{"simulation.algorithms": [a]})
        try:
            rows.append(_values(study, *_batch(study, [cfg], run_ids)))
        except _Unstable:
            rows.append({k: np.concatenate([v] * len(run_ids), axis=2) for k, v in _unstable(study, cfg).items()})
    return {k: np.concatenate([r[k] for r in rows], axis=1) for k in rows[0]}


class _Unstable(Exception):
    """A static point that the theory shows mean-square unstable (refused before simulating)."""


def _batch(study: Study, points, run_ids):
    """(curves {name: (P, A, R, T)}, capture (P, A, R) or None, diverged_at (P, A, R): the iteration, NaN: none)."""
    from ..theory import UnstableError

    kind = study.network
    try:
        ds = kind.simulate_batch(points, runs=run_ids, keep_runs=True, raise_on_divergence=False, base_dir=study.base_dir)
    except UnstableError:
        raise _Unstable() from None
    capture = ds["capture"].values if kind.has_capture else None
    names = set(kind.study_curves) | set(traffic(study))
    if study.settings.keep == "curves":
        names |= set(study.settings.curves)
    curves = {n: ds[f"{n}_run"].transpose("point", "algorithm", "run", "iteration").values for n in names}
    at = ds["diverged_at"].transpose("point", "algorithm", "run").values.astype(float)
    return curves, capture, np.where(at < 0, np.nan, at)


def _values(study: Study, curves, capture, diverged_at) -> dict:
    """Reduce per-run curves (P, A, R, T) to the study's per-run values; a row that diverged
    (``diverged_at`` not NaN) has +inf MSD from then on and NaN for the rest."""
    msd = curves["msd"]
    P, A, R, T = msd.shape
    gone = ~np.isnan(diverged_at)
    tail = slice(int(T * (1 - study.steady_fraction())), T)
    out = {"msd_steady": np.where(gone, np.inf, run_mean(msd[..., tail], axis=-1)), "msd_final": msd[..., T - 1],
           "diverged_at": diverged_at}
    if study.settings.msd_at:
        out["msd_at"] = msd[..., list(study.settings.msd_at)]
    for n in study.network.study_curves[1:] + traffic(study):  # time means besides the MSD (messages, neighbours, bits)
        out[n] = np.where(gone, np.nan, run_mean(curves[n], axis=-1))
    if capture is not None:
        out["capture"] = capture.astype(float)
    if study.settings.keep == "curves":
        for n in study.settings.curves:
            pad = np.full((P, A, R, study.max_iterations), np.nan)
            pad[..., :T] = curves[n]
            out[f"curve_{n}"] = pad
    return out


def _unstable(study: Study, cfg) -> dict:
    out = {"msd_steady": np.full((1, 1, 1), np.inf), "msd_final": np.full((1, 1, 1), np.inf),
           "diverged_at": np.zeros((1, 1, 1)), **{n: np.full((1, 1, 1), np.nan) for n in traffic(study)}}
    if study.settings.msd_at:
        out["msd_at"] = np.full((1, 1, 1, len(study.settings.msd_at)), np.inf)
    if study.settings.keep == "curves":
        for n in study.settings.curves:
            out[f"curve_{n}"] = np.full((1, 1, 1, study.max_iterations), np.inf if n == "msd" else np.nan)
    return out


__all__ = ["TRAFFIC", "run_task", "traffic"]
