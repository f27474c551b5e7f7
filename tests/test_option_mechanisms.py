"""Each option's own mechanism, not only "the result differs" (issue 22 item 12).

Every test here asserts a property that the option's mechanism sets and that ignoring the option
(its default in its place, delta for 1 - delta, a window one iteration longer or shorter) breaks:

- simulation.divergence_factor: a row diverges at the first iteration i >= 1 at which its MSD passes
  factor x max(MSD at i = 0, 1), read off the same run with the limit off;
- diffusion.delta: v^g_{k,i} = v^g_{k,i-1} + delta sum_l c_lk (v_{l,i} - v^g_{k,i-1}) (model.md 2.2
  step 6), watched at delta = 0.2, where delta and 1 - delta differ; at delta = 1 v^g is the data
  average of the velocities alone;
- the static steady window and the summaries' late window: exactly the last fraction of the
  iterations, int(T (1 - f)) .. T - 1;
- the transit: the centroid covers xi1 / (1 - xi2) dt per iteration, so the capture iteration
  follows the distance, the capture radius, dt, xi1 and xi2.
"""

import numpy as np
import pytest
import xarray as xr

import diffswarm
from diffswarm import presets

# ----------------------------------------------------------------------------------------------
# simulation.divergence_factor


def _first_passing(msd, factor, floor=1.0):
    """Per run: the first i >= 1 with msd[i] > factor max(msd[0], floor) (the limit is set at i = 0), -1 if none."""
    limit = factor * np.maximum(msd[:, :1], floor)
    past = msd[:, 1:] > limit
    return np.where(past.any(axis=1), past.argmax(axis=1) + 1, -1)


def _diverging(kind):
    if kind == "mobile":  # mu past the LMS bound 2 (unit regressors): the MSD grows ~ 2.3x per iteration
        cfg = presets.paper().replace(**{"diffusion.mu": 2.5, "simulation.algorithms": ["atc"], "simulation.snapshots": [],
                                         "simulation.iterations": 30, "simulation.runs": 3})
        return cfg, lambda c: diffswarm.simulate(c, keep_runs=True, raise_on_divergence=False)
    # far past the mean-square bound: the runs' MSD grows ~ 5x per iteration, each run at its own pace;
    # with this w° run 1 starts below 1, where the limit is factor x 1
    cfg = presets.static().replace(**{"simulation.algorithms": ["atc"], "diffusion.mu": [3.0], "simulation.runs": 3,
                                      "data.w_o": [0.5, -0.5], "simulation.iterations": 40, "simulation.theory": False})
    return cfg, lambda c: diffswarm.simulate_static(c, keep_runs=True, raise_on_divergence=False)


@pytest.mark.parametrize("kind", ["mobile", "static"])
def test_divergence_factor_sets_the_iteration_of_divergence(kind):
    """diverged_at = the first iteration at which the MSD of the same run, run with the limit off, passes
    factor x max(its first value, 1); three factors, three different iterations (per run for static)."""
    cfg, sim = _diverging(kind)
    free = sim(cfg.replace(**{"simulation.divergence_factor": 0.0}))
    msd = free.msd_run.values.reshape(-1, cfg.simulation.iterations)  # (runs, T): one algorithm (and one point)
    assert np.isfinite(msd).all() and (free.diverged_at.values == -1).all()  # nothing overflows in T
    seen, floor_matters = set(), False
    for factor in (10.0, 1e3, 1e8):
        ds = sim(cfg.replace(**{"simulation.divergence_factor": factor}))
        at = ds.diverged_at.values.reshape(-1)
        want = _first_passing(msd, factor)
        assert (want > 0).all(), (factor, want)
        np.testing.assert_array_equal(at, want, err_msg=f"divergence_factor = {factor:g}")
        for r, i in enumerate(at):  # up to there the run is the same run, bit for bit
            np.testing.assert_array_equal(ds.msd_run.values.reshape(msd.shape)[r, :i], msd[r, :i])
        assert "divergence_factor" in ds.attrs["diverged"]
        seen.add(int(at.min()))
        floor_matters |= not np.array_equal(want, _first_passing(msd, factor, floor=0.0))
    assert len(seen) == 3
    assert floor_matters == (kind == "static")  # the max(., 1) is seen where a run starts below 1


# ----------------------------------------------------------------------------------------------
# diffusion.delta: the v^g update


@pytest.mark.parametrize("alg", ["noncooperative", "centralized"])
def test_delta_is_the_step_of_the_velocity_estimate(alg):
    """v^g_{k,i} = (1 - delta) v^g_{k,i-1} + delta sum_l c_lk v_{l,i} at delta = 0.2: the node's own
    v_{k,i} (noncooperative, C = I) or the live nodes' mean velocity (the fusion centre, c = 1/N).
    v^g_{k,-1} = 0, so v^g_{k,0} = delta x the data term."""
    delta = 0.2
    cfg = presets.paper().replace(**{"simulation.algorithms": [alg], "simulation.iterations": 25, "simulation.snapshots": [],
                                     "diffusion.delta": delta, "initial.vg": "zero"})
    seen = []

    def watch(vg, v):  # right after the diffusion step: v^g_{k,i}, and the v_{k,i} it used
        seen.append((vg.copy(), v.copy()))
        return {}

    diffswarm.simulate(cfg, runs=2, stages={"after": {"diffuse": watch}})
    assert len(seen) == cfg.simulation.iterations
    prev = np.zeros_like(seen[0][0])
    for i, (vg, v) in enumerate(seen):
        data = v if alg == "noncooperative" else np.broadcast_to(v.mean(axis=1, keepdims=True), v.shape)
        np.testing.assert_allclose(vg, (1 - delta) * prev + delta * data, rtol=1e-12, atol=1e-14, err_msg=f"i = {i}")
        prev = vg
    assert min(np.abs(vg).max() for vg, _ in seen[5:]) > 0.1  # v^g is not small: the check has teeth


