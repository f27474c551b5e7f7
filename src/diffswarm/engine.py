"""The mobile engine: owns the loop over iterations and the state; the stages own the mathematics.

One iteration is model.md section 2.2, steps 1-9, for all algorithms, Monte Carlo runs and nodes at
once: the batch axis holds (algorithm, run) rows, arrays are (A*R, N, ...). Randomness: run j draws only from ``Generator(PCG64(SeedSequence(seed,
spawn_key=(j,))))``, which is child j of ``SeedSequence(seed).spawn(...)``; the draws are, in this
order, x_{k,0} (N x M uniform), v_{k,0} (N x M normal), then M standard normals per node per
iteration (drawn in blocks). Each draw is used by every algorithm of the comparison, so they share
initial geometry and noise (common random numbers), and a run's result is the same bit for bit
whichever runs or algorithms share its batch or chunk.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .algorithms import ALGORITHMS
from .config import Config
from .errors import SimulationDiverged
from .network import neighbors as nb
from .network.diffusion import adapt_identity, combine
from .network.motion import move
from .network.sensing import MEASUREMENT_MODELS
from .network.stepsize import STEP_SIZE_POLICIES, StepContext
from .network import kernels
from .network.vec import norm
from .network.weights import combination_weights

#: per-run scalar curves recorded at every iteration
METRICS = ("msd", "step_size", "neighbors", "messages", "centroid_distance", "centroid_speed", "mean_speed",
           "min_separation", "velocity_mse", "disagreement")

#: the centroid is "at the target" when within this distance of w° (summary, model.md 5 item 10)
ARRIVAL_RADIUS = 10.0

_DRAW_BLOCK_SCALARS = 1 << 21  # standard normals per run and block: bounds memory, not results


@dataclass
class State:
    """The network at the start of iteration i (model.md 2.2): x_{k,i}, v_{k,i}, w_{k,i-1}, v^g_{k,i-1}, mu_{k,i-1}, sigma^2-hat."""

    x: np.ndarray  # (R, N, M)
    v: np.ndarray  # (R, N, M)
    w: np.ndarray  # (R, N, M)
    vg: np.ndarray  # (R, N, M)
    mu: np.ndarray  # (R, N)
    sig2: np.ndarray  # (R, N)


def run_generators(seed: int, run_ids) -> list[np.random.Generator]:
    """Generator of run j = child j of SeedSequence(seed)."""
    return [np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(int(j),)))) for j in run_ids]


def initial_state(cfg: Config, gens) -> State:
    """x_{k,0} ~ U([0, region]^M), v_{k,0} random directions of speed initial_speed, w_{k,-1} = 0, v^g_{k,-1} = v_{k,0}."""
    N, M = cfg.network.nodes, cfg.network.dim
    x = np.stack([cfg.network.region * g.random((N, M)) for g in gens])
    v = np.stack([g.standard_normal((N, M)) for g in gens])
    v *= cfg.network.initial_speed / norm(v)[..., None]
    R = len(gens)
    return State(x=x, v=v, w=np.zeros((R, N, M)), vg=v.copy(), mu=np.full((R, N), cfg.stepsize.mu0), sig2=np.zeros((R, N)))


class NoiseStream:
    """Standard normals of a fixed shape per iteration (e.g. (N, M)), per run from its own
    generator, drawn in blocks of iterations; the stream does not depend on the block size."""

    def __init__(self, gens, shape: tuple, iterations: int):
        per_it = int(np.prod(shape))
        self.gens = gens
        self.block_shape = (max(1, min(iterations, _DRAW_BLOCK_SCALARS // per_it)),) + tuple(shape)
        self._buf, self._pos = None, 0

    def next(self) -> np.ndarray:
        if self._buf is None or self._pos == self._buf.shape[1]:
            if self._buf is None:
                self._buf = np.empty((len(self.gens),) + self.block_shape)
            for g, buf in zip(self.gens, self._buf):
                g.standard_normal(out=buf)
            self._pos = 0
        z = self._buf[:, self._pos]
        self._pos += 1
        return z


@dataclass(frozen=True)
class Batch:
    """Rows of the batch axis: algorithm a, run r at row a*R + r. Per-row algorithm flags."""

    algorithms: tuple  # Algorithm objects
    R: int  # runs per algorithm

    def segments(self):
        for a, alg in enumerate(self.algorithms):
            yield alg, slice(a * self.R, (a + 1) * self.R)

    @cached_property
    def cooperative(self) -> np.ndarray:
        """(A*R,) bool: the row's algorithm combines at all."""
        return np.repeat([alg.cooperative for alg in self.algorithms], self.R)

    @cached_property
    def selective(self) -> np.ndarray:
        """(A*R,) bool: the row's algorithm filters its neighbours by sigma^2-hat."""
        return np.repeat([alg.selective and alg.cooperative for alg in self.algorithms], self.R)

    def tile(self, a: np.ndarray) -> np.ndarray:
        """Per-run array (R, ...) -> per-row (A*R, ...): every algorithm sees the same draws."""
        return np.concatenate([a] * len(self.algorithms)) if len(self.algorithms) > 1 else a


