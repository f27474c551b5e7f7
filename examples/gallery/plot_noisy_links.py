"""
Imperfect links: noisy, quantised and asynchronous exchanges
============================================================

Diffusion over real links: every estimate a node receives carries additive noise of variance
sigma_w^2 per entry and link (Khalili, Tinati & Rastegarnia 2012; Zhao, Tu & Sayed 2012), every
scalar it sends may be quantised to b bits, and nodes and links may be active only at random
(Zhao & Sayed 2015). Those papers show that link noise enters the error recursion as an extra
forcing term through A, so that the steady-state MSD grows with sigma_w^2 and cooperation can
lose its gain when the links are noisy enough; that quantisation with subtractive dither is
additive noise of variance Delta^2/12; and that random activation keeps mean-square stability for
small steps, at a cost set by the activation moments. This entry puts diffswarm's exact theory
(:mod:`diffswarm.channel_theory`) beside the simulation of the same channel, over sigma_w^2 for ATC,
CTA and the nodes alone, over b with and without dither, and over the activation probabilities.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the theory's small dense algebra: one BLAS thread is as fast

import numpy as np  # noqa: E402

import diffswarm  # noqa: E402
from diffswarm import gallery, presets, style  # noqa: E402

N, M, MU, SIGMA_V2 = 15, 4, 0.02, 1e-3
ALGORITHMS = ("noncooperative", "atc", "cta")
NOISE = (0.0, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3)
BITS = (6, 8, 10, 12)
RANGE = 2.0
ACTIVATION = ((1.0, 1.0), (0.5, 1.0), (1.0, 0.5), (0.5, 0.5))  # (step, link)
RUNS, ITERATIONS = gallery.scale(100), gallery.scale(1500, floor=30)
STEADY = 0.5
NAME = "noisy_links"
SOURCE = ("R. Khalili, M. A. Tinati and A. Rastegarnia, \"Steady-state analysis of diffusion LMS adaptive networks with "
          "noisy links\", IEEE Trans. Signal Process. 60(2), 974-979, 2012; X. Zhao, S.-Y. Tu and A. H. Sayed, \"Diffusion "
          "adaptation over networks under imperfect information exchange and non-stationary data\", IEEE Trans. Signal "
          "Process. 60(7), 3460-3475, 2012; X. Zhao and A. H. Sayed, \"Asynchronous adaptation and learning over networks, "
          "Part I-III\", IEEE Trans. Signal Process. 63(4), 2015; L. Schuchman, \"Dither signals and their effect on "
          "quantization noise\", IEEE Trans. Commun. Technol. 12(4), 1964")


def scenario(runs=RUNS, iterations=ITERATIONS, **changes):
    """The static network: a connected random geometric graph, Metropolis A, C = I, Gaussian regressors.

    Parameters
    ----------
    runs, iterations : int
        Monte Carlo runs and iterations.
    **changes
        Further "section.field" values (the channel).

    Returns
    -------
    StaticConfig
    """
    return presets.static().replace(**{
        "graph.nodes": N, "graph.radius": 0.45, "data.taps": M, "data.sigma_v2": [SIGMA_V2], "data.sigma_u2": [1.0],
        "diffusion.mu": [MU], "diffusion.combination": "metropolis", "diffusion.share_data": False,
        "simulation.algorithms": list(ALGORITHMS), "simulation.runs": runs, "simulation.iterations": iterations,
        "simulation.steady_fraction": STEADY, **changes})


def sweep(points):
    """Simulate the points in one batch (the channel's fields are per row) with their theory.

    Parameters
    ----------
    points : list of StaticConfig
        The scenarios.

    Returns
    -------
    xarray.Dataset
        Over (point, algorithm, ...).
    """
    return diffswarm.simulate_static_batch(points)


def _row(label, ds, p, a, published="-"):
    d = ds.isel(point=p).sel(algorithm=a)
    theory = None
    if "msd_theory" in d and np.isfinite(d.msd_steady_theory):  # the exact transient over the simulation's window
        theory = float(gallery.tail_mean(d.msd_theory.values, STEADY))
    approx = "theory_approximate" in ds.attrs and a in ds.attrs.get("theory_approximate", "")
    return gallery.db_row(label, published, theory, float(d.msd_steady), float(d.msd_steady_se), approximate=approx)


def experiment():
    """The three sweeps and the table's rows.

    Returns
    -------
    tuple
        (noise Dataset, dithered bits Dataset, plain bits Dataset, activation Dataset, rows).
    """
    noise = sweep([scenario(**{"communication.noise_w": s}) for s in NOISE])
    one = {"simulation.algorithms": ["atc"]}
    dith = sweep([scenario(**one, **{"communication.bits": b, "communication.range": RANGE, "communication.dither": True})
                  for b in BITS])
    plain = sweep([scenario(**one, **{"communication.bits": b, "communication.range": RANGE}) for b in BITS])
    act = sweep([scenario(**one, **{"communication.step_activation": s, "communication.link_activation": q,
                                    "communication.noise_w": 1e-4}) for s, q in ACTIVATION])
    rows = []
    for p, s in enumerate(NOISE):
        for a in ("atc", "cta"):
            rows.append(_row(f"{style.label(a)}, sigma_w^2 = {s:g}", noise, p, a,
                             "grows with sigma_w^2 (forcing through A)" if p == 0 and a == "atc" else "-"))
    for p, b in enumerate(BITS):
        rows.append(_row(f"ATC, {b} bits on [-{RANGE:g}, {RANGE:g}], subtractive dither", dith, p, "atc",
                         "Delta^2/12 additive noise (exact)" if p == 0 else "-"))
        rows.append(_row(f"ATC, {b} bits, no dither", plain, p, "atc"))
    for p, (s, q) in enumerate(ACTIVATION):
        rows.append(_row(f"ATC, step activation {s:g}, link activation {q:g}, sigma_w^2 = 1e-4", act, p, "atc",
                         "stable for small mu (mean-square)" if p == 0 else "-"))
    return noise, dith, plain, act, rows


def _window(d):
    """The exact theory's mean over the simulation's steady window, per point (NaN where not reported)."""
    return np.array([float(gallery.tail_mean(d.msd_theory.values[p], STEADY)) for p in range(d.sizes["point"])])


def draw(noise, dith, plain, act):
    """(a) steady-state MSD against sigma_w^2: exact theory lines, simulated points +-2 SE; (b) against
    the bits per scalar, dithered and not; (c) against the activation probabilities.

    Parameters
    ----------
    noise, dith, plain, act : xarray.Dataset
        The sweeps of :func:`experiment`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (ax, bx, cx) = gallery.figure(14.0, 4.4, 1, 3, width_ratios=(1.4, 1.0, 1.0))
    st = style.styles(ALGORITHMS)
    x = np.array(NOISE)
    xs = np.where(x > 0, x, NOISE[1] / 3)  # sigma_w^2 = 0 drawn at the left edge of the log axis
    for a in ALGORITHMS:
        d = noise.sel(algorithm=a)
        m, se = d.msd_steady.values, d.msd_steady_se.values
        ax.plot(xs, 10 * np.log10(_window(d)), color=st[a]["color"], lw=1.4, ls="--")
        ax.errorbar(xs, 10 * np.log10(m), yerr=[10 * np.log10(m / np.maximum(m - 2 * se, m * 1e-3)),
                                              10 * np.log10((m + 2 * se) / m)],
                    color=st[a]["color"], marker=st[a]["marker"], ls="none", capsize=3, label=style.label(a))
    ax.plot([], [], color="0.3", ls="--", label="exact theory")
    ax.set_xscale("log")
    ax.set_xlabel(r"link-noise variance $\sigma_w^2$ per entry (leftmost point: 0)")
    ax.set_ylabel("steady-state MSD (dB)")
    ax.set_title(f"(a) noisy links: N = {N}, M = {M}, $\\mu$ = {MU:g}; $\\pm$2 SE over {noise.attrs['runs']} runs", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    c = st["atc"]["color"]
    for ds, mark, label in ((dith, "o", "dithered"), (plain, "x", "no dither")):
        d = ds.sel(algorithm="atc")
        m = d.msd_steady.values
        bx.plot(BITS, 10 * np.log10(m), marker=mark, color=c, ls="none", label=f"simulation, {label}")
        if "msd_steady_theory" in d:  # dithered only: without dither no theory is reported
            bx.plot(BITS, 10 * np.log10(_window(d)), color=c, ls="--", marker="_", ms=14, label=f"exact theory, {label}")
    bx.set_xlabel("bits per scalar b")
    bx.set_ylabel("steady-state MSD (dB)")
    bx.set_title(f"(b) quantised estimates on [-{RANGE:g}, {RANGE:g}]", fontsize=9)
    bx.grid(alpha=0.3)
    bx.legend(fontsize=7)
    d = act.sel(algorithm="atc")
    labels = [f"{s:g} / {q:g}" for s, q in ACTIVATION]
    m, se = d.msd_steady.values, d.msd_steady_se.values
    cx.errorbar(range(len(ACTIVATION)), 10 * np.log10(m), yerr=10 * np.log10((m + 2 * se) / m), color=c, marker="o", ls="none",
                capsize=3, label="simulation $\\pm$2 SE")
    cx.plot(range(len(ACTIVATION)), 10 * np.log10(_window(d)), color=c, ls="none", marker="_", ms=22, mew=2,
            label="exact theory")
    cx.set_xticks(range(len(ACTIVATION)), labels, fontsize=8)
    cx.set_xlabel("step / link activation probability")
    cx.set_ylabel("steady-state MSD (dB)")
    cx.set_title(r"(c) asynchronous ATC, $\sigma_w^2$ = 1e-4", fontsize=9)
    cx.grid(alpha=0.3)
    cx.legend(fontsize=8)
    return fig


def main():
    """Run the entry: simulate, tabulate, draw, write ``noisy_links.png`` and ``.md``."""
    args = gallery.arguments("Imperfect links: noisy, quantised and asynchronous exchanges")
    noise, dith, plain, act, rows = experiment()
    cfg = scenario()
    setting = (f"N = {N} nodes (random geometric graph, radius {cfg.graph.radius:g}, seed {cfg.graph.seed}), M = {M}, "
               f"mu = {MU:g}, sigma_u^2 = 1, sigma_v^2 = {SIGMA_V2:g}, Gaussian regressors, Metropolis A, C = I; "
               f"{noise.attrs['runs']} runs x {cfg.simulation.iterations} iterations, steady state = the mean of the last "
               f"{STEADY:g}; the channel of [communication] (docs/design.md, 'Imperfect and economical communication')")
    note = ("The papers' results here are structural (the paper column): link noise is a forcing term through A, so the MSD "
            "grows with sigma_w^2; subtractively dithered quantisation is additive noise of variance Delta^2/12; "
            "asynchronous networks stay mean-square stable for small steps. diffswarm's theory is the exact second-moment "
            "recursion with those terms (diffswarm.channel_theory), and every exact row must agree within 2 SE. Without "
            "dither the quantisation error is a deterministic function of the value (the estimates stick to a level): the "
            "additive-noise model is then not what the links do (0.3 % off in one setting, 5 to 15 times in others), "
            "and diffswarm reports no theory for it"
            + ". The nodes alone exchange nothing, so their MSD does not move with "
            "sigma_w^2: with enough link noise, cooperation loses to them. Every row of a sweep sees the same runs (common random "
            "numbers), so the z of one algorithm's rows move together: a run-to-run fluctuation shows in all of them at once.")
    md = gallery.table("Imperfect links: noisy, quantised and asynchronous exchanges", setting, rows, SOURCE, note)
    gallery.write(args.out, NAME, draw(noise, dith, plain, act), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/noisy_links.png"
