"""Adaptive clustering (Zhao & Sayed 2015, "Distributed clustering and learning over networks",
IEEE TSP 63(13)): every node learns which of its neighbours share its task and combines with
those only. Registered as the update order ``clustering`` (algorithm ``clustering``), on static
and mobile networks.

Each node k keeps, next to its diffusion estimate w_{k,i}, a non-cooperative LMS estimate on its
own data (started at w_{k,-1}),

    w^nc_{k,i} = w^nc_{k,i-1} + mu_k u_{k,i}^T (d_k(i) - u_{k,i} w^nc_{k,i-1})
               (q-form: w^nc_{k,i-1} + mu_k (q_{k,i} - w^nc_{k,i-1})),

and, per ordered pair (k, l) of node identities, a smoothed squared distance between the two
non-cooperative estimates,

    g_kl(i) = (1 - nu) g_kl(i-1) + nu ||w^nc_{l,i} - w^nc_{k,i}||^2     (l in N_{k,i}\\{k}),

which starts at ||w^nc_{l,i} - w^nc_{k,i}||^2 when the pair is linked for the first time and is
kept while it is not linked (a mobile neighbour that leaves and returns resumes its memory). Node
k trusts l at iteration i when g_kl(i) <= theta^2 (``threshold`` theta, a distance), and itself
always. The diffusion step is ATC over the trusted set T_{k,i} = {k} ∪ {l in N_{k,i} : g_kl(i) <= theta^2}:

    psi_k = w_{k,i-1} + mu_k sum_{l in T_k} c'_lk u_l^T (d_l - u_l w_{k,i-1}),   w_{k,i} = sum_{l in T_k} a'_lk psi_l,

with a'_lk = a_lk / sum_{m in T_k} a_mk (the scenario's fixed weights restricted to the trusted set
and renormalised: uniform weights become ``1 / |T_k|``; the adaptive rule, which learns A from every
neighbour's psi, is refused for this order) and c' the same restriction of C (C = I stays I). On
mobile networks v^g adapts and combines over the same trusted set, so two groups that stop
trusting each other also stop averaging their velocities and move apart.

Where this differs from the paper, and why:

- the paper's trust test is on the instantaneous distance of the estimates (its Type I / II error
  analysis is of that test); here the squared distance is smoothed with ``nu`` (nu = 1 is the
  instantaneous test), because on a mobile network a node's regressor barely changes between
  iterations and its non-cooperative estimate is noisy: one large draw would cut a link for good;
- the paper's combination weights over the trusted neighbours are a design choice it leaves open
  (it uses uniform ones in its simulations); here they are the scenario's rule, restricted and
  renormalised, which is uniform under the default rule;
- the trusted set also restricts the data weights C (shared data of another task would bias psi
  the same way its estimate would).

The order's state: ``w_nc`` (B, N, M) the non-cooperative estimates (NaN before the first
iteration), ``g2`` (B, N, N) the pair memory g_kl as g2[b, k, l] (NaN: never linked) and
``links`` (B, N, N) bool, whom each node combined with this iteration (links[b, k, l]: k used
l's psi), which the mobile metrics read (cluster purity, the neighbours combined).
"""

from __future__ import annotations

import numpy as np

from ..core.constraints import Real, param
from ..core.vec import sq_norm
from . import channel as _channel
from .orders import Prediction, order
from .weights import adaptive_memory, no_neighbour_weights

#: what the clustering theory assumes (the Dataset's theory_approximate note)
THEORY_NOTE = ("assumes the clustering is right from i = 0 on: every node trusts exactly its neighbours of its own "
               "cluster (ATC with A and C restricted to the clusters); a link cut or kept by mistake is not modelled")


def clustered_theory(cfg, net, alg, lms=None):
    """Static networks: the exact MSD of ATC with the scenario's A and C restricted to the true
    clusters and renormalised (:func:`diffswarm.theory.multitask_msd` with eta = 0), which is this
    order once every node trusts exactly its own cluster's neighbours; an approximation (it does
    not model a clustering error), stated in :data:`THEORY_NOTE`. With one task it is ATC's theory
    (every link trusted).

    Parameters
    ----------
    cfg : StaticConfig
        The scenario (taps, regressors, iterations).
    net : Network
        Its resolved network (:func:`diffswarm.static.resolve`): graph, A, C, mu, variances, clusters.
    alg : Algorithm
        The algorithm (its order is ``clustering``).
    lms : callable, optional
        ``lms(name)``: the LMS theory of a registered algorithm on the same scenario (needed with
        one task, where this is ATC's; the static theory passes it).

    Returns
    -------
    Prediction
        The transient from w_{k,-1} = 0 and the steady state, ``exact=False`` with its note.
    """
    import dataclasses

    from .. import theory
    from .multitask import multitask_matrices

    if net.clusters is None:
        return dataclasses.replace(lms("atc"), exact=False, note=THEORY_NOTE)
    # which links the trust test can tell apart: the tasks' squared distance over links between clusters
    theta2 = float(cfg.orders.rules.get("clustering", "threshold")) ** 2
    k, l = np.nonzero(np.asarray(net.adjacency, bool) & (net.clusters[:, None] != net.clusters[None, :]))
    gap2 = ((net.w_o_k[k] - net.w_o_k[l]) ** 2).sum(axis=1)
    if gap2.size and theta2 >= gap2.max():  # every link passes the test: the order is ATC on clustered data
        return dataclasses.replace(lms("atc"), exact=False, note=(
            f"threshold^2 = {theta2:g} >= every squared distance between linked tasks' w° (at most {gap2.max():.3g}): "
            "every link is trusted, so this is ATC's theory on the clustered data; the noise of the trust test is not modelled"))
    if gap2.size and theta2 > gap2.min():
        raise ValueError(f"orders.clustering.threshold^2 = {theta2:g} lies between the smallest ({gap2.min():.3g}) and the largest "
                         f"({gap2.max():.3g}) squared distance between linked tasks' w°: which links it trusts is not modelled")
    A, C, _ = multitask_matrices(net.adjacency, net.A, net.C, net.clusters)
    res = theory.multitask_msd(A, C, net.mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=cfg.data.taps, w_o=net.w_o_k,
                               regressor=cfg.data.regressors, iterations=cfg.simulation.iterations)
    return Prediction(res.transient, res.network, exact=False, note=THEORY_NOTE)


