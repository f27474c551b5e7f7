"""
Diffusion RLS against diffusion LMS at equal steady state
=========================================================

Cattivelli, Lopes & Sayed (2008, "Diffusion recursive least-squares for distributed estimation
over adaptive networks", IEEE TSP 56(5)) run RLS at every node over its neighbourhood's data, then
combine the neighbours' estimates (w_k = sum_l a_lk psi_l). For a forgetting factor lambda close to 1
their analysis replaces P_{k,i} by its steady-state mean (1 - lambda) (sum_l c_lk R_l)^-1, so that
in steady state diffusion RLS is diffusion LMS with the step mu_k = (1 - lambda) / sum_l c_lk
sigma_{u,l}^2: the MSD solves W = lambda^2 A^T W A + (1 - lambda)^2 A^T R^-1 G R^-1 A. Their claim:
at the same steady-state MSD, diffusion RLS converges much faster than diffusion LMS.

Here: N = 20 nodes of a random geometric graph, M = 5 taps, Gaussian regressors with sigma_u,k^2
from 0.5 to 1.5 and noise sigma_v,k^2 from 1e-3 to 1e-2 across the nodes, Metropolis A, C = I (no
data sharing), lambda = 0.995, delta = 0.01; ATC diffusion LMS with mu_k = (1 - lambda) / sigma_u,k^2
(the step that gives it RLS's approximate steady state). The table gives both steady states (theory
and simulation +-2 SE) and the iterations each algorithm takes to come within 3 dB and 1 dB of its
own steady state.
"""

import numpy as np

import diffswarm
from diffswarm import gallery, presets
from diffswarm.stages import rls

N, M, LAM, DELTA = 20, 5, 0.995, 0.01
SIGMA_U2 = np.linspace(0.5, 1.5, N)
SIGMA_V2 = np.geomspace(1e-3, 1e-2, N)
RUNS, ITERATIONS = gallery.scale(200), gallery.scale(3000, floor=20)
SOURCE = ("F. S. Cattivelli, C. G. Lopes and A. H. Sayed, \"Diffusion recursive least-squares for distributed "
          "estimation over adaptive networks\", IEEE Trans. Signal Process. 56(5), 1865-1877, 2008")


def scenario():
    """The static scenario: both algorithms on the same data (common random numbers).

    Returns
    -------
    StaticConfig
        The scenario.
    """
    return presets.static().replace(**{
        "graph.nodes": N, "data.taps": M, "data.sigma_u2": SIGMA_U2.tolist(), "data.sigma_v2": SIGMA_V2.tolist(),
        "diffusion.mu": ((1 - LAM) / SIGMA_U2).tolist(),  # C = I: r_k = sigma_u,k^2
        "orders.rls.lam": LAM, "orders.rls.delta": DELTA, "simulation.algorithms": ["atc-rls", "atc"],
        "simulation.iterations": ITERATIONS, "simulation.steady_fraction": 0.25})


def reach(curve, level):
    """The first iteration from which ``curve`` stays at or below ``level`` (NaN: never).

    Parameters
    ----------
    curve : numpy.ndarray
        (T,) MSD values (NaN where undefined).
    level : float
        The level.

    Returns
    -------
    float
        The iteration, or NaN.
    """
    above = ~(np.asarray(curve) <= level)  # NaN counts as not yet there
    if above[-1]:
        return float("nan")
    return float(len(curve) - np.argmax(above[::-1])) if above.any() else 0.0


def reach_row(name, d, db, published, theory=True):
    """A table row: iterations to within ``db`` dB of the steady state, simulated (the run mean
    crossing its own steady level; no SE)
    and, where the theory has a transient, the theory's crossing of its own steady level.

    Parameters
    ----------
    name : str
        The algorithm's display name.
    d : xarray.Dataset
        Its slice of the Dataset.
    db : float
        The margin in dB.
    published : str
        The paper's statement.
    theory : bool, optional
        Whether the theory's transient describes this algorithm from the start.

    Returns
    -------
    gallery.Row
        In iterations.
    """
    f = 10 ** (db / 10)
    mean = d.msd.values
    level = float(d.msd_steady) * f
    th = reach(d.msd_theory.values, float(d.msd_steady_theory) * f) if theory else None
    # the crossing of the run-mean curve has no standard error here (per-run curves cross noisily), so no band and
    # no verdict: the row states the crossing only
    return gallery.Row(f"{name}: iterations until the run-mean MSD is within {db:g} dB of its steady state (no SE)", published,
                       th, reach(mean, level), None, "iterations", digits=0)


