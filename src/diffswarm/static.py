"""Static diffusion networks (model.md sections 3, 4): the composition of the shared stages on a
fixed graph, ``simulate_static()``, and the theory that goes with it.

A static network is the mobile loop without motion, with fixed-graph neighbourhoods
(:mod:`~diffswarm.stages.graph`) and regression data (:class:`~diffswarm.stages.sensing.Regression`):

    [faults -> target (a jump or a random walk of w°)] -> measure -> combining neighbourhoods
    -> step sizes -> diffuse (non-cooperative, ATC, CTA or centralised; fixed A and C, adaptive A,
    or a robust combiner)

and records the network MSD over the live honest nodes, the live fraction, the largest connected
component and the run mean of each node's error (for the mean recursion).
Run j draws from child j of SeedSequence(seed): per iteration N x (M + 1) standard normals (the
regressors, then the noise), shared by every strategy (common random numbers).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from . import engine, theory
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
from .stages import diffusion, faults, neighbors, sensing, stepsize, target, weights
from .stages.graph import load_adjacency, random_geometric_graph, table_of
from .stages.weights import ADAPTIVE_RULE, adaptive_memory, as_matrix, combination_weights, from_matrix, identity_weights


@dataclass(frozen=True)
class Network:
    """A static scenario resolved to arrays: A, C (column k = node k's weights), per-node mu, sigmas."""

    adjacency: np.ndarray
    A: np.ndarray
    C: np.ndarray
    mu: np.ndarray
    sigma_u2: np.ndarray
    sigma_v2: np.ndarray
    w_o: np.ndarray
    w_o_after: np.ndarray | None

    @property
    def N(self):
        return self.A.shape[0]


def resolve(cfg: StaticConfig, base_dir: Path | None = None) -> Network:
    g, dat, st = cfg.graph, cfg.data, cfg.strategy
    adj = random_geometric_graph(g.nodes, g.radius, g.seed)[0] if g.kind == "geometric" else load_adjacency(g.adjacency, g.adjacency_file, base_dir)
    N, M = adj.shape[0], dat.taps

    def per_node(values, path):
        v = np.asarray(values, float)
        if v.size == 1:
            return np.full(N, v[0])
        if v.size != N:
            raise ConfigError(path, f"needs one value or one per node ({N}), got {v.size}")
        return v

    mu = per_node(st.mu, "strategy.mu")
    su = per_node(dat.sigma_u2, "data.sigma_u2")
    sv = per_node(dat.sigma_v2, "data.sigma_v2")
    w_o = np.asarray(dat.w_o, float) if dat.w_o else np.ones(M) / np.sqrt(M)
    if w_o.size != M:
        raise ConfigError("data.w_o", f"must have data.taps = {M} entries, got {w_o.size}")
    after = None
    if dat.change_at >= 0:
        after = np.asarray(dat.w_o_after, float) if dat.w_o_after else -w_o
        if after.size != M:
            raise ConfigError("data.w_o_after", f"must have data.taps = {M} entries, got {after.size}")
    cfg.faults.check_nodes(N, "the graph's node count")
    cfg.adversaries.check_nodes(N, M, "the graph's node count", "data.taps")
    table = table_of(adj)
    su = theory.regressor_variances(su, M, dat.regressors)
    var = (mu**2 * sv * su * M)[None]  # gamma_l^2 = mu_l^2 sigma_l^2 Tr R_l
    rule = st.combination if st.combination != ADAPTIVE_RULE else "uniform"  # the adaptive rule starts uniform
    A = as_matrix(*combination_weights(rule, table, var), table)
    C = np.eye(N) if st.data_sharing == "none" else as_matrix(*combination_weights(st.data_sharing, table, var), table)
    return Network(adj, A, C, mu, su, sv, w_o, after)


# ----------------------------------------------------------------------------------------------
# the composition


def composition(cfg: StaticConfig, nets, batch: Batch, data: sensing.Regression, errors, inputs=()):
    """The stages of a static network (see the module docstring), for the points ``nets`` (one
    resolved Network per point); ``inputs`` run first."""
    B = batch.size
    world = faults.from_config(cfg.faults, cfg.adversaries, batch.params, cfg.data.taps)
    if cfg.data.change_at >= 0:  # w° jumps; a static w° needs no stage (it sits in the initial state)
        before = _per_point(batch, [n.w_o for n in nets])
        after = _per_point(batch, [n.w_o_after for n in nets])
        world.append(target.trajectory_stage("jump", w_before=before, w_after=after, change_at=cfg.data.change_at))
    if (batch.params["q2"] > 0).any():
        world.append(target.trajectory_stage("random_walk", q2=column(batch.params["q2"])))
    rule = cfg.strategy.combination
    step_groups = [(stepsize.STEP_SIZE_POLICIES[name].fn, rows,
                    stepsize.rule_arguments(name, rows, batch.params, None, cfg.stepsize.rules, "strategy.names"))
                   for name, rows in batch.groups(lambda a: a.step_size)]
    a, c = fixed_matrices(nets, batch)
    stages = faults.with_reset(world + list(inputs)) + (  # without inputs nothing fails (faults = NOTHING_FAILS)
        engine.stage(sensing.measure, data=data),
        engine.stage(neighbors.combining_neighbourhoods, selective_rows=np.zeros(B, bool), cooperative_rows=batch.flag("cooperative")),
        engine.stage(stepsize.step_sizes, groups=step_groups),
        engine.stage(weights.fixed_weights, a=a, c=c),
        engine.stage(diffusion.diffuse, form=data.form, delta=None, nu=column(batch.params["nu"]),
                     groups=batch.groups(lambda a: (a.order, a.combine_mode(rule))), trim=cfg.strategy.trim),
    )
    everyone = np.ones((B, nets[0].N), bool)

    def metrics(ns):
        fl, reach = ns["faults"], ns["reachable"]
        counted = fl.counted()
        alive = everyone if fl.alive is None else fl.alive
        msd = estimate_msd(ns["w"], ns["w_o"], counted)
        out = {"msd": msd, "live_fraction": alive.mean(axis=1),
               "component": largest_component(*reach.csr(), alive, reach.symmetric)}
        if counted is not None:
            out[DEFINED] = counted.any(axis=1)
        return out

    return engine.Composition(stages, metrics, ("msd",), observers=(errors,), divergence=cfg.simulation.divergence_factor)


def _per_point(batch: Batch, values) -> np.ndarray:
    """One array per point (e.g. w° (M,) or mu (N,)) -> per row (B, ...)."""
    return batch.tile_points([np.broadcast_to(np.asarray(v, float), (batch.runs,) + np.shape(v)) for v in values])


def fixed_matrices(nets, batch: Batch):
    """(a, c): the per-row (self, neighbour) weights of each point's A and C on the graph's table;
    A = C = I on the rows of non-cooperative strategies."""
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
    """w_{k,-1} = 0, mu = the per-node steps, the fixed graph, w° and (without a fault stage) nothing failing."""
    B, N, M = batch.size, nets[0].N, cfg.data.taps
    memory = adaptive_memory(B, N, "strategy.combination") if any_adaptive(batch.algorithms, cfg.strategy.combination) else None
    w_o = np.ascontiguousarray(_per_point(batch, [n.w_o for n in nets]))
    return {"w": np.zeros((B, N, M)), "mu": batch.params["mu"].copy(), "sig2": None, "x": None, "v": None,
            "vg": None, "links": table_of(nets[0].adjacency, B), "memory": memory, "w_o": w_o, "v_o": np.zeros_like(w_o),
            "rank_var": None, "e2": None, "faults": faults.NOTHING_FAILS, "rows": rows}


# ----------------------------------------------------------------------------------------------
# the front doors

EXAMPLE = "diffswarm.presets.static()"

#: per-run curves of a static network
STATIC_METRICS = ("msd", "live_fraction", "component")
STATIC_DOCS = {"msd": "network MSD (1/n) sum_k ||w°(i) - w_{k,i}||^2 over the n live honest nodes, run average",
               "live_fraction": "fraction of the nodes alive",
               "component": "largest connected component of the live nodes (over the links up), as a fraction of them"}

#: fields that points of one static batch may set each on its own (per-row or per-point arrays)
STATIC_PER_POINT = ("strategy.mu", "strategy.combination", "strategy.data_sharing", "data.sigma_u2", "data.sigma_v2",
                    "data.w_o", "data.w_o_after")


def simulate_static(cfg=None, strategies=None, runs=None, iterations=None, seed=None, base_dir: Path | None = None,
                    keep_runs: bool = False, progress: bool = False, chunk_runs: int | None = None,
                    raise_on_divergence: bool = True, inputs=(), A=None, C=None, threads=None, stages=None) -> xr.Dataset:
    """Simulate a static network for each strategy; return MSD curves with theory where it applies.

    Variables: ``msd``, ``msd_db``, ``msd_se`` over (strategy, iteration); ``msd_theory`` (tier 3,
    exact, Gaussian/sphere; tier 2 for the identity regressor); ``msd_steady`` (simulated, averaged
    over the last ``steady_fraction`` of iterations, with ``msd_steady_se``), ``msd_steady_theory``
    (exact), ``msd_steady_first_order`` and ``msd_steady_lyapunov`` per strategy; ``w_error`` and
    ``w_error_se``; ``A``, ``C`` (node_l, node_k) and ``adjacency``. Theory is NaN for the adaptive
    combination rule. Overrides, ``inputs`` and divergence as in :func:`diffswarm.simulate`.
    ``A`` and ``C`` (N x N, on the graph's links and the diagonal, non-negative; A's columns sum to
    one, C's rows or columns) replace the matrices of ``strategy.combination`` and
    ``strategy.data_sharing``, e.g. ``C = A.T``; the theory then uses them too. ``threads`` as in
    :func:`diffswarm.simulate`.
    """
    cfg = overrides.scenario(cfg, StaticConfig, EXAMPLE)
    return one_point(lambda: simulate_static_batch([cfg], strategies, runs, iterations, seed, base_dir, keep_runs, progress,
                                                   chunk_runs, True, inputs, A, C, threads, stages), raise_on_divergence)


def simulate_static_batch(points, strategies=None, runs=None, iterations=None, seed=None, base_dir: Path | None = None,
                          keep_runs: bool = False, progress: bool = False, chunk_runs: int | None = None,
                          raise_on_divergence: bool = True, inputs=(), A=None, C=None, threads=None, stages=None) -> xr.Dataset:
    """Several static scenarios (points) on one batch: the same graph, data model, strategies and
    simulation, each with its own steps, noise and regressor variances, weights and w°
    (:data:`STATIC_PER_POINT`). The Dataset gains a ``point`` dimension; row (p, a, r) equals point
    p simulated alone, bit for bit."""
    cfgs, run_ids = overrides.apply_all(points, StaticConfig, EXAMPLE, runs=runs, iterations=iterations, seed=seed,
                                        algorithms=strategies, algorithms_field="strategy.names")
    overrides.flags("simulate_static", keep_runs=keep_runs, progress=progress, raise_on_divergence=raise_on_divergence)
    inputs = overrides.stages("simulate_static", inputs)
    chunk_runs = overrides.chunk(chunk_runs)
    threads = None if threads is None else threads_setting.parse(threads)
    base = overrides.base_dir("simulate_static", base_dir)
    if cfgs[0].graph.kind == "geometric":  # before the graph is drawn (an adjacency is already in memory)
        budget.check(*memory_needed(cfgs[0], cfgs[0].graph.nodes, len(cfgs), len(run_ids), keep_runs))
    nets = [resolve(c, base) for c in cfgs]
    if cfgs[0].graph.kind != "geometric":
        budget.check(*memory_needed(cfgs[0], nets[0].N, len(cfgs), len(run_ids), keep_runs))
    if A is not None or C is not None:
        nets = [dataclasses.replace(n, A=n.A if A is None else custom_weights("A", A, n.adjacency, columns_only=True),
                                    C=n.C if C is None else custom_weights("C", C, n.adjacency, columns_only=False))
                for n in nets]
        if cfgs[0].strategy.combination == ADAPTIVE_RULE and A is not None:
            raise ConfigError("A", "the adaptive combination rule learns A; give A only with a fixed rule")
    cfg = cfgs[0]
    _same_batch(cfgs, nets)
    names = list(cfg.strategy.names)
    algs = tuple(ALGORITHMS[s] for s in names)
    check_combinations(algs, cfg.strategy.combination, "strategy.combination")
    P, S, R, T, N, M = len(cfgs), len(algs), len(run_ids), cfg.simulation.iterations, nets[0].N, cfg.data.taps
    reg = cfg.data.regressors
    if cfg.simulation.theory:  # refuse an unstable configuration before simulating, where the theory describes it
        for c, net in zip(cfgs, nets):
            for alg in algs:
                if alg.theory_gap(c.strategy.combination) is None:
                    A_s, C_s, mu_s = _matrices(net, alg)
                    if reg == "identity":
                        theory.error_recursion_radius(A_s, C_s, mu_s, theory.isotropic(np.ones(N), M), order=alg.order)
                    else:
                        theory.check_stability(A_s, C_s, mu_s, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, regressor=reg,
                                               order=alg.order)
    curves = Curves(STATIC_METRICS, P, S, R, T)
    err_sum, err_sq, counted = np.zeros((P * S, T, N, M)), np.zeros((P * S, T, N, M)), np.zeros(T)
    K = max(1, int(nets[0].adjacency.sum(axis=1).max()))  # slots per node, at most
    chunk = chunk_runs or int(max(1, min(R, 8_000_000 // max(1, P * S * N * K * M))))

    def build(ids, start):
        Rc = len(ids)
        batch = Batch(P, algs, Rc, row_values(cfgs, S * Rc))
        batch.params["mu"] = _per_point(batch, [n.mu for n in nets])  # per node: a tuple field, not a row field
        data = sensing.Regression(reg, _per_point(batch, [n.sigma_u2 for n in nets]), _per_point(batch, [n.sigma_v2 for n in nets]))
        gens = run_generators(cfg.simulation.seed, ids)
        noise = NoiseStream(gens, (N, M + 1), T)
        groups = [slice(g * Rc, (g + 1) * Rc) for g in range(P * S)]  # the rows of each (point, strategy)

        def errors(ns, i):  # run sums of w~ and w~^2 per point and strategy, for the mean recursion (order-fixed)
            err = np.where(ns["diverged"][:, None, None], np.nan, ns["w_o"][:, None, :] - ns["w"])
            for g, rows in enumerate(groups):
                accumulate_rows(err_sum[g, i], err[rows], False)
                accumulate_rows(err_sq[g, i], err[rows], True)
            counted[i] += Rc

        comp = composition(cfg, nets, batch, data, errors, inputs)
        ns = initial_state(cfg, nets, batch, batch.rows(ids, cfg.simulation.seed))
        return comp, ns, lambda: batch.tile(noise.next()), lambda b: batch.label(b, run_ids=ids)

    bar = progress_bar.bar(T * -(-R // chunk), "diffswarm static", progress)
    try:
        with threads_setting.use(threads):
            diverged = engine.run_chunks(run_ids, chunk, build, T, curves, P, S, bar, stages)
    finally:
        bar.close()
    with np.errstate(invalid="ignore", divide="ignore"):
        n = counted[None, :, None, None]
        err_mean, err_sq_mean = (err_sum / n).reshape(P, S, T, N, M), (err_sq / n).reshape(P, S, T, N, M)
    parts = [_dataset(c, net, names, {k: v[p] for k, v in curves.values.items()}, keep_runs, err_mean[p], err_sq_mean[p],
                      run_ids, curves.diverged_at[p], theory_applies=not inputs and not _faulty(c)) for p, (c, net) in enumerate(zip(cfgs, nets))]
    ds = xr.concat(parts, dim="point", combine_attrs="override") if P > 1 else parts[0].expand_dims("point")
    ds = describe(ds.assign_coords(point=np.arange(P)), "static")
    if P > 1:
        ds.attrs["points"] = "\n# ---- next point ----\n".join(c.to_toml() for c in cfgs)
    if inputs:
        ds.attrs["inputs"] = "; ".join(st.name for st in inputs)
    if A is not None or C is not None:
        ds.attrs["weights"] = "A and C given by the caller (the variables A and C), not by strategy.combination / data_sharing"
    if diverged is not None:
        diverged = SimulationDiverged(f"static network: {diverged}", iteration=diverged.iteration)
        ds.attrs["diverged_at_iteration"] = diverged.iteration
        ds.attrs["diverged"] = str(diverged)
        diverged.partial = ds
        if raise_on_divergence:
            raise diverged
    return ds


def memory_needed(cfg: StaticConfig, N: int, P: int, R: int, keep_runs: bool = False):
    """({part: bytes}, {part: field}) of a static request: the graph's N x N arrays per point, the
    run sums of w~ per (point, strategy, iteration, node, tap), the curves, the state of one chunk,
    and the exact theory's (N M)^2 second-moment matrices."""
    S, M, T = len(cfg.strategy.names), cfg.data.taps, cfg.simulation.iterations
    parts = {"graph": 8 * P * N * N * 8, "error sums": 4 * P * S * T * N * M * 8,
             "curves": (2 if keep_runs else 1) * 4 * P * S * R * T * 8,
             "state": 20 * P * S * min(R, 64) * N * M * 8}
    if cfg.simulation.theory:  # one point and one strategy at a time; the dense operator below N M = 24
        parts["theory"] = 12 * (N * M) ** 2 * 8 + (8 * (N * M) ** 4 if N * M <= 24 else 0)
    fields = {"graph": "graph.nodes", "error sums": "simulation.iterations", "curves": "simulation.runs",
              "state": "graph.nodes", "theory": "simulation.theory"}
    return parts, fields


def custom_weights(name: str, W, adjacency, columns_only: bool) -> np.ndarray:
    """A caller's combination matrix, checked against the graph (ValueError / TypeError naming it)."""
    try:
        W = np.asarray(W, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"simulate_static: {name} must be an N x N array of numbers, got {type(W).__name__}") from None
    N = adjacency.shape[0]
    if W.shape != (N, N):
        raise ValueError(f"simulate_static: {name} must be {N} x {N} (the graph's nodes), got shape {W.shape}")
    if not np.isfinite(W).all() or (W < 0).any():
        raise ValueError(f"simulate_static: {name} must be finite and non-negative")
    off = (W != 0) & ~(adjacency.astype(bool) | np.eye(N, dtype=bool))
    if off.any():
        l, k = np.argwhere(off)[0]
        raise ValueError(f"simulate_static: {name}[{l}, {k}] = {W[l, k]:g}, but nodes {l} and {k} are not linked")
    cols = np.allclose(W.sum(axis=0), 1, atol=1e-12)
    rows = np.allclose(W.sum(axis=1), 1, atol=1e-12)
    if not cols and (columns_only or not rows):
        raise ValueError(f"simulate_static: {name}'s columns must each sum to 1" + ("" if columns_only else " (or its rows)"))
    return W


def _same_batch(cfgs, nets):
    """Points of one static batch share the graph and everything but :data:`STATIC_PER_POINT`."""
    check_batchable(cfgs, ignore=STATIC_PER_POINT + ("graph",), allowed=", ".join(STATIC_PER_POINT))
    for p, (c, net) in enumerate(zip(cfgs[1:], nets[1:]), 1):
        if not np.array_equal(net.adjacency, nets[0].adjacency):  # the graph itself, however it was given
            raise ConfigError("graph", f"point {p} has another graph than point 0: points of one batch share the graph")
        if (c.strategy.combination == ADAPTIVE_RULE) != (cfgs[0].strategy.combination == ADAPTIVE_RULE):
            raise ConfigError("strategy.combination", "the adaptive rule and fixed rules cannot share a batch")


def _faulty(cfg) -> bool:
    """Does the scenario fail nodes or links, corrupt data or have adversaries?"""
    return cfg.faults.active or cfg.adversaries.active


def _matrices(net, alg):
    """(A, C, mu) under which the theory describes algorithm ``alg`` with its order (A = C = I
    for a non-cooperative one; the order's declaration maps them further, e.g. to the fusion centre)."""
    if not alg.cooperative:
        return np.eye(net.N), np.eye(net.N), net.mu
    return net.A, net.C, net.mu


def theory_gaps(cfg, names, theory_applies=True) -> dict:
    """{algorithm: why the theory is not computed for it} (an empty dict: computed for every one)."""
    if not cfg.simulation.theory:
        return {n: "simulation.theory is false" for n in names}
    if not theory_applies:
        return {n: "the theory assumes the scenario's w° and no faults or adversaries" for n in names}
    gaps = {n: ALGORITHMS[n].theory_gap(cfg.strategy.combination) for n in names}
    return {n: g for n, g in gaps.items() if g is not None}


def _theory(cfg, net, s):
    """(transient, steady exact, steady first order, steady Lyapunov) for algorithm s."""
    M, T, reg = cfg.data.taps, cfg.simulation.iterations, cfg.data.regressors
    alg = ALGORITHMS[s]
    A, C, mu = _matrices(net, alg)
    order = alg.order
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
        return ly.transient, ly.network, first, ly.network
    ex = theory.exact_msd(A, C, mu, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, regressor=reg, order=order, iterations=T,
                          w_o=net.w_o, change=change, Q=Q)
    ly = theory.lyapunov_msd(A, C, mu, R_u, sigma_v2=net.sigma_v2, order=order, Q=Q)
    return ex.transient, ex.network, first, ly.network


def _dataset(cfg, net, names, values, keep_runs, err_mean, err_sq_mean, run_ids, diverged_at, theory_applies=True):
    msd = values["msd"]
    R, T = msd.shape[1:]
    tail = slice(int(T * (1 - cfg.simulation.steady_fraction)), T)
    per_run_tail = run_mean(msd[:, :, tail], axis=2)  # NaN (quietly) for a run that diverged before the tail
    steady_se = run_se(per_run_tail, axis=1)
    gaps = theory_gaps(cfg, names, theory_applies)
    none = (np.full(T, np.nan), np.nan, np.nan, np.nan)
    th = [none if s in gaps else _theory(cfg, net, s) for s in names]
    N = net.N
    data = curve_variables(values, STATIC_DOCS, ("strategy", "run", "iteration"), keep_runs)
    data.update({
        "msd_steady": (("strategy",), per_run_tail.mean(axis=1), {"long_name": f"simulated steady state: mean of the last {cfg.simulation.steady_fraction:g} of the iterations"}),
        "msd_steady_se": (("strategy",), steady_se, {"long_name": "standard error over runs (per-run time averages)"}),
        "w_error": (("strategy", "iteration", "node", "tap"), err_mean, {"long_name": "run mean of w° - w_{k,i}"}),
        "w_error_se": (("strategy", "iteration", "node", "tap"),
                       np.sqrt(np.maximum(err_sq_mean - err_mean**2, 0) / max(R - 1, 1)), {"long_name": "its standard error"}),
        "A": (("node_l", "node_k"), net.A), "C": (("node_l", "node_k"), net.C),
        "adjacency": (("node_l", "node_k"), net.adjacency.astype(np.int8)),
        "diverged_at": (("strategy", "run"), diverged_at, {"long_name": "iteration at which the run diverged (-1: it did not)"}),
    })
    if len(gaps) < len(names):  # theory variables only where the theory describes some algorithm (NaN for the others)
        data.update({
            "msd_theory": (("strategy", "iteration"), np.array([t[0] for t in th]), {"long_name": "exact theory (tier 3; tier 2 in the q-form)"}),
            "msd_steady_theory": (("strategy",), np.array([t[1] for t in th]), {"long_name": "exact steady state"}),
            "msd_steady_first_order": (("strategy",), np.array([t[2] for t in th]), {"long_name": "tier 1 (small mu)"}),
            "msd_steady_lyapunov": (("strategy",), np.array([t[3] for t in th]), {"long_name": "tier 2 (mean-regressor Lyapunov)"}),
        })
    attrs = attributes("diffswarm static network", cfg, cfg.simulation.seed, R)
    if gaps:
        attrs["theory_not_computed"] = "; ".join(f"{n}: {why}" for n, why in gaps.items())
    return xr.Dataset(data, coords={"strategy": names, "iteration": np.arange(T), "run": np.asarray(run_ids, np.int64),
                                    "node": np.arange(N), "tap": np.arange(cfg.data.taps),
                                    "node_l": np.arange(N), "node_k": np.arange(N)}, attrs=attrs)


# ----------------------------------------------------------------------------------------------
# tracking a random walk: MSD against the step size


def tracking_sweep(cfg: StaticConfig, factors=(0.25, 0.5, 1.0, 2.0, 4.0), grid: int = 25, base_dir: Path | None = None,
                   progress: bool = False) -> xr.Dataset:
    """Steady-state tracking MSD against a common step mu, for a scenario with a random walk of w°
    (data.q2 > 0): simulated at mu = factor x the step that minimises ATC's exact tracking MSD
    (one batch, one point per step), and the exact theory on a log grid, with each strategy's own
    optimal step (:func:`diffswarm.theory.optimal_tracking_step`). Steps at or past the
    mean-square stability edge are left out."""
    cfg = overrides.scenario(cfg, StaticConfig, EXAMPLE)
    q2 = cfg.data.q2
    if q2 <= 0:
        raise ConfigError("data.q2", f"a tracking sweep needs a random walk of w° (data.q2 > 0), got {q2:g}")
    net = resolve(cfg, base_dir)
    M, reg = cfg.data.taps, cfg.data.regressors
    names = [s for s in cfg.strategy.names if s not in theory_gaps(cfg, [s]) and not ALGORITHMS[s].fusion_centre]
    if not names:
        raise ConfigError("strategy.names", "a tracking sweep needs an algorithm that the theory describes (fixed step and "
                          "weights, an order with an error recursion) and no fusion centre")
    opts = {}
    for s in names:
        A, C, _ = _matrices(net, ALGORITHMS[s])
        opts[s] = theory.optimal_tracking_step(A, C, sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M, regressor=reg if reg != "identity" else "gaussian",
                                               order=ALGORITHMS[s].order, Q=q2, tier="exact" if reg != "identity" else "lyapunov")
    ref = opts["atc"] if "atc" in opts else opts[names[0]]
    edge = min(o.mu_edge for o in opts.values())
    mus = [f * ref.mu for f in factors if f * ref.mu < 0.9 * edge]
    points = [cfg.replace(**{"strategy.mu": [float(mu)], "strategy.names": names}) for mu in mus]
    ds = simulate_static_batch(points, base_dir=base_dir, progress=progress)
    lo, hi = min(mus) / 2, min(max(mus) * 2, 0.95 * edge)
    mu_grid = np.geomspace(lo, hi, grid)
    curve = np.full((len(names), grid), np.nan)
    for j, s in enumerate(names):
        A, C, _ = _matrices(net, ALGORITHMS[s])
        order = ALGORITHMS[s].order
        for g, mu in enumerate(mu_grid):
            if reg == "identity":
                curve[j, g] = theory.lyapunov_msd(A, C, np.full(net.N, mu), theory.isotropic(net.sigma_u2, M), sigma_v2=net.sigma_v2,
                                                  order=order, Q=q2).network
            else:
                curve[j, g] = theory.exact_msd(A, C, np.full(net.N, mu), sigma_v2=net.sigma_v2, sigma_u2=net.sigma_u2, M=M,
                                               regressor=reg, order=order, Q=q2).network
    out = xr.Dataset(
        {"msd_steady": (("strategy", "mu"), ds.msd_steady.values.T, {"long_name": "simulated steady-state tracking MSD"}),
         "msd_steady_se": (("strategy", "mu"), ds.msd_steady_se.values.T, {"long_name": "its standard error over runs"}),
         "msd_steady_theory": (("strategy", "mu"), ds.msd_steady_theory.values.T, {"long_name": "exact theory at the simulated steps"}),
         "msd_theory_grid": (("strategy", "mu_grid"), curve, {"long_name": "exact theory on a log grid of steps"}),
         "mu_opt": (("strategy",), np.array([opts[s].mu for s in names]), {"long_name": "the step minimising the tracking MSD"}),
         "msd_opt": (("strategy",), np.array([opts[s].msd for s in names]), {"long_name": "the minimal tracking MSD"}),
         "mu_edge": (("strategy",), np.array([opts[s].mu_edge for s in names]), {"long_name": "mean-square stability edge"})},
        coords={"strategy": names, "mu": np.array(mus), "mu_grid": mu_grid},
        attrs={**ds.attrs, "q2": float(q2), "title": "diffswarm static network: tracking MSD against the step size"})
    return describe(out, "static")
