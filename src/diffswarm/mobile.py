"""Mobile adaptive networks: the composition of the shared stages for a swarm, and ``simulate()``.

One iteration is model.md section 2.2, steps 1-9, for every row of the batch (point, algorithm,
run) and every node at once:

    target -> faults -> sense -> a-priori error -> noise variance -> geometric neighbourhoods
    -> combining neighbourhoods -> step sizes -> weights -> diffuse (ATC / CTA / centralised)
    -> motion; then the metrics of model.md 1.5.

Randomness (:mod:`diffswarm.core.rng`): run j draws from child j of SeedSequence(seed), in this
order: N x M uniforms (placement), N x M normals (velocity directions), then M standard normals
per node per iteration, drawn in blocks. Every point and algorithm of a batch uses run j's draws
(common random numbers), so a run's result is the same bit for bit whichever runs, points or
algorithms share its batch or chunk.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from . import engine
from .algorithms import ALGORITHMS, check_combinations
from .core import progress as progress_bar
from .core.batch import Batch, column
from .core.dataset import attributes, curve_variables, one_point
from .core.record import Curves, swarm_metrics
from .core.rng import NoiseStream, run_generators
from .errors import SimulationDiverged
from .scenario import overrides
from .scenario.mobile import Config
from .scenario.schema import check_batchable, row_values
from .stages import diffusion, faults, motion, neighbors, placement, sensing, stepsize, target, weights

#: per-run scalar curves recorded at every iteration
METRICS = ("msd", "step_size", "neighbors", "messages", "centroid_distance", "centroid_speed", "mean_speed",
           "min_separation", "velocity_mse", "disagreement")

CURVE_DOCS = {
    "msd": "network MSD (1/N) sum_k ||w° - w_{k,i}||^2, averaged over runs",
    "step_size": "network mean step size mu-bar_i = (1/N) sum_k mu_{k,i}",
    "neighbors": "mean number of other nodes a node combines from, (1/N) sum_k (|N_{k,i}| - 1)",
    "messages": "scalars transmitted per iteration in the whole network (per directed link)",
    "centroid_distance": "||(1/N) sum_k x_{k,i} - w°||",
    "centroid_speed": "||v-bar_i||, speed of the centre of gravity, v-bar_i = (1/N) sum_k v_{k,i}",
    "mean_speed": "(1/N) sum_k ||v_{k,i}||",
    "min_separation": "smallest distance between two geometric neighbours (NaN when none within R)",
    "velocity_mse": "(1/N) sum_k ||v-bar_i - v^g_{k,i}||^2, v-bar_i = (1/N) sum_k v_{k,i}",
    "disagreement": "(1/N) sum_k ||v-bar_i - v_{k,i}||^2",
}

#: the centroid is "at the target" when within this distance of w° (summary, model.md 5 item 10)
ARRIVAL_RADIUS = 10.0

#: a NaN or inf in w, v, v^g or x of any node makes one of these non-finite (means of squares and norms)
GUARDS = ("msd", "mean_speed", "velocity_mse", "centroid_distance")

#: fields that each point of a batch may set on its own (they only enter the initial state and w°)
PER_POINT = ("initial", "target.position")


# ----------------------------------------------------------------------------------------------
# the batch


def make_batch(points: Sequence[Config], R: int) -> Batch:
    """The batch of ``points`` (scenarios that differ only in per-row and per-point fields) x their
    algorithms x R runs; refuses points that would need other array shapes or code paths."""
    check_batchable(points, ignore=PER_POINT)
    algs = tuple(ALGORITHMS[a] for a in points[0].simulation.algorithms)
    return Batch(len(points), algs, R, row_values(points, len(algs) * R))


# ----------------------------------------------------------------------------------------------
# the composition


def composition(cfg: Config, batch: Batch, snapshot, inputs=()) -> engine.Composition:
    """The stages of a mobile network, bound to the scenario's settings and the batch's per-row
    parameters; ``inputs`` (stages of this iteration's w°(i) and availability) run first."""
    P = batch.params
    model = sensing.MEASUREMENT_MODELS[cfg.sensing.model]
    nb, mo, sel = cfg.neighbors, cfg.motion, cfg.selective
    rule = cfg.diffusion.combination
    adaptive = rule == weights.ADAPTIVE_RULE
    check_combinations(batch.algorithms, adaptive, "diffusion.combination")
    step_groups = []
    for name, rows in batch.groups(lambda a: a.step_size):
        fn = stepsize.STEP_SIZE_POLICIES[name]
        kw = {k: (column(P[k][rows]) if k in P else getattr(cfg.stepsize, k)) for k in stepsize.parameters(fn)}
        step_groups.append((fn, rows, kw))
    weight_groups = batch.groups(lambda a: (a.combination or rule, cfg.diffusion.share_data if a.share_data is None else a.share_data))
    # without inputs the target stands still and nothing fails: w° and faults = NOTHING_FAILS sit
    # in the initial state, and the identity stages are left out
    stages = tuple(inputs) + (
        engine.stage(sensing.sense, model=model, kappa=P["kappa"], sigma_theta=P["sigma_theta"], eps=cfg.sensing.eps),
        engine.stage(sensing.a_priori_error, form=model),
        engine.stage(sensing.noise_variance, eta=column(P["eta"]), oracle=sel.oracle_variance),
        engine.stage(neighbors.geometric_neighbourhoods, rule=nb.rule, radius=P["radius"], n_nn=nb.n_nn, backend=nb.backend),
        engine.stage(neighbors.combining_neighbourhoods, selective_rows=batch.flag("selective") & batch.flag("cooperative"),
                     cooperative_rows=batch.flag("cooperative")),
        engine.stage(stepsize.step_sizes, groups=step_groups),
        engine.stage(weights.mixing_weights, groups=weight_groups),
        engine.stage(diffusion.diffuse, form=model, delta=column(P["delta"]), nu=column(P["nu"]),
                     groups=batch.groups(lambda a: a.order), adaptive=adaptive),
        engine.stage(motion.motion, xi1=P["xi1"], xi2=P["xi2"], xi3=P["xi3"], xi_g=P["xi_g"], dt=P["dt"], r=P["r"],
                     s_h=P["s_h"], h=mo.h, normalize_spacing=mo.normalize_spacing),
    )
    return engine.Composition(stages, _metrics(cfg, batch, model), GUARDS, carry={"x": "x_next", "v": "v_next"},
                              observers=(snapshot,) if snapshot is not None else ())


def _metrics(cfg: Config, batch: Batch, model):
    """The recorder of model.md 1.5 and 2.2 step 9: per-row curves of iteration i.

    Positions and velocities are those at time i (x_{k,i}, v_{k,i}); estimates are w_{k,i},
    v^g_{k,i} and mu_{k,i}. Messages count scalars received over directed links: psi_l and s_l
    (2M) per combining link, plus the data (d_l, u_l or q_l) and v_l when data are shared, plus
    sigma^2-hat on every geometric link for the selective rule; a centralised row sends every
    node's data and velocity to a fusion centre and receives w and v^g back.
    """
    N, M = cfg.network.nodes, cfg.network.dim
    share = np.array([cfg.diffusion.share_data if a.share_data is None else a.share_data for a in batch.algorithms])
    per_link = (2 * M + share * (model.data_scalars(M) + M))[batch.algorithm_of_rows()]
    sel_rows = batch.flag("selective") & batch.flag("cooperative")
    central = batch.flag("order") == "centralized"
    central_msgs = N * (model.data_scalars(M) + M) + N * 2 * M

    def metrics(ns):
        table, geom = ns["table"], ns["geom"]
        B = batch.size
        n_comb = table.count.astype(float)
        if central.any():
            n_comb[central] = N - 1
        m = swarm_metrics(ns["w"], ns["w_o"], ns["x"], ns["v"], ns["vg"], ns["mu"], n_comb, geom.dist.reshape(B, -1))
        messages = m[:, 3] * per_link + sel_rows * geom.table.count.sum(axis=1)
        if central.any():
            messages[central] = central_msgs
        return {
            "msd": m[:, 0], "step_size": m[:, 1], "neighbors": m[:, 2], "messages": messages,
            "centroid_distance": m[:, 4], "centroid_speed": m[:, 5], "mean_speed": m[:, 6],
            "min_separation": np.where(np.isfinite(m[:, 7]), m[:, 7], np.nan),
            "velocity_mse": m[:, 8], "disagreement": m[:, 9],
        }

    return metrics


def initial_state(points: Sequence[Config], batch: Batch, gens, base_dir: Path | None = None) -> dict:
    """The state at i = 0 of every row (model.md E14; :mod:`diffswarm.stages.placement`)."""
    cfg = points[0]
    N, M = cfg.network.nodes, cfg.network.dim
    x, v, w, vg, w_o = [], [], [], [], []
    U_run, Z = placement.initial_draws(gens, N, M)
    for c in points:
        ini = c.initial
        U = U_run if ini.draw == "per_run" else np.broadcast_to(placement.fixed_uniforms(ini.seed, N, M), U_run.shape)
        file_x = placement.read_positions(ini.file, N, M, base_dir) if ini.placement == "file" else None
        xp = placement.positions(U, placement=ini.placement, centre=ini.centre, size=ini.size, file_positions=file_x)
        vp = placement.velocities(Z, speed=ini.speed)
        x.append(xp)
        v.append(vp)
        w.append(placement.estimates(xp.shape, w=ini.w))
        vg.append(vp.copy() if ini.vg == "v0" else np.zeros_like(vp))
        w_o.append(target.initial(c.w_o, len(gens)))
    x, v, w, vg, w_o = (batch.tile_points(a) for a in (x, v, w, vg, w_o))
    B = batch.size
    ns = {"x": x, "v": v, "w": w, "vg": vg, "w_o": w_o, "mu": np.broadcast_to(batch.params["mu0"][:, None], (B, N)).copy(),
          "sig2": np.zeros((B, N)), "geom": None, "memory": None, "faults": faults.NOTHING_FAILS}
    if cfg.diffusion.combination == weights.ADAPTIVE_RULE:
        ns["memory"] = weights.adaptive_memory(B, N)
    return ns


# ----------------------------------------------------------------------------------------------
# running


@dataclass
class Outcome:
    curves: Curves  # (P, A, R, T)
    positions: np.ndarray  # (P, A, S, N, M) of the first run
    velocities: np.ndarray
    diverged: SimulationDiverged | None


def run_points(points: Sequence[Config], run_ids, chunk_runs: int | None = None, progress=None,
               base_dir: Path | None = None, inputs=()) -> Outcome:
    """Simulate every point x algorithm x run; chunks of runs share one batch each."""
    cfg = points[0]
    P, A, R, T = len(points), len(cfg.simulation.algorithms), len(run_ids), cfg.simulation.iterations
    N, M = cfg.network.nodes, cfg.network.dim
    curves = Curves(METRICS, P, A, R, T)
    snaps = {s: j for j, s in enumerate(cfg.simulation.snapshots)}
    pos = np.full((P * A, len(snaps), N, M), np.nan)
    vel = np.full((P * A, len(snaps), N, M), np.nan)

    def build(ids, start):
        batch = make_batch(points, len(ids))
        gens = run_generators(cfg.simulation.seed, ids)
        ns = initial_state(points, batch, gens, base_dir)
        ns["rows"] = batch.rows(ids, cfg.simulation.seed)
        noise = NoiseStream(gens, (N, M), T)

        def snapshot(ns, i):  # x_{k,i}, v_{k,i} of the first run of each (point, algorithm)
            if start == 0 and i in snaps:
                pos[:, snaps[i]] = ns["x"][::len(ids)]
                vel[:, snaps[i]] = ns["v"][::len(ids)]

        return (composition(cfg, batch, snapshot, inputs), ns, lambda: batch.tile(noise.next()),
                lambda b: batch.label(b, run_ids=ids))

    chunk = chunk_runs or default_chunk(cfg, R, P * A)
    bar = progress if progress is not None else progress_bar.bar(0, "", False)
    diverged = engine.run_chunks(run_ids, chunk, build, T, curves, P, A, bar)
    return Outcome(curves, pos.reshape(P, A, *pos.shape[1:]), vel.reshape(P, A, *vel.shape[1:]), diverged)


def default_chunk(cfg: Config, R: int, rows_per_run: int = 1) -> int:
    """Runs per batch: all of them unless the (B, N, K, M) work arrays get large (~64 MB each), or
    the adaptive rule's pair memory (B N^2 values) passes a quarter of its limit."""
    N = cfg.network.nodes
    K = cfg.neighbors.n_nn if cfg.neighbors.rule == "nearest" else 32
    c = 8_000_000 // max(1, rows_per_run * N * K * cfg.network.dim)
    if cfg.diffusion.combination == weights.ADAPTIVE_RULE:
        c = min(c, weights.ADAPTIVE_MEMORY_LIMIT // 4 // max(1, rows_per_run * N * N * 8))
    return int(max(1, min(R, c)))


# ----------------------------------------------------------------------------------------------
# front doors


def simulate(config: Config | None = None, algorithms: Sequence[str] | None = None, runs: int | Sequence[int] | None = None,
             iterations: int | None = None, seed: int | None = None, keep_runs: bool = False,
             progress: bool = False, chunk_runs: int | None = None, raise_on_divergence: bool = True,
             base_dir: str | Path | None = None, inputs=()) -> xr.Dataset:
    """Simulate a mobile adaptive network and return the run-averaged curves as an xarray Dataset.

    config: a :class:`Config` (default: the paper's setup). algorithms, runs, iterations, seed
    override the config's ``simulation`` section (:mod:`diffswarm.scenario.overrides`); ``runs``
    is a count (runs 0..runs-1) or explicit run ids (run j always uses child j of
    SeedSequence(seed), so ``runs=[7]`` reproduces run 7 of any larger study bit for bit).
    Snapshots at or past ``iterations`` are dropped. keep_runs adds per-run curves. ``base_dir``:
    where relative file names in the config (initial.file) are resolved. ``inputs``: stages of the
    time-varying inputs, run first each iteration (``target.stage("name", ...)`` moves w°(i),
    ``faults.stage("name", ...)`` sets the availability; :mod:`diffswarm.stages.target`,
    :mod:`diffswarm.stages.faults`). A non-finite state raises
    :class:`SimulationDiverged`, whose ``partial`` holds the Dataset computed until then (or, with
    raise_on_divergence=False, that Dataset is returned with attribute ``diverged_at_iteration``).
    """
    cfg = _config(config)
    return one_point(lambda: simulate_batch([cfg], algorithms, runs, iterations, seed, keep_runs, progress, chunk_runs,
                                            True, base_dir, inputs), raise_on_divergence)


def simulate_batch(points: Sequence[Config], algorithms=None, runs=None, iterations=None, seed=None, keep_runs: bool = False,
                   progress: bool = False, chunk_runs: int | None = None, raise_on_divergence: bool = True,
                   base_dir: str | Path | None = None, inputs=()) -> xr.Dataset:
    """Simulate several scenarios (points) that differ only in per-row parameters (mu, delta, xi,
    R, kappa, ...) and in their initial state and target, on one batch; the Dataset gains a
    ``point`` dimension. Row (p, a, r) equals point p simulated alone, bit for bit."""
    resolved, run_ids = overrides.apply_all(points, Config, EXAMPLE, runs=runs, iterations=iterations, seed=seed,
                                            algorithms=algorithms)
    chunk_runs = overrides.chunk(chunk_runs)
    cfg = resolved[0]
    bar = progress_bar.bar(cfg.simulation.iterations * _n_chunks(cfg, len(run_ids), chunk_runs, len(resolved)),
                           "diffswarm", progress)
    try:
        out = run_points(resolved, run_ids, chunk_runs, bar, None if base_dir is None else Path(base_dir), tuple(inputs))
    finally:
        bar.close()
    ds = dataset(out, resolved, run_ids, keep_runs)
    if inputs:
        ds.attrs["inputs"] = "; ".join(st.name for st in inputs)
    if out.diverged is not None:
        out.diverged.partial = ds
        if raise_on_divergence:
            raise out.diverged
    return ds


EXAMPLE = "diffswarm.presets.paper()"


def _config(c):
    return overrides.scenario(c, Config, EXAMPLE)


def _n_chunks(cfg, R, chunk_runs, P):
    c = chunk_runs or default_chunk(cfg, R, P * len(cfg.simulation.algorithms))
    return -(-R // max(c, 1))


def dataset(out: Outcome, points: Sequence[Config], run_ids, keep_runs: bool) -> xr.Dataset:
    """The Dataset of a mobile simulation: curves over (point, algorithm, iteration) (see README),
    ``arrival(point, algorithm, run)``, the first run's ``positions``/``velocities`` at the snapshots,
    and the target."""
    cfg = points[0]
    T = cfg.simulation.iterations
    dims = ("point", "algorithm", "run", "iteration")
    data = curve_variables(out.curves.values, CURVE_DOCS, dims, keep_runs)
    inside = out.curves.values["centroid_distance"] <= ARRIVAL_RADIUS
    first = np.where(inside.any(-1), inside.argmax(-1), -1).astype(float)
    first[first < 0] = np.nan
    data["arrival"] = (("point", "algorithm", "run"), first,
                       {"long_name": f"first iteration with the centroid within {ARRIVAL_RADIUS:g} of w° (NaN: never)"})
    snap_dims = ("point", "algorithm", "snapshot", "node", "dim")
    data["positions"] = (snap_dims, out.positions, {"long_name": "x_{k,i} of the first run"})
    data["velocities"] = (snap_dims, out.velocities, {"long_name": "v_{k,i} of the first run"})
    data["target"] = (("point", "dim"), np.array([c.w_o for c in points], float),
                      {"long_name": "w° at the start (an input stage may move it: see the attribute 'inputs')"})
    coords = {"point": np.arange(len(points)), "algorithm": list(cfg.simulation.algorithms), "iteration": np.arange(T),
              "run": np.asarray(run_ids, dtype=np.int64), "snapshot": np.asarray(cfg.simulation.snapshots, dtype=np.int64),
              "dim": np.arange(cfg.network.dim)}
    attrs = attributes("diffswarm mobile adaptive network", cfg, cfg.simulation.seed, len(run_ids),
                       arrival_radius=float(ARRIVAL_RADIUS), snapshot_run=int(run_ids[0]))
    if len(points) > 1:
        attrs["points"] = "\n# ---- next point ----\n".join(c.to_toml() for c in points)
    if out.diverged is not None:
        attrs["diverged_at_iteration"] = int(out.diverged.iteration)
        attrs["diverged"] = str(out.diverged)
    return xr.Dataset(data, coords=coords, attrs=attrs)


__all__ = ["simulate", "simulate_batch", "ALGORITHMS"]
