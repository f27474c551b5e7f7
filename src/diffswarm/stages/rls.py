"""Diffusion RLS (Cattivelli, Lopes & Sayed 2008, "Diffusion recursive least-squares for
distributed estimation over adaptive networks", IEEE TSP 56(5)): the update order ``rls``.

Every node k carries its inverse covariance P_{k,i} (M x M; the order's state ``P``, (B, N, M, M))
and, each iteration, runs RLS over the data of its neighbourhood, then combines::

    incremental step:  psi <- w_{k,i-1},  P <- lambda^{-1} P_{k,i-1};  for l in N_k (own data first):
                           psi <- psi + c_lk P u_l^T (d_l - u_l psi) / (1 + c_lk u_l P u_l^T)
                           P   <- P - c_lk P u_l^T u_l P / (1 + c_lk u_l P u_l^T)
                       psi_{k,i} = psi,  P_{k,i} = P
    spatial step:      w_{k,i} = sum_{l in N_k} a_lk psi_{l,i}

with P_{k,-1} = delta^{-1} I (``[orders.rls] lam``, ``delta``). C's weights c_lk are the
scenario's (``diffusion.share_data`` false: C = I, only the node's own data). The sequence of
rank-one steps is the block update P_{k,i}^{-1} = lambda P_{k,i-1}^{-1} + sum_l c_lk u_l^T u_l,
psi = w + P_{k,i} sum_l c_lk u_l^T (d_l - u_l w) in exact arithmetic (so the order of the
neighbours changes only round-off), i.e. psi_{k,i} minimises

    sum_{j <= i} lambda^{i-j} sum_l c_lk (d_l(j) - u_{l,j} psi)^2 + lambda^{i+1} delta ||psi||^2

when w_{k,j} = psi_{k,j} (no combination). The spatial step is the scenario's combine step
(``op.combine``: A's weights, learned weights, a robust combiner, forged values from adversaries);
on mobile networks v^g keeps its LMS-type step with delta (``diffusion.delta``, model.md 1.3).

The q-form (static ``data.regressors = "identity"``, mobile ``sensing.model = "position"``) has
the datum q_l = w° + eta_l: M scalar regressions d = e_m^T w° + eta_m, which RLS takes one
coordinate after the other (the same rank-one step with u = e_m^T, exactly the block step with
regressor I_M). There P_{k,i} = p_{k,i} I stays deterministic and the theory below is exact.

Theory (:func:`rls_theory`, ``Prediction.exact`` False in the u-form): replacing P_{k,i} by the
inverse of the mean of P_{k,i}^{-1}, p_{k,i} I with 1/p_{k,i} = lambda / p_{k,i-1} + r_k,
r_k = sum_l c_lk sigma_{u,l}^2, the error recursion is

    w~_i = A^T [ D_i w~_{i-1} - P_i s_i ],  D_i = diag_k(1 - p_{k,i} r_k) = diag_k(lambda p_{k,i} / p_{k,i-1}),

with s_k = sum_l c_lk u_l^T v_l, i.e. diffusion LMS (ATC) with the deterministic step p_{k,i} and the
fluctuation of sum_l c_lk u_l^T u_l about its mean left out (the ergodicity assumption of
Cattivelli et al.'s analysis, lambda close to 1). In steady state p_k = (1 - lambda) / r_k, D = lambda I:
the MSD is the solution of W = lambda^2 A^T W A + (1 - lambda)^2 A^T R^-1 G R^-1 A (G = the
covariance of s), which is tier 2 of the LMS theory (:func:`diffswarm.theory.lyapunov_msd`) with
mu_k = (1 - lambda) / r_k. We use this form (Cattivelli et al.'s, as we reconstruct it from their
assumptions: P_{k,i} replaced by its steady-state mean, the regressors independent of it); the
LMS form with the same step and the fourth moments of Gaussian data
(:func:`diffswarm.theory.exact_msd`) differs from it by O((1 - lambda)^2) and lies further
from the simulated RLS (tests/test_rls.py measures both).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..core.constraints import Real, param
from ..core.vec import rows
from ..errors import ConfigError
from .orders import Estimates, Prediction, order
from .weights import no_neighbour_weights

#: the u-form transient is reported once the data window is nearly full: lambda^{i+1} <= WINDOW_FILL
#: (before that P_{k,i} is far from the inverse of its mean P_{k,i}^{-1}, few data being badly
#: conditioned, and the approximation converges faster than RLS does: measured 0.6-2 dB too low at
#: i ~ 100-150, lambda = 0.99-0.995, M = 2-10; within 0.25 dB from lambda^{i+1} <= 0.05)
WINDOW_FILL = 0.05


def rls_init(B: int, N: int, M: int, network, *, lam, delta) -> dict:
    """P_{k,-1} = delta^{-1} I_M at every node.

    Parameters
    ----------
    B, N, M : int
        Rows, nodes and taps.
    network : object or None
        The static network (unused).
    lam : float or numpy.ndarray
        Forgetting factor lambda (unused here).
    delta : float or numpy.ndarray
        Regularisation delta, one value or (B, 1) per row.

    Returns
    -------
    dict
        ``P``: (B, N, M, M) the inverse covariances P_{k,-1}.
    """
    inv = 1.0 / np.broadcast_to(np.asarray(delta, float).reshape(-1), (B,))
    return {"P": inv[:, None, None, None] * np.broadcast_to(np.eye(M), (B, N, M, M))}


def rls_theory(cfg, net, alg, lms=None) -> Prediction:
    """The network MSD of diffusion RLS on a static network (module docstring): the deterministic-P
    recursion, exact in the q-form, an approximation for lambda close to 1 in the u-form.

    W_i = A^T (D_i (W_{i-1} + q2 11^T) D_i + P_i G P_i) A per coordinate, m_i = A^T D_i (m_{i-1} + jump)
    for the mean error, MSD_i = (M tr W_i + sum_k ||m_{k,i}||^2) / N; steady state: tier 2 of the LMS
    theory with mu_k = (1 - lambda) / r_k. In the u-form the transient is NaN until
    lambda^{i+1} <= WINDOW_FILL.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario ([orders.rls], data, iterations).
    net : Network
        Its resolved network (A, C, sigma_u^2, sigma_v^2, w°).
    alg : Algorithm
        The algorithm (non-cooperative: A = C = I).

    Returns
    -------
    Prediction
        ``transient`` (T,), ``steady``; ``exact`` in the q-form only.
    """
    from .. import theory

    lam, delta = float(cfg.orders.rules.get("rls", "lam")), float(cfg.orders.rules.get("rls", "delta"))
    M, T, reg = cfg.data.taps, cfg.simulation.iterations, cfg.data.regressors
    A, C = (net.A, net.C) if alg.cooperative else (np.eye(net.N), np.eye(net.N))
    su2 = np.asarray(net.sigma_u2, float)  # R_l = sigma_{u,l}^2 I (1 in the q-form)
    r = C.T @ su2  # r_k = sum_l c_lk sigma_{u,l}^2
    mu = (1 - lam) / r
    R_u = theory.isotropic(su2, M)
    Q = cfg.data.q2 if cfg.data.q2 > 0 else None
    if lam < 1:
        steady = theory.lyapunov_msd(A, C, mu, R_u, sigma_v2=net.sigma_v2, order="atc", Q=Q).network
    else:  # an ever-growing window: the MSD -> 0, or grows without bound under a random walk of w°
        steady = 0.0 if Q is None else float("inf")
    G = np.einsum("lk,lj,l->kj", C, C, np.asarray(net.sigma_v2, float) * su2)  # per coordinate
    transient = _transient(A, r, G, lam, delta, T, M, net.w_o, net.w_o_after, cfg.data.change_at, cfg.data.q2)
    exact = reg == "identity"
    if not exact:
        transient[: first_reported(lam, T)] = np.nan
    fill = f"lambda^(i+1) <= {WINDOW_FILL:g}"
    note = ("exact in the q-form: P_k = p_k I is deterministic" if exact else
            f"lambda = {lam:g} close to 1: P_k,i replaced by (E P_k,i^-1)^-1 -> (1 - lambda) (sum_l c_lk R_l)^-1, "
            f"the regressors' fluctuation about R_l left out (Cattivelli, Lopes & Sayed 2008); transient from {fill}")
    return Prediction(transient, float(steady), exact=exact, note=note)


def first_reported(lam: float, T: int) -> int:
    """The first iteration of the u-form transient: the least i with lambda^{i+1} <= WINDOW_FILL.

    Parameters
    ----------
    lam : float
        Forgetting factor lambda.
    T : int
        Iterations (the result is at most T).

    Returns
    -------
    int
        i_0 (0 for lambda = 1 would never fill: then T, nothing reported).
    """
    if lam >= 1.0:
        return T
    return int(min(T, max(0, np.ceil(np.log(WINDOW_FILL) / np.log(lam)) - 1)))


def _transient(A, r, G, lam, delta, T, M, w_o, w_after, change_at, q2):
    """MSD_i of the deterministic-P recursion (see :func:`rls_theory`), (T,)."""
    N = A.shape[0]
    W = np.zeros((N, N))
    m = np.tile(np.asarray(w_o, float), (N, 1))  # E w~_{k,-1} = w° (w_{k,-1} = 0)
    p = np.full(N, 1.0 / delta)
    out = np.empty(T)
    for i in range(T):
        if i == change_at:
            m = m + (np.asarray(w_after, float) - np.asarray(w_o, float))
        p_new = 1.0 / (lam / p + r)
        D = 1.0 - p_new * r
        W = A.T @ ((D[:, None] * (W + q2) * D[None, :]) + p_new[:, None] * G * p_new[None, :]) @ A
        m = A.T @ (D[:, None] * m)
        p = p_new
        out[i] = (M * np.trace(W) + np.sum(m * m)) / N
    return out


def _refuse(op):
    """The u-form's data are missing: the q-form data of a model the order does not take."""
    raise ConfigError("data.regressors" if op.network is not None else "sensing.model",
                      "diffusion RLS needs the u-form data (d_l, u_l) or the q-form q_l; this data model gives neither")