def test_delta_one_makes_v_g_the_data_average():
    """delta = 1: v^g_{k,i} forgets v^g_{k,i-1}. The fusion centre's v^g is then the swarm's mean velocity
    (velocity MSE 0), and a noncooperative node's v^g its own velocity (velocity MSE = disagreement)."""
    cfg = presets.paper().replace(**{"simulation.algorithms": ["centralized", "noncooperative", "atc"], "simulation.snapshots": [],
                                     "diffusion.delta": 1.0})
    ds = diffswarm.simulate(cfg, runs=2, iterations=30)
    assert ds.velocity_mse.sel(algorithm="centralized").values.max() < 1e-28
    np.testing.assert_allclose(ds.velocity_mse.sel(algorithm="noncooperative").values,
                               ds.disagreement.sel(algorithm="noncooperative").values, rtol=1e-9)
    assert ds.velocity_mse.sel(algorithm="atc").values.min() > 1e-6  # cooperating nodes average several velocities


# ----------------------------------------------------------------------------------------------
# the windows: static steady state, and the summaries' late MSD


def test_static_steady_window_is_exactly_the_last_fraction():
    """T = 40, steady_fraction = 0.25: msd_steady is the run mean of each run's mean over i = 30..39."""
    cfg = presets.static().replace(**{"simulation.algorithms": ["atc", "noncooperative"], "simulation.runs": 3,
                                      "simulation.iterations": 40, "simulation.steady_fraction": 0.25, "simulation.theory": False})
    ds = diffswarm.simulate_static(cfg, keep_runs=True)
    x = ds.msd_run.transpose("algorithm", "run", "iteration").values

    def window(lo):
        return x[:, :, lo:40].mean(axis=2).mean(axis=1)

    np.testing.assert_allclose(ds.msd_steady.values, window(30), rtol=1e-13)
    for lo in (29, 31):  # one iteration more or less is told apart
        assert np.abs(window(lo) / window(30) - 1).min() > 1e-6, lo
    # the standard error is over the same per-run window means
    np.testing.assert_allclose(ds.msd_steady_se.values, x[:, :, 30:].mean(axis=2).std(axis=1, ddof=1) / np.sqrt(3), rtol=1e-12)


def _late_dataset():
    """T = 40: MSD 1 everywhere but 1000 at i = 29 (just outside the last quarter) and 100 at i = 30 (its first iteration)."""
    T, R = 40, 2
    msd = np.ones((1, R, T))
    msd[:, :, 29], msd[:, :, 30] = 1000.0, 100.0
    msd[:, 1, 35] = 11.0  # the runs differ
    return xr.Dataset({"msd_run": (("algorithm", "run", "iteration"), msd), "msd": (("algorithm", "iteration"), msd.mean(axis=1))},
                      coords={"algorithm": ["atc"], "run": np.arange(R), "iteration": np.arange(T)})


def test_summary_late_window_is_exactly_the_last_quarter():
    """'late' = iterations 30..39 of 40: run 0 (100 + 9) / 10, run 1 (100 + 10 + 8) / 10."""
    from diffswarm import summary

    ds = _late_dataset()
    np.testing.assert_allclose(summary.late_runs(ds, "atc"), [10.9, 11.9], rtol=1e-14)
    assert summary._tail_db(ds, "atc") == pytest.approx(10 * np.log10(11.4), rel=1e-12)


# ----------------------------------------------------------------------------------------------
# the transit: what the arrival time follows


@pytest.mark.parametrize("changes, T", [
    ({}, 205),
    ({"motion.dt": 0.4, "target.capture_radius": 30.0}, 220),
    ({"network.dim": 3, "motion.xi1": 0.6, "motion.xi2": 0.4, "target.position": [60.0, 60.0, 60.0]}, 185),
])
def test_capture_follows_the_transit_speed(changes, T):
    """The swarm moves at xi1 / (1 - xi2) (model.md E17), dt per iteration, so the centroid reaches the
    capture radius R_c after (||x-bar_0 - w°|| - R_c) / (dt xi1 / (1 - xi2)) iterations, plus the few
    it takes the velocities to align. Ignoring dt, xi1, xi2 or R_c here moves it by 15-25 %."""
    cfg = presets.paper().replace(**{"simulation.algorithms": ["atc"], "simulation.snapshots": [], **changes})
    ds = diffswarm.simulate(cfg, runs=3, iterations=T, keep_runs=True)
    mo = cfg.motion
    predicted = (ds.centroid_distance_run.values[0, :, 0] - cfg.target.capture_radius) / (mo.dt * mo.xi1 / (1 - mo.xi2))
    ratio = ds.capture.values[0] / predicted
    assert np.all((ratio > 0.98) & (ratio < 1.05)), ratio
