"""
Multitask diffusion: the MSD against the regularisation strength
================================================================

Chen, Richard & Sayed (2014, "Multitask diffusion adaptation over networks", IEEE TSP 62(16)) let
clusters of nodes estimate their own w°_C: node k adapts and combines within its cluster C(k) and
is pulled towards its neighbours of the other clusters by an l2 regulariser of strength eta,
psi_k = w_k + mu_k sum_{l in N_k ∩ C(k)} c_lk u_l^T (d_l - u_l w_k) + mu_k eta sum_{l in N_k \\ C(k)}
rho_kl (w_l - w_k), w_k = sum_{l in N_k ∩ C(k)} a_lk psi_l. They derive the mean and mean-square
behaviour (exact for Gaussian regressors), check it against simulation, and show that the
regulariser trades the variance of small clusters for a bias towards the neighbouring tasks:
eta = 0 runs the clusters as separate diffusion networks, a large eta drives them towards the
compromise that single-task diffusion reaches on multitask data (Chen, Richard & Sayed, "Diffusion
LMS over multitask networks", IEEE TSP 63(11), 2015), and in between an eta helps when the tasks are
close.

Here: N = 10 nodes of a random geometric graph in three clusters (4, 4 and 2 nodes), M = 2, white
Gaussian regressors (sigma_u^2 = 1), sigma_v^2 = 0.1, mu = 0.05, Metropolis A restricted to the
clusters, C = I, rho_kl = 1 / ``|N_k \\ C(k)|``; two sets of tasks: distinct (w°_C = (0.5, -0.4),
(0.6, -0.2), (0.3, -0.5)) and close (the same offsets from (0.5, -0.4) scaled by 0.2). The figure
draws diffswarm's exact theory (:func:`diffswarm.theory.multitask_msd`) against eta and the
simulated steady states +-2 SE, with ATC run blindly on the same data and the nodes alone.
"""

import math
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the theory's small dense algebra: one BLAS thread

import numpy as np  # noqa: E402

import diffswarm  # noqa: E402
from diffswarm import gallery, presets, style, theory  # noqa: E402
from diffswarm.stages.multitask import multitask_matrices  # noqa: E402

MU, SIGMA_V2 = 0.05, 0.1
CLUSTERS = [0, 2, 1, 1, 0, 1, 1, 0, 0, 2]  # by position on the preset graph (10 nodes, radius 0.5, seed 1)
CENTRE = np.array([0.5, -0.4])
DISTINCT = np.array([[0.5, -0.4], [0.6, -0.2], [0.3, -0.5]])
TASKS = {"distinct tasks": DISTINCT, "close tasks": CENTRE + 0.2 * (DISTINCT - CENTRE)}
ETAS = (0.0, 0.1, 0.3, 1.0, 3.0, 10.0)  # mu eta = 0.5 at the largest
GRID = np.concatenate([[0.0], np.geomspace(0.01, 10.0, 31)])
RUNS, ITERATIONS = gallery.scale(40), gallery.scale(1000, floor=20)
STEADY = 0.5  # e-fold time 1 / (mu sigma_u^2) = 20 iterations: the last half is steady
NAME = "multitask"
SOURCE = ("J. Chen, C. Richard and A. H. Sayed, \"Multitask diffusion adaptation over networks\", IEEE Trans. Signal "
          "Process. 62(16), 4129-4144, 2014")


def scenario(w_clusters, runs=RUNS, iterations=ITERATIONS):
    """The static scenario: three clusters with their own w°.

    Parameters
    ----------
    w_clusters : numpy.ndarray
        (3, 2) the clusters' w°.
    runs, iterations : int
        Monte Carlo runs and iterations.

    Returns
    -------
    StaticConfig
        The scenario, multitask diffusion at eta = 0 (the points set eta).
    """
    return presets.static().replace(**{
        "data.clusters": CLUSTERS, "data.w_o_clusters": np.asarray(w_clusters).tolist(), "data.sigma_v2": [SIGMA_V2],
        "diffusion.mu": [MU], "diffusion.combination": "metropolis", "simulation.algorithms": ["multitask"],
        "simulation.runs": runs, "simulation.iterations": iterations, "simulation.steady_fraction": STEADY})


