"""The theory beside a static simulation (model.md 3): which algorithms it describes (what they
declare: :meth:`diffswarm.algorithms.Algorithm.theory_gap`), the (A, C, mu) and order it describes
them with, the stability pre-check, and the predicted curves.

The MSD theory itself is :mod:`diffswarm.theory`, on plain arrays; this module only reads a
scenario's resolved network (:class:`diffswarm.static.Network`) into it.
"""

from __future__ import annotations

import numpy as np

from . import theory
from .algorithms import ALGORITHMS
from .channel_theory import channel_settings, check_quantiser  # noqa: F401  (the scenario's channel)
from .stages.orders import ORDERS, Prediction


def check_stable(cfgs, nets) -> None:
    """Refuse (:class:`~diffswarm.theory.UnstableError`) a point whose algorithm the theory
    describes and shows mean or mean-square unstable; the others are not checked.

    Parameters
    ----------
    cfgs : list of StaticConfig
        The points.
    nets : list of Network
        Their resolved networks.
    """
    for cfg, net in zip(cfgs, nets):
        M, reg = cfg.data.taps, cfg.data.regressors
        for name in cfg.simulation.algorithms:
            alg = ALGORITHMS[name]
            if alg.theory_gap(cfg.diffusion.combination) is not None or ORDERS[alg.order].recursion is None:
                continue  # an order with its own theory checks its own stability there
            A, C, mu = matrices(net, alg)
            if reg == "identity":
                theory.error_recursion_radius(A, C, mu, theory.isotropic(np.ones(net.N), M), order=alg.order)
            else:
                theory.check_stability(A, C, mu, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, regressor=reg, order=alg.order,
                                       quick=True)


def matrices(net, alg):
    """(A, C, mu) under which the theory describes algorithm ``alg`` with its order (A = C = I
    for a non-cooperative one; the order's declaration maps them further, e.g. to the fusion centre).

    Parameters
    ----------
    net : Network
        The resolved network.
    alg : Algorithm
        The algorithm.

    Returns
    -------
    tuple
        ``(A, C, mu)``: (N, N), (N, N) and (N,) arrays.
    """
    if not alg.cooperative:
        return np.eye(net.N), np.eye(net.N), net.mu
    return net.A, net.C, net.mu


def gaps(cfg, names, theory_applies=True) -> dict:
    """{algorithm: why the theory is not computed for it} (an empty dict: computed for every one).

    Parameters
    ----------
    cfg : StaticConfig
    names : list of str
        Algorithm names.
    theory_applies : bool
        False when the scenario moves w° by input stages or fails nodes (the theory assumes neither).

    Returns
    -------
    dict
        {algorithm name: reason}.
    """
    if not cfg.simulation.theory:
        return {n: "simulation.theory is false" for n in names}
    if not theory_applies:
        return {n: "the theory assumes the scenario's w° and no faults or adversaries" for n in names}
    gaps = {n: ALGORITHMS[n].theory_gap(cfg.diffusion.combination) for n in names}
    gaps = {n: g if g is not None else channel_gap(cfg, n) for n, g in gaps.items()}
    if cfg.data.clusters:  # each cluster its own w°: only the orders whose theory models that
        for n, g in gaps.items():
            alg = ALGORITHMS[n]
            if g is not None:
                continue
            if alg.order not in CLUSTERED_ORDERS and alg.order != "atc":
                gaps[n] = "the theory of its order assumes one w° for every node (data.clusters gives each cluster its own)"
            elif alg.order == "atc" and alg.cooperative and cfg.diffusion.share_data:
                gaps[n] = "with clusters its exact theory needs data shared within a task only (diffusion.share_data is true)"
    return {n: g for n, g in gaps.items() if g is not None}


#: the update orders whose recursion the channel theory extends (:func:`diffswarm.channel_theory.channel_msd`)
CHANNEL_ORDERS = ("atc", "cta", "consensus")


def channel_gap(cfg, name: str) -> str | None:
    """Why the theory does not describe algorithm ``name`` over the scenario's [communication]
    links (None: it does, or the links are perfect and synchronous).

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    name : str
        The algorithm.

    Returns
    -------
    str or None
    """
    com = cfg.communication
    if not com.active:
        return None
    alg = ALGORITHMS[name]
    order = ORDERS[alg.order]
    if order.fusion_centre:
        return None  # the centre's links are exact (stages/diffusion.py)
    if order.theory is not None:
        return None if order.models_channel else "its order's own theory does not model [communication]"
    if alg.order not in CHANNEL_ORDERS:
        return f"the channel theory extends the recursions of {', '.join(CHANNEL_ORDERS)} only"
    shares = alg.cooperative and cfg.diffusion.share_data
    if cfg.data.regressors == "identity":
        return "the channel theory needs Gaussian or sphere regressors (data.regressors)"
    if shares and (com.noise_u > 0 or (com.bits > 0 and "u" in com.quantise)):
        return ("noise on the shared regressors biases the estimate; only the mean is derived "
                "(diffswarm.channel_theory.regressor_noise_bias), not the MSD")
    if shares and com.link_activation < 1:
        return "random links with data sharing are not derived (A_i and C_i share one link draw)"
    if cfg.data.change_at >= 0 or cfg.data.clusters:
        return "the channel theory assumes one fixed w° for every node"
    return None


