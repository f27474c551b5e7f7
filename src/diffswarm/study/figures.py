"""Figures of a study (each function returns a matplotlib Figure; no backend is forced):

- :func:`profile`: a value against one parameter, one line per algorithm, with +-2 SE bars;
- :func:`heatmap`: a value over two parameters, one panel per algorithm, and the paired
  difference of two algorithms (first named minus second named, run by run:
  :data:`diffswarm.core.stats.SIGN_CONVENTION`, stated on the figure) with the cells where the
  runs cannot tell them apart (``|difference| <= 2`` paired SE) hatched, the hatch in the legend;
- :func:`tradeoff`: error against communication over every point and algorithm, with the
  Pareto front (no other point has both fewer messages and a lower error) marked.

Other dimensions of the study are held at the grid value nearest the base scenario's (or as the
caller's ``at`` says), and the title says where. Axes name what they show, with its symbol and
units (:func:`dim_label`, :func:`diffswarm.core.units.variable_label`), never a raw config path;
algorithms are drawn in the colours, markers and names of :mod:`diffswarm.style`, the ones the
animation and the explorer use; legends sit outside the axes.
"""

from __future__ import annotations

import json

import numpy as np
from matplotlib.figure import Figure

from ..core.stats import SPREAD, db, told_apart
from ..core.units import FIELD_UNITS, SYMBOLS, axis_label, display_units, field_name, lookup, variable_label
from ..errors import ConfigError
from ..kinds import KINDS
from ..plots import save
from ..style import label, styles
from .analysis import difference, pareto_front


def _style(ds, a):
    return styles([str(x) for x in ds.algorithm.values])[str(a)]


def _kind(ds) -> str:
    return ds.attrs.get("kind", "mobile")


def _axes_of(ds, dim) -> list:
    """The config paths a study dimension sweeps (one, or a zipped group's)."""
    for d in json.loads(ds.attrs["study"])["dims"]:
        if d["name"] == dim:
            return [a["path"] for a in d["axes"]]
    return [dim]


def _name_symbol_units(ds, path):
    """(long_name, symbol, units) of a swept field: the coordinate's attributes where it has its
    own, else the tables."""
    c = ds.coords.get(path)
    if c is not None and not str(c.attrs.get("long_name", "")).startswith("index along") and "symbol" in c.attrs:
        return c.attrs["long_name"], c.attrs["symbol"], c.attrs.get("units", "")
    long_name, symbol = field_name(path, _kind(ds)) or (path.split(".")[-1], "")
    return long_name, symbol, FIELD_UNITS[_kind(ds)].get(path, "")


def dim_label(ds, dim) -> str:
    """The axis label of a study dimension: 'long name, symbol (units)' (sensing.kappa ->
    ``'sensing noise factor, $\\kappa$'``); a zipped group lists its fields' symbols.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (:func:`diffswarm.study.open_study`).
    dim : str
        A study dimension (its name is the config path, or the zipped group's name).

    Returns
    -------
    str
        The label.
    """
    paths = _axes_of(ds, dim)
    if len(paths) == 1:
        return axis_label(*_name_symbol_units(ds, paths[0]))
    return ", ".join(_short(ds, p) for p in paths) + " (zipped)"


def _short(ds, path) -> str:
    """The symbol of a swept field, or its long name when it has none (a choice)."""
    long_name, symbol, _ = _name_symbol_units(ds, path)
    return symbol or long_name


def _point_text(ds, d, j: int) -> str:
    """'symbol = value' at index ``j`` of study dimension ``d``, for titles."""
    paths = _axes_of(ds, d)
    if "values" in ds[d].attrs:  # list values: an index, the lists as text
        return f"{_short(ds, paths[0])} = {labels(ds, d)[j]}"
    if len(paths) == 1 and paths[0] == d:
        return f"{_short(ds, d)} = {fmt(ds[d].values[j])}"
    return ", ".join(f"{_short(ds, p)} = {fmt(ds[p].values[j])}" for p in paths if p in ds.coords)


