"""Theory (model.md section 3) against closed forms and against itself; recipes 5, 6, 9 of section 5."""

import numpy as np
import pytest

from diffswarm import theory
from diffswarm.stages.graph import random_geometric_graph, table_of
from diffswarm.stages.weights import as_matrix, combination_weights


def _A(adj, rule, var=None):
    t = table_of(adj)
    return as_matrix(*combination_weights(rule, t, None if var is None else var[None]), t)


@pytest.fixture(scope="module")
def graph10():
    return random_geometric_graph(10, 0.5, 3)[0]


def test_single_node_closed_forms():
    g = theory.single_node(0.05, M=2, sigma_v2=0.1, regressor="gaussian", sigma_u2=1.0)  # recipe 1
    assert g.msd == pytest.approx(0.05 * 2 * 0.1 / (2 - 0.05 * 4), rel=1e-12) and g.msd == pytest.approx(5.556e-3, rel=1e-3)
    assert g.rho == pytest.approx(0.91, rel=1e-12)
    assert theory.single_node(0.5, M=3, sigma_v2=0.1, regressor="sphere", sigma_u2=1.0).msd == pytest.approx(0.1, rel=1e-12)  # recipe 2
    assert theory.single_node(0.3, M=2, sigma_v2=0.2, regressor="identity", sigma_u2=1.0).msd == pytest.approx(0.3 * 2 * 0.2 / 1.7, rel=1e-12)
    with pytest.raises(theory.UnstableError, match="unstable"):
        theory.single_node(1.5, M=2, sigma_v2=0.1, regressor="gaussian", sigma_u2=1.0)


@pytest.mark.parametrize("regressor", ["gaussian", "sphere"])
def test_exact_recursion_reduces_to_single_node(regressor):
    """A = C = I: tier 3 is N copies of the single-node closed form, transient included."""
    N, M, mu, sv = 4, 3, 0.2, 0.1
    ex = theory.exact_msd(np.eye(N), np.eye(N), mu, sigma_v2=sv, sigma_u2=1.0, M=M, regressor=regressor, iterations=30, w_o=np.ones(M))
    one = theory.single_node(mu, M=M, sigma_v2=sv, regressor=regressor, sigma_u2=1.0)
    assert ex.network == pytest.approx(one.msd, rel=1e-10)
    np.testing.assert_allclose(ex.transient, one.transient(float(M), 30), rtol=1e-10)


@pytest.mark.parametrize("rule", ["uniform", "metropolis"])
@pytest.mark.parametrize("share", [False, True])
def test_tiers_agree_at_small_mu(graph10, rule, share):
    """Tier 1 vs tiers 2 and 3 at mu = 0.001 within 5 % (recipe 4); tier 2 vs tier 3 within 1 %."""
    A = _A(graph10, rule)
    C = _A(graph10, "uniform") if share else np.eye(10)
    sv = np.linspace(0.05, 0.3, 10)
    t1 = theory.first_order_msd(A, C, 0.001, sigma_v2=sv, sigma_u2=1.0, M=2)
    t2 = theory.lyapunov_msd(A, C, 0.001, theory.isotropic(np.ones(10), 2), sigma_v2=sv).network
    t3 = theory.exact_msd(A, C, 0.001, sigma_v2=sv, sigma_u2=1.0, M=2).network
    assert t1 == pytest.approx(t3, rel=0.05) and t2 == pytest.approx(t3, rel=0.01)


def test_cooperation_gain_recipe_5(graph10):
    """Metropolis at mu = 0.001: network MSD / non-cooperative MSD ~ 1/N within 5 % (oracles, not Monte Carlo)."""
    A = _A(graph10, "metropolis")
    sv = 0.1
    coop = theory.exact_msd(A, np.eye(10), 0.001, sigma_v2=sv, sigma_u2=1.0, M=2).network
    alone = theory.exact_msd(np.eye(10), np.eye(10), 0.001, sigma_v2=sv, sigma_u2=1.0, M=2).network
    assert coop / alone == pytest.approx(1 / 10, rel=0.05)


