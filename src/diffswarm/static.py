"""Static diffusion networks (model.md sections 3, 4): N nodes on a fixed graph estimating w°.

Data d_k(i) = u_{k,i} w° + v_k(i) with M taps; regressors iid Gaussian (R_u = sigma_{u,k}^2 I),
uniform on the unit sphere, or the identity (q-form: q_k = w° + eta_k, Cov eta = sigma_{v,k}^2 I);
per-node noise variances and step sizes; an optional jump of w° at a given iteration (tracking).

Strategies, batched over Monte Carlo runs with the stages of the mobile engine:
- ``noncooperative``: psi_k = w_k + mu_k u_k^T (d_k - u_k w_k), no combination;
- ``atc``: psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k), then w_k = sum_l a_lk psi_l;
- ``cta``: phi_k = sum_l a_lk w_l, then w_k = phi_k + mu_k sum_l c_lk u_l^T (d_l - u_l phi_k);
- ``centralized``: w <- w + (mu-bar/N) sum_l u_l^T (d_l - u_l w), the reference (A = I, C = 11^T/N).

Run j draws from child j of SeedSequence(seed): per iteration N x (M + 1) standard normals (the
regressors, then the noise), shared by every strategy (common random numbers).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np
import xarray as xr

from . import theory
from ._version import __version__
from .config import Bool, Choice, Int, ListOf, Real, Scenario, Section, Text, param
from .engine import NoiseStream, run_generators, run_mean, run_se
from .errors import ConfigError, SimulationDiverged
from .network.diffusion import adapt_identity, adapt_lms, combine
from .network.neighbors import Table
from .network.vec import dot, norm, sq_norm
from .network.weights import COMBINATION_RULES, as_matrix, combination_weights

STRATEGIES = ("noncooperative", "atc", "cta", "centralized")
ADAPTIVE_RULE = "adaptive_relative_variance"


@dataclass(frozen=True)
class GraphSection(Section):
    name: ClassVar[str] = "graph"
    doc: ClassVar[str] = "The fixed graph: a connected random geometric graph from a seed, or your adjacency matrix."
    kind: str = param("geometric", Choice(("geometric", "adjacency")), "'geometric': nodes uniform in the unit square, linked within radius; 'adjacency': given below")
    nodes: int = param(10, Int(1), "N (kind 'geometric')")
    radius: float = param(0.5, Real(0, lo_open=True), "link radius in the unit square (kind 'geometric')")
    seed: int = param(1, Int(0), "graph seed; redrawn (seed, attempt) until connected")
    adjacency: tuple = param([], ListOf(ListOf(Real())), "inline N x N 0/1 matrix (kind 'adjacency'), symmetric")
    adjacency_file: str = param("", Text(), ".npy or .csv file with the N x N matrix (kind 'adjacency'); relative to the config file")


@dataclass(frozen=True)
class DataSection(Section):
    name: ClassVar[str] = "data"
    doc: ClassVar[str] = "Regression data d_k(i) = u_{k,i} w° + v_k(i) (model.md 3.0)."
    taps: int = param(2, Int(1), "M, the length of w°")
    regressors: str = param("gaussian", Choice(("gaussian", "sphere", "identity")), "'gaussian' (R = sigma_u^2 I), 'sphere' (unit norm, R = I/M) or 'identity' (q-form)")
    sigma_u2: tuple = param([1.0], ListOf(Real(0, lo_open=True), min_len=1), "sigma_{u,k}^2: one value or one per node (gaussian)")
    sigma_v2: tuple = param([0.1], ListOf(Real(0), min_len=1), "sigma_{v,k}^2: one value or one per node")
    w_o: tuple = param([], ListOf(Real()), "w°; [] means all ones / sqrt(M)")
    change_at: int = param(-1, Int(-1), "iteration at which w° jumps to w_o_after (-1: never)")
    w_o_after: tuple = param([], ListOf(Real()), "w° after the jump; [] means -w°")


@dataclass(frozen=True)
class StrategySection(Section):
    name: ClassVar[str] = "strategy"
    doc: ClassVar[str] = "Strategies and their weights (model.md 3.3, 4)."
    names: tuple = param(list(STRATEGIES), ListOf(Choice(STRATEGIES), min_len=1), "any of " + ", ".join(STRATEGIES))
    mu: tuple = param([0.01], ListOf(Real(0, lo_open=True), min_len=1), "step sizes mu_k: one value or one per node")
    combination: str = param("metropolis", Choice(tuple(COMBINATION_RULES) + (ADAPTIVE_RULE,)), "A's rule")
    data_sharing: str = param("none", Choice(("none",) + tuple(COMBINATION_RULES)), "C: 'none' (C = I) or a rule for C")
    nu: float = param(0.1, Real(0, 1, lo_open=True), "nu, the forgetting factor of the adaptive relative-variance rule")


@dataclass(frozen=True)
class StaticSimulationSection(Section):
    name: ClassVar[str] = "simulation"
    doc: ClassVar[str] = "What to run."
    runs: int = param(50, Int(1), "Monte Carlo runs (run j uses child j of SeedSequence(seed))")
    iterations: int = param(2000, Int(1), "iterations i = 0 .. T-1")
    seed: int = param(1, Int(0), "root seed of the data")
    steady_fraction: float = param(0.25, Real(0, 1, lo_open=True), "the simulated steady state averages the last fraction of the iterations")
    theory: bool = param(True, Bool(), "compute the theory curves where they apply")


@dataclass(frozen=True)
class StaticConfig(Scenario):
    """A static-network scenario (``diffswarm static``)."""

    graph: GraphSection = field(default_factory=GraphSection)
    data: DataSection = field(default_factory=DataSection)
    strategy: StrategySection = field(default_factory=StrategySection)
    simulation: StaticSimulationSection = field(default_factory=StaticSimulationSection)


# ----------------------------------------------------------------------------------------------
# graphs


def random_geometric_graph(N: int, radius: float, seed: int, attempts: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """(adjacency, positions) of a connected random geometric graph: nodes uniform in [0, 1]^2,
    linked when within ``radius``; attempt a draws from SeedSequence(seed, spawn_key=(a,))."""
    for a in range(attempts):
        x = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(a,))).random((N, 2))
        adj = np.linalg.norm(x[:, None] - x[None], axis=-1) <= radius
        np.fill_diagonal(adj, False)
        if connected(adj):
            return adj, x
    raise ConfigError("graph.radius", f"no connected graph of {N} nodes with radius {radius:g} in {attempts} attempts; use a larger radius")


def connected(adj: np.ndarray) -> bool:
    N = adj.shape[0]
    seen = np.zeros(N, bool)
    seen[0] = True
    frontier = [0]
    while frontier:
        k = frontier.pop()
        for l in np.flatnonzero(adj[k] & ~seen):
            seen[l] = True
            frontier.append(l)
    return bool(seen.all())


def load_adjacency(cfg, base_dir: Path | None = None) -> np.ndarray:
    g = cfg.graph
    if g.adjacency_file:
        p = Path(g.adjacency_file)
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        try:
            adj = np.load(p) if p.suffix == ".npy" else np.loadtxt(p, delimiter=",")
        except (OSError, ValueError) as exc:
            raise ConfigError("graph.adjacency_file", f"cannot read {p}: {exc}") from None
        where = "graph.adjacency_file"
    elif g.adjacency:
        try:
            adj = np.array(g.adjacency, float)
        except ValueError:
            raise ConfigError("graph.adjacency", "rows must all have the same length") from None
        where = "graph.adjacency"
    else:
        raise ConfigError("graph.adjacency", "kind 'adjacency' needs graph.adjacency or graph.adjacency_file")
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1]:
        raise ConfigError(where, f"must be a square matrix, got shape {adj.shape}")
    if not np.all((adj == 0) | (adj == 1)):
        raise ConfigError(where, "entries must be 0 or 1")
    if not np.array_equal(adj, adj.T):
        raise ConfigError(where, "must be symmetric (an undirected graph)")
    adj = adj.astype(bool)
    np.fill_diagonal(adj, False)
    if not connected(adj):
        raise ConfigError(where, "the graph is not connected")
    return adj


def table_of(adj: np.ndarray, R: int = 1) -> Table:
    """The neighbour table (index order) of an adjacency matrix, repeated for R runs."""
    N = adj.shape[0]
    K = int(adj.sum(1).max()) if N > 1 else 0
    idx = np.repeat(np.arange(N)[:, None], K, axis=1)
    valid = np.zeros((N, K), bool)
    for k in range(N):
        nb = np.flatnonzero(adj[k])
        idx[k, :nb.size], valid[k, :nb.size] = nb, True
    return Table(np.ascontiguousarray(np.broadcast_to(idx, (R, N, K))), np.ascontiguousarray(np.broadcast_to(valid, (R, N, K))))


# ----------------------------------------------------------------------------------------------
# the scenario, resolved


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


def resolve(cfg, base_dir: Path | None = None) -> Network:
    g, dat, st = cfg.graph, cfg.data, cfg.strategy
    adj = random_geometric_graph(g.nodes, g.radius, g.seed)[0] if g.kind == "geometric" else load_adjacency(cfg, base_dir)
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
    if dat.change_at >= cfg.simulation.iterations:
        raise ConfigError("data.change_at", f"must be < simulation.iterations ({cfg.simulation.iterations}), got {dat.change_at}")
    table = table_of(adj)
    su = theory.regressor_variances(su, M, dat.regressors)
    var = (mu**2 * sv * su * M)[None]  # gamma_l^2 = mu_l^2 sigma_l^2 Tr R_l
    rule = st.combination if st.combination != ADAPTIVE_RULE else "uniform"  # the adaptive rule starts uniform
    A = as_matrix(*combination_weights(rule, table, var), table)
    C = np.eye(N) if st.data_sharing == "none" else as_matrix(*combination_weights(st.data_sharing, table, var), table)
    return Network(adj, A, C, mu, su, sv, w_o, after)


# ----------------------------------------------------------------------------------------------
# simulation


def _weights_of(Mx: np.ndarray, table: Table):
    """(self, neighbour) weights of a dense matrix on a table: column k of Mx is node k's weights."""
    R, N, K = table.shape
    k = np.arange(N)[:, None]
    a_nbr = np.where(table.valid[0], Mx[table.idx[0], k], 0.0)
    return np.broadcast_to(np.diag(Mx), (R, N)).copy(), np.broadcast_to(a_nbr, (R, N, K)).copy()


