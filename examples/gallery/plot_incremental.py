"""
Incremental LMS against diffusion and non-cooperative LMS
=========================================================

Lopes & Sayed (2007, "Incremental adaptive strategies over distributed networks", IEEE TSP 55(8))
pass one estimate around a Hamiltonian cycle of the network: at every iteration each node refines
what its predecessor sent with its own datum, psi_k = psi_{k-1} + mu_k u_k^T (d_k - u_k psi_{k-1}),
so the estimate sees all N data in one sweep. Their energy-conservation analysis gives each node's
steady-state MSD; for small steps (F_k ~ I - 2 mu_k R_k) it is the same at every node,
MSD ~ sum_k mu_k^2 sigma_v,k^2 Tr R_k / (2 sum_k mu_k sigma_u,k^2) for R_k = sigma_u,k^2 I. The
price is a cycle through every node: N sequential hops per iteration, and one failed node or link
breaks it, which diffusion does not need.

Here, on one network: N = 20 nodes of a random geometric graph (its Hamiltonian cycle found by
diffswarm's search), M = 5 taps, Gaussian regressors with sigma_u,k^2 from 0.5 to 1.5 and noise
sigma_v,k^2 from 1e-3 to 1e-2 across the nodes; incremental LMS at mu = 0.01 and at mu/N, ATC
diffusion (Metropolis A, C = I), the nodes alone and a fusion centre at mu = 0.01. The table gives
each steady state (the paper's small-mu closed form where it has one, diffswarm's exact theory and
the simulation +-2 SE) and the iterations each takes to come within 1 dB of its own steady state.
"""

import math
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the theory's small dense algebra: one BLAS thread is as fast

import numpy as np  # noqa: E402

import diffswarm  # noqa: E402
from diffswarm import gallery, presets, style  # noqa: E402
from diffswarm.stages import incremental  # noqa: E402

N, M, MU = 20, 5, 0.01
SIGMA_U2 = np.linspace(0.5, 1.5, N)
SIGMA_V2 = np.geomspace(1e-3, 1e-2, N)
ALGORITHMS = ("incremental", "atc", "noncooperative", "centralized")
RUNS, ITERATIONS = gallery.scale(100), gallery.scale(2000, floor=40)
STEADY = 0.5  # the last half of the iterations: ATC's e-fold time is 1 / (2 mu sigma_u^2) ~ 50 iterations
DB = 1.0  # speed: iterations to within this margin of the steady state
NAME = "incremental"
SOURCE = ("C. G. Lopes and A. H. Sayed, \"Incremental adaptive strategies over distributed networks\", IEEE Trans. Signal "
          "Process. 55(8), 4064-4077, 2007")
SLOW = "incremental, mu/N"  # the curve of incremental LMS at the step mu/N


def scenario(mu=MU, algorithms=ALGORITHMS):
    """The static scenario: a random geometric graph with a Hamiltonian cycle, Metropolis A, C = I.

    Parameters
    ----------
    mu : float
        The step of every node.
    algorithms : sequence of str
        The algorithms run on the same data (common random numbers).

    Returns
    -------
    StaticConfig
        The scenario.
    """
    return presets.static().replace(**{
        "graph.nodes": N, "graph.radius": 0.4, "graph.seed": 2, "data.taps": M, "data.sigma_u2": SIGMA_U2.tolist(),
        "data.sigma_v2": SIGMA_V2.tolist(), "diffusion.mu": [mu], "diffusion.combination": "metropolis",
        "simulation.algorithms": list(algorithms), "simulation.runs": RUNS, "simulation.iterations": ITERATIONS,
        "simulation.steady_fraction": STEADY})


def closed_form(mu) -> float:
    """Lopes & Sayed's small-step steady state of incremental LMS, the same at every node:
    sum_k mu_k^2 sigma_v,k^2 M sigma_u,k^2 / (2 sum_k mu_k sigma_u,k^2).

    Parameters
    ----------
    mu : float
        The common step.

    Returns
    -------
    float
        The MSD (linear).
    """
    mu = np.full(N, mu)
    return float((mu**2 * SIGMA_V2 * M * SIGMA_U2).sum() / (2 * (mu * SIGMA_U2).sum()))


def reach(curve, level) -> float:
    """The first iteration at which the descending ``curve`` is at or below ``level`` (NaN: never).

    Parameters
    ----------
    curve : numpy.ndarray
        (T,) MSD values.
    level : float
        The level.

    Returns
    -------
    float
        The iteration, or NaN.
    """
    below = np.flatnonzero(np.asarray(curve) <= level)
    return float(below[0]) if below.size else float("nan")


def speed_row(name, d) -> gallery.Row:
    """Iterations to within :data:`DB` dB of the steady state: the theory's transient against its
    steady state, the run mean against the simulated one (a crossing of the run-mean curve: no SE).

    Parameters
    ----------
    name : str
        The curve's label.
    d : xarray.Dataset
        Its slice of a Dataset.

    Returns
    -------
    gallery.Row
        In iterations.
    """
    f = 10 ** (DB / 10)
    mean = d.msd.values
    level = float(d.msd_steady) * f
    th = reach(d.msd_theory.values, float(d.msd_steady_theory) * f)
    # the crossing of the run-mean curve has no standard error here, so no band and no verdict: theory and
    # simulation crossings are stated side by side
    return gallery.Row(f"{name}: iterations until the run-mean MSD is within {DB:g} dB of its steady state (no SE)", None, th,
                       reach(mean, level), None, "iterations", digits=0)


