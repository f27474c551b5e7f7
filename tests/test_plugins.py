"""A user's additions, written with public names only, each in about 30 lines, each run on static
and mobile networks: an update order with its theory declaration, a step rule with its own
parameter, a figure-eight target and a permanent-failure fault model."""

import numpy as np
import pytest

import diffswarm
from diffswarm import presets, theory
from diffswarm.algorithms import ALGORITHMS, Algorithm, register
from diffswarm.core.constraints import Real, param
from diffswarm.errors import ConfigError
from diffswarm.stages import faults, target
from diffswarm.stages.faults import FAULT_MODELS, Availability, fault_model
from diffswarm.stages.orders import ORDERS, Recursion, order
from diffswarm.stages.stepsize import STEP_SIZE_POLICIES, policy
from diffswarm.stages.target import TRAJECTORIES, trajectory

# ---- the additions (each as a user would write it) -----------------------------------------------


@order("combine-adapt-combine", recursion=Recursion(X=lambda A: A.T @ A.T, Y="A^T", Z="A^T"))
def combine_adapt_combine(x, op):
    """w <- combine(adapt(combine(w))): B_i = A^T (I - M R_i) A^T, noise A^T M s_i."""
    return op.combine(op.adapt(op.combine(x)))


@policy("error-clipped", c=param(1.0, Real(0, lo_open=True), "c: the step never exceeds c / |e_k|", row=True))
def error_clipped(mu_prev, ctx, *, mu, c):
    """mu_{k,i} = min(mu_k, c / |e_k(i)|), the a-priori error at the node's own data."""
    return np.minimum(mu, c / np.maximum(np.sqrt(ctx.e2), 1e-12))


@trajectory("figure_eight_user")
def figure_eight(i, w_prev, ctx, *, size, omega):
    """w°(t) = start + size (sin omega t, sin omega t cos omega t[, 0]), t = i dt."""
    start = ctx.memory.setdefault("start", w_prev.copy())
    t = omega * i * np.broadcast_to(ctx.dt, (ctx.B, 1))
    out = start.copy()
    out[:, :1] += size * np.sin(t)
    out[:, 1:2] += size * np.sin(t) * np.cos(t)
    return out


@fault_model("permanent")
def permanent(i, ctx, *, nodes, at):
    """These nodes fail at iteration ``at`` and never recover."""
    alive = np.ones((ctx.B, ctx.N), bool)
    if i >= at:
        alive[:, list(nodes)] = False
    return Availability(alive=alive)


BOTH = ("mobile", "static")
register(Algorithm("cac", "combine-adapt-combine", order="combine-adapt-combine", networks=BOTH))
register(Algorithm("clipped-atc", "ATC, error-clipped step", step_size="error-clipped", networks=BOTH))


@pytest.fixture(scope="module", autouse=True)
def _unregister():
    yield
    for registry, name in ((ORDERS, "combine-adapt-combine"), (STEP_SIZE_POLICIES, "error-clipped"), (ALGORITHMS, "cac"),
                           (ALGORITHMS, "clipped-atc"), (TRAJECTORIES, "figure_eight_user"), (FAULT_MODELS, "permanent")):
        registry.pop(name)


MOBILE = presets.paper().replace(**{"simulation.snapshots": [0, 30, 59]})
STATIC = presets.static().replace(**{"simulation.iterations": 200})


def _mobile(algorithms, **kw):
    return diffswarm.simulate(MOBILE.replace(**{"simulation.algorithms": algorithms}), runs=2, iterations=60, **kw)


def _static(algorithms, cfg=STATIC, **kw):
    return diffswarm.simulate_static(cfg.replace(**{"simulation.algorithms": algorithms}), runs=4, **kw)


# ---- the order -----------------------------------------------------------------------------------


def test_an_order_runs_on_both_kinds_and_differs_from_atc():
    for run in (_mobile, _static):
        ds = run(["atc", "cac"])
        a, b = (ds.msd.sel(**{ds.msd.dims[0]: n}).values for n in ("atc", "cac"))
        assert np.isfinite(b).all() and not np.array_equal(a, b)


