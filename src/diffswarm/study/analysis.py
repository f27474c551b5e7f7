"""What a study's numbers say: paired differences (common random numbers) and Pareto fronts.

Run j of every point and algorithm uses the draws of child j of SeedSequence(seed): the same
initial positions, velocities and noise. A difference between two points or two algorithms is
therefore best estimated run by run, d_j = x_j(a) - x_j(b); its standard error comes from the
spread of d_j, which is far smaller than sqrt(se_a^2 + se_b^2) when the runs are positively
correlated.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from ..core.stats import SIGN_CONVENTION, db, paired_difference, paired_z, run_mean, run_se, tiers, told_apart
from ..errors import ConfigError


def difference(ds: xr.Dataset, variable: str, dim: str, a, b) -> xr.Dataset:
    """The paired difference ``variable`` at ``dim = a`` minus at ``dim = b``, run by run:
    ``mean``, ``se`` (standard error of the paired mean), ``n`` (the runs it is taken over),
    ``se_unpaired`` (what independent runs would give) and ``z = mean / se`` (NaN where the SE is
    zero up to rounding). ``ds`` must come from ``open_study(..., runs=True)``.

    The sign is the one convention of diffswarm (:data:`diffswarm.core.stats.SIGN_CONVENTION`,
    also in the result's ``sign_convention`` attribute): the first named (``a``) minus the second
    (``b``), so a negative mean says ``a`` is lower. d_j = x_j(a) - x_j(b) over the n runs where
    both are present; mean = (1/n) sum_j d_j, se = std(d_j) / sqrt(n)
    (:func:`diffswarm.core.stats.paired_difference`).

    Parameters
    ----------
    ds : xarray.Dataset
        A study opened with per-run values (``<variable>_run`` over (..., run)).
    variable : str
        The variable, without the ``_run`` suffix (e.g. ``"msd"``).
    dim : str
        The dimension compared along (an axis of the study, or ``algorithm``).
    a, b
        The two values of ``dim``.

    Returns
    -------
    xarray.Dataset
        ``mean``, ``se``, ``n``, ``se_unpaired`` and ``z`` over the remaining dimensions of the
        variable; attributes ``sign_convention``, ``first`` (a) and ``second`` (b).
    """
    name = f"{variable}_run"
    if name not in ds:
        have = [v[:-4] for v in ds.data_vars if v.endswith("_run")]
        raise ConfigError("variable", f"must be one of {', '.join(have)}, got {variable!r}" if have else
                          "needs the per-run values: open the study with open_study(..., runs=True)")
    if dim not in ds[name].dims:
        raise ConfigError("dim", f"must be one of {', '.join(ds[name].dims)}, got {dim!r}")
    x = ds[name]
    for label, v in (("a", a), ("b", b)):
        if v not in list(x[dim].values):
            raise ConfigError(label, f"must be a value of {dim} ({', '.join(map(str, x[dim].values))}), got {v!r}")
    xa, xb = x.sel({dim: a}, drop=True), x.sel({dim: b}, drop=True)
    xb = xb.transpose(*xa.dims)
    axis = xa.dims.index("run")
    dims = tuple(k for k in xa.dims if k != "run")
    mean, se, n = paired_difference(xa.values, xb.values, axis)
    unpaired = np.sqrt(run_se(xa.values, axis) ** 2 + run_se(xb.values, axis) ** 2)
    z = np.asarray(paired_z(mean, se))  # a zero SE (identical runs) decides nothing: z = NaN
    coords = {k: c for k, c in xa.coords.items() if "run" not in c.dims}
    sign = f"{variable}({dim}={a}) - {variable}({dim}={b}); {SIGN_CONVENTION}"
    return xr.Dataset({"mean": (dims, mean, {"long_name": f"run mean of {variable}({dim}={a}) - {variable}({dim}={b})",
                                             "sign_convention": sign}),
                       "se": (dims, se, {"long_name": "standard error of the paired differences"}),
                       "n": (dims, n, {"long_name": "runs in the paired difference (both values present)"}),
                       "se_unpaired": (dims, unpaired, {"long_name": "standard error if the runs were independent"}),
                       "z": (dims, z, {"long_name": "mean / se"})}, coords=coords,
                      attrs={"sign_convention": SIGN_CONVENTION, "first": str(a), "second": str(b)})


def pareto_front(cost, error) -> np.ndarray:
    """Mask of the points no other point beats on both ``cost`` and ``error`` (lower is better;
    a point with a non-finite value is never on the front).

    Parameters
    ----------
    cost : array_like
        Cost of each point (e.g. messages per iteration); flattened.
    error : array_like
        Error of each point (e.g. steady MSD), the same size.

    Returns
    -------
    numpy.ndarray of bool
        Flat mask, True on the front.
    """
    cost, error = np.asarray(cost, float).ravel(), np.asarray(error, float).ravel()
    ok = np.isfinite(cost) & np.isfinite(error)
    front = np.zeros(cost.shape, bool)
    order = np.lexsort((error, cost))  # by cost, ties by error
    best = np.inf
    for k in order:
        if ok[k] and error[k] < best:
            front[k] = True
            best = error[k]
    return front


# ----------------------------------------------------------------------------------------------
# error against communication: design points of one or more studies, their front, the best scheme
# at a budget and the cost of an imperfect link (common random numbers pair every comparison)


@dataclass(frozen=True)
class DesignPoint:
    """One (scheme, knob setting) of a study in one environment: what it costs and what it reaches.

    Attributes
    ----------
    scheme : str
        The algorithm.
    knob : str
        Its own setting, e.g. ``entries = 2`` (the study dimensions it depends on; "" for none).
    env : tuple
        ((dimension, value), ...): the environment (``study.environment``) it ran in.
    cost : float
        Run mean of the cost (e.g. bits per iteration).
    error : float
        Run mean of the error (e.g. the steady MSD, linear).
    runs : numpy.ndarray
        (R,) the error run by run (run j is child j of SeedSequence(seed) in every study).
    cost_runs : numpy.ndarray
        (R,) the cost run by run.
    source : str
        The study it comes from (its folder or base name).
    """

    scheme: str
    knob: str
    env: tuple
    cost: float
    error: float
    runs: np.ndarray = field(repr=False, compare=False)
    cost_runs: np.ndarray = field(repr=False, compare=False)
    source: str = ""

    @property
    def name(self) -> str:
        """``scheme (knob)``, or the scheme alone."""
        return f"{self.scheme} ({self.knob})" if self.knob else self.scheme

    @property
    def se(self) -> float:
        """The standard error of the run mean ``error`` over the runs."""
        return float(run_se(self.runs, 0))


def _text(v) -> str:
    """A value as a knob's text: a file by its stem (knn_4.npy -> knn_4), a number by %g."""
    if isinstance(v, str):
        return Path(v).stem if ("/" in v or v.endswith((".npy", ".csv"))) else v
    return f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v)


