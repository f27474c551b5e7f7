"""
A swarm that splits between two targets: adaptive clustering (Zhao & Sayed 2015)
=================================================================================

Zhao and Sayed (2015, "Distributed clustering and learning over networks", IEEE TSP 63(13)) let
every node of a network whose nodes pursue different tasks learn which neighbours share its task:
it keeps a non-cooperative estimate beside its diffusion estimate, trusts a neighbour while their
non-cooperative estimates stay close, and combines with the trusted ones only. They show, on static
networks, that the probability of a wrong clustering decision decays exponentially in 1/mu, so that
the clustered network reaches the accuracy of diffusion with the clusters known. This entry checks
that claim on a static network of two clusters (diffswarm's theory: ATC with A restricted to the
true clusters, exact once the clustering is right), and then does what no published number covers:
a mobile swarm whose nodes measure two well-separated targets (node k measures target k mod 2,
preset ``split``). With clustering the swarm splits, each group at its own target; ATC without it
mixes the two tasks and settles between the targets.
"""

import numpy as np

import diffswarm
from diffswarm import gallery, plots, presets, style
from diffswarm.algorithms import ALGORITHMS
from diffswarm.stages.clustering import clustered_theory
from diffswarm.static import resolve

NAME = "split"
MOBILE = ("atc", "clustering")
STATIC = ("noncooperative", "atc", "clustering")
RUNS, ITERATIONS = gallery.scale(50), gallery.scale(400, floor=60)
STATIC_RUNS, STATIC_ITERATIONS = gallery.scale(200), gallery.scale(600, floor=80)
STEADY = 0.5  # the static steady-state window: the last half of the iterations
CLUSTERS = [0] * 5 + [1] * 5
SOURCE = ("X. Zhao and A. H. Sayed, \"Distributed clustering and learning over networks\", IEEE Trans. Signal "
          "Process. 63(13), 3285-3300, 2015 (static networks); the mobile split swarm is diffswarm's own setting")
NONE = "none published"


def mobile_scenario(runs=RUNS, iterations=ITERATIONS):
    """The ``split`` preset: two targets 141 apart, node k measures target k mod 2, ATC against clustering.

    Parameters
    ----------
    runs, iterations : int
        Monte Carlo runs and iterations.

    Returns
    -------
    Config
        The mobile scenario.
    """
    snaps = sorted({0, min(60, iterations - 1), min(150, iterations - 1), iterations - 1})
    return presets.split().replace(**{"simulation.runs": runs, "simulation.iterations": iterations,
                                      "simulation.snapshots": snaps})


def static_scenario(runs=STATIC_RUNS, iterations=STATIC_ITERATIONS):
    """The static preset (N = 10, M = 2, Metropolis A, C = I, mu = 0.05, sigma_v^2 = 0.1) with two
    clusters of five nodes, w° = (1, 1) and (-1, -1), and theta = 1.

    Parameters
    ----------
    runs, iterations : int
        Monte Carlo runs and iterations.

    Returns
    -------
    StaticConfig
        The static scenario.
    """
    return presets.static().replace(**{"data.clusters": CLUSTERS, "data.w_o_clusters": [[1.0, 1.0], [-1.0, -1.0]],
                                       "orders.clustering.threshold": 1.0, "simulation.algorithms": list(STATIC),
                                       "simulation.runs": runs, "simulation.iterations": iterations,
                                       "simulation.steady_fraction": STEADY, "simulation.theory": False})


def static_experiment(cfg):
    """The static claims: clustering's steady state against ATC over the true clusters (theory),
    the links it keeps, and its gain over the nodes alone; ATC's bias on the same data.

    Parameters
    ----------
    cfg : StaticConfig
        :func:`static_scenario`.

    Returns
    -------
    tuple
        (Dataset with per-run curves, list of gallery.Row, the theory's transient).
    """
    links = {}
    ds = diffswarm.simulate_static(cfg, keep_runs=True, stages={"after": {"diffuse": lambda order_state: links.update(
        last=order_state["clustering"]["links"].copy()) or {}}})
    net = resolve(cfg)
    pred = clustered_theory(cfg, net, ALGORITHMS["clustering"])
    steady = {a: gallery.tail_mean(ds.msd_run.sel(algorithm=a).transpose("run", "iteration").values, STEADY) for a in STATIC}
    R = cfg.simulation.runs
    rows = [gallery.db_row("clustering: steady-state MSD, against ATC over the true clusters (theory)",
                           "equal as mu -> 0", pred.steady, float(steady["clustering"].mean()),
                           float(steady["clustering"].std(ddof=1) / np.sqrt(R)), approximate=True)]
    graph = net.adjacency.astype(bool) & ~np.eye(net.N, dtype=bool)
    same = np.equal.outer(CLUSTERS, CLUSTERS)
    kept = links["last"][STATIC.index("clustering") * R:(STATIC.index("clustering") + 1) * R]  # (runs, N, N)
    right = (kept == (graph & same)[None]) & graph[None]  # over the graph's directed links only
    rows.append(gallery.runs_row("clustering: share of the graph's links decided right at the end (trusted iff one cluster)",
                                 "-> 1 as mu -> 0", None, right.sum(axis=(1, 2)) / graph.sum(), "1"))
    rows.append(gallery.gain_row("steady-state MSD of the nodes alone / clustering", "the gain of diffusion within a cluster",
                                 None, None, steady["noncooperative"], steady["clustering"]))
    rows.append(gallery.db_row("ATC on the same data: steady-state MSD (biased by the compromise between the tasks)",
                               "clustering needed", None, float(steady["atc"].mean()), float(steady["atc"].std(ddof=1) / np.sqrt(R))))
    return ds, rows, pred.transient