def test_an_orders_declared_theory_matches_its_simulation():
    """The steady state of the declared recursion B_i = A^T (I - M R_i) A^T against 60 runs, 4 s.e."""
    cfg = presets.static().replace(**{"simulation.iterations": 1200, "simulation.algorithms": ["cac", "atc"]})
    ds = diffswarm.simulate_static(cfg, runs=60)
    for s in ("cac", "atc"):
        d = ds.sel(algorithm=s)
        assert abs(float(d.msd_steady) - float(d.msd_steady_theory)) < 4 * float(d.msd_steady_se), s
    assert float(ds.msd_steady_theory.sel(algorithm="cac")) != pytest.approx(float(ds.msd_steady_theory.sel(algorithm="atc")), rel=1e-3)
    A, C = ds.A.values, ds.C.values
    ex = theory.exact_msd(A, C, 0.05, sigma_u2=[1.0], sigma_v2=[0.1], M=2, order="combine-adapt-combine")
    assert ex.network == pytest.approx(float(ds.msd_steady_theory.sel(algorithm="cac")), rel=1e-12)


# ---- the step rule -------------------------------------------------------------------------------


def test_a_step_rule_with_its_own_parameter_on_both_kinds():
    """The rule's own c is a config field ([stepsize.error-clipped] c), validated alike on both kinds,
    and changes only the rows of the algorithm that uses it."""
    tight = {"stepsize.error-clipped.c": 1e-3}
    runs = {"mobile": lambda cfg: diffswarm.simulate(cfg, runs=2, iterations=60),
            "static": lambda cfg: diffswarm.simulate_static(cfg, runs=4)}
    for kind, cfg, names in (("mobile", MOBILE, "simulation.algorithms"), ("static", STATIC, "simulation.algorithms")):
        cfg = cfg.replace(**{names: ["clipped-atc", "atc"]})
        loose, clipped = runs[kind](cfg), runs[kind](cfg.replace(**tight))
        dim = loose.msd.dims[0]
        pick = lambda ds, a: ds.msd.sel(**{dim: a}).values  # noqa: E731
        assert np.array_equal(pick(loose, "atc"), pick(clipped, "atc")), kind
        assert not np.array_equal(pick(loose, "clipped-atc"), pick(clipped, "clipped-atc")), kind
        with pytest.raises(ConfigError, match=r"stepsize\.error-clipped\.c: must be > 0, got -1"):
            cfg.replace(**{"stepsize.error-clipped.c": -1.0})
    step = runs["mobile"](MOBILE.replace(**{"simulation.algorithms": ["clipped-atc"], **tight})).step_size.values
    assert 0 < step.min() and step.max() < 0.5  # c / |e_k| < mu = 0.5 far from the target
    ds = _static(["clipped-atc"])
    assert "msd_theory" not in ds and "'error-clipped' is not the fixed LMS step" in ds.attrs["theory_not_computed"]


# ---- the target and the fault model --------------------------------------------------------------


def test_a_figure_eight_target_on_both_kinds():
    still = _mobile(["atc"])
    eight = _mobile(["atc"], inputs=[target.trajectory_stage("figure_eight_user", dt=0.5, size=30.0, omega=0.1)])
    t = 0.1 * 0.5 * np.arange(60)
    np.testing.assert_allclose(eight.target_path.values[0], 120.0 + 30.0 * np.c_[np.sin(t), np.sin(t) * np.cos(t)], rtol=1e-12)
    assert not np.array_equal(still.msd.values, eight.msd.values)
    fixed, moving = _static(["atc"]), _static(["atc"], inputs=[target.trajectory_stage("figure_eight_user", size=0.5, omega=0.05)])
    assert np.isfinite(moving.msd.values).all() and moving.msd.values[0, -50:].mean() > 3 * fixed.msd.values[0, -50:].mean()


def test_a_permanent_failure_on_both_kinds():
    ds = _mobile(["atc"], inputs=[faults.fault_stage("permanent", nodes=(1, 2), at=20)])
    np.testing.assert_array_equal(ds.live_fraction.values[0], np.where(np.arange(60) >= 20, 48 / 50, 1.0))
    x = ds.positions.values[0, :, 1]  # node 1 at i = 0, 30, 59: frozen after its failure
    assert np.array_equal(x[1], x[2]) and not np.array_equal(x[0], x[1])
    st = _static(["atc"], inputs=[faults.fault_stage("permanent", nodes=(0,), at=50)], keep_runs=True)
    np.testing.assert_array_equal(st.live_fraction.values[0], np.where(np.arange(200) >= 50, 0.9, 1.0))
    w_err = st.w_error.values[0, :, 0]  # node 0 learns nothing after it fails: its error stays
    assert np.array_equal(w_err[60], w_err[199]) and not np.array_equal(w_err[20], w_err[60])
