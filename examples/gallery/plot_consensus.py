"""
Diffusion outperforms consensus (Tu & Sayed 2012)
=================================================

Tu and Sayed (2012, "Diffusion strategies outperform consensus strategies for distributed
estimation over adaptive networks", IEEE TSP 60(12)) compare consensus LMS, w_k <- sum_l a_lk w_l +
mu_k u_k^T (d_k - u_k w_k) (combination and gradient both at w_{i-1}), with the diffusion orders ATC
and CTA. Their analysis shows that, for the same A and steps, diffusion converges faster and reaches
a lower MSD, and that its mean-square stability does not depend on A: stable nodes make a stable
diffusion network. Consensus can instead become unstable although every node alone is stable: its
mean error matrix A^T - M R has the eigenvalues lambda(A) - mu sigma_u^2, which leave the unit disc
when A has an eigenvalue near -1. The entry shows both on diffswarm: ATC, CTA and consensus on a
20-node network (exact theory against simulation), and the two-node network (M = 2, sigma_u^2 = 1,
mu = 0.4, A = [[0.1, 0.9], [0.9, 0.1]], C = I) on which each node alone and both diffusion orders
converge while consensus diverges, with the spectral radii of the mean and mean-square error
recursions and, against the step size, where each order stops being stable.
"""

import dataclasses
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the theory's small dense algebra: one BLAS thread is as fast, and
# many times faster when the cores are busy

import numpy as np  # noqa: E402

import diffswarm  # noqa: E402
from diffswarm import gallery, presets, style, theory  # noqa: E402
from diffswarm.static import resolve  # noqa: E402

NAME = "consensus"
ORDERS = ("atc", "cta", "consensus")
ALGORITHMS = ("noncooperative",) + ORDERS
STEADY = 0.5
# one network: 20 nodes, heterogeneous regressors and noise, the averaging rule a_lk = 1 / n_k
N1, M1, MU1 = 20, 2, 0.2
RUNS1, ITERATIONS1 = gallery.scale(200), gallery.scale(600, floor=20)
# Tu & Sayed's two-node example (tests/test_open_algorithms.py TWO and A_TWO)
A_TWO = np.array([[0.1, 0.9], [0.9, 0.1]])
MU_TWO, SIGMA_V2_TWO = 0.4, 0.01
RUNS2, ITERATIONS2 = gallery.scale(400), gallery.scale(1000, floor=40)
STEADY2 = 0.8  # a long window: near its edge a node's MSD has a heavy upper tail, which a long time average tames
SOURCE = ("S.-Y. Tu and A. H. Sayed, \"Diffusion strategies outperform consensus strategies for distributed estimation "
          "over adaptive networks\", IEEE Trans. Signal Process. 60(12), 6217-6234, 2012")


def network_one(runs=RUNS1, iterations=ITERATIONS1):
    """The 20-node network: random geometric graph, sigma_u,k^2 from 0.5 to 1.5, sigma_v,k^2 from 1e-3
    to 1e-1, mu = 0.2, uniform (averaging) A, C = I.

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
        "graph.nodes": N1, "graph.radius": 0.4, "data.taps": M1, "data.sigma_u2": np.linspace(0.5, 1.5, N1).tolist(),
        "data.sigma_v2": np.geomspace(1e-3, 1e-1, N1).tolist(), "diffusion.mu": [MU1], "diffusion.combination": "uniform",
        "simulation.algorithms": list(ALGORITHMS), "simulation.runs": runs, "simulation.iterations": iterations,
        "simulation.steady_fraction": STEADY})


def two_nodes(runs=RUNS2, iterations=ITERATIONS2):
    """The two-node network (A given separately: :data:`A_TWO`); the theory's pre-check is off so
    that consensus runs (and diverges) beside the others.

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
        "graph.kind": "adjacency", "graph.adjacency": [[0, 1], [1, 0]], "data.taps": 2, "data.sigma_u2": [1.0],
        "data.sigma_v2": [SIGMA_V2_TWO], "diffusion.mu": [MU_TWO], "simulation.algorithms": list(ALGORITHMS),
        "simulation.runs": runs, "simulation.iterations": iterations, "simulation.steady_fraction": STEADY2,
        "simulation.theory": False})