def simulate_static(cfg=None, strategies=None, runs=None, iterations=None, seed=None, base_dir: Path | None = None,
                    keep_runs: bool = False, progress: bool = False) -> xr.Dataset:
    """Simulate a static network for each strategy; return MSD curves with theory where it applies.

    Variables: ``msd``, ``msd_db``, ``msd_se`` over (strategy, iteration); ``msd_theory`` (tier 3,
    exact, Gaussian/sphere; tier 2 for the identity regressor); ``msd_steady`` (simulated, averaged
    over the last ``steady_fraction`` of iterations, with ``msd_steady_se``), ``msd_steady_theory``
    (exact), ``msd_steady_first_order`` and ``msd_steady_lyapunov`` per strategy; ``A``, ``C``
    (node_l, node_k) and ``adjacency``. Theory is NaN for the adaptive combination rule.
    """
    cfg = cfg if cfg is not None else StaticConfig()
    changes = {}
    if strategies is not None:
        changes["strategy.names"] = list(strategies)
    for key, val in (("runs", runs), ("iterations", iterations), ("seed", seed)):
        if val is not None:
            changes[f"simulation.{key}"] = val
    if changes:
        cfg = cfg.replace(**changes)
    net = resolve(cfg, base_dir)
    names = list(cfg.strategy.names)
    R, T, N, M = cfg.simulation.runs, cfg.simulation.iterations, net.N, cfg.data.taps
    reg = cfg.data.regressors
    adaptive = cfg.strategy.combination == ADAPTIVE_RULE
    tables = table_of(net.adjacency, R)
    a_self, a_nbr = _weights_of(net.A, tables)
    c_self, c_nbr = _weights_of(net.C, tables)
    noco = Table.empty(R, N)
    ones, zeros0 = np.ones((R, N)), np.zeros((R, N, 0))
    mu = np.broadcast_to(net.mu, (R, N)).copy()
    if not adaptive:  # refuse an unstable configuration before simulating
        for s in names:
            A_s, C_s, mu_s, strat = _matrices(net, s)
            if reg == "identity":
                theory.error_recursion_radius(A_s, C_s, mu_s, theory.isotropic(np.ones(N), M), strat)
            else:
                theory.check_stability(A_s, C_s, mu_s, net.sigma_v2, net.sigma_u2, M, reg, strat)
    gens = run_generators(cfg.simulation.seed, range(R))
    noise = NoiseStream(gens, (N, M + 1), T)
    w = {s: np.zeros((R, N, M)) for s in names}
    gamma2 = np.zeros((R, N, tables.shape[2] + 1))  # adaptive rule: gamma^2_{lk}, self in slot 0
    msd = np.full((len(names), R, T), np.nan)
    err_sum = np.zeros((len(names), T, N, M))  # run sums of w~ and w~^2, for the mean recursion check
    err_sq = np.zeros((len(names), T, N, M))
    sqrt_sv = np.sqrt(net.sigma_v2)
    w_o = net.w_o
    diverged = None
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=T, desc="diffswarm static", unit="it", delay=1.0, leave=False)
    for i in range(T):
        if bar is not None:
            bar.update(1)
        if i == cfg.data.change_at:
            w_o = net.w_o_after
        data = _observe(reg, noise.next(), w_o, net, sqrt_sv, M)
        for j, s in enumerate(names):
            if s == "noncooperative":
                w[s] = _adapt(reg, w[s], data, noco, ones, zeros0, mu)
            elif s == "centralized":
                wc = w[s][:, :1]  # every node holds the same estimate: keep one
                if reg == "identity":
                    grad = (data[0] - wc).mean(axis=1, keepdims=True)
                else:
                    u, d = data
                    e = d - dot(u, wc)
                    grad = (e[..., None] * u).mean(axis=1, keepdims=True)
                w[s] = np.broadcast_to(wc + net.mu.mean() * grad, (R, N, M)).copy()
            elif s == "atc":
                psi = _adapt(reg, w[s], data, tables, c_self, c_nbr, mu)
                if adaptive:
                    a_self, a_nbr = _adaptive_weights(gamma2, psi, w[s], tables, cfg.strategy.nu, i)
                w[s] = combine(psi, tables, a_self, a_nbr)
            else:  # cta
                phi = combine(w[s], tables, a_self, a_nbr)
                w[s] = _adapt(reg, phi, data, tables, c_self, c_nbr, mu)
            err = w_o - w[s]
            msd[j, :, i] = sq_norm(err).mean(axis=1)
            err_sum[j, i] = err.sum(axis=0)
            err_sq[j, i] = (err * err).sum(axis=0)
        if not np.isfinite(msd[:, :, i]).all():
            diverged = SimulationDiverged(f"static network: the estimate became non-finite at iteration {i}", iteration=i)
            msd[:, :, i] = np.nan
            break
    if bar is not None:
        bar.close()
    ds = _dataset(cfg, net, names, msd, keep_runs, err_sum / R, err_sq / R)
    if diverged is not None:
        ds.attrs["diverged_at_iteration"] = diverged.iteration
        diverged.partial = ds
        raise diverged
    return ds


