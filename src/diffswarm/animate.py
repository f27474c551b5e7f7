"""Animations of a mobile swarm from its recorded frames (``simulation.record_every``).

A results file of ``diffswarm run`` or ``reproduce`` with ``simulation.record_every = k > 0``
holds the first run's x_{k,i} and v_{k,i} at i = 0, k, 2k, ... (``frame_positions``,
``frame_velocities``, coordinate ``frame_iteration``), and every run file holds that run's
``target_path`` and ``centroid_path`` at every iteration. A frame shows one panel per algorithm,
all with the same axes limits, which follow the swarm and the target: the nodes and their
headings, the target w°(i), its trail so far and its whole path, and the centroid's trail. Swarms
of ``density_nodes`` nodes or more are drawn as a 2-D histogram instead of markers. Each algorithm
has the colour, marker and name of :mod:`diffswarm.style` (those of the figures and the explorer),
the axes are labelled with their units, and the legend below the panels has an entry for every
kind of artist drawn.

Figures are ``matplotlib.figure.Figure`` objects on an Agg canvas: no pyplot, no backend is
chosen. GIFs are written by Pillow; MP4s by the ffmpeg inside the ``imageio-ffmpeg`` package
(``pip install 'diffswarm[video]'``), and without it a GIF is written beside the requested path.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from . import style
from .errors import ConfigError, DiffswarmError, OutputExistsError

#: swarms of this many nodes or more are drawn as a density image (2-D histogram)
DENSITY_NODES = 10_000

#: bins per axis of the density image
DENSITY_BINS = 160

#: output formats, by suffix
FORMATS = (".gif", ".mp4")

MAX_FPS = 100.0  # GIF frame durations are whole hundredths of a second

PANEL_INCHES = (4.8, 5.0)  # width, height of one algorithm's panel


# ----------------------------------------------------------------------------------------------
# reading and checking


def frames(ds_or_path, run: int = 0) -> xr.Dataset:
    """The recorded frames of a results file or Dataset, checked: a Dataset without a ``point``
    dimension holding ``frame_positions``/``frame_velocities`` (algorithm, frame, node, dim),
    ``frame_iteration`` and the first run's ``target_path`` and ``centroid_path``; frames that no
    algorithm reached (after a divergence) are dropped. Only the first run is recorded, so
    ``run`` must be 0 (the first recorded run: run id ``attrs['snapshot_run']``).

    Parameters
    ----------
    ds_or_path : xarray.Dataset, str or path
        A mobile result, or the path of its results file.
    run : int
        The recorded run; must be 0.

    Returns
    -------
    xarray.Dataset
        The result with ``frame_positions``, ``frame_velocities`` (algorithm, frame, node, dim),
        ``frame_iteration``, ``target_path`` and ``centroid_path`` (algorithm, iteration, dim).
    """
    ds, where = _open(ds_or_path)
    if "target_path" not in ds or "centroid_path" not in ds or "algorithm" not in ds.dims:
        raise ConfigError("results", f"{where} is not a mobile results file (of diffswarm run or reproduce): "
                          "it has no target_path, centroid_path or algorithm")
    if "frame_positions" not in ds or "frame_iteration" not in ds.coords:
        raise ConfigError("simulation.record_every", f"{where} has no recorded frames: simulate with "
                          "simulation.record_every = k > 0, e.g. --set simulation.record_every=10")
    if "point" in ds.dims:
        if ds.sizes["point"] != 1:
            raise ConfigError("results", f"{where} holds {ds.sizes['point']} points (simulate_batch); "
                              "pass one of them, ds.isel(point=p)")
        ds = ds.isel(point=0, drop=True)
    if isinstance(run, bool) or not isinstance(run, (int, np.integer)):
        raise ConfigError("run", f"must be an integer, got {run!r}")
    if run != 0:
        raise ConfigError("run", f"must be 0: {where} records the frames of one run only (run id "
                          f"{ds.attrs.get('snapshot_run', 0)}, the first simulated), got {run}")
    reached = np.isfinite(ds.frame_positions.values).any(axis=(0, 2, 3))
    if not reached.any():
        raise ConfigError("results", f"{where}: no recorded frame has a finite position (the run diverged at once)")
    return ds.isel(frame=np.flatnonzero(reached))


def _open(ds_or_path):
    if isinstance(ds_or_path, xr.Dataset):
        return ds_or_path, "the Dataset"
    if not isinstance(ds_or_path, (str, os.PathLike)):
        raise TypeError(f"animate: expected an xarray Dataset or a path, got {type(ds_or_path).__name__}")
    p = Path(ds_or_path)
    if not p.is_file():
        raise ConfigError("results", f"no results file at {p}")
    from .core.dataset import load

    try:
        return load(p), str(p)
    except (OSError, ValueError, TypeError) as exc:  # not NetCDF, or not one xarray reads
        raise ConfigError("results", f"{p} is not a diffswarm results file (NetCDF): {str(exc).splitlines()[0][:120]}") from None


def _check_fps(fps):
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) \
            or not math.isfinite(fps) or not 0 < fps <= MAX_FPS:
        raise ConfigError("fps", f"must be a number > 0 and <= {MAX_FPS:g} (frames per second), got {fps!r}")
    return float(fps)


def _check_dpi(dpi):
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or not 20 <= dpi <= 600:
        raise ConfigError("dpi", f"must be an integer >= 20 and <= 600, got {dpi!r}")
    return int(dpi)


def _check_density(n):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError("density_nodes", f"must be an integer >= 1, got {n!r}")
    return int(n)


def _check_out(out, force):
    if not isinstance(out, (str, os.PathLike)):
        raise ConfigError("out", f"must be a file name ending in .gif or .mp4, got {out!r}")
    if not isinstance(force, bool):
        raise ConfigError("force", f"must be True or False, got {force!r}")
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ConfigError("out", f"must end in .gif or .mp4, got {str(out)!r}")
    if out.is_dir():
        raise OutputExistsError(f"{out} is a folder, not an animation file")
    from .core.outputs import check_file

    check_file(out, "out")  # a missing parent, a parent that is a file, or one nothing can be written in
    if out.exists() and not force:
        raise OutputExistsError(f"{out} exists; pass --force to overwrite")
    return out


# ----------------------------------------------------------------------------------------------
# the frames


def _views(ds) -> np.ndarray:
    """(F, 2, 2) [lo, hi] x-y limits per frame: a square around every algorithm's nodes and the
    target, padded, its centre and size smoothed over +-3 frames (so the zoom does not jitter) and
    then widened where needed to hold the frame's own box (so no node is cut off)."""
    x = ds.frame_positions.values[..., :2]  # (A, F, N, 2)
    tgt = ds.target_path.values[:, :, :2][:, ds.frame_iteration.values]  # (A, F, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: an algorithm not reached
        lo = _fill(np.fmin(np.nanmin(x, axis=(0, 2)), np.nanmin(tgt, axis=0)))
        hi = _fill(np.fmax(np.nanmax(x, axis=(0, 2)), np.nanmax(tgt, axis=0)))
    centre = _smooth((lo + hi) / 2)
    half = _smooth(np.max(hi - lo, axis=1, keepdims=True) / 2 * 1.12 + 3.0)[:, 0]
    need = np.max(np.maximum(hi - centre, centre - lo), axis=1) * 1.05 + 2.0
    half = np.maximum(half, need)
    return np.stack([centre - half[:, None], centre + half[:, None]], axis=1)


