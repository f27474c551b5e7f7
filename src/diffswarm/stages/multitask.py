"""Multitask diffusion LMS (Chen, Richard & Sayed 2014, "Multitask diffusion adaptation over
networks", IEEE TSP 62(16)): the nodes form clusters C (``data.clusters``), each with its own
w°_C; a node adapts and combines within its cluster and is pulled towards its neighbours of the
other clusters by an l2 regulariser of strength eta::

    psi_k = w_k + mu_k sum_{l in N_k ∩ C(k)} c_lk u_l^T (d_l - u_l w_k)
                + mu_k eta sum_{l in N_k \\ C(k)} rho_kl (w_l - w_k),
    w_k   = sum_{l in N_k ∩ C(k)} a_lk psi_l.

Choices (documented in docs/design.md):

- A and C within the cluster: the scenario's A (its rule on the whole graph) and C with the links
  to other clusters dropped and each column rescaled to the sum it had, a_lk / sum_{l' in N_k ∩ C(k)} a_l'k
  for A (the uniform rule restricted this way is the uniform rule of the cluster's subgraph; a node
  left with no weight keeps its own estimate);
- ``rho_kl = 1 / |N_k \\ C(k)|`` on the links up this iteration (the paper's choice), zero for a node
  with no neighbour in another cluster; sum_l rho_kl = 1, so eta alone sets the strength;
- the neighbours' w_{l,i-1} enter the regulariser as they are shared (forged by adversaries).

Without clusters (``data.clusters = []``) every neighbour shares the task: the regulariser is empty
and the order is ATC (to round-off: the renormalisation divides by sums equal to one).

Theory (exact for iid Gaussian, unit-sphere and identity regressors): with w~_k = w°_k - w_k,

    w~_i = A^T (I - eta M Q - M R_i) w~_{i-1} - A^T M s_i - eta A^T M r,

Q = (diag(rho 1) - rho) kron I_M the regulariser's Laplacian and r_k = sum_l rho_kl (w°_l - w°_k)
a deterministic drift; the mean and the full N M x N M second moment propagate exactly
(:func:`diffswarm.theory.multitask_msd`), from w_{k,-1} = 0 and to the fixed point.
"""

from __future__ import annotations

import copy

import numpy as np

from ..core.constraints import Real, param
from ..core.vec import rows
from . import channel as _channel
from .diffusion import combine, combine_rows
from .orders import Estimates, Prediction, order
from .weights import no_neighbour_weights


def _within(w, same, table):
    """(self, slots) weights restricted to the links of ``same``, each column rescaled to its sum
    before (one for A): c_lk <- c_lk sum_l' c_l'k / sum_{l' in N_k ∩ C(k)} c_l'k."""
    w_self, w_nbr = w
    if no_neighbour_weights(w_nbr):  # C = I (or A = I): nothing to restrict
        return w_self, w_nbr
    kept = np.where(same, w_nbr, 0.0)
    total = w_self + table.row_sum(w_nbr).reshape(table.B, table.N)
    inside = w_self + table.row_sum(kept).reshape(table.B, table.N)
    alone = inside <= 0  # no weight left within the cluster: the node keeps its own estimate
    scale = np.where(alone, 0.0, total / np.where(alone, 1.0, inside))
    return np.where(alone, total, w_self * scale), kept * table.own(scale)


def cluster_links(table, clusters):
    """Which slots of ``table`` link two nodes of one cluster, and the regulariser's weights.

    ``rho_kl = 1 / |N_k \\ C(k)|`` on the used slots to other clusters (0 elsewhere), and each node's
    self weight -sum_l rho_kl (-1, or 0 without a neighbour in another cluster), so that
    :func:`~diffswarm.stages.diffusion.combine` gives sum_l rho_kl (w_l - w_k).

    Parameters
    ----------
    table : Table
        This iteration's combining neighbourhoods (links that are down are unused slots).
    clusters : numpy.ndarray or None
        (N,) cluster labels C(k); None: one cluster.

    Returns
    -------
    same : numpy.ndarray
        (L,) bool, the slot links two nodes of one cluster (True everywhere without clusters).
    rho : tuple of numpy.ndarray
        (rho_self (B, N), rho_nbr (L,)).
    """
    B, N = table.B, table.N
    if clusters is None:
        return np.ones(table.n_slots, bool), (np.zeros((B, N)), np.zeros(table.n_slots))
    cl = np.broadcast_to(np.asarray(clusters, float), (B, N))
    same = table.own(cl) == table.gather(cl)
    other = (~same & table.valid).astype(float)
    n_other = table.row_sum(other).reshape(B, N)
    rho_nbr = other / np.maximum(table.own(n_other), 1.0)
    return same, (-(n_other > 0).astype(float), rho_nbr)


