"""The study folder: a Zarr store of per-run values, written task by task, and the marks that say
which tasks are complete::

    DIR/study.json       the resolved study, its plan (runs per task, task ids) and the version
    DIR/results.zarr     per-run values over (*study dims, algorithm, run[, at | iteration])
    DIR/done/TASK.json   written (atomically: a temporary file, then a rename) after TASK's
                         region is in the store; a task without its mark is recomputed by --resume
    DIR/running.json     which process runs the study and what it has in flight (for --status)

Each task writes one rectangular region made of whole Zarr chunks (chunks are one index on every
non-batchable dimension, the whole of every batchable one, and ``runs_per_task`` runs), so no
two tasks ever touch the same chunk. :func:`open_study` masks the regions of tasks without a mark,
so a half-written task is never read, and the store can be opened while the study runs.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
from pathlib import Path

import numpy as np
import xarray as xr

from .._version import __version__
from ..core.stats import db, run_mean, run_se
from ..core.units import describe, study_coordinates, study_symbols
from ..errors import ConfigError, OutputExistsError
from ..stages.stepsize import declared_units
from . import plan as planning
from .spec import Study
from .task import traffic

ZARR = "results.zarr"
META = "study.json"
DONE = "done"
RUNNING = "running.json"


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


# ----------------------------------------------------------------------------------------------
# layout


def variables(study: Study) -> dict:
    """{name: trailing dims after (*dims, algorithm, run)} of the per-run values stored.

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    dict
        {variable name: tuple of trailing dimension names}.
    """
    out = {n: () for n in study.network.study_scalars + traffic(study)}
    if study.settings.msd_at:
        out["msd_at"] = ("at",)
    if study.settings.keep == "curves":
        out.update({f"curve_{n}": ("iteration",) for n in study.settings.curves})
    return out


def _scalar(v) -> bool:
    return isinstance(v, (int, float, str)) and not isinstance(v, bool)


def coordinates(study: Study) -> dict:
    """Coordinates: each single-axis dimension carries its values (or an index, with the values
    as text, when they are lists); a zipped dimension an index plus one coordinate per axis.

    Parameters
    ----------
    study : Study
        The study.

    Returns
    -------
    dict
        {name: (dim, values, attrs)}, with ``algorithm``, ``run`` and, as kept, ``at`` and
        ``iteration``.
    """
    coords = {}
    for d in study.dims:
        if len(d.axes) == 1 and all(_scalar(v) for v in d.axes[0].values):
            coords[d.name] = (d.name, np.asarray(d.axes[0].values), {"long_name": d.name})
            continue
        coords[d.name] = (d.name, np.arange(len(d)), {"long_name": f"index along {d.name}"})
        for a in d.axes:
            vals = [v if _scalar(v) else json.dumps(v) for v in a.values]
            if a.path != d.name:
                coords[a.path] = (d.name, np.asarray(vals, dtype=object if any(isinstance(v, str) for v in vals) else None),
                                  {"long_name": a.path})
            else:
                coords[d.name] = (d.name, np.arange(len(d)), {"long_name": f"index along {d.name}", "values": json.dumps(list(a.values))})
    coords["algorithm"] = ("algorithm", np.asarray(study.algorithms, dtype=object), {"long_name": "algorithm"})
    coords["run"] = ("run", np.arange(study.runs), {"long_name": "Monte Carlo run j (child j of SeedSequence(seed))"})
    if study.settings.msd_at:
        coords["at"] = ("at", np.asarray(study.settings.msd_at), {"long_name": "iteration of msd_at"})
    if study.settings.keep == "curves":
        coords["iteration"] = ("iteration", np.arange(study.max_iterations), {"long_name": "iteration i"})
    return coords


def create(out: Path, study: Study, plan: planning.Plan) -> None:
    """A new study folder with an empty store (all NaN; nothing is allocated for it), chunked as
    the plan's tasks write it; the plan's tasks and their regions go into its metadata.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.
    study : Study
        The study.
    plan : Plan
        Its plan (chunking, tasks and regions).
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / DONE).mkdir(exist_ok=True)
    dims = [d.name for d in study.dims]
    runs_per_task = plan.runs_per_task
    flags = plan.batchable
    base_chunks = [n if b else 1 for n, b in zip(study.shape, flags)]
    sizes = {"at": len(study.settings.msd_at), "iteration": study.max_iterations}
    data, enc = {}, {}
    for name, extra in variables(study).items():
        shape = tuple(study.shape) + (len(study.algorithms), study.runs) + tuple(sizes[e] for e in extra)
        data[name] = (tuple(dims) + ("algorithm", "run") + extra, np.broadcast_to(np.nan, shape))
        enc[name] = {"chunks": tuple(base_chunks) + (len(study.algorithms), runs_per_task) + tuple(sizes[e] for e in extra)}
    ds = xr.Dataset(data, coords=coordinates(study), attrs={"diffswarm_version": __version__})
    ds.to_zarr(out / ZARR, mode="w-", encoding=enc, consolidated=False)
    meta = {"diffswarm_version": __version__, "study": study.to_dict(), "fingerprint": study.fingerprint(),
            "base_dir": study.base_dir, "runs_per_task": runs_per_task, "study_file": study.source,
            "tasks": [t.id for t in plan.tasks], "layout": plan.layout(), "created": time.time()}
    _write_atomic(out / META, json.dumps(meta, indent=1, default=float))


