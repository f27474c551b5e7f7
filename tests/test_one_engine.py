"""One engine for every network: per-row parameters, compositions, hooks, placement, overrides."""

import numpy as np
import pytest

import diffswarm
from diffswarm import ConfigError, engine, mobile, presets
from diffswarm.core.progress import bar
from diffswarm.core.record import Curves
from diffswarm.core.rng import NoiseStream, run_generators
from diffswarm.stages import faults, target
from diffswarm.stages.neighbors import Table
from diffswarm.stages.weights import adaptive_memory, adaptive_relative_variance

SHORT = {"simulation.iterations": 60, "simulation.snapshots": [0, 30]}


def _per_run(ds):
    return {v: ds[v].values for v in ds.data_vars if v.endswith("_run") or v in ("positions", "velocities", "capture")}


# ----------------------------------------------------------------------------------------------
# per-row parameters on the batch axis


def test_mixed_batch_equals_each_point_alone():
    """Points that differ in per-row values (mu, delta, xi, R, kappa, the VSS constants) and in their
    initial state and target share one batch; every row equals its point simulated alone, bit for bit."""
    base = presets.paper().replace(**SHORT)
    points = [
        base,
        base.replace(**{"diffusion.mu": 0.3, "diffusion.delta": 0.7, "motion.xi1": 0.6, "neighbors.radius": 4.5}),
        base.replace(**{"sensing.kappa": 0.02, "stepsize.mu_max": 0.8, "stepsize.alpha": 1.1, "motion.r": 1.5,
                        "selective.eta": 0.8, "motion.dt": 0.4}),
        base.replace(**{"initial.size": 6.0, "initial.centre": [2.0, 3.0], "target.position": [90.0, 140.0],
                        "initial.speed": 0.5}),
    ]
    mixed = mobile.simulate_batch(points, runs=3, keep_runs=True)
    assert mixed.sizes["point"] == 4
    for p, cfg in enumerate(points):
        alone = diffswarm.simulate(cfg, runs=3, keep_runs=True)
        for name, values in _per_run(alone).items():
            assert np.array_equal(mixed[name].values[p], values, equal_nan=True), (p, name)
    # and the points do differ: the per-row values are not ignored
    for p in range(1, 4):
        assert not np.array_equal(mixed.msd_run.values[p], mixed.msd_run.values[0])


def test_points_that_change_shapes_or_code_paths_are_refused():
    base = presets.paper()
    with pytest.raises(ConfigError, match="neighbors.n_nn: point 1 has 3"):
        mobile.simulate_batch([base, base.replace(**{"neighbors.n_nn": 3})], runs=1, iterations=5)
    with pytest.raises(ConfigError, match="motion.h"):
        mobile.simulate_batch([base, base.replace(**{"motion.h": "saturated"})], runs=1, iterations=5)


# ----------------------------------------------------------------------------------------------
# compositions: CTA, centralised and adaptive weights on mobile networks