def _dim_axes(ds) -> dict:
    return {d["name"]: [a["path"] for a in d["axes"]] for d in json.loads(ds.attrs["study"])["dims"]}


def relevant(algorithm: str, path: str) -> bool | None:
    """Whether a config field is one of ``algorithm``'s own parameters: ``orders.ORDER.*`` of its
    update order, ``selective.*`` of a selective algorithm, ``stepsize.*`` of a variable step;
    None for any other field (the network's, the environment's: they may matter to every algorithm).

    Parameters
    ----------
    algorithm : str
        A registered algorithm.
    path : str
        A config path.

    Returns
    -------
    bool or None
        True, False, or None (not an algorithm's own parameter).
    """
    from ..algorithms import ALGORITHMS

    a = ALGORITHMS.get(algorithm)
    head, _, rest = path.partition(".")
    if a is None or head not in ("orders", "selective", "stepsize"):
        return None
    if head == "orders":
        return a.order == rest.split(".", 1)[0]
    if head == "selective":
        return bool(a.selective)
    return a.step_size != "fixed"


def _value_text(ds, dim, j, algorithm=None) -> str:
    """'field = value' of study dimension ``dim`` at index ``j``; of a zipped group, the axes that are
    ``algorithm``'s own parameters (:func:`relevant`), else all of them."""
    axes = _dim_axes(ds).get(dim, [dim])
    c = ds[dim]
    if "values" in c.attrs:  # list values kept as an index
        return f"{dim.rsplit('.', 1)[-1]} = {json.loads(c.attrs['values'])[j]}"
    if len(axes) == 1 and axes[0] == dim:
        return f"{dim.rsplit('.', 1)[-1]} = {_text(c.values[j])}"
    own = [p for p in axes if relevant(algorithm, p)] if algorithm is not None else []
    return ", ".join(f"{p.rsplit('.', 1)[-1]} = {_text(ds[p].values[j])}" for p in (own or axes) if p in ds.coords)