def _observe(reg, z, w_o, net, sqrt_sv, M):
    """This iteration's data from the normals z (R, N, M + 1): (q,) in the q-form, else (u, d) with
    u Gaussian (scaled by sigma_u) or unit-sphere (normalised) and d = u w° + v."""
    if reg == "identity":
        return (w_o + sqrt_sv[None, :, None] * z[..., :M],)
    u = z[..., :M]
    if reg == "sphere":
        u = u / norm(u)[..., None]
    else:
        u = u * np.sqrt(net.sigma_u2)[None, :, None]
    return u, u @ w_o + sqrt_sv[None, :] * z[..., M]


def _adapt(reg, w, data, table, c_self, c_nbr, mu):
    """The adapt step of every strategy: identity regressor (q-form) or LMS over shared data."""
    if reg == "identity":
        return adapt_identity(w, data[0], table, c_self, c_nbr, mu)
    return adapt_lms(w, data[0], data[1], table, c_self, c_nbr, mu)


def _adaptive_weights(gamma2, psi, w_prev, table, nu, i):
    """Adaptive relative variance (model.md 4): gamma^2_lk <- (1 - nu) gamma^2_lk + nu ||psi_l - w_{k,i-1}||^2,
    a_lk = gamma_lk^-2 / sum_m gamma_mk^-2 (self included, slot 0)."""
    d_self = sq_norm(psi - w_prev)
    d_nbr = sq_norm(table.gather(psi) - w_prev[:, :, None, :])
    cur = np.concatenate([d_self[..., None], d_nbr], axis=-1)
    gamma2[...] = cur if i == 0 else (1 - nu) * gamma2 + nu * cur
    inv = 1.0 / np.maximum(gamma2, 1e-300)
    inv[..., 1:] = np.where(table.valid, inv[..., 1:], 0.0)
    inv /= inv.sum(-1, keepdims=True)
    return inv[..., 0].copy(), inv[..., 1:].copy()


