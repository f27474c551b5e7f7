"""Tracking (random-walk) theory for static diffusion LMS: w°(i) = w°(i-1) + q_i, q_i ~ N(0, Q).

The recursion W_i = T(W_{i-1} + (1 1^T) kron Q) against the single-node closed form, tier 2, a plain
numpy Monte Carlo of the algorithm itself (ATC and CTA), tier 1 and the optimal step.
"""

import dataclasses

import numpy as np
import pytest

from diffswarm import theory

M = 2
Q_WALK = np.array([[1e-3, 3e-4], [3e-4, 5e-4]])  # not isotropic, so the blocks of J kron Q matter


def _network():
    """Four nodes, a ring 0-1-2-3-0 with the chord 0-2; A Metropolis, C uniform over the neighbourhood."""
    adj = np.zeros((4, 4), bool)
    for k, l in [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)]:
        adj[k, l] = adj[l, k] = True
    n = adj.sum(0) + 1  # neighbourhood sizes, self included
    A = np.where(adj, 1.0 / np.maximum.outer(n, n), 0.0)
    A[np.diag_indices(4)] = 1 - A.sum(0)
    C = (adj | np.eye(4, dtype=bool)) / n[None, :]
    return A, C


SU = np.array([0.8, 1.0, 1.2, 0.9])
SV = np.array([0.05, 0.1, 0.02, 0.08])
MU = np.array([0.1, 0.08, 0.12, 0.1])
W_O = np.array([1.0, -0.5])


def _fields(x):
    return dataclasses.astuple(x) if dataclasses.is_dataclass(x) else x


def _same(a, b):
    assert a.network == b.network and np.array_equal(a.per_node, b.per_node)
    assert (a.transient is None and b.transient is None) or np.array_equal(a.transient, b.transient)


# ----------------------------------------------------------------------------------------------
# (a) no walk: the old results, bit for bit


@pytest.mark.parametrize("order", ["atc", "cta"])
@pytest.mark.parametrize("regressor", ["gaussian", "sphere"])
def test_no_walk_is_unchanged(order, regressor):
    A, C = _network()
    kw = dict(iterations=40, w_o=W_O, change=(15, W_O + 1))
    base = theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, regressor=regressor, order=order, **kw)
    for Q in (None, 0, 0.0, np.zeros((M, M))):
        _same(base, theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, regressor=regressor, order=order, **kw, Q=Q))
        _same(theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, regressor=regressor, order=order),
              theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, regressor=regressor, order=order, Q=Q))
    R = theory.isotropic(SU, M)
    ly = theory.lyapunov_msd(A, C, MU, R, sigma_v2=SV, order=order, **kw)
    for Q in (None, 0, np.zeros((M, M))):
        _same(ly, theory.lyapunov_msd(A, C, MU, R, sigma_v2=SV, order=order, **kw, Q=Q))
    # the homogeneous part (so the radius) does not see the walk; the walk only shifts T(0)
    plain = theory.ExactRecursion(A, C, MU, SV, SU, M, regressor, order)
    walk = theory.ExactRecursion(A, C, MU, SV, SU, M, regressor, order, Q=Q_WALK)
    assert np.array_equal(plain.dense_operator(), walk.dense_operator()) and plain.radius() == walk.radius()
    W = plain.initial(W_O)
    np.testing.assert_allclose(walk(W), plain(W + Q_WALK), rtol=1e-15, atol=0)
    assert not np.allclose(walk(W), plain(W))


def test_no_walk_matches_the_pre_tracking_values():
    """Values printed by theory.py before Q existed (same inputs), and the 3.1 closed forms."""
    A, C = _network()
    assert theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M).network == pytest.approx(0.0014662801462497041, rel=1e-12)
    assert theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, order="cta", Q=0).network == pytest.approx(0.0015202532896674873, rel=1e-12)
    for reg in ("gaussian", "sphere", "identity"):
        assert _fields(theory.single_node(0.1, M=3, sigma_v2=0.1, regressor=reg, sigma_u2=1.3, Q=None)) == _fields(theory.single_node(0.1, M=3, sigma_v2=0.1, regressor=reg, sigma_u2=1.3))
        assert _fields(theory.single_node(0.1, M=3, sigma_v2=0.1, regressor=reg, sigma_u2=1.3, Q=0)) == _fields(theory.single_node(0.1, M=3, sigma_v2=0.1, regressor=reg, sigma_u2=1.3))
    assert theory.single_node(0.05, M=2, sigma_v2=0.1, Q=0, sigma_u2=1.0).msd == pytest.approx(0.05 * 2 * 0.1 / (2 - 0.05 * 4), rel=1e-12)
    assert theory.first_order_tracking_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, Q=0) == theory.first_order_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M)