#: the update orders whose own theory models clustered data, each node with its own w°_{C(k)}
#: (ATC's is :func:`diffswarm.theory.multitask_msd` with eta = 0 and the whole A, see :func:`predict`)
CLUSTERED_ORDERS = {"multitask", "clustering"}


def predict(cfg, net, s, transient: bool = True):
    """The theory of algorithm ``s`` on the resolved network ``net``.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario (taps M, iterations T, regressors, w° jump, random walk q2).
    net : Network
        Its resolved network.
    s : str
        The algorithm name.
    transient : bool, optional
        False: the LMS orders' steady state only (no transient, no tier 1 or tier 2 values), the
        cheap part; an order's own theory is computed whole either way.

    Returns
    -------
    Prediction
        ``transient`` (T,) and ``steady``: tier 3 (tier 2 in the q-form, where it is exact) from
        w_{k,-1} = 0; ``first_order``: tier 1 (NaN where it does not describe the order);
        ``lyapunov``: tier 2 (model.md 3.3); or the order's own theory (exact or an approximation,
        with its note).
    """
    M, T, reg = cfg.data.taps, cfg.simulation.iterations, cfg.data.regressors
    alg = ALGORITHMS[s]
    own = ORDERS[alg.order].theory
    if own is not None:  # the order's own theory (incremental, RLS, multitask, ...)
        return own(cfg, net, alg, lambda name: predict(cfg, net, name))
    A, C, mu = matrices(net, alg)
    T = T if transient else None
    if cfg.communication.active and not ORDERS[alg.order].fusion_centre:
        return _channel_prediction(cfg, net, alg, A, C, mu, T)
    if net.w_o_k is not None:  # ATC on clustered data: the bias (I - A^T) w° of the compromise, exactly
        res = theory.multitask_msd(A, C, mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=M, w_o=net.w_o_k, regressor=reg,
                                   iterations=T)
        return Prediction(res.transient, res.network)
    order = alg.order
    if not transient:
        if reg == "identity":
            return Prediction(None, theory.lyapunov_msd(A, C, mu, theory.isotropic(net.sigma_u2, M), sigma_v2=net.sigma_v2,
                                                        order=order).network)
        return Prediction(None, theory.exact_msd(A, C, mu, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, regressor=reg,
                                                 order=order).network)
    change = (cfg.data.change_at, net.w_o_after) if cfg.data.change_at >= 0 else None
    q2 = cfg.data.q2
    Q = q2 if q2 > 0 else None  # the random walk's covariance q2 I
    try:
        first = theory.first_order_tracking_msd(A, C, mu, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, Q=q2, order=order) if Q \
            else theory.first_order_msd(A, C, mu, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, order=order)
    except ValueError:  # tier 1 does not describe this order's recursion
        first = np.nan
    R_u = theory.isotropic(net.sigma_u2, M)
    if reg == "identity":  # the q-form: tier 2 is exact
        ly = theory.lyapunov_msd(A, C, mu, R_u, sigma_v2=net.sigma_v2, order=order, iterations=T, w_o=net.w_o, change=change, Q=Q)
        return Prediction(ly.transient, ly.network, first, ly.network)
    ex = theory.exact_msd(A, C, mu, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, regressor=reg, order=order, iterations=T,
                          w_o=net.w_o, change=change, Q=Q)
    ly = theory.lyapunov_msd(A, C, mu, R_u, sigma_v2=net.sigma_v2, order=order, Q=Q)
    return Prediction(ex.transient, ex.network, first, ly.network)


def _channel_prediction(cfg, net, alg, A, C, mu, T):
    """The exact (or, quantised without dither, approximate) theory over the scenario's channel."""
    from . import channel_theory

    kw, exact, note = channel_settings(cfg, alg, C)
    Q = cfg.data.q2 if cfg.data.q2 > 0 else None
    res = channel_theory.channel_msd(A, C, mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=cfg.data.taps,
                                     regressor=cfg.data.regressors, order=alg.order, iterations=T, w_o=net.w_o, Q=Q, **kw)
    check_quantiser(cfg, net, kw, res.network)
    return Prediction(res.transient, res.network, exact=exact, note=note)


def steady(cfg, net, s):
    """The theory's steady-state network MSD of algorithm ``s`` alone, without its transient (the
    cheap part of :func:`predict`), and whether it is exact; None when the theory does not
    describe it here.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    net : Network
        Its resolved network.
    s : str
        The algorithm name.

    Returns
    -------
    tuple or None
        ``(value, exact)``: the exact steady state (tier 2 in the q-form, where it is exact) or an
        order's own theory's (``exact`` as it declares); None for a theory gap, or a jump or random
        walk of w° (which this leaves out).
    """
    if gaps(cfg, [s]) or cfg.data.change_at >= 0 or cfg.data.q2 > 0:
        return None
    p = predict(cfg, net, s, transient=False)
    return float(p.steady), bool(p.exact)