def test_hastings_is_optimal_recipe_6(rng):
    for seed in range(5):
        adj = random_geometric_graph(12, 0.45, 100 + seed)[0]
        sv = rng.uniform(0.01, 1.0, 12)
        t1 = {r: theory.first_order_msd(_A(adj, r, sv), np.eye(12), 0.01, sigma_v2=sv, sigma_u2=1.0, M=2) for r in ("hastings", "uniform", "metropolis")}
        assert t1["hastings"] <= t1["uniform"] and t1["hastings"] <= t1["metropolis"]
        # and it reaches the centralised optimum (mu M / 2) / sum sigma^-2
        assert t1["hastings"] == pytest.approx(0.01 * 2 / 2 / np.sum(1 / sv), rel=1e-10)


def test_perron_closed_forms(graph10):
    n = graph10.sum(1) + 1.0
    np.testing.assert_allclose(theory.perron_vector(_A(graph10, "uniform")), n / n.sum(), atol=1e-12)
    sv = np.linspace(0.1, 1, 10)
    mu, M = 0.002, 2
    # C = I, uniform A: MSD ~ (mu M / 2) sum n_k^2 sigma_k^2 / (sum n)^2 (model.md 3.3 corollary)
    expected = mu * M / 2 * np.sum(n**2 * sv) / n.sum() ** 2
    assert theory.first_order_msd(_A(graph10, "uniform"), np.eye(10), mu, sigma_v2=sv, sigma_u2=1.0, M=M) == pytest.approx(expected, rel=1e-12)


def test_mean_recursion_is_exact_for_left_stochastic_C(graph10):
    """E w~_{k,i} = (1 - mu sigma_u^2)^{i+1} w° for every k and any left-stochastic A and C (model.md 3.4)."""
    A, C = _A(graph10, "metropolis"), _A(graph10, "uniform")
    w_o = np.array([0.3, -1.2])
    m = theory.mean_error(A, C, 0.05, theory.isotropic(np.full(10, 2.0), 2), w_o=w_o, iterations=40)
    expected = (1 - 0.05 * 2.0) ** np.arange(1, 41)[:, None, None] * w_o
    np.testing.assert_allclose(m, np.broadcast_to(expected, m.shape), rtol=1e-12)


def test_stability_check(graph10):
    """A = C = I: the mean-square radius is the single-node rho = 1 - 2 mu + mu^2 (M + 2), the mean radius 1 - mu."""
    I = np.eye(10)
    r = theory.check_stability(I, I, 0.2, sigma_v2=0.1, sigma_u2=1.0, M=2)
    assert r["mean_square"] == pytest.approx(1 - 0.4 + 0.04 * 4, rel=1e-9) and r["mean"] == pytest.approx(0.8, rel=1e-12)
    with pytest.raises(theory.UnstableError, match="mean-square error recursion is unstable"):
        theory.check_stability(I, I, 0.6, sigma_v2=0.1, sigma_u2=1.0, M=2)  # mean stable (mu < 2), mean-square not (mu > 0.5)
    with pytest.raises(theory.UnstableError, match="mean error recursion is unstable"):
        theory.check_stability(I, I, 2.5, sigma_v2=0.1, sigma_u2=1.0, M=2)
    # cooperation can stabilise what a node alone cannot (stable nodes => stable network, not the converse)
    A = _A(graph10, "metropolis")
    assert theory.check_stability(A, I, 0.2, sigma_v2=0.1, sigma_u2=1.0, M=2)["mean_square"] < 0.76


def test_velocity_fixed_point_recipe_9(graph10, rng):
    A, C = _A(graph10, "uniform"), _A(graph10, "metropolis")
    V = rng.standard_normal((10, 2))
    delta, vg = 0.5, rng.standard_normal((10, 2))
    for _ in range(500):
        vg = A.T @ ((1 - delta) * vg + delta * C.T @ V)
    np.testing.assert_allclose(vg, theory.velocity_fixed_point(A, C, delta, V), atol=1e-12)