def _at_text(ds, at) -> str:
    """'symbol = value, ...' of a selection {dim: value}, for titles."""
    return ", ".join(f"{_short(ds, k)} = {fmt(v)}" for k, v in at.items())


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
        ``(selection, description)``: {dim: value} for ``Dataset.sel`` and its text for a title
        ('symbol = value, ...').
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
        words.append(_point_text(ds, d, int(found[0])) if found.size else f"{_short(ds, d)} = {fmt(sel[d])}")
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
        return db(m), lo, hi, variable_label(variable, _kind(ds), db=True)
    if se is None:
        return m, None, None, variable_label(variable, _kind(ds))
    return m, m - 2 * se, m + 2 * se, variable_label(variable, _kind(ds))


def _name(variable) -> str:
    """What a variable is, in words (for titles)."""
    return SYMBOLS[variable][0] if variable in SYMBOLS else (lookup(variable) or (variable,))[0]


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
    fig = Figure(figsize=(8.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    x = sub[axis].values
    names = labels(ds, axis)
    numeric = np.issubdtype(x.dtype, np.number) and names is None
    xs = x if numeric else np.arange(len(x))
    diverged = []
    ylabel = variable_label(variable, _kind(ds), db=variable.startswith("msd"))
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
                        capsize=3, lw=1.3, ms=8 - 2 * min(k, 2), label=label(a), zorder=3 - k * 0.1)
        else:
            ax.plot(xs, y, color=st["color"], marker=st["marker"], lw=1.3, ms=8 - 2 * min(k, 2), label=label(a))
    if numeric and (_geometric(x) or (len(x) > 2 and np.all(x > 0) and x.max() / x.min() > 20)):
        ax.set_xscale("log")
    if not numeric:
        texts = names or [str(v) for v in x]
        ax.set_xticks(xs, texts, fontsize=8, rotation=_rotation(texts, 60, 20 if names else 0))
        ax.set_xlim(-0.5, len(x) - 0.5)  # half a step of margin: the outer labels stay off the y axis's
    elif len(x) <= 12:
        texts = [fmt(v) for v in x]
        ax.set_xticks(xs, texts, rotation=_rotation(texts, 50 if ax.get_xscale() == "log" else 60))
        ax.minorticks_off()
    if variable in FRACTIONS:
        ax.set_ylim(-0.05, 1.05)
    if diverged:
        top = ax.get_ylim()[1]
        ax.scatter([xv for xv, _ in diverged], [top] * len(diverged), marker="^", s=60, clip_on=False,
                   color=[_style(ds, a)["color"] for _, a in diverged], label="diverged (+inf), marked at the top")
    ax.set_xlabel(dim_label(ds, axis))
    ax.set_ylabel(ylabel)
    paths = _axes_of(ds, axis)
    against = _name_symbol_units(ds, paths[0])[0] if len(paths) == 1 else ", ".join(_short(ds, p) for p in paths)
    ax.set_title(title or (f"{_name(variable)} against {against}"
                           + (f"\n(held at {held})" if held else "")), fontsize=9)
    ax.grid(alpha=0.3)
    ax.plot([], [], " ", label="bars: ±2 SE of the run mean")
    handles, texts = ax.get_legend_handles_labels()
    order = sorted(range(len(texts)), key=lambda k: texts[k].startswith("bars"))  # the algorithms first
    ax.legend([handles[k] for k in order], [texts[k] for k in order], loc="upper left", bbox_to_anchor=(1.02, 1),
              fontsize=8, frameon=False)  # outside the axes: it covers no curve
    return fig


#: a hatched difference at least this large (dB) is flagged: the runs are heavy-tailed
LARGE_DB = 3.0


def heatmap(ds, variable: str, x: str, y: str, *, at=None, algorithms=None, runs: bool | None = None,
            compare=None) -> Figure:
    """``variable`` over dimensions ``x`` and ``y``: a panel per algorithm, and (when ``ds`` has
    per-run values and two or more algorithms) the paired difference of two of them, first named
    minus second named, run by run (:data:`diffswarm.core.stats.SIGN_CONVENTION`; by default the
    second algorithm minus the first, the reference, as the summary compares them), hatched where
    the runs cannot tell them apart (not :func:`~diffswarm.core.stats.told_apart`: ``|difference| <=
    2`` paired SE, unless one side alone diverged), the rule of the summary. The colour
    bar and the legend say which is first; each hatched cell prints its paired z, and when a hatched
    cell's difference is large (at least ``LARGE_DB`` dB, or a quarter of the colour scale) the
    legend says the runs are heavy-tailed there and gives the paired SE.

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
    compare : tuple of str, optional
        ``(first, second)``: the difference drawn is first minus second (default: the second
        algorithm drawn minus the first).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    sel, held = hold(ds, [x, y], at)
    algs = list(algorithms or ds.algorithm.values)
    pair = len(algs) >= 2 and f"{variable}_run" in ds and (runs is None or runs)
    if compare is not None and (len(compare) != 2 or compare[0] == compare[1]
                                or any(c not in list(ds.algorithm.values) for c in compare)):
        raise ConfigError("compare", f"must be two different algorithms of the study ({', '.join(map(str, ds.algorithm.values))}), "
                          f"got {compare!r}")
    first, second = compare if compare is not None else (algs[1], algs[0]) if len(algs) >= 2 else (None, None)
    n = len(algs) + int(pair)
    fig = Figure(figsize=(3.6 * n + 0.8, 4.4 + 0.3 * pair), layout="constrained")
    sub = ds.sel(sel)
    is_db = variable.startswith("msd")
    vals = [sub.sel(algorithm=a)[f"{variable}_db" if is_db else variable].transpose(y, x).values for a in algs]
    finite = np.concatenate([v[np.isfinite(v)] for v in vals]) if any(np.isfinite(v).any() for v in vals) else np.zeros(1)
    vmin, vmax = float(finite.min()), float(finite.max())
    for k, (a, v) in enumerate(zip(algs, vals)):
        ax = fig.add_subplot(1, n, k + 1)
        im = ax.imshow(v, origin="lower", aspect="auto", vmin=vmin, vmax=vmax, cmap="viridis")
        _ticks(ax, ds, sub, x, y)
        ax.set_title(label(a), fontsize=9)
    fig.colorbar(im, ax=fig.axes[: len(algs)], label=variable_label(variable, _kind(ds), db=is_db), shrink=0.9)
    handles = []
    if pair:
        handles = _difference_panel(fig, ds, sub, sel, variable, x, y, first, second, n, is_db)
    fig.suptitle(_name(variable) + (f" (held at {held})" if held else ""), fontsize=9)
    if handles:
        fig.legend(handles=handles, loc="outside lower center", ncols=1, fontsize=8, frameon=False,
                   handlelength=1.6)
    return fig


def _difference_panel(fig, ds, sub, sel, variable, x, y, first, second, n, is_db) -> list:
    """The last panel of :func:`heatmap`: first - second, hatched where the runs cannot tell; returns the
    legend handles (the hatch, the sign convention and, where it applies, the heavy tails)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    d = difference(ds.sel(sel), variable, "algorithm", first, second)
    mean = d["mean"].transpose(y, x).values
    se = d["se"].transpose(y, x).values
    z = d["z"].transpose(y, x).values
    with np.errstate(invalid="ignore", divide="ignore"):
        shown = db(sub.sel(algorithm=first)[variable].transpose(y, x).values) \
            - db(sub.sel(algorithm=second)[variable].transpose(y, x).values) if is_db else mean
    ax = fig.add_subplot(1, n, n)
    ok = np.isfinite(shown)
    lim = float(np.nanmax(np.abs(np.where(ok, shown, np.nan)))) if ok.any() else 1.0
    lim = lim if lim > 0 else 1.0
    im = ax.imshow(shown, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-lim, vmax=lim)
    va, vb = (sub.sel(algorithm=k)[variable].transpose(y, x).values for k in (first, second))
    # the summary's rule: told apart by 2 paired SE, or by one side alone diverging
    weak = ~(told_apart(mean, se) | (np.isinf(va) != np.isinf(vb)))
    small = shown.shape[0] <= 8 and shown.shape[1] <= 8  # room in a cell for its z
    for (j, i) in zip(*np.nonzero(weak)):
        ax.add_patch(_hatch(i, j))
        if small:
            why = "SE = 0" if se[j, i] == 0 else ("both diverged" if np.isinf(va[j, i]) and np.isinf(vb[j, i]) else "no SE")
            ax.text(i, j, f"z = {z[j, i]:.1f}" if np.isfinite(z[j, i]) else why, ha="center", va="center",
                    fontsize=7, color="k", bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.8))
    _ticks(ax, ds, sub, x, y)
    a, b = label(first), label(second)
    ax.set_title(f"paired difference\n{a} − {b}", fontsize=8)
    units = "dB" if is_db else (lookup(variable, _kind(ds)) or ("", ""))[1]
    fig.colorbar(im, ax=ax, label=f"{a}\n− {b}" + (f" ({display_units(units)})" if units and units != "1" else ""), shrink=0.9)
    handles = [Line2D([], [], ls="none", label=f"difference = {a} − {b}, run by run; negative: {a} is lower "
                      f"({'in dB: 10 log10 of the ratio of the run means' if is_db else 'the run mean of the differences'})"),
               Patch(facecolor="white", edgecolor="0.3", hatch="///",
                     label=f"hatched: cannot tell, |difference| ≤ {SPREAD:g} paired SE (|paired z| ≤ {SPREAD:g}, from the "
                           "run-by-run differences)" + ("; each prints its z" if small and weak.any() else ""))]
    big = weak & ok & (np.abs(shown) >= (LARGE_DB if is_db else lim / 4))
    if big.any():
        j, i = np.unravel_index(int(np.argmax(np.where(big, np.abs(shown), -1))), shown.shape)
        lin = (lookup(variable, _kind(ds)) or ("", ""))[1]
        unit = f" {display_units(lin)}" if lin and lin != "1" else ""
        where = f"{_short(ds, x)} = {_tick_text(sub[x].values[i])}, {_short(ds, y)} = {_tick_text(sub[y].values[j])}"
        bound = f"{LARGE_DB:g} dB" if is_db else f"{lim / 4:.3g}"
        handles.append(Line2D([], [], ls="none", label=(
            f"{int(big.sum())} hatched cell(s) with a large difference (|·| ≥ {bound}) that the runs cannot tell: the "
            "run-by-run differences spread widely (as when a few heavy-tailed runs carry the mean), so the paired SE is large too;\n"
            f"largest at {where}: {shown[j, i]:+.3g}{' dB' if is_db else ''}, run-mean difference "
            f"{mean[j, i]:.3g}{unit} with paired SE {se[j, i]:.3g}{unit}")))
    return handles