@order("rls", init=rls_init, theory=rls_theory, kinds=("static", "mobile"), combines_psi=True,
       lam=param(0.995, Real(0, 1, lo_open=True), "lambda, the forgetting factor of diffusion RLS (0 < lambda <= 1)", row=True),
       delta=param(0.01, Real(0, lo_open=True), "delta, RLS's regularisation: P_{k,-1} = delta^-1 I", row=True,
                   units="regressor power"))
def rls(x, op, *, lam, delta):
    """Diffusion RLS (module docstring): RLS over the neighbourhood's data, then w_k = sum_l a_lk psi_l.

    psi <- w_{k,i-1}, P <- lambda^-1 P_{k,i-1};  for l in N_k (own first):
    psi <- psi + c_lk P u_l^T (d_l - u_l psi) / (1 + c_lk u_l P u_l^T),  P <- P - c_lk P u_l^T u_l P / (1 + c_lk u_l P u_l^T);
    w_{k,i} = sum_l a_lk psi_l (the scenario's combine step); v^g: its LMS-type adapt, then the same combine.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's data (u, d or q), C's weights, the table, the combine step and the
        order's state ``P`` (B, N, M, M).
    lam : float or numpy.ndarray
        lambda, one value or (B, 1) per row.
    delta : float or numpy.ndarray
        delta (used by :func:`rls_init` only).

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}); ``op.state["P"]`` becomes P_{k,i}.
    """
    B, N, M = x.w.shape
    lam_b = np.repeat(np.broadcast_to(np.asarray(lam, float).reshape(-1), (B,)), N)  # per flat row
    c_self, c_nbr = op.c
    c_nbr = np.zeros(0) if no_neighbour_weights(c_nbr) else np.ascontiguousarray(c_nbr, float)
    P = rows(op.state["P"])
    if op.u is None and op.obs.q is None:
        _refuse(op)
    # the neighbours' data: counted here on static networks (on swarms op.adapt below counts it with v_l)
    shares = op.count_data() if x.vg is None else not no_neighbour_weights(op.c[1])
    if op.channel is not None and shares:  # the data through the channel (channel.indexed)
        U, D, start, nbr, valid = op.shared_data(op.next_exchange())
    else:
        (start, nbr, valid), U, D = op.table.csr(), rows(op.obs.q if op.u is None else op.u), None if op.u is None else rows(op.d)
    if op.u is not None:
        psi, P_new = rls_rows(rows(x.w), U, D, P, start, nbr, valid, rows(c_self), c_nbr, lam_b)
    else:
        psi, P_new = rls_identity_rows(rows(x.w), U, P, start, nbr, valid, rows(c_self), c_nbr, lam_b)
    P_new = P_new.reshape(B, N, M, M)
    if op.channel is not None and op.channel.step_on is not None:  # asynchronous: a node that does not adapt keeps w and P
        on = op.channel.step_on
        psi = np.where(on.reshape(-1, 1), psi, rows(x.w))
        P_new = np.where(on[..., None, None], P_new, op.state["P"])
    op.state["P"] = P_new
    vg = None if x.vg is None else op.adapt_velocity(x.vg)  # v^g keeps its own LMS-type step (delta, model.md 1.3)
    return op.combine(Estimates(psi.reshape(B, N, M), vg))


