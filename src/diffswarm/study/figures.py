"""Figures of a study (each function returns a matplotlib Figure; no backend is forced):

- :func:`profile`: a value against one parameter, one line per algorithm, with +-2 SE bars;
- :func:`heatmap`: a value over two parameters, one panel per algorithm, and the paired
  difference of two algorithms with the cells where it is not significant (|z| < 2) hatched;
- :func:`tradeoff`: error against communication over every point and algorithm, with the
  Pareto front (no other point has both fewer messages and a lower error) marked.

Other dimensions of the study are held at the grid value nearest the base scenario's (or as the
caller's ``at`` says), and the title says where.
"""

from __future__ import annotations

import json

import numpy as np
from matplotlib.figure import Figure

from ..core.stats import db
from .analysis import difference, pareto_front
from ..kinds import KINDS

_MARKERS = ("*", "o", "^", "s", "x", "D", "v", "P", "<", ">")


def _style(ds, a):
    from ..plots import _STYLE

    j = list(ds.algorithm.values).index(a)
    return _STYLE.get(a, dict(color=f"C{j}", marker=_MARKERS[j % len(_MARKERS)]))


def _label(a):
    from ..plots import _label as label

    return label(a)


def study_dims(ds) -> list:
    """The names of the study's dimensions (its axes and zipped groups), in the study file's order.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).

    Returns
    -------
    list of str
        The dimension names.
    """
    return json.loads(ds.attrs["dims"])


def _base_value(ds, dim):
    study = json.loads(ds.attrs["study"])
    sec, _, key = dim.partition(".")
    return study["base"].get(sec, {}).get(key)


def hold(ds, keep, at=None):
    """(selection, description): every study dimension not in ``keep`` at ``at[dim]`` or at the
    grid value nearest the base scenario's.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    keep : sequence of str
        The dimensions left free.
    at : dict, optional
        {dim: value} for held dimensions.

    Returns
    -------
    tuple
        ``(selection, description)``: {dim: value} for ``Dataset.sel`` and its text for a title.
    """
    at = dict(at or {})
    sel, words = {}, []
    for d in study_dims(ds):
        if d in keep:
            continue
        coord = ds[d].values
        if d in at:
            sel[d] = at[d]
        else:
            base = _base_value(ds, d)
            try:
                sel[d] = coord[int(np.argmin(np.abs(coord.astype(float) - float(base))))]
            except (TypeError, ValueError):
                sel[d] = coord[0]
        found = np.flatnonzero(coord == sel[d])
        words.append(point_label(ds, d, int(found[0])) if found.size else f"{d} = {fmt(sel[d])}")
    return sel, ", ".join(words)


def point_label(ds, d, j: int) -> str:
    """'dim = value' at index ``j`` of study dimension ``d``; a zipped group names its axes.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    d : str
        A study dimension.
    j : int
        Index along it.

    Returns
    -------
    str
        The label.
    """
    names = labels(ds, d)
    if names is None:
        return f"{d} = {fmt(ds[d].values[j])}"
    return names[j] if "values" not in ds[d].attrs else f"{d} = {names[j]}"


def _values(ds, variable):
    """(values to plot, lower, upper, axis label): the MSD in dB with its +-2 SE bar in dB (the
    lower end is open where mean - 2 SE <= 0), other values as they are."""
    m, se = ds[variable].values, ds[f"{variable}_se"].values if f"{variable}_se" in ds else None
    if variable.startswith("msd"):
        lo = np.where(m - 2 * se > 0, db(np.maximum(m - 2 * se, 1e-300)), -np.inf) if se is not None else None
        hi = db(m + 2 * se) if se is not None else None
        return db(m), lo, hi, f"{variable} (dB)"
    if se is None:
        return m, None, None, variable
    return m, m - 2 * se, m + 2 * se, variable


def labels(ds, dim) -> list | None:
    """Tick labels of a dimension whose coordinate is an index (a zipped group, or list values):
    each axis's value at that index; None for a dimension with plain values.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    dim : str
        A study dimension.

    Returns
    -------
    list of str or None
        One label per index.
    """
    c = ds[dim]
    if not str(c.attrs.get("long_name", "")).startswith("index along"):
        return None
    if "values" in c.attrs:
        return [json.dumps(v) for v in json.loads(c.attrs["values"])]
    dims = {d["name"]: [a["path"] for a in d["axes"]] for d in json.loads(ds.attrs["study"])["dims"]}
    parts = [k for k in dims.get(dim, []) if k in ds.coords]  # in the study file's order
    return [", ".join(f"{k.split('.')[-1]} = {fmt(ds[k].values[j])}" for k in parts) for j in range(ds.sizes[dim])]


