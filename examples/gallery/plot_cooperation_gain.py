"""
The cooperation gain of diffusion: 10 log10 N
=============================================

N nodes each observe d_k(i) = u_{k,i} w° + v_k(i) with white Gaussian regressors (R_u = sigma_u^2 I)
and noise sigma_v^2, and run LMS with the same small step mu. Alone, each reaches the steady-state
MSD mu M sigma_v^2 / 2; combined by ATC diffusion with a doubly stochastic A (here Metropolis
weights on a connected random geometric graph, C = I), the network reaches mu M sigma_v^2 / (2N)
to first order in mu (Cattivelli & Sayed 2010; Sayed 2014, "Adaptation, learning, and optimization
over networks", Sec. 11): a gain of 10 log10 N dB, as if one node saw all the data. For N = 20,
M = 10, mu = 0.01, sigma_v^2 = 1e-3 and sigma_u^2 = 1 that is -56.0 dB against -43.0 dB, 13.0 dB.
The entry puts the closed form beside diffswarm's exact theory (the fourth-moment recursion, which
keeps every power of mu) and the simulation, for ATC, CTA, consensus and the nodes alone, and
states the gain: at this mu the exact gain is 12.6 dB, and the closed form is its small-mu limit.
"""

import math
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the theory's small dense algebra: one BLAS thread is as fast, and
# many times faster when the cores are busy

import diffswarm  # noqa: E402
from diffswarm import gallery, presets, style  # noqa: E402

N, M, MU, SIGMA_V2, SIGMA_U2 = 20, 10, 0.01, 1e-3, 1.0
ALGORITHMS = ("noncooperative", "atc", "cta", "consensus")
RUNS, ITERATIONS = gallery.scale(50), gallery.scale(2000, floor=20)
STEADY = 0.5  # the last half of the iterations: ATC has converged by i ~ 1000 (e-fold time 1 / (2 mu) = 50)
NAME = "cooperation_gain"
SOURCE = ("F. S. Cattivelli and A. H. Sayed, \"Diffusion LMS strategies for distributed estimation\", IEEE Trans. "
          "Signal Process. 58(3), 1035-1048, 2010; A. H. Sayed, \"Adaptation, learning, and optimization over networks\", "
          "Found. Trends Mach. Learn. 7(4-5), 2014")


def scenario(nodes=N, taps=M, mu=MU, sigma_v2=SIGMA_V2, sigma_u2=SIGMA_U2, runs=RUNS, iterations=ITERATIONS):
    """The static scenario: a connected random geometric graph, Metropolis A (doubly stochastic), C = I.

    Parameters
    ----------
    nodes, taps : int
        N and M.
    mu, sigma_v2, sigma_u2 : float
        The common step, noise and regressor variances.
    runs, iterations : int
        Monte Carlo runs and iterations.

    Returns
    -------
    StaticConfig
        The scenario, every algorithm of :data:`ALGORITHMS` on the same data.
    """
    return presets.static().replace(**{
        "graph.nodes": nodes, "graph.radius": 0.4, "data.taps": taps, "data.sigma_v2": [sigma_v2],
        "data.sigma_u2": [sigma_u2], "diffusion.mu": [mu], "diffusion.combination": "metropolis",
        "simulation.algorithms": list(ALGORITHMS), "simulation.runs": runs, "simulation.iterations": iterations,
        "simulation.steady_fraction": STEADY})


def closed_form(cfg, cooperative: bool) -> float:
    """The small-mu steady-state MSD: mu M sigma_v^2 / 2 alone, divided by N for diffusion with a
    doubly stochastic A (the Perron vector is 1/N: MSD = (mu M / 2) sum_k p_k^2 sigma_v^2).

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    cooperative : bool
        Diffusion (True) or each node alone.

    Returns
    -------
    float
        The MSD (linear).
    """
    mu, M, sv = cfg.diffusion.mu[0], cfg.data.taps, cfg.data.sigma_v2[0]
    return mu * M * sv / 2 / (cfg.graph.nodes if cooperative else 1)


def experiment(cfg):
    """Simulate every algorithm with its exact theory, and the table's rows.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario (:func:`scenario`).

    Returns
    -------
    tuple
        (Dataset with per-run curves, list of gallery.Row).
    """
    ds = diffswarm.simulate_static(cfg, keep_runs=True)
    alone, coop = (10 * math.log10(closed_form(cfg, c)) for c in (False, True))
    T = cfg.simulation.iterations
    window = f"mean over i = {int(T * (1 - STEADY))}..{T - 1}"
    # the theory of the same window: the exact transient averaged as the simulation is (at full size, the steady state)
    theory = {a: float(gallery.tail_mean(ds.msd_theory.sel(algorithm=a).values, STEADY)) for a in ALGORITHMS}
    steady = {a: gallery.tail_mean(ds.msd_run.sel(algorithm=a).values, STEADY) for a in ALGORITHMS}
    rows = []
    for a in ALGORITHMS:
        d = ds.sel(algorithm=a)
        rows.append(gallery.db_row(f"{style.label(a)}: steady-state MSD ({window})", alone if a == "noncooperative" else coop,
                                   theory[a], float(d.msd_steady), float(d.msd_steady_se)))
    for a in ALGORITHMS[1:]:
        rows.append(gallery.gain_row(f"cooperation gain: non-cooperative / {style.label(a)}", alone - coop,
                                     theory["noncooperative"], theory[a], steady["noncooperative"], steady[a]))
    return ds, rows