def outputs_of(out: Path) -> list:
    """The figures and summary a study folder holds.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.

    Returns
    -------
    list of pathlib.Path
        ``summary.md`` and the ``fig_*`` files.
    """
    return [p for p in Path(out).iterdir() if p.is_file() and (p.name == "summary.md" or
                                                                (p.name.startswith("fig_") and p.suffix in (".png", ".pdf", ".svg")))]


def is_study(out: Path) -> bool:
    """Does ``out`` hold a study (its metadata file)?

    Parameters
    ----------
    out : pathlib.Path
        The study folder.

    Returns
    -------
    bool
        True when the metadata file exists.
    """
    return (out / META).exists()


def read_meta(out: Path) -> dict:
    """The study folder's metadata (the study, its fingerprint, the plan's tasks and regions).

    Parameters
    ----------
    out : pathlib.Path
        The study folder.

    Returns
    -------
    dict
        The parsed metadata.
    """
    try:
        return json.loads((out / META).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("", f"{out} is not a diffswarm study folder (no {META})") from None
    except (OSError, ValueError) as exc:
        raise ConfigError("", f"cannot read {out / META}: {exc}") from None


def stored_study(out: Path) -> Study:
    """The :class:`Study` a study folder was made from.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.

    Returns
    -------
    Study
        The study, rebuilt from the metadata.
    """
    meta = read_meta(out)
    return _study_from_dict(meta["study"], meta.get("base_dir"))


def _study_from_dict(d: dict, base_dir) -> Study:
    """The Study a store was made from (rebuilt from its resolved form; its values were validated
    when it was made, and a static graph's files need not be where they were)."""
    from .. import kinds
    from .spec import Axis, Dim, StudySection

    kind = kinds.KINDS[d["kind"]].config
    settings = StudySection(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d["settings"].items()})
    dims = tuple(Dim(x["name"], tuple(Axis(a["path"], tuple(a["values"]),
                                          None if len(x["axes"]) == 1 and x["name"] == a["path"] else x["name"])
                                     for a in x["axes"])) for x in d["dims"])
    return Study(settings, kind.from_dict(d["base"]), dims, base_dir)


def open_or_create(out: Path, study: Study, plan: planning.Plan, resume: bool, force: bool) -> dict:
    """The study folder's metadata: a new store, or (``resume``) the existing one, which must hold
    this very study planned into the same tasks (``plan``). An existing study is never silently replaced.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.
    study : Study
        The study.
    plan : Plan
        Its plan.
    resume : bool
        Continue an existing store of this study.
    force : bool
        Replace an existing study.

    Returns
    -------
    dict
        The metadata (the folder's study.json, as ``read_meta`` reads it).
    """
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"{out} exists and is a file, not a study folder")
    if is_study(out):
        if resume:
            meta = read_meta(out)
            try:  # recomputed from the stored study, so that the comparison follows the current code
                stored = _study_from_dict(meta["study"], meta.get("base_dir")).fingerprint()
            except (ConfigError, KeyError, TypeError):
                stored = meta.get("fingerprint")
            if stored != study.fingerprint():
                raise ConfigError("--resume", f"{out} holds another study (its study.json differs from this study file); "
                                  "use another --out, or --force to start over")
            if [t.id for t in plan.tasks] != meta["tasks"]:
                raise ConfigError("--resume", f"{out} was planned by diffswarm {meta.get('diffswarm_version')} into other "
                                  "tasks than this version makes; finish it with that version, or --force to start over")
            st = status(out)
            if st["active"]:
                raise ConfigError("--resume", f"{out} is being computed by another process right now; wait for it")
            if meta["study"] != study.to_dict():  # only figure settings changed: keep the new ones
                meta["study"] = study.to_dict()
                meta["fingerprint"] = study.fingerprint()
                meta["study_file"] = study.source
                _write_atomic(out / META, json.dumps(meta, indent=1, default=float))
            return meta
        if not force:
            raise OutputExistsError(f"{out} holds a study; pass --resume to continue it or --force to start over")
        if status(out)["active"]:
            raise ConfigError("--force", f"{out} is being computed by another process right now; stop it first")
        shutil.rmtree(out / ZARR, ignore_errors=True)
        shutil.rmtree(out / DONE, ignore_errors=True)
        for p in outputs_of(out):  # the old study's figures and summary go with it
            p.unlink()
        (out / META).unlink()
    elif out.exists() and any(out.iterdir()):
        ours = {ZARR, DONE, RUNNING, ".figures.tmp"}
        if any(p.name not in ours for p in out.iterdir()):  # never written into, even with --force
            raise OutputExistsError(f"{out} exists and is not a study folder; choose another --out")
        if not force:
            raise OutputExistsError(f"{out} holds a study interrupted while it was created; --force clears it")
        for name in (ZARR, DONE, ".figures.tmp"):  # an interrupted creation of a study: its own files only
            shutil.rmtree(out / name, ignore_errors=True)
        (out / RUNNING).unlink(missing_ok=True)
    create(out, study, plan)
    return read_meta(out)