def design_points(datasets, error: str = "msd_steady", cost: str = "bits_unicast", pool=()) -> list:
    """The (scheme, knob, environment) points of one or more studies of the same network, seed and
    runs (so that run j is the same draw in all of them: common random numbers).

    A study's dimensions split into its environment (``study.environment``, e.g. the link noise
    and the bits: the world, not a design choice) and the rest, the knobs. Each algorithm gives
    one point per environment and per value of the knob dimensions it depends on; along a
    dimension where its numbers are identical bit for bit it gives one (so the ATC of a partial
    diffusion study is one point, not one per L). Environment dimensions named in ``pool`` are
    treated as knobs (e.g. ``communication.bits``: the quantiser as a design choice). A point
    already given by an earlier study (the same scheme, knob and environment) is kept once.

    Parameters
    ----------
    datasets : sequence of xarray.Dataset
        Studies opened with ``open_study(..., runs=True)``.
    error, cost : str
        The error and the cost variables (lower is better for both).
    pool : sequence of str
        Environment dimensions to treat as knobs.

    Returns
    -------
    list of DesignPoint
        In study, algorithm and grid order.
    """

    datasets = list(datasets)
    if not datasets:
        raise ConfigError("datasets", "needs at least one study")
    first = datasets[0]
    for ds in datasets:
        for v in (error, cost):
            if f"{v}_run" not in ds:
                raise ConfigError("datasets", f"each study needs the per-run values of {v!r}: open it with "
                                  "open_study(..., runs=True) (a study made before the traffic was kept has no bits)")
        for key in ("kind", "seed", "runs"):
            if str(ds.attrs.get(key)) != str(first.attrs.get(key)):
                raise ConfigError("datasets", f"studies of one front must share the {key} (common random numbers): "
                                  f"{ds.attrs.get(key)!r} against {first.attrs.get(key)!r}")
    out, seen = [], set()
    for ds in datasets:
        settings = json.loads(ds.attrs["study"])["settings"]
        env = [e for e in settings.get("environment", []) if e not in pool]
        dims = json.loads(ds.attrs["dims"])
        source = str(ds.attrs.get("source", settings.get("base", "")))
        for a in [str(x) for x in ds.algorithm.values]:
            flat = {d for d in unused(ds, a, (error, cost)) if d not in env}
            knobs = [d for d in dims if d not in env and d not in flat and ds.sizes[d] > 1]
            # a single value names the setting when it is the algorithm's own parameter (criterion = weight)
            fixed = [d for d in dims if ds.sizes[d] == 1 and d not in env
                     and any(relevant(a, p) for p in _dim_axes(ds).get(d, [d]))]
            x = ds[f"{error}_run"].sel(algorithm=a)
            c = ds[f"{cost}_run"].sel(algorithm=a)
            base = {d: 0 for d in dims if d not in env and d not in knobs}
            for ix in itertools.product(*(range(ds.sizes[d]) for d in knobs + env)):
                sel = dict(base, **dict(zip(knobs + env, ix)))
                r = x.isel(sel).values
                rc = c.isel(sel).values
                knob = "; ".join(_value_text(ds, d, sel[d], a) for d in fixed + knobs)
                where = tuple((d, ds[d].values[sel[d]].item()) for d in env)
                key = (a, knob, where)
                if key in seen or np.isnan(r).all():  # given by an earlier study; or not computed yet
                    continue
                seen.add(key)
                out.append(DesignPoint(a, knob, where, float(run_mean(rc, 0)), float(run_mean(r, 0)), r, rc, source))
    return out


def environments_of(points) -> list:
    """The distinct environments of ``points``, in the order they first appear.

    Parameters
    ----------
    points : sequence of DesignPoint
        The points.

    Returns
    -------
    list of tuple
        Each ((dimension, value), ...).
    """
    return list(dict.fromkeys(p.env for p in points))