def fmt(v):
    """A value as text: ``%g`` for numbers, ``str`` otherwise.

    Parameters
    ----------
    v : object
        The value.

    Returns
    -------
    str
        Its text.
    """
    return f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v)


def _geometric(x) -> bool:
    """Values spaced evenly on a log scale (a logspace axis)."""
    x = np.asarray(x, float)
    if x.size < 3 or np.any(x <= 0):
        return False
    r = np.diff(np.log(x))
    return bool(np.allclose(r, r[0], rtol=1e-6) and abs(r[0]) > 0.2)


FRACTIONS = ("captured", "diverged")


def profile(ds, variable: str, axis: str, *, at=None, algorithms=None, title: str | None = None) -> Figure:
    """``variable`` (e.g. msd_steady, captured, messages) against study dimension ``axis``; a point
    whose value is +inf (diverged) is marked at the top of the panel.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    variable : str
        The variable (with ``<variable>_se`` for the bars; MSD in dB).
    axis : str
        The study dimension on the x axis.
    at : dict, optional
        {dim: value} for the held dimensions (default: nearest the base scenario).
    algorithms : sequence of str, optional
        The algorithms drawn (default all).
    title : str, optional
        The title (default: the variable and where the others are held).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    sel, held = hold(ds, [axis], at)
    sub = ds.sel(sel)
    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.add_subplot()
    x = sub[axis].values
    names = labels(ds, axis)
    numeric = np.issubdtype(x.dtype, np.number) and names is None
    xs = x if numeric else np.arange(len(x))
    diverged = []
    for k, a in enumerate(algorithms or list(ds.algorithm.values)):
        one = sub.sel(algorithm=a)
        y, lo, hi, ylabel = _values(one, variable)
        diverged += [(xs[j], a) for j in np.flatnonzero(np.isposinf(y))]
        st = _style(ds, a)
        if lo is not None:
            floor = np.nanmin(np.where(np.isfinite(lo), lo, np.nan)) if np.isfinite(lo).any() else np.nanmin(y)
            lo_plot = np.where(np.isfinite(lo), lo, floor)
            err = np.array([y - lo_plot, hi - y])
            ax.errorbar(xs, y, yerr=np.where(np.isfinite(err), err, 0), color=st["color"], marker=st["marker"],
                        capsize=3, lw=1.3, ms=8 - 2 * min(k, 2), label=_label(a), zorder=3 - k * 0.1)
        else:
            ax.plot(xs, y, color=st["color"], marker=st["marker"], lw=1.3, ms=8 - 2 * min(k, 2), label=_label(a))
    if numeric and (_geometric(x) or (len(x) > 2 and np.all(x > 0) and x.max() / x.min() > 20)):
        ax.set_xscale("log")
    if not numeric:
        ax.set_xticks(xs, names or [str(v) for v in x], fontsize=8, rotation=20 if names else 0)
    elif len(x) <= 12:
        ax.set_xticks(xs, [fmt(v) for v in x])
        ax.minorticks_off()
    if variable in FRACTIONS:
        ax.set_ylim(-0.05, 1.05)
    if diverged:
        top = ax.get_ylim()[1]
        for xv, a in diverged:
            ax.plot([xv], [top], marker="^", ms=9, color=_style(ds, a)["color"], clip_on=False, ls="none")
        ax.plot([], [], "^", color="0.3", label="diverged (+inf), marked at the top")
    ax.set_xlabel(axis)
    ax.set_ylabel(ylabel)
    ax.set_title(title or (f"{variable} against {axis}" + (f"\n({held})" if held else "")), fontsize=9)
    ax.grid(alpha=0.3)
    ax.plot([], [], " ", label="bars: ±2 SE of the run mean")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def heatmap(ds, variable: str, x: str, y: str, *, at=None, algorithms=None, runs: bool | None = None) -> Figure:
    """``variable`` over dimensions ``x`` and ``y``: a panel per algorithm, and (when ``ds`` has
    per-run values and two or more algorithms) the paired difference of the second minus the
    first, hatched where |z| < 2.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    variable : str
        The variable (``<variable>_db`` is drawn for the MSD).
    x, y : str
        The study dimensions on the axes.
    at : dict, optional
        {dim: value} for the other dimensions.
    algorithms : sequence of str, optional
        The algorithms drawn (default all).
    runs : bool, optional
        Draw the paired-difference panel (default: when per-run values exist).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    sel, held = hold(ds, [x, y], at)
    algs = list(algorithms or ds.algorithm.values)
    pair = len(algs) >= 2 and f"{variable}_run" in ds and (runs is None or runs)
    n = len(algs) + int(pair)
    fig = Figure(figsize=(3.6 * n + 0.6, 3.8), layout="constrained")
    sub = ds.sel(sel)
    is_db = variable.startswith("msd")
    vals = [sub.sel(algorithm=a)[f"{variable}_db" if is_db else variable].transpose(y, x).values for a in algs]
    finite = np.concatenate([v[np.isfinite(v)] for v in vals]) if any(np.isfinite(v).any() for v in vals) else np.zeros(1)
    vmin, vmax = float(finite.min()), float(finite.max())
    for k, (a, v) in enumerate(zip(algs, vals)):
        ax = fig.add_subplot(1, n, k + 1)
        im = ax.imshow(v, origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis")
        _ticks(ax, sub, x, y)
        ax.set_title(_label(a), fontsize=9)
    fig.colorbar(im, ax=fig.axes[: len(algs)], label=f"{variable}{' (dB)' if is_db else ''}", shrink=0.9)
    if pair:
        d = difference(ds.sel(sel), f"{variable}", "algorithm", algs[1], algs[0])
        mean = d["mean"].transpose(y, x).values
        shown = db(sub.sel(algorithm=algs[1])[variable].transpose(y, x).values) - db(sub.sel(algorithm=algs[0])[variable].transpose(y, x).values) \
            if is_db else mean
        ax = fig.add_subplot(1, n, n)
        lim = float(np.nanmax(np.abs(np.where(np.isfinite(shown), shown, np.nan)))) if np.isfinite(shown).any() else 1.0
        im2 = ax.imshow(shown, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-lim, vmax=lim)
        weak = ~(np.abs(d["z"].transpose(y, x).values) >= 2)
        for (j, i) in zip(*np.nonzero(weak)):
            ax.add_patch(_hatch(i, j))
        _ticks(ax, sub, x, y)
        ax.set_title(f"{_label(algs[1])} − {_label(algs[0])}\n(hatched: |paired z| < 2)", fontsize=8)
        fig.colorbar(im2, ax=ax, label=f"difference{' (dB)' if is_db else ''}", shrink=0.9)
    fig.suptitle(f"{variable}" + (f" ({held})" if held else ""), fontsize=9)
    return fig


def _hatch(i, j):
    from matplotlib.patches import Rectangle

    return Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, hatch="///", edgecolor="0.3", lw=0)


