"""Static diffusion networks (model.md sections 3, 4): the composition of the shared stages on a
fixed graph and ``simulate_static()`` (prepare the points, run them, build the Dataset); the
theory beside it is in :mod:`diffswarm.static_theory`.

A static network is the mobile loop without motion, with fixed-graph neighbourhoods
(:mod:`~diffswarm.stages.graph`) and regression data (:class:`~diffswarm.stages.sensing.Regression`):

    [faults -> target (a jump or a random walk of w°)] -> measure -> combining neighbourhoods
    -> step sizes -> diffuse (non-cooperative, ATC, CTA or centralised; fixed A and C, adaptive A,
    or a robust combiner)

and records the network MSD over the live honest nodes, the live fraction, the largest connected
component and the run mean of each node's error (for the mean recursion).
Run j draws from child j of SeedSequence(seed): per iteration N x (M + 1) standard normals (the
regressors, then the noise), shared by every algorithm (common random numbers).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from . import engine, static_theory, theory
from .algorithms import ALGORITHMS, any_adaptive, check_combinations
from .core import budget
from .core import progress as progress_bar
from .core import threads as threads_setting
from .core.batch import Batch, column
from .core.dataset import attributes, curve_variables, describe, one_point
from .core.record import DEFINED, Curves, estimate_msd, largest_component
from .core.rng import NoiseStream, run_generators
from .core.stats import accumulate_rows, run_mean, run_se
from .errors import ConfigError, SimulationDiverged
from .scenario import overrides
from .scenario.schema import check_batchable, row_values
from .scenario.static import StaticConfig
from .stages import channel, diffusion, faults, neighbors, orders, sensing, stepsize, target, weights
from .stages.graph import load_adjacency, random_geometric_graph, table_of
from .stages.orders import ORDERS, Prediction
from .stages.weights import (
    ADAPTIVE_RULE,
    adaptive_memory,
    as_matrix,
    combination_weights,
    from_matrix,
    identity_weights,
)


@dataclass(frozen=True)
class Network:
    """A static scenario resolved to arrays: A, C (column k = node k's weights), per-node mu, sigmas;
    with clusters (``data.clusters``), each node's cluster C(k) and its own w°_{C(k)} (``w_o_k``)."""

    adjacency: np.ndarray
    A: np.ndarray
    C: np.ndarray
    mu: np.ndarray
    sigma_u2: np.ndarray
    sigma_v2: np.ndarray
    w_o: np.ndarray
    w_o_after: np.ndarray | None
    clusters: np.ndarray | None = None  # (N,) int C(k); None: one task
    w_o_k: np.ndarray | None = None  # (N, M) w°_{C(k)} per node; None: every node w°

    @property
    def N(self):
        """Number of nodes N."""
        return self.A.shape[0]


def per_node(values, N: int, path: str) -> np.ndarray:
    """A per-node list as (N,) values: one value for every node, or one per node.

    Parameters
    ----------
    values : sequence of float
        The config's list.
    N : int
        The graph's node count.
    path : str
        The config field, named in the error.

    Returns
    -------
    numpy.ndarray
        (N,) float.

    Raises
    ------
    ConfigError
        When the list has neither one value nor N.
    """
    v = np.asarray(values, float)
    if v.size == 1:
        return np.full(N, v[0])
    if v.size != N:
        raise ConfigError(path, f"needs one value or one per node ({N}), got {v.size}")
    return v


def resolve(cfg: StaticConfig, base_dir: Path | None = None) -> Network:
    """Resolve a static scenario to arrays: the graph, A, C and the per-node mu, sigma_u^2, sigma_v^2.

    A is built from ``diffusion.combination`` (uniform while the adaptive rule has not learnt it), C
    from ``diffusion.data_combination`` (C = I without data sharing); the relative-variance rules use
    gamma_l^2 = mu_l^2 sigma_v,l^2 Tr R_l.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    base_dir : pathlib.Path, optional
        Directory against which a relative ``graph.adjacency_file`` is resolved.

    Returns
    -------
    Network
        The resolved network: adjacency, A, C (N, N), mu, sigma_u2, sigma_v2 (N,), w° and the w° after
        the jump (M,) or None; with clusters, C(k) (N,) and each node's w°_{C(k)} (N, M).

    Raises
    ------
    ConfigError
        When a per-node list has neither one value nor N, w° has not M entries, or data.clusters
        has not one label per node.
    """
    g, dat, st = cfg.graph, cfg.data, cfg.diffusion
    adj = random_geometric_graph(g.nodes, g.radius, g.seed)[0] if g.kind == "geometric" else load_adjacency(g.adjacency, g.adjacency_file, base_dir)
    N, M = adj.shape[0], dat.taps

    mu = per_node(st.mu, N, "diffusion.mu")
    su = per_node(dat.sigma_u2, N, "data.sigma_u2")
    sv = per_node(dat.sigma_v2, N, "data.sigma_v2")
    w_o = np.asarray(dat.w_o, float) if dat.w_o else sparse_w_o(M, dat.nonzero)
    if w_o.size != M:
        raise ConfigError("data.w_o", f"must have data.taps = {M} entries, got {w_o.size}")
    after = None
    if dat.change_at >= 0:
        after = np.asarray(dat.w_o_after, float) if dat.w_o_after else -w_o
        if after.size != M:
            raise ConfigError("data.w_o_after", f"must have data.taps = {M} entries, got {after.size}")
    clusters, w_o_k = cluster_targets(dat, N, w_o)
    cfg.faults.check_nodes(N, "the graph's node count")
    cfg.adversaries.check_nodes(N, M, "the graph's node count", "data.taps")
    table = table_of(adj)
    var = theory.noise_measure(mu, sv, su, M, dat.regressors)[None]  # gamma_l^2 = mu_l^2 sigma_l^2 Tr R_l
    su = theory.regressor_variances(su, M, dat.regressors)
    rule = st.combination if st.combination != ADAPTIVE_RULE else "uniform"  # the adaptive rule starts uniform
    A = as_matrix(*combination_weights(rule, table, var), table)
    C = np.eye(N) if st.data_rule is None else as_matrix(*combination_weights(st.data_rule, table, var), table)
    return Network(adj, A, C, mu, su, sv, w_o, after, clusters, w_o_k)


def sparse_w_o(M: int, K: int = 0) -> np.ndarray:
    """The default w° (``data.w_o = []``): dense, or sparse with K nonzero taps (``data.nonzero``).

    w°_m = 1/sqrt(M) for every m (K = 0), or w°_m = 1/sqrt(K) at m_j = floor(j M / K), j = 0..K-1,
    and 0 elsewhere (evenly spaced, the first at tap 0); ||w°|| = 1 either way.

    Parameters
    ----------
    M : int
        Taps.
    K : int, optional
        Nonzero taps (0: dense).

    Returns
    -------
    numpy.ndarray
        (M,) w°.
    """
    if K == 0:
        return np.ones(M) / np.sqrt(M)
    w = np.zeros(M)
    w[(np.arange(K) * M) // K] = 1.0 / np.sqrt(K)
    return w


def cluster_targets(dat, N: int, w_o: np.ndarray):
    """The clusters of ``data.clusters`` and every node's own w°_{C(k)} (multitask data).

    Cluster c's w° is ``data.w_o_clusters[c]``, or by default w°_c = w° + 0.1 c s / sqrt(M) with
    s = (1, -1, 1, ...): cluster 0 keeps w°, and the others sit 0.1 c apart from it.

    Parameters
    ----------
    dat : DataSection
        The scenario's data section.
    N : int
        The graph's node count.
    w_o : numpy.ndarray
        (M,) the scenario's w°.

    Returns
    -------
    tuple
        ``(clusters, w_o_k)``: (N,) int labels C(k) and (N, M) w°_{C(k)}; (None, None) without clusters.

    Raises
    ------
    ConfigError
        When data.clusters has not one label per node.
    """
    if not dat.clusters:
        return None, None
    if len(dat.clusters) != N:
        raise ConfigError("data.clusters", f"needs one cluster label per node ({N} nodes), got {len(dat.clusters)}")
    clusters = np.asarray(dat.clusters, np.int64)
    M = w_o.size
    if dat.w_o_clusters:
        per_cluster = np.asarray(dat.w_o_clusters, float)
    else:
        sign = np.where(np.arange(M) % 2 == 0, 1.0, -1.0) / np.sqrt(M)
        per_cluster = w_o[None, :] + 0.1 * np.arange(clusters.max() + 1)[:, None] * sign[None, :]
    return clusters, np.ascontiguousarray(per_cluster[clusters])


# ----------------------------------------------------------------------------------------------
# the composition


def composition(cfg: StaticConfig, nets, batch: Batch, data: sensing.Regression, errors, inputs=()):
    """The stages of a static network (see the module docstring), for the points ``nets`` (one
    resolved Network per point); ``inputs`` run first.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario shared by the points (first point).
    nets : list of Network
        One resolved network per point.
    batch : Batch
        The rows (point x algorithm x run) simulated together.
    data : sensing.Regression
        The regression data model (regressor kind, sigma_u^2 and sigma_v^2 per row and node).
    errors : callable
        Observer ``errors(ns, i)`` called after every iteration (accumulates w~ for the mean recursion).
    inputs : sequence of Stage, optional
        Caller stages run before the network's own.

    Returns
    -------
    engine.Composition
        The stages, the metrics function (``msd``, ``live_fraction``, ``component``) and the observer.
    """
    B = batch.size
    world = faults.from_config(cfg.faults, cfg.adversaries, batch.params, cfg.data.taps)
    if cfg.data.change_at >= 0:  # w° jumps; a static w° needs no stage (it sits in the initial state)
        before = _per_point(batch, [n.w_o for n in nets])
        after = _per_point(batch, [n.w_o_after for n in nets])
        world.append(target.trajectory_stage("jump", w_before=before, w_after=after, change_at=cfg.data.change_at))
    if (batch.params["q2"] > 0).any():
        world.append(target.trajectory_stage("random_walk", q2=column(batch.params["q2"])))
    rule = cfg.diffusion.combination
    step_groups = [(stepsize.STEP_SIZE_POLICIES[name].fn, rows,
                    stepsize.rule_arguments(name, rows, batch.params, None, cfg.stepsize.rules, "simulation.algorithms"))
                   for name, rows in batch.groups(lambda a: a.step_size)]
    a, c = fixed_matrices(nets, batch)
    link, activation = channel.stages(cfg.communication, batch.params)  # none unless [communication] asks
    stages = faults.with_reset(world + list(inputs)) + link + (  # without inputs nothing fails (faults = NOTHING_FAILS)
        engine.stage(sensing.measure, data=data),
        engine.stage(neighbors.combining_neighbourhoods, selective_rows=np.zeros(B, bool), cooperative_rows=batch.flag("cooperative")),
        engine.stage(stepsize.step_sizes, groups=step_groups),
        engine.stage(weights.fixed_weights, a=a, c=c),
    ) + activation + (
        engine.stage(diffusion.diffuse, form=data.form, delta=None, nu=column(batch.params["nu"]),
                     groups=orders.groups(batch, rule, cfg.orders.rules), trim=cfg.diffusion.trim, network=nets[0]),
    )
    everyone = np.ones((B, nets[0].N), bool)

    def metrics(ns):
        fl, reach = ns["faults"], ns["reachable"]
        counted = fl.counted()
        alive = everyone if fl.alive is None else fl.alive
        msd = estimate_msd(ns["w"], ns["w_o"] if ns["w_o_k"] is None else ns["w_o_k"], counted)
        out = {"msd": msd, "live_fraction": alive.mean(axis=1),
               "component": largest_component(*reach.csr(), alive, reach.symmetric), **ns["traffic"]}
        if counted is not None:
            out[DEFINED] = counted.any(axis=1)
        return out

    return engine.Composition(stages, metrics, ("msd",), observers=(errors,), divergence=cfg.simulation.divergence_factor)


def _per_point(batch: Batch, values) -> np.ndarray:
    """One array per point (e.g. w° (M,) or mu (N,)) -> per row (B, ...)."""
    return batch.tile_points([np.broadcast_to(np.asarray(v, float), (batch.runs,) + np.shape(v)) for v in values])


def fixed_matrices(nets, batch: Batch):
    """(a, c): the per-row (self, neighbour) weights of each point's A and C on the graph's table;
    A = C = I on the rows of non-cooperative algorithms.

    Parameters
    ----------
    nets : list of Network
        One resolved network per point (one graph for all).
    batch : Batch
        The rows of the batch.

    Returns
    -------
    tuple
        ``((a_self, a_nbr), (c_self, c_nbr))``: self weights (B, N) and neighbour weights (n_slots,)
        of A and C on the graph's link table.
    """
    B, N = batch.size, nets[0].N
    links = table_of(nets[0].adjacency, B)
    a_self, a_nbr = np.empty((B, N)), np.empty(links.n_slots)
    c_self, c_nbr = np.empty_like(a_self), np.empty_like(a_nbr)
    block = len(batch.algorithms) * batch.runs
    for p, net in enumerate(nets):
        for cooperative, rows in batch.groups(lambda alg: alg.cooperative):
            rows = np.arange(B)[rows]
            rows = rows[(rows >= p * block) & (rows < (p + 1) * block)]  # this point's rows of the group
            sub, slots = links.select(rows), links.slots(rows)
            a = from_matrix(net.A, sub, sub.B) if cooperative else identity_weights(sub)
            c = from_matrix(net.C, sub, sub.B) if cooperative else identity_weights(sub)
            a_self[rows], a_nbr[slots], c_self[rows], c_nbr[slots] = a[0], a[1], c[0], c[1]
    return (a_self, a_nbr), (c_self, c_nbr)


def initial_state(cfg: StaticConfig, nets, batch: Batch, rows) -> dict:
    """w_{k,-1} = 0, mu = the per-node steps, the fixed graph, w° and (without a fault stage) nothing failing.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    nets : list of Network
        One resolved network per point.
    batch : Batch
        The rows of the batch (size B).
    rows : array
        The rows' identities (point, algorithm, run) for the engine.

    Returns
    -------
    dict
        The engine state: ``w`` (B, N, M) zeros, ``mu`` (B, N), ``links``, ``memory`` (adaptive A or
        None), ``w_o`` (B, M), ``w_o_k`` (B, N, M) each node's own w°_{C(k)} (None without
        clusters), ``v_o``, ``faults`` and unused mobile fields set to None.
    """
    B, N, M = batch.size, nets[0].N, cfg.data.taps
    memory = adaptive_memory(B, N, "diffusion.combination") if any_adaptive(batch.algorithms, cfg.diffusion.combination) else None
    w_o = np.ascontiguousarray(_per_point(batch, [n.w_o for n in nets]))
    w_o_k = None if nets[0].w_o_k is None else np.ascontiguousarray(_per_point(batch, [n.w_o_k for n in nets]))
    return {"w_o_k": w_o_k, "w": np.zeros((B, N, M)), "mu": batch.params["mu"].copy(), "sig2": None, "x": None, "v": None,
            "vg": None, "links": table_of(nets[0].adjacency, B), "memory": memory, "w_o": w_o, "v_o": np.zeros_like(w_o),
            "rank_var": None, "e2": None, "faults": faults.NOTHING_FAILS, "channel": None, "rows": rows,
            "order_state": orders.initial_state(batch.algorithms, B, N, M, nets[0], batch.params, cfg.orders.rules)}


# ----------------------------------------------------------------------------------------------
# the front doors

EXAMPLE = "diffswarm.presets.static()"

#: per-run curves of a static network
STATIC_METRICS = ("msd", "live_fraction", "component") + channel.TRAFFIC
STATIC_DOCS = {"msd": "network MSD (1/n) sum_k ||w°(i) - w_{k,i}||^2 over the n live honest nodes, run average",
               "live_fraction": "fraction of the nodes alive",
               "component": "largest connected component of the live nodes (over the links up), as a fraction of them",
               **channel.TRAFFIC_DOCS}

#: fields that points of one static batch may set each on its own (per-row or per-point arrays)
STATIC_PER_POINT = ("diffusion.mu", "diffusion.combination", "diffusion.share_data", "diffusion.data_combination", "data.sigma_u2", "data.sigma_v2",
                    "data.w_o", "data.w_o_after", "data.nonzero", "data.w_o_clusters")


def simulate_static(cfg: StaticConfig | None = None, algorithms: Sequence[str] | None = None,
                    runs: int | Sequence[int] | None = None, iterations: int | None = None, seed: int | None = None,
                    base_dir: Path | None = None,
                    keep_runs: bool = False, progress: bool = False, chunk_runs: int | None = None,
                    raise_on_divergence: bool = True, inputs=(), A=None, C=None, threads=None, stages=None) -> xr.Dataset:
    """Simulate a static network for each algorithm; return MSD curves with theory where it applies.

    Variables: ``msd``, ``msd_db``, ``msd_se`` over (algorithm, iteration); ``msd_theory`` (tier 3,
    exact, Gaussian/sphere; tier 2 for the identity regressor); ``msd_steady`` (simulated, averaged
    over the last ``steady_fraction`` of iterations, with ``msd_steady_se``), ``msd_steady_theory``
    (exact), ``msd_steady_first_order`` and ``msd_steady_lyapunov`` per algorithm; ``w_error`` and
    ``w_error_se``; ``A``, ``C`` (node_l, node_k) and ``adjacency``. Theory is NaN for the adaptive
    combination rule. Overrides, ``inputs`` and divergence as in :func:`diffswarm.simulate`.
    ``A`` and ``C`` (N x N, on the graph's links and the diagonal, non-negative; A's columns sum to
    one, C's rows or columns) replace the matrices of ``diffusion.combination`` and
    ``diffusion.share_data``, e.g. ``C = A.T``; the theory then uses them too. ``threads`` as in
    :func:`diffswarm.simulate`.

    Parameters
    ----------
    cfg : StaticConfig, optional
        The scenario (default ``diffswarm.presets.static()``); read a file with
        :func:`diffswarm.load_config` (``kind=StaticConfig``).
    algorithms : sequence of str, optional
        Overrides ``simulation.algorithms``.
    runs : int or sequence of int, optional
        Overrides ``simulation.runs``: a count, or explicit run ids (as in :func:`diffswarm.simulate`).
    iterations : int, optional
        Overrides ``simulation.iterations``.
    seed : int, optional
        Overrides ``simulation.seed``.
    base_dir : pathlib.Path, optional
        Directory for relative file paths in the scenario (adjacency file).
    keep_runs : bool
        Also keep the per-run curves (``run`` dimension).
    progress : bool
        Show a progress bar.
    chunk_runs : int, optional
        Runs per batch (default: sized to the memory).
    raise_on_divergence : bool
        Raise :class:`~diffswarm.errors.SimulationDiverged` when a run diverges.
    inputs : sequence of Stage
        Caller stages run first each iteration (theory is then not computed).
    A, C : array (N, N), optional
        Combination and data-sharing matrices replacing the scenario's rules.
    threads : int or str, optional
        Worker threads, as in :func:`diffswarm.simulate`.
    stages : optional
        Stage overrides passed to the engine, as in :func:`diffswarm.simulate`.

    Returns
    -------
    xarray.Dataset
        The variables listed above, for one point.

    Examples
    --------
    >>> import diffswarm
    >>> cfg = diffswarm.presets.static().replace(**{"simulation.iterations": 300})
    >>> ds = diffswarm.simulate_static(cfg, algorithms=["noncooperative", "atc"], runs=50, seed=1)
    >>> theory = ds.msd_steady_theory.sel(algorithm="atc")
    >>> bool(theory < ds.msd_steady_theory.sel(algorithm="noncooperative"))  # cooperation helps
    True
    >>> bool(abs(ds.msd_steady.sel(algorithm="atc") - theory) < 4 * ds.msd_steady_se.sel(algorithm="atc"))
    True
    """
    cfg = overrides.scenario(cfg, StaticConfig, EXAMPLE)
    return one_point(lambda: simulate_static_batch([cfg], algorithms, runs, iterations, seed, base_dir, keep_runs, progress,
                                                   chunk_runs, True, inputs, A, C, threads, stages), raise_on_divergence)


def simulate_static_batch(points: Sequence[StaticConfig], algorithms: Sequence[str] | None = None,
                          runs: int | Sequence[int] | None = None, iterations: int | None = None, seed: int | None = None,
                          base_dir: Path | None = None,
                          keep_runs: bool = False, progress: bool = False, chunk_runs: int | None = None,
                          raise_on_divergence: bool = True, inputs=(), A=None, C=None, threads=None, stages=None) -> xr.Dataset:
    """Several static scenarios (points) on one batch: the same graph, data model, algorithms and
    simulation, each with its own steps, noise and regressor variances, weights and w°
    (:data:`STATIC_PER_POINT`). The Dataset gains a ``point`` dimension; row (p, a, r) equals point
    p simulated alone, bit for bit.

    Parameters
    ----------
    points : sequence of StaticConfig
        The scenarios; the other arguments as in :func:`simulate_static`.

    Returns
    -------
    xarray.Dataset
        Over (point, algorithm, ...); raises :class:`~diffswarm.errors.SimulationDiverged` (with
        the Dataset as ``partial``) when rows diverged and ``raise_on_divergence``.
    """
    cfgs, run_ids = overrides.apply_all(points, StaticConfig, EXAMPLE, runs=runs, iterations=iterations, seed=seed,
                                        algorithms=algorithms)
    overrides.flags("simulate_static", keep_runs=keep_runs, progress=progress, raise_on_divergence=raise_on_divergence)
    inputs = overrides.stages("simulate_static", inputs)
    chunk_runs = overrides.chunk(chunk_runs)
    threads = None if threads is None else threads_setting.parse(threads)
    nets = prepare(cfgs, len(run_ids), overrides.base_dir("simulate_static", base_dir), keep_runs, A, C)
    if cfgs[0].simulation.theory:  # refuse an unstable configuration before simulating, where the theory describes it
        static_theory.check_stable(cfgs, nets)
    with threads_setting.use(threads):
        out = run_points(cfgs, nets, run_ids, chunk_runs, progress, inputs, stages)
    ds = dataset(out, cfgs, nets, run_ids, keep_runs, inputs, custom=A is not None or C is not None)
    if out.diverged is not None:
        out.diverged.partial = ds
        if raise_on_divergence:
            raise out.diverged
    return ds


def prepare(cfgs, n_runs: int, base_dir, keep_runs: bool, A=None, C=None) -> list:
    """The points' resolved networks (:class:`Network`), after the memory pre-flight, with a
    caller's A and C, checked to share one batch.

    Parameters
    ----------
    cfgs : list of StaticConfig
        The points.
    n_runs : int
        Runs per point and algorithm (for the memory pre-flight).
    base_dir : pathlib.Path or None
        Directory for relative file paths.
    keep_runs : bool
        Whether per-run curves are kept (for the memory pre-flight).
    A, C : array (N, N), optional
        A caller's combination / data-sharing matrices (checked by :func:`custom_weights`).

    Returns
    -------
    list of Network
        One resolved network per point.
    """
    cfg = cfgs[0]
    if cfg.graph.kind == "geometric":  # before the graph is drawn (an adjacency is already in memory)
        budget.check(*memory_needed(cfg, cfg.graph.nodes, len(cfgs), n_runs, keep_runs))
    nets = [resolve(c, base_dir) for c in cfgs]
    if cfg.graph.kind != "geometric":
        budget.check(*memory_needed(cfg, nets[0].N, len(cfgs), n_runs, keep_runs))
    if A is not None or C is not None:
        nets = [dataclasses.replace(n, A=n.A if A is None else custom_weights("A", A, n.adjacency, columns_only=True),
                                    C=n.C if C is None else custom_weights("C", C, n.adjacency, columns_only=False))
                for n in nets]
        if cfg.diffusion.combination == ADAPTIVE_RULE and A is not None:
            raise ConfigError("A", "the adaptive combination rule learns A; give A only with a fixed rule")
    _same_batch(cfgs, nets)
    check_combinations(tuple(ALGORITHMS[a] for a in cfg.simulation.algorithms), cfg.diffusion.combination,
                       "diffusion.combination")
    return nets


@dataclass
class Outcome:
    """What :func:`run_points` computed: the curves (P, A, runs, T) with ``diverged_at``, the run means
    of w~ and w~^2 (P, A, T, N, M), and the divergence (None: no row diverged)."""

    curves: Curves
    err_mean: np.ndarray
    err_sq_mean: np.ndarray
    diverged: SimulationDiverged | None


def run_points(cfgs, nets, run_ids, chunk_runs: int | None = None, progress: bool = False, inputs=(), stages=None) -> Outcome:
    """Simulate every point x algorithm x run on the resolved networks ``nets``; chunks of runs
    share one batch each.

    Parameters
    ----------
    cfgs : list of StaticConfig
        The points (one batch).
    nets : list of Network
        Their resolved networks.
    run_ids : sequence of int
        The runs' indices (run j draws from child j of the seed).
    chunk_runs : int, optional
        Runs per batch (default: about 64 MB of work arrays).
    progress : bool
        Show a progress bar.
    inputs : sequence of Stage
        Caller stages run first.
    stages : optional
        Stage overrides passed to the engine.

    Returns
    -------
    Outcome
        The curves (P, A, runs, T), the run means of w~ and w~^2 (P, A, T, N, M) and the divergence.
    """
    cfg = cfgs[0]
    algs = tuple(ALGORITHMS[a] for a in cfg.simulation.algorithms)
    P, A, n_runs, T, N, M = len(cfgs), len(algs), len(run_ids), cfg.simulation.iterations, nets[0].N, cfg.data.taps
    curves = Curves(STATIC_METRICS, P, A, n_runs, T)
    err_sum, err_sq, counted = np.zeros((P * A, T, N, M)), np.zeros((P * A, T, N, M)), np.zeros(T)
    K = max(1, int(nets[0].adjacency.sum(axis=1).max()))  # slots per node, at most
    chunk = chunk_runs or default_chunk(cfg, n_runs, P * A, N * K)

    def build(ids, start):
        Rc = len(ids)
        batch = Batch(P, algs, Rc, row_values(cfgs, A * Rc))
        batch.params["mu"] = _per_point(batch, [n.mu for n in nets])  # per node: a tuple field, not a row field
        data = sensing.Regression(cfg.data.regressors, _per_point(batch, [n.sigma_u2 for n in nets]),
                                  _per_point(batch, [n.sigma_v2 for n in nets]))
        noise = NoiseStream(run_generators(cfg.simulation.seed, ids), (N, M + 1), T)
        groups = [slice(g * Rc, (g + 1) * Rc) for g in range(P * A)]  # the rows of each (point, algorithm)

        def errors(ns, i):  # run sums of w~ and w~^2 per point and algorithm, for the mean recursion (order-fixed)
            target = ns["w_o"][:, None, :] if ns["w_o_k"] is None else ns["w_o_k"]  # each node's own w° (clusters)
            err = np.where(ns["diverged"][:, None, None], np.nan, target - ns["w"])
            for g, rows in enumerate(groups):
                accumulate_rows(err_sum[g, i], err[rows], False)
                accumulate_rows(err_sq[g, i], err[rows], True)
            counted[i] += Rc

        comp = composition(cfg, nets, batch, data, errors, inputs)
        ns = initial_state(cfg, nets, batch, batch.rows(ids, cfg.simulation.seed))
        return comp, ns, lambda: batch.tile(noise.next()), lambda b: batch.label(b, run_ids=ids)

    bar = progress_bar.bar(T * -(-n_runs // chunk), "diffswarm static", progress)
    try:
        diverged = engine.run_chunks(run_ids, chunk, build, T, curves, P, A, bar, stages)
    finally:
        bar.close()
    with np.errstate(invalid="ignore", divide="ignore"):
        n = counted[None, :, None, None]
        err_mean, err_sq_mean = (err_sum / n).reshape(P, A, T, N, M), (err_sq / n).reshape(P, A, T, N, M)
    if diverged is not None:
        diverged = SimulationDiverged(f"static network: {diverged}", iteration=diverged.iteration)
    return Outcome(curves, err_mean, err_sq_mean, diverged)


def dataset(out: Outcome, cfgs, nets, run_ids, keep_runs: bool, inputs=(), custom: bool = False) -> xr.Dataset:
    """The Dataset of a static simulation over (point, algorithm, ...), with the theory where it
    describes an algorithm (:mod:`diffswarm.static_theory`).

    Parameters
    ----------
    out : Outcome
        What :func:`run_points` computed.
    cfgs : list of StaticConfig
        The points.
    nets : list of Network
        Their resolved networks.
    run_ids : sequence of int
        The runs' indices.
    keep_runs : bool
        Keep the per-run curves.
    inputs : sequence of Stage
        Caller stages (the theory is left out when given).
    custom : bool
        A and C came from the caller (recorded in the attributes).

    Returns
    -------
    xarray.Dataset
        The variables of :func:`simulate_static` over (point, algorithm, ...).
    """
    names = list(cfgs[0].simulation.algorithms)
    parts = [_dataset(c, net, names, {k: v[p] for k, v in out.curves.values.items()}, keep_runs, out.err_mean[p],
                      out.err_sq_mean[p], run_ids, out.curves.diverged_at[p], theory_applies=not inputs and not _faulty(c))
             for p, (c, net) in enumerate(zip(cfgs, nets))]
    P = len(cfgs)
    ds = xr.concat(parts, dim="point", combine_attrs="override") if P > 1 else parts[0].expand_dims("point")
    ds = describe(ds.assign_coords(point=np.arange(P)), "static")
    if P > 1:
        ds.attrs["points"] = "\n# ---- next point ----\n".join(c.to_toml() for c in cfgs)
    if inputs:
        ds.attrs["inputs"] = "; ".join(st.name for st in inputs)
    if custom:
        ds.attrs["weights"] = "A and C given by the caller (the variables A and C), not by diffusion.combination / share_data"
    if out.diverged is not None:
        ds.attrs["diverged_at_iteration"] = out.diverged.iteration
        ds.attrs["diverged"] = str(out.diverged)
    return ds


def memory_needed(cfg: StaticConfig, N: int, P: int, n_runs: int, keep_runs: bool = False):
    """({part: bytes}, {part: field}) of a static request: the graph's N x N arrays per point, the
    run sums of w~ per (point, algorithm, iteration, node, tap), the curves, the state of one chunk,
    and the exact theory's (N M)^2 second-moment matrices.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    N : int
        Number of nodes.
    P : int
        Number of points.
    n_runs : int
        Runs per point and algorithm.
    keep_runs : bool
        Whether per-run curves are kept.

    Returns
    -------
    tuple of dict
        ``({part: bytes}, {part: scenario field that sets it})``.
    """
    S, M, T = len(cfg.simulation.algorithms), cfg.data.taps, cfg.simulation.iterations
    parts = {"graph": 8 * P * N * N * 8, "error sums": 4 * P * S * T * N * M * 8,
             "curves": (2 if keep_runs else 1) * 4 * P * S * n_runs * T * 8,
             "state": 20 * P * S * min(n_runs, 64) * N * M * 8}
    if cfg.simulation.theory:  # one point and one algorithm at a time; the dense operator below N M = 24
        parts["theory"] = 12 * (N * M) ** 2 * 8 + (8 * (N * M) ** 4 if N * M <= 24 else 0)
    fields = {"graph": "graph.nodes", "error sums": "simulation.iterations", "curves": "simulation.runs",
              "state": "graph.nodes", "theory": "simulation.theory"}
    return parts, fields


def memory_for(cfg: StaticConfig, P: int, n_runs: int, keep_runs: bool = False):
    """:func:`memory_needed` before the graph is resolved (an adjacency's node count is unknown:
    its graph part is then counted when it is read).

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    P : int
        Number of points.
    n_runs : int
        Runs per point and algorithm.
    keep_runs : bool
        Whether per-run curves are kept.

    Returns
    -------
    tuple of dict
        As :func:`memory_needed`.
    """
    return memory_needed(cfg, cfg.graph.nodes if cfg.graph.kind == "geometric" else 0, P, n_runs, keep_runs)


def default_chunk(cfg: StaticConfig, n_runs: int, rows_per_run: int = 1, slots: int = 64) -> int:
    """Runs per batch: all of them unless the (rows, N, K, M) work arrays get large (~64 MB).

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    n_runs : int
        Runs of the request.
    rows_per_run : int
        Batch rows per run (points x algorithms).
    slots : int
        N K, the graph's nodes times its slots per node; before the graph is resolved (a study's
        plan) 64 stands for it.

    Returns
    -------
    int
        Runs per batch, between 1 and ``n_runs``.
    """
    return int(max(1, min(n_runs, 8_000_000 // max(1, rows_per_run * slots * cfg.data.taps))))


def check_per_node(cfg: StaticConfig, base_dir=None, nodes: dict | None = None) -> None:
    """A point's per-node lists (steps, variances) have one value or one per node (a ConfigError
    naming the field); ``nodes`` caches each graph's node count.

    Parameters
    ----------
    cfg : StaticConfig
        The point.
    base_dir : path, optional
        Directory for a relative adjacency file.
    nodes : dict, optional
        Cache {graph key: node count}, filled in place.

    Raises
    ------
    ConfigError
        When a per-node list has neither one value nor N.
    """
    nodes = {} if nodes is None else nodes
    key = json.dumps(dataclasses.asdict(cfg.graph), sort_keys=True, default=str)
    if key not in nodes:
        nodes[key] = resolve(cfg, None if base_dir is None else Path(base_dir)).N
    for path, values in (("diffusion.mu", cfg.diffusion.mu), ("data.sigma_u2", cfg.data.sigma_u2), ("data.sigma_v2", cfg.data.sigma_v2)):
        per_node(values, nodes[key], path)
    if cfg.data.clusters and len(cfg.data.clusters) != nodes[key]:
        raise ConfigError("data.clusters", f"needs one cluster label per node ({nodes[key]} nodes), got {len(cfg.data.clusters)}")


def custom_weights(name: str, W, adjacency, columns_only: bool) -> np.ndarray:
    """A caller's combination matrix, checked against the graph (ValueError / TypeError naming it).

    Parameters
    ----------
    name : str
        ``"A"`` or ``"C"`` (for the messages).
    W : array_like (N, N)
        The matrix; column k holds node k's weights, zero off the graph's links and diagonal.
    adjacency : array (N, N)
        The graph.
    columns_only : bool
        Require columns summing to 1 (A, left-stochastic); otherwise rows summing to 1 also pass (C).

    Returns
    -------
    numpy.ndarray
        W as a float (N, N) array.
    """
    N = adjacency.shape[0]
    try:
        W = np.asarray(W, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"simulate_static: {name} must be an N x N array of numbers, got {type(W).__name__}") from None
    if W.shape == (N, N):  # a weight on a missing link is the first thing to name: it also spoils the sums
        off = (W != 0) & ~(adjacency.astype(bool) | np.eye(N, dtype=bool))
        if off.any():
            l, k = np.argwhere(off)[0]
            raise ValueError(f"simulate_static: {name}[{l}, {k}] = {W[l, k]:g}, but nodes {l} and {k} are not linked")
    # the theory's own checks (one place): shape, finite, nonnegative, and A left-stochastic
    theory.check_weights("simulate_static", **{"A" if columns_only else "C": W}, N=N)
    if not columns_only:  # the simulation's C mixes data: its columns or its rows must sum to 1
        tol = 1e-12 * max(N, 100)
        if not (np.abs(W.sum(axis=0) - 1) <= tol).all() and not (np.abs(W.sum(axis=1) - 1) <= tol).all():
            raise ValueError(f"simulate_static: {name}'s columns (or its rows) must each sum to 1")
    return W


def _same_batch(cfgs, nets):
    """Points of one static batch share the graph and everything but :data:`STATIC_PER_POINT`."""
    check_batchable(cfgs, ignore=STATIC_PER_POINT + ("graph",), allowed=", ".join(STATIC_PER_POINT))
    for p, (c, net) in enumerate(zip(cfgs[1:], nets[1:]), 1):
        if not np.array_equal(net.adjacency, nets[0].adjacency):  # the graph itself, however it was given
            raise ConfigError("graph", f"point {p} has another graph than point 0: points of one batch share the graph")
        if (c.diffusion.combination == ADAPTIVE_RULE) != (cfgs[0].diffusion.combination == ADAPTIVE_RULE):
            raise ConfigError("diffusion.combination", "the adaptive rule and fixed rules cannot share a batch")


def _faulty(cfg) -> bool:
    """Does the scenario fail nodes or links, corrupt data or have adversaries?"""
    return cfg.faults.active or cfg.adversaries.active


def _dataset(cfg, net, names, values, keep_runs, err_mean, err_sq_mean, run_ids, diverged_at, theory_applies=True):
    msd = values["msd"]
    n_runs, T = msd.shape[1:]
    tail = slice(int(T * (1 - cfg.simulation.steady_fraction)), T)
    per_run_tail = run_mean(msd[:, :, tail], axis=2)  # NaN (quietly) for a run that diverged before the tail
    steady_se = run_se(per_run_tail, axis=1)
    gaps = static_theory.gaps(cfg, names, theory_applies)
    none = Prediction(np.full(T, np.nan), np.nan)
    th = []
    for s in names:
        try:
            th.append(none if s in gaps else static_theory.predict(cfg, net, s))
        except theory.UnstableError as exc:  # an order's own theory (no pre-check): the run is kept, the reason said
            gaps[s] = f"its theory shows it unstable ({exc})"
            th.append(none)
        except ValueError as exc:  # e.g. a caller's C that shares data across the tasks of clustered data
            gaps[s] = f"its theory does not describe this network ({exc})"
            th.append(none)
    approximate = {s: p.note for s, p in zip(names, th) if not p.exact and s not in gaps}
    N = net.N
    data = curve_variables(values, STATIC_DOCS, ("algorithm", "run", "iteration"), keep_runs)
    data.update({
        "msd_steady": (("algorithm",), per_run_tail.mean(axis=1), {"long_name": f"simulated steady state: mean of the last {cfg.simulation.steady_fraction:g} of the iterations"}),
        "msd_steady_se": (("algorithm",), steady_se, {"long_name": "standard error over runs (per-run time averages)"}),
        "w_error": (("algorithm", "iteration", "node", "tap"), err_mean, {"long_name": "run mean of w° - w_{k,i}"}),
        "w_error_se": (("algorithm", "iteration", "node", "tap"),
                       np.sqrt(np.maximum(err_sq_mean - err_mean**2, 0) / max(n_runs - 1, 1)), {"long_name": "its standard error"}),
        "A": (("node_l", "node_k"), net.A), "C": (("node_l", "node_k"), net.C),
        "adjacency": (("node_l", "node_k"), net.adjacency.astype(np.int8)),
        "diverged_at": (("algorithm", "run"), diverged_at, {"long_name": "iteration at which the run diverged (-1: it did not)"}),
    })
    if len(gaps) < len(names):  # theory variables only where the theory describes some algorithm (NaN for the others)
        data.update({
            "msd_theory": (("algorithm", "iteration"), np.array([t.transient for t in th]), {"long_name": "theory: exact (tier 3; tier 2 in the q-form; or the order's own), except where attrs theory_approximate names an approximation"}),
            "msd_steady_theory": (("algorithm",), np.array([t.steady for t in th]), {"long_name": "the theory's steady state (exact except where attrs theory_approximate says)"}),
            "msd_steady_first_order": (("algorithm",), np.array([t.first_order for t in th]), {"long_name": "tier 1 (small mu)"}),
            "msd_steady_lyapunov": (("algorithm",), np.array([t.lyapunov for t in th]), {"long_name": "tier 2 (mean-regressor Lyapunov)"}),
        })
    attrs = attributes("diffswarm static network", cfg, cfg.simulation.seed, n_runs)
    if approximate:  # an order's own theory that is not exact: say what it assumes
        attrs["theory_approximate"] = "; ".join(f"{n}: {why}" for n, why in approximate.items())
    if gaps:
        attrs["theory_not_computed"] = "; ".join(f"{n}: {why}" for n, why in gaps.items())
    return xr.Dataset(data, coords={"algorithm": names, "iteration": np.arange(T), "run": np.asarray(run_ids, np.int64),
                                    "node": np.arange(N), "tap": np.arange(cfg.data.taps),
                                    "node_l": np.arange(N), "node_k": np.arange(N)}, attrs=attrs)


# ----------------------------------------------------------------------------------------------
# tracking a random walk: MSD against the step size


def tracking_sweep(cfg: StaticConfig, factors=(0.25, 0.5, 1.0, 2.0, 4.0), grid: int = 25, base_dir: Path | None = None,
                   progress: bool = False) -> xr.Dataset:
    """Steady-state tracking MSD against a common step mu, for a scenario with a random walk of w°
    (data.q2 > 0): simulated at mu = factor x the step that minimises ATC's exact tracking MSD
    (one batch, one point per step), and the exact theory on a log grid, with each algorithm's own
    optimal step (:func:`diffswarm.theory.optimal_tracking_step`). Steps at or past the
    mean-square stability edge are left out.

    Parameters
    ----------
    cfg : StaticConfig, optional
        The scenario, with a random walk of w° (``data.q2`` > 0).
    factors : sequence of float
        Simulated steps, as multiples of the step that minimises ATC's exact tracking MSD.
    grid : int
        Number of steps on the theory's log grid.
    base_dir : pathlib.Path, optional
        Directory for relative file paths.
    progress : bool
        Show a progress bar.

    Returns
    -------
    xarray.Dataset
        ``msd_steady``, ``msd_steady_se``, ``msd_steady_theory`` over (algorithm, mu);
        ``msd_theory_grid`` over (algorithm, mu_grid); ``mu_opt``, ``msd_opt``, ``mu_edge`` over
        (algorithm).
    """
    cfg = overrides.scenario(cfg, StaticConfig, EXAMPLE)
    q2 = cfg.data.q2
    if q2 <= 0:
        raise ConfigError("data.q2", f"a tracking sweep needs a random walk of w° (data.q2 > 0), got {q2:g}")
    net = resolve(cfg, base_dir)
    M, reg = cfg.data.taps, cfg.data.regressors
    names = [s for s in cfg.simulation.algorithms if s not in static_theory.gaps(cfg, [s]) and not ALGORITHMS[s].fusion_centre
             and ORDERS[ALGORITHMS[s].order].recursion is not None]
    if not names:
        raise ConfigError("simulation.algorithms", "a tracking sweep needs an algorithm that the theory describes (fixed step and "
                          "weights, an order with an error recursion) and no fusion centre")
    opts = {}
    for s in names:
        A, C, _ = static_theory.matrices(net, ALGORITHMS[s])
        opts[s] = theory.optimal_tracking_step(A, C, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, regressor=reg if reg != "identity" else "gaussian",
                                               order=ALGORITHMS[s].order, Q=q2, tier="exact" if reg != "identity" else "lyapunov")
    ref = opts["atc"] if "atc" in opts else opts[names[0]]
    edge = min(o.mu_edge for o in opts.values())
    mus = [f * ref.mu for f in factors if f * ref.mu < 0.9 * edge]
    points = [cfg.replace(**{"diffusion.mu": [float(mu)], "simulation.algorithms": names}) for mu in mus]
    ds = simulate_static_batch(points, base_dir=base_dir, progress=progress)
    lo, hi = min(mus) / 2, min(max(mus) * 2, 0.95 * edge)
    mu_grid = np.geomspace(lo, hi, grid)
    curve = np.full((len(names), grid), np.nan)
    for j, s in enumerate(names):
        A, C, _ = static_theory.matrices(net, ALGORITHMS[s])
        order = ALGORITHMS[s].order
        for g, mu in enumerate(mu_grid):
            if reg == "identity":
                curve[j, g] = theory.lyapunov_msd(A, C, np.full(net.N, mu), theory.isotropic(net.sigma_u2, M), sigma_v2=net.sigma_v2,
                                                  order=order, Q=q2).network
            else:
                curve[j, g] = theory.exact_msd(A, C, np.full(net.N, mu), sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M,
                                               regressor=reg, order=order, Q=q2).network
    out = xr.Dataset(
        {"msd_steady": (("algorithm", "mu"), ds.msd_steady.values.T, {"long_name": "simulated steady-state tracking MSD"}),
         "msd_steady_se": (("algorithm", "mu"), ds.msd_steady_se.values.T, {"long_name": "its standard error over runs"}),
         "msd_steady_theory": (("algorithm", "mu"), ds.msd_steady_theory.values.T, {"long_name": "exact theory at the simulated steps"}),
         "msd_theory_grid": (("algorithm", "mu_grid"), curve, {"long_name": "exact theory on a log grid of steps"}),
         "mu_opt": (("algorithm",), np.array([opts[s].mu for s in names]), {"long_name": "the step minimising the tracking MSD"}),
         "msd_opt": (("algorithm",), np.array([opts[s].msd for s in names]), {"long_name": "the minimal tracking MSD"}),
         "mu_edge": (("algorithm",), np.array([opts[s].mu_edge for s in names]), {"long_name": "mean-square stability edge"})},
        coords={"algorithm": names, "mu": np.array(mus), "mu_grid": mu_grid},
        attrs={**ds.attrs, "q2": float(q2), "title": "diffswarm static network: tracking MSD against the step size"})
    return describe(out, "static")


def steady_theory(cfg: StaticConfig, algorithm: str, base_dir: Path | None = None):
    """The theory's steady-state network MSD of one algorithm on a scenario, without its transient
    (:func:`diffswarm.static_theory.steady`), and whether it is exact.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    algorithm : str
        The algorithm.
    base_dir : pathlib.Path, optional
        Directory for a relative adjacency file.

    Returns
    -------
    tuple or None
        ``(value, exact)``, or None where the theory does not describe it or shows it unstable.
    """
    try:
        return static_theory.steady(cfg, resolve(cfg, base_dir), algorithm)
    except theory.UnstableError:  # the simulation shows the divergence; the caller says so
        return None
