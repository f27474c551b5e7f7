"""
A fish school by diffusion: Tu & Sayed's mobile network (2011)
===============================================================

Tu and Sayed (2011, "Mobile adaptive networks", IEEE JSTSP 5(4)) let every node of a school estimate
the target's position w° from noisy observations q_{k,i} = w° + eta_{k,i} (noise growing with the
distance), combine its estimate with its neighbours' (ATC), estimate the school's centroid velocity
by a second diffusion (v^g), and move by pull towards its estimate, velocity agreement and spacing.
The entry runs the public MATLAB reproduction's setting (TU Darmstadt, 2014: N = 50 nodes from
[0, 10]^2, target at (100, 100), C = I, uniform A over the 10 nearest within 11, mu = 0.5,
lambda = alpha = beta = gamma = 0.5, kappa = 5e-4, saturated pull; docs/model.md 1.6) with its three
metrics, network MSD (1/N) sum_k ||w° - w_{k,i}||^2, velocity MSE (1/N) sum_k ||v-bar_i - v^g_{k,i}||^2
and disagreement (1/N) sum_k ||v-bar_i - v_{k,i}||^2, for ATC against non-cooperative nodes and
consensus. The primary paper's numbers could not be verified (model.md 1.6) and the reproduction
shows curves, no number; the velocity diffusion's fixed point for frozen velocities (model.md 3.5)
is set beside the simulated velocity MSE at the snapshots, where it applies.
"""

import numpy as np

import diffswarm
from diffswarm import gallery, presets, style, theory
from diffswarm.stages import neighbors, weights

NAME = "fish_school"
ALGORITHMS = ("atc", "noncooperative", "consensus")
RUNS, ITERATIONS = gallery.scale(50), gallery.scale(400, floor=20)
LATE = 0.25  # the late phase: the last quarter of the iterations (the school has reached the target by i ~ 250)
METRICS = {"msd": "network MSD", "velocity_mse": "velocity MSE", "disagreement": "velocity disagreement"}
SOURCE = ("S.-Y. Tu and A. H. Sayed, \"Mobile adaptive networks\", IEEE J. Sel. Topics Signal Process. 5(4), 649-664, "
          "2011, in the setting of the public MATLAB reproduction (GitHub harshkn/mobileadaptivenetwork, TU Darmstadt "
          "seminar, 2014; docs/model.md [TUD14])")


def scenario(runs=RUNS, iterations=ITERATIONS):
    """presets.tu_sayed() with ATC, the nodes alone and consensus, and snapshots inside the run.

    Parameters
    ----------
    runs, iterations : int
        Monte Carlo runs and iterations.

    Returns
    -------
    Config
        The mobile scenario.
    """
    snaps = [s for s in (50, 150, 300) if s < iterations] or [iterations - 1]
    return presets.tu_sayed().replace(**{"simulation.algorithms": list(ALGORITHMS), "simulation.runs": runs,
                                         "simulation.iterations": iterations, "simulation.snapshots": snaps})


def combination_at(cfg, x):
    """The uniform A of the combining neighbourhoods at positions x (N, M), as the engine builds it.

    Parameters
    ----------
    cfg : Config
        The scenario (neighbour rule, radius, n_nn).
    x : numpy.ndarray
        (N, M) positions x_{k,i}.

    Returns
    -------
    numpy.ndarray
        (N, N) A, column k = node k's weights.
    """
    nb = cfg.neighbors
    geom = neighbors.geometric(np.asarray(x, float)[None], nb.rule, nb.radius, nb.n_nn)
    return weights.as_matrix(*weights.uniform(geom.table), geom.table)


