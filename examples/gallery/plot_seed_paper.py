"""
The seed paper: a self-organizing mobile network pursuing a target
===================================================================

Rastegarnia, Khalili and Islam ("A self-organizing diffusion mobile adaptive network for pursuing a
target", Am. J. Signal Processing 6(2), 2016) let a swarm of N = 50 nodes estimate and approach a
target at w° = (120, 120) with ATC diffusion (4 nearest neighbours within R = 6, mu = 0.5) and
propose a distance-based variable step with selective cooperation (each node combines only with
neighbours whose noise-variance estimate is no larger than its own). They claim, from figures
whose files are empty and with no number in the text, that the proposed algorithm reaches a lower
MSD (Fig. 2), moves faster to the target (Fig. 3), uses fewer neighbours (Fig. 5) and has a mean
step that rises to mu_max and then decays near the target (Fig. 4). diffswarm's reproduction
(`diffswarm reproduce`, docs/reproduction/summary.md) resolves the paper's equations (docs/model.md
E1-E20) and judges each claim by paired per-run differences +-2 SE; this entry runs the same
comparison (50 runs x 400 iterations, seed 2016: at full size, the reproduction's own numbers) and
states each claim's verdict in the gallery's table format, with consensus LMS beside them as the
field's baseline.
"""

import re
from pathlib import Path

import numpy as np

import diffswarm
from diffswarm import gallery, presets, style, summary

NAME = "seed_paper"
ALGORITHMS = ("atc", "proposed", "consensus")  # consensus: the field's baseline beside them (it changes no bit of the others)
RUNS, ITERATIONS = gallery.scale(50), gallery.scale(400, floor=20)
# sphinx-gallery runs the script without __file__, in its own folder
HERE = Path(globals().get("__file__", "plot_seed_paper.py")).resolve().parent
FULL = HERE.parents[1] / "docs" / "reproduction" / "summary.md"
SOURCE = ("A. Rastegarnia, A. Khalili and M. K. Islam, \"A self-organizing diffusion mobile adaptive network for pursuing "
          "a target\", Am. J. Signal Process. 6(2), 25-31, 2016 (the seed paper); the full reproduction: "
          "docs/reproduction/summary.md, `diffswarm reproduce --out DIR`")


def scenario(runs=RUNS, iterations=ITERATIONS):
    """The reproduction's scenario: presets.paper() with ATC, the proposed algorithm and consensus.

    Parameters
    ----------
    runs, iterations : int
        Monte Carlo runs and iterations.

    Returns
    -------
    Config
        The mobile scenario.
    """
    snaps = [s for s in (1, 50, 150, 300) if s < iterations]
    return presets.paper().replace(**{"simulation.algorithms": list(ALGORITHMS), "simulation.runs": runs,
                                      "simulation.iterations": iterations, "simulation.snapshots": snaps})