# ----------------------------------------------------------------------------------------------
# (b) one node: MSD_i = rho (MSD_{i-1} + Tr Q) + b


@pytest.mark.parametrize("regressor", ["gaussian", "sphere"])
@pytest.mark.parametrize("Q", [2e-3, Q_WALK])
def test_single_node_tracking_equals_exact(regressor, Q):
    N, mu, sv, su = 3, 0.15, 0.05, 1.3
    one = theory.single_node(mu, M=M, sigma_v2=sv, regressor=regressor, sigma_u2=su, Q=Q)
    trQ = np.trace(np.eye(M) * Q) if np.ndim(Q) == 0 else np.trace(Q)
    plain = theory.single_node(mu, M=M, sigma_v2=sv, regressor=regressor, sigma_u2=su)
    assert one.rho == plain.rho and one.msd == pytest.approx((plain.b + plain.rho * trQ) / (1 - plain.rho), rel=1e-14)
    ex = theory.exact_msd(np.eye(N), np.eye(N), mu, sigma_v2=sv, sigma_u2=su, M=M, regressor=regressor, iterations=60, w_o=W_O, Q=Q)
    assert ex.network == pytest.approx(one.msd, rel=1e-10)
    np.testing.assert_allclose(ex.per_node, one.msd, rtol=1e-10)
    np.testing.assert_allclose(ex.transient, one.transient(float(W_O @ W_O), 60), rtol=1e-10)


def test_single_node_tracking_q_form_equals_tier_2():
    mu, sv = 0.3, 0.2
    one = theory.single_node(mu, M=M, sigma_v2=sv, regressor="identity", Q=Q_WALK, sigma_u2=1.0)
    assert one.msd == pytest.approx((mu**2 * M * sv + (1 - mu) ** 2 * np.trace(Q_WALK)) / (1 - (1 - mu) ** 2), rel=1e-14)
    ly = theory.lyapunov_msd(np.eye(1), np.eye(1), mu, theory.isotropic(np.ones(1), M), sigma_v2=sv, iterations=30, w_o=W_O, Q=Q_WALK)
    assert ly.network == pytest.approx(one.msd, rel=1e-10)
    np.testing.assert_allclose(ly.transient, one.transient(float(W_O @ W_O), 30), rtol=1e-10)


@pytest.mark.parametrize("order", ["atc", "cta"])
def test_tiers_2_and_3_agree_at_small_mu(order):
    A, C = _network()
    mu, Q = 0.005, Q_WALK * 1e-3
    t2 = theory.lyapunov_msd(A, C, mu, theory.isotropic(SU, M), sigma_v2=SV, order=order, Q=Q).network
    t3 = theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order=order, Q=Q).network
    assert t2 == pytest.approx(t3, rel=0.01) and t3 > theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order=order).network * 1.5


