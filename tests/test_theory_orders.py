"""The theory for any update order that declares a recursion B_i = calX - calY calM calR_i calZ
(diffswarm.stages.orders): consensus against a plain numpy Monte Carlo of the algorithm and against
its own tiers, Tu & Sayed's (2012) consensus instability, the general tier-3 path against the
factorised ATC/CTA paths, a user's own recursion, the centralised order's network map, and refusals.
"""

import numpy as np
import pytest

from diffswarm import theory
from diffswarm.stages.orders import ORDERS, Recursion, order

M = 2
SU = np.array([0.8, 1.0, 1.2, 0.9, 1.1])
SV = np.array([0.05, 0.1, 0.02, 0.08, 0.04])
W_O = np.array([1.0, -0.5])


def _transposed(A):
    return A.T


def _ring5():
    """Five nodes, a ring 0-1-2-3-4-0 with the chord 0-2, Metropolis A (symmetric, primitive)."""
    adj = np.zeros((5, 5), bool)
    for k, l in [(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (0, 2)]:
        adj[k, l] = adj[l, k] = True
    n = adj.sum(0) + 1
    A = np.where(adj, 1.0 / np.maximum.outer(n, n), 0.0)
    A[np.diag_indices(5)] = 1 - A.sum(0)
    return A


def _simulate(A, C, mu, sv, su, w_o, kind, runs, iterations, rng):
    """Per-run network squared error (iterations, runs), and the mean error and its standard error
    at every iteration (iterations, N, M), of the algorithm itself (Gaussian regressors u_l ~ N(0, su_l I), w_{k,-1} = 0):

    adapt(w)_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k),  combine(w)_k = sum_l a_lk w_l;
    atc: combine(adapt(w)); cta: adapt(combine(w)); consensus: combine(w) + adapt(w) - w, i.e.
    w_k <- sum_l a_lk w_l + mu_k sum_l c_lk u_l^T (d_l - u_l w_k) (Tu & Sayed 2012)."""
    N = A.shape[0]
    w = np.zeros((runs, N, M))
    sq, mean, se = np.empty((iterations, runs)), np.empty((iterations, N, M)), np.empty((iterations, N, M))

    def adapt(w, u, d):
        e = d[:, :, None] - np.einsum("rla,rka->rlk", u, w)  # e[r, l, k] = d_l - u_l w_k
        return w + mu[None, :, None] * np.einsum("lk,rla,rlk->rka", C, u, e)

    def combine(w):
        return np.einsum("lk,rla->rka", A, w)

    for i in range(iterations):
        u = np.sqrt(su)[None, :, None] * rng.standard_normal((runs, N, M))
        d = u @ w_o + np.sqrt(sv) * rng.standard_normal((runs, N))
        if kind == "atc":
            w = combine(adapt(w, u, d))
        elif kind == "cta":
            w = adapt(combine(w), u, d)
        else:
            w = combine(w) + adapt(w, u, d) - w
        err = w_o - w
        sq[i] = np.sum(err**2, axis=2).mean(axis=1)
        mean[i], se[i] = err.mean(axis=0), err.std(axis=0, ddof=1) / np.sqrt(runs)
    return sq, mean, se


@pytest.fixture
def register():
    """Register orders for one test (as a user would, after import) and remove them afterwards."""
    added = []

    def add(name, recursion):
        order(name, recursion=recursion)(lambda x, op: x)
        added.append(name)

    yield add
    for name in added:
        ORDERS.pop(name, None)


# ----------------------------------------------------------------------------------------------
# consensus: theory against a Monte Carlo of the algorithm, and its tiers


@pytest.mark.parametrize("share", [False, True], ids=["C=I", "C=A"])
def test_consensus_exact_theory_matches_simulation(share):
    """Tier 3 for consensus against 3000 simulated runs, transient and steady state (4 SE).

    At mu ~ 0.2 the orders differ: the simulation also tells consensus from ATC (and, with C = I,
    from CTA) and from tier 2, which is ~17 % low here (C = I)."""
    A = _ring5()
    C = A if share else np.eye(5)
    mu = 0.2 * np.array([1.0, 0.8, 1.2, 1.0, 0.9])
    runs, iterations, tail = 3000, 200, 120
    rng = np.random.default_rng(np.random.SeedSequence([20240612, share]))
    sim, _, _ = _simulate(A, C, mu, SV, SU, W_O, "consensus", runs, iterations, rng)
    th = theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order="consensus", iterations=iterations, w_o=W_O)
    for i in (0, 3, 10, 25):
        mean, se = sim[i].mean(), sim[i].std(ddof=1) / np.sqrt(runs)
        assert abs(mean - th.transient[i]) < 4 * se, (i, mean, th.transient[i], se)
    assert th.transient[-tail] == pytest.approx(th.network, rel=1e-9)  # the tail is converged
    per_run = sim[-tail:].mean(axis=0)  # one independent sample per run
    mean, se = per_run.mean(), per_run.std(ddof=1) / np.sqrt(runs)
    assert se < 0.005 * mean
    assert abs(mean - th.network) < 4 * se, (mean, th.network, se)
    atc = theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order="atc").network
    tier2 = theory.lyapunov_msd(A, C, mu, theory.isotropic(SU, M), sigma_v2=SV, order="consensus").network
    assert abs(mean - atc) > 20 * se and abs(mean - tier2) > 10 * se
    if not share:
        assert abs(mean - theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order="cta").network) > 10 * se


