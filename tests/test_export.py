"""Export of results files: MATLAB .mat and tidy CSV read back equal to the Dataset, for mobile
and static results; names MATLAB cannot take; refusals."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
import scipy.io as sio
import xarray as xr

import diffswarm
from diffswarm.cli import main
from diffswarm.errors import ConfigError, OutputExistsError
from diffswarm.export import csv_units, matlab_names


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A small mobile and a small static results file, each with per-run curves."""
    d = tmp_path_factory.mktemp("export")
    cfg = diffswarm.presets.paper().replace(**{"network.nodes": 6, "simulation.snapshots": [1, 3], "simulation.record_every": 3})
    mobile = diffswarm.simulate(cfg, runs=3, iterations=6, seed=4, keep_runs=True)
    static = diffswarm.simulate_static(diffswarm.presets.static().replace(**{"graph.nodes": 5}), runs=2, iterations=12,
                                       keep_runs=True)
    paths = {"mobile": diffswarm.save_results(mobile, d / "mobile.nc"), "static": diffswarm.save_results(static, d / "static.nc")}
    return paths, {k: diffswarm.load_results(p) for k, p in paths.items()}


def _text(cell) -> str:
    return str(np.asarray(cell).ravel()[0]) if np.asarray(cell).size else ""


def _cells(cell) -> list:
    return [_text(c) for c in np.asarray(cell).ravel()]


@pytest.mark.parametrize("kind", ["mobile", "static"])
def test_mat_reads_back_equal_with_dims_units_and_attributes(results, kind, tmp_path):
    paths, data = results
    ds = data[kind]
    out = diffswarm.export(paths[kind], tmp_path / "r.mat", to="mat")
    assert out == tmp_path / "r.mat"
    m = sio.loadmat(out)
    lead = "algorithm"
    A, T = ds.sizes[lead], ds.sizes["iteration"]
    assert m["msd_db"].shape == (A, T) and m["msd_run"].shape == (A, T, ds.sizes["run"])  # curves: algorithms x iterations
    assert _cells(m[lead]) == list(ds[lead].values) and m[lead].shape == (1, A)  # a cell array of strings
    assert m["iteration"].dtype == np.float64 and m["iteration"].shape == (T, 1)
    for name in list(ds.data_vars) + list(ds.coords):
        var = ds[name]
        order = _cells(m["dims"][name][0, 0])
        assert sorted(order) == sorted(var.dims)
        if "iteration" in var.dims and lead in var.dims and name in ds.data_vars:
            assert order[:2] == [lead, "iteration"]
        elif name in ds.data_vars:
            assert order == list(var.dims)  # any other variable keeps its order
        expect = var.transpose(*order).values
        got = m[name]
        if expect.dtype.kind in "OU":
            assert _cells(got) == [str(v) for v in expect.ravel()]
        else:
            assert got.dtype == np.float64
            assert np.array_equal(got.reshape(expect.shape) if expect.ndim < 2 else got, expect.astype(float), equal_nan=True), name
        assert _text(m["units"][name][0, 0]) == var.attrs["units"]
        assert _text(m["long_names"][name][0, 0]) == var.attrs["long_name"]
    attrs = m["attrs"][0, 0]
    assert set(attrs.dtype.names) == set(ds.attrs)
    assert _text(attrs["config"]) == ds.attrs["config"] and _text(attrs["runs"]) == str(ds.attrs["runs"])
    for d, n in ds.sizes.items():
        assert m["sizes"][d][0, 0].item() == n


@pytest.mark.parametrize("kind", ["mobile", "static"])
def test_csv_is_tidy_and_reads_back_equal(results, kind, tmp_path):
    paths, data = results
    ds = data[kind]
    out = diffswarm.export(paths[kind], tmp_path / "r.csv", to="csv")
    df = pd.read_csv(out, keep_default_na=False, na_values={"value": [""]})
    dims = [c for c in df.columns if c not in ("variable", "value", "units")]
    assert set(dims) == set(ds.dims) and list(df.columns[-2:]) == ["value", "units"]
    assert sorted(df.variable.unique()) == sorted(ds.data_vars)
    assert len(df) == sum(v.size for v in ds.data_vars.values())
    for name, var in ds.data_vars.items():
        rows = df[df.variable == name]
        assert np.array_equal(rows.value.to_numpy(float), var.values.ravel().astype(float), equal_nan=True), name
        assert (rows.units == csv_units(var.attrs["units"])).all()  # "1" spelled out: dimensionless
        grid = np.meshgrid(*[np.arange(var.sizes[d]) for d in var.dims], indexing="ij")
        for d in dims:
            if d in var.dims:
                labels = ds[d].values if d in ds.coords else np.arange(ds.sizes[d])
                expect = [str(v) for v in labels[grid[var.dims.index(d)].ravel()]]
                assert rows[d].astype(str).tolist() == expect, (name, d)
            else:
                assert (rows[d] == "").all(), (name, d)  # no such dimension: an empty cell
    curve = df[(df.variable == "msd_db")]
    lead = "algorithm"
    assert len(curve) == ds.sizes[lead] * ds.sizes["iteration"] and (curve.run == "").all()


