"""Figures drawn from results Datasets: the seed paper's Figs. 2-5, the world figures (a moving
target, faults, adversaries), the static network and the tracking sweep.

Every figure function returns a ``matplotlib.figure.Figure`` built without pyplot, so importing
this module chooses no backend: the figures show inline in Jupyter and save anywhere. The writers
(:func:`save`, :func:`paper_figures`, :func:`world_figures`) put them into files in any of
:data:`FORMATS` at a given dpi.

Conventions of every figure: axis labels carry units, symbols are mathtext and a level in dB says
its reference ("dB re 1 distance unit^2"); each algorithm has the colour, marker and display name
of :mod:`diffswarm.style` (the animation and the explorer use the same), so a black-and-white print
still separates them; no text is smaller than 8 pt and no two texts overlap; legends sit outside
the axes, so they never cover data, and name everything drawn; a band's legend swatch has the
band's colour and the legend says what the band is; a zoom sits inside its panel, clear of the
panel's tick labels and title; "baseline" names only the ATC algorithm (the dashed curves of the
world figures are "the same seed without the change").
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.text import OffsetFrom, Text
from matplotlib.transforms import Bbox

from . import style
from .core.stats import db_half_width, run_se
from .core.units import lookup

#: figure file formats the writers accept
FORMATS = ("png", "pdf", "svg")
#: default resolution of PNG files (dots per inch)
DPI = 120
#: the smallest font size used anywhere (points)
MIN_FONT = 8

ITERATION = "iteration i (time steps)"
DISTANCE = "distance units"
X1, X2 = style.POSITION


def _every(n: int, j: int, k: int, marks: int = 10):
    """markevery for curve j of k over n points: about ``marks`` markers, staggered so that the
    markers of different curves do not sit on top of each other."""
    step = max(1, n // marks)
    return (min(n - 1, (j * step) // max(k, 1)) if n else 0, step)


_LINE_MARKERS = ("x", "+", "1", "2", "3", "4", "|", "_")  # drawn by their edges only: always one colour


def _face(st, j):
    """Marker face colour of the j-th algorithm: filled and hollow alternate (a second cue in grey)."""
    return "none" if j % 2 and st["marker"] not in _LINE_MARKERS else st["color"]


def _line(ax, x, y, name, st, j, k, **kw):
    """One algorithm's curve: its colour, its marker every few points, gid = the algorithm."""
    kw.setdefault("lw", 1.4)
    return ax.plot(x, y, color=st["color"], marker=st["marker"], markevery=_every(len(x), j, k), ms=5,
                   mfc=_face(st, j), gid=name, **kw)[0]


def _key(name, st, j, **kw):
    """The legend entry of an algorithm drawn as :func:`_line` draws it."""
    return Line2D([], [], color=st["color"], marker=st["marker"], ms=5, mfc=_face(st, j),
                  label=kw.pop("label", style.label(name)), **kw)


def _legend(ax, handles=None, where="right", ncols=1, **kw):
    """The legend outside the axes: to the right, or below (under the x label)."""
    if handles is None:
        handles, _ = ax.get_legend_handles_labels()
    kw.setdefault("handler_map", {tuple: HandlerTuple(ndivide=1)})  # (band swatch, line): one entry
    if where == "right":
        return ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                         fontsize=MIN_FONT, title_fontsize=MIN_FONT, **kw)
    return ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.2), borderaxespad=0.0,
                     fontsize=MIN_FONT, title_fontsize=MIN_FONT, ncols=ncols, **kw)


def _figure(w, h) -> Figure:
    return Figure(figsize=(w, h), layout="constrained")


def _db_label(quantity, kind="mobile", var="msd"):
    """"QUANTITY (dB re 1 UNIT)" of ``var`` on a ``kind`` network (its units: diffswarm.core.units)."""
    found = lookup(var, kind if kind in ("mobile", "static") else "mobile")
    return f"{quantity} ({style.db(found[1] if found else '1')})"


def _kind(ds):
    return ds.attrs.get("kind", "mobile")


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
    """One curve per algorithm over the iterations; with ``band`` (ds, algorithm -> (lo, hi)) each
    curve has a band of its own colour, and its legend entry shows the line on that band's swatch."""
    fig = _figure(7.6, 4.2)
    ax = fig.add_subplot()
    it = ds.iteration.values
    algs = [str(a) for a in ds.algorithm.values]
    styles = style.styles(algs)
    curves = {a: ds[var].sel(algorithm=a).values for a in algs}
    finite = np.concatenate([y[np.isfinite(y)] for y in curves.values()] or [np.zeros(1)])
    span = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    pad = 0.1 * (span[1] - span[0] or 1.0)
    handles = []
    for j, (a, y) in enumerate(curves.items()):
        line = _line(ax, it, y, a, styles[a], j, len(algs), label=style.label(a))
        bands = band(ds, a) if band is not None else None
        if bands is None:
            handles.append(line)
            continue
        lo, hi = (np.clip(b, span[0] - pad, span[1] + pad) for b in bands)  # a wide band never sets the axis
        ax.fill_between(it, lo, hi, color=styles[a]["color"], alpha=style.BAND_ALPHA, lw=0, gid=a)
        swatch = Patch(facecolor=styles[a]["color"], alpha=style.BAND_ALPHA, lw=0)
        handles.append((swatch, _key(a, styles[a], j)))
    ax.set_xlabel(ITERATION)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    _legend(ax, handles, title=band_label if any(isinstance(h, tuple) for h in handles) else None,
            labels=[style.label(a) for a in algs], alignment="left")  # the band's caption heads the legend
    return fig


