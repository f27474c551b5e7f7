"""Recording: per-row metrics of an iteration, the curves they fill, and the divergence guard.

A composition names its metrics function ``(ns) -> {name: (B,) values}``; the engine stores them in
:class:`Curves` (point, algorithm, run, iteration), NaN where nothing was computed, and checks the
guard metrics first: a NaN or inf there stops the simulation at that iteration
(:class:`~diffswarm.errors.SimulationDiverged`), keeping every iteration recorded before it.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..errors import SimulationDiverged
from .vec import sq_norm


class Curves:
    """Per-run scalar curves: ``values[name]`` of shape (P, A, R, T)."""

    def __init__(self, names, P: int, A: int, R: int, T: int):
        self.values = {n: np.full((P, A, R, T), np.nan) for n in names}

    def store(self, metrics: dict, i: int, runs: slice, P: int, A: int):
        for name, v in metrics.items():
            self.values[name][:, :, runs, i] = v.reshape(P, A, -1)


def guard(metrics: dict, names, i: int, describe) -> None:
    """Raise SimulationDiverged if a guard metric of any row is not finite (``describe(b)`` names row b)."""
    ok = np.isfinite(metrics[names[0]])
    for n in names[1:]:
        ok &= np.isfinite(metrics[n])
    if not ok.all():
        bad = np.flatnonzero(~ok)
        where = ", ".join(describe(int(b)) for b in bad[:5])
        raise SimulationDiverged(f"state became non-finite at iteration {i} ({where}{' ...' if len(bad) > 5 else ''})",
                                 iteration=i)


def estimate_msd(w, w_o) -> np.ndarray:
    """(1/N) sum_k ||w°(i) - w_{k,i}||^2 per row (model.md 3.0), w_o (B, M)."""
    return sq_norm(w_o[:, None, :] - w).mean(axis=1)


@njit(parallel=True, cache=True, nogil=True)
def swarm_metrics(w, w_o, x, v, vg, mu, n_comb, dist):
    """Per-row metrics of a mobile network, one pass (model.md 1.5, 2.2 step 9): columns
    0 msd = (1/N) sum_k ||w° - w_k||^2     1 mean mu_k        2 mean (|N_k| - 1)   3 sum (|N_k| - 1)
    4 ||x-bar - w°||                       5 ||v-bar||        6 mean ||v_k||       7 min dist (+inf: none)
    8 (1/N) sum_k ||v-bar - v^g_k||^2      9 (1/N) sum_k ||v-bar - v_k||^2
    Arrays (B, N, M) / (B, N) / w_o (B, M) / dist (B, N*K)."""
    R, N, M = x.shape
    out = np.empty((R, 10))
    for r in prange(R):
        vbar = np.zeros(M)
        xbar = np.zeros(M)
        msd = 0.0
        smu = 0.0
        links = 0.0
        speed = 0.0
        for k in range(N):
            s = 0.0
            sp = 0.0
            for m in range(M):
                e = w_o[r, m] - w[r, k, m]
                s += e * e
                sp += v[r, k, m] * v[r, k, m]
                vbar[m] += v[r, k, m]
                xbar[m] += x[r, k, m]
            msd += s
            speed += np.sqrt(sp)
            smu += mu[r, k]
            links += n_comb[r, k]
        cd = 0.0
        cs = 0.0
        for m in range(M):
            vbar[m] /= N
            c = xbar[m] / N - w_o[r, m]
            cd += c * c
            cs += vbar[m] * vbar[m]
        vm = 0.0
        dg = 0.0
        for k in range(N):
            for m in range(M):
                a = vbar[m] - vg[r, k, m]
                vm += a * a
                b = vbar[m] - v[r, k, m]
                dg += b * b
        mind = np.inf
        for j in range(dist.shape[1]):
            mind = min(mind, dist[r, j])
        out[r, 0] = msd / N
        out[r, 1] = smu / N
        out[r, 2] = links / N
        out[r, 3] = links
        out[r, 4] = np.sqrt(cd)
        out[r, 5] = np.sqrt(cs)
        out[r, 6] = speed / N
        out[r, 7] = mind
        out[r, 8] = vm / N
        out[r, 9] = dg / N
    return out