def test_names_matlab_cannot_take_are_renamed_and_mapped_back(tmp_path):
    long = "a" * 70
    ds = xr.Dataset({"diffusion.mu": ("x", [1.0, 2.0]), long: ("x", [3.0, 4.0]), long + "b": ("x", [5.0, 6.0]),
                     "dims": ("x", [7.0, 8.0]), "1st": ("x", [9.0, 0.0])}, attrs={"odd-name": 3})
    names = matlab_names(ds.data_vars)
    assert len(set(names.values())) == len(names)
    assert all(re.fullmatch(r"[A-Za-z]\w{0,62}", n, flags=re.ASCII) for n in names.values())
    assert names["dims"] != "dims"  # the struct of dimension names keeps its name
    m = sio.loadmat(diffswarm.export(ds, tmp_path / "odd.mat", to="mat"))
    for name, var in ds.data_vars.items():
        mname = names[name]
        assert _text(m["names"][mname][0, 0]) == name
        assert np.array_equal(m[mname].ravel(), var.values)
    assert _text(m["attrs"][0, 0]["odd_name"]) == "3"


def test_default_output_beside_the_results_and_force(results, tmp_path):
    paths, _ = results
    src = tmp_path / "results.nc"
    src.write_bytes(paths["mobile"].read_bytes())
    assert main(["export", str(src), "--to", "csv"]) == 0
    first = (tmp_path / "results.csv").read_bytes()
    assert main(["export", str(src), "--to", "mat"]) == 0 and (tmp_path / "results.mat").is_file()
    with pytest.raises(OutputExistsError, match="results.csv exists"):
        diffswarm.export(src, to="csv")
    (tmp_path / "results.csv").write_text("stale")
    assert diffswarm.export(src, to="csv", force=True) == tmp_path / "results.csv"
    assert (tmp_path / "results.csv").read_bytes() == first


def _refused(argv, capsys, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("diffswarm: error: ") and "Traceback" not in err
    assert needle in lines[0], lines[0]


def test_cli_refusals(results, tmp_path, capsys):
    paths, _ = results
    src = str(paths["mobile"])
    _refused(["export", src, "--to", "xlsx", "--out", str(tmp_path / "a.x")], capsys, "--to: must be one of mat, csv, got 'xlsx'")
    _refused(["export", src, "--to", "mat", "--out", str(tmp_path / "nowhere" / "z.mat")], capsys, "--out: the folder")
    _refused(["export", src, "--to", "mat", "--out", str(tmp_path / "z.csv")], capsys, "--out: a mat export is written to a .mat file")
    assert not (tmp_path / "z.csv").exists()
    existing = tmp_path / "taken.mat"
    existing.write_text("keep me")
    _refused(["export", src, "--to", "mat", "--out", str(existing)], capsys, "exists; pass --force")
    assert existing.read_text() == "keep me"
    assert main(["export", src, "--to", "mat", "--out", str(existing), "--force"]) == 0
    assert sio.loadmat(existing)["msd"].shape[0] == 2
    text = tmp_path / "notes.nc"
    text.write_text("not a netcdf file\n")
    _refused(["export", str(text), "--to", "csv"], capsys, f"results: {text} is not a results file")
    foreign = tmp_path / "foreign.nc"
    xr.Dataset({"a": ("x", [1.0])}).to_netcdf(foreign, engine="scipy")
    _refused(["export", str(foreign), "--to", "csv"], capsys, "without diffswarm's attributes")
    _refused(["export", str(tmp_path / "missing.nc"), "--to", "csv"], capsys, "results: no results file at")
    _refused(["export", src, "--to", "csv", "--out", src, "--force"], capsys, "is the results file itself")
    assert not (tmp_path / "notes.csv").exists() and not (tmp_path / "a.x").exists()


def test_api_refusals(results, tmp_path):
    paths, data = results
    with pytest.raises(ConfigError, match="to: must be one of mat, csv, got 'MAT'"):
        diffswarm.export(paths["mobile"], tmp_path / "x.mat", to="MAT")
    with pytest.raises(ConfigError, match="path: give the output path"):
        diffswarm.export(data["mobile"], to="csv")
    with pytest.raises(TypeError, match="ds_or_path"):
        diffswarm.export(42, tmp_path / "x.csv", to="csv")
    with pytest.raises(TypeError, match="force"):
        diffswarm.export(paths["mobile"], tmp_path / "x.csv", to="csv", force="yes")
    assert not list(tmp_path.iterdir())