def radii(A, mu, sigma_u2, sigma_v2, M, order):
    """Spectral radii of an order's mean error recursion B = X - Y M R Z and of its mean-square
    operator (:class:`diffswarm.theory.ExactRecursion`), C = I, Gaussian regressors; neither is
    refused when it is >= 1.

    Parameters
    ----------
    A : (N, N) array_like
        The combination matrix (I for the nodes alone).
    mu, sigma_u2, sigma_v2 : float or array_like
        Steps, regressor and noise variances.
    M : int
        Taps.
    order : str
        'atc', 'cta' or 'consensus'.

    Returns
    -------
    tuple of float
        (mean, mean-square) spectral radii.
    """
    N = np.asarray(A).shape[0]
    su = np.broadcast_to(np.asarray(sigma_u2, float), (N,))
    B, _ = theory.error_recursion(A, np.eye(N), mu, theory.isotropic(su, M), sigma_v2=sigma_v2, order=order)
    ms = theory.ExactRecursion(A, np.eye(N), mu, sigma_v2, sigma_u2, M, "gaussian", order).radius()
    return float(np.max(np.abs(np.linalg.eigvals(B)))), float(ms)


def exact_curve(A, mu, sigma_u2, sigma_v2, M, order, w_o, iterations):
    """The exact MSD transient W_i = T(W_{i-1}) from w_{k,-1} = 0, without the steady-state solve
    (so that it runs for an unstable order too).

    Parameters
    ----------
    A : (N, N) array_like
        The combination matrix.
    mu, sigma_u2, sigma_v2 : float or array_like
        Steps, regressor and noise variances.
    M : int
        Taps.
    order : str
        The update order.
    w_o : (M,) array_like
        The true w°.
    iterations : int
        Length.

    Returns
    -------
    numpy.ndarray
        (iterations,) the network MSD.
    """
    rec = theory.ExactRecursion(A, np.eye(np.asarray(A).shape[0]), mu, sigma_v2, sigma_u2, M, "gaussian", order)
    W, out, k = rec.initial(w_o), np.empty(iterations), np.arange(rec.N)
    for i in range(iterations):
        W = rec(W)
        out[i] = np.trace(W[k, k], axis1=1, axis2=2).mean()
    return out


def experiment_one(cfg):
    """ATC, CTA, consensus and the nodes alone on one network: theory against simulation.

    Parameters
    ----------
    cfg : StaticConfig
        :func:`network_one`.

    Returns
    -------
    tuple
        (Dataset, rows, mean-square radii {order: float}).
    """
    ds = diffswarm.simulate_static(cfg, keep_runs=True)
    net = resolve(cfg)
    T = cfg.simulation.iterations
    window = f"mean over i = {int(T * (1 - STEADY))}..{T - 1}"
    th = {a: float(gallery.tail_mean(ds.msd_theory.sel(algorithm=a).values, STEADY)) for a in ALGORITHMS}
    runs = {a: gallery.tail_mean(ds.msd_run.sel(algorithm=a).values, STEADY) for a in ALGORITHMS}
    rows = [gallery.db_row(f"20 nodes, {style.label(a)}: steady-state MSD ({window})", "curves, no number", th[a],
                           float(ds.msd_steady.sel(algorithm=a)), float(ds.msd_steady_se.sel(algorithm=a))) for a in ALGORITHMS]
    for a in ("atc", "cta"):
        rows.append(gallery.gain_row(f"20 nodes, MSD of consensus / {a.upper()}", "> 0 dB (diffusion lower)", th["consensus"], th[a],
                                     runs["consensus"], runs[a]))
    rows.append(gallery.gain_row("20 nodes, MSD of CTA / ATC", "> 0 dB (ATC lower)", th["cta"], th["atc"], runs["cta"], runs["atc"]))
    ms = {o: radii(net.A, net.mu, net.sigma_u2, net.sigma_v2, M1, o)[1] for o in ORDERS}
    for o in ORDERS:
        claim = "the largest (slowest)" if o == "consensus" else "below consensus' (faster)"
        rows.append(gallery.Row(f"20 nodes, {style.label(o)}: mean-square spectral radius", claim, ms[o], None, None, "1", 4))
    return ds, rows, ms


