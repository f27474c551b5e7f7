"""Engine: exact values, agreement with the naive reference, reproducibility by construction."""

import numpy as np
import pytest
from naive_reference import naive_run

import diffswarm
from diffswarm import presets
from diffswarm.core.rng import run_generators
from diffswarm.mobile import initial_state, make_batch
from diffswarm.stages.weights import COMBINATION_RULES


def test_first_iteration_msd_single_node_noise_free():
    """N = 1, kappa = 0: w_0 = mu u^T u w° exactly, so MSD_0 = ||(I - mu u^T u) w°||^2."""
    cfg = presets.paper().replace(**{"network.nodes": 1, "sensing.kappa": 0.0, "simulation.snapshots": [0]})
    ds = diffswarm.simulate(cfg, algorithms=["atc"], runs=[4], iterations=3)
    x0 = ds.positions.values[0, 0, 0]
    w_o = np.array(cfg.w_o)
    u = (w_o - x0) / np.linalg.norm(w_o - x0)
    expected = np.sum((w_o - 0.5 * u * (u @ w_o)) ** 2)
    assert ds.msd.values[0, 0] == pytest.approx(expected, rel=1e-13)


def test_first_iteration_expected_msd_with_noise():
    """N = 1: E[MSD_0 | x_0] = ||(I - mu u^T u) w°||^2 + mu^2 kappa rho^2; Monte Carlo within 3 standard errors."""
    cfg = presets.paper().replace(**{"network.nodes": 1, "simulation.snapshots": []})
    R = 4000
    ds = diffswarm.simulate(cfg, algorithms=["atc"], runs=R, iterations=1, keep_runs=True)
    cfg1 = cfg.replace(**{"simulation.algorithms": ["atc"]})
    st = initial_state([cfg1], make_batch([cfg1], R), run_generators(cfg.simulation.seed, range(R)))
    w_o = np.array(cfg.w_o)
    r = w_o - st["x"][:, 0]
    rho = np.linalg.norm(r, axis=1)
    u = r / rho[:, None]
    bias = np.sum((w_o - 0.5 * u * (u @ w_o)[:, None]) ** 2, axis=1)
    expected = np.mean(bias + 0.25 * cfg.sensing.kappa * rho**2)
    sim = ds.msd_run.values[0, :, 0]
    se = sim.std(ddof=1) / np.sqrt(R)
    assert abs(sim.mean() - expected) < 3 * se


def test_exact_counts_at_the_start(paper_small):
    """At i = 0 every node of the dense initial square has >= 4 neighbours within 6: ATC combines with exactly 4,
    sends 4 links x (2M + (1 + M) + M) scalars per node, and the initial speed is 1."""
    cfg, ds = paper_small
    atc = ds.sel(algorithm="atc")
    assert atc.neighbors.values[0] == 4.0
    assert atc.messages.values[0] == 50 * 4 * 9
    assert atc.mean_speed.values[0] == pytest.approx(1.0, abs=1e-12)
    assert np.all(ds.sel(algorithm="noncooperative").messages.values == 0)
    assert np.all(ds.sel(algorithm="noncooperative").neighbors.values == 0)


@pytest.mark.parametrize("alg", ["atc", "proposed", "vss", "selective", "noncooperative"])
def test_engine_matches_naive_reference(alg):
    """Same draws, independent per-node implementation: agreement to round-off through the transit phase.

    After arrival (i ~ 190) the compressed swarm chatters (model.md E16) and round-off grows chaotically,
    so the comparison stops at i = 150.
    """
    cfg = presets.paper().replace(**{"simulation.iterations": 150, "simulation.snapshots": []})
    ref = naive_run(cfg, alg, run_generators(cfg.simulation.seed, [2])[0])
    ds = diffswarm.simulate(cfg, algorithms=[alg], runs=[2])
    np.testing.assert_allclose(ds.msd.values[0], ref["msd"], rtol=1e-9)
    np.testing.assert_allclose(ds.step_size.values[0], ref["step_size"], rtol=1e-12)
    np.testing.assert_array_equal(ds.neighbors.values[0], ref["neighbors"])


