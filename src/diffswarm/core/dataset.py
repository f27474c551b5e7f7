"""Dataset assembly and I/O: run-averaged curves with standard errors, attributes, NetCDF.

Every simulator returns an xarray Dataset whose curves are averaged over runs in linear scale
(model.md E20), with their standard errors, the per-run curves on request, and the scenario as
TOML in the attributes; :func:`save` (public as :func:`diffswarm.save_results`) writes it
atomically and never overwrites silently, and :func:`load` (:func:`diffswarm.load_results`) reads it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import xarray as xr

from .._version import __version__
from ..errors import OutputExistsError, SimulationDiverged
from .stats import db, run_mean, run_se
from .units import describe, undescribed


def curve_variables(values: dict, docs: dict, dims: tuple, keep_runs: bool, se=("msd",), decibels=("msd",)) -> dict:
    """Variables of per-run curves ``values[name]`` with dims ``(*dims[:-2], 'run', 'iteration')``:
    the run mean ``name`` (and ``name_db``, ``name_se`` where asked), and ``name_run`` if keep_runs.

    Parameters
    ----------
    values : dict
        name -> per-run curves, an array with dims ``dims`` (e.g. (P, runs, T)).
    docs : dict
        name -> long name (default: the name).
    dims : tuple of str
        Dimension names of every ``values`` array; they include 'run' and end with 'iteration'.
    keep_runs : bool
        Also return the per-run curves as ``name_run``.
    se : tuple of str, optional
        Names that get a standard error ``name_se`` over runs.
    decibels : tuple of str, optional
        Names that get ``name_db`` = 10 log10(run mean).

    Returns
    -------
    dict
        Variable name -> (dims, data, attrs) tuples, ready for ``xarray.Dataset``.
    """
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
    """The attributes every results file carries, its network kind (the scenario's ``kind``) among
    them. The seed is text, because NetCDF3 attributes hold at most 32-bit integers and a seed may
    have up to 128 bits (:func:`load` turns it back).

    Parameters
    ----------
    title : str
        The Dataset's title.
    scenario : Scenario
        The scenario simulated (its ``kind`` and TOML are stored).
    seed : int
        The master seed (stored as text).
    runs : int
        The number of Monte Carlo runs.
    **extra
        Further attributes, stored as given.

    Returns
    -------
    dict
        Attribute name -> value.
    """
    return {"title": title, "kind": scenario.kind, "config": scenario.to_toml(), "seed": str(int(seed)),
            "runs": int(runs), "diffswarm_version": __version__, **extra}


def one_point(simulate_batch, raise_on_divergence: bool) -> xr.Dataset:
    """The Dataset of a batch of one point, without its ``point`` dimension; a diverged run's partial
    Dataset too (raised, or returned when ``raise_on_divergence`` is false).

    Parameters
    ----------
    simulate_batch : callable
        () -> Dataset with a ``point`` dimension of length 1.
    raise_on_divergence : bool
        Re-raise :class:`SimulationDiverged` (with the partial Dataset on it) instead of returning
        the partial Dataset.

    Returns
    -------
    xarray.Dataset
        The point's Dataset without the ``point`` dimension.

    Raises
    ------
    SimulationDiverged
        If a run diverged and ``raise_on_divergence`` is true.
    """
    try:
        ds = simulate_batch()
    except SimulationDiverged as exc:
        exc.partial = exc.partial.isel(point=0, drop=True)
        if raise_on_divergence:
            raise
        return exc.partial
    return ds.isel(point=0, drop=True)


def check_writable(paths, force: bool) -> None:
    """Refuse to overwrite existing outputs (unless ``force``) before any work is done.

    Parameters
    ----------
    paths : iterable of str or Path
        The output files to be written.
    force : bool
        Allow overwriting existing files.

    Raises
    ------
    OutputExistsError
        If a path exists and ``force`` is false.
    """
    for p in map(Path, paths):
        if p.exists() and not force:
            raise OutputExistsError(f"{p} exists; pass --force to overwrite")


#: integer coordinates that may exceed NetCDF3's 32 bits (run ids go up to 2^63 - 1)
WIDE = ("run",)


def save(ds: xr.Dataset, path: str | Path, force: bool = False) -> Path:
    """Write NetCDF (NetCDF3 via scipy: no extra dependency), through a temporary file; public as
    :func:`diffswarm.save_results`. Integer coordinates past 32 bits are written as text and read
    back as int64 by :func:`diffswarm.load_results` (:func:`load`).

    Parameters
    ----------
    ds : xarray.Dataset
        The results.
    path : str or Path
        The NetCDF file to write.
    force : bool, optional
        Overwrite an existing file.

    Returns
    -------
    Path
        The path written.
    """
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"save_results: ds must be an xarray Dataset, got {type(ds).__name__}")
    if not isinstance(path, (str, Path)):
        raise TypeError(f"save_results: path must be a str or Path, got {type(path).__name__}")
    if not isinstance(force, bool):
        raise TypeError(f"save_results: force must be True or False, got {force!r}")
    path = Path(path)
    check_writable([path], force)
    if path.is_dir():
        raise OutputExistsError(f"{path} is a folder, not a results file")
    out = ds.copy(deep=False)
    out.attrs = {k: (str(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) and not -2**31 <= v < 2**31 else v)
                 for k, v in ds.attrs.items()}  # NetCDF3 attributes are at most 32-bit integers
    for name in WIDE:
        if name in out.coords and out[name].size and np.abs(out[name].values).max() >= 2**31:
            out = out.assign_coords({name: out[name].values.astype(str)})
            out[name].attrs["diffswarm_int64"] = 1
    return write_whole(path, lambda tmp: out.to_netcdf(tmp, engine="scipy"))


def write_whole(path: Path, write) -> Path:
    """``write(tmp)`` into a temporary file beside ``path`` (same suffix, so writers that go by
    it choose the same format), then rename it into place: a reader sees the old file or the
    whole new one, and a failed write leaves nothing behind.

    Parameters
    ----------
    path : Path
        The final file.
    write : callable
        write(tmp_path) writes the whole file to ``tmp_path``.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.part{path.suffix}")
    try:
        write(tmp)
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def load(path: str | Path) -> xr.Dataset:
    """Read a results file written by :func:`diffswarm.save_results` (this module's :func:`save`),
    fully into memory; public as :func:`diffswarm.load_results`.

    Parameters
    ----------
    path : str or Path
        A NetCDF results file.

    Returns
    -------
    xarray.Dataset
        The results, loaded into memory, with wide integer coordinates back as int64.
    """
    if not isinstance(path, (str, Path)):
        raise TypeError(f"load_results: path must be a str or Path, got {type(path).__name__}")
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"load_results: no results file at {p}")
    with xr.open_dataset(p, engine="scipy") as ds:
        ds = ds.load()
    for name in WIDE:
        if name in ds.coords and ds[name].attrs.get("diffswarm_int64"):
            ds = ds.assign_coords({name: ds[name].values.astype(np.int64)})
    return ds


__all__ = ["attributes", "check_writable", "curve_variables", "describe", "load", "one_point", "save", "undescribed"]
