"""Guards for the options of open algorithms (issue 18): each test fails when one of them is
switched off in the code (the mutation its docstring names), found by switching each off in turn."""

import numpy as np
import pytest

import diffswarm
from diffswarm import presets, theory
from diffswarm.algorithms import ALGORITHMS, Algorithm, register
from diffswarm.core.constraints import Real, param
from diffswarm.core.rng import NoiseStream, run_generators
from diffswarm.core.stage import stage
from diffswarm.errors import CompositionError
from diffswarm.stages.orders import Recursion
from diffswarm.stages.stepsize import STEP_SIZE_POLICIES, policy

STATIC = presets.static()


def test_a_declared_per_row_rule_parameter_reaches_its_own_points_rows():
    """Points that differ only in a rule's per-row parameter (stepsize.nlms.eps) share one batch;
    each point's rows use its own value (equal, bit for bit, to the point alone).
    (Mutation: rule_arguments ignores the per-row value and uses the first point's table.)"""
    base = STATIC.replace(**{"simulation.algorithms": ["atc-nlms"], "diffusion.mu": [0.5], "simulation.iterations": 60})
    points = [base.replace(**{"stepsize.nlms.eps": eps}) for eps in (1e-3, 4.0)]
    ds = diffswarm.simulate_static_batch(points, runs=2)
    for p, cfg in enumerate(points):
        alone = diffswarm.simulate_static(cfg, runs=2)
        assert np.array_equal(ds.msd.values[p], alone.msd.values), p
    assert not np.array_equal(ds.msd.values[0], ds.msd.values[1])


def test_atc_nlms_normalises_each_shared_data_term_by_its_senders_regressor():
    """ATC NLMS with shared data, by hand from the engine's noise stream, A and C:
    psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k) / (eps + ||u_l||^2), w_k = sum_l a_lk psi_l.
    (Mutation: Operators._c_w leaves the neighbours' terms without their gains.)"""
    eps = 0.05
    cfg = STATIC.replace(**{"simulation.algorithms": ["atc-nlms"], "diffusion.mu": [0.6], "diffusion.share_data": True, "diffusion.data_combination": "metropolis",
                            "simulation.iterations": 40, "stepsize.nlms.eps": eps})
    ds = diffswarm.simulate_static(cfg, runs=1)
    A, C = ds.A.values, ds.C.values  # (node_l, node_k): column k holds node k's weights
    assert (C - np.diag(np.diag(C))).any()  # data are shared
    net = diffswarm.static.resolve(cfg)
    N, M, T = net.N, cfg.data.taps, cfg.simulation.iterations
    noise = NoiseStream(run_generators(cfg.simulation.seed, range(1)), (N, M + 1), T)
    w = np.zeros((N, M))
    expected = np.empty((T, N, M))
    for i in range(T):
        z = noise.next()[0]
        u = z[:, :M] * np.sqrt(net.sigma_u2)[:, None]
        d = u @ net.w_o + np.sqrt(net.sigma_v2) * z[:, M]
        g = 1.0 / (eps + (u * u).sum(1))
        e = d[:, None] - u @ w.T  # e[l, k] = d_l - u_l w_k
        psi = w + net.mu[:, None] * np.einsum("lk,l,la,lk->ka", C, g, u, e)
        w = A.T @ psi
        expected[i] = net.w_o - w
    np.testing.assert_allclose(ds.w_error.values[0], expected, rtol=1e-9, atol=1e-12)


@pytest.fixture
def exploding():
    """A step rule mu_{k,i} = 2 mu_{k,i-1} and an algorithm using it on both kinds (removed afterwards)."""
    @policy("doubling-guard")
    def doubling(mu_prev, ctx, *, mu):
        return 2.0 * mu_prev

    register(Algorithm("exploding-guard", "ever-doubling step", step_size="doubling-guard", networks=("mobile", "static")))
    yield "exploding-guard"
    ALGORITHMS.pop("exploding-guard"), STEP_SIZE_POLICIES.pop("doubling-guard")


def test_a_diverged_rows_state_is_reset_to_a_live_rows(exploding):
    """After a row diverges, every stage sees finite numbers: its state is that of a live row.
    (Mutation: engine._reset_dead does nothing.)"""
    seen = []

    def probe(i, w, diverged):  # the first stage of each iteration: the state as committed by the last one
        seen.append((i, w.copy(), diverged.copy()))
        return {}

    cfg = STATIC.replace(**{"simulation.algorithms": ["atc", exploding], "simulation.iterations": 80})
    ds = diffswarm.simulate_static(cfg, runs=2, raise_on_divergence=False, stages={"before": {"measure": probe}})
    at = ds.diverged_at.sel(algorithm=exploding).values
    assert (at > 0).all() and (at < 60).all() and (ds.diverged_at.sel(algorithm="atc").values == -1).all()
    late = [(w, dead) for i, w, dead in seen if i > at.max()]
    assert late
    for w, dead in late:
        assert dead.any() and not dead.all()
        assert np.isfinite(w).all()
        live = w[~dead]
        assert all(any(np.array_equal(w[b], x) for x in live) for b in np.flatnonzero(dead))