def mobile_experiment(cfg):
    """The split swarm: purity, runs that end split and when, nodes at each target, MSD per target.

    Parameters
    ----------
    cfg : Config
        :func:`mobile_scenario`.

    Returns
    -------
    tuple
        (Dataset with per-run curves, list of gallery.Row).
    """
    ds = diffswarm.simulate(cfg, keep_runs=True)
    rows = []
    for a in MOBILE:
        d = ds.sel(algorithm=a)
        rows.append(gallery.runs_row(f"{style.label(a)}: cluster purity, last tenth of the run", NONE, None,
                                     d.purity_final_run.values))
    for a in MOBILE:
        d = ds.sel(algorithm=a)
        rows.append(gallery.runs_row(f"{style.label(a)}: fraction of runs that end split (every node nearer its own target)",
                                     NONE, None, np.isfinite(d.split_time.values).astype(float)))
    st = ds.sel(algorithm="clustering").split_time.values
    rows.append(gallery.runs_row("clustering: split iteration (runs that end split)", NONE, None, st, "iterations"))
    for a in MOBILE:
        d = ds.sel(algorithm=a)
        for t in range(ds.sizes["task"]):
            rows.append(gallery.runs_row(f"{style.label(a)}: fraction of the nodes at target {t} at the end", NONE, None,
                                         d.at_target_run.sel(task=t).values[:, -1]))
    for a in MOBILE:
        d = ds.sel(algorithm=a)
        for t in range(ds.sizes["task"]):
            final = d.msd_target_run.sel(task=t).values[:, -1]
            rows.append(gallery.db_row(f"{style.label(a)}: MSD of target {t}'s nodes at the end", NONE, None, float(final.mean()),
                                       float(final.std(ddof=1) / np.sqrt(final.size)) if final.size > 1 else np.nan))
    return ds, rows