@pytest.mark.parametrize("share", [False, True], ids=["C=I", "C=A"])
def test_consensus_tiers_agree_at_small_mu(share):
    """Tier 2 within 0.1 % of tier 3 at mu ~ 0.001; tier 1 within 3 %, its error O(mu) (halves with mu)."""
    A = _ring5()
    C = A if share else np.eye(5)
    shape = np.array([1.0, 0.8, 1.2, 1.0, 0.9])
    errs = []
    for mu0 in (0.002, 0.001):
        mu = mu0 * shape
        t3 = theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order="consensus").network
        t2 = theory.lyapunov_msd(A, C, mu, theory.isotropic(SU, M), sigma_v2=SV, order="consensus").network
        t1 = theory.first_order_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order="consensus")
        assert t2 == pytest.approx(t3, rel=1e-3)
        errs.append(abs(t1 / t3 - 1))
    assert errs[1] < 0.03 and errs[1] == pytest.approx(errs[0] / 2, rel=0.1)


# ----------------------------------------------------------------------------------------------
# Tu & Sayed 2012: stable nodes and stable diffusion, unstable consensus


def test_consensus_is_unstable_where_the_nodes_and_diffusion_are_stable():
    """N = 2, M = 2, Gaussian sigma_u^2 = 1, mu = 0.4, A = [[0.1, 0.9], [0.9, 0.1]], C = I.

    Spectral radii (mean, mean-square):
      single node (A = C = I)   0.6, 0.84 (rho = 1 - 2 mu + mu^2 (M + 2))
      atc                       0.6, 0.712291
      cta                       0.6, 0.712291
      consensus                 1.2, 1.730931 (mean matrix A^T - mu I: eigenvalue -0.8 - 0.4)
    A simulation confirms: consensus' MSD grows without bound, ATC's settles at its exact steady
    state. From w_{k,-1} = 0 consensus' mean error still decays (it starts in the stable mode
    1 kron w°, as the mean recursion says); the divergence is the noise-driven disagreement mode.
    """
    A, C, mu, sv = np.array([[0.1, 0.9], [0.9, 0.1]]), np.eye(2), 0.4, 0.1
    R = theory.isotropic(np.ones(2), M)
    single = theory.single_node(mu, M=M, sigma_u2=1.0, sigma_v2=sv)
    assert single.rho == pytest.approx(0.84, rel=1e-12) and single.mean_factor == pytest.approx(0.6, rel=1e-12)
    alone = theory.check_stability(np.eye(2), np.eye(2), mu, sigma_u2=1.0, sigma_v2=sv, M=M)
    assert alone["mean_square"] == pytest.approx(0.84, rel=1e-9)
    for name in ("atc", "cta"):
        r = theory.check_stability(A, C, mu, sigma_u2=1.0, sigma_v2=sv, M=M, order=name)
        assert r["mean"] == pytest.approx(0.6, rel=1e-12)  # A^T (1 - mu): eigenvalues 0.6, -0.48
        assert r["mean_square"] == pytest.approx(0.712291, abs=1e-6) and r["mean_square"] < single.rho
    with pytest.raises(theory.UnstableError, match="mean error recursion is unstable: spectral radius 1.2 "):
        theory.check_stability(A, C, mu, sigma_u2=1.0, sigma_v2=sv, M=M, order="consensus")
    with pytest.raises(theory.UnstableError):
        theory.exact_msd(A, C, mu, sigma_u2=1.0, sigma_v2=sv, M=M, order="consensus")
    with pytest.raises(theory.UnstableError):
        theory.error_recursion_radius(A, C, mu, R, order="consensus")
    B, _ = theory.error_recursion(A, C, mu, R, sigma_v2=sv, order="consensus")
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(B).real), [-1.2, -1.2, 0.6, 0.6], atol=1e-12)
    ms = theory.ExactRecursion(A, C, mu, sv, 1.0, M, order="consensus").radius()
    assert ms == pytest.approx(1.730931, abs=1e-6)

    runs, iterations = 2000, 100
    rng = np.random.default_rng(np.random.SeedSequence([20120101, 2]))
    mu_k = np.full(2, mu)
    cons, cons_mean, cons_se = _simulate(A, C, mu_k, np.full(2, sv), np.ones(2), W_O, "consensus", runs, iterations, rng)
    atc, _, _ = _simulate(A, C, mu_k, np.full(2, sv), np.ones(2), W_O, "atc", runs, iterations, rng)
    # geometric growth of the typical run (the median over runs, not a few outliers), ~e^{0.31 i}
    median = np.median(cons, axis=1)
    assert np.all(median[40::20] / median[20:-20:20] > 100) and median[-1] > 1e12
    assert cons[-1].mean() > 1e15
    # from w_{k,-1} = 0 the mean starts in the stable consensus mode 1 kron w° (eigenvalue 1 - mu = 0.6),
    # so E w~ decays as 0.6^{i+1} w° while the noise drives the disagreement mode (-1.2) in mean square
    th_mean = theory.mean_error(A, C, mu, R, w_o=W_O, iterations=iterations, order="consensus")
    np.testing.assert_allclose(th_mean, 0.6 ** np.arange(1, iterations + 1)[:, None, None] * np.broadcast_to(W_O, th_mean.shape),
                               rtol=1e-9)
    for i in (2, 5, 15):
        assert np.all(np.abs(cons_mean[i] - th_mean[i]) < 4 * cons_se[i]), (i, cons_mean[i], th_mean[i], cons_se[i])
    # ATC: converged, at its exact steady state
    exact = theory.exact_msd(A, C, mu, sigma_u2=1.0, sigma_v2=sv, M=M, order="atc").network
    per_run = atc[-60:].mean(axis=0)
    mean, se = per_run.mean(), per_run.std(ddof=1) / np.sqrt(runs)
    assert abs(mean - exact) < 4 * se, (mean, exact, se)