# ----------------------------------------------------------------------------------------------
# tasks


def done(out: Path) -> set:
    """Ids of the tasks whose results are complete in the store.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.

    Returns
    -------
    set of str
        The task ids.
    """
    d = out / DONE
    return {p.stem for p in d.glob("*.json")} if d.exists() else set()


def write_task(out: Path, study: Study, task: planning.Task, values: dict, seconds: float) -> None:
    """Write a task's region, then (only then) its mark.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.
    study : Study
        The study.
    task : Task
        The task.
    values : dict
        ``{variable: array over (*its group's region, algorithm, run[, at | iteration])}``.
    seconds : float
        The task's compute time, kept in its mark.
    """
    region = {d.name: slice(a, b) for d, (a, b) in zip(study.dims, task.group.region)}
    region["algorithm"] = slice(0, len(study.algorithms))
    region["run"] = slice(*task.runs)
    dims = [d.name for d in study.dims]
    extra_dims = variables(study)
    data = {}
    stored = {p.name for p in (out / ZARR).iterdir()}
    for name, v in values.items():
        if name not in stored:  # a store made before this value was kept (e.g. the traffic): resumed as it was
            continue
        vd = tuple(dims) + ("algorithm", "run") + extra_dims[name]
        data[name] = (vd, np.asarray(v, float))
    ds = xr.Dataset(data)
    used = {d for name in data for d in data[name][0]}
    reg = {k: v for k, v in region.items() if k in used}
    for e in ("at", "iteration"):
        if e in used:
            reg[e] = slice(0, ds.sizes[e])
    ds.to_zarr(out / ZARR, region=reg, mode="r+", consolidated=False)
    _write_atomic(out / DONE / f"{task.id}.json", json.dumps({"task": task.id, "seconds": seconds, "time": time.time()}))


def set_running(out: Path, in_flight, total: int) -> None:
    """Record that this process is computing the study: its pid, host and the tasks in flight.

    Parameters
    ----------
    out : pathlib.Path
        The study folder.
    in_flight : iterable of str
        Ids of the tasks submitted and not finished.
    total : int
        Number of tasks of the run.
    """
    _write_atomic(out / RUNNING, json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "time": time.time(),
                                             "in_flight": sorted(in_flight), "total": total}))


def clear_running(out: Path) -> None:
    """Remove the running mark (nothing happens when there is none).

    Parameters
    ----------
    out : pathlib.Path
        The study folder.
    """
    try:
        (out / RUNNING).unlink()
    except FileNotFoundError:
        pass


def status(out: Path) -> dict:
    """{'total', 'done', 'running', 'left', 'active'}: what a study folder holds right now. Tasks
    count as running only while the process that submitted them is alive.

    Parameters
    ----------
    out : str or pathlib.Path
        The study folder.

    Returns
    -------
    dict
        Task counts ``total``, ``done``, ``running``, ``left`` and ``active`` (a live process
        computes it).
    """
    out = Path(out)
    meta = read_meta(out)
    tasks = meta["tasks"]
    finished = done(out) & set(tasks)
    running = set()
    active = False
    try:
        r = json.loads((out / RUNNING).read_text(encoding="utf-8"))
        active = _alive(r["pid"]) if r["host"] == socket.gethostname() else True  # another host: trust the file
        if active:
            running = set(r["in_flight"]) - finished
    except (FileNotFoundError, ValueError, KeyError):
        pass
    return {"total": len(tasks), "done": len(finished), "running": len(running),
            "left": len(tasks) - len(finished) - len(running), "active": active}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# ----------------------------------------------------------------------------------------------
# reading