def experiment_two(cfg):
    """The two-node network: radii, the stable orders' MSD against theory, consensus' divergence.

    Parameters
    ----------
    cfg : StaticConfig
        :func:`two_nodes`.

    Returns
    -------
    tuple
        (Dataset, rows, exact curves {algorithm: (T,) or None}, radii {algorithm: (mean, ms)}).
    """
    ds = diffswarm.simulate_static(cfg, A=A_TWO, keep_runs=True, raise_on_divergence=False)
    net = resolve(cfg)
    M, T, su = cfg.data.taps, cfg.simulation.iterations, 1.0
    own = {"noncooperative": (np.eye(2), "atc"), "atc": (A_TWO, "atc"), "cta": (A_TWO, "cta"), "consensus": (A_TWO, "consensus")}
    r = {a: radii(A, MU_TWO, su, SIGMA_V2_TWO, M, o) for a, (A, o) in own.items()}
    # the paper's mean recursions in closed form: |1 - mu sigma_u^2| alone and for diffusion (A^T (1 - mu sigma_u^2)),
    # max_j |lambda_j(A) - mu sigma_u^2| for consensus (A^T - mu sigma_u^2 I)
    closed = {a: abs(1 - MU_TWO * su) for a in ("noncooperative", "atc", "cta")}
    closed["consensus"] = float(np.max(np.abs(np.linalg.eigvals(A_TWO) - MU_TWO * su)))
    rows = []
    for a in ALGORITHMS:
        rows.append(gallery.Row(f"two nodes, {style.label(a)}: mean spectral radius, closed form vs diffswarm's B",
                                closed[a], r[a][0], None, None, "1", 4))
    for a in ALGORITHMS:
        rows.append(gallery.Row(f"two nodes, {style.label(a)}: mean-square spectral radius",
                                "> 1 (unstable)" if a == "consensus" else "< 1 (stable)", r[a][1], None, None, "1", 4))
    curves = {a: exact_curve(*own[a][:1], MU_TWO, su, SIGMA_V2_TWO, M, own[a][1], net.w_o, T) for a in ALGORITHMS}
    window = f"mean over i = {int(T * (1 - STEADY2))}..{T - 1}"
    for a in ALGORITHMS[:3]:
        d = ds.sel(algorithm=a)
        x = gallery.tail_mean(ds.msd_run.sel(algorithm=a).values, STEADY2)
        kurtosis = float(((x - x.mean()) ** 4).mean() / x.var() ** 2) if x.size > 1 and x.var() > 0 else float("nan")
        rows.append(gallery.db_row(f"two nodes, {style.label(a)}: steady-state MSD ({window}; per-run kurtosis {kurtosis:.0f})",
                                   "converges", float(gallery.tail_mean(curves[a], STEADY2)), float(d.msd_steady),
                                   float(d.msd_steady_se)))
    at = ds.diverged_at.sel(algorithm="consensus").values
    diverged = at[at >= 0]
    rows.append(gallery.Row(f"two nodes, consensus: runs diverged (of {at.size}; MSD past "
                            f"{cfg.simulation.divergence_factor:g} x its start)", "diverges", None, float(diverged.size), None, "runs", 0))
    if diverged.size:
        rows.append(dataclasses.replace(gallery.runs_row("two nodes, consensus: iteration at which a run diverged", "diverges",
                                                         None, diverged, "iterations"), digits=1))
    return ds, rows, curves, r


def step_sweep(mus):
    """Mean-square spectral radius against the common step on the two-node network.

    Parameters
    ----------
    mus : array_like
        The steps.

    Returns
    -------
    dict
        {algorithm: (len(mus),) radii}.
    """
    own = {"noncooperative": (np.eye(2), "atc"), "atc": (A_TWO, "atc"), "cta": (A_TWO, "cta"), "consensus": (A_TWO, "consensus")}
    return {a: np.array([radii(A, mu, 1.0, SIGMA_V2_TWO, 2, o)[1] for mu in mus]) for a, (A, o) in own.items()}


