"""Engine against the naive per-node reference (benchmarks/naive_reference.py) on every optional path.

Same draws (run 2 of the paper's seed, and its input streams for targets, faults and attacks),
independent implementation: agreement to round-off through the transit phase (i < 150; after
arrival the compressed swarm chatters and round-off grows chaotically, model.md E16). One run and
150 iterations per case; every case compares msd, step_size, neighbors, centroid_distance,
live_fraction and target_path. The off-default cases run every number the reference reads at a value
other than its default, on 20 nodes and 60-80 iterations.
"""

import numpy as np
import pytest
from naive_reference import naive_run

import diffswarm
from diffswarm import presets
from diffswarm.core.rng import run_generators

ITERATIONS = 150
RUN = 2

# (id, algorithm, config changes): one path (or a pair of paths) per case.
# The radius rule runs with normalize_spacing: with the plain spacing sum over ~30 neighbours the
# swarm's motion is chaotic from i = 0 (a 1-ulp change of x_0 moves the naive run's own MSD by more
# than 1e-9 within ~20 iterations), so no two implementations can agree to round-off through i = 150.
# Likewise the near branch of the saturated pull (||w - x|| <= s_h) is reached only at the target, where
# a large swarm chatters: it is tested on a 5-node swarm with a close target.
RADIUS = {"neighbors.rule": "radius", "motion.normalize_spacing": True}
ADAPTIVE = {"diffusion.combination": "adaptive_relative_variance", "diffusion.nu": 0.2}
CASES = [
    ("position-atc", "atc", {"sensing.model": "position"}),
    ("position-proposed-range", "proposed", {"sensing.model": "position", "stepsize.far_test": "range"}),
    ("angle-noise-2d-atc", "atc", {"sensing.sigma_theta": 0.05}),
    ("angle-noise-2d-proposed", "proposed", {"sensing.sigma_theta": 0.05}),
    ("angle-noise-3d-proposed", "proposed", {"network.dim": 3, "sensing.sigma_theta": 0.05}),
    ("radius-atc", "atc", RADIUS),
    ("radius-proposed", "proposed", RADIUS),
    ("saturated-normalized-atc", "atc", {"motion.h": "saturated", "motion.s_h": 0.5, "motion.normalize_spacing": True}),
    ("saturated-proposed", "proposed", {"motion.h": "saturated", "motion.s_h": 0.5}),
    ("saturated-near-normalized-atc", "atc", {"motion.h": "saturated", "motion.s_h": 5.0, "motion.normalize_spacing": True,
                                              "network.nodes": 5, "target.position": [30.0, 30.0]}),
    ("xi_g-estimate-atc", "atc", {"motion.xi_g": 0.1}),
    ("xi_g-oracle-atc", "atc", {"motion.xi_g": 0.1, "selective.oracle_variance": True}),
    ("xi_g-oracle-position-atc", "atc", {"sensing.model": "position", "motion.xi_g": 0.1, "selective.oracle_variance": True}),
    ("oracle-proposed", "proposed", {"selective.oracle_variance": True}),
    ("oracle-selective-position", "selective", {"sensing.model": "position", "selective.oracle_variance": True}),
    ("no-share-atc", "atc", {"diffusion.share_data": False}),
    ("no-share-proposed", "proposed", {"diffusion.share_data": False}),
    ("no-share-position-atc", "atc", {"diffusion.share_data": False, "sensing.model": "position"}),
    ("3d-proposed", "proposed", {"network.dim": 3}),
    ("3d-vss-range", "vss", {"network.dim": 3, "stepsize.far_test": "range"}),
    # new in the mobile engine: combine then adapt, and adaptive relative-variance weights
    ("cta", "cta", {}),
    ("cta-position", "cta", {"sensing.model": "position"}),
    ("cta-no-share", "cta", {"diffusion.share_data": False}),
    ("cta-radius-3d", "cta", {**RADIUS, "network.dim": 3}),
    ("centralized", "centralized", {}),
    ("kwong-johnston", "kwong-johnston", {}),
    ("centralized-position", "centralized", {"sensing.model": "position"}),
    ("adaptive-atc", "atc", ADAPTIVE),
    ("adaptive-proposed", "proposed", ADAPTIVE),
    ("adaptive-radius-atc", "atc", {**ADAPTIVE, **RADIUS, "diffusion.nu": 0.05}),
    ("adaptive-position-proposed", "proposed", {**ADAPTIVE, "sensing.model": "position", "stepsize.far_test": "range"}),
    # consensus (combine and adapt both at w_{i-1}, v^g alike) and ATC NLMS (each data term / (eps + ||u_l||^2))
    ("consensus", "consensus", {}),
    ("consensus-position-decoy-scheduled", "consensus", {"sensing.model": "position", "diffusion.share_data": False,
                                                          "adversaries.nodes": [0, 5], "faults.nodes": [3, 10], "faults.fail_at": 20,
                                                          "faults.recover_at": 90}),
    ("atc-nlms-eps", "atc-nlms", {"stepsize.nlms.eps": 0.5}),
    ("atc-nlms-eps-position-no-share", "atc-nlms", {"stepsize.nlms.eps": 0.5, "sensing.model": "position", "diffusion.share_data": False}),
    # diffusion RLS (P_k per node carried; the q-form as M scalar data), off its defaults and with failures
    ("atc-rls", "atc-rls", {}),
    ("atc-rls-position-no-share", "atc-rls", {"sensing.model": "position", "diffusion.share_data": False}),
    ("atc-rls-lam-delta-scheduled", "atc-rls", {"orders.rls.lam": 0.97, "orders.rls.delta": 3.0, "faults.nodes": [3, 10],
                                                "faults.fail_at": 20, "faults.recover_at": 90}),
    # adaptive clustering (a tight threshold: links are cut and restored), and several targets (node k measures k mod T)
    ("clustering-theta-nu", "clustering", {"orders.clustering.threshold": 8.0, "orders.clustering.nu": 0.3}),
    ("clustering-two-targets-circle-scheduled-decoy", "clustering", {
        "targets.list": [{"position": [40.0, 140.0]}, {"position": [140.0, 40.0], "trajectory": "circle", "radius": 20.0}],
        "faults.nodes": [3, 10], "faults.fail_at": 20, "faults.recover_at": 90, "adversaries.nodes": [5]}),
    ("clustering-position-no-share-two-targets", "clustering", {
        "sensing.model": "position", "diffusion.share_data": False,
        "targets.list": [{"position": [40.0, 140.0]}, {"position": [140.0, 40.0]}]}),
    ("atc-three-targets-moving", "atc", {"targets.list": [
        {"position": [40.0, 140.0], "trajectory": "constant_velocity", "velocity": [0.3, -0.2]},
        {"position": [140.0, 40.0], "trajectory": "waypoints", "waypoints": [[140.0, 100.0]], "speed": 0.5},
        {"position": [120.0, 120.0], "trajectory": "random_walk", "q2": 0.5}]}),
]