def test_a_fusion_centre_applies_the_step_rules_data_gains():
    """Centralised NLMS: w_c <- w_c + mu-bar (1/N) sum_l u_l^T (d_l - u_l w_c) / (eps + ||u_l||^2), by hand
    from the engine's own noise stream. (Mutation: Operators.centralized drops the gains.)"""
    register(Algorithm("centralized-nlms-guard", "centralised NLMS", step_size="nlms", order="centralized",
                       networks=("mobile", "static")))
    try:
        eps = 0.01
        cfg = STATIC.replace(**{"simulation.algorithms": ["centralized-nlms-guard"], "diffusion.mu": [0.8],
                                "simulation.iterations": 40, "stepsize.nlms.eps": eps})
        ds = diffswarm.simulate_static(cfg, runs=1)
        net = diffswarm.static.resolve(cfg)
        N, M, T = net.N, cfg.data.taps, cfg.simulation.iterations
        noise = NoiseStream(run_generators(cfg.simulation.seed, range(1)), (N, M + 1), T)
        w = np.zeros(M)
        expected = np.empty((T, M))
        for i in range(T):
            z = noise.next()[0]
            u = z[:, :M] * np.sqrt(net.sigma_u2)[:, None]
            d = u @ net.w_o + np.sqrt(net.sigma_v2) * z[:, M]
            e = d - u @ w
            w = w + net.mu.mean() * ((e / (eps + (u * u).sum(1)))[:, None] * u).mean(axis=0)
            expected[i] = net.w_o - w
        np.testing.assert_allclose(ds.w_error.values[0], np.broadcast_to(expected[:, None, :], (T, N, M)), rtol=1e-10, atol=1e-13)
    finally:
        ALGORITHMS.pop("centralized-nlms-guard")


def test_robust_combiners_have_no_lms_theory():
    """A median or trimmed-mean combine step has no fixed weights: no theory for it, theory for ATC.
    (Mutation: Algorithm.theory_gap lets robust combiners through.)"""
    cfg = STATIC.replace(**{"simulation.algorithms": ["atc-median", "atc-trimmed", "atc"], "simulation.iterations": 20})
    ds = diffswarm.simulate_static(cfg, runs=2)
    assert np.isnan(ds.msd_steady_theory.sel(algorithm=["atc-median", "atc-trimmed"]).values).all()
    assert np.isfinite(ds.msd_steady_theory.sel(algorithm="atc").values)
    why = ds.attrs["theory_not_computed"]
    assert "atc-median: its combine step (median) has no fixed weights" in why
    assert "atc-trimmed: its combine step (trimmed_mean) has no fixed weights" in why and "atc:" not in why


def test_non_cooperative_lms_keeps_its_theory_under_the_adaptive_rule():
    """Under the adaptive combination rule non-cooperative LMS still has fixed weights (A = C = I),
    so the theory describes it; ATC's learned A has none.
    (Mutation: Algorithm.theory_gap drops the non-cooperative exemption.)"""
    cfg = STATIC.replace(**{"diffusion.combination": "adaptive_relative_variance", "simulation.iterations": 20,
                            "simulation.algorithms": ["noncooperative", "atc"]})
    ds = diffswarm.simulate_static(cfg, runs=2)
    assert "msd_steady_theory" in ds and np.isfinite(ds.msd_steady_theory.sel(algorithm="noncooperative").values)
    assert np.isnan(ds.msd_steady_theory.sel(algorithm="atc").values)
    assert ds.attrs["theory_not_computed"] == "atc: its combine step (adaptive) has no fixed weights"


def test_a_fusion_centre_keeps_its_theory_whatever_its_combiner():
    """A fusion centre has no combine step, so a combiner it declares changes nothing: it runs and
    has the theory of the built-in centralised algorithm. (Mutation: theory_gap drops the
    fusion-centre exemption.)"""
    register(Algorithm("centralized-median-guard", "centralised, median declared", order="centralized", combiner="median",
                       networks=("mobile", "static")))
    try:
        cfg = STATIC.replace(**{"simulation.algorithms": ["centralized-median-guard", "centralized"], "simulation.iterations": 20})
        ds = diffswarm.simulate_static(cfg, runs=2)
        assert "theory_not_computed" not in ds.attrs
        theory_msd = ds.msd_steady_theory.values
        assert np.isfinite(theory_msd).all() and theory_msd[0] == theory_msd[1]
        assert np.array_equal(ds.msd.values[0], ds.msd.values[1])
    finally:
        ALGORITHMS.pop("centralized-median-guard")