def draw(ds1, ds2, curves2, mus, sweep):
    """(a) the 20-node network's MSD with the exact theory dashed; (b) the two-node network, where
    consensus diverges; (c) mean-square spectral radii against mu on the two-node network.

    Parameters
    ----------
    ds1, ds2 : xarray.Dataset
        The two simulations.
    curves2 : dict
        The two-node network's exact transients.
    mus : numpy.ndarray
        The steps of the sweep.
    sweep : dict
        Its radii (:func:`step_sweep`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    fig, (a1, a2, a3) = gallery.figure(13.5, 4.4, 1, 3)
    st = style.styles(ALGORITHMS)
    units = style.db(ds1.msd.attrs.get("units", "1"))
    ranked = " < ".join(a.upper() for a in sorted(ORDERS, key=lambda a: float(ds1.msd_steady_theory.sel(algorithm=a))))
    for ax, ds, theo, title in ((a1, ds1, {a: ds1.msd_theory.sel(algorithm=a).values for a in ALGORITHMS}, f"(a) {N1} nodes, "
                                 f"$\\mu$ = {MU1:g}: exact MSD {ranked}"),
                                (a2, ds2, curves2, f"(b) two nodes, $\\mu$ = {MU_TWO:g}: consensus diverges")):
        it = ds.iteration.values
        for a in ALGORITHMS:
            m, se = ds.msd.sel(algorithm=a).values, ds.msd_se.sel(algorithm=a).values
            th = theo[a] if a != "consensus" or ax is a1 else None  # the exact E MSD of a diverging order: off the chart
            gallery.plot_db(ax, it, np.where(np.isfinite(m), m, np.nan), se, st[a], style.label(a), th)
        ax.plot([], [], color="0.3", lw=1.6, ls="--", label="dashed: exact theory")
        ax.set_xlabel("iteration i (time steps)")
        ax.set_ylabel(f"network MSD ({units})")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    for a in ALGORITHMS:
        a3.plot(mus, sweep[a], color=st[a]["color"], marker=st[a]["marker"], markevery=max(1, len(mus) // 8), ms=4, lw=1.2,
                label=style.label(a) + (" (A = I)" if a == "noncooperative" else ""))
    a3.axhline(1.0, color="0.2", lw=1.0, ls=":", label="stability edge (radius 1)")
    a3.axvline(MU_TWO, color="0.5", lw=1.0, ls="--", label=f"$\\mu$ = {MU_TWO:g} of (b)")
    a3.set_xlabel("common step $\\mu$")
    a3.set_ylabel("mean-square spectral radius (1)")
    a3.set_title("(c) two nodes: stability against the step", fontsize=9)
    a3.set_ylim(0, 2.0)
    a3.grid(alpha=0.3)
    a3.legend(loc="upper left", fontsize=7)
    return fig


def main():
    """Run the entry: both networks, the sweep, the table and the figure (``consensus.png``, ``.md``)."""
    args = gallery.arguments("Diffusion outperforms consensus (Tu & Sayed 2012)")
    cfg1, cfg2 = network_one(), two_nodes()
    ds1, rows1, ms1 = experiment_one(cfg1)
    ds2, rows2, curves2, r2 = experiment_two(cfg2)
    mus = np.linspace(0.02, 0.6, 59)
    sweep = step_sweep(mus)
    edge = {a: (float(mus[np.argmax(sweep[a] >= 1)]) if (sweep[a] >= 1).any() else None) for a in ALGORITHMS}
    setting = (f"(1) N = {N1} nodes (random geometric graph, radius {cfg1.graph.radius:g}), M = {M1}, Gaussian regressors with "
               f"sigma_u,k^2 from 0.5 to 1.5, sigma_v,k^2 from 1e-3 to 1e-1, mu = {MU1:g}, uniform A (a_lk = 1/n_k), C = I, "
               f"{ds1.attrs['runs']} runs x {cfg1.simulation.iterations} iterations; (2) N = 2, M = 2, sigma_u^2 = 1, "
               f"sigma_v^2 = {SIGMA_V2_TWO:g}, mu = {MU_TWO:g}, A = [[0.1, 0.9], [0.9, 0.1]], C = I, {ds2.attrs['runs']} runs x "
               f"{cfg2.simulation.iterations} iterations; steady state = the mean of the last {STEADY:g} (1) and {STEADY2:g} (2) of the "
               "iterations")
    sweep_text = "; ".join(f"{style.label(a)} from mu = {edge[a]:.2f}" if edge[a] is not None else f"{style.label(a)}: stable up to 0.6"
                           for a in ALGORITHMS)
    note = ("The paper's figures show curves, no table of numbers: the paper column holds its claims, and for the two-node "
            "network the closed forms of the mean recursions it analyses (|1 - mu sigma_u^2| for a node alone and for "
            "diffusion, max_j |lambda_j(A) - mu sigma_u^2| for consensus), evaluated here. The two-node network is the example "
            "of docs/design.md; the paper's own example may use other numbers. Consensus' exact E MSD on it grows by the "
            f"mean-square radius ({r2['consensus'][1]:.3f}) per iteration, but a run's MSD is a product of random factors "
            "with a heavy upper tail, so a run mean over a few hundred runs grows more slowly than its expectation: no "
            "simulated growth rate is compared with that radius; each run's divergence is reported instead (the guard "
            "simulation.divergence_factor). At mu = 0.4 a node alone is near its mean-square edge (mu = 0.5): a run's "
            "MSD has a heavy upper tail (the kurtosis of the per-run means is printed; 3 for a normal one), so the +-2 SE "
            "band of those rows is only indicative, and the three rows move together (they share every run's data). "
            "On the two-node network the mean-square radius passes 1 for: " + sweep_text
            + " (panel c): consensus loses stability at a step where every node alone and both diffusion orders are "
            "stable.")
    md = gallery.table("Diffusion outperforms consensus (Tu & Sayed 2012)", setting, rows1 + rows2, SOURCE, note)
    gallery.write(args.out, NAME, draw(ds1, ds2, curves2, mus, sweep), md, args.force)
    print(md)


if __name__ == "__main__":
    main()

# sphinx_gallery_thumbnail_path = "gallery/consensus.png"
