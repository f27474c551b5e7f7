"""The theory's inputs (issue 22, items 1 and 8): every entry point checks A (left-stochastic) and
C (nonnegative) and names the problem; theory.combination_matrix gives the A (or C) that a static
simulation uses for every combination rule; the theory namespace is its API."""

import dataclasses
import inspect

import numpy as np
import pytest

from diffswarm import StaticConfig, theory
from diffswarm.stages.orders import Recursion
from diffswarm.stages.weights import ADAPTIVE_RULE, COMBINATION_RULES
from diffswarm.static import resolve, simulate_static_batch

# 5 nodes, node 0 linked to 1 and 2: column 0 of 0.3 * ADJ sums to 0.6 (the example)
ADJ = np.zeros((5, 5))
for l, k in [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3), (3, 4)]:
    ADJ[l, k] = ADJ[k, l] = 1
N, M = 5, 2
I = np.eye(N)
R = theory.isotropic(np.ones(N), M)
LEFT = r"A must be left-stochastic: a_lk >= 0, sum_l a_lk = 1"

# every public theory entry point that takes A (and C): name -> call(A, C)
CALLS = {
    "error_recursion": lambda A, C: theory.error_recursion(A, C, 0.02, R, sigma_v2=0.1),
    "error_recursion_radius": lambda A, C: theory.error_recursion_radius(A, C, 0.02, R),
    "lyapunov_msd": lambda A, C: theory.lyapunov_msd(A, C, 0.02, R, sigma_v2=0.1),
    "exact_msd": lambda A, C: theory.exact_msd(A, C, 0.02, sigma_u2=1.0, sigma_v2=0.1, M=M),
    "mean_error": lambda A, C: theory.mean_error(A, C, 0.02, R, w_o=np.ones(M), iterations=3),
    "check_stability": lambda A, C: theory.check_stability(A, C, 0.02, sigma_u2=1.0, sigma_v2=0.1, M=M),
    "first_order_msd": lambda A, C: theory.first_order_msd(A, C, 0.02, sigma_u2=1.0, sigma_v2=0.1, M=M),
    "first_order_tracking_msd": lambda A, C: theory.first_order_tracking_msd(A, C, 0.02, sigma_u2=1.0, sigma_v2=0.1, M=M, Q=1e-4),
    "optimal_tracking_step": lambda A, C: theory.optimal_tracking_step(A, C, sigma_u2=1.0, sigma_v2=0.1, M=M, Q=1e-4, tier="first_order"),
    "ExactRecursion": lambda A, C: theory.ExactRecursion(A, C, 0.02, 0.1, 1.0, M),
    "velocity_fixed_point": lambda A, C: theory.velocity_fixed_point(A, C, 0.5, np.ones((N, M))),
    "perron_vector": lambda A, C: theory.perron_vector(A),
    "multitask_msd": lambda A, C: theory.multitask_msd(A, C, 0.02, sigma_u2=1.0, sigma_v2=0.1, M=M, w_o=np.ones(M)),
    "isotropic_msd": lambda A, C: theory.isotropic_msd(A, C, 0.02, sigma_u2=1.0, sigma_v2=0.1, M=M),
}
TAKES_C = [n for n in CALLS if "C" in inspect.signature(getattr(theory, n)).parameters]


def test_every_entry_point_that_takes_A_is_checked_here():
    """Adding a theory function with an A argument without listing it above fails this test."""
    def params(obj):
        try:
            return inspect.signature(obj).parameters
        except ValueError:  # an exception class
            return {}

    takes_A = {n for n in theory.__all__ if n != "check_weights" and "A" in params(getattr(theory, n))}
    assert takes_A == set(CALLS)


@pytest.mark.parametrize("fn", list(CALLS))
def test_a_scaled_adjacency_is_refused_by_name(fn):
    """The issue's example: 0.3 * adjacency (columns sum to 0.6) used to give a number."""
    with pytest.raises(ValueError, match=rf"^{fn}: A's column 0 sums to 0\.6 \(4 more columns do not sum to 1\); {LEFT}"):
        CALLS[fn](0.3 * ADJ, I)


def test_the_raw_adjacency_is_refused_for_what_it_is_not_as_unstable():
    with pytest.raises(ValueError, match=rf"exact_msd: A's column 0 sums to 2 .*; {LEFT}.*combination_matrix") as info:
        CALLS["exact_msd"](ADJ, I)
    assert not isinstance(info.value, theory.UnstableError)


@pytest.mark.parametrize("fn", list(CALLS))
def test_a_negative_or_non_finite_A_is_named(fn):
    A = theory.combination_matrix(ADJ, "metropolis")
    neg = A.copy()
    neg[1, 0], neg[0, 0] = -0.1, neg[0, 0] + 0.1  # columns still sum to 1
    with pytest.raises(ValueError, match=rf"^{fn}: A\[1, 0\] = -0\.1; it is negative; {LEFT}"):
        CALLS[fn](neg, I)
    bad = A.copy()
    bad[2, 3] = np.nan
    with pytest.raises(ValueError, match=rf"^{fn}: A\[2, 3\] = nan; A must be finite"):
        CALLS[fn](bad, I)