def _init(B, N, M, network, *, threshold, nu):
    """The state before iteration 0: no non-cooperative estimate yet, no pair ever linked."""
    return {"w_nc": np.full((B, N, M), np.nan), "g2": adaptive_memory(B, N, "simulation.algorithms"),
            "links": np.zeros((B, N, N), bool)}


def _per_row(value, B):
    """A declared parameter (a number, or a per-row column (B, 1)) as (B,) floats."""
    return np.broadcast_to(np.asarray(value, float).reshape(-1), (B,)).astype(float)


def _restricted(weights, trusted, table):
    """(self (B, N), slots (L,)) weights restricted to the trusted slots and renormalised so that
    each node's weights over itself and its trusted neighbours sum to 1 (a node whose restricted
    weights vanish keeps only itself)."""
    w_self, w_nbr = weights
    if no_neighbour_weights(w_nbr):  # C = I: nothing to restrict
        return weights
    kept = np.where(trusted, w_nbr, 0.0)
    total = w_self.reshape(-1) + table.row_sum(kept)  # slot order, own term first
    ok = total > 0
    scale = np.where(ok, 1.0 / np.where(ok, total, 1.0), 0.0)
    new_self = np.where(ok, w_self.reshape(-1) * scale, 1.0).reshape(w_self.shape)
    return new_self, kept * table.own(scale.reshape(w_self.shape), unused=0.0)


@order("clustering", init=_init, theory=clustered_theory,
       threshold=param(20.0, Real(0, lo_open=True), "theta: a neighbour is trusted while the smoothed distance between the "
                       "two non-cooperative estimates, sqrt(g_kl), is at most theta", row=True, units="distance unit"),
       nu=param(0.1, Real(0, 1, lo_open=True), "nu, the smoothing factor of the pair distances g_kl (1: no smoothing)",
                row=True, units="1"))
def clustering(x, op, *, threshold, nu):
    """ATC over the trusted neighbours (Zhao & Sayed 2015; see the module docstring):

    w^nc_k <- w^nc_k + mu_k u_k^T (d_k - u_k w^nc_k),   g_kl <- (1 - nu) g_kl + nu ||w^nc_l - w^nc_k||^2,
    T_k = {k} ∪ {l in N_k : g_kl <= theta^2},   psi_k = adapt over T_k,   w_k = sum_{l in T_k} a'_lk psi_l.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, v^g_{k,i-1}), each (B, N, M).
    op : Operators
        This iteration's operators; its state holds ``w_nc``, ``g2`` and ``links``.
    threshold : float or numpy.ndarray
        theta (a distance), one value or per row (B, 1).
    nu : float or numpy.ndarray
        The smoothing factor, one value or per row (B, 1).

    Returns
    -------
    Estimates
        (w_{k,i}, v^g_{k,i}).
    """
    table, st = op.table, op.state
    B, N = table.B, table.N
    # 1. the non-cooperative estimate: own data only (C = I), the step rule's mu and gain
    w_nc = np.where(np.isnan(st["w_nc"]), x.w, st["w_nc"])
    own = np.ones((B, N)) if op.gain is None else op.gain
    w_nc = op.form.adapt(w_nc, op.obs, table, own, np.broadcast_to(np.zeros(1), (table.n_slots,)), op.mu)
    # 2. the smoothed pair distances, per pair of node identities (as the adaptive rule's memory)
    # every neighbour hears w^nc_l (M scalars), through the channel
    op.traffic.exchange(table, w_nc.shape[2], _channel.message_bits(op.channel, B, w=w_nc.shape[2]))
    cur = sq_norm(op.receive(w_nc) - table.own(w_nc))
    pair = np.repeat(np.arange(B * N), table.sizes) * N + table.nbr % N  # flat (b, k, l)
    old = st["g2"].reshape(-1)[pair]
    nu_s = table.of_rows(_per_row(nu, B))
    new = np.where(np.isnan(old), cur, (1.0 - nu_s) * old + nu_s * cur)
    g2 = st["g2"].copy()
    used = table.valid
    g2.reshape(-1)[pair[used]] = new[used]
    # 3. trust, and ATC over the trusted set with the restricted, renormalised weights
    theta = table.of_rows(_per_row(threshold, B))
    trusted = used & (new <= theta * theta)
    links = np.zeros((B, N, N), bool)
    links.reshape(-1)[pair[trusted]] = True
    op.state.update(w_nc=w_nc, g2=g2, links=links)
    op.a = _restricted(op.a, trusted, table)
    op.c = _restricted(op.c, trusted, table)
    op.table = table.restrict(trusted)
    return op.combine(op.adapt(x))