def _hatch(i, j):
    from matplotlib.patches import Rectangle

    return Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, hatch="///", edgecolor="0.3", lw=0)


def _tick_text(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float, np.number)) else str(v)


def _rotation(texts, room: int, default: float = 0) -> float:
    """Upright tick labels when they fit (``room``: characters across the axis, gaps included),
    else vertical, so that neighbouring labels never overlap."""
    return default if sum(len(t) + 2 for t in texts) <= room else 90


def _ticks(ax, ds, sub, x, y):
    for d, set_ticks, set_label in ((x, ax.set_xticks, ax.set_xlabel), (y, ax.set_yticks, ax.set_ylabel)):
        names = labels(ds, d)
        vals = sub[d].values
        texts = names if names is not None else [_tick_text(v) for v in vals]
        set_ticks(range(len(vals)), texts, fontsize=8, rotation=_rotation(texts, 36) if d == x else 0)
        set_label(_wrap(dim_label(ds, d), 42), fontsize=8)


def _wrap(text: str, width: int) -> str:
    """``text`` broken at its ', ' into lines of about ``width`` characters (never inside a
    $...$ symbol), for the axes of a small panel."""
    lines = [""]
    for part in text.split(", "):
        if lines[-1] and len(lines[-1]) + len(part) + 2 > width:
            lines[-1] += ","
            lines.append(part)
        else:
            lines[-1] = f"{lines[-1]}, {part}" if lines[-1] else part
    return "\n".join(lines)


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
    full = ds
    if at:
        ds = ds.sel(at)
    fig = Figure(figsize=(8.6, 4.8), layout="constrained")
    ax = fig.add_subplot()
    is_db = error.startswith("msd")
    allc, alle, who = [], [], []
    for a in algs:
        c = ds[cost].sel(algorithm=a).values.ravel()
        e = ds[error].sel(algorithm=a).values.ravel()
        e = db(e) if is_db else e
        st = _style(full, a)
        ax.scatter(c, e, s=18, marker=st["marker"], color=st["color"], alpha=0.55, label=label(a), lw=0.8)
        allc.append(c)
        alle.append(e)
        who += [a] * c.size
    c, e = np.concatenate(allc), np.concatenate(alle)
    front = pareto_front(c, e)
    hidden = int((~(np.isfinite(c) & np.isfinite(e))).sum())
    order = np.argsort(c[front])
    ax.step(c[front][order], e[front][order], where="post", color="k", lw=1.2, label="Pareto front (all algorithms)")
    on = np.flatnonzero(front)
    ax.scatter(c[on], e[on], s=70, facecolors="none", edgecolors=[_style(full, who[k])["color"] for k in on], lw=1.4,
               label="on the front (ringed in its algorithm's colour)")
    ax.set_xlabel(variable_label(cost, _kind(full)))
    ax.set_ylabel(variable_label(error, _kind(full), db=is_db))
    shares = {a: int(sum(1 for k in on if who[k] == a)) for a in algs}
    ax.set_title(f"{_name(error)} against {_name(cost)}" + (f" at {_at_text(full, at)}" if at else "")
                 + f": {int(front.sum())} points on the front\n("
                 + ", ".join(f"{label(a)} {n}" for a, n in shares.items()) + ")", fontsize=9)
    if hidden:
        ax.text(0.99, 0.01, f"{hidden} point(s) not shown: diverged or undefined", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8, color="0.3")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1), fontsize=8, frameon=False)  # outside: it covers no point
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
    from .analysis import is_communication

    if is_communication(ds) and "bits_unicast_run" in ds:  # error against bits (issue 20), per environment
        from .analysis import design_points

        for cost in ("bits_unicast", "bits_broadcast"):
            figs[f"fig_front_{cost}"] = fronts(design_points([ds], cost=cost), kind=ds.attrs["kind"], cost=cost,
                                               title=f"steady MSD against {_name(cost)}: each scheme over its knob")
    if mobile:
        for at in environments(ds):
            name = "fig_tradeoff" + "".join(f"_{_safe(k)}_{v:g}" if isinstance(v, (int, float, np.number)) else f"_{_safe(k)}_{v}"
                                            for k, v in at.items())
            figs[name] = tradeoff(ds, at=at)
    return [p for name, fig in figs.items() for p in save(fig, out / name, formats, dpi)]