def _matrices(net, s):
    """(A, C, mu, strategy) under which the theory describes strategy s."""
    N = net.N
    if s == "noncooperative":
        return np.eye(N), np.eye(N), net.mu, "atc"
    if s == "centralized":
        return np.eye(N), np.full((N, N), 1.0 / N), np.full(N, net.mu.mean()), "atc"
    return net.A, net.C, net.mu, s


def _theory(cfg, net, s):
    """(transient, steady exact, steady first order, steady Lyapunov) for strategy s, NaN where none applies."""
    M, T, reg = cfg.data.taps, cfg.simulation.iterations, cfg.data.regressors
    nan = (np.full(T, np.nan), np.nan, np.nan, np.nan)
    if cfg.strategy.combination == ADAPTIVE_RULE and s in ("atc", "cta"):
        return nan
    A, C, mu, strat = _matrices(net, s)
    change = (cfg.data.change_at, net.w_o_after) if cfg.data.change_at >= 0 else None
    first = theory.first_order_msd(A, C, mu, net.sigma_v2, net.sigma_u2, M)
    R = theory.isotropic(net.sigma_u2, M)
    if reg == "identity":  # the q-form: tier 2 is exact
        ly = theory.lyapunov_msd(A, C, mu, R, net.sigma_v2, strat, iterations=T, w_o=net.w_o, change=change)
        return ly.transient, ly.network, first, ly.network
    ex = theory.exact_msd(A, C, mu, net.sigma_v2, net.sigma_u2, M, reg, strat, iterations=T, w_o=net.w_o, change=change)
    ly = theory.lyapunov_msd(A, C, mu, R, net.sigma_v2, strat)
    return ex.transient, ex.network, first, ly.network