def theory_curve(cfg):
    """The exact steady-state MSD of multitask diffusion on :data:`GRID`.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.

    Returns
    -------
    numpy.ndarray
        (len(GRID),) the network MSD (linear).
    """
    net = diffswarm.static.resolve(cfg)
    A, C, P = multitask_matrices(net.adjacency, net.A, net.C, net.clusters)
    return np.array([theory.multitask_msd(A, C, net.mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=cfg.data.taps,
                                          w_o=net.w_o_k, P=P, eta=e).network for e in GRID])


def experiment(cfg):
    """Simulate multitask diffusion at every eta of :data:`ETAS` (one batch: the same data for every
    eta) and ATC and the nodes alone on the same data; the theory curve.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario (:func:`scenario`).

    Returns
    -------
    dict
        ``points`` (Dataset over point = eta), ``baselines`` (ATC and non-cooperative), ``curve``.
    """
    points = diffswarm.static.simulate_static_batch([cfg.replace(**{"orders.multitask.eta": e}) for e in ETAS], keep_runs=True)
    baselines = diffswarm.simulate_static(cfg.replace(**{"simulation.algorithms": ["atc", "noncooperative"]}), keep_runs=True)
    return {"points": points, "baselines": baselines, "curve": theory_curve(cfg)}


def _window_theory(d):
    """The exact transient averaged over the simulation's steady window (the steady state at full size)."""
    return float(gallery.tail_mean(d.msd_theory.values, STEADY))


def rows_of(name, out):
    """The table's rows of one set of tasks.

    Parameters
    ----------
    name : str
        "distinct tasks" or "close tasks".
    out : dict
        The result of :func:`experiment`.

    Returns
    -------
    list of gallery.Row
        The rows.
    """
    pts, base = out["points"], out["baselines"]
    rows = []
    for p, eta in enumerate(ETAS):
        d = pts.sel(point=p, algorithm="multitask")
        claim = "separate diffusion networks" if eta == 0 else None
        rows.append(gallery.db_row(f"{name}: multitask, eta = {eta:g}", claim, _window_theory(d), float(d.msd_steady),
                                   float(d.msd_steady_se)))
    for a, claim in (("atc", "biased: a compromise between the tasks"), ("noncooperative", None)):
        d = base.sel(algorithm=a)
        rows.append(gallery.db_row(f"{name}: {style.label(a)}", claim, _window_theory(d), float(d.msd_steady), float(d.msd_steady_se)))
    # the best simulated eta against eta = 0, paired over runs (every point saw the same data)
    steady = [gallery.tail_mean(pts.msd_run.sel(point=p, algorithm="multitask").values, STEADY) for p in range(len(ETAS))]
    th = [_window_theory(pts.sel(point=p, algorithm="multitask")) for p in range(len(ETAS))]
    best = int(np.argmin(th))
    if best:
        claim = "> 0 for close tasks" if name.startswith("close") else "-"  # the paper's claim is about close tasks only
        rows.append(gallery.gain_row(f"{name}: gain of eta = {ETAS[best]:g} over eta = 0", claim, th[0], th[best],
                                     steady[0], steady[best]))
    return rows


def findings(results) -> str:
    """What the theory curves show, in numbers: for each set of tasks, the best eta on the grid and
    its MSD against eta = 0 and against ATC.

    Parameters
    ----------
    results : dict
        {name: the result of :func:`experiment`}.

    Returns
    -------
    str
        One sentence per set of tasks.
    """
    out = []
    for name, res in results.items():
        curve = 10 * np.log10(res["curve"])
        best = int(np.argmin(curve))
        atc = 10 * math.log10(float(res["baselines"].msd_steady_theory.sel(algorithm="atc")))
        out.append(f"{name.capitalize()}: the exact MSD is lowest at eta = {GRID[best]:.3g} ({curve[best]:.2f} dB), "
                   f"{curve[0] - curve[best]:.2f} dB below eta = 0 and {atc - curve[best]:+.2f} dB against ATC's "
                   f"compromise ({atc:.2f} dB); at eta = {GRID[-1]:g} it is {curve[-1]:.2f} dB.")
    return " ".join(out)


