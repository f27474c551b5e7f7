"""The figures of the seed paper (Figs. 2-5), drawn from a results Dataset."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed (CI, servers)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .algorithms import ALGORITHMS  # noqa: E402

_STYLE = {"atc": dict(color="tab:blue", marker="*"), "proposed": dict(color="tab:red", marker="o"),
          "vss": dict(color="tab:green", marker="^"), "selective": dict(color="tab:purple", marker="s"),
          "noncooperative": dict(color="tab:gray", marker="x"), "atc-adaptive": dict(color="tab:orange", marker="D"),
          "atc-median": dict(color="tab:brown", marker="v"), "atc-trimmed": dict(color="tab:olive", marker="P"),
          "cta": dict(color="tab:cyan", marker="<"), "centralized": dict(color="k", marker=">")}


def _label(name):
    return ALGORITHMS[name].label if name in ALGORITHMS else name


def _curve_figure(ds, var, ylabel, title, path, band=None, band_label=None):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    it = ds.iteration.values
    curves = {a: ds[var].sel(algorithm=a).values for a in ds.algorithm.values}
    finite = np.concatenate([y[np.isfinite(y)] for y in curves.values()] or [np.zeros(1)])
    span = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    pad = 0.1 * (span[1] - span[0] or 1.0)
    for k, (a, y) in enumerate(curves.items()):
        ax.plot(it, y, color=_STYLE.get(a, {}).get("color"), label=_label(a), lw=1.4)
        if band is not None:  # clipped to the curves' own range, so a wide band never sets the axis
            lo, hi = (np.clip(b, span[0] - pad, span[1] + pad) for b in band(ds, a))
            ax.fill_between(it, lo, hi, color=_STYLE.get(a, {}).get("color"), alpha=0.2, lw=0,
                            label=band_label if k == 0 else None)
    ax.set_xlabel("iteration i")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def _msd_band(ds, a):
    """+-2 SE of the run mean on the dB scale (delta method: SE of 10 log10 m is (10 / ln 10) SE / m),
    so the band is symmetric in dB and never runs to -inf where m - 2 SE <= 0."""
    m, se = ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values
    with np.errstate(invalid="ignore", divide="ignore"):
        half = 2 * (10 / np.log(10)) * se / m
        return 10 * np.log10(m) - half, 10 * np.log10(m) + half


MSD_BAND = "±2 SE of the run mean (dB, delta method)"


def fig_msd(ds, path):
    """Fig. 2: transient network MSD in dB (band: +-2 standard errors of the run average)."""
    return _curve_figure(ds, "msd_db", "network MSD (dB)",
                         f"Transient network MSD, w° = {np.round(ds.target.values, 1).tolist()}, {ds.attrs['runs']} runs",
                         path, band=_msd_band, band_label=MSD_BAND)


def fig_step_size(ds, path):
    """Fig. 4: network-average step size mu-bar_i."""
    return _curve_figure(ds, "step_size", r"$\bar\mu_i$", "Network-average step size", path)


def fig_neighbors(ds, path):
    """Fig. 5: average number of (other) nodes each node combines from."""
    return _curve_figure(ds, "neighbors", "mean |N_k| - 1", "Average number of neighbours per node", path)


def fig_maneuvers(ds, path):
    """Fig. 3: the swarm of the first run at the snapshot iterations, heading arrows, target marked."""
    snaps = ds.snapshot.values
    n = max(1, len(snaps))
    cols = 2 if n > 1 else 1
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.2 * cols, 4.8 * rows), squeeze=False)
    w_o = ds.target.values
    w_path = ds.target_path.values[0] if "target_path" in ds else None  # w°(i) of the first run
    allx = ds.positions.values[..., :2]
    finite = allx[np.isfinite(allx).all(-1)]
    lo = np.minimum(finite.min(0) if finite.size else 0, w_o[:2]) - 8
    hi = np.maximum(finite.max(0) if finite.size else 0, w_o[:2]) + 8
    for j, ax in enumerate(axes.flat):
        if j >= n or not len(snaps) or not np.isfinite(ds.positions.values[:, j]).any():
            ax.axis("off")
            if not len(snaps):
                ax.set_title("no snapshots in this run (simulation.snapshots = [])", fontsize=10)
            elif j < n:
                ax.set_title(f"i = {snaps[j]}: not reached", fontsize=10)
            continue
        if w_path is not None and np.isfinite(w_path[snaps[j]]).all():
            w_o = w_path[snaps[j]]
        inset = ax.inset_axes([0.56, 0.04, 0.42, 0.42])
        centre = np.nanmean(ds.positions.values[:, j, :, :2].reshape(-1, 2), axis=0)
        for a in ds.algorithm.values:
            x = ds.positions.sel(algorithm=a).values[j][:, :2]
            v = ds.velocities.sel(algorithm=a).values[j][:, :2]
            st = _STYLE.get(a, dict(color=None, marker="."))
            hollow = a != "atc"
            line_marker = st["marker"] in ("x", "+")  # unfilled markers take one colour
            colours = dict(color=st["color"]) if line_marker else dict(
                facecolors="none" if hollow else st["color"], edgecolors=st["color"])
            for target_ax, size in ((ax, 14), (inset, 22)):
                target_ax.scatter(x[:, 0], x[:, 1], s=size, marker=st["marker"], lw=0.8,
                                  label=_label(a) if target_ax is ax else None, **colours)
            speed = np.linalg.norm(v, axis=1, keepdims=True)
            head = np.divide(v, speed, out=np.zeros_like(v), where=speed > 0)  # moving direction only
            inset.quiver(x[:, 0], x[:, 1], head[:, 0], head[:, 1], color=st["color"], angles="xy",
                         scale_units="xy", scale=1.0, width=0.006, alpha=0.6)
        half = 9.0
        inset.set_xlim(centre[0] - half, centre[0] + half)
        inset.set_ylim(centre[1] - half, centre[1] + half)
        inset.set_aspect("equal")
        inset.tick_params(labelsize=6)
        inset.set_title("zoom on the swarm, arrows: heading", fontsize=6)
        if np.all(np.abs(w_o[:2] - centre) < half):
            inset.scatter([w_o[0]], [w_o[1]], marker="s", s=40, color="k")
        ax.indicate_inset_zoom(inset, edgecolor="0.4")
        ax.scatter([w_o[0]], [w_o[1]], marker="s", s=60, color="k", label="target w°")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"({chr(97 + j)}) i = {snaps[j]}", fontsize=10)
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(fontsize=8, loc="upper left")
    proj = " (x-y projection)" if ds.sizes["dim"] > 2 else ""
    fig.suptitle(f"Manoeuvres of the mobile network, run {ds.attrs['snapshot_run']}{proj}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def static_figure(ds, path):
    """A static network: simulated MSD (solid) against the exact theory (dashed), per strategy."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for j, s in enumerate(ds.strategy.values):
        colour = f"C{j}"
        ax.plot(ds.iteration, ds.msd_db.sel(strategy=s), color=colour, lw=1.0, alpha=0.45, label=f"{s} (simulated)")
        th = ds.msd_theory.sel(strategy=s).values
        if np.isfinite(th).any():
            ax.plot(ds.iteration, 10 * np.log10(th), color="k", ls="--", lw=2.4, zorder=3)
            ax.plot(ds.iteration, 10 * np.log10(th), color=colour, ls="--", lw=1.4, zorder=4, label=f"{s} (theory)")
    ax.set_xlabel("iteration i")
    ax.set_ylabel("network MSD (dB)")
    ax.set_title(f"Static network: simulation (solid) and exact theory (dashed), {ds.attrs['runs']} runs", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def _style(a):
    return _STYLE.get(a, dict(color=None, marker="."))


def _finish(ax, xlabel, ylabel, title):
    """The labels, title, grid and legend every world-figure panel carries."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _msd_panel(ax, ds, base, title, base_label):
    """MSD (dB) per algorithm: the scenario (solid) and its baseline (dashed, same seed)."""
    it = ds.iteration.values
    for a in ds.algorithm.values:
        st = _style(a)
        ax.plot(it, ds.msd_db.sel(algorithm=a), color=st["color"], lw=1.3, label=_label(a), marker=st["marker"],
                markevery=max(1, len(it) // 8), ms=5)
        if base is not None and a in base.algorithm.values:
            ax.plot(base.iteration, base.msd_db.sel(algorithm=a), color=st["color"], lw=1.0, ls="--", alpha=0.8)
    if base is not None:
        ax.plot([], [], color="0.3", ls="--", label=base_label)
    _finish(ax, "iteration i", "network MSD (dB)", title)


def pursuit_figure(ds, base, path):
    """A moving target: (a) the target's path and each algorithm's centroid path (first run);
    (b) MSD against w°(i), with the still-target baseline dashed; (c) the centroid distance and
    the capture radius."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    ax = axes[0]
    tp = ds.target_path.values
    ax.plot(tp[0, :, 0], tp[0, :, 1], color="k", lw=2.0, label="target w°(i)")
    for j, a in enumerate(ds.algorithm.values):
        st = _style(a)
        c = ds.centroid_path.sel(algorithm=a).values
        ax.plot(c[:, 0], c[:, 1], color=st["color"], lw=1.2, label=f"centroid, {_label(a)}", marker=st["marker"],
                markevery=max(1, len(c) // 10), ms=5)
        if not np.allclose(tp[j], tp[0], equal_nan=True):  # an evasive target runs from each swarm its own way
            ax.plot(tp[j, :, 0], tp[j, :, 1], color=st["color"], lw=2.0, ls=":")
    ax.scatter(*tp[0, 0, :2], marker="s", color="k", s=40, zorder=5)
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, "x_1", "x_2", f"(a) target and centroid paths, run {ds.attrs.get('snapshot_run', 0)}")
    _msd_panel(axes[1], ds, base, "(b) MSD against w°(i); dashed: the target stands still", "still target (baseline)")
    ax = axes[2]
    for a in ds.algorithm.values:
        st = _style(a)
        cap = ds.captured.sel(algorithm=a).item()
        lab = f"{_label(a)}: {cap:.0%} capture" + (f" at i = {ds.capture_mean.sel(algorithm=a).item():.0f}" if cap > 0 else "")
        ax.plot(ds.iteration, ds.centroid_distance.sel(algorithm=a), color=st["color"], lw=1.3, label=lab)
        if base is not None:
            ax.plot(base.iteration, base.centroid_distance.sel(algorithm=a), color=st["color"], lw=1.0, ls="--", alpha=0.8)
    ax.axhline(ds.attrs["capture_radius"], color="k", lw=0.8, ls=":", label=f"capture radius {ds.attrs['capture_radius']:g}")
    ax.set_yscale("log")
    _finish(ax, "iteration i", "||centroid - w°(i)||", "(c) centroid distance (run mean); dashed: still target")
    return _save(fig, path)


def faults_figure(ds, base, path):
    """Faults: (a) MSD over the live honest nodes, with the fault-free baseline dashed; (b) the live
    fraction and the largest connected component's fraction of the live nodes."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    _msd_panel(axes[0], ds, base, "(a) MSD over live nodes; dashed: nothing fails", "nothing fails (baseline)")
    ax = axes[1]
    for a in ds.algorithm.values:
        st = _style(a)
        ax.plot(ds.iteration, ds.component.sel(algorithm=a), color=st["color"], lw=1.2, label=f"largest component, {_label(a)}")
    ax.plot(ds.iteration, ds.live_fraction.isel(algorithm=0), color="k", lw=1.6, ls="--", label="live fraction")
    ax.set_ylim(0, 1.05)
    _finish(ax, "iteration i", "fraction", "(b) live nodes and connectivity (run mean)")
    return _save(fig, path)


def attack_figure(ds, base, path):
    """Adversaries: MSD of the honest nodes for every combiner, with the attack-free baseline dashed."""
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    _msd_panel(ax, ds, base, "MSD of the honest nodes under attack; dashed: nobody lies", "nobody lies (baseline)")
    return _save(fig, path)


def tracking_figure(sweep, path):
    """Tracking MSD against the step size: theory curves (exact tier), simulated points with +-2 SE."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for j, s in enumerate(sweep.strategy.values):
        c = f"C{j}"
        ax.plot(sweep.mu_grid, 10 * np.log10(sweep.msd_theory_grid.sel(strategy=s)), color=c, lw=1.4, label=f"{s} (theory)")
        m, se = sweep.msd_steady.sel(strategy=s).values, sweep.msd_steady_se.sel(strategy=s).values
        ax.errorbar(sweep.mu.values, 10 * np.log10(m), yerr=[10 * np.log10(m / np.maximum(m - 2 * se, m * 1e-3)),
                                                              10 * np.log10((m + 2 * se) / m)],
                    fmt="o", color=c, ms=5, capsize=2, label=f"{s} (simulated, ±2 SE)")
        best = sweep.mu_opt.sel(strategy=s).item()
        ax.axvline(best, color=c, lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel("step size mu")
    ax.set_ylabel("steady-state tracking MSD (dB)")
    ax.set_title(f"Random walk q2 = {sweep.attrs['q2']:g}: too small a step lags, too large a step is noisy\n"
                 "(dotted: the step that minimises the tracking MSD)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return _save(fig, path)


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


#: the figure of each kind of change (diffswarm.pursuit.KINDS)
WORLD_FIGURES = {"pursuit": ("fig_pursuit.png", pursuit_figure), "faults": ("fig_faults.png", faults_figure),
                 "attack": ("fig_attack.png", attack_figure)}


def world_figures(ds, baselines: dict, out_dir) -> list[Path]:
    out = Path(out_dir)
    return [WORLD_FIGURES[k][1](ds, b, out / WORLD_FIGURES[k][0]) for k, b in baselines.items()]


FIGURES = {"fig2_msd.png": fig_msd, "fig3_maneuvers.png": fig_maneuvers, "fig4_step_size.png": fig_step_size,
           "fig5_neighbors.png": fig_neighbors}


def paper_figures(ds, out_dir) -> list[Path]:
    out = Path(out_dir)
    return [fn(ds, out / name) for name, fn in FIGURES.items()]
