"""Static networks: Monte Carlo against the oracles (model.md 5, recipes 1-4), inputs, CLI."""

import numpy as np
import pytest

from diffswarm import ConfigError, StaticConfig, load_results, simulate_static, theory
from diffswarm.cli import STATIC_OUTPUTS, main
from diffswarm.scenario import load_config


def _cfg(**kw):
    return StaticConfig().replace(**kw)


def _within(sim, se, target, rel):
    """|sim/target - 1| <= rel, and the Monte Carlo error is small enough for that to mean something."""
    assert se / sim < rel / 3, f"Monte Carlo error {se / sim:.3f} too large for a {rel:.0%} test"
    assert abs(sim / target - 1) <= rel, (sim, target)


def test_recipe_1_single_node_gaussian():
    """M = 2, sigma_u^2 = 1, sigma_v^2 = 0.1, mu = 0.05: 5.556e-3 within 5 % from >= 1e5 post-burn-in samples."""
    cfg = _cfg(**{"simulation.algorithms": ["noncooperative"], "diffusion.mu": [0.05], "data.sigma_v2": [0.1],
                  "simulation.runs": 20, "simulation.iterations": 1000, "simulation.steady_fraction": 0.5})
    ds = simulate_static(cfg)  # 20 runs x 10 independent nodes x 500 iterations = 1e5 samples
    _within(float(ds.msd_steady[0]), float(ds.msd_steady_se[0]), 0.05 * 2 * 0.1 / (2 - 0.05 * 4), 0.05)
    assert float(ds.msd_steady_theory[0]) == pytest.approx(5.5556e-3, rel=1e-4)


def test_recipe_1_transient_rho():
    """MSD_i = 0.91^{i+1} (||w°||^2 - MSD_inf) + MSD_inf, within 3 standard errors at every iteration."""
    cfg = _cfg(**{"simulation.algorithms": ["noncooperative"], "diffusion.mu": [0.05], "data.sigma_v2": [0.1],
                  "simulation.runs": 400, "simulation.iterations": 40})
    ds = simulate_static(cfg)
    one = theory.single_node(0.05, M=2, sigma_v2=0.1, sigma_u2=1.0)
    expected = one.transient(1.0, 40)
    z = (ds.msd.values[0] - expected) / ds.msd_se.values[0]
    assert np.all(np.abs(z) < 3.5), z.round(2)
    np.testing.assert_allclose(ds.msd_theory.values[0], expected, rtol=1e-10)


def test_recipe_2_sphere():
    cfg = _cfg(**{"simulation.algorithms": ["noncooperative"], "data.regressors": "sphere", "data.taps": 3,
                  "diffusion.mu": [0.5], "data.sigma_v2": [0.1], "simulation.runs": 20, "simulation.iterations": 1100,
                  "simulation.steady_fraction": 0.9})
    ds = simulate_static(cfg)
    _within(float(ds.msd_steady[0]), float(ds.msd_steady_se[0]), 0.1, 0.05)


def test_recipe_3_q_form_atc():
    """Identity regressors: Monte Carlo against tier 2 (exact here), and the mean (1 - mu)^{i+1} w° within 3 s.e."""
    cfg = _cfg(**{"simulation.algorithms": ["atc"], "data.regressors": "identity", "diffusion.mu": [0.3],
                  "diffusion.combination": "uniform", "data.sigma_v2": np.linspace(0.05, 0.2, 10).tolist(),
                  "simulation.runs": 200, "simulation.iterations": 400, "simulation.steady_fraction": 0.8})
    ds = simulate_static(cfg)
    _within(float(ds.msd_steady[0]), float(ds.msd_steady_se[0]), float(ds.msd_steady_theory[0]), 0.03)
    w_o = np.ones(2) / np.sqrt(2)
    i = np.arange(12)
    expected = (1 - 0.3) ** (i + 1)[:, None, None] * w_o
    err = ds.w_error.values[0, :12]
    se = ds.w_error_se.values[0, :12]
    assert np.all(np.abs(err - expected) <= 3 * se + 1e-15)


@pytest.mark.parametrize("rule, sharing", [("uniform", "none"), ("metropolis", "uniform"),
                                           pytest.param("metropolis", "none", marks=pytest.mark.slow),
                                           pytest.param("uniform", "uniform", marks=pytest.mark.slow)])
def test_recipe_4_atc_gaussian(rule, sharing):
    """N = 10 geometric graph, mu = 0.05: Monte Carlo against tier 3 and tier 2 within 10 % (20 runs x 2000 samples)."""
    cfg = _cfg(**{"simulation.algorithms": ["atc", "cta"], "diffusion.combination": rule, "diffusion.share_data": sharing != "none", "diffusion.data_combination": "" if sharing == "none" else sharing,
                  "diffusion.mu": [0.05], "data.sigma_v2": np.linspace(0.05, 0.3, 10).tolist(),
                  "simulation.runs": 20, "simulation.iterations": 2400, "simulation.steady_fraction": 2000 / 2400})
    ds = simulate_static(cfg)
    for s in ("atc", "cta"):
        d = ds.sel(algorithm=s)
        _within(float(d.msd_steady), float(d.msd_steady_se), float(d.msd_steady_theory), 0.10)
        _within(float(d.msd_steady), float(d.msd_steady_se), float(d.msd_steady_lyapunov), 0.10)