# ----------------------------------------------------------------------------------------------
# compiled kernels over flat rows b = r N + k (slots start[b]:start[b+1], own data first)


@njit(cache=True, nogil=True)
def _rank_one(psi, P, u, d, c, g):
    """psi <- psi + c P u^T (d - u psi) / (1 + c u P u^T),  P <- P - c P u^T u P / (1 + c u P u^T)
    (in place; P symmetric, kept exactly symmetric; g: (M,) work space)."""
    M = psi.size
    e = d
    for m in range(M):
        acc = 0.0
        for n in range(M):
            acc += P[m, n] * u[n]
        g[m] = acc
        e -= u[m] * psi[m]
    ug = 0.0
    for m in range(M):
        ug += u[m] * g[m]
    k = c / (1.0 + c * ug)
    for m in range(M):
        psi[m] += k * g[m] * e
    for m in range(M):
        for n in range(m, M):
            v = P[m, n] - k * g[m] * g[n]
            P[m, n] = v
            P[n, m] = v


@njit(cache=True, nogil=True)
def _coordinates(psi, P, q, c, g):
    """The q-form datum q = w° + eta as M scalar data q_m with regressor e_m^T, in turn (in place)."""
    M = psi.size
    for j in range(M):
        e = q[j] - psi[j]
        for m in range(M):
            g[m] = P[m, j]
        k = c / (1.0 + c * g[j])
        for m in range(M):
            psi[m] += k * g[m] * e
        for m in range(M):
            for n in range(m, M):
                v = P[m, n] - k * g[m] * g[n]
                P[m, n] = v
                P[n, m] = v