@dataclass
class Step:
    """The neighbourhoods of one iteration (for the recorders and the next search's hint)."""

    geom: nb.Geometry  # geometric neighbourhoods G_{k,i}
    combine_table: nb.Table  # combining neighbourhoods N_{k,i}


def step(state: State, i: int, z: np.ndarray, cfg: Config, batch: Batch, hint: nb.Table | None = None) -> tuple[State, Step]:
    """One iteration of model.md section 2.2 for every row (algorithm x run) and node.

    ``hint``: the previous iteration's geometric table (speeds up the neighbour search only).
    """
    model = MEASUREMENT_MODELS[cfg.sensing.model]
    w_o = np.asarray(cfg.w_o)
    x, v, w = state.x, state.v, state.w
    B, N, M = x.shape
    # 1-2 sense at x_{k,i}, a-priori error at the node's own data
    obs = model.observe(x, w_o, z, cfg.sensing.kappa, cfg.sensing.sigma_theta, cfg.sensing.eps)
    e2 = model.error2(obs, w)
    # 3 noise-variance estimate (model.md E4), sigma^2-hat_{k,-1} := e_k(0)^2
    eta = cfg.selective.eta
    sig2 = e2 if i == 0 else eta * state.sig2 + (1.0 - eta) * e2
    rank_var = obs.sig2_true if cfg.selective.oracle_variance else sig2
    # 4 neighbourhoods: geometric G (spacing, always) and combining N (per algorithm)
    nbr = cfg.neighbors
    geom = nb.geometric(x, nbr.rule, nbr.radius, nbr.n_nn, nbr.backend, hint)
    table = geom.table
    if batch.selective.any():
        table = nb.selective(table, rank_var, rows=batch.selective)
    if not batch.cooperative.all():
        table = table.restrict(batch.cooperative[:, None, None])
    # 5 step size, each algorithm's policy on its rows
    mu = np.empty_like(state.mu)
    for alg, rows in batch.segments():
        ctx = StepContext(e2=e2[rows], w=w[rows], x=x[rows], dn=obs.dn[rows])
        mu[rows] = STEP_SIZE_POLICIES[alg.step_size](state.mu[rows], ctx, cfg)
    # 6-7 adapt and combine, for w and for v^g
    a_self, a_nbr = combination_weights(cfg.diffusion.combination, table, mu * mu * rank_var)
    if cfg.diffusion.share_data:
        c_self, c_nbr = a_self, a_nbr
    else:
        c_self, c_nbr = np.ones((B, N)), np.zeros(table.shape)
    psi = model.adapt(w, obs, table, c_self, c_nbr, mu)
    s = adapt_identity(state.vg, v, table, c_self, c_nbr, cfg.diffusion.delta)
    w_new = combine(psi, table, a_self, a_nbr)
    vg_new = combine(s, table, a_self, a_nbr)
    # 8 move, from w_{k,i}, v^g_{k,i} and the positions x_{k,i}
    v_new, x_new = move(w_new, x, vg_new, geom, rank_var, cfg.motion)
    new = State(x=x_new, v=v_new, w=w_new, vg=vg_new, mu=mu, sig2=sig2)
    return new, Step(geom=geom, combine_table=table)


def record(state: State, new: State, st: Step, cfg: Config, batch: Batch) -> dict[str, np.ndarray]:
    """Per-row metrics of iteration i (model.md 1.5, 2.2 step 9): each an array (A*R,).

    Positions and velocities are those at time i (x_{k,i}, v_{k,i}, from ``state``); estimates are
    w_{k,i}, v^g_{k,i} and mu_{k,i} (from ``new``).
    """
    M = state.x.shape[-1]
    B = state.x.shape[0]
    m = kernels.row_metrics(new.w, np.asarray(cfg.w_o, float), state.x, state.v, new.vg, new.mu,
                            st.combine_table.count.astype(float), st.geom.dist.reshape(B, -1))
    per_link = 2 * M + (MEASUREMENT_MODELS[cfg.sensing.model].data_scalars(M) + M if cfg.diffusion.share_data else 0)
    # the selective rule still sends sigma^2-hat to every geometric neighbour
    messages = m[:, 3] * per_link + batch.selective * st.geom.table.count.sum(axis=1)
    return {
        "msd": m[:, 0], "step_size": m[:, 1], "neighbors": m[:, 2], "messages": messages,
        "centroid_distance": m[:, 4], "centroid_speed": m[:, 5], "mean_speed": m[:, 6],
        "min_separation": np.where(np.isfinite(m[:, 7]), m[:, 7], np.nan),
        "velocity_mse": m[:, 8], "disagreement": m[:, 9],
    }