# Pursuit in a changing world: moving targets, faults, adversaries, robust and adaptive combiners.
# An evasive target is kept ahead of the swarm (speed 1.6 > the swarm's ~1.3): once caught, the
# swarm chatters around it and round-off grows chaotically, as after arrival at a still target.
SCHEDULED = {"faults.nodes": [3, 10, 27], "faults.fail_at": 20, "faults.recover_at": 90}
MARKOV = {"faults.p_fail": 0.02, "faults.p_recover": 0.1}
WORLD_CASES = [
    # every trajectory
    ("constant-velocity-proposed", "proposed", {"target.trajectory": "constant_velocity", "target.velocity": [0.3, -0.2]}),
    ("circle-atc", "atc", {"target.trajectory": "circle"}),
    ("waypoints-end-atc", "atc", {"target.trajectory": "waypoints", "target.waypoints": [[60.0, 120.0], [60.0, 60.0]],
                                  "target.speed": 2.0}),  # at the last waypoint from i = 120
    ("waypoints-loop-proposed", "proposed", {"target.trajectory": "waypoints", "target.loop": True,
                                             "target.waypoints": [[100.0, 120.0], [100.0, 100.0]]}),  # round once
    ("random-walk-proposed", "proposed", {"target.trajectory": "random_walk", "target.q2": 0.5}),
    ("evasive-centroid-atc", "atc", {"target.trajectory": "evasive", "target.position": [30.0, 5.0], "target.speed": 1.6,
                                     "target.max_turn": 0.01}),  # the turn is capped at 78 iterations
    ("evasive-nearest-atc", "atc", {"target.trajectory": "evasive", "target.flee_from": "nearest", "target.position": [25.0, 8.0],
                                    "target.speed": 1.6, "target.max_turn": 0.05}),
    # every fault model
    ("scheduled-recover-atc", "atc", SCHEDULED),
    ("scheduled-drift-proposed", "proposed", {"faults.nodes": [5, 6], "faults.fail_at": 30, "faults.failed_motion": "drift"}),
    ("markov-atc", "atc", MARKOV),
    ("markov-drift-proposed", "proposed", {**MARKOV, "faults.failed_motion": "drift"}),
    ("links-atc", "atc", {"faults.p_link": 0.3}),
    ("links-proposed", "proposed", {"faults.p_link": 0.3}),
    ("outliers-proposed", "proposed", {"faults.p_outlier": 0.1}),
    ("outliers-oracle-selective-position", "selective", {"faults.p_outlier": 0.1, "sensing.model": "position",
                                                         "selective.oracle_variance": True}),
    # every attack
    ("decoy-atc", "atc", {"adversaries.nodes": [0, 5]}),
    ("bias-late-atc", "atc", {"adversaries.fraction": 0.1, "adversaries.attack": "bias", "adversaries.start_at": 30}),
    ("noise-proposed", "proposed", {"adversaries.fraction": 0.1, "adversaries.attack": "noise", "adversaries.sigma": 5.0}),
    ("bias-cta", "cta", {"adversaries.nodes": [1, 2], "adversaries.attack": "bias"}),
    # robust and adaptive combiners
    ("median", "atc-median", {}),
    ("median-decoy", "atc-median", {"adversaries.nodes": [0, 5]}),
    ("trimmed-bias", "atc-trimmed", {"adversaries.fraction": 0.1, "adversaries.attack": "bias", "diffusion.trim": 0.25}),
    ("atc-adaptive", "atc-adaptive", {}),
    ("atc-adaptive-noise", "atc-adaptive", {"adversaries.fraction": 0.1, "adversaries.attack": "noise"}),
    ("centralized-scheduled", "centralized", {"faults.nodes": [3, 10], "faults.fail_at": 20, "faults.recover_at": 90}),
    # 3-D, and everything at once
    ("3d-circle-markov-links-proposed", "proposed", {"network.dim": 3, "target.position": [120.0, 120.0, 120.0],
                                                     "target.trajectory": "circle", **MARKOV, "faults.p_link": 0.2}),
    ("combined-proposed", "proposed", {"target.trajectory": "circle", **MARKOV, "faults.p_link": 0.2,
                                       "adversaries.fraction": 0.1, "adversaries.attack": "noise"}),
]