@pytest.mark.parametrize("order", ["atc", "cta"])
def test_iterated_steady_state_equals_the_dense_solve(order):
    """Large N M iterate W = T(W + J kron Q) instead of solving: both give the same fixed point."""
    A, C = _network()
    dense = theory.ExactRecursion(A, C, MU, SV, SU, M, order=order, Q=Q_WALK)
    it = theory.ExactRecursion(A, C, MU, SV, SU, M, order=order, Q=Q_WALK)
    it._DENSE = 0
    Wd, Wi = dense.steady(), it.steady()
    np.testing.assert_allclose(Wi, Wd, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(dense(Wd), Wd, rtol=1e-10, atol=1e-15)  # a fixed point of the forced map


# ----------------------------------------------------------------------------------------------
# (c) Monte Carlo of the algorithm itself (plain numpy) against tier 3


def _monte_carlo(A, C, mu, sv, su, Q, w_o, order, runs, iterations, rng):
    """Per-run network squared error (iterations, runs): w°(i) = w°(i-1) + q_i, d_l = u_l w°(i) + v_l,
    adapt psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k), combine w_k = sum_l a_lk psi_l."""
    N = A.shape[0]
    L = np.linalg.cholesky(Q)
    wo = np.broadcast_to(w_o, (runs, M)).copy()
    w = np.zeros((runs, N, M))
    out = np.empty((iterations, runs))

    def adapt(w, u, d):
        e = d[:, :, None] - np.einsum("rla,rka->rlk", u, w)  # e[r, l, k] = d_l - u_l w_k
        return w + mu[None, :, None] * np.einsum("lk,rla,rlk->rka", C, u, e)

    for i in range(iterations):
        wo = wo + rng.standard_normal((runs, M)) @ L.T
        u = np.sqrt(su)[None, :, None] * rng.standard_normal((runs, N, M))
        d = np.einsum("rla,ra->rl", u, wo) + np.sqrt(sv) * rng.standard_normal((runs, N))
        if order == "atc":
            w = np.einsum("lk,rla->rka", A, adapt(w, u, d))
        else:
            w = adapt(np.einsum("lk,rla->rka", A, w), u, d)
        out[i] = np.sum((wo[:, None, :] - w) ** 2, axis=2).mean(axis=1)
    return out


@pytest.mark.parametrize("order", ["atc", "cta"])
def test_monte_carlo_agrees_with_exact_tracking(order):
    A, C = _network()
    runs, iterations, tail = 6000, 220, 120
    rng = np.random.default_rng(np.random.SeedSequence([20240611, order == "cta"]))
    sim = _monte_carlo(A, C, MU, SV, SU, Q_WALK, W_O, order, runs, iterations, rng)
    th = theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, order=order, iterations=iterations, w_o=W_O, Q=Q_WALK)
    # transient at a few iterations
    for i in (0, 3, 10, 25, 60):
        mean, se = sim[i].mean(), sim[i].std(ddof=1) / np.sqrt(runs)
        assert abs(mean - th.transient[i]) < 4 * se + 1e-9 * th.transient[i], (i, mean, th.transient[i], se)
    # steady state: each run's average over the converged tail is one independent sample
    per_run = sim[-tail:].mean(axis=0)
    mean, se = per_run.mean(), per_run.std(ddof=1) / np.sqrt(runs)
    assert th.transient[-tail:] == pytest.approx(th.network, rel=1e-6)
    assert abs(mean - th.network) < 4 * se + 1e-9 * th.network, (mean, th.network, se)
    # and it can tell: without the walk, or with the walk added after T (W = T(W) + J kron Q), it fails
    off = theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, order=order).network
    assert abs(mean - off) > 20 * se and abs(mean - (th.network + np.trace(Q_WALK))) > 20 * se


# ----------------------------------------------------------------------------------------------
# (d) the optimal common step


@pytest.mark.parametrize("order", ["atc", "cta"])
def test_tracking_msd_is_u_shaped_around_the_optimal_step(order):
    A, _ = _network()
    C = np.eye(4)
    opt = theory.optimal_tracking_step(A, C, sigma_v2=SV, sigma_u2=SU, M=M, order=order, Q=Q_WALK)
    msd = lambda mu, Q=Q_WALK: theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, order=order, Q=Q).network  # noqa: E731
    assert 0 < opt.mu < opt.mu_edge and opt.msd == pytest.approx(msd(opt.mu), rel=1e-12)
    assert msd(0.5 * opt.mu) > opt.msd and msd(0.9 * opt.mu) > opt.msd and msd(1.1 * opt.mu) > opt.msd
    if 2 * opt.mu < opt.mu_edge:
        assert msd(2 * opt.mu) > opt.msd
    # the edge is the mean-square edge of the common step
    theory.check_stability(A, C, opt.mu_edge * (1 - 1e-6), sigma_v2=SV, sigma_u2=SU, M=M, order=order)
    with pytest.raises(theory.UnstableError):
        theory.check_stability(A, C, opt.mu_edge * (1 + 1e-6), sigma_v2=SV, sigma_u2=SU, M=M, order=order)
    # slower walks: smaller optimal steps, at small mu sqrt(100) times smaller per factor 100 in Q
    # (tier 1: mu* ~ sqrt(Tr Q)), with the tier-1 optimum closing in on the exact one
    slow, slower = (theory.optimal_tracking_step(A, C, sigma_v2=SV, sigma_u2=SU, M=M, order=order, Q=Q_WALK * f) for f in (1e-2, 1e-4))
    assert slower.mu < slow.mu < opt.mu and slow.msd < opt.msd and slow.mu_edge == opt.mu_edge
    assert slower.mu / slow.mu == pytest.approx(0.1, rel=0.15)
    first = [theory.optimal_tracking_step(A, C, sigma_v2=SV, sigma_u2=SU, M=M, order=order, Q=Q_WALK * f, tier="first_order")
             for f in (1e-2, 1e-4)]
    err = [abs(f.mu / e.mu - 1) for f, e in zip(first, (slow, slower))]
    assert err[1] < 0.25 * err[0] and err[1] < 0.03 and first[1].msd == pytest.approx(slower.msd, rel=0.01)