def _safe(name: str) -> str:
    return name.replace(".", "_")


# ----------------------------------------------------------------------------------------------
# error against bits (issue 20): the fronts of design points


def env_text(env) -> str:
    """'field = value, ...' of an environment ((dimension, value), ...); 64-bit floats for bits = 0.

    Parameters
    ----------
    env : tuple
        ((dimension, value), ...).

    Returns
    -------
    str
        The text ('the base' for none).
    """
    if not env:
        return "the base"
    out = []
    for d, v in env:
        short = d.rsplit(".", 1)[-1]
        out.append(f"{short} = {fmt(v)}" + (" (64-bit floats)" if d == "communication.bits" and v == 0 else ""))
    return ", ".join(out)


_env_title = env_text


def shares(front, width: int = 56) -> str:
    """'scheme n, ...' of the points on a front, broken into lines of about ``width`` characters.

    Parameters
    ----------
    front : sequence of DesignPoint
        The front's points.
    width : int
        Characters per line.

    Returns
    -------
    str
        The text.
    """
    return _wrap(", ".join(f"{a} {sum(1 for p in front if p.scheme == a)}" for a in dict.fromkeys(p.scheme for p in front)),
                 width)


def front_panel(ax, points, *, colors=None, annotate: bool = True, zero_at=None, lines: bool = True, span=None) -> None:
    """Draw one environment's points on ``ax``: each scheme's knob curve (its points joined by
    increasing cost) with ±2 SE bars in dB, and the Pareto front as a black step through its points,
    ringed. The cost axis is logarithmic; points that cost nothing (0 bits, e.g. the
    non-cooperative estimate) sit at ``zero_at`` on it, the tick labelled 0.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The panel.
    points : sequence of DesignPoint
        :func:`diffswarm.study.analysis.design_points` of one environment.
    colors : dict, optional
        {scheme: {"color", "marker"}} (default :func:`diffswarm.style.styles`).
    annotate : bool
        Write each front point's knob beside it.
    zero_at : float, optional
        Where 0 bits is drawn (default a third of the cheapest positive cost).
    lines : bool
        Join each scheme's points (False: markers only, e.g. when knobs of two kinds are pooled).
    span : tuple, optional
        (cheapest, dearest) positive cost the axis must show (default: these points').
    """
    from .analysis import front_of

    points = [p for p in points if np.isfinite(p.cost)]
    schemes = list(dict.fromkeys(p.scheme for p in points))
    colors = colors or styles(schemes)
    positive = [p.cost for p in points if p.cost > 0]
    zero = zero_at if zero_at is not None else (min(positive) / 3 if positive else 1.0)

    def x(c):
        return c if c > 0 else zero

    for a in schemes:
        mine = sorted((p for p in points if p.scheme == a), key=lambda p: p.cost)
        xs = np.array([x(p.cost) for p in mine])
        m = np.array([p.error for p in mine])
        se = np.array([p.se for p in mine])
        y = db(m)
        ok = np.isfinite(y)
        with np.errstate(invalid="ignore", divide="ignore"):
            lo = np.where(m - 2 * se > 0, y - db(np.maximum(m - 2 * se, 1e-300)), 0.0)
            hi = db(m + 2 * se) - y
        err = np.array([np.where(np.isfinite(lo), lo, 0), np.where(np.isfinite(hi), hi, 0)])
        st = colors[a]
        ax.errorbar(xs[ok], y[ok], yerr=err[:, ok], color=st["color"], marker=st["marker"], ms=6, lw=1.1 if lines else 0,
                    elinewidth=1.1, capsize=2, label=label(a), alpha=0.85)
    front = [p for p in front_of(points) if np.isfinite(p.error)]
    if front:
        fx = np.array([x(p.cost) for p in front])
        fy = db(np.array([p.error for p in front]))
        ax.step(fx, fy, where="post", color="k", lw=1.3, zorder=4)
        ax.scatter(fx, fy, s=110, facecolors="none", edgecolors="k", lw=1.3, zorder=5)
        if annotate:
            for p, xv, yv in zip(front, fx, fy):
                if p.knob:
                    ax.annotate(p.knob.replace("; ", "\n"), (xv, yv), xytext=(4, -10), textcoords="offset points",
                                fontsize=6.5, color=colors[p.scheme]["color"])
    ax.set_xscale("log")
    _bits_ticks(ax, zero if any(p.cost == 0 for p in points) else None, list(span) if span else positive)
    ax.grid(alpha=0.3)


