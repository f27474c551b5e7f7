"""Open algorithms (issue 18): consensus on both kinds with its theory and Tu & Sayed 2012's
instability, NLMS through the step rules' data gains, theory only where it applies, divergence per
algorithm, and user stages placed anywhere with their reads checked before the first iteration."""

import numpy as np
import pytest

import diffswarm
from diffswarm import presets, theory
from diffswarm.algorithms import ALGORITHMS, Algorithm, register
from diffswarm.core.rng import NoiseStream, run_generators
from diffswarm.errors import CompositionError
from diffswarm.stages.stepsize import STEP_SIZE_POLICIES, policy

STATIC = presets.static()

#: Tu & Sayed 2012's two-node example: every node alone and diffusion are stable, consensus is not
TWO = {"graph.kind": "adjacency", "graph.adjacency": [[0, 1], [1, 0]], "data.sigma_v2": [0.01], "diffusion.mu": [0.4],
       "simulation.iterations": 300, "simulation.steady_fraction": 0.3}
A_TWO = np.array([[0.1, 0.9], [0.9, 0.1]])


def test_consensus_theory_matches_the_engine_on_a_static_network():
    ds = diffswarm.simulate_static(STATIC.replace(**{"simulation.algorithms": ["consensus", "atc"], "simulation.iterations": 1200}),
                                   runs=60)
    d = ds.sel(algorithm="consensus")
    assert abs(float(d.msd_steady) - float(d.msd_steady_theory)) < 4 * float(d.msd_steady_se)
    # and it is not ATC's number: consensus is worse than ATC on this network (Tu & Sayed 2012)
    assert float(d.msd_steady_theory) > float(ds.msd_steady_theory.sel(algorithm="atc")) * 1.01
    transient = d.msd_theory.values[[5, 50, 200]]
    assert np.all(np.abs(d.msd.values[[5, 50, 200]] - transient) < 4 * d.msd_se.values[[5, 50, 200]])


def test_consensus_diverges_where_each_node_and_diffusion_are_stable():
    cfg = STATIC.replace(**{**TWO, "simulation.algorithms": ["noncooperative", "atc", "cta", "consensus"]})
    for order in ("atc", "cta"):
        theory.check_stability(A_TWO, np.eye(2), 0.4, sigma_u2=1.0, sigma_v2=0.01, M=2, order=order)
    with pytest.raises(theory.UnstableError, match="spectral radius 1.2"):
        diffswarm.simulate_static(cfg, A=A_TWO, runs=20)  # the pre-check refuses what the theory shows unstable
    ds = diffswarm.simulate_static(cfg.replace(**{"simulation.theory": False}), A=A_TWO, runs=20, raise_on_divergence=False)
    at = ds.diverged_at.sel(algorithm="consensus").values
    assert (at > 0).all() and ds.attrs["diverged_at_iteration"] == at.min()
    assert "consensus" in ds.attrs["diverged"] and "every other row ran to the end" in ds.attrs["diverged"]
    assert np.isposinf(ds.msd.sel(algorithm="consensus").values[at.min():]).all()
    for s in ("noncooperative", "atc", "cta"):  # the others run to the end, bit for bit as alone
        assert (ds.diverged_at.sel(algorithm=s).values == -1).all() and np.isfinite(ds.msd.sel(algorithm=s).values).all()
    alone = diffswarm.simulate_static(cfg.replace(**{"simulation.theory": False, "simulation.algorithms": ["atc"]}), A=A_TWO, runs=20)
    assert np.array_equal(alone.msd.values[0], ds.msd.sel(algorithm="atc").values)


def test_consensus_runs_on_a_swarm():
    ds = diffswarm.simulate(presets.paper(), algorithms=["atc", "consensus"], runs=2, iterations=150)
    c = ds.sel(algorithm="consensus")
    assert np.isfinite(c.msd.values).all() and c.centroid_distance.values[-1] < 0.5 * c.centroid_distance.values[0]
    assert not np.array_equal(c.msd.values, ds.msd.sel(algorithm="atc").values)


# ---- NLMS ----------------------------------------------------------------------------------------