def test_stage_writes_keyword_declares_what_a_later_stage_may_read():
    """stage(fn, writes=...) declares the names fn returns: a later stage may read them, and
    returning anything else is refused. (Mutation: stage() ignores its writes= keyword.)"""
    seen = []

    def level(obs):
        return {"level": float(np.abs(obs.d).mean())}

    def use(i, level):
        seen.append((i, level))
        return {}

    cfg = STATIC.replace(**{"simulation.algorithms": ["atc"], "simulation.iterations": 3})
    diffswarm.simulate_static(cfg, runs=1, stages={"after": {"measure": [stage(level, writes=("level",)), use]}})
    assert [i for i, _ in seen] == [0, 1, 2] and all(v > 0 for _, v in seen)

    def noisy(w):
        return {"note": 1, "other": 2}

    with pytest.raises(CompositionError, match="returned 'other', which it does not declare"):
        diffswarm.simulate_static(cfg, runs=1, stages={"after": {"diffuse": stage(noisy, writes=("note",))}})


def test_a_failed_node_still_receives_the_fusion_centres_estimate():
    """Under a fusion centre every node, a failed one too, holds the centre's estimate, and the
    centre keeps learning when node 0 (whose copy carries it) fails.
    (Mutation: diffuse keeps a failed node's estimate under a fusion centre too.)"""
    cfg = STATIC.replace(**{"simulation.algorithms": ["centralized"], "simulation.iterations": 120,
                            "faults.nodes": [0, 3], "faults.fail_at": 5})
    ds = diffswarm.simulate_static(cfg, runs=1)
    err = ds.w_error.values[0]  # (iteration, node, tap), one run
    assert np.array_equal(err, np.broadcast_to(err[:, :1], err.shape))
    msd = ds.msd.values[0]
    assert msd[-1] < 0.05 * msd[5]


def test_a_step_rule_must_take_the_parameters_it_declares():
    """A declared parameter the rule's function does not take would be validated and then never
    used: registering it is refused. (Mutation: policy() skips that check.)"""
    try:
        with pytest.raises(TypeError, match=r"step rule 'typo-guard' declares \['eps'\] but typo has no such keyword-only parameter"):
            @policy("typo-guard", eps=param(1e-6, Real(0, lo_open=True), "eps"))
            def typo(mu_prev, ctx, *, mu, epsilon=1e-6):
                return mu_prev
    finally:
        leaked = STEP_SIZE_POLICIES.pop("typo-guard", None)
    assert leaked is None


def test_a_recursion_matrix_function_of_the_wrong_shape_is_refused():
    """A recursion's X, Y or Z given as a function of A must return an N x N matrix.
    (Mutation: orders._node_matrix skips the shape check.)"""
    A = np.full((3, 3), 1 / 3)
    bad = Recursion(X="A^T", Y="I", Z=lambda A: A[:2, :2].T)
    with pytest.raises(ValueError, match=r"a recursion matrix function must return an N x N array \(\(3, 3\)\), got shape \(2, 2\)"):
        bad.matrices(A)
    with pytest.raises(ValueError, match="must return an N x N array"):
        theory.ExactRecursion(A, A, 0.1, 0.1, 1.0, 2, recursion=bad)
    assert Recursion(X="A^T", Y="I", Z=lambda A: A.T).matrices(A)[2].shape == (3, 3)


def test_the_adaptive_rule_leaves_a_fusion_centre_alone():
    """A fusion centre has no combine step, so the adaptive rule never reaches it: it runs under
    that rule, with its theory, while an order that combines w itself (CTA) is refused.
    (Regression: check_combinations refused every order that does not combine psi.)"""
    cfg = STATIC.replace(**{"diffusion.combination": "adaptive_relative_variance", "simulation.iterations": 60,
                            "simulation.algorithms": ["noncooperative", "centralized", "atc"]})
    ds = diffswarm.simulate_static(cfg, runs=2)
    assert np.isfinite(ds.msd_steady_theory.sel(algorithm="centralized").values)
    assert ds.attrs["theory_not_computed"] == "atc: its combine step (adaptive) has no fixed weights"
    with pytest.raises(diffswarm.ConfigError, match="not defined for 'cta'"):
        STATIC.replace(**{"diffusion.combination": "adaptive_relative_variance", "simulation.algorithms": ["cta"]})
    m = presets.paper().replace(**{"diffusion.combination": "adaptive_relative_variance", "simulation.algorithms": ["centralized"]})
    assert np.isfinite(diffswarm.simulate(m, runs=1, iterations=5).msd.values).all()