def main():
    args = gallery.arguments("Diffusion RLS against diffusion LMS at equal steady state")
    cfg = scenario()
    ds = diffswarm.simulate_static(cfg, runs=RUNS)
    r, a = ds.sel(algorithm="atc-rls"), ds.sel(algorithm="atc")
    closed = "W = lambda^2 A^T W A + (1-lambda)^2 A^T R^-1 G R^-1 A"
    rows = [gallery.db_row("diffusion RLS steady-state MSD", closed, float(r.msd_steady_theory), float(r.msd_steady),
                           float(r.msd_steady_se), approximate=True),
            gallery.db_row("diffusion LMS steady-state MSD, mu_k = (1 - lambda)/sigma_u,k^2", "the same (to first order in 1 - lambda)",
                           float(a.msd_steady_theory), float(a.msd_steady), float(a.msd_steady_se))]
    for db in (3, 1):
        rows += [reach_row("diffusion RLS", r, db, "much faster than LMS", theory=False),
                 reach_row("diffusion LMS", a, db, "slower")]
    speed = {db: rows[2 + 2 * k + 1].simulated / rows[2 + 2 * k].simulated for k, db in enumerate((3, 1))}
    rows.append(gallery.Row("speed-up at 3 dB (LMS iterations / RLS iterations)", "> 1", None, speed[3], None, "1"))
    rows.append(gallery.Row("speed-up at 1 dB (LMS iterations / RLS iterations)", "> 1", None, speed[1], None, "1"))
    i0 = rls.first_reported(LAM, ITERATIONS)
    note = ("The paper's own figures are not digitised here: the entry reproduces its closed form for the steady state "
            "and its claim (faster convergence at the same steady state), on our setting. The RLS theory is Cattivelli "
            "et al.'s approximation (lambda close to 1: P_k,i -> (1 - lambda) (sum_l c_lk R_l)^-1); diffswarm reports its "
            f"transient only from iteration {i0} (lambda^(i+1) <= {rls.WINDOW_FILL:g}), because before that the approximation "
            "(P_k,i at its mean, as if the data window were already well conditioned) converges faster than RLS does, so "
            "the RLS iteration counts have no theory. The LMS theory is the "
            "exact (tier 3) one; its steady state lies above RLS's approximate one by O((1 - lambda)^2), well below the "
            "simulation's 2 SE here. Iteration counts: the run mean's first crossing of its own steady level times 1 or "
            "3 dB after which it stays below (a crossing of the run-mean curve: no SE, so no verdict).")
    md = gallery.table("Diffusion RLS against diffusion LMS (Cattivelli, Lopes & Sayed 2008)",
                       f"N = {N}, M = {M}, Gaussian regressors sigma_u,k^2 in [0.5, 1.5], sigma_v,k^2 in [1e-3, 1e-2], "
                       f"Metropolis A, C = I, lambda = {LAM}, delta = {DELTA}, LMS mu_k = (1 - lambda)/sigma_u,k^2; "
                       f"{RUNS} runs x {ITERATIONS} iterations", rows, SOURCE, note)
    fig = figure(ds, i0, rows)
    print(md)
    gallery.write(args.out, "rls", fig, md, args.force)


def figure(ds, i0, rows):
    """The MSD of both algorithms (+-2 SE bands), their theory and steady states, and the 3 dB crossings.

    Parameters
    ----------
    ds : xarray.Dataset
        The simulation.
    i0 : int
        The first iteration of RLS's theory curve.
    rows : list of gallery.Row
        The table (for the crossings).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from diffswarm import style

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    it = ds.iteration.values
    look = style.styles(["atc-rls", "atc"])
    names = {"atc-rls": rf"diffusion RLS, $\lambda$ = {LAM:g}", "atc": r"diffusion LMS (ATC), $\mu_k = (1-\lambda)/\sigma_{u,k}^2$"}
    for name, cross in (("atc-rls", rows[2].simulated), ("atc", rows[3].simulated)):
        d, st = ds.sel(algorithm=name), look[name]
        mean, se = d.msd.values, d.msd_se.values
        ax.plot(it, 10 * np.log10(mean), color=st["color"], lw=1.2, label=f"{names[name]}, simulation +-2 SE")
        lo = np.maximum(mean - 2 * se, mean * 1e-3)
        ax.fill_between(it, 10 * np.log10(lo), 10 * np.log10(mean + 2 * se), color=st["color"], alpha=style.BAND_ALPHA, lw=0)
        ax.plot(it, 10 * np.log10(d.msd_theory.values), color=st["color"], ls="--", lw=1.2, label=f"{names[name]}, theory")
        ax.axhline(10 * np.log10(float(d.msd_steady_theory)), color=st["color"], ls=":", lw=0.8)
        if np.isfinite(cross):
            ax.axvline(cross, color=st["color"], ls="-.", lw=0.8)
            ax.annotate("3 dB", (cross, 10 * np.log10(float(d.msd_steady)) + 3), xytext=(4, 6), textcoords="offset points",
                        color=st["color"], fontsize=8)
    if i0 < len(it):
        ax.axvspan(0, i0, color="0.9", lw=0, zorder=0)
        ax.text(i0 / 2, 0.97, "RLS theory\nnot reported", transform=ax.get_xaxis_transform(), ha="center", va="top", fontsize=8)
    ax.set_xlabel("iteration $i$")
    ax.set_ylabel(f"network MSD ({style.db('1')})")
    ax.set_title("Diffusion RLS and LMS at equal steady state (Cattivelli, Lopes & Sayed 2008)", fontsize=10)
    ax.legend(fontsize=8, loc="center right")
    return fig


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/rls.png"
