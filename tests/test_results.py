"""The Dataset: variables, attributes, NetCDF round trip, no silent overwrite."""

import numpy as np
import pytest

import diffswarm
from diffswarm import Config, OutputExistsError


def test_dataset_layout_and_round_trip(tmp_path):
    ds = diffswarm.simulate(runs=3, iterations=60, keep_runs=True)
    for v in ("msd", "msd_db", "msd_se", "step_size", "neighbors", "messages", "centroid_distance", "mean_speed",
              "min_separation", "velocity_mse", "disagreement"):
        assert ds[v].dims == ("algorithm", "iteration"), v
    assert ds.positions.dims == ("algorithm", "snapshot", "node", "dim")
    assert ds.snapshot.values.tolist() == [1, 50]
    # model.md E20: the run average is taken in linear scale, then converted (not a mean of dB values)
    np.testing.assert_allclose(ds.msd.values, ds.msd_run.values.mean(axis=1), rtol=1e-12)
    np.testing.assert_allclose(ds.msd_db.values, 10 * np.log10(ds.msd_run.values.mean(axis=1)), rtol=1e-12)
    assert np.all(ds.msd_db.values > (10 * np.log10(ds.msd_run.values)).mean(axis=1))  # Jensen: strictly, runs differ
    assert Config.from_toml(ds.attrs["config"]).simulation.runs == 3
    assert ds.attrs["seed"] == "2016" and ds.attrs["diffswarm_version"] == diffswarm.__version__
    path = diffswarm.save_results(ds, tmp_path / "results.nc")
    back = diffswarm.load_results(path)
    assert back.algorithm.values.tolist() == ["atc", "proposed"]
    np.testing.assert_array_equal(back.msd.values, ds.msd.values)
    assert back.attrs["config"] == ds.attrs["config"]
    with pytest.raises(OutputExistsError):
        diffswarm.save_results(ds, path)
    diffswarm.save_results(ds, path, force=True)