def _msd_band(ds, a):
    """+-2 SE of the run mean on the dB scale (delta method: SE of 10 log10 m is (10 / ln 10) SE / m),
    so the band is symmetric in dB and never runs to -inf where m - 2 SE <= 0."""
    m, se = ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values
    half = db_half_width(m, se)
    with np.errstate(invalid="ignore", divide="ignore"):
        return 10 * np.log10(m) - half, 10 * np.log10(m) + half


def _se_band(var):
    """The band mean +-2 SE of curve ``var``: from ``var_se``, else from the per-run ``var_run``
    (diffswarm.core.stats.run_se); None (no band) when the result holds neither."""
    def band(ds, a):
        m = ds[var].sel(algorithm=a).values
        if f"{var}_se" in ds:
            se = ds[f"{var}_se"].sel(algorithm=a).values
        elif f"{var}_run" in ds:
            per_run = ds[f"{var}_run"].sel(algorithm=a)
            se = run_se(per_run.values, axis=per_run.dims.index("run"))
        else:
            return None
        return m - 2 * se, m + 2 * se
    return band


MSD_BAND = "bands: ±2 SE of the run mean\n(dB, delta method)"
SE_BAND = "bands: ±2 SE of the run mean"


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
    if "targets" in ds:  # several targets: the [target] position is not one of them
        where = f"targets {np.round(ds.targets.values, 1).tolist()}"
    else:
        where = f"{style.SYMBOLS['target_start']} = {np.round(ds.target.values, 1).tolist()}"
    return _curve_figure(ds, "msd_db", _db_label("network MSD", _kind(ds)),
                         f"Transient network MSD, {where}, {ds.attrs['runs']} runs",
                         band=_msd_band, band_label=MSD_BAND)


def fig_step_size(ds) -> Figure:
    """Fig. 4: network-average step size mu-bar_i per algorithm, with a band of +-2 standard errors
    of the run average where the result holds them (``step_size_se`` or the per-run ``step_size_run``).

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (:func:`diffswarm.simulate`) with ``step_size`` over (algorithm, iteration).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    return _curve_figure(ds, "step_size", f"mean step size {style.SYMBOLS['mu_bar']} (dimensionless)",
                         "Network-average step size", band=_se_band("step_size"), band_label=SE_BAND)


def fig_neighbors(ds) -> Figure:
    """Fig. 5: average number of (other) nodes each node combines from, per algorithm, with a band
    of +-2 standard errors of the run average where the result holds them (``neighbors_se`` or the
    per-run ``neighbors_run``, which ``diffswarm run`` and ``reproduce`` keep).

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (:func:`diffswarm.simulate`) with ``neighbors`` over (algorithm, iteration).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    return _curve_figure(ds, "neighbors", f"mean {style.SYMBOLS['neighbors']} (nodes)",
                         "Average number of neighbours per node", band=_se_band("neighbors"), band_label=SE_BAND)


def _zoom_limits(points, floor: float = 2.0):
    """(x limits, y limits) of a square that holds every point with a margin: the zoom on a swarm,
    however far its fragments have spread."""
    lo, hi = points.min(0), points.max(0)
    centre = (lo + hi) / 2
    half = max(floor, 0.55 * float((hi - lo).max()) + 0.5)
    return (centre[0] - half, centre[0] + half), (centre[1] - half, centre[1] + half)


_INSET = 0.42  # the zoom's side, as a fraction of its panel's shorter side
_GAP = 0.015  # between a zoom's decorations and its panel's frame (fraction of the panel)


class _Corner:
    """Axes locator of a zoom: ``bounds`` (x0, y0, w, h) in its panel's axes fraction."""

    def __init__(self, parent, bounds):
        self.parent, self.bounds = parent, bounds

    def __call__(self, ax, renderer):
        box = Bbox.from_bounds(*self.bounds).transformed(self.parent.transAxes)
        return box.transformed(ax.figure.transSubfigure.inverted())