def fixed_point_rows(ds, cfg):
    """The velocity MSE at the fixed point of v^g for the velocities and neighbourhoods frozen at
    each snapshot of the first run (theory.velocity_fixed_point; model.md 3.5), beside that run's
    simulated velocity MSE, for ATC (v^g <- A^T ((1 - delta) v^g + delta C^T V)).

    Parameters
    ----------
    ds : xarray.Dataset
        The simulation (with per-run curves).
    cfg : Config
        Its scenario.

    Returns
    -------
    list of gallery.Row
        One row per algorithm and snapshot (one run: no SE).
    """
    rows, run = [], int(ds.attrs["snapshot_run"])
    delta, N = cfg.diffusion.delta, cfg.network.nodes
    for a in ("atc",):
        d = ds.sel(algorithm=a)
        for j, s in enumerate(ds.snapshot.values):
            X, V = d.positions.values[j], d.velocities.values[j]
            A = combination_at(cfg, X)
            vg = theory.velocity_fixed_point(A, np.eye(N), delta, V)
            floor = float(((vg - V.mean(axis=0)) ** 2).sum(axis=1).mean())
            sim = float(d.velocity_mse_run.sel(run=run).values[int(s)])
            rows.append(gallery.Row(f"{style.label(a)}: velocity MSE at i = {int(s)}, run {run}, against the fixed point for "
                                    "frozen velocities (approximation)", "curves, no number", 10 * np.log10(floor),
                                    10 * np.log10(sim), None, "dB"))
    return rows


def experiment(cfg):
    """Simulate and tabulate: the three metrics late in the run (+-2 SE), the gains, the fixed point.

    Parameters
    ----------
    cfg : Config
        :func:`scenario`.

    Returns
    -------
    tuple
        (Dataset with per-run curves, list of gallery.Row).
    """
    ds = diffswarm.simulate(cfg, keep_runs=True)
    T = cfg.simulation.iterations
    window = f"mean over i = {int(T * (1 - LATE))}..{T - 1}"
    late = {(v, a): gallery.tail_mean(ds[f"{v}_run"].sel(algorithm=a).transpose("run", "iteration").values, LATE)
            for v in METRICS for a in ALGORITHMS}
    rows = []
    for v, text in METRICS.items():
        for a in ALGORITHMS:
            x = late[v, a]
            rows.append(gallery.db_row(f"{style.label(a)}: {text} ({window})", "curves, no number", None, float(x.mean()),
                                       float(x.std(ddof=1) / np.sqrt(x.size)) if x.size > 1 else np.nan))
    rows.append(gallery.gain_row(f"network MSD of non-cooperative / ATC ({window})", "ATC lower (curves)", None, None,
                                 late["msd", "noncooperative"], late["msd", "atc"]))
    rows.append(gallery.gain_row(f"network MSD of consensus / ATC ({window})", "-", None, None,
                                 late["msd", "consensus"], late["msd", "atc"]))
    rows.append(gallery.gain_row(f"velocity MSE of non-cooperative / ATC ({window})", "ATC lower (curves)", None, None,
                                 late["velocity_mse", "noncooperative"], late["velocity_mse", "atc"]))
    return ds, rows + fixed_point_rows(ds, cfg)


def _band(ds, var, a):
    per_run = ds[f"{var}_run"].sel(algorithm=a).transpose("run", "iteration").values
    finite = np.isfinite(per_run).sum(axis=0)
    se = np.nanstd(per_run, axis=0, ddof=1) / np.sqrt(np.maximum(finite, 1))
    return ds[var].sel(algorithm=a).values, se