def full_verdicts(path=FULL) -> dict:
    """The verdicts of the committed full reproduction, {figure: verdict}, read from its summary.md.

    Parameters
    ----------
    path : pathlib.Path
        docs/reproduction/summary.md.

    Returns
    -------
    dict
        {"Fig. 2": "NOT HELD", ...}; empty when the file is not there (the entry run outside the repository).
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError:
        return {}
    return {m.group(2): m.group(1) for m in re.finditer(r"^- \*\*([^*]+)\*\* \((Fig\. \d)\)", text, flags=re.M)}


def _per_run_mean(da):
    with np.errstate(invalid="ignore"):
        return np.nanmean(da.transpose("run", "iteration").values, axis=1)


def experiment(cfg):
    """Run the comparison and judge the claims (:func:`diffswarm.summary.check_claims`).

    Parameters
    ----------
    cfg : Config
        :func:`scenario`.

    Returns
    -------
    tuple
        (Dataset with per-run curves, rows, claims).
    """
    ds = diffswarm.simulate(cfg, keep_runs=True)
    claims = {c.figure: c for c in summary.check_claims(ds, cfg)}
    full = full_verdicts()
    atc, prop = ds.sel(algorithm="atc"), ds.sel(algorithm="proposed")
    T = ds.sizes["iteration"]
    rows = []
    for a in ALGORITHMS:
        d = ds.sel(algorithm=a)
        rows.append(gallery.db_row(f"{style.label(a)}: network MSD at i = {T - 1}",
                                   "not in the paper" if a == "consensus" else "a curve (empty figure file)", None,
                                   float(d.msd.values[-1]), float(d.msd_se.values[-1])))
    rows.append(gallery.gain_row(f"consensus / ATC: network MSD at i = {T - 1}", "not in the paper", None, None,
                                 ds.msd_run.sel(algorithm="consensus").values[:, -1], atc.msd_run.values[:, -1]))

    def verdict(fig):
        here = claims[fig].verdict if fig in claims else "not judged"
        return f"{here} here" + (f"; {full[fig]} in the full reproduction" if fig in full else "")

    for i in summary.checkpoints(ds):
        rows.append(gallery.gain_row(f"Fig. 2 (lower MSD): proposed / ATC at i = {i} [{verdict('Fig. 2')}]",
                                     "< 0 dB (proposed lower)", None, None, prop.msd_run.values[:, i], atc.msd_run.values[:, i]))
    both = np.isfinite(prop.capture.values) & np.isfinite(atc.capture.values)
    arrival = (prop.capture.values - atc.capture.values)[both]
    rows.append(gallery.runs_row(f"Fig. 3 (faster): arrival, proposed - ATC ({both.sum()} of {both.size} runs arrive) "
                                 f"[{verdict('Fig. 3')}]", "< 0 (proposed earlier)", None, arrival, "iterations"))
    rows.append(gallery.runs_row(f"Fig. 5 (fewer neighbours): mean neighbours, proposed - ATC [{verdict('Fig. 5')}]",
                                 "< 0 (fewer)", None, _per_run_mean(prop.neighbors_run) - _per_run_mean(atc.neighbors_run), "1"))
    mu = prop.step_size_run.transpose("run", "iteration").values
    rows.append(gallery.runs_row(f"Fig. 4 (step rises, then decays): proposed's mean step at i = {T - 1} [{verdict('Fig. 4')}]",
                                 f"decays towards mu_min = {cfg.stepsize.mu_min:g}", None, mu[:, -1], "1"))
    return ds, rows, claims


def draw(ds):
    """(a) Fig. 2's MSD, (b) Fig. 4's mean step, (c) Fig. 5's mean neighbours, each +-2 SE.

    Parameters
    ----------
    ds : xarray.Dataset
        The simulation.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, axes = gallery.figure(13.5, 4.2, 1, 3)
    st = style.styles(ALGORITHMS)
    it = ds.iteration.values
    for a in ALGORITHMS:
        gallery.plot_db(axes[0], it, ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values, st[a], style.label(a))
    axes[0].set_ylabel(f"network MSD ({style.db(ds.msd.attrs.get('units', '1'))})")
    for ax, var, text in ((axes[1], "step_size", "mean step size $\\bar\\mu$ (1)"), (axes[2], "neighbors", "mean neighbours (node)")):
        for a in ALGORITHMS:
            m, se = ds[var].sel(algorithm=a).values, ds[f"{var}_se"].sel(algorithm=a).values
            ax.fill_between(it, m - 2 * se, m + 2 * se, color=st[a]["color"], alpha=style.BAND_ALPHA, lw=0)
            ax.plot(it, m, color=st[a]["color"], marker=st[a]["marker"], markevery=max(1, len(it) // 8), ms=4, lw=1.0,
                    label=style.label(a))
        ax.set_ylabel(text)
    for ax, title, where in zip(axes, ("(a) Fig. 2: MSD", "(b) Fig. 4: mean step size", "(c) Fig. 5: neighbours combined"),
                                ("upper right", "upper right", "center right")):
        ax.set_xlabel("iteration i (time steps)")
        ax.set_title(f"{title}, bands $\\pm$2 SE over {ds.attrs['runs']} runs", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(loc=where, fontsize=7)
    return fig


def main():
    """Run the entry and write ``seed_paper.png`` and ``seed_paper.md``."""
    args = gallery.arguments("The seed paper: a self-organizing mobile network pursuing a target")
    cfg = scenario()
    ds, rows, claims = experiment(cfg)
    setting = (f"N = {cfg.network.nodes}, M = {cfg.network.dim}, w° = ({cfg.target.position[0]:g}, {cfg.target.position[1]:g}), "
               f"kappa = {cfg.sensing.kappa:g}, the {cfg.neighbors.n_nn} nearest within R = {cfg.neighbors.radius:g}, mu = "
               f"{cfg.diffusion.mu:g} (ATC), the distance-based step in [{cfg.stepsize.mu_min:g}, {cfg.stepsize.mu_max:g}] with "
               f"selective cooperation (proposed), xi = ({cfg.motion.xi1:g}, {cfg.motion.xi2:g}, {cfg.motion.xi3:g}); "
               f"{ds.attrs['runs']} runs x {cfg.simulation.iterations} iterations, seed {cfg.simulation.seed} (docs/model.md 2.1)")
    judged = "; ".join(f"{fig}: {c.verdict}" for fig, c in claims.items()) or "none (too few runs or iterations)"
    note = ("The paper gives no number and its figure files are empty, so the paper column holds its claims; the verdict of "
            "each claim in this run (and, in brackets, in the committed full reproduction, docs/reproduction/summary.md, "
            f"which `diffswarm reproduce --out DIR` regenerates) is computed, never typed: {judged}. Differences are "
            "proposed - ATC, run by run (both see the same placement and noise), +-2 SE; the MSD's as the dB ratio of the "
            "run means with its paired delta-method band. Where diffswarm disagrees with the paper it is because of the "
            "resolved equations: the motion law sets the speed, not mu (docs/model.md E17), and in the noise-limited far "
            "field the step mu_max = 1 costs about 4.8 dB against mu = 0.5, on top of the cooperation that selective "
            "cooperation gives up (E12, E18), so the proposed algorithm's MSD is higher for most of the run. There is no theory for this mobile network (the static theory does not describe a "
            "moving swarm).")
    md = gallery.table("The seed paper: a self-organizing mobile network pursuing a target", setting, rows, SOURCE, note)
    gallery.write(args.out, NAME, draw(ds), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/seed_paper.png"