def _place_zooms(fig, zooms):
    """Move each zoom (parent, inset, points in data coordinates) into the corner of its panel that
    holds the fewest points, with its tick labels and title inside the panel's frame: so no zoom
    covers a tick label or title of its panel. Needs a laid-out figure (to measure them)."""
    for parent, inset, points in zooms:
        p, f, t = parent.get_window_extent(), inset.get_window_extent(), inset.get_tightbbox()
        w, h = f.width / p.width, f.height / p.height  # the square frame (aspect equal), as laid out
        left, right = (f.x0 - t.x0) / p.width, (t.x1 - f.x1) / p.width
        below, above = (f.y0 - t.y0) / p.height, (t.y1 - f.y1) / p.height
        xs = (_GAP + left, 1 - _GAP - right - w)
        ys = (_GAP + below, 1 - _GAP - above - h)
        uv = parent.transAxes.inverted().transform(parent.transData.transform(points))

        def held(x, y):
            inside = ((uv[:, 0] >= x - left - _GAP) & (uv[:, 0] <= x + w + right + _GAP)
                      & (uv[:, 1] >= y - below - _GAP) & (uv[:, 1] <= y + h + above + _GAP))
            return int(inside.sum())

        corners = [(xs[1], ys[0]), (xs[0], ys[1]), (xs[1], ys[1]), (xs[0], ys[0])]  # lower right first
        x, y = min(corners, key=lambda c: held(*c))
        inset.set_axes_locator(_Corner(parent, (x, y, w, h)))