def _bits_ticks(ax, zero, positive) -> None:
    """Decade ticks of a log cost axis, and 0 at ``zero`` (left of a dotted break) when drawn."""
    from matplotlib.ticker import NullFormatter

    lo = zero / 2 if zero is not None else (min(positive) / 2 if positive else 0.5)
    hi = max(positive) * 2 if positive else lo * 20
    ax.set_xlim(lo, hi)
    first = zero * 1.8 if zero is not None else lo
    decades = np.arange(np.ceil(np.log10(first)), np.floor(np.log10(hi)) + 1)
    ticks = [10.0 ** k for k in decades]
    texts = [f"$10^{{{int(k)}}}$" for k in decades]
    if zero is not None:
        ax.axvline(first, color="0.6", lw=0.8, ls=":")  # the break between 0 and the log axis
        ticks, texts = [zero] + ticks, ["0"] + texts
    ax.set_xticks(ticks, texts)
    if hi / first < 300:  # under about two decades: the 2 and 5 between them labelled too
        from matplotlib.ticker import FixedLocator

        subs = [m * 10.0 ** k for k in range(int(np.floor(np.log10(first))), int(np.ceil(np.log10(hi))) + 1) for m in (2, 5)]
        subs = [v for v in subs if first < v < hi]
        ax.xaxis.set_minor_locator(FixedLocator(subs))
        ax.set_xticks(subs, [f"{v:.0f}" if v < 1e4 else f"{v / 1e3:.0f}k" for v in subs], minor=True, fontsize=7)
    else:
        ax.xaxis.set_minor_formatter(NullFormatter())


