"""
Sparse diffusion: zero-attracting ATC against ATC on a sparse w°
================================================================

Liu, Li & Zhang (2012, "Diffusion sparse least-mean squares over networks", IEEE TSP 60(8)) and Di
Lorenzo & Sayed (2013, "Sparse distributed learning based on diffusion adaptation", IEEE TSP
61(6)) add to ATC's adapt step a zero attractor, the subgradient of a sparsity penalty:
psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k) - mu_k rho df(w_k), with df = sign(w) (ZA,
the l1 norm) or ``sign(w_m) / (eps + |w_m|)`` (RZA, a log-sum penalty that attracts only the small
coefficients). Both papers report, in figures, that on a sparse w° both reach a lower steady-state
MSD than ATC at the same step, RZA the lowest, and that ZA loses its advantage as w° fills up.

Here: N = 20 nodes of a random geometric graph, M = 50 taps, w° with 6 nonzero taps 1/sqrt(6)
(``data.nonzero = 6``), white Gaussian regressors (sigma_u^2 = 1), sigma_v^2 = 0.01, mu = 0.01,
Metropolis A, C = I; rho = 1.5e-3 for ZA and rho = 2.5e-4, eps = 0.01 for RZA (tuned on this setting).
ATC's exact theory is the fourth-moment recursion reduced to the traces of its blocks
(:func:`diffswarm.theory.isotropic_msd`, exact for white regressors at any M); ZA and RZA have no exact theory
(it would need E sign(w)), so their rows show the simulation only (no theory, no verdict), and their gains
over ATC are paired over runs (the same data for the three algorithms).
"""

import math
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the theory's small dense algebra: one BLAS thread

import numpy as np  # noqa: E402

import diffswarm  # noqa: E402
from diffswarm import gallery, presets, style, theory  # noqa: E402

N, M, K, MU, SIGMA_V2 = 20, 50, 6, 0.01, 0.01
RHO_ZA, RHO_RZA, EPS_RZA = 1.5e-3, 2.5e-4, 0.01
ALGORITHMS = ("atc", "atc-za", "atc-rza")
RUNS, ITERATIONS = gallery.scale(40), gallery.scale(1500, floor=20)
STEADY = 0.5  # ATC's e-fold time is 1 / (mu sigma_u^2) = 100 iterations: the last half is steady
NAME = "sparse"
SOURCE = ("Y. Liu, C. Li and Z. Zhang, \"Diffusion sparse least-mean squares over networks\", IEEE Trans. Signal Process. "
          "60(8), 4480-4485, 2012; P. Di Lorenzo and A. H. Sayed, \"Sparse distributed learning based on diffusion "
          "adaptation\", IEEE Trans. Signal Process. 61(6), 1419-1433, 2013")


def scenario(runs=RUNS, iterations=ITERATIONS):
    """The static scenario: a sparse w° and the three algorithms on the same data.

    Parameters
    ----------
    runs, iterations : int
        Monte Carlo runs and iterations.

    Returns
    -------
    StaticConfig
        The scenario.
    """
    return presets.static().replace(**{
        "graph.nodes": N, "graph.radius": 0.4, "data.taps": M, "data.nonzero": K, "data.sigma_v2": [SIGMA_V2],
        "diffusion.mu": [MU], "diffusion.combination": "metropolis", "orders.za.rho": RHO_ZA, "orders.rza.rho": RHO_RZA,
        "orders.rza.eps": EPS_RZA, "simulation.algorithms": list(ALGORITHMS), "simulation.runs": runs,
        "simulation.iterations": iterations, "simulation.steady_fraction": STEADY,
        "simulation.theory": False})  # ATC's exact transient at N M = 1000 is slow; its steady state is computed below


def experiment(cfg):
    """Simulate, and the table's rows.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario (:func:`scenario`).

    Returns
    -------
    tuple
        (Dataset with per-run curves, ATC's exact theory (MSDResult, linear), list of gallery.Row).
    """
    ds = diffswarm.simulate_static(cfg, keep_runs=True)
    net = diffswarm.static.resolve(cfg)
    T = cfg.simulation.iterations
    exact = theory.isotropic_msd(net.A, net.C, net.mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=M, iterations=T, w_o=net.w_o)
    first = theory.first_order_msd(net.A, net.C, net.mu, sigma_u2=net.sigma_u2, sigma_v2=net.sigma_v2, M=M)
    window = f"mean over i = {int(T * (1 - STEADY))}..{T - 1}"
    steady = {a: gallery.tail_mean(ds.msd_run.sel(algorithm=a).values, STEADY) for a in ALGORITHMS}
    d = ds.sel(algorithm="atc")
    # the theory of the same window: the exact transient averaged as the simulation is (at full size, the steady state)
    rows = [gallery.db_row(f"ATC: steady-state MSD ({window})", 10 * math.log10(first), float(gallery.tail_mean(exact.transient, STEADY)),
                           float(d.msd_steady), float(d.msd_steady_se))]
    claims = {"atc-za": "below ATC (figures)", "atc-rza": "below ZA (figures)"}
    for a in ALGORITHMS[1:]:
        d = ds.sel(algorithm=a)
        rows.append(gallery.db_row(f"{style.label(a)}: steady-state MSD ({window})", claims[a], None, float(d.msd_steady),
                                   float(d.msd_steady_se)))
    for a in ALGORITHMS[1:]:
        rows.append(gallery.gain_row(f"gain over ATC: ATC / {style.label(a)}", "> 0 (figures)", None, None, steady["atc"], steady[a]))
    rows.append(gallery.gain_row("gain of RZA over ZA", "> 0 (figures)", None, None, steady["atc-za"], steady["atc-rza"]))
    return ds, exact, rows