# ----------------------------------------------------------------------------------------------
# the general tier-3 path against the factorised ATC/CTA paths


def _random_case(seed):
    rng = np.random.default_rng(seed)
    A = rng.uniform(0.1, 1.0, (4, 4))
    A /= A.sum(axis=0)  # left-stochastic, not symmetric
    C = rng.uniform(0.0, 1.0, (4, 4))
    C /= C.sum(axis=0)
    mu = np.array([0.1, 0.08, 0.12, 0.1])
    W = rng.standard_normal((4, 4, M, M))  # not symmetric: T must be right on every matrix
    return A, C, mu, W, rng


@pytest.mark.parametrize("regressor", ["gaussian", "sphere"])
@pytest.mark.parametrize("name, declared", [
    ("atc", Recursion(X=_transposed, Y=_transposed, Z="I")),
    ("cta", Recursion(X=_transposed, Y="I", Z=_transposed)),
])
def test_general_path_equals_the_factorised_path(name, declared, regressor, register):
    """ATC and CTA declared with functions run the general path; every result agrees to 1e-12."""
    A, C, mu, W, rng = _random_case(3)
    su, sv, Q = SU[:4], SV[:4], np.array([[1e-3, 3e-4], [3e-4, 5e-4]])
    fast = theory.ExactRecursion(A, C, mu, sv, su, M, regressor, name, Q=Q)
    slow = theory.ExactRecursion(A, C, mu, sv, su, M, regressor, Q=Q, recursion=declared)
    assert fast.form != "general" and slow.form == "general"
    np.testing.assert_allclose(slow(W), fast(W), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(slow.dense_operator(), fast.dense_operator(), rtol=1e-12, atol=1e-14)
    assert slow.radius() == pytest.approx(fast.radius(), rel=1e-12)
    np.testing.assert_allclose(slow.steady(), fast.steady(), rtol=1e-12, atol=1e-16)
    m = rng.standard_normal((4, M))
    np.testing.assert_allclose(slow.mean_step(m), fast.mean_step(m), rtol=1e-12, atol=1e-15)
    # and through every public function, registered after import
    register(f"{name}_by_function", declared)
    kw = dict(sigma_v2=sv, sigma_u2=su, M=M, regressor=regressor)
    a = theory.exact_msd(A, C, mu, **kw, order=name, iterations=30, w_o=W_O, change=(10, W_O + 1), Q=Q)
    b = theory.exact_msd(A, C, mu, **kw, order=f"{name}_by_function", iterations=30, w_o=W_O, change=(10, W_O + 1), Q=Q)
    assert b.network == pytest.approx(a.network, rel=1e-12)
    np.testing.assert_allclose(b.transient, a.transient, rtol=1e-12)
    R = theory.isotropic(theory.regressor_variances(su, M, regressor), M)
    for x, y in zip(theory.error_recursion(A, C, mu, R, sigma_v2=sv, order=name),
                    theory.error_recursion(A, C, mu, R, sigma_v2=sv, order=f"{name}_by_function")):
        np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(theory.mean_error(A, C, mu, R, w_o=W_O, iterations=20, order=f"{name}_by_function"),
                               theory.mean_error(A, C, mu, R, w_o=W_O, iterations=20, order=name), rtol=1e-12)
    assert theory.first_order_msd(A, C, mu, sigma_v2=sv, sigma_u2=su, M=M, order=f"{name}_by_function") == \
        pytest.approx(theory.first_order_msd(A, C, mu, sigma_v2=sv, sigma_u2=su, M=M, order=name), rel=1e-12)


def test_expected_RXR_is_the_fourth_moment():
    """E[calR_i X calR_i] against the Gaussian identity E[x x^T X x x^T] = R X R + R X^T R + Tr(X R) R
    assembled block by block from calR_k = sum_l c_lk u_l^T u_l (independent nodes)."""
    A, C, mu, X, _ = _random_case(5)
    su = SU[:4]
    ex = theory.ExactRecursion(A, C, mu, SV[:4], su, M)
    r = C.T @ su
    expected = np.empty_like(X)
    for k in range(4):
        for m in range(4):
            # E[R_k X R_m] = sum_{l != n} c_lk c_nm su_l su_n X + sum_l c_lk c_lm E[u_l^T u_l X u_l^T u_l]
            cross = sum(C[l, k] * C[n, m] * su[l] * su[n] for l in range(4) for n in range(4) if l != n) * X[k, m]
            own = sum(C[l, k] * C[l, m] * su[l] ** 2 * (X[k, m] + X[k, m].T + np.trace(X[k, m]) * np.eye(M)) for l in range(4))
            expected[k, m] = cross + own
    np.testing.assert_allclose(ex.expected_RXR(X), expected, rtol=1e-12, atol=1e-14)
    assert not np.allclose(expected, (r[:, None] * r[None, :])[:, :, None, None] * X)  # the fourth moment matters


# ----------------------------------------------------------------------------------------------
# a user's own recursion


def test_a_users_recursion_with_functions():
    """Two combination steps per adapt, w <- A^T A^T adapt(w), is ATC with the combiner A A:
    declared as a Recursion of functions (general path) it gives ATC's theory for A A."""
    A, C, mu, W, rng = _random_case(7)
    twice = Recursion(X=lambda A: (A @ A).T, Y=lambda A: (A @ A).T, Z="I")
    user = theory.ExactRecursion(A, C, mu, SV[:4], SU[:4], M, recursion=twice)
    atc = theory.ExactRecursion(A @ A, C, mu, SV[:4], SU[:4], M, order="atc")
    assert user.form == "general" and user.order is None and user.recursion is twice
    np.testing.assert_allclose(user(W), atc(W), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(user.steady(), atc.steady(), rtol=1e-12, atol=1e-16)

    # combine, adapt, combine: B_i = A^T (I - M R_i) A^T, i.e. X = A^T A^T, Y = Z = A^T.
    # One step is ATC's T after a combination, T_cac(W) = T_atc(A^T W A); the mean likewise.
    cac = Recursion(X=lambda A: A.T @ A.T, Y="A^T", Z="A^T")
    user = theory.ExactRecursion(A, C, mu, SV[:4], SU[:4], M, Q=1e-3, recursion=cac)
    atc = theory.ExactRecursion(A, C, mu, SV[:4], SU[:4], M, Q=1e-3)
    combined = np.einsum("lk,nm,lnab->kmab", A, A, W + 1e-3 * np.eye(M)) - 1e-3 * np.eye(M)  # A^T (W + J Q) A - J Q
    np.testing.assert_allclose(user(W), atc(combined), rtol=1e-12, atol=1e-14)
    m = rng.standard_normal((4, M))
    np.testing.assert_allclose(user.mean_step(m), atc.mean_step(A.T @ m), rtol=1e-12, atol=1e-15)
    with pytest.raises(TypeError, match="recursion must be"):
        theory.ExactRecursion(A, C, mu, SV[:4], SU[:4], M, recursion=("A^T", "I", "I"))


def test_centralized_order_applies_its_network_map():
    """order="centralized" is ATC with A = I, C = 11^T/N, mu-bar; identical nodes give the closed form
    rho = 1 - 2 mu su + mu^2 su^2 (N + M + 1)/N, b = mu^2 M su sv / N of the fusion centre's LMS."""
    A, N = _ring5(), 5
    mu, su, sv = np.array([0.1, 0.2, 0.15, 0.05, 0.1]), 1.3, 0.1
    kw = dict(sigma_v2=sv, sigma_u2=su, M=M)
    centre = theory.exact_msd(A, np.eye(N), mu, **kw, order="centralized", iterations=20, w_o=W_O)
    mb = mu.mean()
    rho = 1 - 2 * mb * su + mb**2 * su**2 * (N + M + 1) / N
    b = mb**2 * M * su * sv / N
    assert centre.network == pytest.approx(b / (1 - rho), rel=1e-10)
    np.testing.assert_allclose(centre.per_node, b / (1 - rho), rtol=1e-10)
    np.testing.assert_allclose(centre.transient, rho ** np.arange(1, 21) * (W_O @ W_O - b / (1 - rho)) + b / (1 - rho), rtol=1e-10)
    # whatever A and C are given; every tier applies the map
    J = np.full((N, N), 1.0 / N)
    assert theory.check_stability(A, A, mu, **kw, order="centralized")["mean_square"] == pytest.approx(rho, rel=1e-9)
    assert theory.first_order_msd(A, A, mu, **kw, order="centralized") == pytest.approx(mb * M * sv / (2 * N), rel=1e-12)
    R = theory.isotropic(np.full(N, su), M)
    assert theory.lyapunov_msd(A, A, mu, R, sigma_v2=sv, order="centralized").network == \
        pytest.approx(theory.lyapunov_msd(np.eye(N), J, mb, R, sigma_v2=sv).network, rel=1e-12)
    np.testing.assert_allclose(theory.mean_error(A, A, mu, R, w_o=W_O, iterations=5, order="centralized"),
                               (1 - mb * su) ** np.arange(1, 6)[:, None, None] * np.broadcast_to(W_O, (5, N, M)), rtol=1e-12)


# ----------------------------------------------------------------------------------------------
# per-node inputs of one value, and refusals


def test_one_value_lists_broadcast_to_every_node():
    A = _ring5()
    scalar = theory.exact_msd(A, A, 0.1, sigma_u2=1.0, sigma_v2=0.1, M=M, order="consensus", iterations=10, w_o=W_O)
    listed = theory.exact_msd(A, A, [0.1], sigma_u2=[1.0], sigma_v2=np.array([0.1]), M=M, order="consensus", iterations=10, w_o=W_O)
    assert listed.network == scalar.network and np.array_equal(listed.transient, scalar.transient)
    assert theory.exact_msd(A, A, 0.1, sigma_u2=[1.0], sigma_v2=0.1, M=M).network == \
        theory.exact_msd(A, A, 0.1, sigma_u2=1.0, sigma_v2=0.1, M=M).network
    assert theory.first_order_msd(A, A, [0.1], sigma_u2=[1.0], sigma_v2=[0.1], M=M) == \
        theory.first_order_msd(A, A, 0.1, sigma_u2=1.0, sigma_v2=0.1, M=M)
    assert theory.check_stability(A, A, [0.1], sigma_u2=[1.0], sigma_v2=[0.1], M=M) == \
        theory.check_stability(A, A, 0.1, sigma_u2=1.0, sigma_v2=0.1, M=M)
    with pytest.raises(ValueError, match="sigma_u2 must be a scalar, one value, or one value per node"):
        theory.exact_msd(A, A, 0.1, sigma_u2=[1.0, 1.0], sigma_v2=0.1, M=M)


_R3 = theory.isotropic(np.ones(3), M)
_CALLS = {
    "error_recursion": lambda o: theory.error_recursion(np.eye(3), np.eye(3), 0.1, _R3, sigma_v2=0.1, order=o),
    "error_recursion_radius": lambda o: theory.error_recursion_radius(np.eye(3), np.eye(3), 0.1, _R3, order=o),
    "lyapunov_msd": lambda o: theory.lyapunov_msd(np.eye(3), np.eye(3), 0.1, _R3, sigma_v2=0.1, order=o),
    "mean_error": lambda o: theory.mean_error(np.eye(3), np.eye(3), 0.1, _R3, w_o=W_O, iterations=3, order=o),
    "exact_msd": lambda o: theory.exact_msd(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=0.1, M=M, order=o),
    "check_stability": lambda o: theory.check_stability(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=0.1, M=M, order=o),
    "first_order_msd": lambda o: theory.first_order_msd(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=0.1, M=M, order=o),
    "first_order_tracking_msd": lambda o: theory.first_order_tracking_msd(np.eye(3), np.eye(3), 0.1, sigma_u2=1.0, sigma_v2=0.1,
                                                                          M=M, Q=1e-3, order=o),
    "optimal_tracking_step": lambda o: theory.optimal_tracking_step(np.eye(3), np.eye(3), sigma_u2=1.0, sigma_v2=0.1, M=M,
                                                                    Q=1e-3, order=o),
    "ExactRecursion": lambda o: theory.ExactRecursion(np.eye(3), np.eye(3), 0.1, 0.1, 1.0, M, order=o),
}


@pytest.mark.parametrize("fn", sorted(_CALLS))
def test_orders_are_refused_by_name(fn, register):
    call = _CALLS[fn]
    described = [n for n, o in ORDERS.items() if o.recursion is not None]
    assert described[:4] == ["atc", "cta", "consensus", "centralized"]
    with pytest.raises(ValueError) as info:
        call("xtc")
    assert str(info.value) == f"{fn}: order 'xtc' is not a registered update order (registered with a recursion: {', '.join(described)})"
    register("no_theory", None)
    with pytest.raises(ValueError, match=f"^{fn}: order 'no_theory' declares no error recursion: the LMS theory does not describe it$"):
        call("no_theory")
    with pytest.raises(TypeError, match="order must be the name"):
        call(Recursion())
    register("later", Recursion(X="A^T", Y="I", Z="I"))  # registered after import: found at call time
    call("later")


def test_tier_1_refuses_a_form_it_does_not_describe(register):
    register("cac", Recursion(X=lambda A: A.T @ A.T, Y="A^T", Z="A^T"))
    A = _ring5()
    kw = dict(sigma_u2=SU, sigma_v2=SV, M=M, order="cac")
    for call in (lambda: theory.first_order_msd(A, A, 0.01, **kw),
                 lambda: theory.first_order_tracking_msd(A, A, 0.01, Q=1e-4, **kw),
                 lambda: theory.optimal_tracking_step(A, A, Q=1e-4, tier="first_order", **kw)):
        with pytest.raises(ValueError, match="tier 1 does not describe order 'cac'"):
            call()
    # the other tiers do describe it
    assert np.isfinite(theory.exact_msd(A, A, 0.01, **kw).network)
    assert np.isfinite(theory.lyapunov_msd(A, A, 0.01, theory.isotropic(SU, M), sigma_v2=SV, order="cac").network)