def fig_maneuvers(ds) -> Figure:
    """Fig. 3: the swarm of the first run at the snapshot iterations (each panel with a zoom that
    holds every node, arrows along the headings, the target marked), and a last panel with the
    target's path and each algorithm's centroid path over the whole run, each snapshot's centroid
    marked and lettered with its panel. The legend fills the grid's empty slot when there is one.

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
    cols = 2
    rows = -(-(n + 1) // cols)
    spare_slot = (n + 1) % cols != 0
    fig = _figure(5.0 * cols, 4.3 * rows + (0 if spare_slot else 0.5))
    algs = [str(a) for a in ds.algorithm.values]
    styles = style.styles(algs)
    w_o = ds.target.values
    w_path = ds.target_path.values[0] if "target_path" in ds else None  # w°(i) of the first run
    allx = ds.positions.values[..., :2] if n else np.zeros((0, 2))
    finite = allx[np.isfinite(allx).all(-1)]
    every = np.concatenate([finite.reshape(-1, 2), w_o[None, :2]] + ([w_path[:, :2]] if w_path is not None else []))
    every = every[np.isfinite(every).all(-1)]
    lo, hi = every.min(0) - 8, every.max(0) + 8
    handles, zooms = {}, []
    target_style = dict(marker=style.TARGET["marker"], color=style.TARGET["color"], gid="target")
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
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        inset = ax.inset_axes([0.5 - _INSET / 2, 0.5 - _INSET / 2, _INSET, _INSET])  # moved by _place_zooms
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
                                mfc=_face(st, k), label=f"nodes, {style.label(a)}")
            speed = np.linalg.norm(v, axis=1, keepdims=True)
            head = np.divide(v, speed, out=np.zeros_like(v), where=speed > 0)  # moving direction only
            inset.quiver(x[:, 0], x[:, 1], head[:, 0] * arrow, head[:, 1] * arrow, color=st["color"], angles="xy",
                         scale_units="xy", scale=1.0, width=0.006, alpha=0.6, gid=a)
        inset.set_xlim(*zx)
        inset.set_ylim(*zy)
        inset.set_aspect("equal")
        inset.tick_params(labelsize=MIN_FONT)
        inset.set_title("zoom; arrows: heading", fontsize=MIN_FONT)
        inset.set_gid("zoom")
        if zx[0] <= target[0] <= zx[1] and zy[0] <= target[1] <= zy[1]:
            inset.scatter([target[0]], [target[1]], s=40, **target_style)
        ax.indicate_inset_zoom(inset, edgecolor="0.4")
        ax.scatter([target[0]], [target[1]], s=60, **target_style)
        ax.set_aspect("equal")
        ax.set_xlabel(X1)
        ax.set_ylabel(X2)
        ax.set_title(f"({chr(97 + j)}) i = {snaps[j]}", fontsize=10)
        ax.grid(alpha=0.3)
        zooms.append((ax, inset, np.vstack([here, target[None, :2]])))
    paths = ax = fig.add_subplot(rows, cols, n + 1)
    letters = _trajectories(ax, ds, algs, styles, snaps, handles)
    ax.set_title(f"({chr(97 + n)}) centroid paths, i = 0..{int(ds.iteration.values[-1])}", fontsize=10)
    handles["target"] = Line2D([], [], ls="-", lw=2.0, marker=style.TARGET["marker"], ms=6, color=style.TARGET["color"],
                               label=f"target {style.SYMBOLS['target']}")
    if spare_slot:  # the grid's last cell would stay empty: the legend goes there
        key = fig.add_subplot(rows, cols, n + 2)
        key.axis("off")
        key.legend(handles=list(handles.values()), loc="center", fontsize=MIN_FONT, frameon=False)
    else:
        fig.legend(handles=list(handles.values()), loc="outside lower center", ncols=min(4, len(handles)),
                   fontsize=MIN_FONT)
    proj = " (x-y projection)" if ds.sizes["dim"] > 2 else ""
    fig.suptitle(f"Manoeuvres of the mobile network, run {ds.attrs['snapshot_run']}{proj}", fontsize=10)
    fig.draw_without_rendering()  # lays the figure out: the zooms and letters are placed by their extents
    _place_zooms(fig, zooms)
    _place_letters(paths, letters)
    return fig


def _trajectories(ax, ds, algs, styles, snaps, handles):
    """The target's path (black) and each algorithm's centroid path of the first run; at each
    snapshot iteration every centroid is marked with a black dot, and one letter (the snapshot's
    panel) points at the dots with thin lines. Returns the letters for :func:`_place_letters`."""
    letters = []
    if "centroid_path" not in ds:
        ax.axis("off")
        return letters
    tp = ds.target_path.values[0] if "target_path" in ds else np.broadcast_to(ds.target.values, (ds.sizes["iteration"], ds.sizes["dim"]))
    ax.plot(tp[:, 0], tp[:, 1], color=style.TARGET["color"], lw=2.0, marker=style.TARGET["marker"], markevery=[0], ms=6,
            gid="target")
    paths = {}
    for j, a in enumerate(algs):
        c = ds.centroid_path.sel(algorithm=a).values
        paths[a] = c
        line = _line(ax, c[:, 0], c[:, 1], a, styles[a], j, len(algs), lw=1.2)
        handles.setdefault(a, line)
        handles[f"c-{a}"] = Line2D([], [], color=styles[a]["color"], marker=styles[a]["marker"], ms=5,
                                   mfc=line.get_markerfacecolor(), label=f"centroid path, {style.label(a)}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(X1)
    ax.set_ylabel(X2)
    ax.grid(alpha=0.3)
    marked = []
    for k, s in enumerate(snaps):
        dots = np.array([paths[a][s, :2] for a in algs if s < len(paths[a]) and np.isfinite(paths[a][s, :2]).all()])
        if not len(dots):
            continue
        ax.plot(dots[:, 0], dots[:, 1], ls="none", marker=style.SNAPSHOT["marker"], ms=9, color=style.SNAPSHOT["color"],
                zorder=4, gid="snapshot")
        marked.append((chr(97 + k), int(s), dots))
    lead = paths[algs[0]][:, :2]
    for letter, s, dots in marked:
        at = dots.mean(0)
        ahead, behind = lead[min(s + 5, len(lead) - 1)], lead[max(s - 5, 0)]
        d = ahead - behind if np.isfinite(ahead - behind).all() and np.any(ahead != behind) else np.array([1.0, 0.0])
        normal = np.array([-d[1], d[0]]) / np.hypot(*d)  # the letter sits beside the path, not on it
        if normal[0] > 0:
            normal = -normal  # always on the same side: to the path's left-hand side going up-right
        text = OffsetFrom(ax.transData, tuple(at), unit="points")  # beside the centroids' mean
        drawn = [ax.annotate(f"({letter})" if m == 0 else "", dot, xytext=tuple(18 * normal), textcoords=text,
                             fontsize=MIN_FONT, ha="center", va="center",
                             arrowprops=dict(arrowstyle="-", color="0.35", lw=0.6, shrinkA=2, shrinkB=3))
                 for m, dot in enumerate(dots)]  # one letter, a thin line from it to each centroid it names
        letters.append((normal, drawn))
    if marked:
        handles["snapshot"] = Line2D([], [], ls="none", marker=style.SNAPSHOT["marker"], ms=9,
                                     color=style.SNAPSHOT["color"],
                                     label=f"centroids at the snapshots, ({marked[0][0]})-({marked[-1][0]})"
                                     if len(marked) > 1 else f"centroids at the snapshot ({marked[0][0]})")
    return letters


def _place_letters(ax, letters):
    """Move each snapshot letter (its path's normal, [letter, lines]) to the first of a few offsets
    where its text stays inside the panel and clear of the title and the letters placed before it
    (the swarm can stand still between snapshots, so their centroids coincide); with none free, to
    the first offset inside the panel. Needs a laid-out figure."""
    frame, placed = ax.get_window_extent(), [ax.title.get_window_extent()]

    def text_box(a):  # the letter's own box: Annotation's extent would include its line
        return Text.get_window_extent(a)

    for normal, drawn in letters:
        ways = [normal, -normal] + [np.array([np.cos(t), np.sin(t)]) for t in np.arange(8) * np.pi / 4]
        fits = []
        for offset in (r * w for r in (18, 30, 44) for w in ways):
            for a in drawn:
                a.xyann = tuple(offset)
            box = text_box(drawn[0])
            if frame.x0 + 2 < box.x0 and box.x1 < frame.x1 - 2 and frame.y0 + 2 < box.y0 and box.y1 < frame.y1 - 2:
                fits.append(offset)
                if not any(box.overlaps(b) for b in placed):
                    break
        else:
            for a in drawn:
                a.xyann = tuple(fits[0] if fits else 18 * normal)
        placed.append(text_box(drawn[0]))


def static_figure(ds) -> Figure:
    """A static network: simulated MSD (solid, thin) against the exact theory (dashed), per algorithm;
    every algorithm has its marker on both lines, and the legend names each algorithm once.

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
    styles = style.styles(names)
    it = ds.iteration.values
    handles, theory = [], False
    for j, s in enumerate(names):
        st = styles[s]
        _line(ax, it, ds.msd_db.sel(algorithm=s).values, s, st, j, 2 * len(names), lw=1.0, alpha=0.6)
        th = ds.msd_theory.sel(algorithm=s).values if "msd_theory" in ds else np.full(len(it), np.nan)
        if np.isfinite(th).any():
            theory = True
            with np.errstate(divide="ignore"):
                _line(ax, it, 10 * np.log10(th), s, st, len(names) + j, 2 * len(names), ls="--", lw=1.6, zorder=4)
        handles.append(_key(s, st, j))
    handles.append(Line2D([], [], color="0.3", lw=1.0, label=f"solid: simulated, {ds.attrs['runs']} runs"))
    if theory:
        handles.append(Line2D([], [], color="0.3", lw=1.6, ls="--", label="dashed: theory (exact unless the summary marks it)"))
    ax.set_xlabel(ITERATION)
    ax.set_ylabel(_db_label("network MSD", _kind(ds)))
    ax.set_title(f"Static network: simulation (solid) and theory (dashed), {ds.attrs['runs']} runs", fontsize=10)
    ax.grid(alpha=0.3)
    _legend(ax, handles)
    return fig


# ---- the world figures ---------------------------------------------------------------------------

def _finish(ax, xlabel, ylabel, title, where="below", handles=None):
    """The labels, title, grid and legend every world-figure panel carries."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    if where is not None:
        _legend(ax, handles, where=where)


#: what the dashed curves of each world figure are: the same seed without the change
WITHOUT = {"pursuit": "the target stands still", "faults": "nothing fails", "attack": "nobody lies",
           "links": "perfect, synchronous links"}


def _msd_panel(ax, ds, base, title, base_label, where="below"):
    """MSD (dB) per algorithm: the scenario (solid) and the same seed without the change (dashed)."""
    it = ds.iteration.values
    algs = [str(a) for a in ds.algorithm.values]
    styles = style.styles(algs)
    for j, a in enumerate(algs):
        _line(ax, it, ds.msd_db.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.3, label=style.label(a))
        if base is not None and a in base.algorithm.values:
            _line(ax, base.iteration.values, base.msd_db.sel(algorithm=a).values, a, styles[a], j, len(algs),
                  lw=1.0, ls="--", alpha=0.8)
    if base is not None:
        ax.plot([], [], color="0.3", ls="--", label=base_label)
    _finish(ax, ITERATION, _db_label("network MSD", _kind(ds)), title, where)


def pursuit_figure(ds, base) -> Figure:
    """A moving target: (a) the target's path and each algorithm's centroid path (first run);
    (b) MSD against w°(i), dashed the same seed with the target standing still; (c) the centroid
    distance and the capture radius.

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
    styles = style.styles(algs)
    target = style.SYMBOLS["target"]
    ax = axes[0]
    tp = ds.target_path.values
    ax.plot(tp[0, :, 0], tp[0, :, 1], color=style.TARGET["color"], lw=2.0, marker=style.TARGET["marker"], markevery=[0],
            ms=6, label=f"target {target}", gid="target")
    evasive = False
    for j, a in enumerate(algs):
        c = ds.centroid_path.sel(algorithm=a).values
        _line(ax, c[:, 0], c[:, 1], a, styles[a], j, len(algs), lw=1.2, label=f"centroid, {style.label(a)}")
        if not np.allclose(tp[j], tp[0], equal_nan=True):  # an evasive target runs from each swarm its own way
            ax.plot(tp[j, :, 0], tp[j, :, 1], color=styles[a]["color"], lw=2.0, ls=":", gid=a)
            evasive = True
    if evasive:
        ax.plot([], [], color="0.3", lw=2.0, ls=":", label="dotted: the target fleeing\nthat swarm")
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, X1, X2, f"(a) target and centroid paths, run {ds.attrs.get('snapshot_run', 0)}")
    _msd_panel(axes[1], ds, base, f"(b) MSD against {target}; dashed: {WITHOUT['pursuit']}",
               f"dashed: same seed, {WITHOUT['pursuit']}")
    ax = axes[2]
    for j, a in enumerate(algs):
        cap = ds.captured.sel(algorithm=a).item()
        lab = f"{style.label(a)}: {cap:.0%} capture" + (f" at i = {ds.capture_mean.sel(algorithm=a).item():.0f}" if cap > 0 else "")
        _line(ax, ds.iteration.values, ds.centroid_distance.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.3, label=lab)
        if base is not None:
            _line(ax, base.iteration.values, base.centroid_distance.sel(algorithm=a).values, a, styles[a], j, len(algs),
                  lw=1.0, ls="--", alpha=0.8)
    if base is not None:
        ax.plot([], [], color="0.3", ls="--", label=f"dashed: same seed, {WITHOUT['pursuit']}")
    ax.axhline(ds.attrs["capture_radius"], color="k", lw=0.8, ls=":", label=f"capture radius {ds.attrs['capture_radius']:g}")
    ax.set_yscale("log")
    _finish(ax, ITERATION, f"centroid distance {style.SYMBOLS['centroid_distance']} ({DISTANCE})",
            f"(c) centroid distance (run mean); dashed: {WITHOUT['pursuit']}")
    return fig