def front_of(points) -> list:
    """The points on the Pareto front of (cost, error): no other point costs no more and reaches a
    lower error (:func:`pareto_front`; a point with a non-finite cost or error is never on it),
    cheapest first.

    Parameters
    ----------
    points : sequence of DesignPoint
        The points of one environment.

    Returns
    -------
    list of DesignPoint
        The front, by increasing cost.
    """
    points = list(points)
    if not points:
        return []
    mask = pareto_front([p.cost for p in points], [p.error for p in points])
    return sorted((p for p, m in zip(points, mask) if m), key=lambda p: p.cost)


@dataclass(frozen=True)
class Comparison:
    """A paired difference ``first`` - ``second`` of the error, run by run (:data:`SIGN_CONVENTION`).

    Attributes
    ----------
    first, second : DesignPoint
        The two points.
    mean, se : float
        The linear paired difference and its standard error.
    n : int
        The runs paired.
    z : float
        mean / se (NaN when the SE decides nothing).
    apart : bool
        Told apart (:func:`~diffswarm.core.stats.told_apart`: ``|z| > 2``), or one side alone diverged.
    gap_db : float
        10 log10 of the ratio of the run means (negative: first lower).
    """

    first: DesignPoint
    second: DesignPoint
    mean: float
    se: float
    n: int
    z: float
    apart: bool
    gap_db: float


def compare_points(a: DesignPoint, b: DesignPoint) -> Comparison:
    """``a`` - ``b`` paired over the runs (:func:`~diffswarm.core.stats.paired_difference`).

    Parameters
    ----------
    a, b : DesignPoint
        First and second named.

    Returns
    -------
    Comparison
        The difference, its SE, z, whether it is told apart and the dB gap.
    """
    mean, se, n = (float(v) for v in paired_difference(a.runs, b.runs, 0))
    apart = bool(told_apart(mean, se)) or (np.isinf(a.error) != np.isinf(b.error))
    with np.errstate(invalid="ignore", divide="ignore"):
        gap = float(db(a.error) - db(b.error))
    return Comparison(a, b, mean, se, int(n), float(paired_z(mean, se)), apart, gap)


@dataclass(frozen=True)
class Budget:
    """The answer at one budget: each scheme's best point within it, ranked.

    Attributes
    ----------
    budget : float
        The cost allowed (a point is within when its cost is at most this).
    best : list of DesignPoint
        Each scheme's lowest-error point within the budget, lowest first.
    runner_up : Comparison or None
        best[0] - best[1] (None with a single scheme within).
    tied : list of DesignPoint
        The schemes the runs cannot tell from the best (the first tier of
        :func:`~diffswarm.core.stats.tiers`, best[0] included).
    """

    budget: float
    best: list
    runner_up: Comparison | None
    tied: list


def best_at_budget(points, budget: float) -> Budget:
    """Which scheme reaches the lowest error at a cost of at most ``budget``, and by how much.

    Each scheme's candidate is its point of lowest run-mean error within the budget; the schemes
    are ranked by it, and the first is compared with the second by the paired difference over
    common random numbers: when it is not told apart (``|z| <= 2``) the answer is "cannot tell".
    The first tier (:func:`~diffswarm.core.stats.tiers`) lists every scheme the runs cannot tell
    from the best. (Picking each scheme's best point by its sample mean favours it slightly: a
    small winner's bias, well inside the 2 SE margin when the knob values are few.)

    Parameters
    ----------
    points : sequence of DesignPoint
        The points of one environment.
    budget : float
        The cost allowed.

    Returns
    -------
    Budget
        The ranking, the best against the runner-up, and the schemes tied with the best.
    """
    within = [p for p in points if np.isfinite(p.cost) and p.cost <= budget * (1 + 1e-12) and not np.isnan(p.error)]
    per = {}
    for p in within:
        if p.scheme not in per or p.error < per[p.scheme].error:
            per[p.scheme] = p
    best = sorted(per.values(), key=lambda p: p.error)
    if not best:
        return Budget(float(budget), [], None, [])
    runner = compare_points(best[0], best[1]) if len(best) > 1 else None

    def diff(i, j):
        c = compare_points(best[i], best[j])
        return c.mean, c.se

    first = tiers([p.error for p in best], diff)  # a diverged scheme (+inf) is in no tier
    tied = [best[k] for k in first[0]] if first else best[:1]
    return Budget(float(budget), best, runner, tied)


