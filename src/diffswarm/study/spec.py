"""The study file: a base scenario, the axes of a sweep, and what to keep.

A study is TOML with two tables::

    [study]
    base = "paper"                    # a preset, or a scenario file (relative to the study file)
    algorithms = ["atc", "proposed"]
    runs = 50                         # Monte Carlo runs per point
    seed = 1
    keep = "summaries"                # or "curves": also the per-run curves named in `curves`

    [sweep]
    "diffusion.mu" = [0.1, 0.3, 0.5]                          # a list
    "stepsize.s" = { logspace = [-2, 0, 5] }                  # 10^-2 .. 10^0, 5 values
    "neighbors.radius" = { linspace = [4.0, 10.0, 4] }        # 4 values from 4 to 10
    "neighbors.n_nn" = { range = [2, 10, 2] }                 # 2, 4, 6, 8 (stop excluded, as in Python)
    "motion.xi1" = { values = [0.2, 0.8], zip = "xi" }        # axes with the same `zip` move together
    "motion.xi3" = { values = [0.3, 0.9], zip = "xi" }

Axes combine as a product; axes that share a ``zip`` name form one dimension (named after the
group) and must have equal lengths. Every point is built and validated against the scenario
schema before anything runs, so a bad path or value is refused naming the axis.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import ClassVar

import numpy as np

from .. import kinds
from ..errors import ConfigError
from ..scenario import presets
from ..scenario.mobile import Config
from ..scenario.schema import (
    MAX_SEED,
    Choice,
    Int,
    ListOf,
    Real,
    Section,
    Text,
    WrongKindError,
    param,
    parse_toml,
    path_hint,
    read_file,
    read_scenario,
)
from ..scenario.static import StaticConfig

#: at most this many points in one study (each is a full scenario in memory while planning)
MAX_POINTS = 100_000

#: fields a study sets itself (runs, seed, algorithms) and fields that a study does not record
NOT_AXES = ("simulation.runs", "simulation.seed", "simulation.algorithms", "simulation.snapshots")

SUMMARIES = ("summaries", "curves")

#: settings that only change the figures and the summary: a study resumed with other values of
#: them recomputes nothing
PRESENTATION = ("environment", "heatmap", "runs_per_task")  # runs_per_task changes how work is cut, not a bit

#: names a study dimension may not take: the store's own dimensions and the analysis's variables
RESERVED = {"algorithm", "run", "at", "iteration", "mean", "se", "se_unpaired", "z", "captured", "capture", "diverged",
            "diverged_at", "messages", "neighbors", "point"}


@dataclass(frozen=True)
class StudySection(Section):
    """The ``[study]`` table of a study file: the base scenario, the algorithms, runs and seed of every
    point, the runs per task, what is kept per run, and the figures' environment and heat-map
    dimensions (each field's doc is in :func:`example`).
    """
    name: ClassVar[str] = "study"
    doc: ClassVar[str] = "The base scenario, the runs per point and what to keep."
    base: str = param("paper", Text(), "a preset name (diffswarm config --preset ...) or a scenario file, relative to this file")
    kind: str = param("auto", Choice(("auto", "mobile", "static")),
                      "auto: a preset's kind, or static when the file has a [data] or [graph] section")
    algorithms: tuple = param((), ListOf(Text()), "algorithms to run at every point; [] = the base's")
    runs: int = param(0, Int(0, 10**7), "Monte Carlo runs per point; 0 = the base's simulation.runs")
    seed: int = param(-1, Int(-1, MAX_SEED), "root seed: run j is child j of SeedSequence(seed) at every point; -1 = the base's")
    runs_per_task: int = param(0, Int(0, 10**7), "runs per task (a task is a group of points x a chunk of runs); 0 = automatic")
    keep: str = param("summaries", Choice(SUMMARIES), "summaries only, or also per-run curves (`curves`)")
    curves: tuple = param(("msd",), ListOf(Text(), min_len=1), "the curves kept per run when keep = 'curves'")
    msd_at: tuple = param((), ListOf(Int(0)), "iterations at which the MSD is kept per run (msd_final has the last)")
    steady_fraction: float = param(0.0, Real(0, 1), "steady MSD = mean of the last fraction of iterations; 0 = the base's (mobile: 0.25)")
    environment: tuple = param((), ListOf(Text()), "dimensions that describe the world, not a design choice (e.g. sensing.kappa): "
                               "trade-off fronts are drawn for each of their values")
    heatmap: tuple = param((), ListOf(Text()), "two dimensions for a heat map of a study with more (the others held at the base's values)")


@dataclass(frozen=True)
class Axis:
    """One swept config field: its path, its values, and its zip group (None: its own dimension)."""

    path: str
    values: tuple
    zip: str | None = None


@dataclass(frozen=True)
class Dim:
    """One dimension of the study: a single axis, or a zipped group of equal-length axes."""

    name: str
    axes: tuple

    def __len__(self) -> int:
        return len(self.axes[0].values)


@dataclass(frozen=True)
class Study:
    """A validated study: the settings, the base scenario (with runs, seed and algorithms applied)
    and the dimensions of its grid."""

    settings: StudySection
    base: Config | StaticConfig
    dims: tuple
    base_dir: str | None = None
    source: str = dataclasses.field(default="", compare=False)  # the study file's text, when read from one

    @property
    def network(self):
        """The base scenario's kind (:class:`diffswarm.kinds.Kind`)."""
        from .. import kinds

        return kinds.of(self.base)

    @property
    def kind(self) -> str:
        """The base scenario's kind name, ``"mobile"`` or ``"static"``."""
        return self.network.name

    @property
    def algorithms(self) -> tuple:
        """The algorithms run at every point."""
        return tuple(self.base.simulation.algorithms)

    @property
    def runs(self) -> int:
        """Monte Carlo runs per point."""
        return self.base.simulation.runs

    @property
    def seed(self) -> int:
        """The root seed: run j is child j of SeedSequence(seed) at every point."""
        return self.base.simulation.seed

    @property
    def shape(self) -> tuple:
        """The grid's shape: the length of every dimension."""
        return tuple(len(d) for d in self.dims)

    @property
    def axes(self) -> tuple:
        """Every swept axis, dimension by dimension."""
        return tuple(a for d in self.dims for a in d.axes)

    def point(self, index: tuple):
        """The scenario at grid index ``index`` (one integer per dimension).

        Parameters
        ----------
        index : tuple of int
            The grid index.

        Returns
        -------
        Config or StaticConfig
            The base scenario with the axes' values at ``index``.
        """
        changes = {a.path: a.values[j] for d, j in zip(self.dims, index) for a in d.axes}
        return self.base.replace(**changes) if changes else self.base

    def points(self):
        """[(index, scenario)] over the whole grid, in C order.

        Returns
        -------
        list of tuple
            ``(index, scenario)`` per grid point.
        """
        return [(ix, self.point(ix)) for ix in itertools.product(*(range(n) for n in self.shape))]

    def iterations(self, scenario=None) -> int:
        """The iterations of a scenario (default: the base's).

        Parameters
        ----------
        scenario : Config or StaticConfig, optional
            A point's scenario.

        Returns
        -------
        int
            Its ``simulation.iterations``.
        """
        return (scenario or self.base).simulation.iterations

    @property
    def max_iterations(self) -> int:
        """The iteration dimension's length: the most iterations any point runs."""
        return max([self.base.simulation.iterations] + [int(v) for a in self.axes if a.path == "simulation.iterations"
                                                         for v in a.values])

    @property
    def min_iterations(self) -> int:
        """The fewest iterations any point runs."""
        return min([int(v) for a in self.axes if a.path == "simulation.iterations" for v in a.values]
                   or [self.base.simulation.iterations])

    def steady_fraction(self) -> float:
        """The fraction of the last iterations that the steady MSD averages: ``study.steady_fraction``,
        or, when 0, the base kind's default.

        Returns
        -------
        float
            The fraction, in (0, 1].
        """
        f = self.settings.steady_fraction
        if f > 0:
            return f
        return self.network.steady_fraction(self.base)

    def to_dict(self) -> dict:
        """The resolved study (base scenario as a dict, every axis's values): equal studies give
        equal dicts, which is how ``--resume`` recognises its own store.

        Returns
        -------
        dict
            ``settings``, ``base``, ``kind`` and ``dims`` (names and axes with their values).
        """
        return {"settings": self.settings_dict(), "base": self.base.to_dict(), "kind": self.kind,
                "dims": [{"name": d.name, "axes": [{"path": a.path, "values": list(a.values)} for a in d.axes]}
                         for d in self.dims]}

    def settings_dict(self) -> dict:
        """The ``[study]`` settings as a plain dict (tuples as lists).

        Returns
        -------
        dict
            {key: value}.
        """
        return {f.name: (list(v) if isinstance(v := getattr(self.settings, f.name), tuple) else v)
                for f in fields(self.settings)}

    def fingerprint(self) -> str:
        """What the numbers depend on (every setting but the figures' ``PRESENTATION``).

        Returns
        -------
        str
            Sorted JSON of :meth:`to_dict` without the presentation settings.
        """
        d = self.to_dict()
        d["settings"] = {k: v for k, v in d["settings"].items() if k not in PRESENTATION}
        return json.dumps(d, sort_keys=True, default=float)


# ----------------------------------------------------------------------------------------------
# reading


def load_study(path: str | Path) -> Study:
    """Read and validate a study file (errors name the field or axis).

    Parameters
    ----------
    path : str or pathlib.Path
        The study file (TOML).

    Returns
    -------
    Study
        The validated study; relative base files resolve against the file's folder.
    """
    def parse(text):
        try:
            return from_toml(text, base_dir=Path(path).resolve().parent)
        except WrongKindError as exc:  # a scenario file: name the command that runs it
            raise WrongKindError(exc.other, str(path)) from None

    return read_file(path, "study", parse)


def from_toml(text: str, base_dir: str | Path | None = None) -> Study:
    """A :class:`Study` from the text of a study file.

    Parameters
    ----------
    text : str
        The TOML text.
    base_dir : str or pathlib.Path, optional
        Directory of relative base scenario files.

    Returns
    -------
    Study
        The validated study, with ``source`` = ``text``.
    """
    return dataclasses.replace(from_dict(parse_toml(text), base_dir), source=text)


def from_dict(data: dict, base_dir: str | Path | None = None) -> Study:
    """A :class:`Study` from the tables ``study`` and ``sweep`` (unknown tables and keys are errors).

    Parameters
    ----------
    data : dict
        The parsed file: {"study": {...}, "sweep": {path: spec}}.
    base_dir : str or pathlib.Path, optional
        Directory of relative base scenario files.

    Returns
    -------
    Study
        The validated study.
    """
    if not isinstance(data, dict):
        raise ConfigError("", f"a study file must be a table of [study] and [sweep], got {type(data).__name__}")
    for key in data:
        if key not in ("study", "sweep"):
            network = kinds.from_sections(data)
            if set(data) <= set(network.config.section_types()):  # a scenario file, not a study
                raise WrongKindError(network.config)
            raise ConfigError(key, "unknown table in a study file; expected [study] and [sweep]")
    body = data.get("study", {})
    if not isinstance(body, dict):
        raise ConfigError("study", f"must be a table [study], got {body!r}")
    valid = [f.name for f in fields(StudySection)]
    for key in body:
        if key not in valid:
            raise ConfigError(f"study.{key}", f"unknown key; valid keys: {', '.join(valid)}")
    settings = StudySection(**body)
    base, base_file_dir = _base(settings, base_dir)
    if base_file_dir is not None:
        base_dir = base_file_dir
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise ConfigError("sweep", f"must be a table of axes, got {sweep!r}")
    axes = [axis(path, spec, base) for path, spec in sweep.items()]
    study = Study(settings, base, _dims(axes), None if base_dir is None else str(base_dir))
    names = [d.name for d in study.dims]
    for j, e in enumerate(settings.environment):
        if e not in names:
            raise ConfigError(f"study.environment[{j}]", f"must be one of the study's dimensions ({', '.join(names) or 'none'}), got {e!r}")
    if settings.heatmap and (len(settings.heatmap) != 2 or len(set(settings.heatmap)) != 2
                             or any(h not in names for h in settings.heatmap)):
        raise ConfigError("study.heatmap", f"must be two different dimensions of the study ({', '.join(names) or 'none'}), "
                          f"got {list(settings.heatmap)}")
    for j, i in enumerate(settings.msd_at):
        if i >= study.min_iterations:
            raise ConfigError(f"study.msd_at[{j}]", f"must be < the {study.min_iterations} iterations of every point, got {i}")
    _validate_points(study)
    return study


def _base(settings: StudySection, base_dir):
    name = settings.base
    base_file_dir = None
    if name in presets.PRESETS:
        cfg = presets.PRESETS[name]()
        if settings.kind not in ("auto", kinds.of(cfg).name):
            raise ConfigError("study.kind", f"preset {name!r} is a {kinds.of(cfg).name} scenario, not {settings.kind!r}")
    else:
        path = Path(name) if base_dir is None or Path(name).is_absolute() else Path(base_dir) / name
        if not path.exists():
            raise ConfigError("study.base", f"must be a preset ({', '.join(presets.PRESETS)}) or a scenario file, got {name!r}")
        try:
            sections = read_file(path, "scenario", parse_toml)  # the size limit, and one line for malformed TOML
        except ConfigError as exc:
            raise ConfigError("study.base", str(exc)) from None
        found = kinds.from_sections(sections)
        kind = found if settings.kind == "auto" else kinds.KINDS[settings.kind]
        try:
            cfg = read_scenario(path, kind.config)
        except WrongKindError as exc:
            what = "a study file" if exc.other == "study" else f"a {exc.other.kind} scenario"
            field = "study.base" if exc.other == "study" or settings.kind == "auto" else "study.kind"
            raise ConfigError(field, f"{path} is {what}, not {kind.name!r}" if field == "study.kind" else
                              f"must be a scenario file, but {path} is {what}") from None
        base_file_dir = str(path.resolve().parent)  # the base's own relative files (adjacency, positions)
    changes = dict(kinds.of(cfg).study_changes)  # a study keeps no positions, frames or theory curves
    if settings.algorithms:
        changes["simulation.algorithms"] = list(settings.algorithms)
    if settings.runs:
        changes["simulation.runs"] = settings.runs
    if settings.seed >= 0:
        changes["simulation.seed"] = settings.seed
    try:
        cfg = cfg.replace(**changes)
    except ConfigError as exc:
        head = exc.path.split("[", 1)[0]
        field = {"simulation.algorithms": "study.algorithms",
                 "simulation.runs": "study.runs", "simulation.seed": "study.seed"}.get(head, head) + exc.path[len(head):]
        raise ConfigError(field, str(exc).split(": ", 1)[-1]) from None
    if settings.keep == "curves":
        known = kinds.of(cfg).metrics
        for j, c in enumerate(settings.curves):
            if c not in known:
                raise ConfigError(f"study.curves[{j}]", f"must be one of {', '.join(known)}, got {c!r}")
    return cfg, base_file_dir


def axis(path, spec, scenario=None) -> Axis:
    """An :class:`Axis` from its table entry: a list, or {values | linspace | logspace | range, zip}.

    Parameters
    ----------
    path : str
        The config path, ``section.field``.
    spec : list or dict
        Its values, or a table with ``values``, ``linspace``, ``logspace`` or ``range`` and optional
        ``zip``.
    scenario : Config or StaticConfig, optional
        The base scenario: a path without its section is refused with the fields it may mean.

    Returns
    -------
    Axis
        The checked axis.
    """
    where = f"sweep.{path}"
    if not isinstance(path, str) or "." not in path:
        hint = path_hint(path, scenario) if isinstance(path, str) and path and scenario is not None else ""
        raise ConfigError(where, f"an axis is a config path section.field, e.g. \"diffusion.mu\"{hint}")
    if path in NOT_AXES:
        raise ConfigError(where, "is set by the [study] table (runs, seed, algorithms), not swept")
    group = None
    if isinstance(spec, dict):
        spec = dict(spec)
        group = spec.pop("zip", None)
        if group is not None and (not isinstance(group, str) or not group):
            raise ConfigError(f"{where}.zip", f"must be a group name, got {group!r}")
        kinds = [k for k in ("values", "linspace", "logspace", "range") if k in spec]
        extra = set(spec) - {"values", "linspace", "logspace", "range"}
        if extra or len(kinds) != 1:
            raise ConfigError(where, "needs exactly one of values, linspace, logspace, range (and optionally zip), "
                              f"got {sorted(spec)}")
        values = _expand(kinds[0], spec[kinds[0]], f"{where}.{kinds[0]}")
    elif isinstance(spec, list):
        values = tuple(spec)
    else:
        raise ConfigError(where, f"must be a list of values or a table {{values|linspace|logspace|range = ...}}, got {spec!r}")
    if not values:
        raise ConfigError(where, "needs at least one value")
    keys = [json.dumps(v, sort_keys=True) for v in values]
    if len(set(keys)) != len(keys):
        dup = next(v for j, v in enumerate(values) if keys[j] in keys[:j])
        raise ConfigError(where, f"lists the value {dup!r} twice (each value is one point of the grid)")
    return Axis(path, values, group)


def _expand(kind, spec, where) -> tuple:
    if kind == "values":
        if not isinstance(spec, list):
            raise ConfigError(where, f"must be a list, got {spec!r}")
        return tuple(spec)
    if kind == "range":
        ok = isinstance(spec, list) and len(spec) in (2, 3) and all(isinstance(v, int) and not isinstance(v, bool) for v in spec)
        if not ok or (len(spec) == 3 and spec[2] == 0):
            raise ConfigError(where, f"must be [start, stop] or [start, stop, step] of integers (step != 0), got {spec!r}")
        try:  # counted before a single value is made (len() of a range past 2**63 overflows; indexing does not)
            range(*spec)[MAX_POINTS]
        except IndexError:
            pass
        else:
            raise ConfigError(where, f"gives more than the {MAX_POINTS} values a study may have, got {spec!r}")
        return tuple(range(*spec))
    ok = (isinstance(spec, list) and len(spec) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in spec)
          and all(math.isfinite(v) for v in spec[:2]) and isinstance(spec[2], int) and 1 <= spec[2] <= MAX_POINTS)
    if not ok:
        raise ConfigError(where, f"must be [start, stop, count] (finite numbers, an integer count >= 1), got {spec!r}")
    if kind == "logspace" and max(abs(spec[0]), abs(spec[1])) > 300:
        raise ConfigError(where, f"exponents must lie in [-300, 300] (the values are 10^start .. 10^stop), got {spec!r}")
    f = np.linspace if kind == "linspace" else np.logspace
    return tuple(float(v) for v in f(spec[0], spec[1], spec[2]))


