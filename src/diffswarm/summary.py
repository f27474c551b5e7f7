"""summary.md: a table per algorithm, then the seed paper's claims checked against this run.

Each claim gets a verdict (HELD, PARTLY HELD, NOT HELD) and the numbers behind it. Differences
between ATC and the proposed algorithm are judged with paired per-run differences (the two share
geometry and noise per run) and a 2-standard-error margin. Nothing here is tuned to make a claim
hold; model.md E17 and E18 explain why some do not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from .core.stats import run_se

CHECKPOINTS = (10, 100, 200, 300)


@dataclass(frozen=True)
class Claim:
    """One of the seed paper's claims judged on a run: its statement, the figure it comes from, the
    verdict ("HELD", "PARTLY HELD", "NOT HELD" or "CANNOT TELL") and the numbers behind it.
    """
    name: str
    figure: str
    verdict: str  # "HELD" | "PARTLY HELD" | "NOT HELD" | "CANNOT TELL" (the run cannot decide it)
    detail: str


def _db(x):
    return 10 * np.log10(x)


def checkpoints(ds) -> list[int]:
    """The iterations at which the table and the MSD claim are read: those of :data:`CHECKPOINTS`
    before the last iteration, then the last one, T - 1.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result.

    Returns
    -------
    list of int
        The checkpoint iterations.
    """
    T = ds.sizes["iteration"]
    pts = [i for i in CHECKPOINTS if i < T - 1]
    return pts + [T - 1]


def algorithm_table(ds: xr.Dataset) -> str:
    """The Markdown table of the algorithms: MSD (dB) at the checkpoints, the mean neighbour
    count, the messages per iteration and the arrival iteration (mean ± s.e. over the runs).

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result with ``msd_db``, ``neighbors``, ``messages`` and ``capture``.

    Returns
    -------
    str
        The table in Markdown.
    """
    pts = checkpoints(ds)
    head = ["algorithm"] + [f"MSD i={i} (dB)" if i != pts[-1] else f"MSD final i={i} (dB)" for i in pts] + [
        "mean neighbours", "messages / iteration", "arrival (centroid within %g)" % ds.attrs.get("capture_radius", 10)]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for a in ds.algorithm.values:
        d = ds.sel(algorithm=a)
        arr = d.capture.values
        ok = np.isfinite(arr)
        if ok.all():
            arrival = f"{arr.mean():.1f} ± {arr.std(ddof=1) / np.sqrt(arr.size) if arr.size > 1 else 0:.1f}"
        elif ok.any():
            arrival = f"{arr[ok].mean():.1f} ({ok.sum()} of {arr.size} runs arrive)"
        else:
            arrival = "never"
        cells = [str(a)] + [f"{float(d.msd_db[i]):.1f}" for i in pts] + [
            f"{float(d.neighbors.mean()):.2f}", f"{float(d.messages.mean()):.0f}", arrival]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def _paired(ds, var_run, i, a="proposed", b="atc"):
    """mean and standard error of (a - b) over runs at iteration i, from per-run curves."""
    diff = ds[var_run].sel(algorithm=a).values[:, i] - ds[var_run].sel(algorithm=b).values[:, i]
    n = diff.size
    return diff.mean(), (diff.std(ddof=1) / np.sqrt(n) if n > 1 else np.inf)


def decide(m: float, se: float) -> str:
    """'lower' or 'higher' when the paired mean differs from 0 by more than 2 SE; 'undecided'
    otherwise, and always when the SE is zero (up to rounding) or not finite: nothing to judge a
    difference by.

    Parameters
    ----------
    m : float
        The mean of the paired per-run differences.
    se : float
        Its standard error.

    Returns
    -------
    str
        ``"lower"``, ``"higher"`` or ``"undecided"``.
    """
    if not (np.isfinite(m) and np.isfinite(se)) or se <= 1e-12 * abs(m):  # zero up to rounding: identical runs
        return "undecided"
    return "lower" if m + 2 * se < 0 else ("higher" if m - 2 * se > 0 else "undecided")


def check_claims(ds: xr.Dataset, cfg) -> list[Claim]:
    """The paper's four claims, judged on ``ds`` (needs 'atc' and 'proposed' and per-run curves).

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result with per-run curves (``keep_runs``).
    cfg : Config
        Its scenario (the step-size settings mu_max, mu_min and far_test).

    Returns
    -------
    list of Claim
        The four claims (Figs. 2-5), or an empty list when 'atc', 'proposed' or per-run curves are
        missing.
    """
    algs = list(ds.algorithm.values)
    if not {"atc", "proposed"} <= set(algs) or "msd_run" not in ds:
        return []
    claims = []
    atc, prop = ds.sel(algorithm="atc"), ds.sel(algorithm="proposed")
    R = ds.sizes["run"]
    T = ds.sizes["iteration"]
    arrived = np.isfinite(prop.capture.values)

    # 1. Fig. 2: lower MSD
    parts, lower, higher = [], 0, 0
    for i in checkpoints(ds):
        m, se = _paired(ds, "msd_run", i)
        verdict = decide(m, se)
        lower += verdict == "lower"
        higher += verdict == "higher"
        word = {"undecided": "no significant difference" if se > 0 else "zero standard error"}.get(verdict, verdict)
        parts.append(f"i={i}: proposed {float(prop.msd_db[i]):.1f} dB vs ATC {float(atc.msd_db[i]):.1f} dB ({word})")
    n = len(parts)
    v = "HELD" if n and lower == n else ("PARTLY HELD" if lower else ("NOT HELD" if higher else "CANNOT TELL"))
    head = f"lower at {lower} of {n} checkpoints, higher at {higher}; "
    if R < 2:
        v, head = "CANNOT TELL", "one run has no standard error to judge a difference by; "
    claims.append(Claim("The proposed algorithm has lower MSD than ATC", "Fig. 2", v, head + "; ".join(parts)))

    # 2. Fig. 3: moves faster (arrives earlier)
    a_atc, a_prop = atc.capture.values, prop.capture.values
    both = np.isfinite(a_atc) & np.isfinite(a_prop)
    transit = slice(min(20, T - 1), max(min(150, T), min(20, T - 1) + 1))
    sp_atc, sp_prop = float(atc.mean_speed[transit].mean()), float(prop.mean_speed[transit].mean())
    if both.sum() >= 2:
        d = a_prop[both] - a_atc[both]
        m, se = d.mean(), d.std(ddof=1) / np.sqrt(d.size)
        v = {"lower": "HELD", "higher": "NOT HELD", "undecided": "CANNOT TELL"}[decide(m, se)]
        detail = (f"arrival (centroid within {ds.attrs.get('capture_radius', 10):g} of w°): proposed {a_prop[both].mean():.1f} vs "
                  f"ATC {a_atc[both].mean():.1f}, paired difference {m:+.2f} ± {se:.2f} iterations over {d.size} runs")
    else:
        v, detail = "CANNOT TELL", (f"both swarms reach the target in {int(both.sum())} of {R} runs within {T} iterations; "
                                    "comparing arrival times needs at least 2")
    detail += f"; mean speed over i = {transit.start}..{transit.stop - 1}: proposed {sp_prop:.3f} vs ATC {sp_atc:.3f}"
    claims.append(Claim("The proposed swarm moves faster to the target", "Fig. 3", v,
                        detail + " (the speed is set by the motion law, not by mu: model.md E17)"))

    # 3. Fig. 5: fewer neighbours
    n_atc, n_prop = float(atc.neighbors.mean()), float(prop.neighbors.mean())
    m_atc, m_prop = float(atc.messages.mean()), float(prop.messages.mean())
    v = "HELD" if n_prop < n_atc else "NOT HELD"
    claims.append(Claim("The proposed algorithm uses fewer neighbours (less communication)", "Fig. 5", v,
                        f"mean neighbours: proposed {n_prop:.2f} vs ATC {n_atc:.2f}; scalars sent per iteration: "
                        f"proposed {m_prop:.0f} vs ATC {m_atc:.0f} (the proposed rule still sends sigma^2-hat on every geometric link)"))

    # 4. Fig. 4: mu-bar rises iteratively to mu_max, then decays near the target
    mu = prop.step_size.values
    p = cfg.stepsize
    at_max = np.flatnonzero(mu >= p.mu_max - 1e-3 * (p.mu_max - p.mu_min))
    low = p.mu_min + 0.1 * (p.mu_max - p.mu_min)
    if at_max.size:
        i_max = int(at_max[0])
        rise = f"mu-bar reaches mu_max = {p.mu_max:g} at i = {i_max}" + (
            " (a jump, not an iterative rise; model.md E7)" if i_max < 2 else f" after a gradual rise from {mu[0]:.3f}")
        after = mu[i_max:]
        below = np.flatnonzero(after < 0.5 * (p.mu_max + p.mu_min))
        decays = bool(below.size) and mu[-1] <= low
        arr = prop.capture.values
        arr = f"mean arrival i = {np.nanmean(arr):.0f}" if np.isfinite(arr).any() else "the swarm does not arrive"
        decay = (f"falls below the midpoint at i = {i_max + int(below[0])} ({arr}) and ends at {mu[-1]:.3f}"
                 if below.size else f"does not decay (ends at {mu[-1]:.3f})")
        gradual = i_max >= 2
    else:
        rise, decay, decays, gradual = f"mu-bar never reaches mu_max (peak {mu.max():.3f})", f"ends at {mu[-1]:.3f}", False, False
    v = "HELD" if (gradual and decays) else ("PARTLY HELD" if decays or gradual else "NOT HELD")
    if not arrived.any():
        v, decay = "CANNOT TELL", f"the swarm does not reach the target within {T} iterations, so the decay near it is not observed"
    claims.append(Claim("The mean step size rises to mu_max, then decays near the target", "Fig. 4", v,
                        f"far_test = {p.far_test!r}: {rise}; {decay}"))
    return claims


def render(ds: xr.Dataset, cfg) -> str:
    """The summary.md of a mobile run: the header, the algorithm table, any divergence, and the paper's
    claims checked (only for a still target with no faults or adversaries).

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result.
    cfg : Config
        Its scenario.

    Returns
    -------
    str
        The Markdown text.
    """
    lines = ["# diffswarm summary", "",
             f"{ds.attrs['runs']} Monte Carlo runs x {ds.sizes['iteration']} iterations, seed {ds.attrs['seed']}, "
             f"N = {cfg.network.nodes}, M = {cfg.network.dim}, w° = {list(cfg.w_o)}; diffswarm {ds.attrs['diffswarm_version']}.",
             "MSD is averaged over runs in linear scale, then converted to dB.", "",
             algorithm_table(ds), ""]
    if "diverged" in ds.attrs:
        lines += [f"**Diverged** (those rows are +inf from their divergence on; no claim is judged on them): "
                  f"{ds.attrs['diverged']}.", ""]
    from .pursuit import changes

    completed = "diverged" not in ds.attrs or bool((ds["diverged_at"].sel(algorithm=["atc", "proposed"]) < 0).all()) \
        if {"atc", "proposed"} <= set(ds.algorithm.values) else "diverged" not in ds.attrs
    claims = check_claims(ds, cfg) if not changes(cfg) and completed else []
    if changes(cfg):
        lines += ["The paper's claims concern a target that stands still while nothing fails and nobody lies; this "
                  f"scenario changes that ({', '.join(changes(cfg))}), so they are not checked here: see the comparison "
                  "with the baseline below.", ""]
    if claims:
        lines += ["## The paper's claims in this run", ""]
        for c in claims:
            lines.append(f"- **{c.verdict}** ({c.figure}) {c.name}: {c.detail}.")
        lines += ["", "Verdicts compare paired per-run differences against 2 standard errors; CANNOT TELL means this run "
                  "cannot decide the claim (too few runs, a zero standard error, no significant difference either way, or too "
                  "few iterations to reach the target). See docs/model.md E17-E18 for "
                  "why, under the resolved equations, the variable step cannot speed the swarm up and why the proposed "
                  "algorithm's MSD is higher for most of the run.", ""]
    return "\n".join(lines)


def static_summary(ds) -> str:
    """The summary.md of a static network: per algorithm the simulated steady-state MSD with its 2 s.e.
    band, the exact theory, the first-order (tier 1) and Lyapunov (tier 2) values, and sim / theory.

    Parameters
    ----------
    ds : xarray.Dataset
        A static result (:func:`diffswarm.simulate_static`).

    Returns
    -------
    str
        The Markdown text.
    """
    db = lambda x: f"{10 * np.log10(x):.2f}" if np.isfinite(x) and x > 0 else "n/a"  # noqa: E731
    lines = ["# diffswarm static network", "",
             f"{ds.attrs['runs']} runs x {ds.sizes['iteration']} iterations, N = {ds.sizes['node_k']}, seed {ds.attrs['seed']}; "
             f"diffswarm {ds.attrs['diffswarm_version']}.", "",
             "| algorithm | simulated steady MSD (dB) | ± 2 s.e. (dB) | exact theory (dB) | first order (dB) | Lyapunov, tier 2 (dB) | sim / theory |",
             "|---|---|---|---|---|---|---|"]
    value = lambda d, name: float(d[name]) if name in d else np.nan  # noqa: E731  (no theory variable: none computed)
    for s in ds.algorithm.values:
        d = ds.sel(algorithm=s)
        m, se, th = float(d.msd_steady), float(d.msd_steady_se), value(d, "msd_steady_theory")
        ratio = f"{m / th:.3f}" if np.isfinite(th) and th > 0 else ("n/a (noise-free: 0)" if th == 0 else "n/a")
        band = f"{10 * np.log10((m + 2 * se) / m):.2f}" if np.isfinite(se) and m > 0 else "n/a"
        lines.append(f"| {s} | {db(m)} | {band} | {db(th)} | {db(value(d, 'msd_steady_first_order'))} | "
                     f"{db(value(d, 'msd_steady_lyapunov'))} | {ratio} |")
    lines += ["", "The exact theory is tier 3 of docs/model.md 3.3 (the q-form uses tier 2, exact there). "
              "The first-order formula holds for mu << 1 - |lambda_2(A)|.", ""]
    if "theory_not_computed" in ds.attrs:
        lines += ["**No theory** (n/a above) where it does not describe the algorithm: "
                  + ds.attrs["theory_not_computed"] + ".", ""]
    if "diverged" in ds.attrs:
        lines += [f"**Diverged:** {ds.attrs['diverged']}.", ""]
    return "\n".join(lines)



def _tail_db(ds, a, frac=0.25):
    """The run-mean MSD over the last ``frac`` of the iterations, in dB."""
    m = ds.msd.sel(algorithm=a).values
    tail = m[int(len(m) * (1 - frac)):]
    return 10 * np.log10(np.nanmean(tail)) if np.isfinite(tail).any() else float("nan")


def world_summary(ds, baselines: dict) -> str:
    """The comparison of a scenario with a moving target, faults or adversaries against its
    baselines (diffswarm.pursuit): the same seed without the change.

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with its changes.
    baselines : dict
        {kind: baseline Dataset}, kind in ``"pursuit"``, ``"faults"``, ``"attack"``.

    Returns
    -------
    str
        Markdown tables, one per change ("" without baselines).
    """
    if not baselines:
        return ""
    lines = ["## Against the baseline", "",
             "Each baseline is this scenario on the same seed without the change (same placements and noise per run). "
             "MSD is over the live honest nodes; 'late' is the run mean over the last quarter of the iterations.", ""]
    algs = list(ds.algorithm.values)
    if "pursuit" in baselines:
        b = baselines["pursuit"]
        lines += ["### Moving target (baseline: the target stands still at its start)", "",
                  "| algorithm | capture | capture i (mean ± s.e.) | still target: capture i | distance after capture | "
                  "tracking lag (time) | late MSD (dB) | still target: late MSD (dB) |", "|---|---|---|---|---|---|---|---|"]
        for a in algs:
            d, e = ds.sel(algorithm=a), b.sel(algorithm=a)
            lines.append(f"| {a} | {float(d.captured):.0%} | {float(d.capture_mean):.1f} ± {float(run_se(d.capture.values, axis=-1)):.1f} | "
                         f"{float(e.capture_mean):.1f} | {float(d.distance_after_capture_mean):.2f} | {float(d.tracking_lag_mean):.2f} | "
                         f"{_tail_db(ds, a):.1f} | {_tail_db(b, a):.1f} |")
        best = min(algs, key=lambda a: _tail_db(ds, a))
        lines += ["", f"Lowest late MSD while tracking: **{best}**.", ""]
    if "faults" in baselines:
        b = baselines["faults"]
        lines += ["### Faults (baseline: nothing fails)", "",
                  "| algorithm | mean live fraction | mean largest component | capture | late MSD (dB) | nothing fails: late MSD (dB) | cost (dB) |",
                  "|---|---|---|---|---|---|---|"]
        for a in algs:
            d = ds.sel(algorithm=a)
            lines.append(f"| {a} | {float(d.live_fraction.mean()):.3f} | {float(d.component.mean()):.3f} | {float(d.captured):.0%} | "
                         f"{_tail_db(ds, a):.1f} | {_tail_db(b, a):.1f} | {_tail_db(ds, a) - _tail_db(b, a):+.1f} |")
        lines.append("")
    if "attack" in baselines:
        b = baselines["attack"]
        lines += ["### Adversaries (baseline: nobody lies)", "",
                  "| algorithm | capture | late MSD of honest nodes (dB) | nobody lies (dB) | cost (dB) |", "|---|---|---|---|---|"]
        for a in algs:
            d = ds.sel(algorithm=a)
            lines.append(f"| {a} | {float(d.captured):.0%} | {_tail_db(ds, a):.1f} | {_tail_db(b, a):.1f} | "
                         f"{_tail_db(ds, a) - _tail_db(b, a):+.1f} |")
        order = sorted(algs, key=lambda a: _tail_db(ds, a))
        lines += ["", "Under attack, from most to least resistant (late MSD of the honest nodes): " + ", ".join(order) + ".", ""]
    return "\n".join(lines)


def tracking_summary(sweep) -> str:
    """The tracking sweep (static networks): simulated steady-state MSD against the exact theory per step.

    Parameters
    ----------
    sweep : xarray.Dataset
        A tracking sweep (:func:`diffswarm.static.tracking_sweep`).

    Returns
    -------
    str
        Markdown tables: per (algorithm, mu) the simulated and theoretical MSD, then each algorithm's
        optimal step, minimal MSD and stability edge.
    """
    lines = ["## Tracking a random walk: MSD against the step size", "",
             f"w°(i) = w°(i-1) + q_i, q_i ~ N(0, {sweep.attrs['q2']:g} I). Steps are multiples of ATC's optimal step.", "",
             "| algorithm | mu | simulated (dB) | ± 2 s.e. (dB) | exact theory (dB) | sim / theory |", "|---|---|---|---|---|---|"]
    for s in sweep.algorithm.values:
        for mu in sweep.mu.values:
            d = sweep.sel(algorithm=s, mu=mu)
            m, se, th = float(d.msd_steady), float(d.msd_steady_se), float(d.msd_steady_theory)
            lines.append(f"| {s} | {mu:.4g} | {10 * np.log10(m):.2f} | {10 * np.log10((m + 2 * se) / m):.2f} | "
                         f"{10 * np.log10(th):.2f} | {m / th:.3f} |")
    lines += ["", "| algorithm | optimal mu | minimal tracking MSD (dB) | stability edge |", "|---|---|---|---|"]
    for s in sweep.algorithm.values:
        d = sweep.sel(algorithm=s)
        lines.append(f"| {s} | {float(d.mu_opt):.4g} | {10 * np.log10(float(d.msd_opt)):.2f} | {float(d.mu_edge):.4g} |")
    return "\n".join(lines) + "\n"