def _msd_beside(ds, base, change: str, what: str):
    """A two-panel world figure: (a) the MSD, dashed the same seed without ``change``; the caller
    draws panel (b). Returns (figure, panel (b)'s axes, algorithm names, their styles)."""
    fig = _figure(11, 5.2)
    axes = [fig.add_subplot(1, 2, k + 1) for k in range(2)]
    _msd_panel(axes[0], ds, base, f"(a) {what}; dashed: {WITHOUT[change]}", f"dashed: same seed, {WITHOUT[change]}")
    algs = [str(a) for a in ds.algorithm.values]
    return fig, axes[1], algs, style.styles(algs)


def faults_figure(ds, base) -> Figure:
    """Faults: (a) MSD over the live honest nodes, dashed the same seed with nothing failing; (b) the
    live fraction and the largest connected component's fraction of the live nodes.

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
    fig, ax, algs, styles = _msd_beside(ds, base, "faults", "MSD over live nodes")
    for j, a in enumerate(algs):
        _line(ax, ds.iteration.values, ds.component.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.2,
              label=f"largest component, {style.label(a)}")
    ax.plot(ds.iteration, ds.live_fraction.isel(algorithm=0), color="k", lw=1.6, ls="--", label="live fraction")
    ax.set_ylim(0, 1.05)
    _finish(ax, ITERATION, "share of the nodes (fraction)", "(b) live nodes and connectivity (run mean)")
    return fig


def links_figure(ds, base) -> Figure:
    """Imperfect links: (a) MSD, dashed the same seed over perfect, synchronous links; (b) the bits
    sent per iteration on broadcast links (solid) and unicast links (dotted).

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with the change (``msd_db``, ``bits_broadcast``, ``bits_unicast``).
    base : xarray.Dataset or None
        The same scenario without the change (same seed), drawn dashed.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, ax, algs, styles = _msd_beside(ds, base, "links", "network MSD")
    for j, a in enumerate(algs):
        _line(ax, ds.iteration.values, ds.bits_broadcast.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.3,
              label=style.label(a))
        _line(ax, ds.iteration.values, ds.bits_unicast.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.0, ls=":")
    ax.plot([], [], color="0.3", ls="-", label="broadcast links")
    ax.plot([], [], color="0.3", ls=":", label="unicast links")
    ax.set_yscale("log")
    _finish(ax, ITERATION, "bits per iteration (whole network)", "(b) what the exchanges cost (run mean)")
    return fig


