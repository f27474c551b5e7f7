"""A naive reference: model.md section 2.2 written the way the MATLAB ports write it.

Plain Python loops over nodes (and over neighbours), one run at a time, no vectorisation. It is
*not* part of the package: it is the baseline of benchmark (c) and, in the tests, an independent
implementation that the engine must match to round-off on identical random draws.

Scope: the seed's setup (range-and-direction sensing without angle noise, the n_nn-nearest rule,
uniform weights 1/|N_k|, data sharing on, unit pull), any of the five algorithms.
"""

from __future__ import annotations

import math

import numpy as np


def draws(cfg, gen):
    """The same draws, in the same order, as diffswarm.engine: x0, v0, then M normals per node and iteration."""
    N, M, T = cfg.network.nodes, cfg.network.dim, cfg.simulation.iterations
    x0 = cfg.network.region * gen.random((N, M))
    v0 = gen.standard_normal((N, M))
    v0 = v0 * cfg.network.initial_speed / np.sqrt((v0 * v0).sum(-1, keepdims=True))
    z = gen.standard_normal((T, N, M))
    return x0, v0, z


def naive_run(cfg, algorithm: str, gen) -> dict:
    """One run; returns per-iteration lists 'msd', 'step_size', 'neighbors'."""
    N, M, T = cfg.network.nodes, cfg.network.dim, cfg.simulation.iterations
    x0, v0, z = draws(cfg, gen)
    x = [list(map(float, x0[k])) for k in range(N)]
    v = [list(map(float, v0[k])) for k in range(N)]
    w = [[0.0] * M for _ in range(N)]
    vg = [list(v[k]) for k in range(N)]
    mu = [cfg.stepsize.mu0] * N
    sig2 = [0.0] * N
    w_o = list(cfg.w_o)
    kappa, R, n_nn = cfg.sensing.kappa, cfg.neighbors.radius, cfg.neighbors.n_nn
    ss, mo, eta = cfg.stepsize, cfg.motion, cfg.selective.eta
    selective = algorithm in ("proposed", "selective")
    variable = algorithm in ("proposed", "vss")
    cooperative = algorithm != "noncooperative"
    out = {"msd": [], "step_size": [], "neighbors": []}
    for i in range(T):
        u, d, dn, e2 = [None] * N, [0.0] * N, [0.0] * N, [0.0] * N
        for k in range(N):
            r = [w_o[m] - x[k][m] for m in range(M)]
            rho = math.sqrt(sum(c * c for c in r))
            u[k] = [c / rho for c in r]
            dn[k] = rho + math.sqrt(kappa) * rho * z[i, k, 0]
            d[k] = dn[k] + sum(u[k][m] * x[k][m] for m in range(M))
            e = d[k] - sum(u[k][m] * w[k][m] for m in range(M))
            e2[k] = e * e
            sig2[k] = e2[k] if i == 0 else eta * sig2[k] + (1 - eta) * e2[k]
        G, Nk = [], []
        for k in range(N):
            cand = []
            for l in range(N):
                if l != k:
                    dist = math.sqrt(sum((x[l][m] - x[k][m]) ** 2 for m in range(M)))
                    if dist <= R:
                        cand.append((dist, l))
            cand.sort()
            G.append([l for _, l in cand[:n_nn]])
            if not cooperative:
                Nk.append([])
            elif selective:
                Nk.append([l for l in G[k] if sig2[l] <= sig2[k]])
            else:
                Nk.append(list(G[k]))
        for k in range(N):
            if variable:
                if ss.far_test == "estimate":
                    far = sum((w[k][m] - x[k][m]) ** 2 for m in range(M)) > ss.s
                else:
                    far = dn[k] ** 2 > ss.s
                if far:
                    mu[k] = min(ss.alpha * mu[k], ss.mu_max)
                else:
                    mu[k] = min(max(ss.beta * mu[k] + ss.gamma * e2[k], ss.mu_min), ss.mu_max)
            else:
                mu[k] = cfg.diffusion.mu
        psi, s = [], []
        for k in range(N):
            c = 1.0 / (len(Nk[k]) + 1)
            grad = [0.0] * M
            vgrad = [0.0] * M
            for l in [k] + Nk[k]:
                e = d[l] - sum(u[l][m] * w[k][m] for m in range(M))
                for m in range(M):
                    grad[m] += c * e * u[l][m]
                    vgrad[m] += c * (v[l][m] - vg[k][m])
            psi.append([w[k][m] + mu[k] * grad[m] for m in range(M)])
            s.append([vg[k][m] + cfg.diffusion.delta * vgrad[m] for m in range(M)])
        for k in range(N):
            a = 1.0 / (len(Nk[k]) + 1)
            w[k] = [sum(a * psi[l][m] for l in [k] + Nk[k]) for m in range(M)]
            vg[k] = [sum(a * s[l][m] for l in [k] + Nk[k]) for m in range(M)]
        out["msd"].append(sum(sum((w_o[m] - w[k][m]) ** 2 for m in range(M)) for k in range(N)) / N)
        out["step_size"].append(sum(mu) / N)
        out["neighbors"].append(sum(len(n) for n in Nk) / N)
        new_v = []
        for k in range(N):
            y = [w[k][m] - x[k][m] for m in range(M)]
            ny = math.sqrt(sum(c * c for c in y))
            pull = [c / ny if ny > 0 else 0.0 for c in y]
            delta = [0.0] * M
            for l in G[k]:
                dl = [x[l][m] - x[k][m] for m in range(M)]
                nd = math.sqrt(sum(c * c for c in dl))
                if nd > 0:
                    for m in range(M):
                        delta[m] += (nd - mo.r) * dl[m] / nd
            new_v.append([mo.xi1 * pull[m] + mo.xi2 * vg[k][m] + mo.xi3 * delta[m] for m in range(M)])
        v = new_v
        x = [[x[k][m] + mo.dt * v[k][m] for m in range(M)] for k in range(N)]
    return out
