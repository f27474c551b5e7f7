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
          "noncooperative": dict(color="tab:gray", marker="x")}


def _label(name):
    return ALGORITHMS[name].label if name in ALGORITHMS else name


def _curve_figure(ds, var, ylabel, title, path, band=None):
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    it = ds.iteration.values
    for a in ds.algorithm.values:
        y = ds[var].sel(algorithm=a).values
        ax.plot(it, y, color=_STYLE.get(a, {}).get("color"), label=_label(a), lw=1.4)
        if band is not None:
            lo, hi = band(ds, a)
            ax.fill_between(it, lo, hi, color=_STYLE.get(a, {}).get("color"), alpha=0.2, lw=0)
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
    m, se = ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values
    with np.errstate(invalid="ignore", divide="ignore"):
        return 10 * np.log10(np.maximum(m - 2 * se, 1e-300)), 10 * np.log10(m + 2 * se)


def fig_msd(ds, path):
    """Fig. 2: transient network MSD in dB (band: +-2 standard errors of the run average)."""
    return _curve_figure(ds, "msd_db", "network MSD (dB)",
                         f"Transient network MSD, w° = {np.round(ds.target.values, 1).tolist()}, {ds.attrs['runs']} runs",
                         path, band=_msd_band)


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
    allx = ds.positions.values[..., :2]
    finite = allx[np.isfinite(allx).all(-1)]
    lo = np.minimum(finite.min(0) if finite.size else 0, w_o[:2]) - 8
    hi = np.maximum(finite.max(0) if finite.size else 0, w_o[:2]) + 8
    for j, ax in enumerate(axes.flat):
        if j >= n or not len(snaps) or not np.isfinite(ds.positions.values[:, j]).any():
            ax.axis("off")
            if j < n:
                ax.set_title(f"i = {snaps[j]}: not reached", fontsize=10)
            continue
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



FIGURES = {"fig2_msd.png": fig_msd, "fig3_maneuvers.png": fig_maneuvers, "fig4_step_size.png": fig_step_size,
           "fig5_neighbors.png": fig_neighbors}


def paper_figures(ds, out_dir) -> list[Path]:
    out = Path(out_dir)
    return [fn(ds, out / name) for name, fn in FIGURES.items()]