@pytest.mark.parametrize("fn", TAKES_C)
def test_a_negative_or_non_finite_C_is_named(fn):
    A = theory.combination_matrix(ADJ, "metropolis")
    C = I.copy()
    C[3, 2] = -0.5
    with pytest.raises(ValueError, match=rf"^{fn}: C\[3, 2\] = -0\.5; it is negative; C must be nonnegative: c_lk >= 0"):
        CALLS[fn](A, C)
    C[3, 2] = np.inf
    with pytest.raises(ValueError, match=rf"^{fn}: C\[3, 2\] = inf; C must be finite"):
        CALLS[fn](A, C)


@pytest.mark.parametrize("fn", TAKES_C)
def test_shapes_are_checked(fn):
    A = theory.combination_matrix(ADJ, "metropolis")
    with pytest.raises(ValueError, match=rf"^{fn}: C must be an N x N matrix with N = 5, got shape \(4, 4\)"):
        CALLS[fn](A, np.eye(4))
    with pytest.raises(ValueError, match=rf"^{fn}: A must be an N x N matrix, got shape \(5, 4\)"):
        CALLS[fn](A[:, :4], I)


def test_a_transposed_A_is_told_so():
    """Uniform weights on an irregular graph: columns sum to 1, rows do not; A.T is refused with the hint."""
    A = theory.combination_matrix(ADJ, "uniform")
    with pytest.raises(ValueError, match=r"A's column \d sums to .*; its rows sum to 1 instead: pass A\.T"):
        CALLS["exact_msd"](A.T, I)


def test_round_off_passes_and_more_does_not():
    A = theory.combination_matrix(ADJ, "metropolis")
    ref = CALLS["lyapunov_msd"](A, I).network
    off = A.copy()
    off[0, 0] += 3e-13  # round-off: accepted, the same MSD to round-off
    off[1, 0] -= 1e-17  # an exact zero that round-off made slightly negative is accepted too
    off[4, 0] = -1e-17
    assert CALLS["lyapunov_msd"](off, I).network == pytest.approx(ref, rel=1e-9)
    off[0, 0] += 1e-7
    with pytest.raises(ValueError, match=r"A's column 0 sums to 1\.0000001;"):
        CALLS["lyapunov_msd"](off, I)


def test_C_need_not_be_stochastic():
    """model.md E13: C is any nonnegative matrix. C = c I scales the data of the adapt step by c,
    i.e. it is the step c mu; C = A^T (right-stochastic) is accepted as well."""
    A = theory.combination_matrix(ADJ, "uniform")
    half = theory.lyapunov_msd(A, 0.5 * I, 0.04, R, sigma_v2=0.1).network
    assert half == pytest.approx(theory.lyapunov_msd(A, I, 0.02, R, sigma_v2=0.1).network, rel=1e-10)
    assert np.isfinite(theory.lyapunov_msd(A, A.T, 0.02, R, sigma_v2=0.1).network)


def test_a_recursions_network_map_is_checked_too():
    """A user's recursion whose network map returns a non-stochastic A is refused, not computed."""
    A = theory.combination_matrix(ADJ, "metropolis")
    bad = Recursion(X="A^T", Y="A^T", Z="I", network=lambda A, C, mu: (2 * A, C, mu))
    with pytest.raises(ValueError, match=rf"a recursion's network map: A's column 0 sums to 2 .*{LEFT}"):
        theory.ExactRecursion(A, I, 0.02, 0.1, 1.0, M, recursion=bad)
    fine = Recursion(X="A^T", Y="A^T", Z="I", network=lambda A, C, mu: (I, np.full((N, N), 1 / N), mu))
    assert np.array_equal(theory.ExactRecursion(A, I, 0.02, 0.1, 1.0, M, recursion=fine).A, I)


def test_velocity_fixed_point_checks_delta_and_V():
    A = theory.combination_matrix(ADJ, "metropolis")
    with pytest.raises(ValueError, match=r"delta must be one number in \(0, 2\)"):
        theory.velocity_fixed_point(A, I, 2.5, np.ones((N, M)))
    with pytest.raises(ValueError, match=r"V must be an N x M array of velocities \(N = 5\), got shape \(4, 2\)"):
        theory.velocity_fixed_point(A, I, 0.5, np.ones((4, M)))


# ----------------------------------------------------------------------------------------------
# combination_matrix: the A the simulation uses, for every rule

MU = np.linspace(0.01, 0.03, 10)
SV = np.linspace(0.05, 0.4, 10)
SU = np.linspace(0.5, 2.0, 10)