def test_single_node_optimal_step_against_a_grid():
    """A = C = I, identical nodes: the optimum of the closed form (b + rho Tr Q)/(1 - rho), and the edge 2/((M+2) sigma_u^2)."""
    su, sv, Q = 1.3, 0.1, 1e-3
    opt = theory.optimal_tracking_step(np.eye(3), np.eye(3), sigma_v2=sv, sigma_u2=su, M=M, Q=Q)
    assert opt.mu_edge == pytest.approx(2 / ((M + 2) * su), rel=1e-7)
    grid = np.linspace(1e-3, 0.99 * opt.mu_edge, 20001)
    vals = [theory.single_node(m, M=M, sigma_v2=sv, regressor="gaussian", sigma_u2=su, Q=Q).msd for m in grid]
    assert opt.mu == pytest.approx(grid[int(np.argmin(vals))], abs=2 * (grid[1] - grid[0]))
    assert opt.msd == pytest.approx(min(vals), rel=1e-7) and opt.msd <= min(vals) * (1 + 1e-12)
    q_form = theory.optimal_tracking_step(np.eye(1), np.eye(1), sigma_v2=sv, sigma_u2=1.0, M=M, regressor="identity", Q=Q)
    assert q_form.mu_edge == pytest.approx(2.0, rel=1e-7)
    vals = [theory.single_node(m, M=M, sigma_v2=sv, regressor="identity", Q=Q, sigma_u2=1.0).msd for m in grid]
    assert q_form.msd <= min(vals) * (1 + 1e-9)


# ----------------------------------------------------------------------------------------------
# (e) bad Q


@pytest.mark.parametrize("Q", [-1e-3, np.eye(3), np.ones(2), np.array([[1.0, 0.5], [0.0, 1.0]]),
                               np.array([[1.0, 2.0], [2.0, 1.0]]), np.nan, "walk"])
def test_bad_walk_is_refused(Q):
    A, C = _network()
    calls = [
        lambda: theory.single_node(0.1, M=M, sigma_v2=0.1, Q=Q, sigma_u2=1.0),
        lambda: theory.lyapunov_msd(A, C, MU, theory.isotropic(SU, M), sigma_v2=SV, Q=Q),
        lambda: theory.exact_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, Q=Q),
        lambda: theory.ExactRecursion(A, C, MU, SV, SU, M, Q=Q),
        lambda: theory.first_order_tracking_msd(A, C, MU, sigma_v2=SV, sigma_u2=SU, M=M, Q=Q),
        lambda: theory.optimal_tracking_step(A, C, sigma_v2=SV, sigma_u2=SU, M=M, Q=Q),
    ]
    for call in calls:
        with pytest.raises(ValueError, match="Q"):
            call()


def test_optimal_step_needs_a_walk():
    A, C = _network()
    for Q in (None, 0, np.zeros((M, M))):
        with pytest.raises(ValueError, match="nonzero"):
            theory.optimal_tracking_step(A, C, sigma_v2=SV, sigma_u2=SU, M=M, Q=Q)
    with pytest.raises(ValueError, match="tier"):
        theory.optimal_tracking_step(A, C, sigma_v2=SV, sigma_u2=SU, M=M, Q=Q_WALK, tier="tier4")


# ----------------------------------------------------------------------------------------------
# (f) tier 1


def test_first_order_tracking_approaches_exact():
    """mu -> mu/2 with Q -> Q/4 (both MSD terms ~ mu): the relative error of tier 1 halves (it is O(mu))."""
    A, _ = _network()
    C = np.eye(4)
    errs = []
    for mu in (0.04, 0.02, 0.01):
        Q = Q_WALK * 0.01 * (mu / 0.02) ** 2
        ex = theory.exact_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, Q=Q).network
        t1 = theory.first_order_tracking_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M, Q=Q)
        lag = t1 - theory.first_order_msd(A, C, mu, sigma_v2=SV, sigma_u2=SU, M=M)
        assert lag == pytest.approx(np.trace(Q) / (2 * mu * np.sum(theory.perron_vector(A) * SU)), rel=1e-12)
        assert 0.3 < lag / t1 < 0.7  # both terms matter
        errs.append(abs(t1 - ex) / ex)
    assert errs[2] < 0.6 * errs[1] < 0.36 * errs[0] and errs[2] < 0.02
    # non-cooperative LMS, identical nodes: mu M sigma_v^2 / 2 + Tr Q / (2 mu sigma_u^2)
    assert theory.first_order_tracking_msd(np.eye(3), np.eye(3), 0.01, sigma_v2=0.1, sigma_u2=1.3, M=M, Q=Q_WALK) == pytest.approx(
        0.01 * M * 0.1 / 2 + np.trace(Q_WALK) / (2 * 0.01 * 1.3), rel=1e-12)
