"""Figures drawn from results Datasets: the seed paper's Figs. 2-5, the world figures (a moving
target, faults, adversaries), the static network and the tracking sweep.

Every figure function returns a ``matplotlib.figure.Figure`` built without pyplot, so importing
this module chooses no backend: the figures show inline in Jupyter and save anywhere. The writers
(:func:`save`, :func:`paper_figures`, :func:`world_figures`) put them into files in any of
:data:`FORMATS` at a given dpi.

Conventions of every figure: axis labels carry units; each algorithm has its own marker as well as
its colour (a black-and-white print still separates them); no text is smaller than 8 pt; legends
sit outside the axes, so they never cover data; a band or bar says in the legend what it is.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .algorithms import ALGORITHMS

#: figure file formats the writers accept
FORMATS = ("png", "pdf", "svg")
#: default resolution of PNG files (dots per inch)
DPI = 120
#: the smallest font size used anywhere (points)
MIN_FONT = 8

ITERATION = "iteration i (time steps)"
DISTANCE = "distance units"

_STYLE = {"atc": dict(color="tab:blue", marker="*"), "proposed": dict(color="tab:red", marker="o"),
          "vss": dict(color="tab:green", marker="^"), "selective": dict(color="tab:purple", marker="s"),
          "noncooperative": dict(color="tab:gray", marker="x"), "atc-adaptive": dict(color="tab:orange", marker="D"),
          "atc-median": dict(color="tab:brown", marker="v"), "atc-trimmed": dict(color="tab:olive", marker="P"),
          "cta": dict(color="tab:cyan", marker="<"), "centralized": dict(color="k", marker=">"),
          "kwong-johnston": dict(color="tab:pink", marker="h")}
_SPARE = ("d", "p", "H", "8", "X", "1", "2", "3", "4", "|")  # markers for names _STYLE does not know


def _label(name):
    return ALGORITHMS[name].label if name in ALGORITHMS else name


def _styles(names) -> dict:
    """{name: {color, marker}}: _STYLE's, and for other names a colour and a marker no other
    name of ``names`` uses."""
    names = [str(n) for n in names]
    used = {_STYLE[n]["marker"] for n in names if n in _STYLE}
    spare = iter([m for m in _SPARE if m not in used])
    out = {}
    for j, n in enumerate(names):
        out[n] = dict(_STYLE[n]) if n in _STYLE else dict(color=f"C{j % 10}", marker=next(spare, "."))
    return out


def _every(n: int, j: int, k: int, marks: int = 10):
    """markevery for curve j of k over n points: about ``marks`` markers, staggered so that the
    markers of different curves do not sit on top of each other."""
    step = max(1, n // marks)
    return (min(n - 1, (j * step) // max(k, 1)) if n else 0, step)


_LINE_MARKERS = ("x", "+", "1", "2", "3", "4", "|")  # drawn by their edges only: always one colour


def _face(st, j):
    """Marker face colour of the j-th algorithm: filled and hollow alternate (a second cue in grey)."""
    return "none" if j % 2 and st["marker"] not in _LINE_MARKERS else st["color"]


def _line(ax, x, y, name, st, j, k, **kw):
    """One algorithm's curve: its colour, its marker every few points, gid = the algorithm."""
    kw.setdefault("lw", 1.4)
    return ax.plot(x, y, color=st["color"], marker=st["marker"], markevery=_every(len(x), j, k), ms=5,
                   mfc=_face(st, j), gid=name, **kw)[0]