def budgets(points) -> list:
    """The budgets worth asking about: the cost of every point on the front (at each, that point is
    the best by run mean, and the question is whether the runs tell it from the runner-up).

    Parameters
    ----------
    points : sequence of DesignPoint
        The points of one environment.

    Returns
    -------
    list of float
        Increasing costs.
    """
    return sorted({p.cost for p in front_of(points)})


def standing(points, schemes) -> list:
    """Where each point of ``schemes`` stands against the front: on it or not, and its paired
    difference with the best point of any other scheme within its own cost.

    Parameters
    ----------
    points : sequence of DesignPoint
        The points of one environment.
    schemes : sequence of str
        The schemes asked about (e.g. ``selective``, ``proposed``).

    Returns
    -------
    list of tuple
        ``(point, on_front, comparison)``: comparison is point - the best other scheme's point within
        its cost (None when no other scheme costs as little).
    """
    points = list(points)
    front = {id(p) for p in front_of(points)}
    out = []
    for p in points:
        if p.scheme not in schemes:
            continue
        others = [q for q in points if q.scheme != p.scheme]
        b = best_at_budget(others, p.cost)
        out.append((p, id(p) in front, compare_points(p, b.best[0]) if b.best else None))
    return out


def reference_environment(points, reference: dict) -> tuple | None:
    """The environment of ``points`` whose values are ``reference`` (e.g. the perfect link).

    Parameters
    ----------
    points : sequence of DesignPoint
        The points.
    reference : dict
        {dimension: value}.

    Returns
    -------
    tuple or None
        The matching environment, or None.
    """
    for env in environments_of(points):
        if all(reference.get(d, v) == v for d, v in env):
            return env
    return None


def imperfection_cost(points, reference_env) -> list:
    """The cost of each imperfect environment to each (scheme, knob): its error there minus its
    error in ``reference_env`` (the perfect link), paired over the runs.

    Parameters
    ----------
    points : sequence of DesignPoint
        Points of several environments.
    reference_env : tuple
        The reference environment.

    Returns
    -------
    list of Comparison
        One per (scheme, knob, environment other than the reference) found in both.
    """
    ref = {(p.source, p.scheme, p.knob): p for p in points if p.env == reference_env}
    return [compare_points(p, ref[(p.source, p.scheme, p.knob)]) for p in points
            if p.env != reference_env and (p.source, p.scheme, p.knob) in ref]


__all__ = ["Budget", "Comparison", "DesignPoint", "best_at_budget", "budgets", "compare_points", "design_points",
           "difference", "environments_of", "front_of", "imperfection_cost", "pareto_front", "reference_environment",
           "relevant", "standing"]


#: the communication-saving schemes of issue 20 (stages/economical.py), whose studies get a front
COMMUNICATION_SCHEMES = ("partial", "compressed", "doubly-compressed", "reduced", "censored", "single-neighbour")


def unused(ds, algorithm, variables=("msd_steady", "messages")) -> set:
    """Dimensions along which ``algorithm``'s values are identical bit for bit (e.g. the proposed
    algorithm's step-size parameters, for ATC): common random numbers make this exact.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results.
    algorithm : str
        The algorithm.
    variables : sequence of str
        The variables compared.

    Returns
    -------
    set of str
        The study dimensions it does not depend on.
    """
    out = set()
    for d in json.loads(ds.attrs["dims"]):  # the study's dimensions (figures.study_dims)
        if ds.sizes.get(d, 1) < 2:
            continue
        same = True
        for v in variables:
            if v not in ds:
                continue
            x = ds[v].sel(algorithm=algorithm).transpose(d, ...).values
            same &= all(np.array_equal(x[0], x[k], equal_nan=True) for k in range(1, x.shape[0]))
        if same:
            out.add(d)
    return out


def is_communication(ds) -> bool:
    """Does the study ask an error-against-bits question: it keeps the bits per run and runs a
    communication-saving scheme (``COMMUNICATION_SCHEMES``) or sweeps a ``communication.`` field?

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results.

    Returns
    -------
    bool
        True for such a study.
    """
    if "bits_unicast" not in ds:
        return False
    paths = [a["path"] for d in json.loads(ds.attrs["study"])["dims"] for a in d["axes"]]
    return (any(p.startswith("communication.") for p in paths)
            or any(str(a) in COMMUNICATION_SCHEMES for a in ds.algorithm.values))