def experiment():
    """Simulate the algorithms at mu and incremental LMS at mu/N, with their exact theory.

    Returns
    -------
    tuple
        ({curve name: Dataset slice}, the scenario at mu, the table's rows).
    """
    cfg = scenario()
    ds = diffswarm.simulate_static(cfg)
    slow = diffswarm.simulate_static(scenario(MU / N, ["incremental"]))
    curves = {**{a: ds.sel(algorithm=a) for a in ALGORITHMS}, SLOW: slow.sel(algorithm="incremental")}
    T = cfg.simulation.iterations
    window = f"mean over i = {int(T * (1 - STEADY))}..{T - 1}"
    published = {"incremental": 10 * math.log10(closed_form(MU)), SLOW: 10 * math.log10(closed_form(MU / N))}
    names = {"incremental": f"incremental LMS, mu = {MU:g}", SLOW: f"incremental LMS, mu/N = {MU / N:g}",
             "atc": f"ATC diffusion, mu = {MU:g}", "noncooperative": f"non-cooperative, mu = {MU:g}",
             "centralized": f"fusion centre, mu = {MU:g}"}
    rows = []
    for key, d in curves.items():
        theory = float(np.mean(d.msd_theory.values[int(T * (1 - STEADY)):]))  # the theory of the same window
        rows.append(gallery.db_row(f"{names[key]}: steady-state MSD ({window})", published.get(key), theory,
                                   float(d.msd_steady), float(d.msd_steady_se)))
    rows += [speed_row(names[key], d) for key, d in curves.items()]
    return curves, cfg, rows, names


def draw(curves, cfg, names):
    """MSD curves (+-2 SE bands), the exact theory dashed and the closed forms dotted.

    Parameters
    ----------
    curves : dict
        {curve: Dataset slice} (:func:`experiment`).
    cfg : StaticConfig
        The scenario at mu.
    names : dict
        {curve: legend label}.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, ax = gallery.figure(8.4, 4.4)
    st = style.styles(list(curves))
    handles = []
    for key, d in curves.items():
        handles.append(gallery.plot_db(ax, d.iteration.values, d.msd.values, d.msd_se.values, st[key], names[key], d.msd_theory.values))
    for mu in (MU, MU / N):
        level = 10 * math.log10(closed_form(mu))
        handles.append(ax.axhline(level, color="0.35", lw=1.0, ls=":", label=f"Lopes & Sayed small-mu form, mu = {mu:g}: {level:.1f} dB"))
    handles.append(ax.plot([], [], color="0.3", lw=1.6, ls="--", label="dashed: exact theory")[0])
    ax.set_xlabel("iteration i (one sweep of the cycle for incremental LMS)")
    ax.set_ylabel(f"network MSD ({style.db('1')})")
    ax.set_title(f"N = {N}, M = {M}: bands +-2 SE over {RUNS} runs", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0.0)
    return fig


def main():
    """Run the entry: simulate, tabulate, draw, write ``incremental.png`` and ``.md``."""
    args = gallery.arguments("Incremental LMS against diffusion and non-cooperative LMS")
    curves, cfg, rows, names = experiment()
    net = diffswarm.static.resolve(cfg)
    cycle = incremental.network_cycle(net.adjacency, cfg.orders.rules.get("incremental", "cycle"))
    setting = (f"N = {N} nodes (random geometric graph, radius {cfg.graph.radius:g}, seed {cfg.graph.seed}; Hamiltonian "
               f"cycle {' -> '.join(str(k) for k in cycle)} -> {cycle[0]}), M = {M}, Gaussian regressors sigma_u,k^2 in "
               f"[0.5, 1.5], sigma_v,k^2 in [1e-3, 1e-2]; ATC with Metropolis A, C = I; {RUNS} runs x {ITERATIONS} iterations, "
               f"steady state = the mean of the last {STEADY:g} of them")
    note = ("The paper column is Lopes & Sayed's small-step closed form for incremental LMS (the paper analyses the "
            "incremental strategy; no closed form of theirs is quoted for the others). It drops the O(mu^2) fourth-moment "
            "terms, which the exact theory keeps (real Gaussian data: E[u^T u P u^T u] = 2 R P R + R Tr(R P); the paper's "
            "complex data have R P R + R Tr(R P), which changes only those terms): at mu = 0.01 the exact value lies a few "
            "tenths of a dB above the closed form, and at mu/N the gap is gone. At the same step incremental LMS converges "
            "about N times faster per iteration than the nodes alone (N updates per sweep) and settles at the "
            "sigma_u^2-weighted mean of their noise, mu M sum_k sigma_u,k^2 sigma_v,k^2 / (2 sum_k sigma_u,k^2), here a little "
            "above the nodes alone, whose network MSD is the plain mean mu M mean_k sigma_v,k^2 / 2 (the noisier nodes have "
            "the stronger regressors). With the step mu/N it converges at diffusion's pace and reaches the fusion centre's "
            "steady state, below ATC's. Iteration counts: the first iteration at which the curve is within 1 dB of its "
            "steady state (of the run-mean curve: no SE, so no verdict). The algorithms share their data (common "
            "random numbers), so the rows' z-scores are correlated.")
    md = gallery.table("Incremental LMS against diffusion and non-cooperative LMS (Lopes & Sayed 2007)", setting, rows, SOURCE,
                       note)
    gallery.write(args.out, NAME, draw(curves, cfg, names), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/incremental.png"