def _watch(cfg, R, watch):
    """Run the mobile composition of cfg for R runs with an observer ``watch(ns, i)``."""
    gens = run_generators(cfg.simulation.seed, range(R))
    batch = mobile.make_batch([cfg], R)
    ns = mobile.initial_state([cfg], batch, gens)
    noise = NoiseStream(gens, (cfg.network.nodes, cfg.network.dim), cfg.simulation.iterations)
    comp = mobile.composition(cfg, batch, watch)
    T = cfg.simulation.iterations
    engine.run(comp, ns, lambda: batch.tile(noise.next()), T, Curves(mobile.METRICS, 1, batch.size // R, R, T),
               slice(None), 1, batch.size // R, str, bar(0, "", False))
    return batch


def test_centralized_mobile_network_holds_one_estimate():
    """Centralised: every node holds the fusion centre's w and v^g, combines with all N - 1 others."""
    cfg = presets.paper().replace(**{"simulation.algorithms": ["centralized"], "simulation.iterations": 40, "simulation.snapshots": []})
    spread = []
    _watch(cfg, 2, lambda ns, i: spread.append((np.ptp(ns["w"], axis=1).max(), np.ptp(ns["vg"], axis=1).max())))
    assert max(s for s, _ in spread) == 0.0 and max(s for _, s in spread) == 0.0
    ds = diffswarm.simulate(cfg, runs=2, iterations=250)
    assert np.all(ds.neighbors.values == cfg.network.nodes - 1)
    assert np.all(np.isfinite(ds.capture.values))


def test_cta_and_atc_differ_and_both_arrive():
    ds = diffswarm.simulate(presets.paper(), algorithms=["atc", "cta"], runs=3, iterations=240, keep_runs=True)
    assert np.all(np.isfinite(ds.capture.values))
    assert not np.array_equal(ds.msd_run.values[0], ds.msd_run.values[1])


def test_adaptive_memory_is_kept_per_pair_of_node_identities():
    """A neighbour that leaves and returns resumes its memory; a pair never linked starts at its first value."""
    nu = np.array([[0.25]])
    psi = np.array([[[1.0, 0.0], [3.0, 0.0], [0.0, 2.0]]])
    w_prev = np.zeros((1, 3, 2))
    only = lambda l: Table.from_padded(np.array([[[l], [1], [2]]]), np.array([[[True], [False], [False]]]))  # noqa: E731
    mem = adaptive_memory(1, 3)
    _, _, mem = adaptive_relative_variance(only(1), psi, w_prev, mem, nu)  # node 0 hears node 1
    assert mem[0, 0, 1] == 9.0 and mem[0, 0, 0] == 1.0 and np.isnan(mem[0, 0, 2])
    _, _, mem = adaptive_relative_variance(only(2), 2 * psi, w_prev, mem, nu)  # node 1 gone, node 2 new
    assert mem[0, 0, 1] == 9.0 and mem[0, 0, 2] == 16.0 and mem[0, 0, 0] == 0.75 * 1.0 + 0.25 * 4.0
    a_self, a_nbr, mem = adaptive_relative_variance(only(1), psi, w_prev, mem, nu)  # node 1 returns
    assert mem[0, 0, 1] == 9.0  # 0.75 * 9 + 0.25 * 9: resumed, not restarted
    g_self = 0.75 * 1.75 + 0.25 * 1.0
    assert a_self[0, 0] == pytest.approx((1 / g_self) / (1 / g_self + 1 / 9.0))
    assert a_nbr[0] == pytest.approx((1 / 9.0) / (1 / g_self + 1 / 9.0))


def test_adaptive_rule_is_refused_with_cta():
    with pytest.raises(ConfigError, match="not defined for 'cta'"):
        presets.paper().replace(**{"diffusion.combination": "adaptive_relative_variance", "simulation.algorithms": ["cta"]})


# ----------------------------------------------------------------------------------------------
# time-varying inputs enter the step as data: the hooks


def _with_stages(cfg, R, extra, watch=None):
    """Simulate cfg for R runs with ``extra`` stages run first each iteration; returns the msd curves (A, R, T)."""
    gens = run_generators(cfg.simulation.seed, range(R))
    batch = mobile.make_batch([cfg], R)
    ns = mobile.initial_state([cfg], batch, gens)
    ns["rows"] = batch.rows(range(R), cfg.simulation.seed)
    noise = NoiseStream(gens, (cfg.network.nodes, cfg.network.dim), cfg.simulation.iterations)
    comp = mobile.composition(cfg, batch, watch)
    comp = engine.Composition(tuple(extra) + comp.stages, comp.metrics, comp.guard, comp.carry, comp.observers)
    T, A = cfg.simulation.iterations, len(cfg.simulation.algorithms)
    curves = Curves(mobile.METRICS, 1, A, R, T)
    engine.run(comp, ns, lambda: batch.tile(noise.next()), T, curves, slice(None), 1, A, str, bar(0, "", False))
    return curves.values["msd"][0]


def test_identity_hooks_change_nothing():
    """The static trajectory and the 'none' fault model as explicit stages give the engine's numbers bit for bit."""
    cfg = presets.paper().replace(**SHORT)
    hooks = [target.trajectory_stage("static"), faults.fault_stage("none")]
    ds = diffswarm.simulate(cfg, runs=3, keep_runs=True)
    assert np.array_equal(_with_stages(cfg, 3, hooks), ds.msd_run.values)
    assert np.array_equal(diffswarm.simulate(cfg, runs=3, keep_runs=True, inputs=hooks).msd_run.values, ds.msd_run.values)


def test_a_moving_target_enters_as_data():
    """A trajectory stage moves w°(i); sensing and the MSD follow it (here: a target that jumps)."""
    cfg = presets.paper().replace(**{"simulation.iterations": 80, "simulation.algorithms": ["atc"], "simulation.snapshots": []})
    w0, w1 = np.array([[120.0, 120.0]] * 2), np.array([[120.0, 60.0]] * 2)
    jump = target.trajectory_stage("jump", w_before=w0, w_after=w1, change_at=40)
    seen = []
    msd = _with_stages(cfg, 2, [jump], lambda ns, i: seen.append(ns["w_o"][0].copy()))
    assert np.array_equal(seen[39], [120.0, 120.0]) and np.array_equal(seen[40], [120.0, 60.0])
    assert msd[0, :, 40].min() > 50 * msd[0, :, 39].max()  # 60 away from the estimate all at once


def test_failed_nodes_neither_communicate_nor_move():
    """A fault stage that kills node 0: it leaves every table and stays where it is."""
    cfg = presets.paper().replace(**{"simulation.iterations": 30, "simulation.algorithms": ["atc"], "simulation.snapshots": []})

    fault = faults.with_reset([faults.fault_stage("scheduled", nodes=[0], at=0)])
    x0, tables = [], []
    _with_stages(cfg, 2, fault, lambda ns, i: (x0.append(ns["x_next"][:, 0].copy()), tables.append(ns["table"])))
    assert all(np.array_equal(x, x0[0]) for x in x0)
    for t in tables:
        idx, valid = t.padded()
        assert not valid[:, 0].any()  # node 0 hears nobody
        assert not (valid & (idx == 0)).any()  # and nobody hears node 0


# ----------------------------------------------------------------------------------------------
# initial placement


def _start(changes, runs=3, **kw):
    cfg = presets.paper().replace(**{"simulation.snapshots": [0], "simulation.algorithms": ["atc"], **changes})
    ds = diffswarm.simulate(cfg, runs=runs, iterations=2, keep_runs=True, **kw)
    return ds


def test_default_placement_is_the_seeds_box():
    """initial.placement = 'box' with the defaults is x_{k,0} = 10 U, exactly as before the option existed."""
    U = np.random.Generator(np.random.PCG64(np.random.SeedSequence(2016, spawn_key=(0,)))).random((50, 2))
    assert np.array_equal(_start({}).positions.values[0, 0], 10.0 * U)
    explicit = _start({"initial.centre": [5.0, 5.0], "initial.size": 10.0})
    assert np.array_equal(explicit.positions.values, _start({}).positions.values)


@pytest.mark.parametrize("dim", [2, 3])
def test_box_and_disc(dim):
    c = [40.0, -10.0, 7.0][:dim]
    box = _start({"network.dim": dim, "network.nodes": 400, "initial.centre": c, "initial.size": 8.0}).positions.values[0, 0]
    assert np.all(np.abs(box - c) <= 4.0) and np.all(np.abs(box.mean(0) - c) < 0.5)
    disc = _start({"network.dim": dim, "network.nodes": 4000, "initial.placement": "disc", "initial.centre": c,
                   "initial.size": 8.0}).positions.values[0, 0]
    r2 = ((disc - c) ** 2).sum(-1)
    assert r2.max() <= 16.0 + 1e-12
    # uniform in the disc / ball of radius 4: E r^2 = 16 M / (M + 2); 4 standard errors
    se = r2.std(ddof=1) / np.sqrt(r2.size)
    assert abs(r2.mean() - 16.0 * dim / (dim + 2)) < 4 * se
    assert np.all(np.abs(disc.mean(0) - c) < 4 * disc.std(0) / np.sqrt(disc.shape[0]))


def test_placement_from_a_file(tmp_path):
    x = np.random.default_rng(3).random((50, 2)) * 20
    np.save(tmp_path / "x.npy", x)
    np.savetxt(tmp_path / "x.csv", x, delimiter=",")
    a = _start({"initial.placement": "file", "initial.file": str(tmp_path / "x.npy")})
    b = _start({"initial.placement": "file", "initial.file": "x.csv"}, base_dir=tmp_path)
    assert np.array_equal(a.positions.values[0, 0], x)
    np.testing.assert_allclose(b.positions.values[0, 0], x, rtol=1e-15)
    np.savetxt(tmp_path / "bad.csv", x[:10], delimiter=",")
    with pytest.raises(ConfigError, match="initial.file: must hold network.nodes x network.dim = 50 x 2"):
        _start({"initial.placement": "file", "initial.file": "bad.csv"}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match="initial.file: placement 'file' needs a file"):
        _start({"initial.placement": "file"})


def test_fixed_placement_is_shared_and_leaves_the_noise_alone():
    """draw = 'fixed': one placement for every run (from initial.seed); each run keeps its own
    velocities and noise, which no placement option changes."""
    per_run = _start({}, runs=4)
    fixed = _start({"initial.draw": "fixed", "initial.seed": 5}, runs=4)
    disc = _start({"initial.placement": "disc"}, runs=4)
    x_runs = [diffswarm.simulate(presets.paper().replace(**{"initial.draw": "fixed", "initial.seed": 5,
                                                           "simulation.snapshots": [0]}),
                                 algorithms=["atc"], runs=[j], iterations=1).positions.values[0, 0] for j in range(3)]
    assert np.array_equal(x_runs[0], x_runs[1]) and np.array_equal(x_runs[0], x_runs[2])
    other_seed = _start({"initial.draw": "fixed", "initial.seed": 6}, runs=1)
    assert not np.array_equal(other_seed.positions.values[0, 0], x_runs[0])
    assert not np.array_equal(per_run.positions.values, fixed.positions.values)
    for ds in (fixed, disc):
        assert np.array_equal(ds.velocities.values, per_run.velocities.values)


def test_initial_estimates_and_velocity_estimate():
    """w_{-1} = w° with kappa = 0 keeps the estimate at the target from the start; v^g_{-1} = 0
    gives v^g_{k,0} = delta sum_l c_lk v_{l,0} (with v^g_{-1} = v_0 it differs)."""
    at_target = _start({"initial.w": [120.0, 120.0], "sensing.kappa": 0.0})
    assert at_target.msd.values[0, 0] < 1e-20 < _start({"sensing.kappa": 0.0}).msd.values[0, 0]
    cfg = presets.paper().replace(**{"simulation.iterations": 1, "simulation.algorithms": ["noncooperative"],
                                     "initial.vg": "zero", "simulation.snapshots": []})
    seen = []
    _watch(cfg, 1, lambda ns, i: seen.append((ns["vg"].copy(), ns["v"].copy())))
    vg, v = seen[0]
    np.testing.assert_allclose(vg, cfg.diffusion.delta * v, rtol=1e-15)  # non-cooperative: c_kk = 1


# ----------------------------------------------------------------------------------------------
# one override path


def test_overrides_accept_any_integer_and_refuse_the_rest():
    cfg = presets.paper()
    ds = diffswarm.simulate(cfg, runs=np.int64(2), iterations=np.int64(60))
    assert ds.snapshot.values.tolist() == [1, 50] and ds.sizes["run"] == 2
    with pytest.raises(ConfigError, match="runs: must be an integer, got 2.5"):
        diffswarm.simulate(cfg, runs=2.5)
    with pytest.raises(ConfigError, match="runs: must be an integer, got '3'"):
        diffswarm.simulate(cfg, runs="3")
    with pytest.raises(ConfigError, match="chunk_runs: must be an integer >= 1, got -1"):
        diffswarm.simulate(cfg, runs=2, iterations=3, chunk_runs=-1)
    with pytest.raises(ConfigError, match="config: must be a diffswarm scenario"):
        diffswarm.simulate(config="paper")
    st = diffswarm.simulate_static(presets.static(), runs=np.int64(2), iterations=np.int64(20), algorithms=["atc"])
    assert st.sizes["run"] == 2 and st.algorithm.values.tolist() == ["atc"]


def test_cli_run_overrides(tmp_path, capsys):
    from diffswarm.cli import main

    p = tmp_path / "s.toml"
    p.write_text("[simulation]\nruns = 7\n")
    out = tmp_path / "o"
    assert main(["run", str(p), "--out", str(out), "--quiet", "--runs", "2", "--iterations", "30", "--seed", "5",
                 "--set", "motion.xi1=0.4", "--set", 'simulation.algorithms=["atc", "cta"]']) == 0
    ds = diffswarm.load_results(out / "results.nc")
    cfg = diffswarm.Config.from_toml(ds.attrs["config"])
    assert (cfg.simulation.runs, cfg.simulation.iterations, cfg.simulation.seed, cfg.motion.xi1) == (2, 30, 5, 0.4)
    assert ds.algorithm.values.tolist() == ["atc", "cta"] and ds.snapshot.values.tolist() == [1]
    for bad, needle in ((["--set", "motion.xi1"], "--set: expected section.key=value"),
                        (["--set", "motion.xi1=-1"], "motion.xi1: must be >= 0, got -1"),
                        (["--iterations", "0"], "--iterations: must be an integer >= 1 and <= 1000000000, got 0")):
        assert main(["run", str(p), "--out", str(tmp_path / "x"), "--quiet", *bad]) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


# ----------------------------------------------------------------------------------------------
# the review's cases


def test_mixed_batch_with_interleaved_algorithm_groups():
    """Five algorithms x two points: the row groups of ATC-order algorithms are not contiguous."""
    base = presets.paper().replace(**{**SHORT, "simulation.algorithms": ["atc", "cta", "proposed", "centralized", "noncooperative"]})
    points = [base, base.replace(**{"diffusion.mu": 0.3, "diffusion.delta": 0.4, "neighbors.radius": 5.0})]
    mixed = mobile.simulate_batch(points, runs=2, keep_runs=True)
    for p, cfg in enumerate(points):
        for a, name in enumerate(cfg.simulation.algorithms):
            alone = diffswarm.simulate(cfg, algorithms=[name], runs=2, keep_runs=True)
            for var, values in _per_run(alone).items():
                assert np.array_equal(mixed[var].values[p, a], values[0], equal_nan=True), (p, name, var)


def test_static_network_with_a_failed_node():
    """A dead node leaves the fixed graph: the remaining weights still sum to one (so the estimates
    stay unbiased), and its own estimate stays where it was."""
    from diffswarm.stages.faults import Availability

    def node0_dead(i, ctx):
        alive = np.ones((ctx.B, ctx.N), bool)
        alive[:, 0] = False
        return Availability(alive=alive)

    faults.FAULT_MODELS["node0-dead"] = node0_dead
    try:
        cfg = presets.static().replace(**{"simulation.runs": 20, "simulation.iterations": 800, "simulation.algorithms": ["atc", "cta"]})
        ds = diffswarm.simulate_static(cfg, inputs=[faults.fault_stage("node0-dead")])
    finally:
        faults.FAULT_MODELS.pop("node0-dead")
    err = ds.w_error.values[:, -200:, 1:].mean(axis=1)  # live nodes, late mean error: zero within noise
    se = ds.w_error_se.values[:, -200:, 1:].mean(axis=1)
    assert np.all(np.abs(err) < 5 * se + 1e-3)
    np.testing.assert_allclose(ds.w_error.values[:, -1, 0], ds.w_error.values[:, 0, 0])  # node 0: w stays at 0


def test_corrupted_data_and_links_decided_by_identity():
    from diffswarm.stages import neighbors, sensing

    x = np.random.default_rng(2).random((2, 20, 2)) * 6
    w_o = np.full((2, 2), 120.0)
    z = np.random.default_rng(3).standard_normal((2, 20, 2))
    scale = np.ones((2, 20))
    scale[:, 5] = 10.0
    kappa, zero = np.full(2, 0.01), np.zeros(2)
    clean = sensing.RangeDirection.observe(x, w_o, z, kappa, zero, 1e-9)
    dirty = sensing.RangeDirection.observe(x, w_o, z, kappa, zero, 1e-9, scale)
    np.testing.assert_allclose(dirty.sig2_true[:, 5], 100 * clean.sig2_true[:, 5])
    assert np.array_equal(dirty.sig2_true[:, :5], clean.sig2_true[:, :5])
    np.testing.assert_allclose(dirty.dn[:, 5] - clean.sig2_true[:, 5] ** 0.5 * 0, dirty.dn[:, 5])  # shapes agree
    assert not np.allclose(dirty.dn[:, 5], clean.dn[:, 5])
    table = neighbors.geometric(x, "radius", 3.0, 4).table
    no_link_to_3 = lambda t: t.nbr % t.N != 3  # noqa: E731  (decided by who the neighbour is)
    cut = neighbors.available(table, None, no_link_to_3)
    l = table.nbr % table.N
    assert not (cut.valid & (l == 3)).any() and (table.valid & (l == 3)).any()


def test_review_refusals():
    from diffswarm.algorithms import ALGORITHMS, Algorithm, register

    with pytest.raises(ConfigError, match="simulation.algorithms\\[0\\]: must be one of"):
        diffswarm.simulate_static(presets.static(), algorithms=["selective"], runs=2, iterations=5)
    register(Algorithm("my-cta", "a CTA of my own", order="cta"))
    try:
        with pytest.raises(ConfigError, match="not defined for 'my-cta'"):
            presets.paper().replace(**{"diffusion.combination": "adaptive_relative_variance", "simulation.algorithms": ["my-cta"]})
    finally:
        ALGORITHMS.pop("my-cta")
    with pytest.raises(ConfigError, match="chunk_runs: must be an integer >= 1, got -1"):
        diffswarm.simulate_static(presets.static(), runs=2, iterations=5, chunk_runs=-1)
    ds = diffswarm.simulate(presets.paper(), runs=2, iterations=5, seed=np.int64(3))
    assert ds.attrs["seed"] == "3"
    from diffswarm.scenario import overrides

    cfg, _ = overrides.apply(presets.paper(), sets=["simulation.iterations=100"])
    assert cfg.simulation.snapshots == (1, 50)


def test_static_divergence_keeps_what_it_computed():
    cfg = presets.static().replace(**{"diffusion.combination": "adaptive_relative_variance", "simulation.algorithms": ["atc"],
                                     "diffusion.mu": [40.0], "simulation.runs": 2, "simulation.iterations": 400})
    ds = diffswarm.simulate_static(cfg, raise_on_divergence=False)
    i = ds.attrs["diverged_at_iteration"]
    assert 0 < i < 400 and np.all(np.isfinite(ds.msd.values[0, :i])) and np.all(np.isposinf(ds.msd.values[0, i:]))
    assert i == ds.diverged_at.values.min()
    with pytest.raises(diffswarm.SimulationDiverged):
        diffswarm.simulate_static(cfg)


def test_static_points_share_one_batch():
    """Static points with their own steps, noise, regressor variances, weights and w° on one batch
    equal each point alone, bit for bit; a point with another graph is refused."""
    from diffswarm.static import simulate_static_batch

    base = presets.static().replace(**{"simulation.runs": 3, "simulation.iterations": 80, "data.change_at": 40})
    points = [base,
              base.replace(**{"diffusion.mu": np.linspace(0.02, 0.06, 10).tolist(), "data.sigma_v2": [0.2]}),
              base.replace(**{"diffusion.combination": "uniform", "diffusion.share_data": True, "diffusion.data_combination": "uniform", "data.sigma_u2": [1.5],
                              "data.w_o": [1.0, -0.5], "data.w_o_after": [0.0, 2.0]})]
    mixed = simulate_static_batch(points, keep_runs=True)
    for p, cfg in enumerate(points):
        alone = diffswarm.simulate_static(cfg, keep_runs=True)
        for var in ("msd_run", "w_error", "msd_theory", "A", "C"):
            assert np.array_equal(mixed[var].values[p], alone[var].values, equal_nan=True), (p, var)
    assert not np.array_equal(mixed.msd_run.values[0], mixed.msd_run.values[1])
    with pytest.raises(ConfigError, match="another graph"):
        simulate_static_batch([base, base.replace(**{"graph.seed": 7})], runs=2)
    with pytest.raises(ConfigError, match="data.taps"):
        simulate_static_batch([base, base.replace(**{"data.taps": 3})], runs=2)


def test_static_divergence_on_the_command_line(tmp_path, capsys):
    from diffswarm.cli import main

    p = tmp_path / "d.toml"
    p.write_text('[diffusion]\ncombination = "adaptive_relative_variance"\nmu = [40.0]\n'
                 '[simulation]\nalgorithms = ["atc"]\nruns = 2\niterations = 400\n')
    assert main(["static", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "at iteration" in err and "static network" in err
    assert "diverged_at_iteration" in diffswarm.load_results(tmp_path / "o" / "results.nc").attrs
