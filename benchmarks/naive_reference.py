"""A naive reference: model.md section 2.2 written the way the MATLAB ports write it.

Plain Python loops over nodes (and over neighbours), one run at a time, no vectorisation. It is
*not* part of the package: it is the baseline of benchmark (c) and, in the tests, an independent
implementation that the engine must match to round-off on identical random draws.

Scope (each selected by the config field named):
- algorithms atc, proposed, vss, selective, noncooperative (adapt then combine, ATC) and cta
  (combine then adapt: phi_k = sum a_lk w_l, w_k = phi_k + mu sum c_lk u_l^T (d_l - u_l phi_k));
- sensing.model "range" (the seed's u-form, with angle noise sensing.sigma_theta) or "position"
  (Tu & Sayed's q-form, q_k = w° + sqrt(kappa) rho_k z_k);
- neighbors.rule "nearest" (n_nn nearest within R) or "radius" (all within R, index order);
- diffusion.combination "uniform" (a_lk = 1/|N_k|) or "adaptive_relative_variance" (ATC-type
  algorithms only: a_lk proportional to 1/g2_kl, g2_kl = (1-nu) g2_kl + nu ||psi_l - w_{k,i-1}||^2
  remembered per ordered pair of nodes); the data weights c_lk are 1/|N_k| with
  diffusion.share_data, else c_kk = 1 and no neighbour terms;
- stepsize.far_test "estimate" or "range"; selective.oracle_variance (rank, and move, by the
  true sigma^2 instead of sigma^2-hat);
- motion.h "unit" or "saturated" (s_h), motion.normalize_spacing, motion.xi_g (move toward less noise).
"""

from __future__ import annotations

import math

import numpy as np

#: what each algorithm changes (model.md E11, E12; diffswarm.algorithms):
#: (variable step size, selective neighbours, cooperative, order of the diffusion steps)
ALGORITHMS = {
    "atc": (False, False, True, "atc"),
    "proposed": (True, True, True, "atc"),
    "vss": (True, False, True, "atc"),
    "selective": (False, True, True, "atc"),
    "noncooperative": (False, False, False, "atc"),
    "cta": (False, False, True, "cta"),
    "centralized": (False, False, True, "centralized"),
    "kwong-johnston": ("kj", False, True, "atc"),  # mu = clip(beta mu + gamma e^2) everywhere (model.md 3.7)
}

VAR_FLOOR = 1e-300  # adaptive_relative_variance: 1/max(g2, VAR_FLOOR)


def draws(gen, N, M, T, region, initial_speed):
    """The same draws, in the same order, as diffswarm.engine: x0, v0, then M normals per node and iteration."""
    x0 = region * gen.random((N, M))
    v0 = gen.standard_normal((N, M))
    v0 = v0 * initial_speed / np.sqrt((v0 * v0).sum(-1, keepdims=True))
    z = gen.standard_normal((T, N, M))
    return x0, v0, z


def dot(a, b):
    return sum(a[m] * b[m] for m in range(len(a)))


def norm(a):
    return math.sqrt(dot(a, a))