def _legend(ax, handles=None, where="right", ncols=1):
    """The legend outside the axes: to the right, or below (under the x label)."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    if where == "right":
        return ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                         fontsize=MIN_FONT)
    return ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.2), borderaxespad=0.0,
                     fontsize=MIN_FONT, ncols=ncols)


def _figure(w, h) -> Figure:
    return Figure(figsize=(w, h), layout="constrained")


def save(fig: Figure, stem, formats=("png",), dpi: int = DPI) -> list[Path]:
    """Write ``fig`` as ``stem.FORMAT`` for each of ``formats`` (``dpi`` sets the PNG's pixel size
    and the resolution of rasters inside a PDF or SVG). PDF and SVG are written without a date
    and with fixed element ids, so the same figure gives the same bytes. Returns the paths.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    stem : str or pathlib.Path
        The file path without (or with a figure-format) suffix.
    formats : sequence of str
        File formats, each one of :data:`FORMATS`.
    dpi : int
        Resolution in dots per inch.

    Returns
    -------
    list of pathlib.Path
        The files written, one per format.
    """
    paths = []
    for f in formats:
        if f not in FORMATS:
            raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got {f!r}")
        p = Path(stem)
        p = p.with_name(f"{p.stem if p.suffix[1:] in FORMATS else p.name}.{f}")
        meta = {"pdf": {"CreationDate": None}, "svg": {"Date": None}}.get(f)
        with matplotlib.rc_context({"svg.hashsalt": "diffswarm"}):
            fig.savefig(p, dpi=dpi, format=f, metadata=meta)
        paths.append(p)
    return paths


# ---- the paper's figures -------------------------------------------------------------------------

def _curve_figure(ds, var, ylabel, title, band=None, band_label=None) -> Figure:
    fig = _figure(7.6, 4.2)
    ax = fig.add_subplot()
    it = ds.iteration.values
    algs = [str(a) for a in ds.algorithm.values]
    styles = _styles(algs)
    curves = {a: ds[var].sel(algorithm=a).values for a in algs}
    finite = np.concatenate([y[np.isfinite(y)] for y in curves.values()] or [np.zeros(1)])
    span = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    pad = 0.1 * (span[1] - span[0] or 1.0)
    handles = []
    for j, (a, y) in enumerate(curves.items()):
        handles.append(_line(ax, it, y, a, styles[a], j, len(algs), label=_label(a)))
        if band is not None:  # clipped to the curves' own range, so a wide band never sets the axis
            lo, hi = (np.clip(b, span[0] - pad, span[1] + pad) for b in band(ds, a))
            ax.fill_between(it, lo, hi, color=styles[a]["color"], alpha=0.2, lw=0, gid=a)
    if band is not None:
        handles.append(Patch(facecolor="0.5", alpha=0.35, lw=0, label=band_label))
    ax.set_xlabel(ITERATION)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    _legend(ax, handles)
    return fig


def _msd_band(ds, a):
    """+-2 SE of the run mean on the dB scale (delta method: SE of 10 log10 m is (10 / ln 10) SE / m),
    so the band is symmetric in dB and never runs to -inf where m - 2 SE <= 0."""
    m, se = ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values
    with np.errstate(invalid="ignore", divide="ignore"):
        half = 2 * (10 / np.log(10)) * se / m
        return 10 * np.log10(m) - half, 10 * np.log10(m) + half


MSD_BAND = "band: ±2 SE of the run mean\n(dB, delta method)"


def fig_msd(ds) -> Figure:
    """Fig. 2: transient network MSD in dB per algorithm, with a band of +-2 standard errors of the
    run average.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (:func:`diffswarm.simulate`) with ``msd_db`` and ``msd_se`` over (algorithm, iteration).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    return _curve_figure(ds, "msd_db", "network MSD (dB)",
                         f"Transient network MSD, w° = {np.round(ds.target.values, 1).tolist()}, {ds.attrs['runs']} runs",
                         band=_msd_band, band_label=MSD_BAND)


def fig_step_size(ds) -> Figure:
    """Fig. 4: network-average step size mu-bar_i per algorithm.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (:func:`diffswarm.simulate`) with ``step_size`` over (algorithm, iteration).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    return _curve_figure(ds, "step_size", r"mean step size $\bar\mu_i$ (dimensionless)", "Network-average step size")


def fig_neighbors(ds) -> Figure:
    """Fig. 5: average number of (other) nodes each node combines from, per algorithm.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (:func:`diffswarm.simulate`) with ``neighbors`` over (algorithm, iteration).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    return _curve_figure(ds, "neighbors", "mean |N_k| - 1 (nodes)", "Average number of neighbours per node")


def _zoom_limits(points, floor: float = 2.0):
    """(x limits, y limits) of a square that holds every point with a margin: the zoom on a swarm,
    however far its fragments have spread."""
    lo, hi = points.min(0), points.max(0)
    centre = (lo + hi) / 2
    half = max(floor, 0.55 * float((hi - lo).max()) + 0.5)
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


_INSET = 0.42  # the zoom's side, as a fraction of its panel