#: a NaN or inf in w, v, v^g or x of any node makes one of these non-finite (means of squares and norms)
_GUARDS = ("msd", "mean_speed", "velocity_mse", "centroid_distance")


def _finite(metrics: dict) -> np.ndarray:
    ok = np.isfinite(metrics[_GUARDS[0]])
    for name in _GUARDS[1:]:
        ok &= np.isfinite(metrics[name])
    return ok


def run_batch(cfg: Config, algorithms, run_ids, out: dict, runs_slice: slice, snapshots: dict, snap_out=None, progress=None):
    """Simulate all ``algorithms`` for the runs ``run_ids`` in one batch; curves go to out[name][:, runs_slice, :].

    Raises SimulationDiverged (after recording what was finite) when the state turns non-finite.
    """
    batch = Batch(tuple(ALGORITHMS[a] for a in algorithms), len(run_ids))
    A, R = len(algorithms), len(run_ids)
    gens = run_generators(cfg.simulation.seed, run_ids)
    st0 = initial_state(cfg, gens)
    state = State(**{f: batch.tile(getattr(st0, f)) for f in ("x", "v", "w", "vg", "mu", "sig2")})
    noise = NoiseStream(gens, (cfg.network.nodes, cfg.network.dim), cfg.simulation.iterations)
    hint = None
    for i in range(cfg.simulation.iterations):
        z = batch.tile(noise.next())
        with np.errstate(over="ignore", invalid="ignore"):
            new, st = step(state, i, z, cfg, batch, hint)
            metrics = record(state, new, st, cfg, batch)
        ok = _finite(metrics)
        if not ok.all():
            bad = np.flatnonzero(~ok)
            where = ", ".join(f"{algorithms[b // R]!r} run {run_ids[b % R]}" for b in bad[:5])
            raise SimulationDiverged(f"state became non-finite at iteration {i} ({where}{' ...' if len(bad) > 5 else ''})",
                                     iteration=i)
        for name, values in metrics.items():
            out[name][:, runs_slice, i] = values.reshape(A, R)
        if snap_out is not None and i in snapshots:
            snap_out[0][:, snapshots[i]] = state.x[::R]
            snap_out[1][:, snapshots[i]] = state.v[::R]
        state = new
        hint = st.geom.table if cfg.neighbors.rule == "nearest" else None  # only the nearest search uses it
        if progress is not None:
            progress.update(1)


def simulate_curves(cfg: Config, algorithms, run_ids, chunk_runs: int | None = None, progress=None):
    """Run every algorithm over every run. Returns (curves, positions, velocities, diverged).

    curves[name] has shape (A, R, T) (NaN where not computed); positions/velocities (A, S, N, M)
    for the first run; ``diverged`` is None or the SimulationDiverged raised.
    """
    A, R, T = len(algorithms), len(run_ids), cfg.simulation.iterations
    N, M = cfg.network.nodes, cfg.network.dim
    curves = {m: np.full((A, R, T), np.nan) for m in METRICS}
    snaps = {s: j for j, s in enumerate(cfg.simulation.snapshots)}
    pos = np.full((A, len(snaps), N, M), np.nan)
    vel = np.full((A, len(snaps), N, M), np.nan)
    chunk = chunk_runs or default_chunk(cfg, R, A)
    for start in range(0, R, chunk):
        sl = slice(start, min(R, start + chunk))
        try:
            run_batch(cfg, algorithms, run_ids[sl], curves, sl, snaps, (pos, vel) if start == 0 else None, progress)
        except SimulationDiverged as exc:
            return curves, pos, vel, exc
    return curves, pos, vel, None


def default_chunk(cfg: Config, R: int, A: int = 1) -> int:
    """Runs per batch: all of them unless the (A*R, N, K, M) work arrays get large (~64 MB each)."""
    N = cfg.network.nodes
    K = cfg.neighbors.n_nn if cfg.neighbors.rule == "nearest" else 32
    return int(max(1, min(R, 8_000_000 // max(1, A * N * K * cfg.network.dim))))


def run_mean(values: np.ndarray, axis: int) -> np.ndarray:
    """Mean over runs, ignoring NaN (runs not computed, or metrics undefined in a run)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=axis)


def run_se(values: np.ndarray, axis: int) -> np.ndarray:
    """Standard error of :func:`run_mean` (NaN with fewer than two finite runs)."""
    n = np.isfinite(values).sum(axis=axis)
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanstd(values, axis=axis, ddof=1) / np.sqrt(n)