def draw(ds, cfg):
    """(a-c) the three metrics in dB (+-2 SE bands); (d) the ATC school of the first run at the snapshots.

    Parameters
    ----------
    ds : xarray.Dataset
        The simulation.
    cfg : Config
        Its scenario.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, axes = gallery.figure(11.5, 8.0, 2, 2)
    st = style.styles(ALGORITHMS)
    it = ds.iteration.values
    for ax, (v, text), letter in zip(axes.flat, METRICS.items(), "abc"):
        for a in ALGORITHMS:
            m, se = _band(ds, v, a)
            gallery.plot_db(ax, it, m, se, st[a], style.label(a))
        ax.set_xlabel("iteration i (time steps)")
        ax.set_ylabel(f"{text} ({style.db(ds[v].attrs.get('units', '1'))})", fontsize=8)
        ax.set_title(f"({letter}) {text}: bands $\\pm$2 SE over {ds.attrs['runs']} runs", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    ax = axes.flat[3]
    d = ds.sel(algorithm="atc")
    shades = np.linspace(0.75, 0.15, ds.sizes["snapshot"])
    for j, s in enumerate(ds.snapshot.values):
        X = d.positions.values[j]
        ax.scatter(X[:, 0], X[:, 1], s=8, color=str(shades[j]), marker=st["atc"]["marker"], label=f"i = {int(s)}")
    w = ds.target.values
    ax.plot([w[0]], [w[1]], color=style.TARGET["color"], marker=style.TARGET["marker"], ms=7, ls="none", label="target $w^\\circ$")
    ax.set_xlabel(style.POSITION[0])
    ax.set_ylabel(style.POSITION[1])
    ax.set_title(f"(d) the ATC school, run {ds.attrs['snapshot_run']}", fontsize=9)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)
    return fig


def main():
    """Run the entry and write ``fish_school.png`` and ``fish_school.md``."""
    args = gallery.arguments("A fish school by diffusion: Tu & Sayed's mobile network (2011)")
    cfg = scenario()
    ds, rows = experiment(cfg)
    gains = [r for r in rows if " / ATC" in r.quantity]
    setting = (f"N = {cfg.network.nodes} nodes placed in [0, {cfg.initial.size:g}]^2, target at "
               f"({cfg.target.position[0]:g}, {cfg.target.position[1]:g}), q-form observations with kappa = {cfg.sensing.kappa:g}, "
               f"C = I, uniform A over the {cfg.neighbors.n_nn} nearest within {cfg.neighbors.radius:g}, mu = {cfg.diffusion.mu:g}, "
               f"delta = {cfg.diffusion.delta:g}, lambda = alpha = beta = gamma = 0.5, saturated pull (s_h = {cfg.motion.s_h:g}), "
               f"dt = {cfg.motion.dt:g}; {ds.attrs['runs']} runs x {cfg.simulation.iterations} iterations, seed {cfg.simulation.seed}")
    note = ("The paper shows curves, no number: Tu & Sayed's JSTSP paper could not be read (docs/model.md 1.6), and the "
            "reproduction's figures (MSD from about +60 to -40 dB, velocity MSE +40 to -40 dB, disagreement +20 to -20 dB "
            "over 400 iterations) are a student's curves, whose shape is that of panels (a)-(c). Here, late in the run, "
            + "; ".join(f"{r.quantity.split(' (mean')[0]} is {r.simulated:+.2f} +- {r.half_width:.2f} dB" for r in gains
                        if r.simulated is not None and r.half_width is not None)
            + " (positive: ATC lower). The fixed-point rows are an "
            "approximation, compared without a verdict: v^g converges to delta (I - (1 - delta) A^T)^-1 A^T C^T V only if "
            "the velocities V stay frozen, while the nodes keep moving (the pull, spacing and velocity terms change V "
            "every iteration); it is closest in the transit, when the school cruises. It is not compared for the nodes "
            "alone (A = I: the fixed point is V itself, and v^g, a low-pass copy of the node's own velocity, lags a V "
            "that changes faster than it follows). Consensus has another fixed point, "
            "delta ((1 + delta) I - A^T)^-1 V (its v^g combines and adapts at the same v^g_{i-1}), which theory.py does "
            "not provide, so it has no such row.")
    md = gallery.table("A fish school by diffusion: Tu & Sayed's mobile network (2011)", setting, rows, SOURCE, note)
    gallery.write(args.out, NAME, draw(ds, cfg), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/fish_school.png"