def draw(results):
    """One panel per set of tasks: the theory against eta, the simulated points +-2 SE and ATC's
    compromise; and the transient of the distinct tasks at four eta, theory dashed.

    Parameters
    ----------
    results : dict
        {name: the result of :func:`experiment`}.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, axes = gallery.figure(14.0, 4.2, 1, len(results) + 1)
    st = style.styles(["multitask", "atc"])
    for ax, (name, out) in zip(axes, results.items()):
        pts, base = out["points"], out["baselines"]
        ax.plot(GRID, 10 * np.log10(out["curve"]), color=st["multitask"]["color"], lw=1.4, label="multitask: exact theory")
        m = pts.msd_steady.sel(algorithm="multitask").values
        se = pts.msd_steady_se.sel(algorithm="multitask").values
        hw = 10 / math.log(10) * 2 * se / m
        ax.errorbar(ETAS, 10 * np.log10(m), yerr=hw, color=st["multitask"]["color"], marker=st["multitask"]["marker"], lw=0,
                    elinewidth=1.2, capsize=3, label="multitask: simulated +-2 SE")
        d = base.sel(algorithm="atc")
        ax.axhline(10 * math.log10(float(d.msd_steady_theory)), color=st["atc"]["color"], lw=1.0, ls="--",
                   label="ATC (one task): exact theory")
        row = gallery.db_row("", None, None, float(d.msd_steady), float(d.msd_steady_se))
        ax.axhspan(row.simulated - row.half_width, row.simulated + row.half_width, color=st["atc"]["color"], alpha=0.15, lw=0,
                   label="ATC: simulated +-2 SE")
        ax.set_xscale("symlog", linthresh=0.01, linscale=0.5)
        ax.set_xlim(-0.002, 12)
        ax.set_xlabel(r"regularisation strength $\eta$ (1)")
        ax.set_ylabel(f"steady-state network MSD ({style.db('1')})")
        ax.set_title(f"{name}: mu = {MU:g}, sigma_v^2 = {SIGMA_V2:g}, {pts.attrs['runs']} runs", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    ax = axes[-1]
    pts = results["distinct tasks"]["points"]
    shown = (0.0, 0.3, 1.0, 10.0)
    sty = style.styles([f"eta = {e:g}" for e in shown])
    for e in shown:
        d = pts.sel(point=ETAS.index(e), algorithm="multitask")
        gallery.plot_db(ax, pts.iteration.values, d.msd.values, d.msd_se.values, sty[f"eta = {e:g}"], f"eta = {e:g}", d.msd_theory.values)
    ax.plot([], [], color="0.3", lw=1.4, ls="--", label="dashed: exact theory")
    ax.set_xlabel("iteration i (time steps)")
    ax.set_ylabel(f"network MSD ({style.db('1')})")
    ax.set_title("distinct tasks: the transient from w = 0, bands +-2 SE", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    return fig


def main():
    """Run the entry: simulate both sets of tasks, tabulate, draw, write ``multitask.png`` and ``.md``."""
    args = gallery.arguments("Multitask diffusion: the MSD against the regularisation strength")
    results = {name: experiment(scenario(w)) for name, w in TASKS.items()}
    rows = [r for name, out in results.items() for r in rows_of(name, out)]
    cfg = scenario(DISTINCT)
    setting = (f"N = {cfg.graph.nodes} nodes (random geometric graph, radius {cfg.graph.radius:g}, seed {cfg.graph.seed}) in "
               f"three clusters {CLUSTERS}, M = 2, sigma_u^2 = 1, sigma_v^2 = {SIGMA_V2:g}, mu = {MU:g}, Metropolis A restricted "
               f"to the clusters (columns rescaled to one), C = I, rho_kl = 1/|N_k \\ C(k)|; distinct tasks w°_C = "
               f"{DISTINCT.tolist()}, close tasks {np.round(TASKS['close tasks'], 3).tolist()}; {RUNS} runs x {ITERATIONS} "
               f"iterations, steady state = the mean of the last {STEADY:g}")
    note = ("The paper compares its theory with simulations in figures, in its own network; its claims, not numbers, are in "
            "the paper column. diffswarm's theory is exact for these data (the error recursion is linear with a deterministic "
            "drift, whose mean and second moment propagate with the Gaussian fourth moments), and each row checks it against "
            "the simulation. " + findings(results) + " The theory of a row is the exact transient averaged over the "
            "simulated window (the steady state at full size).")
    md = gallery.table("Multitask diffusion: the MSD against the regularisation strength", setting, rows, SOURCE, note)
    gallery.write(args.out, NAME, draw(results), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/multitask.png"