def _dataset(cfg, net, names, msd, keep_runs, err_mean, err_sq_mean):
    R, T = msd.shape[1:]
    tail = slice(int(T * (1 - cfg.simulation.steady_fraction)), T)
    mean = run_mean(msd, axis=1)
    per_run_tail = np.nanmean(msd[:, :, tail], axis=2)
    se = run_se(msd, axis=1)
    steady_se = run_se(per_run_tail, axis=1)
    th = [_theory(cfg, net, s) if cfg.simulation.theory else (np.full(T, np.nan), np.nan, np.nan, np.nan) for s in names]
    N = net.N
    data = {
        "msd": (("strategy", "iteration"), mean, {"long_name": "network MSD, run average"}),
        "msd_db": (("strategy", "iteration"), 10 * np.log10(mean), {"units": "dB"}),
        "msd_se": (("strategy", "iteration"), se, {"long_name": "standard error of msd"}),
        "msd_theory": (("strategy", "iteration"), np.array([t[0] for t in th]), {"long_name": "exact theory (tier 3; tier 2 in the q-form)"}),
        "msd_steady": (("strategy",), per_run_tail.mean(axis=1), {"long_name": f"simulated steady state: mean of the last {cfg.simulation.steady_fraction:g} of the iterations"}),
        "msd_steady_se": (("strategy",), steady_se, {"long_name": "standard error over runs (per-run time averages)"}),
        "msd_steady_theory": (("strategy",), np.array([t[1] for t in th]), {"long_name": "exact steady state"}),
        "msd_steady_first_order": (("strategy",), np.array([t[2] for t in th]), {"long_name": "tier 1 (small mu)"}),
        "msd_steady_lyapunov": (("strategy",), np.array([t[3] for t in th]), {"long_name": "tier 2 (mean-regressor Lyapunov)"}),
        "w_error": (("strategy", "iteration", "node", "tap"), err_mean, {"long_name": "run mean of w° - w_{k,i}"}),
        "w_error_se": (("strategy", "iteration", "node", "tap"),
                       np.sqrt(np.maximum(err_sq_mean - err_mean**2, 0) / max(R - 1, 1)), {"long_name": "its standard error"}),
        "A": (("node_l", "node_k"), net.A), "C": (("node_l", "node_k"), net.C),
        "adjacency": (("node_l", "node_k"), net.adjacency.astype(np.int8)),
    }
    if keep_runs:
        data["msd_run"] = (("strategy", "run", "iteration"), msd)
    return xr.Dataset(data, coords={"strategy": names, "iteration": np.arange(T), "run": np.arange(R), "node": np.arange(N),
                                    "tap": np.arange(cfg.data.taps),
                                    "node_l": np.arange(N), "node_k": np.arange(N)},
                      attrs={"title": "diffswarm static network", "config": cfg.to_toml(), "seed": int(cfg.simulation.seed),
                             "runs": R, "diffswarm_version": __version__})