def fronts(points, envs=None, *, kind: str = "static", cost: str = "bits_unicast", ncols: int = 3,
           title: str = "", lines: bool = True) -> Figure:
    """The error-against-bits fronts of several environments, one panel each (shared axes): each
    scheme's knob curve, the Pareto front (black step, ringed points, each labelled with its knob).

    Parameters
    ----------
    points : sequence of DesignPoint
        :func:`diffswarm.study.analysis.design_points`.
    envs : sequence of tuple, optional
        The environments drawn, in order (default all of the points').
    kind : str
        The network kind (axis labels).
    cost : str
        The cost variable (x axis).
    ncols : int
        Panels per row.
    title : str
        The figure's title.
    lines : bool
        Join each scheme's points (:func:`front_panel`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from .analysis import environments_of, front_of

    points = list(points)
    envs = list(envs) if envs is not None else environments_of(points)
    n = max(1, len(envs))
    ncols = min(ncols, n)
    nrows = -(-n // ncols)
    fig = Figure(figsize=(4.6 * ncols, 3.6 * nrows + 1.4), layout="constrained")
    colors = styles(list(dict.fromkeys(p.scheme for p in points)))
    axes = fig.subplots(nrows, ncols, sharex="col", sharey=True, squeeze=False)
    for k, env in enumerate(envs):
        ax = axes.flat[k]
        sub = [p for p in points if p.env == env]
        column = {e for j, e in enumerate(envs) if j % ncols == k % ncols}  # one cost axis per column
        positive = [p.cost for p in points if p.env in column and np.isfinite(p.cost) and p.cost > 0]
        zero = min(positive) / 3 if positive else 1.0
        front_panel(ax, sub, colors=colors, zero_at=zero, lines=lines,
                    span=(min(positive), max(positive)) if positive else None)
        on = front_of(sub)
        ax.set_title(_env_title(env) + f"\nfront: {shares(on)}", fontsize=8)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(variable_label(cost, kind))
    for ax in axes[:, 0]:
        ax.set_ylabel(variable_label("msd_steady", kind, db=True))
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=colors[a]["color"], marker=colors[a]["marker"], label=label(a)) for a in colors]
    handles += [Line2D([], [], color="k", lw=1.3, marker="o", mfc="none", ms=9,
                       label="Pareto front (ringed: on it; label: its knob)"),
                Line2D([], [], ls="none", label="bars: ±2 SE of the run mean")]
    fig.legend(handles=handles, loc="outside lower center", ncols=min(3, max(1, ncols)), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def cost_map(comparisons, *, title: str = "") -> Figure:
    """What each imperfect environment costs each (scheme, knob): the dB difference of its steady MSD
    against the reference environment (paired over the runs), hatched where the runs cannot tell
    (``|z| <= 2``).

    Parameters
    ----------
    comparisons : sequence of Comparison
        :func:`diffswarm.study.analysis.imperfection_cost`.
    title : str
        The figure's title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.patches import Patch

    rows = list(dict.fromkeys((c.first.scheme, c.first.knob) for c in comparisons))
    cols = list(dict.fromkeys(c.first.env for c in comparisons))
    v = np.full((len(rows), len(cols)), np.nan)
    weak = np.zeros(v.shape, bool)
    for c in comparisons:
        i, j = rows.index((c.first.scheme, c.first.knob)), cols.index(c.first.env)
        v[i, j], weak[i, j] = c.gap_db, not c.apart
    fig = Figure(figsize=(2.0 + 1.25 * len(cols), 1.6 + 0.26 * len(rows)), layout="constrained")
    ax = fig.add_subplot()
    finite = np.abs(v[np.isfinite(v)])
    lim = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    im = ax.imshow(v, aspect="auto", cmap="RdBu_r", vmin=-lim, vmax=lim)
    for i, j in zip(*np.nonzero(weak)):
        ax.add_patch(_hatch(j, i))
    for i, j in zip(*np.nonzero(np.isfinite(v))):
        ax.text(j, i, f"{v[i, j]:+.1f}", ha="center", va="center", fontsize=6.5)
    ax.set_yticks(range(len(rows)), [f"{a} ({k})" if k else a for a, k in rows], fontsize=7)
    ax.set_xticks(range(len(cols)), [_env_title(e).replace(", ", "\n") for e in cols], fontsize=7)
    fig.colorbar(im, ax=ax, label="steady MSD there − on the perfect link (dB)", shrink=0.8)
    fig.legend(handles=[Patch(facecolor="white", edgecolor="0.3", hatch="///",
                              label="hatched: cannot tell (|paired z| ≤ 2 over the runs)")],
               loc="outside lower center", fontsize=8, frameon=False)
    if title:
        ax.set_title(title, fontsize=9)
    return fig


__all__ = ["cost_map", "dim_label", "environment", "environments", "front_panel", "fronts", "heatmap", "hold", "profile",
           "shares", "tradeoff", "write_figures"]