@njit(parallel=True, cache=True, nogil=True)
def rls_rows(w, u, d, P, start, nbr, valid, c_self, c_nbr, lam):
    """The incremental step of diffusion RLS for every flat row b (u-form).

    psi_b, P_b from w_b, P_b / lambda_b, then the rank-one step with (c_self[b], u_b, d_b) and with
    (c_nbr[s], u_l, d_l) for each valid slot s (l = nbr[s]), in slot order; a zero weight is skipped.

    Parameters
    ----------
    w : numpy.ndarray
        (B, M) w_{k,i-1} of the flat rows.
    u : numpy.ndarray
        (B, M) regressors u_{k,i}.
    d : numpy.ndarray
        (B,) data d_k(i).
    P : numpy.ndarray
        (B, M, M) P_{k,i-1}.
    start : numpy.ndarray
        (B + 1,) int64 slot offsets.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    c_self : numpy.ndarray
        (B,) c_kk.
    c_nbr : numpy.ndarray
        (L,) c_lk, or empty for C = I.
    lam : numpy.ndarray
        (B,) lambda per flat row.

    Returns
    -------
    psi : numpy.ndarray
        (B, M) psi_{k,i}.
    P_new : numpy.ndarray
        (B, M, M) P_{k,i}.
    """
    B, M = w.shape
    psi = np.empty((B, M))
    P_new = np.empty((B, M, M))
    skip = c_nbr.size == 0  # C = I: no neighbour terms
    for b in prange(B):
        g = np.empty(M)
        inv = 1.0 / lam[b]
        for m in range(M):
            psi[b, m] = w[b, m]
            for n in range(M):
                P_new[b, m, n] = P[b, m, n] * inv
        if c_self[b] != 0.0:
            _rank_one(psi[b], P_new[b], u[b], d[b], c_self[b], g)
        for s in range(start[b], start[b] if skip else start[b + 1]):
            if valid[s] and c_nbr[s] != 0.0:
                l = nbr[s]
                _rank_one(psi[b], P_new[b], u[l], d[l], c_nbr[s], g)
    return psi, P_new


@njit(parallel=True, cache=True, nogil=True)
def rls_identity_rows(w, q, P, start, nbr, valid, c_self, c_nbr, lam):
    """The incremental step of diffusion RLS for every flat row b (q-form: each q_l as M scalar data).

    Parameters
    ----------
    w : numpy.ndarray
        (B, M) w_{k,i-1} of the flat rows.
    q : numpy.ndarray
        (B, M) data q_{k,i}.
    P : numpy.ndarray
        (B, M, M) P_{k,i-1}.
    start : numpy.ndarray
        (B + 1,) int64 slot offsets.
    nbr : numpy.ndarray
        (L,) int64 flat row of each slot's neighbour.
    valid : numpy.ndarray
        (L,) bool, whether each slot is used.
    c_self : numpy.ndarray
        (B,) c_kk.
    c_nbr : numpy.ndarray
        (L,) c_lk, or empty for C = I.
    lam : numpy.ndarray
        (B,) lambda per flat row.

    Returns
    -------
    psi : numpy.ndarray
        (B, M) psi_{k,i}.
    P_new : numpy.ndarray
        (B, M, M) P_{k,i}.
    """
    B, M = w.shape
    psi = np.empty((B, M))
    P_new = np.empty((B, M, M))
    skip = c_nbr.size == 0
    for b in prange(B):
        g = np.empty(M)
        inv = 1.0 / lam[b]
        for m in range(M):
            psi[b, m] = w[b, m]
            for n in range(M):
                P_new[b, m, n] = P[b, m, n] * inv
        if c_self[b] != 0.0:
            _coordinates(psi[b], P_new[b], q[b], c_self[b], g)
        for s in range(start[b], start[b] if skip else start[b + 1]):
            if valid[s] and c_nbr[s] != 0.0:
                _coordinates(psi[b], P_new[b], q[nbr[s]], c_nbr[s], g)
    return psi, P_new