def draw(ds, cfg, rows):
    """(a) MSD curves (+-2 SE bands) with the exact theory dashed and the closed forms dotted; (b) the
    steady states: simulation +-2 SE, exact theory and closed form per algorithm.

    Parameters
    ----------
    ds : xarray.Dataset
        The result of :func:`experiment`.
    cfg : StaticConfig
        Its scenario.
    rows : list of gallery.Row
        Its rows (the steady states first, in :data:`ALGORITHMS` order).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (ax, bx) = gallery.figure(11.0, 4.4, 1, 2, width_ratios=(2.2, 1.0))
    it = ds.iteration.values
    st = style.styles(ALGORITHMS)
    handles = [gallery.plot_db(ax, it, ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values, st[a], style.label(a),
                               ds.msd_theory.sel(algorithm=a).values) for a in ALGORITHMS]
    for coop, text in ((False, r"$\mu M \sigma_v^2 / 2$"), (True, r"$\mu M \sigma_v^2 / (2N)$")):
        level = 10 * math.log10(closed_form(cfg, coop))
        handles.append(ax.axhline(level, color="0.35", lw=1.0, ls=":", label=f"closed form {text}: {level:.1f} dB"))
    handles.append(ax.plot([], [], color="0.3", lw=1.6, ls="--", label="dashed: exact theory")[0])
    units = style.db(ds.msd.attrs.get("units", "1"))
    ax.set_xlabel("iteration i (time steps)")
    ax.set_ylabel(f"network MSD ({units})")
    ax.set_title(f"(a) N = {cfg.graph.nodes}, M = {cfg.data.taps}, $\\mu$ = {cfg.diffusion.mu[0]:g}, $\\sigma_v^2$ = "
                 f"{cfg.data.sigma_v2[0]:g}; bands $\\pm$2 SE over {ds.attrs['runs']} runs", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    for j, (a, r) in enumerate(zip(ALGORITHMS, rows)):
        bx.errorbar([j], [r.simulated], yerr=[r.half_width], color=st[a]["color"], marker=st[a]["marker"], ms=6, capsize=4,
                    lw=1.2, label="simulation $\\pm$2 SE" if j == 0 else None)
        bx.plot([j - 0.3, j + 0.3], [r.theory] * 2, color=st[a]["color"], ls="--", lw=1.6, label="exact theory" if j == 0 else None)
        bx.plot([j - 0.3, j + 0.3], [r.published] * 2, color="0.35", ls=":", lw=1.2, label="closed form" if j == 0 else None)
    bx.set_xticks(range(len(ALGORITHMS)), [a.replace("noncooperative", "alone") for a in ALGORITHMS], fontsize=8)
    bx.set_xlabel("algorithm")
    bx.set_ylabel(f"steady-state MSD ({units})")
    bx.set_title("(b) steady state: the gap to the closed form", fontsize=9)
    bx.grid(alpha=0.3)
    bx.legend(loc="center right", fontsize=8)
    return fig


def main():
    """Run the entry: simulate, tabulate, draw, write ``cooperation_gain.png`` and ``.md``."""
    args = gallery.arguments("The cooperation gain of diffusion: 10 log10 N")
    cfg = scenario()
    ds, rows = experiment(cfg)
    setting = (f"N = {cfg.graph.nodes} nodes (random geometric graph, radius {cfg.graph.radius:g}, seed {cfg.graph.seed}), "
               f"M = {cfg.data.taps}, mu = {cfg.diffusion.mu[0]:g}, sigma_u^2 = {cfg.data.sigma_u2[0]:g}, sigma_v^2 = "
               f"{cfg.data.sigma_v2[0]:g}, Gaussian regressors, Metropolis A (doubly stochastic), C = I; {ds.attrs['runs']} "
               f"runs x {cfg.simulation.iterations} iterations, steady state = the mean of the last {STEADY:g} of them")
    steady = {a: float(ds.msd_steady_theory.sel(algorithm=a)) for a in ALGORITHMS}
    gain = {a: 10 * math.log10(steady["noncooperative"] / steady[a]) for a in ALGORITHMS[1:]}
    note = ("The paper column is the small-mu closed form, mu M sigma_v^2 / 2 for a node alone and mu M sigma_v^2 / (2N) for "
            "diffusion with a doubly stochastic A: a gain of 10 log10 N = "
            f"{10 * math.log10(cfg.graph.nodes):.2f} dB. The exact theory keeps every power of mu: a node alone reaches "
            "mu M sigma_v^2 / (2 - mu (M + 2) sigma_u^2) (Gaussian regressors), and the network adds the disagreement "
            f"between its nodes, so at mu = {cfg.diffusion.mu[0]:g} the exact steady-state gain is {gain['atc']:.2f} dB for "
            f"ATC, {gain['cta']:.2f} dB for CTA and {gain['consensus']:.2f} dB for consensus; it reaches 10 log10 N as "
            "mu -> 0. The gap column is that difference between the small-mu limit and the exact value, not an error of "
            "either. CTA and consensus share ATC's first-order MSD and sit above it exactly (Tu & Sayed 2012; "
            "plot_consensus.py).")
    md = gallery.table("The cooperation gain of diffusion: 10 log10 N", setting, rows, SOURCE, note)
    gallery.write(args.out, NAME, draw(ds, cfg, rows), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/cooperation_gain.png"