def multitask_matrices(adjacency, A, C, clusters):
    """The N x N matrices the multitask order uses on a static graph: A and C within the clusters
    (renormalised columns) and the regulariser's weights P = [rho_kl] (row k: node k's weights).

    Parameters
    ----------
    adjacency : numpy.ndarray
        (N, N) 0/1 graph.
    A, C : numpy.ndarray
        (N, N) the scenario's combination and data-sharing matrices (column k: node k's weights).
    clusters : numpy.ndarray or None
        (N,) labels C(k); None: one cluster.

    Returns
    -------
    tuple of numpy.ndarray
        ``(A_in, C_in, P)``, each (N, N).
    """
    N = A.shape[0]
    cl = np.zeros(N, np.int64) if clusters is None else np.asarray(clusters)
    same = cl[:, None] == cl[None, :]
    A_in, C_in = (_restricted(W, same) for W in (np.asarray(A, float), np.asarray(C, float)))
    other = (np.asarray(adjacency) != 0) & ~same & ~np.eye(N, dtype=bool)
    P = other / np.maximum(other.sum(axis=1, keepdims=True), 1)
    return A_in, C_in, P.astype(float)


def _restricted(W, same):
    """W's entries within the clusters, each column rescaled to its sum before (see :func:`_within`)."""
    kept = np.where(same, W, 0.0)
    inside = kept.sum(axis=0)
    out = kept * (W.sum(axis=0) / np.where(inside > 0, inside, 1.0))
    alone = np.flatnonzero(inside <= 0)
    out[:, alone] = 0.0
    out[alone, alone] = W.sum(axis=0)[alone]
    return out


def _theory(cfg, net, alg, lms=None):
    """The exact mean-square theory of multitask diffusion (module docstring) on ``net``."""
    from .. import theory

    if net.clusters is None:  # one task: the order is ATC, whose theory also covers a jump or a walk of w°
        return lms("atc" if alg.cooperative else "noncooperative")
    eta = float(cfg.orders.rules.get("multitask", "eta"))
    N = net.N
    if alg.cooperative:
        A, C, P = multitask_matrices(net.adjacency, net.A, net.C, net.clusters)
    else:
        A, C, P = np.eye(N), np.eye(N), np.zeros((N, N))
    res = theory.multitask_msd(A, C, net.mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=cfg.data.taps, w_o=net.w_o_k, P=P,
                               eta=eta, regressor=cfg.data.regressors, iterations=cfg.simulation.iterations)
    return Prediction(res.transient, res.network)


@order("multitask", theory=_theory, kinds=("static",),
       eta=param(0.0, Real(0), "eta, the regularisation strength pulling w_k towards its neighbours of other clusters "
                 "(0: each cluster an ATC network of its own)", row=True, units="1"))
def multitask(x, op, *, eta):
    """Multitask diffusion LMS (Chen, Richard & Sayed 2014), adapt then combine within the cluster:

    psi_k = w_k + mu_k sum_{l in N_k ∩ C(k)} c_lk u_l^T (d_l - u_l w_k) + mu_k eta sum_{l in N_k \\ C(k)} rho_kl (w_l - w_k),
    w_k <- sum_{l in N_k ∩ C(k)} a_lk psi_l,

    A and C restricted to the cluster and renormalised, ``rho_kl = 1 / |N_k \\ C(k)|`` (module docstring).

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, None) on a static network, (B, N, M).
    op : Operators
        This iteration's operators; ``op.network.clusters`` gives C(k).
    eta : float or numpy.ndarray
        Regularisation strength eta >= 0 (one value, or (B, 1) per row).

    Returns
    -------
    Estimates
        (w_{k,i}, None).
    """
    table = op.table
    same, rho = cluster_links(table, op.network.clusters)
    inside = copy.copy(op)  # the same operators with A and C kept within the clusters
    inside.a, inside.c = _within(op.a, same, table), _within(op.c, same, table)
    inside.count_by_weights = True  # psi travels only on the links within a cluster
    psi = inside.adapt(x)
    sent = x.w if op.forge is None else op.forge(x.w)
    B, N, M = x.w.shape
    across = table.restrict(np.asarray(rho[1]) != 0)  # the links that carry w_{l,i-1} across clusters
    pulls = (np.broadcast_to(np.reshape(eta, (-1, 1)), (B, 1)) > 0) * float(M)  # no pull, no message (eta = 0)
    inside.traffic.exchange(across, pulls, _channel.message_bits(op.channel, B, w=pulls))
    if op.channel is None:
        pull = combine(x.w, table, *rho, sent=None if op.forge is None else sent)  # sum_l rho_kl (w_l - w_k)
    else:  # w_{l,i-1} through the channel, slot by slot
        vals, start, idx, valid = _channel.indexed(rows(x.w), inside.receive(sent), table, True)
        pull = combine_rows(rows(x.w), vals, start, idx, valid, rows(rho[0]), np.ascontiguousarray(rho[1], float)).reshape(B, N, M)
    eta = np.reshape(eta, (-1, 1, 1)) if np.ndim(eta) else eta
    psi = Estimates(psi.w + eta * op.mu[..., None] * pull, psi.vg)
    return inside.combine(psi)