def draw(ds, cfg, exact):
    """MSD curves (+-2 SE bands) and ATC's exact theory dashed.

    Parameters
    ----------
    ds : xarray.Dataset
        The result of :func:`experiment`.
    cfg : StaticConfig
        Its scenario.
    exact : MSDResult
        ATC's exact theory (linear).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (ax, aw) = gallery.figure(10.0, 4.2, 1, 2, width_ratios=(2.2, 1.0))
    it = ds.iteration.values
    st = style.styles(ALGORITHMS)
    handles = [gallery.plot_db(ax, it, ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values, st[a], style.label(a),
                               exact.transient if a == "atc" else None) for a in ALGORITHMS]
    handles.append(ax.plot([], [], color="0.3", lw=1.6, ls="--",
                           label=f"dashed: ATC's exact theory (steady state {10 * math.log10(exact.network):.1f} dB)")[0])
    ax.set_xlabel("iteration i (time steps)")
    ax.set_ylabel(f"network MSD ({style.db(ds.msd.attrs.get('units', '1'))})")
    ax.set_title(f"N = {cfg.graph.nodes}, M = {cfg.data.taps}, {cfg.data.nonzero} nonzero taps, mu = {cfg.diffusion.mu[0]:g}: "
                 f"bands +-2 SE over {ds.attrs['runs']} runs", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    # the steady-state error per tap (over nodes, runs and the window): the attractor shrinks the zero taps' error
    net = diffswarm.static.resolve(cfg)
    taps = np.arange(cfg.data.taps)
    n = ds.attrs["runs"]
    window = slice(int(cfg.simulation.iterations * (1 - STEADY)), None)
    for a in ALGORITHMS:
        e = ds.sel(algorithm=a).isel(iteration=window)
        second = e.w_error**2 + e.w_error_se**2 * max(n - 1, 1)  # E[w~_m^2] from the run mean and its SE
        per_tap = second.mean(("iteration", "node")).values
        aw.semilogy(taps, per_tap, color=st[a]["color"], marker=st[a]["marker"], ms=3, lw=0.9, markevery=5,
                    label=style.label(a).split(" (")[0])
    for m in np.flatnonzero(net.w_o):
        aw.axvline(m, color="0.75", lw=0.8, zorder=0)
    aw.set_xlabel("tap m (grey: the nonzero taps of w°)")
    aw.set_ylabel(r"steady-state $E|w^\circ_m - w_{k,m}|^2$ (1)")
    aw.set_title("error per tap, mean over nodes and the window", fontsize=9)
    aw.grid(alpha=0.3)
    aw.legend(fontsize=7, loc="lower right")
    return fig


def main():
    """Run the entry: simulate, tabulate, draw, write ``sparse.png`` and ``sparse.md``."""
    args = gallery.arguments("Sparse diffusion: zero-attracting ATC against ATC on a sparse w°")
    cfg = scenario()
    ds, exact, rows = experiment(cfg)
    setting = (f"N = {cfg.graph.nodes} nodes (random geometric graph, radius {cfg.graph.radius:g}, seed {cfg.graph.seed}), "
               f"M = {M}, w° with K = {K} nonzero taps 1/sqrt(K) at taps floor(j M / K), sigma_u^2 = 1, sigma_v^2 = {SIGMA_V2:g}, "
               f"mu = {MU:g}, Metropolis A, C = I; ZA rho = {RHO_ZA:g}; RZA rho = {RHO_RZA:g}, eps = {EPS_RZA:g}; "
               f"{ds.attrs['runs']} runs x {cfg.simulation.iterations} iterations, steady state = the mean of the last {STEADY:g}")
    note = ("Both papers give their results as figures, in their own settings (network, noise, rho chosen there), so the paper "
            "column states their claims, not numbers: on a sparse w° ZA and RZA end below ATC, and RZA below ZA. The ATC row's "
            "paper value is the small-mu closed form mu M sigma_v^2 / (2N) (doubly stochastic A); its theory is the exact "
            "fourth-moment steady state. ZA and RZA have no exact theory in closed form (the attractor's mean E sign(w) "
            "depends on the error's whole distribution); Di Lorenzo & Sayed's analysis bounds the steady state under "
            "further approximations, which diffswarm does not implement. The gains are paired over runs (common random "
            "numbers) with their +-2 SE. The closed form sits below the exact steady state (the gap column) because "
            "mu (M + 2) sigma_u^2 = 0.52 is not small at M = 50: a node alone reaches mu M sigma_v^2 / (2 - mu (M + 2) "
            "sigma_u^2), 1.3 dB above its closed form. "
            "diffswarm scales the attractor by mu_k (Di Lorenzo & Sayed's form); Liu, Li & Zhang's rho is mu times this one.")
    md = gallery.table("Sparse diffusion: ZA and RZA against ATC on a sparse w°", setting, rows, SOURCE, note)
    gallery.write(args.out, NAME, draw(ds, cfg, exact), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/sparse.png"