def _nlms_reference(cfg, runs, eps):
    """Non-cooperative NLMS by hand from the engine's own noise stream: w <- w + mu u^T e / (eps + ||u||^2)."""
    net = diffswarm.static.resolve(cfg)
    N, M, T = net.N, cfg.data.taps, cfg.simulation.iterations
    noise = NoiseStream(run_generators(cfg.simulation.seed, range(runs)), (N, M + 1), T)
    w = np.zeros((runs, N, M))
    out = np.empty((T, runs, N, M))
    for i in range(T):
        z = noise.next()
        u = z[..., :M] * np.sqrt(net.sigma_u2)[:, None]
        d = u @ net.w_o + np.sqrt(net.sigma_v2) * z[..., M]
        e = d - np.einsum("rkm,rkm->rk", u, w)
        w = w + (net.mu / (eps + (u * u).sum(-1)) * e)[..., None] * u
        out[i] = w
    return net.w_o - out


def test_noncooperative_nlms_is_normalised_lms_and_carries_no_lms_theory():
    register(Algorithm("noncooperative-nlms", "non-cooperative NLMS", step_size="nlms", cooperative=False,
                       networks=("mobile", "static")))
    try:
        cfg = STATIC.replace(**{"simulation.algorithms": ["noncooperative-nlms"], "diffusion.mu": [1.0], "simulation.iterations": 300,
                                "stepsize.nlms.eps": 0.01})
        ds = diffswarm.simulate_static(cfg, runs=1)  # mu = 1: stable for NLMS (0 < mu < 2), unstable for LMS here
        np.testing.assert_allclose(ds.w_error.values[0], _nlms_reference(cfg, 1, 0.01)[:, 0], rtol=1e-10, atol=1e-13)
        assert "msd_steady_theory" not in ds and "'nlms' is not the fixed LMS step" in ds.attrs["theory_not_computed"]
        with pytest.raises(theory.UnstableError):  # LMS at mu = 1 is what the theory would have refused
            diffswarm.simulate_static(cfg.replace(**{"simulation.algorithms": ["noncooperative"]}), runs=1)
    finally:
        ALGORITHMS.pop("noncooperative-nlms")


def test_atc_nlms_shares_normalised_data_terms():
    base = STATIC.replace(**{"simulation.algorithms": ["atc-nlms", "atc"], "diffusion.mu": [0.5], "simulation.iterations": 400})
    own, shared = (diffswarm.simulate_static(base.replace(**{"diffusion.share_data": c}), runs=8) for c in (False, True))
    for ds in (own, shared):
        assert np.isfinite(ds.msd.values).all() and float(ds.msd_steady.sel(algorithm="atc-nlms")) < 0.1 * float(ds.msd.values[0, 0])
        assert np.isnan(ds.msd_steady_theory.sel(algorithm="atc-nlms")) and np.isfinite(ds.msd_steady_theory.sel(algorithm="atc"))
    assert not np.array_equal(own.msd.values, shared.msd.values)
    m = diffswarm.simulate(presets.paper(), algorithms=["atc-nlms", "atc"], runs=2, iterations=40)
    # the range model's regressors are unit directions: NLMS is LMS with mu / (1 + eps)
    assert np.isfinite(m.msd.values).all() and not np.array_equal(m.msd.values[0], m.msd.values[1])


def test_theory_false_skips_the_pre_check_and_the_theory():
    cfg = STATIC.replace(**{"simulation.algorithms": ["noncooperative"], "diffusion.mu": [1.0], "simulation.iterations": 30})
    with pytest.raises(theory.UnstableError):
        diffswarm.simulate_static(cfg, runs=2)
    ds = diffswarm.simulate_static(cfg.replace(**{"simulation.theory": False}), runs=2, raise_on_divergence=False)
    assert "msd_theory" not in ds and ds.attrs["theory_not_computed"] == "noncooperative: simulation.theory is false"


# ---- divergence per algorithm --------------------------------------------------------------------


@pytest.fixture
def exploding():
    @policy("growing")
    def growing(mu_prev, ctx, *, mu):
        """mu_{k,i} = 1.5 mu_{k,i-1}: it must diverge."""
        return 1.5 * mu_prev

    register(Algorithm("exploding", "ever-growing step", step_size="growing", networks=("mobile", "static")))
    yield
    ALGORITHMS.pop("exploding"), STEP_SIZE_POLICIES.pop("growing")