def _dims(axes) -> tuple:
    seen, dims = {}, []
    for a in axes:
        name = a.zip or a.path
        if name in RESERVED or name.startswith("msd") or name.startswith("curve_"):
            raise ConfigError(f"sweep.{a.path}" + (".zip" if a.zip else ""), f"{name!r} is a name the results use; choose another")
        if a.zip is None:
            dims.append(Dim(a.path, (a,)))
        elif a.zip in seen:
            d = seen[a.zip]
            if len(a.values) != len(d.axes[0].values):
                raise ConfigError(f"sweep.{a.path}", f"zip group {a.zip!r} needs equal lengths: {len(a.values)} values, "
                                  f"{d.axes[0].path} has {len(d.axes[0].values)}")
            seen[a.zip] = dataclasses.replace(d, axes=d.axes + (a,))
            dims[[x.name for x in dims].index(a.zip)] = seen[a.zip]
        else:
            if a.zip in {x.name for x in dims}:
                raise ConfigError(f"sweep.{a.path}", f"zip group name {a.zip!r} is also an axis path")
            seen[a.zip] = Dim(a.zip, (a,))
            dims.append(seen[a.zip])
    return tuple(dims)


def _validate_points(study: Study) -> None:
    """Build every point (so that a bad value or combination is refused before anything runs)."""
    n = math.prod(study.shape)
    if n > MAX_POINTS:
        raise ConfigError("sweep", f"{n} points is more than the {MAX_POINTS} a study may have")
    for d in study.dims:  # each value alone first: the error then names the axis and the value
        for a in d.axes:
            seen = {}  # the scenario each value makes: 6 and 6.0 of a float field are one point
            for j, v in enumerate(a.values):
                try:
                    point = study.base.replace(**{a.path: v})
                except ConfigError as exc:
                    raise ConfigError(f"sweep.{a.path}[{j}]", str(exc)) from None
                first = seen.setdefault(point, j)  # a scenario is frozen, its values hashable (lists are tuples)
                if first != j:
                    raise ConfigError(f"sweep.{a.path}", f"lists {a.values[first]!r} and {v!r}, the same value of the field "
                                      "(each value is one point of the grid)")
    cache = {}  # what a kind's point check keeps between points (a static graph's node count)
    for ix, point in _points_checked(study):
        try:
            study.network.check_point(point, study.base_dir, cache)
        except ConfigError as exc:
            raise ConfigError("sweep", f"the point {_describe(study, ix)} is invalid: {exc}") from None


