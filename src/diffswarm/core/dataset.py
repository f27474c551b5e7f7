"""Dataset assembly and I/O: run-averaged curves with standard errors, attributes, NetCDF.

Every simulator returns an xarray Dataset whose curves are averaged over runs in linear scale
(model.md E20), with their standard errors, the per-run curves on request, and the scenario as
TOML in the attributes; :func:`save` writes it atomically and never overwrites silently.
"""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from .._version import __version__
from ..errors import OutputExistsError, SimulationDiverged
from .stats import db, run_mean, run_se


def curve_variables(values: dict, docs: dict, dims: tuple, keep_runs: bool, se=("msd",), decibels=("msd",)) -> dict:
    """Variables of per-run curves ``values[name]`` with dims (*dims[:-2], 'run', 'iteration'):
    the run mean ``name`` (and ``name_db``, ``name_se`` where asked), and ``name_run`` if keep_runs."""
    axis = dims.index("run")
    mean_dims = dims[:axis] + dims[axis + 1:]
    data = {}
    for name, v in values.items():
        doc = docs.get(name, name)
        data[name] = (mean_dims, run_mean(v, axis=axis), {"long_name": doc})
        if keep_runs:
            data[f"{name}_run"] = (dims, v, {"long_name": doc + " (per run)"})
        if name in decibels:
            data[f"{name}_db"] = (mean_dims, db(data[name][1]), {"long_name": f"10 log10({name})", "units": "dB"})
        if name in se:
            data[f"{name}_se"] = (mean_dims, run_se(v, axis=axis), {"long_name": f"standard error of {name} over runs"})
    return data


def attributes(title: str, scenario, seed: int, runs: int, **extra) -> dict:
    return {"title": title, "config": scenario.to_toml(), "seed": int(seed), "runs": int(runs),
            "diffswarm_version": __version__, **extra}


def one_point(simulate_batch, raise_on_divergence: bool) -> xr.Dataset:
    """The Dataset of a batch of one point, without its ``point`` dimension; a diverged run's partial
    Dataset too (raised, or returned when ``raise_on_divergence`` is false)."""
    try:
        ds = simulate_batch()
    except SimulationDiverged as exc:
        exc.partial = exc.partial.isel(point=0, drop=True)
        if raise_on_divergence:
            raise
        return exc.partial
    return ds.isel(point=0, drop=True)


def check_writable(paths, force: bool) -> None:
    """Refuse to overwrite existing outputs (unless ``force``) before any work is done."""
    for p in map(Path, paths):
        if p.exists() and not force:
            raise OutputExistsError(f"{p} exists; pass --force to overwrite")


def save(ds: xr.Dataset, path, force: bool = False) -> Path:
    """Write NetCDF (NetCDF3 via scipy: no extra dependency), through a temporary file."""
    path = Path(path)
    check_writable([path], force)
    tmp = path.with_name(path.name + ".part")
    ds.to_netcdf(tmp, engine="scipy")
    tmp.replace(path)
    return path


def load(path) -> xr.Dataset:
    """Read a results file written by :func:`save` (fully into memory)."""
    with xr.open_dataset(path, engine="scipy") as ds:
        return ds.load()


__all__ = ["attributes", "check_writable", "curve_variables", "load", "one_point", "save"]
