"""docs/design.md's "Adding to it": each block, run as it stands there, plugs into the same engine."""

import re
from pathlib import Path

import numpy as np
import pytest

import diffswarm
from diffswarm import algorithms, presets
from diffswarm.stages import faults, orders, stepsize, target, weights

DESIGN = Path(__file__).resolve().parents[1] / "docs" / "design.md"


@pytest.fixture(scope="module")
def added():
    text = DESIGN.read_text(encoding="utf-8")
    section = text[text.index("## Adding to it"):text.index("## Neighbour tables")]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 6
    for code in blocks:  # each block brings its own imports
        exec(compile(code, str(DESIGN), "exec"), {})
    yield
    target.TRAJECTORIES.pop("figure_eight"), faults.FAULT_MODELS.pop("blackout"), weights.COMBINATION_RULES.pop("lazy_uniform")
    stepsize.STEP_SIZE_POLICIES.pop("halving"), algorithms.ALGORITHMS.pop("halving-atc")
    orders.ORDERS.pop("my-consensus"), algorithms.ALGORITHMS.pop("my-consensus")
    stepsize.STEP_SIZE_POLICIES.pop("my-nlms"), algorithms.ALGORITHMS.pop("my-nlms")


CFG = presets.paper().replace(**{"simulation.algorithms": ["atc"], "simulation.snapshots": [0, 20, 40]})


def _run(cfg=CFG, **kw):
    return diffswarm.simulate(cfg, runs=2, iterations=60, keep_runs=True, **kw)


def test_a_target_trajectory(added):
    still = _run()
    on_the_spot = _run(inputs=[target.trajectory_stage("figure_eight", dt=0.5, size=0.0, omega=0.1)])
    eight = _run(inputs=[target.trajectory_stage("figure_eight", dt=0.5, size=30.0, omega=0.1)])
    assert np.array_equal(on_the_spot.msd_run.values, still.msd_run.values)
    assert not np.array_equal(eight.msd_run.values, still.msd_run.values)
    assert np.all(np.isfinite(eight.msd_run.values))
    t = 0.1 * 0.5 * np.arange(60)
    np.testing.assert_allclose(eight.target_path.values[0], 120.0 + 30.0 * np.c_[np.sin(t), np.sin(t) * np.cos(t)], rtol=1e-12)
    assert eight.attrs["inputs"] == "target figure_eight(size=30.0, omega=0.1)"


def test_a_fault_model(added):
    ds = _run(inputs=[faults.fault_stage("blackout", nodes=[3], start=10, stop=100)])
    x = ds.positions.values[0, :, 3]  # node 3 at i = 0, 20, 40
    assert np.array_equal(x[1], x[2]) and not np.array_equal(x[0], x[1])
    np.testing.assert_allclose(ds.live_fraction.values[0, 10:], 49 / 50)
    everyone = _run(inputs=[faults.fault_stage("blackout", nodes=list(range(50)), start=0, stop=100)])
    assert np.all(everyone.neighbors.values[0, 1:] != everyone.neighbors.values[0, 1:])  # nobody left to count: NaN
    assert np.all(everyone.messages.values == 0) and np.all(everyone.live_fraction.values == 0)


def test_a_combination_rule(added):
    from diffswarm.stages.neighbors import geometric

    table = geometric(np.random.default_rng(1).random((2, 30, 2)) * 5, "nearest", 3.0, 4).table
    a_self, a_nbr = weights.combination_weights("lazy_uniform", table)
    np.testing.assert_allclose(a_self + table.row_sum(a_nbr).reshape(2, 30), 1.0)
    assert np.all(a_self[table.count > 0] == 0.5)
    lazy = _run(CFG.replace(**{"diffusion.combination": "lazy_uniform"}))
    assert not np.array_equal(lazy.msd_run.values, _run().msd_run.values)


def test_a_step_size_policy(added):
    ds = _run(CFG.replace(**{"simulation.algorithms": ["halving-atc"]}))
    np.testing.assert_allclose(ds.step_size.values[0, :4], [0.25, 0.125, 0.0625, 0.05], rtol=1e-14)  # mean of 50 nodes


@pytest.mark.parametrize("mine, builtin", [("my-consensus", "consensus"), ("my-nlms", "atc-nlms")])
def test_an_order_and_a_step_rule_written_again_are_the_built_ins(added, mine, builtin):
    mobile = _run(CFG.replace(**{"simulation.algorithms": [mine, builtin]}))
    assert np.array_equal(mobile.msd_run.values[0], mobile.msd_run.values[1])
    cfg = presets.static().replace(**{"simulation.algorithms": [mine, builtin], "simulation.iterations": 200})
    static = diffswarm.simulate_static(cfg, runs=3)
    assert np.array_equal(static.msd.values[0], static.msd.values[1])
    if builtin == "consensus":  # the declared recursion gives the theory
        assert np.isfinite(static.msd_steady_theory.values).all()
        assert static.msd_steady_theory.values[0] == static.msd_steady_theory.values[1]
    else:  # neither NLMS has LMS theory
        assert "msd_steady_theory" not in static