def _describe(study, ix) -> str:
    return ", ".join(f"{a.path} = {a.values[j]!r}" for d, j in zip(study.dims, ix) for a in d.axes)


def _points_checked(study):
    for ix in itertools.product(*(range(n) for n in study.shape)):
        try:
            yield ix, study.point(ix)
        except ConfigError as exc:
            raise ConfigError("sweep", f"the point {_describe(study, ix)} is invalid: {exc}") from None


# ----------------------------------------------------------------------------------------------
# the commented example (diffswarm config --preset study)

EXAMPLE = '''\
# diffswarm study: a base scenario swept over a grid of parameters.
# Run it with `diffswarm sweep THIS.toml --out DIR` (add --executor processes or dask to spread
# it over cores or a cluster, --resume to continue after an interruption).

# The base scenario, the runs per point and what to keep.
{study}
# The axes: each key is a config path (see `diffswarm config --preset paper`), each value a list
# or one of {{ values = [...] }}, {{ linspace = [start, stop, count] }}, {{ logspace = [a, b, count] }}
# (10^a .. 10^b) or {{ range = [start, stop, step] }} (integers, stop excluded). Axes combine as a
# product; axes with the same `zip = "name"` move together along one dimension.
# Points that differ only in per-row parameters (step sizes, radius, kappa, eta, xi, ...) share
# one batch; axes that change array shapes (nodes, n_nn, iterations) make separate tasks.
[sweep]
"stepsize.mu_max" = [0.5, 0.8, 1.0]
"selective.eta" = {{ values = [0.5, 0.9, 0.99] }}
"neighbors.n_nn" = {{ range = [2, 7, 2] }}
'''


def example() -> str:
    """The commented example study (every [study] key with its default and doc).

    Returns
    -------
    str
        The TOML text.
    """
    s = StudySection(algorithms=("atc", "proposed"), runs=20, seed=1, msd_at=(100, 399))
    lines = ["[study]"]
    for f in fields(s):
        v = getattr(s, f.name)
        text = json.dumps(list(v) if isinstance(v, tuple) else v)
        lines.append(f"{f.name + ' = ' + text:<36} # {f.metadata['doc']}")
    return EXAMPLE.format(study="\n".join(lines) + "\n")


__all__ = ["Axis", "Dim", "Study", "StudySection", "example", "from_dict", "from_toml", "load_study"]