def static_figure(ds, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for j, s in enumerate(ds.strategy.values):
        colour = f"C{j}"
        ax.plot(ds.iteration, ds.msd_db.sel(strategy=s), color=colour, lw=1.0, alpha=0.45, label=f"{s} (simulated)")
        th = ds.msd_theory.sel(strategy=s).values
        if np.isfinite(th).any():
            ax.plot(ds.iteration, 10 * np.log10(th), color="k", ls="--", lw=2.4, zorder=3)
            ax.plot(ds.iteration, 10 * np.log10(th), color=colour, ls="--", lw=1.4, zorder=4, label=f"{s} (theory)")
    ax.set_xlabel("iteration i")
    ax.set_ylabel("network MSD (dB)")
    ax.set_title(f"Static network: simulation (solid) and exact theory (dashed), {ds.attrs['runs']} runs", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def static_summary(ds) -> str:
    db = lambda x: f"{10 * np.log10(x):.2f}" if np.isfinite(x) and x > 0 else "n/a"  # noqa: E731
    lines = ["# diffswarm static network", "",
             f"{ds.attrs['runs']} runs x {ds.sizes['iteration']} iterations, N = {ds.sizes['node_k']}, seed {ds.attrs['seed']}; "
             f"diffswarm {ds.attrs['diffswarm_version']}.", "",
             "| strategy | simulated steady MSD (dB) | ± 2 s.e. (dB) | exact theory (dB) | first order (dB) | Lyapunov, tier 2 (dB) | sim / theory |",
             "|---|---|---|---|---|---|---|"]
    for s in ds.strategy.values:
        d = ds.sel(strategy=s)
        m, se, th = float(d.msd_steady), float(d.msd_steady_se), float(d.msd_steady_theory)
        ratio = f"{m / th:.3f}" if np.isfinite(th) else "n/a"
        band = f"{10 * np.log10((m + 2 * se) / m):.2f}" if np.isfinite(se) else "n/a"
        lines.append(f"| {s} | {db(m)} | {band} | {db(th)} | {db(float(d.msd_steady_first_order))} | "
                     f"{db(float(d.msd_steady_lyapunov))} | {ratio} |")
    lines += ["", "The exact theory is tier 3 of docs/model.md 3.3 (the q-form uses tier 2, exact there). "
              "The first-order formula holds for mu << 1 - |lambda_2(A)|.", ""]
    return "\n".join(lines)