def open_study(out, runs: bool = False) -> xr.Dataset:
    """The study's results as a Dataset over ``(*study dims, algorithm[, at | iteration])``: for every
    per-run value its run mean, its standard error ``_se`` (and ``_db`` for the MSD), ``captured``
    and ``capture_mean`` from the capture iteration, ``diverged`` (the fraction of runs that
    diverged); with ``runs`` the per-run values too (``_run``), for paired differences
    (:func:`diffswarm.study.difference`). Tasks not marked done are masked (NaN), so this can be
    called while the study runs; ``attrs['tasks_done']`` / ``['tasks_total']`` say how far it is.

    Parameters
    ----------
    out : str or pathlib.Path
        The study folder.
    runs : bool
        Also return the per-run values (``<name>_run``).

    Returns
    -------
    xarray.Dataset
        The summaries described above.
    """
    out = Path(out)
    meta = read_meta(out)
    study = _study_from_dict(meta["study"], meta.get("base_dir"))
    finished = done(out)  # before the data: a task marked later is masked, never half-read
    with xr.open_zarr(out / ZARR, consolidated=False, chunks=None) as z:  # numpy, no dask
        raw = z.load()
    layout = meta.get("layout") or planning.make(study, meta["runs_per_task"]).layout()  # (a store without one: replanned)
    todo = [t for t in meta["tasks"] if t not in finished]
    for t in todo:  # mask whatever a task without its mark may have written
        sel = {d.name: slice(a, b) for d, (a, b) in zip(study.dims, layout[t]["region"])}
        sel["run"] = slice(*layout[t]["runs"])
        for name in raw.data_vars:
            raw[name][sel] = np.nan
    return summarise(raw, study, runs, meta, len(meta["tasks"]) - len(todo))


def summarise(raw: xr.Dataset, study: Study, runs: bool, meta: dict, n_done: int) -> xr.Dataset:
    """The run means, standard errors (and dB for the MSD), capture fractions and divergence fractions
    of a store's raw per-run values (see :func:`open_study`).

    Parameters
    ----------
    raw : xarray.Dataset
        The store's per-run values over (*study dims, algorithm, run[, at | iteration]).
    study : Study
        The study.
    runs : bool
        Keep the per-run values (``<name>_run``).
    meta : dict
        The folder's metadata.
    n_done : int
        Tasks marked done.

    Returns
    -------
    xarray.Dataset
        The summaries, with the study attributes; each study dimension (its name the config path)
        carries ``long_name``, ``units`` and ``symbol`` (mathtext, for figures).
    """
    data = {}
    for name, var in raw.data_vars.items():
        v = var.values
        axis = var.dims.index("run")
        dims = tuple(d for d in var.dims if d != "run")
        key = name.removeprefix("curve_")
        if name == "capture":
            computed = ~np.isnan(raw["diverged_at"].values) | ~np.isnan(raw["msd_final"].values)
            hit = np.isfinite(v)
            with np.errstate(invalid="ignore", divide="ignore"):
                data["captured"] = (dims, hit.sum(axis) / computed.sum(axis), {"long_name": "fraction of runs that capture"})
            data["capture_mean"] = (dims, run_mean(v, axis), {"long_name": "mean capture iteration of the runs that capture"})
            data["capture_se"] = (dims, run_se(v, axis), {"long_name": "its standard error"})
        elif name == "diverged_at":
            computed = ~np.isnan(raw["msd_final"].values)
            with np.errstate(invalid="ignore", divide="ignore"):
                data["diverged"] = (dims, (~np.isnan(v)).sum(axis) / computed.sum(axis),
                                    {"long_name": "fraction of runs that diverged (a static point that the theory "
                                                  "shows unstable is not simulated and counts as 1)"})
        else:
            m = run_mean(v, axis)
            data[key] = (dims, m, {"long_name": f"run mean of {key}"})
            data[f"{key}_se"] = (dims, run_se(v, axis), {"long_name": f"standard error of {key} over runs"})
            if key.startswith("msd"):
                data[f"{key}_db"] = (dims, db(m), {"long_name": f"10 log10({key})", "units": "dB"})
        if runs:
            data[f"{key}_run"] = (var.dims, v, {"long_name": f"{key} per run"})
    coords = {k: c for k, c in raw.coords.items() if runs or "run" not in c.dims}
    attrs = {"title": "diffswarm study", "kind": study.kind, "study": json.dumps(meta["study"], default=float),
             "study_file": meta.get("study_file", ""),
             "diffswarm_version": meta["diffswarm_version"], "runs": study.runs, "seed": str(study.seed),
             "tasks_done": n_done, "tasks_total": len(meta["tasks"]), "complete": int(n_done == len(meta["tasks"])),
             "dims": json.dumps([d.name for d in study.dims])}
    ds = describe(xr.Dataset(data, coords=coords, attrs=attrs), study.kind, study_coordinates(study, declared_units))
    for name, symbol in study_symbols(study).items():  # read, not stored: an older store gets them too
        if name in ds.variables:
            ds.variables[name].attrs["symbol"] = symbol
    return ds


__all__ = ["create", "done", "open_or_create", "open_study", "status", "write_task"]