def test_transient_and_tracking_match_theory():
    """The exact transient, including a jump of w° at i = 150, within 3.5 standard errors."""
    cfg = _cfg(**{"diffusion.mu": [0.05], "data.change_at": 150, "simulation.runs": 600, "simulation.iterations": 220,
                  "simulation.steady_fraction": 0.3})
    ds = simulate_static(cfg)
    for s in ds.algorithm.values:
        d = ds.sel(algorithm=s)
        z = (d.msd.values - d.msd_theory.values) / d.msd_se.values
        assert np.all(np.abs(z) < 3.5), (s, np.abs(z).max())
        assert d.msd.values[150] > 10 * d.msd.values[149]  # the jump is visible


def test_centralized_and_cooperation_ordering():
    ds = simulate_static(_cfg(**{"diffusion.mu": [0.05], "simulation.runs": 20, "simulation.iterations": 1500}))
    m = dict(zip(ds.algorithm.values, ds.msd_steady.values))
    assert m["centralized"] < m["atc"] < m["noncooperative"]


def test_adjacency_inputs(tmp_path):
    ring = np.roll(np.eye(6), 1, axis=1) + np.roll(np.eye(6), -1, axis=1)
    np.save(tmp_path / "ring.npy", ring)
    np.savetxt(tmp_path / "ring.csv", ring, delimiter=",")
    base = {"graph.kind": "adjacency", "simulation.runs": 3, "simulation.iterations": 50}
    a = simulate_static(_cfg(**base, **{"graph.adjacency": ring.tolist()}))
    b = simulate_static(_cfg(**base, **{"graph.adjacency_file": str(tmp_path / "ring.npy")}))
    c = simulate_static(_cfg(**base, **{"graph.adjacency_file": "ring.csv"}), base_dir=tmp_path)
    assert np.array_equal(a.msd.values, b.msd.values) and np.array_equal(a.msd.values, c.msd.values)
    np.testing.assert_allclose(a.A.values.sum(axis=0), 1.0)
    bad = ring.copy()
    bad[0, 1] = 0
    with pytest.raises(ConfigError, match="symmetric"):
        simulate_static(_cfg(**base, **{"graph.adjacency": bad.tolist()}))
    two = np.zeros((4, 4))
    two[0, 1] = two[1, 0] = two[2, 3] = two[3, 2] = 1
    with pytest.raises(ConfigError, match="not connected"):
        simulate_static(_cfg(**base, **{"graph.adjacency": two.tolist()}))
    with pytest.raises(ConfigError, match="one value or one per node"):
        simulate_static(_cfg(**{"diffusion.mu": [0.1, 0.2]}))


def test_unstable_config_is_refused():
    with pytest.raises(theory.UnstableError, match="unstable"):
        simulate_static(_cfg(**{"diffusion.mu": [0.9], "simulation.iterations": 10}))


def test_adaptive_rule_runs_without_theory():
    ds = simulate_static(_cfg(**{"diffusion.combination": "adaptive_relative_variance", "simulation.algorithms": ["atc"],
                                 "diffusion.mu": [0.05], "data.sigma_v2": np.linspace(0.01, 1.0, 10).tolist(),
                                 "simulation.runs": 10, "simulation.iterations": 800}))
    assert "msd_steady_theory" not in ds and "atc: its combine step (adaptive) has no fixed weights" in ds.attrs["theory_not_computed"]
    assert ds.msd.values[0, -1] < 0.01 * ds.msd.values[0, 0]


def test_static_cli(tmp_path, capsys):
    assert main(["config", "--preset", "static"]) == 0
    text = capsys.readouterr().out
    p = tmp_path / "s.toml"
    p.write_text(text.replace("runs = 50", "runs = 4").replace("iterations = 1500", "iterations = 300"))
    assert isinstance(load_config(p, StaticConfig), StaticConfig)
    out = tmp_path / "o"
    assert main(["static", str(p), "--out", str(out), "--quiet"]) == 0
    for name in STATIC_OUTPUTS:
        assert (out / name).stat().st_size > 0
    ds = load_results(out / "results.nc")
    assert {"msd", "msd_theory", "msd_steady", "msd_steady_theory"} <= set(ds.data_vars)
    assert "| atc |" in (out / "summary.md").read_text()
    p.write_text("[diffusion]\nmu = [-1.0]\n")
    assert main(["static", str(p), "--out", str(tmp_path / "o2")]) == 2
    assert "diffusion.mu[0]: must be > 0, got -1" in capsys.readouterr().err
