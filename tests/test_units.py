"""Self-describing results: long_name and units on every variable and coordinate of every Dataset
the package makes (mobile, static, batches, the tracking sweep, studies), kept by a results file;
and an exact rerun from the config a results file carries."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import diffswarm
from diffswarm import study as S
from diffswarm.core.units import FIELD_UNITS, config_fields, describe, lookup, undescribed

MOBILE = diffswarm.presets.paper().replace(**{"network.nodes": 6, "simulation.snapshots": [1, 3], "simulation.record_every": 2})
STATIC = diffswarm.presets.static().replace(**{"graph.nodes": 5})


def assert_described(ds: xr.Dataset) -> None:
    """Every variable and coordinate has a non-empty long_name and units, both strings."""
    assert undescribed(ds) == []
    for name, var in ds.variables.items():
        for key in ("long_name", "units"):
            value = var.attrs.get(key)
            assert isinstance(value, str) and value.strip(), (name, key, value)


@pytest.fixture(scope="module")
def mobile():
    return diffswarm.simulate(MOBILE, runs=2, iterations=6, seed=3, keep_runs=True)


@pytest.fixture(scope="module")
def static():
    return diffswarm.simulate_static(STATIC, runs=2, iterations=12, keep_runs=True)


def test_mobile_datasets_are_described(mobile):
    assert_described(mobile)
    assert "frame_positions" in mobile  # the recorded frames are walked too
    batch = diffswarm.simulate_batch([MOBILE, MOBILE.replace(**{"diffusion.mu": 0.3})], runs=2, iterations=4)
    assert_described(batch)
    assert mobile.msd.attrs["units"] == "distance unit^2" and mobile.msd_db.attrs["units"] == "dB"
    assert mobile.centroid_speed.attrs["units"] == "distance unit per time unit"
    assert mobile.messages.attrs["units"] == "scalars per iteration" and mobile.iteration.attrs["units"] == "iteration"
    # the formula the simulator gave as long_name is kept as the description
    assert "sum_k" in mobile.msd.attrs["description"] and mobile.msd.attrs["long_name"] == "network MSD"


def test_static_datasets_are_described(static):
    assert_described(static)
    assert static.msd.attrs["units"] == "1" and static.w_error.attrs["units"] == "1"  # w° is dimensionless here
    assert_described(diffswarm.simulate_static_batch([STATIC, STATIC.replace(**{"diffusion.mu": [0.02]})], runs=2, iterations=8))
    tracking = diffswarm.presets.PRESETS["tracking"]().replace(**{"graph.nodes": 4, "simulation.runs": 2,
                                                                "simulation.iterations": 40})
    from diffswarm.static import tracking_sweep

    assert_described(tracking_sweep(tracking, factors=(0.5, 1.0), grid=4))


def test_study_datasets_are_described(tmp_path):
    (tmp_path / "base.toml").write_text("[network]\nnodes = 6\n[simulation]\niterations = 12\nsnapshots = []\n")
    p = tmp_path / "s.toml"
    p.write_text('[study]\nbase = "base.toml"\nalgorithms = ["atc", "proposed"]\nruns = 2\nseed = 5\n'
                 'msd_at = [5, 11]\nkeep = "curves"\ncurves = ["msd", "step_size"]\n[sweep]\n'
                 '"diffusion.mu" = [0.2, 0.5]\n"target.position" = [[100.0, 100.0], [120.0, 120.0]]\n'
                 '"motion.xi1" = { values = [0.2, 0.8], zip = "xi" }\n"motion.xi3" = { values = [0.3, 0.9], zip = "xi" }\n')
    st = S.load_study(p)
    S.sweep(st, tmp_path / "out")
    for runs in (False, True):
        ds = S.open_study(tmp_path / "out", runs=runs)
        assert_described(ds)
    assert ds["diffusion.mu"].attrs["units"] == "1" and ds["motion.xi1"].attrs["units"] == "distance unit per time unit"
    assert ds["target.position"].attrs["long_name"].startswith("index along")  # list values: an index
    assert ds.msd_at_db.attrs["units"] == "dB" and ds.msd_run.attrs["units"] == "distance unit^2"


def test_every_config_field_has_units():
    for kind, scenario in (("mobile", diffswarm.Config), ("static", diffswarm.StaticConfig)):
        assert set(FIELD_UNITS[kind]) == set(config_fields(scenario)), kind  # none missing, none stale
        assert all(isinstance(u, str) and u for u in FIELD_UNITS[kind].values())


def test_a_name_missing_from_the_table_is_reported():
    ds = describe(xr.Dataset({"msd": ("iteration", [1.0]), "mystery": ("iteration", [2.0])}, coords={"iteration": [0]}))
    assert undescribed(ds) == ["mystery"] and lookup("mystery") is None
    assert lookup("msd_steady_se", "static") == ("standard error of steady-state MSD", "1")
    with pytest.raises(ValueError, match="kind"):
        describe(ds, "study")


@pytest.mark.parametrize("kind", ["mobile", "static"])
def test_a_results_file_keeps_the_descriptions(mobile, static, kind, tmp_path):
    ds = mobile if kind == "mobile" else static
    back = diffswarm.load_results(diffswarm.save_results(ds, tmp_path / "r.nc"))
    assert_described(back)
    for name, var in ds.variables.items():
        assert back[name].attrs["long_name"] == var.attrs["long_name"]
        assert back[name].attrs["units"] == var.attrs["units"]


def _identical(a: xr.Dataset, b: xr.Dataset) -> None:
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.variables:
        assert np.array_equal(a[name].values, b[name].values, equal_nan=a[name].dtype.kind == "f"), name


def test_rerun_from_a_results_file_is_bit_identical(mobile, static, tmp_path):
    back = diffswarm.load_results(diffswarm.save_results(mobile, tmp_path / "m.nc"))
    again = diffswarm.simulate(diffswarm.Config.from_toml(back.attrs["config"]), keep_runs=True)
    _identical(mobile, again)
    back = diffswarm.load_results(diffswarm.save_results(static, tmp_path / "s.nc"))
    again = diffswarm.simulate_static(diffswarm.StaticConfig.from_toml(back.attrs["config"]), keep_runs=True)
    _identical(static, again)