def attack_figure(ds, base) -> Figure:
    """Adversaries: MSD of the honest nodes for every combiner, (a) under attack and (b) on the same
    seed with nobody lying, side by side on one MSD scale (so neither panel's curves cross the other's).

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with the change (``msd_db`` of the honest nodes).
    base : xarray.Dataset or None
        The same scenario without the change (same seed), drawn in panel (b).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    algs = [str(a) for a in ds.algorithm.values]
    styles = style.styles(algs)
    fig = _figure(12.4 if base is not None else 8.6, 4.8)
    panels = [(ds, "(a) under attack")] + ([(base, f"(b) same seed, {WITHOUT['attack']}")] if base is not None else [])
    axes = []
    for k, (d, title) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), k + 1, sharey=axes[0] if axes else None)
        for j, a in enumerate(algs):
            if a in d.algorithm.values:
                _line(ax, d.iteration.values, d.msd_db.sel(algorithm=a).values, a, styles[a], j, len(algs), lw=1.3)
        _finish(ax, ITERATION, _db_label("network MSD", _kind(ds)), title, where=None)
        axes.append(ax)
    fig.suptitle("MSD of the honest nodes", fontsize=10)
    axes[-1].legend(handles=[_key(a, styles[a], j) for j, a in enumerate(algs)], loc="upper left",
                    bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize=MIN_FONT)
    return fig


OPTIMUM = "dotted: the step minimising\nthe tracking MSD (theory)"


def tracking_figure(sweep) -> Figure:
    """Tracking MSD against the step size: theory curves (exact tier), simulated points with +-2 SE
    bars, and the step that minimises the theory's tracking MSD; the legend names each algorithm
    once and says what lines, points and dotted lines are.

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
    styles = style.styles(names)
    handles = []
    for j, s in enumerate(names):
        st = styles[s]
        grid = sweep.mu_grid.values
        _line(ax, grid, 10 * np.log10(sweep.msd_theory_grid.sel(algorithm=s).values), s, st, j, len(names))
        m, se = sweep.msd_steady.sel(algorithm=s).values, sweep.msd_steady_se.sel(algorithm=s).values
        ax.errorbar(sweep.mu.values, 10 * np.log10(m), yerr=[10 * np.log10(m / np.maximum(m - 2 * se, m * 1e-3)),
                                                              10 * np.log10((m + 2 * se) / m)],
                    fmt=st["marker"], color=st["color"], mfc=_face(st, j), ms=6, capsize=2, ls="none", gid=s)
        ax.axvline(sweep.mu_opt.sel(algorithm=s).item(), color=st["color"], lw=0.8, ls=":", label=OPTIMUM)
        handles.append(_key(s, st, j))
    handles += [Line2D([], [], color="0.3", lw=1.4, label="lines: exact theory"),
                Line2D([], [], color="0.3", marker="|", ls="none", ms=9, mew=1.2,  # an error bar
                       label="points with bars ±2 SE: simulated"),
                Line2D([], [], color="0.3", lw=0.8, ls=":", label=OPTIMUM)]
    mu = style.SYMBOLS["mu"]
    ax.set_xscale("log")
    ax.set_xlabel(f"step size {mu} (dimensionless)")
    ax.set_ylabel(_db_label("steady-state tracking MSD", "static", "msd_steady"))
    ax.set_title(f"Random walk of {style.SYMBOLS['target_start']}, data.q2 = {sweep.attrs['q2']:g}: "
                 "too small a step lags, too large a step is noisy", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    _legend(ax, handles)
    return fig


# ---- a swarm that splits between targets -----------------------------------------------------------

#: the colour of task j (the nodes that measure target j) in the split figure and the explorer: ColorBrewer's
#: Dark2, none of them an algorithm's colour (diffswarm.style takes those from tab10)
TASK_COLORS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d")


def task_color(j: int) -> str:
    """The colour of task j (target j's nodes), repeating after :data:`TASK_COLORS`.

    Parameters
    ----------
    j : int
        The task (target) index.

    Returns
    -------
    str
        A hex colour.
    """
    return TASK_COLORS[int(j) % len(TASK_COLORS)]


def split_figure(ds) -> Figure:
    """A swarm with several targets (``targets.list``): (a, b, ...) each algorithm's node positions
    at the snapshots of the first run, coloured by task (the target a node measures), fading from
    the first snapshot to the last, with the targets' paths; then (c) cluster purity, (d) the MSD of
    each target's nodes and (e) the fraction of the nodes at each target, run means.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result with several targets (``positions``, ``targets_path``, ``node_task``,
        ``purity``, ``msd_target_db``, ``at_target``, ``split_time``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    algs = [str(a) for a in ds.algorithm.values]
    styles = style.styles(algs)
    n = len(algs)
    fig = _figure(max(4.6 * n, 13.8), 9.8)
    grid = fig.add_gridspec(2, max(n, 3))
    task = ds.node_task.values
    T = ds.sizes["task"]
    snaps = ds.snapshot.values
    letters = iter("abcdefghijklmnopqrstuvwxyz")
    tasks = [Line2D([], [], color=task_color(j), marker="o", ls="none", ms=5, label=f"nodes of target {j}") for j in range(T)]
    targets = [Line2D([], [], color=style.TARGET["color"], marker=style.TARGET["marker"], ls="none", ms=9, mfc="none", mew=1.4,
                      label="targets"),
               Line2D([], [], color=style.TARGET["color"], lw=1.0, ls="--", label="target paths")]
    first = None
    pts = np.concatenate([ds.positions.values[..., :2].reshape(-1, 2), ds.targets_path.values[..., :2].reshape(-1, 2)])
    pts = pts[np.isfinite(pts).all(axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max((hi - lo).max() / 2 * 1.08, 5.0)  # one square view for every panel
    for j, a in enumerate(algs):
        ax = fig.add_subplot(grid[0, j])
        first = first or ax
        pos = ds.positions.sel(algorithm=a).values  # (snapshot, node, dim)
        for q in range(len(snaps)):
            alpha = 0.25 + 0.75 * (q + 1) / len(snaps)
            ax.scatter(pos[q, :, 0], pos[q, :, 1], s=9, c=[task_color(t) for t in task], alpha=alpha, lw=0, gid=a, zorder=2)
        tp = ds.targets_path.sel(algorithm=a).values  # (iteration, task, dim)
        for t in range(T):  # hollow and under the nodes: a swarm at its target stays visible
            ax.plot(tp[:, t, 0], tp[:, t, 1], color=style.TARGET["color"], lw=1.0, ls="--", gid="target", zorder=1)
            ax.plot(tp[-1, t, 0], tp[-1, t, 1], color=style.TARGET["color"], marker=style.TARGET["marker"], ms=12, mfc="none",
                    mew=1.4, ls="none", gid="target", zorder=1)
        st = ds.split_time.sel(algorithm=a).values
        ended = np.isfinite(st).mean()
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal", adjustable="box")
        _finish(ax, X1, X2, f"({next(letters)}) {style.label(a)}\nsnapshots i = {', '.join(str(i) for i in snaps)}; "
                f"{ended:.0%} of runs end split", where=None)
        ax.title.set_color(styles[a]["color"])
    if n < grid.ncols:  # the swarm panels' legend in the free cell beside them
        key = fig.add_subplot(grid[0, n:])
        key.axis("off")
        key.legend(handles=tasks + targets, loc="center", fontsize=MIN_FONT, title="the swarm panels", title_fontsize=MIN_FONT)
    else:
        _legend(first, tasks + targets, where="below", ncols=min(T + 2, 4))
    it = ds.iteration.values
    ax = fig.add_subplot(grid[1, 0])
    handles = []
    for j, a in enumerate(algs):
        y, se = ds.purity.sel(algorithm=a).values, ds.purity_se.sel(algorithm=a).values
        ax.fill_between(it, y - 2 * se, y + 2 * se, color=styles[a]["color"], alpha=style.BAND_ALPHA, lw=0, gid=a)
        _line(ax, it, y, a, styles[a], j, n)
        pf = ds.purity_final.sel(algorithm=a).item()
        swatch = Patch(facecolor=styles[a]["color"], alpha=style.BAND_ALPHA, lw=0)
        handles.append((swatch, _key(a, styles[a], j, label=f"{style.label(a)}: {pf:.3f} at the end")))
    ax.set_ylim(0, 1.05)
    _finish(ax, ITERATION, "purity (fraction of combining links)", f"({next(letters)}) cluster purity: links within a task",
            where=None)
    _legend(ax, handles, where="below", title=SE_BAND, labels=[h[1].get_label() for h in handles], alignment="left")
    ax = fig.add_subplot(grid[1, 1])
    dashes = ("-", "--", ":", "-.")
    for j, a in enumerate(algs):
        for t in range(T):
            _line(ax, it, ds.msd_target_db.sel(algorithm=a, task=t).values, a, styles[a], j, n, ls=dashes[t % 4], lw=1.2)
    handles = [_key(a, styles[a], j) for j, a in enumerate(algs)]
    handles += [Line2D([], [], color="0.3", ls=dashes[t % 4], label=f"target {t}'s nodes") for t in range(T)]
    _finish(ax, ITERATION, _db_label("MSD", _kind(ds), "msd_target"), f"({next(letters)}) MSD of each target's nodes",
            handles=handles)
    ax = fig.add_subplot(grid[1, 2])
    for j, a in enumerate(algs):
        for t in range(T):
            _line(ax, it, ds.at_target.sel(algorithm=a, task=t).values, a, styles[a], j, n, ls=dashes[t % 4], lw=1.2)
    handles = [_key(a, styles[a], j) for j, a in enumerate(algs)]
    handles += [Line2D([], [], color="0.3", ls=dashes[t % 4], label=f"at target {t}") for t in range(T)]
    ax.set_ylim(0, 1.05)
    _finish(ax, ITERATION, "share of the nodes (fraction)",
            f"({next(letters)}) nodes within the capture radius {ds.attrs['capture_radius']:g} of each target", handles=handles)
    return fig


# ---- writers -------------------------------------------------------------------------------------

#: the figure of each kind of change (diffswarm.pursuit.KINDS): file stem, figure function
WORLD_FIGURES = {"pursuit": ("fig_pursuit", pursuit_figure), "faults": ("fig_faults", faults_figure),
                 "attack": ("fig_attack", attack_figure), "links": ("fig_links", links_figure)}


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