def _ticks(ax, sub, x, y):
    xv, yv = sub[x].values, sub[y].values
    ax.set_xticks(range(len(xv)), [f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v) for v in xv], fontsize=8)
    ax.set_yticks(range(len(yv)), [f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v) for v in yv], fontsize=8)
    ax.set_xlabel(x, fontsize=8)
    ax.set_ylabel(y, fontsize=8)


def environment(ds) -> list:
    """The study's environment dimensions (``study.environment``): trade-offs are drawn per value.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).

    Returns
    -------
    list of str
        The environment dimensions.
    """
    return list(json.loads(ds.attrs["study"])["settings"].get("environment", []))


def environments(ds) -> list:
    """[{dim: value}] over the environment dimensions' grid ([{}] when there are none).

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).

    Returns
    -------
    list of dict
        Every combination of the environment dimensions' values.
    """
    import itertools

    env = environment(ds)
    return [dict(zip(env, vals)) for vals in itertools.product(*(ds[e].values for e in env))]


def describe_at(at) -> str:
    """'dim = value, ...' of a selection {dim: value}.

    Parameters
    ----------
    at : dict
        {dim: value}.

    Returns
    -------
    str
        The text.
    """
    return ", ".join(f"{k} = {fmt(v)}" for k, v in at.items())