# Two paths the reference found wrong in the engine, now fixed: a failed node's adaptive pair
# memory learned from data it did not sense, and the fusion centre stepped from node 0's frozen copy.
FIXED_CASES = [
    pytest.param("atc-adaptive", SCHEDULED, id="atc-adaptive-scheduled-recover"),
    pytest.param("centralized", {"faults.nodes": [0], "faults.fail_at": 20, "faults.recover_at": 90}, id="centralized-node-0-fails"),
]


# Every parameter the reference reads, at a value other than its default and, for delta, dt and the
# like, away from 0.5, where delta and 1 - delta or dt and 1 - dt coincide. Small swarms and short runs
# (the reference's cost grows as N^2 T); each case was checked to fail with any one of its changes
# put back to the default on the engine's side only. Not covered: sensing.eps (a node within 1e-9 of w°).
SMALL = {"network.nodes": 20}
NON_DEFAULT_CASES = [
    ("non-default-atc", "atc", 80, {**SMALL, "diffusion.mu": 0.3, "diffusion.delta": 0.2, "motion.dt": 0.4, "motion.xi1": 0.7,
                                    "motion.xi2": 0.6, "motion.xi3": 0.6, "motion.r": 1.8, "initial.size": 8.0, "initial.speed": 0.8,
                                    "sensing.kappa": 0.02, "neighbors.radius": 5.0, "neighbors.n_nn": 5,
                                    "target.trajectory": "circle", "target.radius": 20.0, "target.angular_speed": -0.03}),
    # far (range test) for ~35 iterations: mu0 alpha^i up to mu_max; then near: beta mu + gamma e^2 down to mu_min
    ("non-default-proposed", "proposed", 70, {**SMALL, "target.position": [60.0, 60.0], "stepsize.far_test": "range",
                                              "stepsize.s": 2500.0, "stepsize.mu0": 0.3, "stepsize.alpha": 1.1, "stepsize.beta": 0.8,
                                              "stepsize.gamma": 0.002, "stepsize.mu_min": 0.1, "stepsize.mu_max": 0.9,
                                              "sensing.kappa": 0.001, "selective.eta": 0.8, "diffusion.delta": 0.8, "motion.dt": 0.6}),
    ("non-default-kwong-johnston", "kwong-johnston", 60, {**SMALL, "target.position": [60.0, 60.0], "stepsize.beta": 0.8,
                                                          "stepsize.gamma": 0.002, "stepsize.mu_min": 0.1, "stepsize.mu_max": 0.9,
                                                          "sensing.kappa": 0.001}),
    ("non-default-cta-bias", "cta", 60, {**SMALL, "diffusion.delta": 0.8, "diffusion.mu": 0.7, "motion.dt": 0.6,
                                         "adversaries.nodes": [1, 2], "adversaries.attack": "bias", "adversaries.bias": [10.0, -5.0]}),
    ("non-default-centralized", "centralized", 60, {**SMALL, "diffusion.delta": 0.2, "diffusion.mu": 0.3, "motion.dt": 0.4}),
    ("non-default-outliers-decoy", "atc", 60, {**SMALL, "faults.p_outlier": 0.2, "faults.outlier_scale": 4.0,
                                               "adversaries.nodes": [1], "adversaries.decoy": [50.0, 20.0]}),
]