def draw(ds, static_ds, transient):
    """(a, b) each algorithm's swarm at the snapshots of the first run, coloured by task; (c) cluster
    purity; (d) the MSD of each target's nodes; (e) the nodes at each target; (f) the static network.

    Parameters
    ----------
    ds : xarray.Dataset
        The mobile simulation.
    static_ds : xarray.Dataset
        The static simulation.
    transient : numpy.ndarray
        The static theory's transient (ATC over the true clusters).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, axes = gallery.figure(15.0, 9.0, 2, 3)
    st = style.styles(list(MOBILE) + ["noncooperative"])
    task, T = ds.node_task.values, ds.sizes["task"]
    pts = np.concatenate([ds.positions.values.reshape(-1, 2), ds.targets.values])
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    c, half = (lo + hi) / 2, (hi - lo).max() / 2 * 1.08
    for ax, a, letter in zip(axes[0, :2], MOBILE, "ab"):
        pos = ds.positions.sel(algorithm=a).values
        n = pos.shape[0]
        for q in range(n):
            ax.scatter(pos[q, :, 0], pos[q, :, 1], s=8, c=[plots.task_color(t) for t in task], alpha=0.25 + 0.75 * (q + 1) / n, lw=0)
        ax.plot(ds.targets.values[:, 0], ds.targets.values[:, 1], ls="none", marker=style.TARGET["marker"], mfc="none", ms=12,
                mew=1.4, color=style.TARGET["color"], zorder=1)
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(style.POSITION[0])
        ax.set_ylabel(style.POSITION[1])
        snaps = ", ".join(str(int(s)) for s in ds.snapshot.values)
        ax.set_title(f"({letter}) {style.label(a)}, run {ds.attrs['snapshot_run']}, i = {snaps}", fontsize=9,
                     color=st[a]["color"])
        ax.grid(alpha=0.3)
    handles = [axes[0, 0].scatter([], [], s=12, color=plots.task_color(t), label=f"nodes of target {t}") for t in range(T)]
    handles += axes[0, 0].plot([], [], ls="none", marker=style.TARGET["marker"], mfc="none", ms=9, mew=1.4,
                               color=style.TARGET["color"], label="targets")
    axes[0, 0].legend(handles=handles, loc="upper right", fontsize=7)
    it = ds.iteration.values
    ax = axes[0, 2]
    for a in MOBILE:
        per = ds.purity_run.sel(algorithm=a).transpose("run", "iteration").values
        m, se = np.nanmean(per, axis=0), np.nanstd(per, axis=0, ddof=1) / np.sqrt(per.shape[0])
        ax.fill_between(it, m - 2 * se, m + 2 * se, color=st[a]["color"], alpha=style.BAND_ALPHA, lw=0)
        ax.plot(it, m, color=st[a]["color"], marker=st[a]["marker"], markevery=max(1, len(it) // 8), ms=4, label=style.label(a))
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("iteration i (time steps)")
    ax.set_ylabel("cluster purity (fraction of combining links)")
    ax.set_title("(c) links within a task: bands $\\pm$2 SE", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)
    ax = axes[1, 0]
    dashes = ("-", "--")
    for a in MOBILE:
        for t in range(T):
            ax.plot(it, ds.msd_target_db.sel(algorithm=a, task=t).values, color=st[a]["color"], ls=dashes[t % 2],
                    label=f"{a}, target {t}'s nodes")
    ax.set_xlabel("iteration i (time steps)")
    ax.set_ylabel(f"MSD of each target's nodes ({style.db('distance unit^2')})")
    ax.set_title("(d) MSD per target (run mean)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=7)
    ax = axes[1, 1]
    for a in MOBILE:
        for t in range(T):
            ax.plot(it, ds.at_target.sel(algorithm=a, task=t).values, color=st[a]["color"], ls=dashes[t % 2],
                    label=f"{style.label(a)}, at target {t}")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("iteration i (time steps)")
    ax.set_ylabel("share of the nodes (fraction)")
    ax.set_title(f"(e) nodes within {ds.attrs['capture_radius']:g} of each target (run mean)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=7)
    ax = axes[1, 2]
    sit = static_ds.iteration.values
    for a in STATIC:
        gallery.plot_db(ax, sit, static_ds.msd.sel(algorithm=a).values, static_ds.msd_se.sel(algorithm=a).values, st[a],
                        style.label(a), theory=transient if a == "clustering" else None)
    ax.plot([], [], color="0.3", lw=1.6, ls="--", label="theory: ATC over the true clusters")
    ax.set_xlabel("iteration i")
    ax.set_ylabel(f"network MSD ({style.db('1')})")
    ax.set_title(f"(f) static, two clusters of 5 nodes: bands $\\pm$2 SE over {static_ds.attrs['runs']} runs", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(loc="center right", fontsize=7)
    return fig


def main():
    """Run the entry and write ``split.png`` and ``split.md``."""
    args = gallery.arguments("A swarm that splits between two targets: adaptive clustering (Zhao & Sayed 2015)")
    scfg, mcfg = static_scenario(), mobile_scenario()
    sds, srows, transient = static_experiment(scfg)
    mds, mrows = mobile_experiment(mcfg)
    t = mcfg.targets.list
    setting = (f"static: N = {scfg.graph.nodes} nodes (random geometric graph, seed {scfg.graph.seed}), M = {scfg.data.taps}, "
               f"two clusters of 5 with w° = (1, 1) and (-1, -1), Gaussian regressors, sigma_v^2 = {scfg.data.sigma_v2[0]:g}, "
               f"Metropolis A, C = I, mu = {scfg.diffusion.mu[0]:g}, theta = 1, nu = 0.1, {sds.attrs['runs']} runs x "
               f"{scfg.simulation.iterations} iterations; mobile (preset split): N = {mcfg.network.nodes} nodes from "
               f"[0, {mcfg.initial.size:g}]^2, targets at ({t[0].position[0]:g}, {t[0].position[1]:g}) and "
               f"({t[1].position[0]:g}, {t[1].position[1]:g}), node k measures target k mod 2 (range and direction, kappa = "
               f"{mcfg.sensing.kappa:g}), {mcfg.neighbors.n_nn} nearest within R = {mcfg.neighbors.radius:g}, mu = "
               f"{mcfg.diffusion.mu:g}, normalised spacing with xi3 = {mcfg.motion.xi3:g}, theta = 20, nu = 0.1; "
               f"{mds.attrs['runs']} runs x {mcfg.simulation.iterations} iterations, seed {mcfg.simulation.seed}")
    note = ("Zhao and Sayed give no number for this static setting: their claims are that wrong clustering decisions "
            "become rare as mu -> 0 and that the clustered network then performs as diffusion with the clusters known. "
            "diffswarm's theory of the clustered order is that limit, ATC with A restricted to the true clusters and "
            "renormalised (theory.multitask_msd with eta = 0), an approximation stated as such: it does not model a "
            "clustering error, and in the first iterations, before the non-cooperative estimates have separated, the nodes "
            "still trust the other cluster (panel f: the simulated transient starts on ATC's biased curve). For the split "
            "swarm there is no published number: no paper or public code splits a mobile swarm between targets, so the "
            "rows state diffswarm's simulation only. diffswarm's trust test smooths the squared distance (nu = 0.1) where "
            "the paper tests the instantaneous distance; the preset weakens the spacing spring (normalised, xi3 = 0.5, "
            "R = 3.5) so that no spring can hold a node against its pull towards its own estimate.")
    md = gallery.table("A swarm that splits between two targets: adaptive clustering (Zhao & Sayed 2015)", setting,
                       srows + mrows, SOURCE, note)
    gallery.write(args.out, NAME, draw(mds, sds, transient), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/split.png"