def _free_corner(points, xlim, ylim):
    """[x0, y0, w, h] (axes fraction) of the panel corner that holds the fewest of ``points``
    (data coordinates), so the zoom hides as little of the panel as it can."""
    u = (points[:, 0] - xlim[0]) / (xlim[1] - xlim[0])
    v = (points[:, 1] - ylim[0]) / (ylim[1] - ylim[0])
    e = 1 - _INSET - 0.02
    corners = [(e, 0.02), (0.02, e), (e, e), (0.02, 0.02)]  # lower right first, as before
    inside = [int(((u >= x - 0.02) & (u <= x + _INSET + 0.02) & (v >= y - 0.02) & (v <= y + _INSET + 0.02)).sum())
              for x, y in corners]
    x, y = corners[int(np.argmin(inside))]
    return [x, y, _INSET, _INSET]


def fig_maneuvers(ds) -> Figure:
    """Fig. 3: the swarm of the first run at the snapshot iterations (each panel with a zoom that
    holds every node, arrows along the headings, the target marked), and a last panel with the
    target's path and each algorithm's centroid path over the whole run.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result with ``snapshot``, ``positions`` and ``velocities`` (algorithm, snapshot, node,
        dim), ``target`` (dim), and optionally ``target_path`` and ``centroid_path``.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per snapshot and a last panel of the paths.
    """
    snaps = ds.snapshot.values
    n = len(snaps)
    cols = 2 if n >= 1 else 1
    rows = -(-(n + 1) // cols)
    fig = _figure(5.0 * cols, 4.3 * rows + 0.5)
    algs = [str(a) for a in ds.algorithm.values]
    styles = _styles(algs)
    w_o = ds.target.values
    w_path = ds.target_path.values[0] if "target_path" in ds else None  # w°(i) of the first run
    allx = ds.positions.values[..., :2] if n else np.zeros((0, 2))
    finite = allx[np.isfinite(allx).all(-1)]
    every = np.concatenate([finite.reshape(-1, 2), w_o[None, :2]] + ([w_path[:, :2]] if w_path is not None else []))
    every = every[np.isfinite(every).all(-1)]
    lo, hi = every.min(0) - 8, every.max(0) + 8
    handles = {}
    for j in range(n):
        ax = fig.add_subplot(rows, cols, j + 1)
        if not np.isfinite(ds.positions.values[:, j]).any():
            ax.axis("off")
            ax.set_title(f"({chr(97 + j)}) i = {snaps[j]}: not reached", fontsize=10)
            continue
        target = w_path[snaps[j]] if w_path is not None and np.isfinite(w_path[snaps[j]]).all() else w_o
        here = ds.positions.values[:, j, :, :2].reshape(-1, 2)
        here = here[np.isfinite(here).all(-1)]
        xlim, ylim = (lo[0], hi[0]), (lo[1], hi[1])
        inset = ax.inset_axes(_free_corner(np.vstack([here, target[None, :2]]), xlim, ylim))
        zx, zy = _zoom_limits(here)
        arrow = 0.08 * (zx[1] - zx[0])  # heading arrows a fixed share of the zoom, however wide
        for k, a in enumerate(algs):
            x = ds.positions.sel(algorithm=a).values[j][:, :2]
            v = ds.velocities.sel(algorithm=a).values[j][:, :2]
            st = styles[a]
            colours = dict(color=st["color"]) if st["marker"] in _LINE_MARKERS else dict(
                facecolors=_face(st, k), edgecolors=st["color"])
            for where, size in ((ax, 14), (inset, 22)):
                where.scatter(x[:, 0], x[:, 1], s=size, marker=st["marker"], lw=0.8, gid=a, **colours)
            handles[a] = Line2D([], [], ls="none", marker=st["marker"], ms=6, color=st["color"],
                                mfc=_face(st, k), label=f"nodes, {_label(a)}")
            speed = np.linalg.norm(v, axis=1, keepdims=True)
            head = np.divide(v, speed, out=np.zeros_like(v), where=speed > 0)  # moving direction only
            inset.quiver(x[:, 0], x[:, 1], head[:, 0] * arrow, head[:, 1] * arrow, color=st["color"], angles="xy",
                         scale_units="xy", scale=1.0, width=0.006, alpha=0.6)
        inset.set_xlim(*zx)
        inset.set_ylim(*zy)
        inset.set_aspect("equal")
        inset.tick_params(labelsize=MIN_FONT)
        inset.set_title("zoom: every node; arrows: heading", fontsize=MIN_FONT)
        inset.set_gid("zoom")
        if zx[0] <= target[0] <= zx[1] and zy[0] <= target[1] <= zy[1]:
            inset.scatter([target[0]], [target[1]], marker="s", s=40, color="k")
        ax.indicate_inset_zoom(inset, edgecolor="0.4")
        ax.scatter([target[0]], [target[1]], marker="s", s=60, color="k")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.set_xlabel(f"x_1 ({DISTANCE})")
        ax.set_ylabel(f"x_2 ({DISTANCE})")
        ax.set_title(f"({chr(97 + j)}) i = {snaps[j]}", fontsize=10)
        ax.grid(alpha=0.3)
    ax = fig.add_subplot(rows, cols, n + 1)
    _trajectories(ax, ds, algs, styles, snaps, handles)
    ax.set_title(f"({chr(97 + n)}) centroid paths, i = 0..{int(ds.iteration.values[-1])}", fontsize=10)
    handles["target"] = Line2D([], [], ls="-", lw=2.0, marker="s", ms=6, color="k", label="target w°(i)")
    fig.legend(handles=list(handles.values()), loc="outside lower center", ncols=min(4, len(handles)), fontsize=MIN_FONT)
    proj = " (x-y projection)" if ds.sizes["dim"] > 2 else ""
    fig.suptitle(f"Manoeuvres of the mobile network, run {ds.attrs['snapshot_run']}{proj}", fontsize=10)
    return fig


def _trajectories(ax, ds, algs, styles, snaps, handles):
    """The target's path (black) and each algorithm's centroid path of the first run, the snapshot
    iterations marked with their panel letters."""
    if "centroid_path" not in ds:
        ax.axis("off")
        return
    tp = ds.target_path.values[0] if "target_path" in ds else np.broadcast_to(ds.target.values, (ds.sizes["iteration"], ds.sizes["dim"]))
    ax.plot(tp[:, 0], tp[:, 1], color="k", lw=2.0, marker="s", markevery=[0], ms=6)
    for j, a in enumerate(algs):
        c = ds.centroid_path.sel(algorithm=a).values
        line = _line(ax, c[:, 0], c[:, 1], a, styles[a], j, len(algs), lw=1.2)
        handles.setdefault(a, line)
        handles[f"c-{a}"] = Line2D([], [], color=styles[a]["color"], marker=styles[a]["marker"], ms=5,
                                   mfc=line.get_markerfacecolor(), label=f"centroid path, {_label(a)}")
    c0 = ds.centroid_path.sel(algorithm=algs[0]).values
    for k, s in enumerate(snaps):
        if s < len(c0) and np.isfinite(c0[s]).all():
            ax.annotate(f"({chr(97 + k)})", c0[s, :2], xytext=(4, -10), textcoords="offset points", fontsize=MIN_FONT)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(f"x_1 ({DISTANCE})")
    ax.set_ylabel(f"x_2 ({DISTANCE})")
    ax.grid(alpha=0.3)


def static_figure(ds) -> Figure:
    """A static network: simulated MSD (solid, thin) against the exact theory (dashed), per algorithm.

    Parameters
    ----------
    ds : xarray.Dataset
        A static result (:func:`diffswarm.simulate_static`) with ``msd_db`` and optionally
        ``msd_theory`` over (algorithm, iteration).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig = _figure(7.8, 4.2)
    ax = fig.add_subplot()
    names = [str(s) for s in ds.algorithm.values]
    styles = _styles(names)
    it = ds.iteration.values
    for j, s in enumerate(names):
        st = styles[s]
        _line(ax, it, ds.msd_db.sel(algorithm=s).values, s, st, j, len(names), lw=1.0, alpha=0.6, label=f"{s} (simulated)")
        th = ds.msd_theory.sel(algorithm=s).values if "msd_theory" in ds else np.full(len(it), np.nan)
        if np.isfinite(th).any():
            ax.plot(it, 10 * np.log10(th), color="k", ls="--", lw=2.4, zorder=3)
            _line(ax, it, 10 * np.log10(th), s, st, j + 1, len(names) + 1, ls="--", zorder=4, label=f"{s} (theory)")
    ax.set_xlabel(ITERATION)
    ax.set_ylabel("network MSD (dB)")
    ax.set_title(f"Static network: simulation (solid) and exact theory (dashed), {ds.attrs['runs']} runs", fontsize=10)
    ax.grid(alpha=0.3)
    _legend(ax)
    return fig


# ---- the world figures ---------------------------------------------------------------------------

def _finish(ax, xlabel, ylabel, title, where="below"):
    """The labels, title, grid and legend every world-figure panel carries."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    _legend(ax, where=where)


def _msd_panel(ax, ds, base, title, base_label, where="below"):
    """MSD (dB) per algorithm: the scenario (solid) and its baseline (dashed, same seed)."""
    it = ds.iteration.values
    algs = [str(a) for a in ds.algorithm.values]
    styles = _styles(algs)
    for j, a in enumerate(algs):
        _line(ax, it, ds.msd_db.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.3, label=_label(a))
        if base is not None and a in base.algorithm.values:
            _line(ax, base.iteration.values, base.msd_db.sel(algorithm=a).values, a, styles[a], j, len(algs),
                  lw=1.0, ls="--", alpha=0.8)
    if base is not None:
        ax.plot([], [], color="0.3", ls="--", label=base_label)
    _finish(ax, ITERATION, "network MSD (dB)", title, where)


def pursuit_figure(ds, base) -> Figure:
    """A moving target: (a) the target's path and each algorithm's centroid path (first run);
    (b) MSD against w°(i), with the still-target baseline dashed; (c) the centroid distance and
    the capture radius.

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with the change (``target_path``, ``centroid_path``, ``msd_db``,
        ``centroid_distance``, ``captured``, ``capture_mean``).
    base : xarray.Dataset or None
        The same scenario without the change (same seed), drawn dashed.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig = _figure(15, 5.6)
    axes = [fig.add_subplot(1, 3, k + 1) for k in range(3)]
    algs = [str(a) for a in ds.algorithm.values]
    styles = _styles(algs)
    ax = axes[0]
    tp = ds.target_path.values
    ax.plot(tp[0, :, 0], tp[0, :, 1], color="k", lw=2.0, label="target w°(i)")
    for j, a in enumerate(algs):
        c = ds.centroid_path.sel(algorithm=a).values
        _line(ax, c[:, 0], c[:, 1], a, styles[a], j, len(algs), lw=1.2, label=f"centroid, {_label(a)}")
        if not np.allclose(tp[j], tp[0], equal_nan=True):  # an evasive target runs from each swarm its own way
            ax.plot(tp[j, :, 0], tp[j, :, 1], color=styles[a]["color"], lw=2.0, ls=":")
    ax.scatter(*tp[0, 0, :2], marker="s", color="k", s=40, zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, f"x_1 ({DISTANCE})", f"x_2 ({DISTANCE})", f"(a) target and centroid paths, run {ds.attrs.get('snapshot_run', 0)}")
    _msd_panel(axes[1], ds, base, "(b) MSD against w°(i); dashed: the target stands still", "still target (baseline)")
    ax = axes[2]
    for j, a in enumerate(algs):
        cap = ds.captured.sel(algorithm=a).item()
        lab = f"{_label(a)}: {cap:.0%} capture" + (f" at i = {ds.capture_mean.sel(algorithm=a).item():.0f}" if cap > 0 else "")
        _line(ax, ds.iteration.values, ds.centroid_distance.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.3, label=lab)
        if base is not None:
            _line(ax, base.iteration.values, base.centroid_distance.sel(algorithm=a).values, a, styles[a], j, len(algs),
                  lw=1.0, ls="--", alpha=0.8)
    ax.axhline(ds.attrs["capture_radius"], color="k", lw=0.8, ls=":", label=f"capture radius {ds.attrs['capture_radius']:g}")
    ax.set_yscale("log")
    _finish(ax, ITERATION, f"||centroid - w°(i)|| ({DISTANCE})", "(c) centroid distance (run mean); dashed: still target")
    return fig


def faults_figure(ds, base) -> Figure:
    """Faults: (a) MSD over the live honest nodes, with the fault-free baseline dashed; (b) the live
    fraction and the largest connected component's fraction of the live nodes.

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with the change (``msd_db``, ``live_fraction``, ``component``).
    base : xarray.Dataset or None
        The same scenario without the change (same seed), drawn dashed.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig = _figure(11, 5.2)
    axes = [fig.add_subplot(1, 2, k + 1) for k in range(2)]
    _msd_panel(axes[0], ds, base, "(a) MSD over live nodes; dashed: nothing fails", "nothing fails (baseline)")
    ax = axes[1]
    algs = [str(a) for a in ds.algorithm.values]
    styles = _styles(algs)
    for j, a in enumerate(algs):
        _line(ax, ds.iteration.values, ds.component.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.2,
              label=f"largest component, {_label(a)}")
    ax.plot(ds.iteration, ds.live_fraction.isel(algorithm=0), color="k", lw=1.6, ls="--", label="live fraction")
    ax.set_ylim(0, 1.05)
    _finish(ax, ITERATION, "share of the nodes (fraction)", "(b) live nodes and connectivity (run mean)")
    return fig


def attack_figure(ds, base) -> Figure:
    """Adversaries: MSD of the honest nodes for every combiner, with the attack-free baseline dashed.

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with the change (``msd_db`` of the honest nodes).
    base : xarray.Dataset or None
        The same scenario without the change (same seed), drawn dashed.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig = _figure(8.6, 4.6)
    _msd_panel(fig.add_subplot(), ds, base, "MSD of the honest nodes under attack; dashed: nobody lies",
               "nobody lies (baseline)", where="right")
    return fig


def tracking_figure(sweep) -> Figure:
    """Tracking MSD against the step size: theory curves (exact tier), simulated points with +-2 SE
    bars, and the step that minimises the theory's tracking MSD.

    Parameters
    ----------
    sweep : xarray.Dataset
        A tracking sweep (:func:`diffswarm.static.tracking_sweep`): ``msd_theory_grid``,
        ``msd_steady``, ``msd_steady_se``, ``mu_opt``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig = _figure(7.8, 4.6)
    ax = fig.add_subplot()
    names = [str(s) for s in sweep.algorithm.values]
    styles = _styles(names)
    for j, s in enumerate(names):
        st = styles[s]
        grid = sweep.mu_grid.values
        _line(ax, grid, 10 * np.log10(sweep.msd_theory_grid.sel(algorithm=s).values), s, st, j, len(names),
              label=f"{s} (theory)")
        m, se = sweep.msd_steady.sel(algorithm=s).values, sweep.msd_steady_se.sel(algorithm=s).values
        ax.errorbar(sweep.mu.values, 10 * np.log10(m), yerr=[10 * np.log10(m / np.maximum(m - 2 * se, m * 1e-3)),
                                                              10 * np.log10((m + 2 * se) / m)],
                    fmt=st["marker"], color=st["color"], ms=6, capsize=2, ls="none", gid=s,
                    label=f"{s} (simulated, bars: ±2 SE)")
        ax.axvline(sweep.mu_opt.sel(algorithm=s).item(), color=st["color"], lw=0.8, ls=":")
    ax.plot([], [], color="0.3", lw=0.8, ls=":", label="step minimising the\ntracking MSD (theory)")
    ax.set_xscale("log")
    ax.set_xlabel("step size mu (dimensionless)")
    ax.set_ylabel("steady-state tracking MSD (dB)")
    ax.set_title(f"Random walk q2 = {sweep.attrs['q2']:g}: too small a step lags, too large a step is noisy",
                 fontsize=9)
    ax.grid(alpha=0.3, which="both")
    _legend(ax)
    return fig


# ---- writers -------------------------------------------------------------------------------------

#: the figure of each kind of change (diffswarm.pursuit.KINDS): file stem, figure function
WORLD_FIGURES = {"pursuit": ("fig_pursuit", pursuit_figure), "faults": ("fig_faults", faults_figure),
                 "attack": ("fig_attack", attack_figure)}


def world_figures(ds, baselines: dict, out_dir, formats=("png",), dpi: int = DPI) -> list[Path]:
    """The world figure of each change in ``baselines`` ({kind: baseline Dataset}) into ``out_dir``.

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with its changes.
    baselines : dict
        {kind: baseline Dataset}, kind one of :data:`WORLD_FIGURES`.
    out_dir : str or pathlib.Path
        Directory of the files.
    formats : sequence of str
        File formats (:data:`FORMATS`).
    dpi : int
        Resolution in dots per inch.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out_dir)
    return [p for k, b in baselines.items() for p in save(WORLD_FIGURES[k][1](ds, b), out / WORLD_FIGURES[k][0], formats, dpi)]


#: the paper's figures: file stem, figure function
FIGURES = {"fig2_msd": fig_msd, "fig3_maneuvers": fig_maneuvers, "fig4_step_size": fig_step_size,
           "fig5_neighbors": fig_neighbors}


def paper_figures(ds, out_dir, formats=("png",), dpi: int = DPI) -> list[Path]:
    """Figs. 2-5 of ``ds`` into ``out_dir``, one file per figure and format.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (:func:`diffswarm.simulate`).
    out_dir : str or pathlib.Path
        Directory of the files.
    formats : sequence of str
        File formats (:data:`FORMATS`).
    dpi : int
        Resolution in dots per inch.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out = Path(out_dir)
    return [p for name, fn in FIGURES.items() for p in save(fn(ds), out / name, formats, dpi)]
