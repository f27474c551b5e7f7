"""Engine against the naive per-node reference (benchmarks/naive_reference.py) on every optional path.

Same draws (run 2 of the paper's seed), independent implementation: agreement to round-off through the
transit phase (i < 150; after arrival the compressed swarm chatters and round-off grows chaotically,
model.md E16). One run and 150 iterations per case.
"""

import numpy as np
import pytest

import diffswarm
from diffswarm import presets
from diffswarm.core.rng import run_generators
from naive_reference import naive_run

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
]


@pytest.mark.parametrize("alg, changes", [pytest.param(a, c, id=name) for name, a, c in CASES])
def test_engine_matches_naive_reference_on_path(alg, changes):
    cfg = presets.paper().replace(**{"simulation.iterations": ITERATIONS, "simulation.snapshots": [], **changes})
    ref = naive_run(cfg, alg, run_generators(cfg.simulation.seed, [RUN])[0])
    ds = diffswarm.simulate(cfg, algorithms=[alg], runs=[RUN])
    np.testing.assert_allclose(ds.msd.values[0], ref["msd"], rtol=1e-9)
    np.testing.assert_allclose(ds.step_size.values[0], ref["step_size"], rtol=1e-12)
    np.testing.assert_array_equal(ds.neighbors.values[0], ref["neighbors"])
