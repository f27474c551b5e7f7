import numpy as np
import pytest

import diffswarm
from diffswarm import presets


@pytest.fixture(scope="session")
def paper_small():
    """The paper's setup, 8 runs x 400 iterations, all five algorithms, per-run curves (shared by several tests)."""
    cfg = presets.paper().replace(**{"simulation.algorithms": ["atc", "proposed", "vss", "selective", "noncooperative"]})
    return cfg, diffswarm.simulate(cfg, runs=8, seed=11, keep_runs=True)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