def _per_run(ds):
    return {v: ds[v].values for v in ds.data_vars if v.endswith("_run")}


@pytest.mark.parametrize("backend", ["dense", "cells", "kdtree"])
@pytest.mark.parametrize("rule", ["nearest", "radius"])
def test_batch_invariance(backend, rule):
    """Run j simulated alone equals run j among many, bit for bit (and whatever the chunking)."""
    cfg = presets.paper().replace(**{"neighbors.backend": backend, "neighbors.rule": rule, "simulation.snapshots": [0]})
    algs = ["atc", "proposed"]
    many = diffswarm.simulate(cfg, algorithms=algs, runs=12, iterations=60, keep_runs=True)
    alone = diffswarm.simulate(cfg, algorithms=algs, runs=[7], iterations=60, keep_runs=True)
    chunked = diffswarm.simulate(cfg, algorithms=algs, runs=12, iterations=60, keep_runs=True, chunk_runs=5)
    for name, values in _per_run(many).items():
        assert np.array_equal(values[:, 7:8], _per_run(alone)[name], equal_nan=True), name
        assert np.array_equal(values, _per_run(chunked)[name], equal_nan=True), name
    if backend != "dense":  # and every backend gives the dense backend's numbers
        ref = diffswarm.simulate(cfg.replace(**{"neighbors.backend": "dense"}), algorithms=algs, runs=[7], iterations=60,
                                 keep_runs=True)
        assert np.array_equal(ref.msd_run.values, alone.msd_run.values)


@pytest.mark.parametrize("rule", sorted(COMBINATION_RULES))
def test_batch_invariance_every_combination_rule(rule):
    """The radius rule pads tables to the batch's largest degree: no rule's weights may depend on it."""
    cfg = presets.paper().replace(**{"neighbors.rule": "radius", "diffusion.combination": rule, "simulation.snapshots": []})
    many = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=12, iterations=60, keep_runs=True)
    alone = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=[7], iterations=60, keep_runs=True)
    assert np.array_equal(many.msd_run.values[:, 7:8], alone.msd_run.values)


def test_determinism_and_prefix():
    cfg = presets.paper()
    a = diffswarm.simulate(cfg, runs=4, iterations=80, keep_runs=True)
    b = diffswarm.simulate(cfg, runs=4, iterations=80, keep_runs=True)
    assert a.identical(b)
    short = diffswarm.simulate(cfg, runs=4, iterations=30, keep_runs=True)
    assert np.array_equal(short.msd_run.values, a.msd_run.values[..., :30])
    other = diffswarm.simulate(cfg, runs=4, iterations=30, seed=cfg.simulation.seed + 1, keep_runs=True)
    assert not np.array_equal(other.msd_run.values, short.msd_run.values)


def test_common_random_numbers():
    """Algorithms of one comparison share initial geometry (and noise)."""
    cfg = presets.paper().replace(**{"simulation.snapshots": [0]})
    ds = diffswarm.simulate(cfg, algorithms=["atc", "proposed", "noncooperative"], runs=2, iterations=5)
    p = ds.positions.values
    assert np.array_equal(p[0], p[1]) and np.array_equal(p[0], p[2])


def test_divergence_is_reported_and_partial_results_kept():
    cfg = presets.paper().replace(**{"diffusion.mu": 50.0})
    with pytest.raises(diffswarm.SimulationDiverged) as exc:
        diffswarm.simulate(cfg, algorithms=["atc"], runs=3, iterations=400)
    i = exc.value.iteration
    assert 0 < i < 400 and f"iteration {i}" in str(exc.value)
    part = exc.value.partial
    assert part.attrs["diverged_at_iteration"] == i == part.diverged_at.values.min()
    assert np.all(np.isfinite(part.msd.values[0, :i]))
    assert np.all(np.isposinf(part.msd.values[0, i:]))  # a diverged run is +inf from its divergence on