def tradeoff(ds, error: str = "msd_steady", cost: str = "messages", *, at=None, algorithms=None) -> Figure:
    """``error`` (dB for the MSD) against ``cost`` over every point and algorithm (with ``at``
    {dim: value}: those with these values only, e.g. one noise level), with the Pareto front of
    all of them (lower is better on both axes) as a line through its points.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    error : str
        The error variable (y axis).
    cost : str
        The cost variable (x axis).
    at : dict, optional
        {dim: value} restricting the points.
    algorithms : sequence of str, optional
        The algorithms drawn (default all).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    algs = list(algorithms or ds.algorithm.values)
    if at:
        ds = ds.sel(at)
    fig = Figure(figsize=(6.4, 4.6))
    ax = fig.add_subplot()
    is_db = error.startswith("msd")
    allc, alle, who = [], [], []
    for a in algs:
        c = ds[cost].sel(algorithm=a).values.ravel()
        e = ds[error].sel(algorithm=a).values.ravel()
        e = db(e) if is_db else e
        st = _style(ds, a)
        ax.scatter(c, e, s=18, marker=st["marker"], color=st["color"], alpha=0.55, label=_label(a), lw=0.8)
        allc.append(c)
        alle.append(e)
        who += [a] * c.size
    c, e = np.concatenate(allc), np.concatenate(alle)
    front = pareto_front(c, e)
    hidden = int((~(np.isfinite(c) & np.isfinite(e))).sum())
    order = np.argsort(c[front])
    ax.step(c[front][order], e[front][order], where="post", color="k", lw=1.2, label="Pareto front (all algorithms)")
    for k in np.flatnonzero(front):
        ax.scatter(c[k], e[k], s=70, facecolors="none", edgecolors=_style(ds, who[k])["color"], lw=1.4)
    ax.set_xlabel(f"{cost} (scalars sent per iteration)" if cost == "messages" else cost)
    ax.set_ylabel(f"{error} (dB)" if is_db else error)
    shares = {a: int(sum(1 for k in np.flatnonzero(front) if who[k] == a)) for a in algs}
    ax.set_title(f"{error} against {cost}" + (f" at {describe_at(at)}" if at else "") + f": {int(front.sum())} points on the front\n("
                 + ", ".join(f"{_label(a)} {n}" for a, n in shares.items()) + ")", fontsize=9)
    if hidden:
        ax.text(0.99, 0.01, f"{hidden} point(s) not shown: diverged or undefined", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8, color="0.3")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def write_figures(ds, out, formats=("png",), dpi: int = 120) -> list:
    """The standard figures of a study into folder ``out``: a profile of the steady MSD (and, for a
    mobile study, of the fraction of runs that capture and of the messages) against every
    dimension, a heat map when there are two (or over ``study.heatmap``), and the trade-off for a mobile study (one per value
    of the environment dimensions). Returns the paths written.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    out : str or pathlib.Path
        The folder of the files.
    formats : sequence of str
        File formats.
    dpi : int
        Resolution in dots per inch.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from pathlib import Path

    out = Path(out)
    dims = [d for d in study_dims(ds) if ds.sizes[d] > 1]
    figs = {}
    mobile = KINDS[ds.attrs["kind"]].has_capture  # a pursued target: capture, messages and the trade-off
    for d in dims:
        figs[f"fig_msd_steady_vs_{_safe(d)}"] = profile(ds, "msd_steady", d)
        if mobile:
            figs[f"fig_captured_vs_{_safe(d)}"] = profile(ds, "captured", d)
            figs[f"fig_messages_vs_{_safe(d)}"] = profile(ds, "messages", d)
    pair = json.loads(ds.attrs["study"])["settings"].get("heatmap") or (dims if len(dims) == 2 else [])
    if pair:
        figs[f"fig_heatmap_{_safe(pair[0])}_{_safe(pair[1])}"] = heatmap(ds, "msd_steady", pair[0], pair[1])
    if mobile:
        for at in environments(ds):
            name = "fig_tradeoff" + "".join(f"_{_safe(k)}_{v:g}" if isinstance(v, (int, float, np.number)) else f"_{_safe(k)}_{v}"
                                            for k, v in at.items())
            figs[name] = tradeoff(ds, at=at)
    paths = []
    for name, fig in figs.items():
        for fmt in formats:
            p = out / f"{name}.{fmt}"
            fig.savefig(p, dpi=dpi)
            paths.append(p)
    return paths


def _safe(name: str) -> str:
    return name.replace(".", "_")


__all__ = ["environment", "environments", "heatmap", "hold", "profile", "tradeoff", "write_figures"]