def _cfg(rule, regressors="gaussian", taps=2):
    return StaticConfig().replace(**{"simulation.algorithms": ["atc"], "simulation.theory": False, "diffusion.combination": rule,
                                     "diffusion.share_data": True, "diffusion.data_combination": rule, "diffusion.mu": MU.tolist(),
                                     "data.sigma_v2": SV.tolist(), "data.sigma_u2": SU.tolist(), "data.regressors": regressors,
                                     "data.taps": taps})


@pytest.mark.parametrize("rule", list(COMBINATION_RULES))
def test_combination_matrix_is_the_simulations_A_and_C(rule):
    """Bit for bit the A and C a static scenario resolves to, with or without self-loops in the adjacency."""
    net = resolve(_cfg(rule))
    kw = dict(mu=MU, sigma_v2=SV, sigma_u2=SU, M=2)
    A = theory.combination_matrix(net.adjacency, rule, **kw)
    assert np.array_equal(A, net.A) and np.array_equal(A, net.C)
    assert np.array_equal(theory.combination_matrix(net.adjacency.astype(int) | np.eye(10, dtype=int), rule, **kw), A)
    np.testing.assert_allclose(A.sum(axis=0), 1.0, atol=1e-14)
    assert np.all(A[~(net.adjacency | np.eye(10, dtype=bool))] == 0)


@pytest.mark.parametrize("regressors, taps", [("sphere", 3), ("identity", 2)])
def test_variance_rules_read_the_regressors_as_the_simulation_does(regressors, taps):
    for rule in ("relative_variance", "relative_degree_variance", "hastings"):
        net = resolve(_cfg(rule, regressors, taps))
        A = theory.combination_matrix(net.adjacency, rule, mu=MU, sigma_v2=SV, sigma_u2=SU, M=taps, regressor=regressors)
        assert np.array_equal(A, net.A)


def test_combination_matrix_matches_a_simulation_for_every_rule():
    """One static batch, a point per rule: the A and C the run used (its Dataset) are combination_matrix's."""
    rules = list(COMBINATION_RULES)
    ds = simulate_static_batch([_cfg(r) for r in rules], runs=1, iterations=2)
    adj = ds.adjacency.values[0] if ds.adjacency.ndim == 3 else ds.adjacency.values
    for p, rule in enumerate(rules):
        A = theory.combination_matrix(adj, rule, mu=MU, sigma_v2=SV, sigma_u2=SU, M=2)
        assert np.array_equal(A, ds.A.values[p]) and np.array_equal(A, ds.C.values[p]), rule


def test_combination_matrix_feeds_the_theory():
    A = theory.combination_matrix(ADJ, "metropolis")
    assert np.allclose(A, A.T) and np.allclose(A.sum(axis=0), 1)  # Metropolis is doubly stochastic
    assert np.isfinite(theory.lyapunov_msd(A, I, 0.02, R, sigma_v2=0.1).network)


@pytest.mark.parametrize("adjacency, rule, kw, needle", [
    (np.triu(ADJ), "uniform", {}, r"adjacency\[0, 1\] = 1 but adjacency\[1, 0\] = 0; it must be symmetric"),
    (0.5 * ADJ, "uniform", {}, r"adjacency\[0, 1\] = 0\.5; its entries must be 0 or 1"),
    (ADJ[:, :4], "uniform", {}, r"adjacency must be a square N x N matrix, got shape \(5, 4\)"),
    (ADJ, "averaging", {}, r"rule must be a registered combination rule \(uniform, .*hastings\), got 'averaging'"),
    (ADJ, ADAPTIVE_RULE, {}, r"rule .adaptive_relative_variance. learns A from the estimates during a run, so there is no fixed A"),
    (ADJ, "hastings", {"mu": 0.01}, r"rule 'hastings' weighs the nodes' noise .*; give sigma_v2, M"),
    (ADJ, "relative_variance", {"mu": 0.01, "sigma_v2": [0.1, 0.2], "M": 2}, r"sigma_v2 must be a scalar, one value, or one value per node \(5\)"),
])
def test_combination_matrix_refuses_bad_inputs_by_name(adjacency, rule, kw, needle):
    with pytest.raises(ValueError, match=rf"^combination_matrix: {needle}"):
        theory.combination_matrix(adjacency, rule, **kw)


# ----------------------------------------------------------------------------------------------
# item 8: the namespace is the API; the result classes say what they hold


def test_theory_exports_its_api_only():
    public = {n for n in dir(theory) if not n.startswith("_")}
    assert public == set(theory.__all__)
    assert not hasattr(theory, "np") and not hasattr(theory, "scipy")
    assert {"combination_matrix", "exact_msd", "ExactRecursion", "UnstableError"} <= public


@pytest.mark.parametrize("cls", [theory.MSDResult, theory.SingleNode, theory.TrackingStep])
def test_result_classes_document_every_field(cls):
    doc = inspect.getdoc(cls)
    assert "Attributes\n----------" in doc
    for f in dataclasses.fields(cls):
        assert f"\n{f.name} : " in doc, f.name