def test_one_diverging_algorithm_keeps_the_others_to_the_end(exploding):
    cfg = presets.paper().replace(**{"simulation.algorithms": ["atc", "exploding", "proposed"]})
    with pytest.raises(diffswarm.SimulationDiverged) as exc:
        diffswarm.simulate(cfg, runs=3, iterations=120)
    ds = exc.value.partial
    at = ds.diverged_at.sel(algorithm="exploding").values
    assert (at > 0).all() and exc.value.iteration == at.min() and "'exploding' run" in str(exc.value)
    assert np.isposinf(ds.msd.sel(algorithm="exploding").values[at.max():]).all()
    assert np.isnan(ds.step_size.sel(algorithm="exploding").values[at.max():]).all()  # a diverged row's other curves: NaN
    alone = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=3, iterations=120)
    for a in ("atc", "proposed"):
        assert (ds.diverged_at.sel(algorithm=a).values == -1).all()
        assert np.array_equal(ds.msd.sel(algorithm=a).values, alone.msd.sel(algorithm=a).values)
        assert np.array_equal(ds.positions.sel(algorithm=a).values, alone.positions.sel(algorithm=a).values)


def test_the_cli_names_what_diverged(exploding, tmp_path, capsys):
    from diffswarm.cli import main

    p = tmp_path / "c.toml"
    p.write_text('[simulation]\nruns = 2\niterations = 80\nsnapshots = [0]\nalgorithms = ["atc", "exploding"]\n')
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "'exploding' run 0" in err and "'atc'" not in err
    summary = (tmp_path / "o" / "summary.md").read_text()
    assert "Diverged" in summary and "'exploding'" in summary
    ds = diffswarm.load_results(tmp_path / "o" / "results.nc")
    assert np.isfinite(ds.msd.sel(algorithm="atc").values).all()


# ---- user stages ---------------------------------------------------------------------------------


def test_a_user_stage_anywhere_sees_the_state_it_asks_for():
    seen = []

    def measure(i, obs, w):  # after sensing: this iteration's data, before the estimates move
        seen.append((i, float(np.abs(obs.d).mean()), w.copy()))
        return {}

    cfg = presets.paper().replace(**{"simulation.algorithms": ["atc"]})
    ds = diffswarm.simulate(cfg, runs=2, iterations=5, stages={"after": {"sense": measure}})
    assert [s[0] for s in seen] == list(range(5)) and np.array_equal(seen[0][2], np.zeros_like(seen[0][2]))
    assert np.array_equal(ds.msd.values, diffswarm.simulate(cfg, runs=2, iterations=5).msd.values)

    def halve(w):  # before diffusion: a stage may change the state
        return {"w": 0.5 * w}

    halved = diffswarm.simulate(cfg, runs=2, iterations=5, stages={"before": {"diffuse": [halve]}})
    assert not np.array_equal(halved.msd.values, ds.msd.values)
    st = []
    diffswarm.simulate_static(STATIC, runs=2, iterations=3, stages={"after": {"measure": lambda obs: st.append(obs.u.shape) or {}}})
    assert st == [(8, 10, 2)] * 3  # 4 strategies x 2 runs


def test_a_composition_refuses_a_read_nobody_writes():
    def typo(i, obss):
        return {}

    with pytest.raises(CompositionError, match=r"stage 'typo' reads 'obss', which neither the state nor an earlier stage "
                                               r"provides; available: .*\bobs\b"):
        diffswarm.simulate(presets.paper(), runs=1, iterations=3, stages={"after": {"sense": typo}})
    with pytest.raises(CompositionError, match=r"reads 'obs'"):  # before sensing, the data do not exist yet
        diffswarm.simulate(presets.paper(), runs=1, iterations=3, stages={"before": {"sense": lambda obs: {}}})
    with pytest.raises(CompositionError, match=r"no stage named 'sensing'; this composition's stages: .*sense"):
        diffswarm.simulate(presets.paper(), runs=1, iterations=3, stages={"after": {"sensing": typo}})
    with pytest.raises(CompositionError, match="keys 'before' or 'after'"):
        diffswarm.simulate(presets.paper(), runs=1, iterations=3, stages={"during": {}})


def test_a_stage_that_returns_what_it_does_not_declare_is_refused():
    from diffswarm.core.stage import writes
    from diffswarm.engine import stage

    @writes("note")
    def noisy(w):
        return {"note": 1, "other": 2}

    with pytest.raises(CompositionError, match="returned 'other', which it does not declare"):
        diffswarm.simulate(presets.paper(), runs=1, iterations=2, stages={"after": {"diffuse": stage(noisy)}})
