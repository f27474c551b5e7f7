"""Mobile adaptive networks: the composition of the shared stages for a swarm, and ``simulate()``.

One iteration is model.md section 2.2, steps 1-9, for every row of the batch (point, algorithm,
run) and every node at once:

    [faults -> target] -> sense -> a-priori error -> noise variance -> geometric neighbourhoods
    -> combining neighbourhoods -> step sizes -> weights -> diffuse (ATC / CTA / centralised)
    -> motion; then the metrics of model.md 1.5, over the live honest nodes.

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
from .algorithms import ALGORITHMS, any_adaptive, check_combinations
from .core import budget
from .core import progress as progress_bar
from .core import threads as threads_setting
from .core.batch import Batch, column
from .core.dataset import attributes, curve_variables, describe, one_point
from .core.record import DEFINED, Curves, cluster_purity, largest_component, swarm_metrics, target_metrics
from .core.rng import NoiseStream, run_generators
from .core.stats import run_mean, run_se
from .errors import SimulationDiverged
from .scenario import overrides
from .scenario.mobile import Config
from .scenario.schema import check_batchable, row_values
from .stages import (
    channel,
    diffusion,
    faults,
    motion,
    neighbors,
    orders,
    placement,
    sensing,
    stepsize,
    target,
    weights,
)

#: the orders whose ``messages`` keeps its formula (and numbers) from before the accounting of
#: stages/channel.py; every other order's ``messages`` is its ``scalars_unicast``
FORMULA_ORDERS = ("atc", "cta", "consensus", "centralized", "rls", "clustering")

#: per-run scalar curves recorded at every iteration
METRICS = ("msd", "step_size", "neighbors", "messages", "centroid_distance", "centroid_speed", "mean_speed",
           "min_separation", "velocity_mse", "disagreement", "lag", "live_fraction", "component") + channel.TRAFFIC

#: sums and means run over the n live honest nodes (all N when nothing fails and nobody lies)
CURVE_DOCS = {
    "msd": "network MSD (1/n) sum_k ||w°(i) - w_{k,i}||^2 over the live honest nodes, averaged over runs",
    "step_size": "network mean step size mu-bar_i = (1/n) sum_k mu_{k,i}",
    "neighbors": "mean number of other nodes a node combines from, (1/n) sum_k (|N_{k,i}| - 1)",
    "messages": "scalars transmitted per iteration in the whole network, per directed link (= scalars_unicast, "
                "except adaptive clustering, which counts every neighbour it hears)",
    "centroid_distance": "||x-bar_i - w°(i)||, x-bar_i = (1/n) sum_k x_{k,i}",
    "centroid_speed": "||v-bar_i||, speed of the centre of gravity, v-bar_i = (1/n) sum_k v_{k,i}",
    "mean_speed": "(1/n) sum_k ||v_{k,i}||",
    "min_separation": "smallest distance between two geometric neighbours (NaN when none within R)",
    "velocity_mse": "(1/n) sum_k ||v-bar_i - v^g_{k,i}||^2",
    "disagreement": "(1/n) sum_k ||v-bar_i - v_{k,i}||^2",
    "lag": "tracking lag (w°(i) - x-bar_i) . v°_i / ||v°_i||^2: the time the target needs to cover the along-track gap (NaN: the target stands still)",
    "live_fraction": "fraction of the N nodes alive",
    "component": "largest connected component of the live nodes (over the links up), as a fraction of the live nodes",
    **channel.TRAFFIC_DOCS,
}

#: a NaN or inf in w, v, v^g or x of any node makes one of these non-finite (means of squares and norms)
GUARDS = ("msd", "mean_speed", "velocity_mse", "centroid_distance")

#: fields that each point of a batch may set on its own (they only enter the initial state and w°)
PER_POINT = ("initial", "target.position")

#: first-run paths recorded at every iteration: the target and the live honest nodes' centroid
PATHS = ("target_path", "centroid_path")


# ----------------------------------------------------------------------------------------------
# the batch


def make_batch(points: Sequence[Config], n_runs: int) -> Batch:
    """The batch of ``points`` (scenarios that differ only in per-row and per-point fields) x their
    algorithms x n_runs runs; refuses points that would need other array shapes or code paths.

    Parameters
    ----------
    points : sequence of Config
        The scenarios of the batch.
    n_runs : int
        Runs per point and algorithm.

    Returns
    -------
    Batch
        P x A x n_runs rows with the per-row parameters.
    """
    check_batchable(points, ignore=PER_POINT)
    algs = tuple(ALGORITHMS[a] for a in points[0].simulation.algorithms)
    return Batch(len(points), algs, n_runs, row_values(points, len(algs) * n_runs))


# ----------------------------------------------------------------------------------------------
# the composition


def composition(cfg: Config, batch: Batch, snapshot, inputs=()) -> engine.Composition:
    """The stages of a mobile network, bound to the scenario's settings and the batch's per-row
    parameters; ``inputs`` (stages of this iteration's w°(i) and availability) run first.

    Parameters
    ----------
    cfg : Config
        The scenario (first point; the others share its shape).
    batch : Batch
        The rows simulated together and their per-row parameters.
    snapshot : callable or None
        Observer ``snapshot(ns, i)`` recording the first run's x, v, w°(i) and centroid.
    inputs : sequence of Stage
        Caller stages run before the network's own.

    Returns
    -------
    engine.Composition
        The stages (model.md 2.2 steps 1-8), the metrics of :data:`METRICS` and the guards.
    """
    P = batch.params
    model = sensing.MEASUREMENT_MODELS[cfg.sensing.model]
    nb, mo, sel = cfg.neighbors, cfg.motion, cfg.selective
    rule = cfg.diffusion.combination
    check_combinations(batch.algorithms, rule, "diffusion.combination")
    step_groups = [(stepsize.STEP_SIZE_POLICIES[name].fn, rows,
                    stepsize.rule_arguments(name, rows, P, cfg.stepsize, cfg.stepsize.rules, "simulation.algorithms"))
                   for name, rows in batch.groups(lambda a: a.step_size)]
    weight_groups = batch.groups(lambda a: (a.rule(rule), cfg.diffusion.share_data if a.share_data is None else a.share_data))
    # the scenario's faults, then its target, then the caller's inputs; with none of them the
    # target stands still and nothing fails (w° and faults = NOTHING_FAILS sit in the initial state)
    # several targets ([targets] list) replace the one of [target]
    moving = (target.targets_from_config(cfg.targets, column(P["dt"])) if cfg.targets.list
              else target.from_config(cfg.target, P, column(P["dt"])))
    world = faults.from_config(cfg.faults, cfg.adversaries, P, cfg.network.dim) + moving + list(inputs)
    link, activation = channel.stages(cfg.communication, P)  # none unless [communication] asks
    stages = faults.with_reset(world) + link + (
        engine.stage(sensing.sense, model=model, kappa=P["kappa"], sigma_theta=P["sigma_theta"], eps=cfg.sensing.eps),
        engine.stage(sensing.a_priori_error, form=model),
        engine.stage(sensing.noise_variance, eta=column(P["eta"]), oracle=sel.oracle_variance),
        engine.stage(neighbors.geometric_neighbourhoods, rule=nb.rule, radius=P["radius"], n_nn=nb.n_nn, backend=nb.backend),
        engine.stage(neighbors.combining_neighbourhoods, selective_rows=batch.flag("selective") & batch.flag("cooperative"),
                     cooperative_rows=batch.flag("cooperative")),
        engine.stage(stepsize.step_sizes, groups=step_groups),
        engine.stage(weights.mixing_weights, groups=weight_groups),
    ) + activation + (
        engine.stage(diffusion.diffuse, form=model, delta=column(P["delta"]), nu=column(P["nu"]),
                     groups=orders.groups(batch, rule, cfg.orders.rules), trim=cfg.diffusion.trim, network=None),
        engine.stage(motion.motion, xi1=P["xi1"], xi2=P["xi2"], xi3=P["xi3"], xi_g=P["xi_g"], dt=P["dt"], r=P["r"],
                     s_h=P["s_h"], h=mo.h, normalize_spacing=mo.normalize_spacing, failed=cfg.faults.failed_motion),
    )
    return engine.Composition(stages, _metrics(cfg, batch, model), GUARDS, carry={"x": "x_next", "v": "v_next"},
                              divergence=cfg.simulation.divergence_factor,
                              observers=(snapshot,) if snapshot is not None else ())


def _metrics(cfg: Config, batch: Batch, model):
    """The recorder of model.md 1.5 and 2.2 step 9: per-row curves of iteration i.

    Positions and velocities are those at time i (x_{k,i}, v_{k,i}); estimates are w_{k,i},
    v^g_{k,i} and mu_{k,i}. Messages count scalars received over directed links: psi_l and s_l
    (2M) per combining link, plus the data (d_l, u_l or q_l) and v_l when data are shared, plus
    sigma^2-hat on every geometric link for the selective rule; a centralised row sends every
    node's data and velocity to a fusion centre and receives w and v^g back. An adaptive-clustering
    row (order ``clustering``) also receives the non-cooperative estimate w^nc_l (M) on every
    combining link, and its ``neighbors`` counts the neighbours it trusted (whose psi it combined).
    With several targets the msd is against each node's own target, and the target metrics
    (:func:`~diffswarm.core.record.target_metrics`) are recorded too.
    """
    N, M = cfg.network.nodes, cfg.network.dim
    share = np.array([cfg.diffusion.share_data if a.share_data is None else a.share_data for a in batch.algorithms])
    clustered = np.array([a.order == "clustering" for a in batch.algorithms])
    per_link = (2 * M + share * (model.data_scalars(M) + M) + clustered * M)[batch.algorithm_of_rows()]
    link_rows = clustered[batch.algorithm_of_rows()]  # rows whose order decides whom it combines with
    sel_rows = batch.flag("selective") & batch.flag("cooperative")
    central = batch.flag("fusion_centre")
    central_per_node = (model.data_scalars(M) + M) + 2 * M
    counted_rows = ~np.array([a.order in FORMULA_ORDERS for a in batch.algorithms])[batch.algorithm_of_rows()]
    T = cfg.n_targets
    task = target.assignment(N, T)

    everyone = np.ones((batch.size, N), bool)

    def metrics(ns):
        table, geom, fl = ns["table"], ns["geom"], ns["faults"]
        n_comb = table.count.astype(float)
        alive = everyone if fl.alive is None else fl.alive
        if central.any():
            n_comb[central] = (alive[central].sum(axis=1, keepdims=True) - 1.0) * alive[central]
        links = ns["order_state"]["clustering"]["links"] if link_rows.any() else None
        if links is not None:
            n_comb[link_rows] = links[link_rows].sum(axis=2) * alive[link_rows]  # a failed node's links are kept, not used
        counted = fl.counted()
        counted = everyone if counted is None else counted
        many = ns["w_o_k"] is not None
        m = swarm_metrics(ns["w"], ns["w_o_k"] if many else ns["w_o"], ns["x"], ns["v"], ns["vg"], ns["mu"], n_comb, geom.dist,
                          geom.table.start, counted, ns["v_o_k"] if many else ns["v_o"])
        messages = m[:, 3] * per_link + sel_rows * geom.table.count.sum(axis=1)
        if link_rows.any():  # a clustering node hears every neighbour, and combines the trusted ones
            messages[link_rows] = (table.count.sum(axis=1) * per_link)[link_rows]
        if central.any():  # every live node sends its data and velocity and receives w and v^g
            messages[central] = alive[central].sum(axis=1) * central_per_node
        reach = ns["reachable"]
        traffic = ns["traffic"]
        if sel_rows.any():  # the selective rule's sigma^2-hat_l on every geometric link
            ch = ns["channel"]
            extra = channel.Traffic(batch.size)
            one = sel_rows[:, None].astype(float)
            extra.exchange(ns["reachable"], one, None if ch is None else one * ch.width("sigma")[:, None])
            traffic = {k: v + extra.counts[k] for k, v in traffic.items()}
        if counted_rows.any():  # orders that count their own exchanges: messages is their unicast scalars
            messages = np.where(counted_rows, traffic["scalars_unicast"], messages)
        out = {
            **traffic,
            "msd": m[:, 0], "step_size": m[:, 1], "neighbors": m[:, 2], "messages": messages,
            "centroid_distance": m[:, 4], "centroid_speed": m[:, 5], "mean_speed": m[:, 6],
            "min_separation": np.where(np.isfinite(m[:, 7]), m[:, 7], np.nan),
            "velocity_mse": m[:, 8], "disagreement": m[:, 9], "lag": m[:, 10],
            "live_fraction": alive.sum(axis=1) / N, "component": largest_component(*reach.csr(), alive, reach.symmetric),
            DEFINED: m[:, 11] > 0,
        }
        if many:
            msd_t, at_t, split = target_metrics(ns["w"], ns["w_o_k"], ns["x"], ns["targets"], task, counted,
                                                cfg.target.capture_radius)
            out["purity"] = cluster_purity(table, task, counted, links, link_rows)
            out["split"] = split
            for j in range(T):
                out[f"msd_target_{j}"], out[f"at_target_{j}"] = msd_t[:, j], at_t[:, j]
        return out

    return metrics


#: curves recorded with several targets, besides :data:`METRICS` (and msd_target_j, at_target_j per target)
TARGET_CURVES = ("purity", "split")


def metric_names(cfg: Config) -> tuple:
    """The per-run curves a scenario records: :data:`METRICS`, and with several targets
    :data:`TARGET_CURVES` and ``msd_target_j``, ``at_target_j`` for each target j.

    Parameters
    ----------
    cfg : Config
        The scenario.

    Returns
    -------
    tuple of str
        The curve names.
    """
    if not cfg.targets.list:
        return METRICS
    per = tuple(f"{name}_{j}" for name in ("msd_target", "at_target") for j in range(cfg.n_targets))
    return METRICS + TARGET_CURVES + per


def initial_state(points: Sequence[Config], batch: Batch, gens, base_dir: Path | None = None) -> dict:
    """The state at i = 0 of every row (model.md E14; :mod:`diffswarm.stages.placement`).

    Parameters
    ----------
    points : sequence of Config
        The points of the batch.
    batch : Batch
        The rows (size B).
    gens : sequence of numpy.random.Generator
        One generator per run (child j of SeedSequence(seed)).
    base_dir : pathlib.Path, optional
        Directory of a relative ``initial.file``.

    Returns
    -------
    dict
        The state: ``x``, ``v``, ``w`` (w_{k,-1}), ``vg`` (v^g_{k,-1}) of shape (B, N, M), ``w_o``
        and ``v_o`` (B, M), ``mu`` (B, N) = mu_0, ``sig2`` (B, N) zeros, ``memory`` and ``faults``;
        ``w_o_k``, ``v_o_k`` (B, N, M) each node's own target and its velocity (None with one target)
        and, with several, ``targets``, ``targets_v`` (B, T, M).
    """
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
    ns = {"x": x, "v": v, "w": w, "vg": vg, "w_o": w_o, "v_o": np.zeros_like(w_o),
          "mu": np.broadcast_to(batch.params["mu0"][:, None], (B, N)).copy(),
          "sig2": np.zeros((B, N)), "geom": None, "memory": None, "faults": faults.NOTHING_FAILS, "channel": None, "rows": None,
          "order_state": orders.initial_state(batch.algorithms, B, N, x.shape[2], None, batch.params, cfg.orders.rules),
          **target.initial_targets(cfg.targets, B, N)}
    if any_adaptive(batch.algorithms, cfg.diffusion.combination):
        ns["memory"] = weights.adaptive_memory(B, N)
    return ns


# ----------------------------------------------------------------------------------------------
# running


@dataclass
class Outcome:
    """What :func:`run_points` computed: the curves (P, A, runs, T), the first run's positions and
    velocities at the snapshots (P, A, S, N, M), its paths (P, A, T, M), the divergence (None: no row
    diverged) and the frames (P, A, F, N, M) or None.
    """
    curves: Curves  # (P, A, runs, T)
    positions: np.ndarray  # (P, A, S, N, M) of the first run
    velocities: np.ndarray
    paths: dict  # PATHS -> (P, A, T, M) of the first run
    diverged: SimulationDiverged | None
    frames: tuple | None = None  # (positions, velocities) (P, A, F, N, M) of the first run every record_every iterations


def frame_iterations(cfg: Config) -> np.ndarray:
    """The iterations 0, k, 2k, ... < T at which simulation.record_every = k records a frame (none when k = 0).

    Parameters
    ----------
    cfg : Config
        The scenario.

    Returns
    -------
    numpy.ndarray
        The frame iterations (int64).
    """
    k = cfg.simulation.record_every
    return np.arange(0, cfg.simulation.iterations, k, dtype=np.int64) if k else np.zeros(0, np.int64)


def run_points(points: Sequence[Config], run_ids, chunk_runs: int | None = None, progress=None,
               base_dir: Path | None = None, inputs=(), stages=None) -> Outcome:
    """Simulate every point x algorithm x run; chunks of runs share one batch each (``stages``:
    the caller's stages, :func:`diffswarm.engine.insert`).

    Parameters
    ----------
    points : sequence of Config
        The points (one batch).
    run_ids : sequence of int
        The runs' indices.
    chunk_runs : int, optional
        Runs per batch (default :func:`default_chunk`).
    progress : progress bar, optional
        Bar advanced per iteration (default: none).
    base_dir : pathlib.Path, optional
        Directory of relative file names.
    inputs : sequence of Stage
        Caller stages run first.
    stages : optional
        The caller's stages placed around named ones.

    Returns
    -------
    Outcome
        The curves, snapshots, paths, frames and divergence.
    """
    cfg = points[0]
    P, A, n_runs, T = len(points), len(cfg.simulation.algorithms), len(run_ids), cfg.simulation.iterations
    N, M = cfg.network.nodes, cfg.network.dim
    curves = Curves(metric_names(cfg), P, A, n_runs, T)
    snaps = {s: j for j, s in enumerate(cfg.simulation.snapshots)}
    pos = np.full((P * A, len(snaps), N, M), np.nan)
    vel = np.full((P * A, len(snaps), N, M), np.nan)
    paths = {name: np.full((P * A, T, M), np.nan) for name in PATHS}
    if cfg.targets.list:
        paths["targets_path"] = np.full((P * A, T, cfg.n_targets, M), np.nan)
    every, n_frames = cfg.simulation.record_every, len(frame_iterations(cfg))
    frames = (np.full((P * A, n_frames, N, M), np.nan), np.full((P * A, n_frames, N, M), np.nan)) if every else None

    def build(ids, start):
        batch = make_batch(points, len(ids))
        gens = run_generators(cfg.simulation.seed, ids)
        ns = initial_state(points, batch, gens, base_dir)
        ns["rows"] = batch.rows(ids, cfg.simulation.seed)
        noise = NoiseStream(gens, (N, M), T)

        def snapshot(ns, i):  # x_{k,i}, v_{k,i}, w°(i) and the centroid of the first run of each (point, algorithm)
            if start != 0:
                return
            first = slice(None, None, len(ids))
            gone = ns["diverged"][first][:, None, None]  # a diverged row's positions are undefined
            x, v = np.where(gone, np.nan, ns["x"][first]), np.where(gone, np.nan, ns["v"][first])
            if i in snaps:
                pos[:, snaps[i]] = x
                vel[:, snaps[i]] = v
            if every and i % every == 0:
                frames[0][:, i // every] = x
                frames[1][:, i // every] = v
            paths["target_path"][:, i] = np.where(gone[:, 0], np.nan, ns["w_o"][first])
            if "targets_path" in paths:
                paths["targets_path"][:, i] = np.where(gone, np.nan, ns["targets"][first])
            counted = ns["faults"].counted()
            live = np.ones(x.shape[:2], bool) if counted is None else counted[first]
            with np.errstate(invalid="ignore", divide="ignore"):  # NaN when nobody is left
                paths["centroid_path"][:, i] = (x * live[..., None]).sum(axis=1) / live.sum(axis=1)[:, None]

        return (composition(cfg, batch, snapshot, inputs), ns, lambda: batch.tile(noise.next()),
                lambda b: batch.label(b, run_ids=ids))

    chunk = chunk_runs or default_chunk(cfg, n_runs, P * A)
    bar = progress if progress is not None else progress_bar.bar(0, "", False)
    diverged = engine.run_chunks(run_ids, chunk, build, T, curves, P, A, bar, stages)
    return Outcome(curves, pos.reshape(P, A, *pos.shape[1:]), vel.reshape(P, A, *vel.shape[1:]),
                   {k: v.reshape(P, A, T, *v.shape[2:]) for k, v in paths.items()}, diverged,
                   None if frames is None else tuple(f.reshape(P, A, n_frames, N, M) for f in frames))


def memory_needed(cfg: Config, P: int, n_runs: int, chunk_runs: int | None = None, keep_runs: bool = False):
    """({part: bytes}, {part: the config field behind it}) of a request of P points x n_runs runs: the
    batch's state and neighbour tables (one chunk of runs at a time), the recorded curves, the
    first run's snapshots, paths and frames, and the adaptive rule's pair memory.

    Parameters
    ----------
    cfg : Config
        The scenario.
    P : int
        Number of points.
    n_runs : int
        Runs per point and algorithm.
    chunk_runs : int, optional
        Runs per batch (default :func:`default_chunk`).
    keep_runs : bool
        Whether per-run curves are kept.

    Returns
    -------
    tuple of dict
        ``({part: bytes}, {part: config field})``.
    """
    A, N, M, T = len(cfg.simulation.algorithms), cfg.network.nodes, cfg.network.dim, cfg.simulation.iterations
    c = chunk_runs or default_chunk(cfg, n_runs, P * A)
    B = P * A * min(n_runs, c)
    if cfg.neighbors.rule == "nearest":
        K, tables = cfg.neighbors.n_nn + 1, 2
    else:  # one slot per link: twice the initial box's mean degree (the swarm compresses), at most N; measured
        # 34 bytes per slot at 10^6 nodes (index, use flag, distance, weights and their temporaries)
        ball = np.pi * cfg.neighbors.radius**2 if M == 2 else 4 / 3 * np.pi * cfg.neighbors.radius**3
        K, tables = int(min(N, max(8, 2 * N * ball / max(cfg.initial.size, 1e-9) ** M))), 6
    parts = {"state": 12 * B * N * M * 8, "neighbour tables": tables * B * N * K * 8,
             "curves": (2 if keep_runs else 1) * (len(metric_names(cfg)) + 2) * P * A * n_runs * T * 8,
             "snapshots": 2 * P * A * len(cfg.simulation.snapshots) * N * M * 8, "paths": 2 * P * A * T * M * 8,
             "frames": 2 * P * A * len(frame_iterations(cfg)) * N * M * 8}
    if any_adaptive((ALGORITHMS[a] for a in cfg.simulation.algorithms), cfg.diffusion.combination):
        parts["pair memory"] = B * N * N * 8
    if _clusters(cfg):  # adaptive clustering's pair distances and links (B N^2 each)
        parts["pair memory"] = parts.get("pair memory", 0) + B * N * N * 9
    fields = {"state": "network.nodes", "neighbour tables": "network.nodes", "curves": "simulation.iterations",
              "snapshots": "simulation.snapshots", "paths": "simulation.iterations", "pair memory": "network.nodes",
              "frames": "simulation.record_every"}
    if parts["curves"] >= max(parts.values()) and n_runs * P > T:
        fields["curves"] = "simulation.runs"
    return parts, fields


def default_chunk(cfg: Config, n_runs: int, rows_per_run: int = 1) -> int:
    """Runs per batch: all of them unless the (B, N, K, M) work arrays get large (~64 MB each), or
    the adaptive rule's pair memory (B N^2 values) passes a quarter of its limit.

    Parameters
    ----------
    cfg : Config
        The scenario.
    n_runs : int
        Runs of the request.
    rows_per_run : int
        Batch rows per run (points x algorithms).

    Returns
    -------
    int
        Runs per batch, between 1 and ``n_runs``.
    """
    N = cfg.network.nodes
    K = cfg.neighbors.n_nn if cfg.neighbors.rule == "nearest" else 32
    c = 8_000_000 // max(1, rows_per_run * N * K * cfg.network.dim)
    if any_adaptive((ALGORITHMS[a] for a in cfg.simulation.algorithms), cfg.diffusion.combination) or _clusters(cfg):
        c = min(c, weights.ADAPTIVE_MEMORY_LIMIT // 4 // max(1, rows_per_run * N * N * 8))
    return int(max(1, min(n_runs, c)))


def _clusters(cfg: Config) -> bool:
    """Does an algorithm of the scenario run adaptive clustering (and keep its pair memory)?"""
    return any(ALGORITHMS[a].order == "clustering" for a in cfg.simulation.algorithms)


# ----------------------------------------------------------------------------------------------
# front doors


def simulate(config: Config | None = None, algorithms: Sequence[str] | None = None, runs: int | Sequence[int] | None = None,
             iterations: int | None = None, seed: int | None = None, keep_runs: bool = False,
             progress: bool = False, chunk_runs: int | None = None, raise_on_divergence: bool = True,
             base_dir: str | Path | None = None, inputs=(), threads: int | str | None = None, stages=None) -> xr.Dataset:
    """Simulate a mobile adaptive network and return the run-averaged curves as an xarray Dataset.

    config: a :class:`Config` (default: the paper's setup). algorithms, runs, iterations, seed
    override the config's ``simulation`` section (:mod:`diffswarm.scenario.overrides`); ``runs``
    is a count (runs 0..runs-1) or explicit run ids (run j always uses child j of
    SeedSequence(seed), so ``runs=[7]`` reproduces run 7 of any larger study bit for bit).
    Snapshots at or past ``iterations`` are dropped. keep_runs adds per-run curves. ``base_dir``:
    where relative file names in the config (initial.file) are resolved. ``inputs``: stages of the
    time-varying inputs, run first each iteration (``target.trajectory_stage("name", ...)`` moves w°(i),
    ``faults.fault_stage("name", ...)`` sets the availability; :mod:`diffswarm.stages.target`,
    :mod:`diffswarm.stages.faults`). ``stages``: the caller's own stages placed before or after
    named ones, ``{"after": {"sense": fn}}`` (:func:`diffswarm.engine.insert`; a plain function
    reads the state by its argument names), checked before the first iteration. A row (algorithm,
    run) whose state turns non-finite stops alone: its MSD is +inf from then on
    (``diverged_at(point, algorithm, run)``, -1: never), every other row runs to the end, and
    :class:`SimulationDiverged` is raised with the whole Dataset as ``partial`` (or, with
    raise_on_divergence=False, the Dataset is returned with attribute ``diverged_at_iteration``).
    ``threads``: numba threads, a number or 'auto' (default: DIFFSWARM_THREADS, else 'auto', which
    gives way to other running work; :mod:`diffswarm.core.threads`); the numbers do not depend on it.

    Parameters
    ----------
    config : Config, optional
        The scenario (default ``diffswarm.presets.paper()``); read a file with
        :func:`diffswarm.load_config`.
    algorithms : sequence of str, optional
        Overrides ``simulation.algorithms``.
    runs : int or sequence of int, optional
        A run count or explicit run ids; overrides ``simulation.runs``.
    iterations : int, optional
        Overrides ``simulation.iterations`` (T).
    seed : int, optional
        Overrides ``simulation.seed``.
    keep_runs : bool
        Add per-run curves (a ``run`` dimension).
    progress : bool
        Show a progress bar.
    chunk_runs : int, optional
        Runs per batch (default: sized to the memory).
    raise_on_divergence : bool
        Raise :class:`SimulationDiverged` when a row diverges.
    base_dir : str or pathlib.Path, optional
        Directory of relative file names in the config.
    inputs : sequence of Stage
        Time-varying input stages, run first each iteration.
    threads : int or str, optional
        Numba threads, a number or ``"auto"``.
    stages : dict, optional
        The caller's stages around named ones (:func:`diffswarm.engine.insert`).

    Returns
    -------
    xarray.Dataset
        Curves of ``METRICS`` (``msd``, ``msd_db``, ``msd_se``, ``step_size``, ``neighbors``, ...)
        over (algorithm, iteration); ``capture``, ``captured`` and the tracking variables;
        ``diverged_at`` (algorithm, run); ``positions``, ``velocities`` (algorithm, snapshot, node,
        dim); ``target`` (dim); ``target_path``, ``centroid_path`` (algorithm, iteration, dim); with
        ``simulation.record_every`` also ``frame_positions``, ``frame_velocities``.

    Examples
    --------
    >>> import diffswarm
    >>> cfg = diffswarm.presets.paper().replace(**{"simulation.iterations": 30, "simulation.snapshots": [1]})
    >>> ds = diffswarm.simulate(cfg, algorithms=["atc"], runs=3, seed=7)
    >>> one = diffswarm.simulate(cfg, algorithms=["atc"], runs=[2], seed=7, keep_runs=True)
    >>> both = diffswarm.simulate(cfg, algorithms=["atc"], runs=3, seed=7, keep_runs=True)
    >>> bool((one.msd_run.sel(run=2) == both.msd_run.sel(run=2)).all())  # run 2 alone or among 3
    True
    """
    cfg = _config(config)
    return one_point(lambda: simulate_batch([cfg], algorithms, runs, iterations, seed, keep_runs, progress, chunk_runs,
                                            True, base_dir, inputs, threads, stages), raise_on_divergence)


def simulate_batch(points: Sequence[Config], algorithms=None, runs=None, iterations=None, seed=None, keep_runs: bool = False,
                   progress: bool = False, chunk_runs: int | None = None, raise_on_divergence: bool = True,
                   base_dir: str | Path | None = None, inputs=(), threads: int | str | None = None, stages=None) -> xr.Dataset:
    """Simulate several scenarios (points) that differ only in per-row parameters (mu, delta, xi,
    R, kappa, ...) and in their initial state and target, on one batch; the Dataset gains a
    ``point`` dimension. Row (p, a, r) equals point p simulated alone, bit for bit.

    Parameters
    ----------
    points : sequence of Config
        The scenarios.
    algorithms, runs, iterations, seed : optional
        As in :func:`simulate`, for every point.
    keep_runs, progress, chunk_runs, raise_on_divergence : optional
        As in :func:`simulate`.
    base_dir, inputs, threads, stages : optional
        As in :func:`simulate`.

    Returns
    -------
    xarray.Dataset
        The variables of :func:`simulate` with a leading ``point`` dimension.
    """
    overrides.flags("simulate", keep_runs=keep_runs, progress=progress, raise_on_divergence=raise_on_divergence)
    base_dir = overrides.base_dir("simulate", base_dir)
    inputs = overrides.stages("simulate", inputs)
    resolved, run_ids = overrides.apply_all(points, Config, EXAMPLE, runs=runs, iterations=iterations, seed=seed,
                                            algorithms=algorithms)
    chunk_runs = overrides.chunk(chunk_runs)
    threads = None if threads is None else threads_setting.parse(threads)
    cfg = resolved[0]
    budget.check(*memory_needed(cfg, len(resolved), len(run_ids), chunk_runs, keep_runs))
    bar = progress_bar.bar(cfg.simulation.iterations * _n_chunks(cfg, len(run_ids), chunk_runs, len(resolved)),
                           "diffswarm", progress)
    try:
        with threads_setting.use(threads):
            out = run_points(resolved, run_ids, chunk_runs, bar, None if base_dir is None else Path(base_dir), tuple(inputs), stages)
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


def _n_chunks(cfg, n_runs, chunk_runs, P):
    c = chunk_runs or default_chunk(cfg, n_runs, P * len(cfg.simulation.algorithms))
    return -(-n_runs // max(c, 1))


def dataset(out: Outcome, points: Sequence[Config], run_ids, keep_runs: bool) -> xr.Dataset:
    """The Dataset of a mobile simulation: curves over (point, algorithm, iteration) (see README),
    ``capture(point, algorithm, run)`` and the tracking variables (:func:`tracking_variables`), the first run's ``positions``/``velocities`` at the snapshots,
    and the target.

    Parameters
    ----------
    out : Outcome
        What :func:`run_points` computed.
    points : sequence of Config
        The points.
    run_ids : sequence of int
        The runs' indices.
    keep_runs : bool
        Keep the per-run curves.

    Returns
    -------
    xarray.Dataset
        The variables of :func:`simulate` over (point, algorithm, ...).
    """
    cfg = points[0]
    T = cfg.simulation.iterations
    dims = ("point", "algorithm", "run", "iteration")
    plain = {k: v for k, v in out.curves.values.items() if k in METRICS}
    data = curve_variables(plain, CURVE_DOCS, dims, keep_runs, se=("msd", "neighbors", "step_size"))
    if cfg.targets.list:  # several targets: absent otherwise, so earlier files are unchanged
        data.update(target_variables(out, points, keep_runs))
    data.update(tracking_variables(out.curves.values["centroid_distance"], out.curves.values["lag"], cfg.target.capture_radius))
    data["diverged_at"] = (("point", "algorithm", "run"), out.curves.diverged_at,
                           {"long_name": "iteration at which the run diverged (-1: it did not)"})
    snap_dims = ("point", "algorithm", "snapshot", "node", "dim")
    data["positions"] = (snap_dims, out.positions, {"long_name": "x_{k,i} of the first run"})
    data["velocities"] = (snap_dims, out.velocities, {"long_name": "v_{k,i} of the first run"})
    data["target"] = (("point", "dim"), np.array([c.w_o for c in points], float), {"long_name": "w°(-1), the start of the target"})
    path_dims = ("point", "algorithm", "iteration", "dim")
    data["target_path"] = (path_dims, out.paths["target_path"], {"long_name": "w°(i) of the first run"})
    data["centroid_path"] = (path_dims, out.paths["centroid_path"], {"long_name": "x-bar_i, the live honest nodes' centroid, of the first run"})
    if out.frames is not None:  # simulation.record_every > 0; absent otherwise, so earlier files are unchanged
        frame_dims = ("point", "algorithm", "frame", "node", "dim")
        data["frame_positions"] = (frame_dims, out.frames[0], {"long_name": "x_{k,i} of the first run at i = frame_iteration"})
        data["frame_velocities"] = (frame_dims, out.frames[1], {"long_name": "v_{k,i} of the first run at i = frame_iteration"})
    coords = {"point": np.arange(len(points)), "algorithm": list(cfg.simulation.algorithms), "iteration": np.arange(T),
              "run": np.asarray(run_ids, dtype=np.int64), "snapshot": np.asarray(cfg.simulation.snapshots, dtype=np.int64),
              "dim": np.arange(cfg.network.dim)}
    if cfg.targets.list:
        coords["task"] = np.arange(cfg.n_targets)
    if out.frames is not None:
        coords["frame_iteration"] = ("frame", frame_iterations(cfg), {"long_name": "iteration i of each frame (every simulation.record_every)"})
    attrs = attributes("diffswarm mobile adaptive network", cfg, cfg.simulation.seed, len(run_ids),
                       capture_radius=float(cfg.target.capture_radius), snapshot_run=int(run_ids[0]))
    if len(points) > 1:
        attrs["points"] = "\n# ---- next point ----\n".join(c.to_toml() for c in points)
    if out.diverged is not None:
        attrs["diverged_at_iteration"] = int(out.diverged.iteration)
        attrs["diverged"] = str(out.diverged)
    return describe(xr.Dataset(data, coords=coords, attrs=attrs), "mobile")


#: the per-run curves of several targets, and their long names
TARGET_DOCS = {
    "purity": "cluster purity: share of the combining links (k <- l, k counted) that join two nodes of the same task",
    "split": "fraction of runs in which every counted node is nearer its own target than any other",
    "msd_target": "MSD of each target's nodes, (1/n_j) sum_{k: task k = j} ||t_j(i) - w_{k,i}||^2",
    "at_target": "fraction of the counted nodes within target.capture_radius of each target (any task)",
}


def split_time(split: np.ndarray) -> np.ndarray:
    """The iteration from which the swarm stays split to the end of the run: the first i with
    split(j) = 1 for every j >= i; NaN when it is not split at the last iteration.

    Parameters
    ----------
    split : numpy.ndarray
        (..., T) 1 where split, 0 where not (NaN: undefined, counted as not split).

    Returns
    -------
    numpy.ndarray
        (...) float, the split iteration or NaN.
    """
    ok = np.nan_to_num(split, nan=0.0) > 0.5
    T = ok.shape[-1]
    # the last iteration that is not split; the split time is the one after it
    last_bad = np.where(~ok, np.arange(T), -1).max(axis=-1)
    return np.where(last_bad < T - 1, last_bad + 1, np.nan).astype(float)


def target_variables(out: Outcome, points: Sequence[Config], keep_runs: bool) -> dict:
    """The variables of a swarm with several targets (``targets.list``): purity, split and their
    per-run summaries, the curves per target (a ``target`` dimension), the targets and the tasks.

    Parameters
    ----------
    out : Outcome
        What :func:`run_points` computed.
    points : sequence of Config
        The points.
    keep_runs : bool
        Keep the per-run curves.

    Returns
    -------
    dict
        {name: (dims, values, attrs)}: ``purity``, ``split`` (point, algorithm, iteration);
        ``msd_target`` (with ``_db``, ``_se``), ``at_target`` (point, algorithm, task, iteration), task j
        being target j;
        ``split_time`` (point, algorithm, run) and ``split_time_mean``, ``split_fraction``,
        ``purity_final`` (its ``_se``) over (point, algorithm); ``targets`` (point, task, dim),
        ``targets_path`` (point, algorithm, iteration, task, dim) of the first run and ``node_task`` (node).
    """
    cfg = points[0]
    T, values = cfg.n_targets, out.curves.values
    dims = ("point", "algorithm", "run", "iteration")
    data = curve_variables({k: values[k] for k in TARGET_CURVES}, TARGET_DOCS, dims, keep_runs, se=("purity",), decibels=())
    tdims = ("point", "algorithm", "run", "task", "iteration")
    per = {name: np.stack([values[f"{name}_{j}"] for j in range(T)], axis=3) for name in ("msd_target", "at_target")}
    data.update(curve_variables(per, TARGET_DOCS, tdims, keep_runs, se=("msd_target", "at_target"), decibels=("msd_target",)))
    rd, ad = ("point", "algorithm", "run"), ("point", "algorithm")
    st = split_time(values["split"])
    data["split_time"] = (rd, st, {"long_name": "first iteration from which every counted node stays nearer its own target "
                                                "than any other, to the end of the run (NaN: not split at the end)"})
    data["split_time_mean"] = (ad, run_mean(st, axis=-1), {"long_name": "its mean over the runs that end split"})
    data["split_fraction"] = (ad, np.isfinite(st).mean(axis=-1), {"long_name": "fraction of runs that end split"})
    tail = values["purity"][..., -max(1, values["purity"].shape[-1] // 10):]
    final = run_mean(tail, axis=-1)  # each run's purity over the last tenth of its iterations
    data["purity_final"] = (ad, run_mean(final, axis=-1), {"long_name": "cluster purity over the last tenth of the iterations, run mean"})
    data["purity_final_se"] = (ad, run_se(final, axis=-1), {"long_name": "standard error of purity_final over runs"})
    if keep_runs:
        data["purity_final_run"] = (rd, final, {"long_name": "cluster purity over the last tenth of the iterations, per run"})
    data["targets"] = (("point", "task", "dim"), np.array([[t.position for t in c.targets.list] for c in points], float),
                       {"long_name": "t_j(-1), the start of every target"})
    data["targets_path"] = (("point", "algorithm", "iteration", "task", "dim"), out.paths["targets_path"],
                            {"long_name": "t_j(i) of the first run"})
    data["node_task"] = (("node",), target.assignment(cfg.network.nodes, T), {"long_name": "the target node k measures (k mod T)"})
    return data


def tracking_variables(dist: np.ndarray, lag: np.ndarray, radius: float) -> dict:
    """Capture and tracking per run and run-averaged, from the per-run centroid distance and lag
    (..., run, iteration): ``capture`` = the first iteration with ||x-bar_i - w°(i)|| <= radius
    (NaN: never), ``captured`` = the fraction of runs that capture, and after capture the mean
    centroid distance and the mean tracking lag (per run, and their run means).

    Parameters
    ----------
    dist : numpy.ndarray (P, A, runs, T)
        Per-run centroid distance ||x-bar_i - w°(i)||.
    lag : numpy.ndarray (P, A, runs, T)
        Per-run tracking lag.
    radius : float
        Capture radius.

    Returns
    -------
    dict
        {name: (dims, values, attrs)}: ``capture``, ``distance_after_capture``, ``tracking_lag``
        over (point, algorithm, run); ``captured``, ``capture_mean``,
        ``distance_after_capture_mean``, ``tracking_lag_mean`` over (point, algorithm).
    """
    inside = dist <= radius
    first = np.where(inside.any(-1), inside.argmax(-1), -1).astype(float)
    first[first < 0] = np.nan
    after = np.arange(dist.shape[-1]) >= np.where(np.isnan(first), np.inf, first)[..., None]
    d_after = run_mean(np.where(after, dist, np.nan), axis=-1)
    lag_after = run_mean(np.where(after, lag, np.nan), axis=-1)
    rd = ("point", "algorithm", "run")
    ad = ("point", "algorithm")
    return {
        "capture": (rd, first, {"long_name": f"first iteration with the centroid within {radius:g} of w°(i) (NaN: never)"}),
        "captured": (ad, np.isfinite(first).mean(axis=-1), {"long_name": "fraction of runs that capture"}),
        "capture_mean": (ad, run_mean(first, axis=-1), {"long_name": "mean capture iteration of the runs that capture"}),
        "distance_after_capture": (rd, d_after, {"long_name": "mean ||x-bar_i - w°(i)|| from capture on (NaN: no capture)"}),
        "distance_after_capture_mean": (ad, run_mean(d_after, axis=-1), {"long_name": "its mean over the runs that capture"}),
        "tracking_lag": (rd, lag_after, {"long_name": "mean tracking lag from capture on (time units; NaN: no capture or a still target)"}),
        "tracking_lag_mean": (ad, run_mean(lag_after, axis=-1), {"long_name": "its mean over the runs that capture"}),
    }


__all__ = ["simulate", "simulate_batch", "ALGORITHMS"]