# Cases whose every path a default case already takes, on another algorithm or in another pairing:
# run under -m slow, so the default suite keeps one case per path.
SECOND = {"angle-noise-2d-proposed", "saturated-proposed", "xi_g-oracle-position-atc", "oracle-selective-position",
          "no-share-proposed", "no-share-position-atc", "cta-position", "cta-no-share", "centralized-position",
          "adaptive-position-proposed", "markov-drift-proposed", "links-proposed", "outliers-oracle-selective-position",
          "median-decoy", "atc-adaptive-noise"}


def _case(name, alg, changes):
    return pytest.param(alg, changes, id=name, marks=[pytest.mark.slow] if name in SECOND else [])


def _matches(cfg, alg):
    """The engine's run RUN of ``cfg`` against the reference's: every recorded curve, to round-off."""
    ref = naive_run(cfg, alg, run_generators(cfg.simulation.seed, [RUN])[0])
    ds = diffswarm.simulate(cfg, algorithms=[alg], runs=[RUN])
    np.testing.assert_allclose(ds.msd.values[0], ref["msd"], rtol=1e-9)
    np.testing.assert_allclose(ds.step_size.values[0], ref["step_size"], rtol=1e-12)
    np.testing.assert_array_equal(ds.neighbors.values[0], ref["neighbors"])
    np.testing.assert_allclose(ds.centroid_distance.values[0], ref["centroid_distance"], rtol=1e-9)
    np.testing.assert_array_equal(ds.live_fraction.values[0], ref["live_fraction"])
    np.testing.assert_allclose(ds.target_path.values[0], ref["target_path"], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("alg, changes", [_case(*c) for c in CASES + WORLD_CASES] + FIXED_CASES)
def test_engine_matches_naive_reference_on_path(alg, changes):
    _matches(presets.paper().replace(**{"simulation.iterations": ITERATIONS, "simulation.snapshots": [], **changes}), alg)


@pytest.mark.parametrize("alg, T, changes", [pytest.param(a, T, c, id=n) for n, a, T, c in NON_DEFAULT_CASES])
def test_engine_matches_naive_reference_off_the_defaults(alg, T, changes):
    _matches(presets.paper().replace(**{"simulation.iterations": T, "simulation.snapshots": [], **changes}), alg)


def test_the_off_default_cases_cover_every_parameter_the_reference_reads():
    """Each number the reference reads is off its default in some case (structure and world options
    have their own cases above)."""
    numbers = {"initial.size", "initial.speed", "sensing.kappa", "neighbors.radius", "neighbors.n_nn", "diffusion.mu",
               "diffusion.delta", "stepsize.mu0", "stepsize.alpha", "stepsize.beta", "stepsize.gamma", "stepsize.mu_min",
               "stepsize.mu_max", "stepsize.s", "selective.eta", "motion.xi1", "motion.xi2", "motion.xi3", "motion.dt",
               "motion.r", "target.radius", "target.angular_speed", "faults.outlier_scale", "adversaries.decoy", "adversaries.bias"}
    changed = {k for _, _, _, c in NON_DEFAULT_CASES for k in c}
    assert numbers <= changed, numbers - changed
    paper = presets.paper()
    for key in ("diffusion.delta", "motion.dt"):  # both sides of 0.5
        values = {c[key] for _, _, _, c in NON_DEFAULT_CASES if key in c}
        assert min(values) < 0.5 < max(values), (key, values)
    for _, _, _, c in NON_DEFAULT_CASES:
        for key, value in c.items():
            sec, name = key.split(".")
            assert value != getattr(getattr(paper, sec), name), key


def test_run_does_not_depend_on_its_batch():
    """Run 2 alone equals run 2 among runs 0-3 bit for bit, with every random input of the world:
    its target, failures, links, outliers and liars come from its own input streams."""
    cfg = presets.paper().replace(**{
        "simulation.iterations": ITERATIONS, "simulation.snapshots": [],
        "target.position": [40.0, 40.0], "target.trajectory": "random_walk", "target.q2": 0.5,
        **MARKOV, "faults.p_link": 0.2, "faults.p_outlier": 0.1,
        "adversaries.fraction": 0.1, "adversaries.attack": "noise",
    })
    alone = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=[RUN], keep_runs=True)
    among = diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=[0, 1, 2, 3], keep_runs=True).sel(run=[RUN])
    assert np.isfinite(alone.capture.values).all()  # both algorithms capture: the comparison covers it
    for name in ("msd_run", "live_fraction_run", "capture"):
        np.testing.assert_array_equal(alone[name].values, among[name].values, err_msg=name)
    assert (alone.live_fraction_run.values < 1).any()