def _smooth(a, width: int = 3):
    """Moving average of (F, d) over +-width frames (edges repeated)."""
    w = min(width, len(a) - 1)
    if w <= 0:
        return a
    pad = np.pad(a, ((w, w), (0, 0)), mode="edge")
    kernel = np.ones(2 * w + 1) / (2 * w + 1)
    return np.stack([np.convolve(pad[:, d], kernel, mode="valid") for d in range(a.shape[1])], axis=1)


def _fill(a):
    """Fill frames with NaN limits (an algorithm not reached) from the nearest frame before or after."""
    a = a.copy()
    ok = np.isfinite(a).all(axis=1)
    if not ok.any():
        return np.zeros_like(a)
    idx = np.where(ok, np.arange(len(a)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = np.flatnonzero(ok)[0]
    return a[idx]


class _Scene:
    """One figure (one panel per algorithm) and its artists, redrawn frame by frame by :meth:`show`."""

    def __init__(self, ds, dpi: int, density_nodes: int):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.ds = ds
        self.algs = [str(a) for a in ds.algorithm.values]
        A = len(self.algs)
        self.N = ds.sizes["node"]
        self.density = self.N >= density_nodes
        self.views = _views(ds)
        self.its = ds.frame_iteration.values
        self.target = ds.target_path.values[..., :2]  # (A, T, 2)
        self.centroid = ds.centroid_path.values[..., :2]
        # even pixel sizes: libx264's yuv420p needs them
        w_px = 2 * round(PANEL_INCHES[0] * A * dpi / 2)
        h_px = 2 * round(PANEL_INCHES[1] * dpi / 2)
        self.fig = Figure(figsize=(w_px / dpi, h_px / dpi), dpi=dpi)
        FigureCanvasAgg(self.fig)
        self.size = (w_px, h_px)
        self.panels = []
        axes = self.fig.subplots(1, A, squeeze=False)[0]
        proj = " (x-y projection)" if ds.sizes["dim"] > 2 else ""
        looks = style.styles(self.algs)
        tc = style.TARGET["color"]
        for a, ax in zip(self.algs, axes):
            colour, marker = looks[a]["color"], looks[a]["marker"]
            p = {"ax": ax}
            ax.set_aspect("equal", adjustable="box")
            ax.grid(alpha=0.3)
            ax.set_title(style.label(a) + proj, fontsize=9, color=colour)
            ax.set_xlabel(style.POSITION[0], fontsize=8)
            ax.set_ylabel(style.POSITION[1], fontsize=8)
            ax.tick_params(labelsize=7)
            j = self.algs.index(a)
            path = self.target[j]
            ax.plot(path[:, 0], path[:, 1], ls=":", lw=0.8, color="0.5", label="target path (whole run)")
            p["target_trail"], = ax.plot([], [], lw=1.2, color=tc, label=r"target trail $w^\circ(0..i)$")
            p["centroid_trail"], = ax.plot([], [], lw=1.2, color=colour, alpha=0.8, label="centroid trail")
            if self.density:
                p["image"] = ax.imshow(np.zeros((2, 2)), origin="lower", cmap="magma_r", interpolation="nearest",
                                       extent=(0, 1, 0, 1), aspect="auto", zorder=1, label="node density (log)")
                p["heading"] = ax.quiver([0.0], [0.0], [0.0], [0.0], color=colour, angles="xy", scale_units="width",
                                         scale=8, width=0.012, zorder=4, label="mean heading")
            else:
                ms = max(2.0, min(14.0, 600 / max(self.N, 1) ** 0.5))
                p["nodes"] = ax.scatter(np.zeros(self.N), np.zeros(self.N), s=ms, color=colour, marker=marker, zorder=3,
                                        label=r"nodes $x_k$", lw=0)
                p["heading"] = ax.quiver(np.zeros(self.N), np.zeros(self.N), np.zeros(self.N), np.zeros(self.N),
                                         color=colour, angles="xy", scale_units="width", scale=30,
                                         width=0.004, alpha=0.7, zorder=3, label=r"headings $v_k/|v_k|$")
            p["target"] = ax.scatter([0.0], [0.0], marker=style.TARGET["marker"], s=50, color=tc, zorder=5,
                                     label=r"target $w^\circ(i)$")
            p["status"] = ax.text(0.02, 0.02, "", transform=ax.transAxes, fontsize=7, color="0.3")
            self.panels.append(p)
        self.legend = self.fig.legend(handles=_legend_handles(self.panels[0]), loc="lower center", ncols=3 if A == 1 else 6,
                                      fontsize=7, frameon=False, title="colour and marker: the panel's algorithm",
                                      title_fontsize=7, markerscale=1.5)
        self.counter = self.fig.suptitle("", fontsize=10)
        self.fig.subplots_adjust(left=0.1 / A ** 0.5, right=0.98, bottom=0.2 if A == 1 else 0.16, top=0.88,
                                 wspace=0.3)

    def show(self, f: int):
        """Draw frame f (an index into the recorded frames)."""
        i = int(self.its[f])
        (x0, y0), (x1, y1) = self.views[f]
        for j, p in enumerate(self.panels):
            ax = p["ax"]
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            x = self.ds.frame_positions.values[j, f, :, :2]
            v = self.ds.frame_velocities.values[j, f, :, :2]
            reached = np.isfinite(x).all()
            p["status"].set_text("" if reached else "diverged before this iteration")
            p["target_trail"].set_data(self.target[j, : i + 1, 0], self.target[j, : i + 1, 1])
            p["centroid_trail"].set_data(self.centroid[j, : i + 1, 0], self.centroid[j, : i + 1, 1])
            p["target"].set_offsets(self.target[j, i : i + 1] if np.isfinite(self.target[j, i]).all() else np.empty((0, 2)))
            if not reached:
                x = np.full_like(x, np.nan)
                v = np.zeros_like(v)
            speed = np.linalg.norm(v, axis=1, keepdims=True)
            head = np.divide(v, speed, out=np.zeros_like(v), where=speed > 0)  # direction only: the length is fixed
            if self.density:
                ok = np.isfinite(x).all(axis=1)
                H, _, _ = np.histogram2d(x[ok, 0], x[ok, 1], bins=DENSITY_BINS, range=[[x0, x1], [y0, y1]])
                img = np.log1p(H.T)
                p["image"].set_data(np.ma.masked_equal(img, 0))
                p["image"].set_extent((x0, x1, y0, y1))
                p["image"].set_clim(0, max(float(img.max()), 1e-9))
                c = np.nanmean(x, axis=0) if ok.any() else np.zeros(2)
                mean_v = v[ok].mean(axis=0) if ok.any() else np.zeros(2)
                n = np.linalg.norm(mean_v)
                p["heading"].set_offsets(c[None])
                p["heading"].set_UVC(*(mean_v / n if n > 0 else np.zeros(2)))
            else:
                p["nodes"].set_offsets(x)
                p["heading"].set_offsets(np.nan_to_num(x))
                p["heading"].set_UVC(head[:, 0], head[:, 1])
        self.counter.set_text(f"iteration i = {i}   (frame {f + 1} / {len(self.its)}, run "
                              f"{self.ds.attrs.get('snapshot_run', 0)}, {self.N} nodes"
                              + (", density" if self.density else "") + ")")


def _legend_handles(panel) -> list:
    """One legend handle per artist of a panel, in drawing order; a quiver and an image (which a
    legend cannot draw) by a stand-in of their colour, under their own label."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.quiver import Quiver

    ax = panel["ax"]
    out = []
    for artist in [*ax.lines, *ax.collections, *ax.images]:
        name = artist.get_label()
        if name.startswith("_"):
            continue
        if isinstance(artist, Quiver):
            out.append(Line2D([], [], ls="none", marker=r"$\rightarrow$", ms=9, color=artist.get_facecolor()[0], label=name))
        elif artist in ax.images:
            out.append(Patch(color=artist.cmap(0.7), label=name))
        else:
            out.append(artist)
    return out


def frame_figure(ds_or_path, frame: int = 0, run: int = 0, *, dpi: int = 80, density_nodes: int = DENSITY_NODES):
    """The matplotlib Figure (Agg canvas, no pyplot) of recorded frame ``frame`` (an index into the
    frames; negative counts from the end): one panel per algorithm, same axes limits.

    Parameters
    ----------
    ds_or_path : xarray.Dataset, str or path
        A mobile result with recorded frames, or its results file.
    frame : int
        Index of the frame (negative counts from the end).
    run : int
        The recorded run; must be 0.
    dpi : int
        Resolution, 20 to 600.
    density_nodes : int
        From this many nodes on, draw a 2-D histogram instead of markers.

    Returns
    -------
    matplotlib.figure.Figure
        The frame.
    """
    ds = frames(ds_or_path, run)
    dpi, density_nodes = _check_dpi(dpi), _check_density(density_nodes)
    F = ds.sizes["frame"]
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or not -F <= frame < F:
        raise ConfigError("frame", f"must be an integer from {-F} to {F - 1} ({F} frames), got {frame!r}")
    scene = _Scene(ds, dpi, density_nodes)
    scene.show(int(frame) % F)
    return scene.fig


# ----------------------------------------------------------------------------------------------
# writing


def animate(ds_or_path, out="swarm.gif", run: int = 0, fps: float = 10, force: bool = False, *,
            dpi: int = 80, density_nodes: int = DENSITY_NODES, progress: bool = False) -> Path:
    """Write the animation of the recorded frames (``simulation.record_every``) of a results file
    or Dataset to ``out`` (.gif, or .mp4 with imageio-ffmpeg; without it, the .gif beside it, said on
    stderr) at ``fps`` frames per second, and return the path written. The file is written whole
    (a temporary file, then a rename) and an existing one is replaced only with ``force``.

    Parameters
    ----------
    ds_or_path : xarray.Dataset, str or path
        A mobile result with recorded frames, or its results file.
    out : str or path
        The output file, .gif or .mp4.
    run : int
        The recorded run; must be 0.
    fps : float
        Frames per second, up to ``MAX_FPS``.
    force : bool
        Replace an existing file.
    dpi : int
        Resolution, 20 to 600.
    density_nodes : int
        From this many nodes on, draw a 2-D histogram instead of markers.
    progress : bool
        Show a progress bar.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    out = _check_out(out, force)
    fps, dpi, density_nodes = _check_fps(fps), _check_dpi(dpi), _check_density(density_nodes)
    ds = frames(ds_or_path, run)
    exe = None
    if out.suffix.lower() == ".mp4":
        try:
            import imageio_ffmpeg

            exe = imageio_ffmpeg.get_ffmpeg_exe()
        except (ImportError, RuntimeError):
            gif = _check_out(out.with_suffix(".gif"), force)
            print(f"diffswarm: imageio-ffmpeg is not installed (pip install 'diffswarm[video]'): writing {gif} "
                  f"instead of {out}", file=sys.stderr)
            out = gif
    scene = _Scene(ds, dpi, density_nodes)
    from .core import progress as progress_bar
    from .core.outputs import write_file

    bar = progress_bar.bar(ds.sizes["frame"], "animate", progress)
    try:
        return write_file(out, lambda tmp: _write(scene, tmp, out, fps, dpi, exe, bar))
    finally:
        bar.close()


def _write(scene: _Scene, path: Path, out: Path, fps: float, dpi: int, exe: str | None, bar):
    import matplotlib
    from matplotlib import animation

    if exe is None:
        writer = animation.PillowWriter(fps=fps)
    else:
        writer = animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p", "-loglevel", "error"])
    with matplotlib.rc_context({"animation.ffmpeg_path": exe or matplotlib.rcParams["animation.ffmpeg_path"]}):
        try:
            with writer.saving(scene.fig, str(path), dpi):
                for f in range(len(scene.its)):
                    scene.show(f)
                    writer.grab_frame()
                    bar.update()
        except (OSError, RuntimeError, ValueError) as exc:  # a full disk, a broken ffmpeg pipe
            raise DiffswarmError(f"could not write {out}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None


def cli_animate(args) -> int:
    """``diffswarm animate``: write the animation and say where (unless --quiet); 0 on success.

    Parameters
    ----------
    args : argparse.Namespace
        ``results``, ``out``, ``run``, ``fps``, ``force`` and ``quiet``.

    Returns
    -------
    int
        The exit status, 0.
    """
    try:
        path = animate(args.results, out=args.out, run=args.run, fps=args.fps, force=args.force,
                       progress=not args.quiet)
    except ConfigError as exc:
        if exc.path in ("run", "fps", "out"):  # the CLI's own flags
            raise ConfigError("--" + exc.path, str(exc).split(": ", 1)[1]) from None
        raise
    if not args.quiet:
        print(f"wrote {path}", file=sys.stderr)
    return 0


__all__ = ["DENSITY_NODES", "animate", "cli_animate", "frame_figure", "frames"]