def naive_run(cfg, algorithm: str, gen) -> dict:
    """One run; returns per-iteration lists 'msd', 'step_size', 'neighbors'."""
    # ---- every config read --------------------------------------------------------------------
    N, M, T = cfg.network.nodes, cfg.network.dim, cfg.simulation.iterations
    region, initial_speed = cfg.initial.size, cfg.initial.speed  # the box [0, size]^M
    w_o = list(cfg.w_o)
    model, kappa, sigma_theta, eps = cfg.sensing.model, cfg.sensing.kappa, cfg.sensing.sigma_theta, cfg.sensing.eps
    rule, R, n_nn = cfg.neighbors.rule, cfg.neighbors.radius, cfg.neighbors.n_nn
    mu_fixed, delta = cfg.diffusion.mu, cfg.diffusion.delta
    share_data, combination = cfg.diffusion.share_data, cfg.diffusion.combination
    nu = cfg.diffusion.nu if combination == "adaptive_relative_variance" else None
    ss = cfg.stepsize
    mu0, alpha, beta, gamma, mu_min, mu_max, s, far_test = (ss.mu0, ss.alpha, ss.beta, ss.gamma, ss.mu_min, ss.mu_max,
                                                            ss.s, ss.far_test)
    eta, oracle_variance = cfg.selective.eta, cfg.selective.oracle_variance
    mo = cfg.motion
    xi1, xi2, xi3, xi_g, dt, r_space = mo.xi1, mo.xi2, mo.xi3, mo.xi_g, mo.dt, mo.r
    h_rule, s_h, normalize_spacing = mo.h, mo.s_h, mo.normalize_spacing
    # -------------------------------------------------------------------------------------------
    variable, selective, cooperative, order = ALGORITHMS[algorithm]
    if model not in ("range", "position") or rule not in ("nearest", "radius"):
        raise NotImplementedError(f"sensing.model {model!r} / neighbors.rule {rule!r}")
    if combination not in ("uniform", "adaptive_relative_variance"):
        raise NotImplementedError(f"diffusion.combination {combination!r}")
    if combination != "uniform" and order == "cta":
        raise NotImplementedError("adaptive_relative_variance is defined for ATC-type algorithms only")

    x0, v0, z = draws(gen, N, M, T, region, initial_speed)
    x = [list(map(float, x0[k])) for k in range(N)]  # x_{k,i}
    v = [list(map(float, v0[k])) for k in range(N)]  # v_{k,i}
    w = [[0.0] * M for _ in range(N)]  # w_{k,i-1}
    vg = [list(v[k]) for k in range(N)]  # v^g_{k,i-1}
    mu = [mu0] * N
    sig2 = [0.0] * N  # sigma^2-hat
    g2 = {}  # adaptive_relative_variance: g2[(k, l)], kept across iterations
    out = {"msd": [], "step_size": [], "neighbors": []}
    for i in range(T):
        # 1-3 sense at x_{k,i}; a-priori error at the node's own data; noise-variance estimate
        u, d, q = [None] * N, [0.0] * N, [None] * N
        dn, e2, true_var = [0.0] * N, [0.0] * N, [0.0] * N
        for k in range(N):
            r = [w_o[m] - x[k][m] for m in range(M)]
            rho = norm(r)
            if model == "range":
                dn[k] = rho + math.sqrt(kappa) * rho * z[i, k, 0]
                if rho < eps:  # direction undefined: no adaptation term from this node (E9)
                    u[k], d[k] = [0.0] * M, 0.0
                else:
                    u[k] = [r[m] / rho for m in range(M)]
                    if sigma_theta > 0:
                        th = math.atan2(u[k][1], u[k][0]) + sigma_theta * z[i, k, 1]
                        if M == 2:
                            u[k] = [math.cos(th), math.sin(th)]
                        else:
                            ph = math.asin(min(1.0, max(-1.0, u[k][2]))) + sigma_theta * z[i, k, 2]
                            u[k] = [math.cos(th) * math.cos(ph), math.sin(th) * math.cos(ph), math.sin(ph)]
                    d[k] = dn[k] + dot(u[k], x[k])
                e = d[k] - dot(u[k], w[k])
                e2[k] = e * e
                true_var[k] = kappa * rho**2
            else:
                q[k] = [w_o[m] + math.sqrt(kappa) * rho * z[i, k, m] for m in range(M)]
                e2[k] = sum((q[k][m] - w[k][m]) ** 2 for m in range(M))
                dn[k] = norm([q[k][m] - x[k][m] for m in range(M)])
                true_var[k] = M * kappa * rho**2
            sig2[k] = e2[k] if i == 0 else eta * sig2[k] + (1 - eta) * e2[k]
        rank = true_var if oracle_variance else sig2  # what the selective rule and g_k compare

        # 4 neighbourhoods: geometric G_k \ {k} (spacing, always) and combining N_k \ {k}
        G, Nk = [], []
        for k in range(N):
            cand = []
            for l in range(N):
                if l != k:
                    dist = math.sqrt(sum((x[l][m] - x[k][m]) ** 2 for m in range(M)))
                    if dist <= R:
                        cand.append((dist, l))
            if rule == "nearest":
                cand.sort()
                G.append([l for _, l in cand[:n_nn]])
            else:
                G.append([l for _, l in cand])  # index order, no cap
            if not cooperative:
                Nk.append([])
            elif selective:
                Nk.append([l for l in G[k] if rank[l] <= rank[k]])
            else:
                Nk.append(list(G[k]))

        # 5 step size
        for k in range(N):
            if variable == "kj":
                mu[k] = min(max(beta * mu[k] + gamma * e2[k], mu_min), mu_max)
            elif variable:
                if far_test == "estimate":
                    far = sum((w[k][m] - x[k][m]) ** 2 for m in range(M)) > s
                else:
                    far = dn[k] ** 2 > s
                if far:
                    mu[k] = min(alpha * mu[k], mu_max)
                else:
                    mu[k] = min(max(beta * mu[k] + gamma * e2[k], mu_min), mu_max)
            else:
                mu[k] = mu_fixed

        # data weights C[k] = [(l, c_lk)], node k itself first
        C = []
        for k in range(N):
            if share_data:
                n_k = len(Nk[k]) + 1
                C.append([(l, 1.0 / n_k) for l in [k] + Nk[k]])
            else:
                C.append([(k, 1.0)])

        def adapt(k, est, vel):
            """est + mu_k sum_l c_lk (data_l - regressor_l est) and vel + delta sum_l c_lk (v_l - vel)."""
            grad, vgrad = [0.0] * M, [0.0] * M
            for l, c_lk in C[k]:
                if model == "range":
                    e = d[l] - dot(u[l], est)
                    for m in range(M):
                        grad[m] += c_lk * e * u[l][m]
                else:
                    for m in range(M):
                        grad[m] += c_lk * (q[l][m] - est[m])
                for m in range(M):
                    vgrad[m] += c_lk * (v[l][m] - vel[m])
            return [est[m] + mu[k] * grad[m] for m in range(M)], [vel[m] + delta * vgrad[m] for m in range(M)]

        def uniform_a(k):
            n_k = len(Nk[k]) + 1
            return [(l, 1.0 / n_k) for l in [k] + Nk[k]]

        if order == "atc":
            # 6 adapt: psi_k, s_k from w_{k,i-1}, v^g_{k,i-1}
            psi, sv = [None] * N, [None] * N
            for k in range(N):
                psi[k], sv[k] = adapt(k, w[k], vg[k])
            # combination weights A[k] = [(l, a_lk)], node k itself first
            A = []
            for k in range(N):
                if combination == "uniform":
                    A.append(uniform_a(k))
                else:  # adaptive relative variance
                    inv = []
                    for l in [k] + Nk[k]:
                        cur = sum((psi[l][m] - w[k][m]) ** 2 for m in range(M))
                        g2[(k, l)] = cur if (k, l) not in g2 else (1 - nu) * g2[(k, l)] + nu * cur
                        inv.append((l, 1.0 / max(g2[(k, l)], VAR_FLOOR)))
                    total = sum(val for _, val in inv)
                    A.append([(l, val / total) for l, val in inv])
            # 7 combine -> w_{k,i}, v^g_{k,i}
            w = [[sum(a_lk * psi[l][m] for l, a_lk in A[k]) for m in range(M)] for k in range(N)]
            vg = [[sum(a_lk * sv[l][m] for l, a_lk in A[k]) for m in range(M)] for k in range(N)]
        elif order == "centralized":
            # a fusion centre averages every node's gradient (and velocity); every node holds the result
            wc, vgc = w[0], vg[0]
            grad, vgrad = [0.0] * M, [0.0] * M
            for l in range(N):
                if model == "range":
                    e = d[l] - dot(u[l], wc)
                    for m in range(M):
                        grad[m] += e * u[l][m] / N
                else:
                    for m in range(M):
                        grad[m] += (q[l][m] - wc[m]) / N
                for m in range(M):
                    vgrad[m] += (v[l][m] - vgc[m]) / N
            mu_bar = sum(mu) / N
            w = [[wc[m] + mu_bar * grad[m] for m in range(M)] for _ in range(N)]
            vg = [[vgc[m] + delta * vgrad[m] for m in range(M)] for _ in range(N)]
            Nk = [[l for l in range(N) if l != k] for k in range(N)]  # it combines with everyone
        else:
            # cta: combine w_{.,i-1}, v^g_{.,i-1} first, then adapt from the combined estimates
            A = [uniform_a(k) for k in range(N)]
            phi = [[sum(a_lk * w[l][m] for l, a_lk in A[k]) for m in range(M)] for k in range(N)]
            phiv = [[sum(a_lk * vg[l][m] for l, a_lk in A[k]) for m in range(M)] for k in range(N)]
            new_w, new_vg = [None] * N, [None] * N
            for k in range(N):
                new_w[k], new_vg[k] = adapt(k, phi[k], phiv[k])
            w, vg = new_w, new_vg

        # 9 record
        out["msd"].append(sum(sum((w_o[m] - w[k][m]) ** 2 for m in range(M)) for k in range(N)) / N)
        out["step_size"].append(sum(mu) / N)
        out["neighbors"].append(sum(len(n) for n in Nk) / N)

        # 8 move, from w_{k,i}, v^g_{k,i} and the positions x_{k,i}
        new_v = []
        for k in range(N):
            y = [w[k][m] - x[k][m] for m in range(M)]
            ny = norm(y)
            if ny == 0:
                pull = [0.0] * M  # h(0) = 0
            elif h_rule == "unit":
                pull = [y[m] / ny for m in range(M)]
            elif ny <= s_h:  # saturated, near field
                pull = list(y)
            else:  # saturated, far field
                pull = [s_h * y[m] / ny for m in range(M)]
            spacing, g = [0.0] * M, [0.0] * M
            for l in G[k]:
                dl = [x[l][m] - x[k][m] for m in range(M)]
                nd = norm(dl)
                if nd > 0:  # coincident neighbours are skipped
                    for m in range(M):
                        spacing[m] += (nd - r_space) * dl[m] / nd
                        if xi_g > 0:
                            g[m] -= (rank[l] - rank[k]) * dl[m] / nd
            scale = xi3 / max(len(G[k]), 1) if normalize_spacing else xi3  # len(G[k]) = |G_k| - 1
            vk = [xi1 * pull[m] + xi2 * vg[k][m] + scale * spacing[m] for m in range(M)]
            if xi_g > 0:
                ng = norm(g)
                if ng > 0:
                    vk = [vk[m] + xi_g * g[m] / ng for m in range(M)]
            new_v.append(vk)
        v = new_v
        x = [[x[k][m] + dt * v[k][m] for m in range(M)] for k in range(N)]
    return out
