"""Results as an xarray Dataset; NetCDF in and out.

Mobile runs (:func:`mobile_dataset`): run-averaged curves over (algorithm, iteration) —
``msd`` (linear), ``msd_db`` = 10 log10(msd) (averaged in linear scale first, model.md E20),
``msd_se`` (standard error over runs), ``step_size``, ``neighbors``, ``messages``,
``centroid_distance``, ``centroid_speed``, ``mean_speed``, ``min_separation``, ``velocity_mse``, ``disagreement``;
``arrival(algorithm, run)``; ``positions``/``velocities(algorithm, snapshot, node, dim)`` of the
first simulated run; with ``keep_runs`` also ``<metric>_run(algorithm, run, iteration)``.
Attributes carry the config as TOML, the seed, the run ids and the package version.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ._version import __version__
from .engine import run_mean, run_se
from .errors import OutputExistsError

CURVE_DOCS = {
    "msd": "network MSD (1/N) sum_k ||w° - w_{k,i}||^2, averaged over runs",
    "step_size": "network mean step size mu-bar_i = (1/N) sum_k mu_{k,i}",
    "neighbors": "mean number of other nodes a node combines from, (1/N) sum_k (|N_{k,i}| - 1)",
    "messages": "scalars transmitted per iteration in the whole network (per directed link)",
    "centroid_distance": "||(1/N) sum_k x_{k,i} - w°||",
    "centroid_speed": "||v-bar_i||, speed of the centre of gravity, v-bar_i = (1/N) sum_k v_{k,i}",
    "mean_speed": "(1/N) sum_k ||v_{k,i}||",
    "min_separation": "smallest distance between two geometric neighbours (NaN when none within R)",
    "velocity_mse": "(1/N) sum_k ||v-bar_i - v^g_{k,i}||^2, v-bar_i = (1/N) sum_k v_{k,i}",
    "disagreement": "(1/N) sum_k ||v-bar_i - v_{k,i}||^2",
}


def mobile_dataset(curves, positions, velocities, cfg, algorithms, run_ids, keep_runs=False,
                   arrival_radius=10.0, diverged=None) -> xr.Dataset:
    T = cfg.simulation.iterations
    coords = {"algorithm": list(algorithms), "iteration": np.arange(T), "run": np.asarray(run_ids, dtype=np.int64),
              "snapshot": np.asarray(cfg.simulation.snapshots, dtype=np.int64), "dim": np.arange(cfg.network.dim)}
    data = {}
    for name, values in curves.items():
        data[name] = (("algorithm", "iteration"), run_mean(values, axis=1), {"long_name": CURVE_DOCS[name]})
        if keep_runs:
            data[f"{name}_run"] = (("algorithm", "run", "iteration"), values, {"long_name": CURVE_DOCS[name] + " (per run)"})
    with np.errstate(divide="ignore", invalid="ignore"):
        data["msd_db"] = (("algorithm", "iteration"), 10 * np.log10(data["msd"][1]), {"long_name": "10 log10(msd)", "units": "dB"})
    data["msd_se"] = (("algorithm", "iteration"), run_se(curves["msd"], axis=1), {"long_name": "standard error of msd over runs"})
    inside = curves["centroid_distance"] <= arrival_radius
    first = np.where(inside.any(-1), inside.argmax(-1), -1).astype(float)
    first[first < 0] = np.nan
    data["arrival"] = (("algorithm", "run"), first,
                       {"long_name": f"first iteration with the centroid within {arrival_radius:g} of w° (NaN: never)"})
    data["positions"] = (("algorithm", "snapshot", "node", "dim"), positions, {"long_name": "x_{k,i} of the first run"})
    data["velocities"] = (("algorithm", "snapshot", "node", "dim"), velocities, {"long_name": "v_{k,i} of the first run"})
    data["target"] = (("dim",), np.asarray(cfg.w_o, float), {"long_name": "w°"})
    attrs = {
        "title": "diffswarm mobile adaptive network",
        "config": cfg.to_toml(),
        "seed": int(cfg.simulation.seed),
        "runs": len(run_ids),
        "diffswarm_version": __version__,
        "arrival_radius": float(arrival_radius),
        "snapshot_run": int(run_ids[0]),
    }
    if diverged is not None:
        attrs["diverged_at_iteration"] = int(diverged.iteration)
        attrs["diverged"] = str(diverged)
    return xr.Dataset(data, coords=coords, attrs=attrs)


def check_writable(paths, force: bool) -> None:
    """Refuse to overwrite existing outputs (unless ``force``) before any work is done."""
    for p in map(Path, paths):
        if p.exists() and not force:
            raise OutputExistsError(f"{p} exists; pass --force to overwrite")


def save(ds: xr.Dataset, path, force: bool = False) -> Path:
    """Write NetCDF (NetCDF3 via scipy: no extra dependency)."""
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
