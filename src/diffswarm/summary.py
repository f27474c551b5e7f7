"""summary.md: a table per algorithm, then the seed paper's claims checked against this run.

Each claim gets a verdict (HELD, PARTLY HELD, NOT HELD, CANNOT TELL) and the numbers behind it,
but only from runs that completed: when a run diverged the verdict is "not decided: the run
diverged at iteration i" (or "not decided: only n of R runs completed ..."). Differences between
ATC and the proposed algorithm are judged with paired per-run differences (the two share geometry
and noise per run) and a 2-standard-error margin, and follow the one sign convention
(:data:`diffswarm.core.stats.SIGN_CONVENTION`: proposed - ATC). Every ranking and comparison of the
summaries gives its ± 2 SE and groups what the runs cannot tell apart. Nothing here is tuned to make
a claim hold; model.md E17 and E18 explain why some do not.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr

from .core.stats import (
    SIGN_CONVENTION,
    SPREAD,
    format_difference,
    paired_difference,
    run_se,
    tiers,
    told_apart,
)

#: the iterations at which the summary table and the MSD claim are read (those before the last one)
CHECKPOINTS = (10, 100, 200, 300)


#: the verdict's prefix when the evidence is incomplete (a run diverged): no verdict is drawn
NOT_DECIDED = "not decided"

#: the paper's claims, (statement, figure), in the order they are judged
CLAIMS = (("The proposed algorithm has lower MSD than ATC", "Fig. 2"),
          ("The proposed swarm moves faster to the target", "Fig. 3"),
          ("The proposed algorithm uses fewer neighbours (less communication)", "Fig. 5"),
          ("The mean step size rises to mu_max, then decays near the target", "Fig. 4"))


@dataclass(frozen=True)
class Claim:
    """One of the seed paper's claims judged on a run: its statement, the figure it comes from, the
    verdict ("HELD", "PARTLY HELD", "NOT HELD", "CANNOT TELL", or "not decided: <why>" when the
    evidence is incomplete) and the numbers behind it.
    """
    name: str
    figure: str
    verdict: str  # "HELD" | "PARTLY HELD" | "NOT HELD" | "CANNOT TELL" (the runs cannot decide it) | "not decided: ..."
    detail: str

    @property
    def decided(self) -> bool:
        """Whether a verdict was drawn (False: "not decided", the evidence is incomplete).

        Returns
        -------
        bool
            False when the verdict starts with :data:`NOT_DECIDED`.
        """
        return not self.verdict.startswith(NOT_DECIDED)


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
    count, the messages per iteration and the arrival iteration (mean ± 1 s.e. over the runs that
    arrive; one run has no s.e., and that is said instead).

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
        "mean neighbours", "messages / iteration", f"arrival i, mean ± 1 s.e. (centroid within {ds.attrs.get('capture_radius', 10):g})"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for a in ds.algorithm.values:
        d = ds.sel(algorithm=a)
        arrival = capture_text(d.capture.values, "arrive")
        cells = [str(a)] + [f"{float(d.msd_db[i]):.1f}" for i in pts] + [
            f"{float(d.neighbors.mean()):.2f}", f"{float(d.messages.mean()):.0f}", arrival]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def capture_text(first, verb: str = "capture") -> str:
    """The capture (arrival) iteration of the runs as text: mean ± 1 s.e. over the runs that
    capture, how many do when not all, "one run: no s.e." for a single one, and
    "no run captured (0 of R)" when none does (never ``nan``).

    Parameters
    ----------
    first : array_like
        Per run, the first iteration within the capture radius (NaN: never).
    verb : str, optional
        "capture" or "arrive", for the counts.

    Returns
    -------
    str
        The text.
    """
    first = np.asarray(first, float).ravel()
    ok = np.isfinite(first)
    k, R = int(ok.sum()), first.size
    if k == 0:
        return f"no run {'captured' if verb == 'capture' else 'arrives'} (0 of {R})"
    m = first[ok].mean()
    text = f"{m:.1f} ± {float(run_se(first[ok], axis=0)):.1f}" if k > 1 else f"{m:.1f} (one run: no s.e.)"
    return text if k == R else f"{text} ({k} of {R} runs {verb})"


def incomplete(ds, algorithms=None) -> str | None:
    """Why the runs of ``algorithms`` cannot support a verdict (a run diverged), or None when every
    run of every one completed.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (``diverged_at(algorithm, run)``, -1: never; or the ``diverged`` attribute).
    algorithms : sequence of str, optional
        The algorithms whose runs count (default: all).

    Returns
    -------
    str or None
        "the run diverged at iteration i" (no run completed), "only n of R runs completed (...)",
        or None.
    """
    if "diverged_at" in ds:
        at = ds["diverged_at"]
        if algorithms is not None:
            at = at.sel(algorithm=list(algorithms))
        at = np.atleast_2d(at.transpose(..., "run").values)
        at = at.reshape(-1, at.shape[-1])
        done = (at < 0).all(axis=0)  # a run counts when it completed for every algorithm compared
        R, n = done.size, int(done.sum())
        if n == R:
            return None
        first = int(at[at >= 0].min())
        if n == 0:
            return f"the run diverged at iteration {first}" + ("" if R == 1 else f" (none of the {R} runs completed)")
        return f"only {n} of {R} runs completed (the others diverged, the first at iteration {first})"
    if "diverged" in ds.attrs:
        return f"the run diverged at iteration {ds.attrs.get('diverged_at_iteration', '?')}"
    return None


def decide(m: float, se: float) -> str:
    """'lower' or 'higher' when the paired mean differs from 0 by more than 2 SE; 'undecided'
    otherwise, and always when the SE is zero (up to rounding) or not finite: nothing to judge a
    difference by (:func:`diffswarm.core.stats.told_apart`).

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
    if not told_apart(m, se):
        return "undecided"
    return "lower" if m < 0 else "higher"


def check_claims(ds: xr.Dataset, cfg) -> list[Claim]:
    """The paper's four claims, judged on ``ds`` (needs 'atc' and 'proposed' and per-run curves).

    A verdict is drawn only from runs that completed: when a run of 'atc' or 'proposed' diverged,
    every claim's verdict is "not decided: the run diverged at iteration i" (or "not decided: only
    n of R runs completed ...", :func:`incomplete`), whatever the iterations before show.
    Differences are proposed - ATC, run by run (:data:`~diffswarm.core.stats.SIGN_CONVENTION`),
    told apart from zero by 2 standard errors; the MSD's on the linear per-run values (the dB
    difference of the run means is printed beside it, for reading).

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
    R = ds.sizes["run"]
    T = ds.sizes["iteration"]
    why = incomplete(ds, ("atc", "proposed"))
    if why:
        detail = f"a verdict needs every run of atc and proposed to complete its {T} iterations"
        return [Claim(name, figure, f"{NOT_DECIDED}: {why}", detail) for name, figure in CLAIMS]
    claims = []
    atc, prop = ds.sel(algorithm="atc"), ds.sel(algorithm="proposed")
    arrived = np.isfinite(prop.capture.values)
    names = {figure: name for name, figure in CLAIMS}

    # 1. Fig. 2: lower MSD (paired on the linear per-run MSD)
    parts, lower, higher = [], 0, 0
    for i in checkpoints(ds):
        d = paired_difference(prop.msd_run.values[:, i], atc.msd_run.values[:, i])
        verdict = decide(d.mean, d.se)
        lower += verdict == "lower"
        higher += verdict == "higher"
        word = {"undecided": "no significant difference" if d.se > 0 else (
            "zero standard error" if d.se == 0 else "no standard error")}.get(verdict, verdict)
        gap = float(prop.msd_db[i]) - float(atc.msd_db[i])
        parts.append(f"i={i}: proposed {float(prop.msd_db[i]):.1f} dB vs ATC {float(atc.msd_db[i]):.1f} dB ({gap:+.1f} dB; "
                     f"linear {format_difference(d.mean, d.se, d.n, note=False)}; {word})")
    n = len(parts)
    v = "HELD" if n and lower == n else ("PARTLY HELD" if lower else ("NOT HELD" if higher else "CANNOT TELL"))
    head = (f"lower at {lower} of {n} checkpoints, higher at {higher} (proposed - ATC; the linear MSD's paired "
            f"difference ± 2 SE over {R} runs decides); ")
    if R < 2:
        v, head = "CANNOT TELL", "one run has no standard error to judge a difference by (no SE); "
    claims.append(Claim(names["Fig. 2"], "Fig. 2", v, head + "; ".join(parts)))

    # 2. Fig. 3: moves faster (arrives earlier)
    a_atc, a_prop = atc.capture.values, prop.capture.values
    transit = slice(min(20, T - 1), max(min(150, T), min(20, T - 1) + 1))
    sp_atc, sp_prop = float(atc.mean_speed[transit].mean()), float(prop.mean_speed[transit].mean())
    d = paired_difference(a_prop, a_atc)  # over the runs in which both arrive
    both = np.isfinite(a_atc) & np.isfinite(a_prop)
    late = int(R - both.sum())
    if late and d.n >= 2:  # a run that never arrives is later than any that does: dropping it biases the mean
        v = (f"{NOT_DECIDED}: in {late} of {R} runs a swarm did not reach the target within {T} iterations, "
             "so the arrival times of the others cannot decide")
        detail = (f"arrival (centroid within {ds.attrs.get('capture_radius', 10):g} of w°): both swarms arrive in "
                  f"{int(d.n)} of {R} runs")
    elif d.n >= 2:
        v = {"lower": "HELD", "higher": "NOT HELD", "undecided": "CANNOT TELL"}[decide(d.mean, d.se)]
        detail = (f"arrival (centroid within {ds.attrs.get('capture_radius', 10):g} of w°): proposed {a_prop[both].mean():.1f} vs "
                  f"ATC {a_atc[both].mean():.1f}, proposed - ATC {format_difference(d.mean, d.se, d.n, 'iterations')}")
    else:
        v, detail = "CANNOT TELL", (f"both swarms reach the target in {int(d.n)} of {R} runs within {T} iterations; "
                                    "comparing arrival times needs at least 2 (no SE)")
    detail += f"; mean speed over i = {transit.start}..{transit.stop - 1}: proposed {sp_prop:.3f} vs ATC {sp_atc:.3f}"
    claims.append(Claim(names["Fig. 3"], "Fig. 3", v, detail + " (the speed is set by the motion law, not by mu: model.md E17)"))

    # 3. Fig. 5: fewer neighbours (per-run time means, paired)
    n_atc, n_prop = float(atc.neighbors.mean()), float(prop.neighbors.mean())
    m_atc, m_prop = float(atc.messages.mean()), float(prop.messages.mean())
    detail = f"mean neighbours: proposed {n_prop:.2f} vs ATC {n_atc:.2f}"
    if "neighbors_run" in ds:
        d = paired_difference(_time_mean(prop.neighbors_run), _time_mean(atc.neighbors_run))
        v = {"lower": "HELD", "higher": "NOT HELD", "undecided": "CANNOT TELL"}[decide(d.mean, d.se)]
        detail += f", proposed - ATC {format_difference(d.mean, d.se, d.n)}"
    else:
        v, detail = "CANNOT TELL", detail + " (no per-run neighbour counts to give a standard error)"
    detail += f"; scalars sent per iteration: proposed {m_prop:.0f} vs ATC {m_atc:.0f}"
    if "messages_run" in ds:
        d = paired_difference(_time_mean(prop.messages_run), _time_mean(atc.messages_run))
        detail += f", proposed - ATC {format_difference(d.mean, d.se, d.n, note=False)}"
    claims.append(Claim(names["Fig. 5"], "Fig. 5", v,
                        detail + " (the proposed rule still sends sigma^2-hat on every geometric link)"))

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
    claims.append(Claim(names["Fig. 4"], "Fig. 4", v, f"far_test = {p.far_test!r}: {rise}; {decay}"))
    return claims


def _time_mean(curve_run) -> np.ndarray:
    """Per run, the mean of a per-run curve over the iterations (run, iteration) -> (run,)."""
    x = curve_run.transpose("run", "iteration").values
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(x, axis=1)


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
    where = (f"targets = {[list(map(float, t)) for t in ds.targets.values]} (node k pursues target k mod T)" if "targets" in ds
             else f"w° = {list(cfg.w_o)}")
    lines = ["# diffswarm summary", "",
             f"{ds.attrs['runs']} Monte Carlo runs x {ds.sizes['iteration']} iterations, seed {ds.attrs['seed']}, "
             f"N = {cfg.network.nodes}, M = {cfg.network.dim}, {where}; diffswarm {ds.attrs['diffswarm_version']}.",
             "MSD is averaged over runs in linear scale, then converted to dB.", "",
             algorithm_table(ds), ""]
    if "targets" in ds:
        lines += [split_summary(ds)]
    why = incomplete(ds)
    if why or "diverged" in ds.attrs:
        lines += [f"**Diverged**: {ds.attrs.get('diverged', why)}. Those rows are +inf from their divergence on and their "
                  "other columns average only the iterations before it; no claim is judged on them.", ""]
    from .pursuit import changes

    claims = check_claims(ds, cfg) if not changes(cfg) else []
    if changes(cfg):
        lines += ["The paper's claims concern a target that stands still while nothing fails, nobody lies and links are perfect; this "
                  f"scenario changes that ({', '.join(changes(cfg))}), so they are not checked here: see the comparison "
                  "with the baseline below.", ""]
    elif not claims:
        lines += ["The paper's claims are not checked: they need 'atc' and 'proposed' and the per-run curves "
                  "(keep_runs=True).", ""]
    if claims:
        lines += ["## The paper's claims in this run", ""]
        for c in claims:
            lines.append(f"- **{c.verdict}** ({c.figure}) {c.name}: {c.detail}.")
        lines += ["", "Verdicts compare paired per-run differences against 2 standard errors. Differences are proposed - ATC "
                  f"({SIGN_CONVENTION}), ± 2 SE; an MSD difference is taken on the linear per-run MSD, with the dB gap of the run "
                  "means beside it. CANNOT TELL means "
                  "the runs cannot decide the claim (too few runs, a zero standard error, no significant difference either "
                  "way, or too few iterations to reach the target); 'not decided' means the evidence is incomplete (a run "
                  "diverged), so no verdict is drawn at all. See docs/model.md E17-E18 for "
                  "why, under the resolved equations, the variable step cannot speed the swarm up and why the proposed "
                  "algorithm's MSD is higher for most of the run.", ""]
    return "\n".join(lines)


def split_summary(ds) -> str:
    """The section of a run with several targets: per algorithm the final cluster purity (+-2 SE),
    the runs that end split, the split iteration over those runs, and the nodes and MSD at each
    target at the last iteration.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result with ``targets`` (``[targets] list``).

    Returns
    -------
    str
        Markdown.
    """
    R = int(ds.attrs.get("runs", ds.sizes.get("run", 1)))
    T = ds.sizes["task"]
    lines = ["## Several targets: did the swarm split?", "",
             "Purity: the share of combining links that join two nodes of the same task (node k's task is target k mod "
             f"{T}), each run's mean over the last tenth of the iterations, then over the runs, ± 2 SE. Split: every node "
             "strictly nearer its own target than any other; the split iteration is the first from which a run stays split, "
             "averaged over the runs that end split. The arrival column above is the centroid of the whole swarm reaching the "
             "mean of the nodes' own targets: for a swarm that splits, that point lies between the targets, so it is not a "
             "capture.", "",
             "Split says only that the groups are on their own targets' sides; 'at the targets' is the first iteration from "
             "which every node stays within target.capture_radius of its own target (per run, from the per-run curves; "
             "averaged over the runs that end so).", "",
             "| algorithm | final purity (± 2 SE) | runs that end split | split iteration (those runs, ± 2 SE) | "
             "runs that end at the targets | at the targets from (those runs, ± 2 SE) | nodes at each target, final | "
             "MSD at each target, final (dB) |", "|---|---|---|---|---|---|---|---|"]
    share = np.bincount(ds.node_task.values, minlength=T) / ds.sizes["node"] if "node_task" in ds else None

    def mean_of(times):
        done = times[np.isfinite(times)]
        if done.size >= 2:
            return int(done.size), f"{done.mean():.1f} ± {SPREAD * done.std(ddof=1) / np.sqrt(done.size):.1f}"
        if done.size == 1:
            return 1, f"{done[0]:.0f} (one run: no SE)"
        return 0, "never"
    for a in ds.algorithm.values:
        d = ds.sel(algorithm=a)
        p, pse = float(d.purity_final), float(d.purity_final_se)
        times = d.split_time.values if "split_time" in d else np.full(1, np.nan)
        n, when = mean_of(times)
        if "at_target_run" in d and share is not None:  # (run, task, iteration): every node at its own target, to the end
            full = (d.at_target_run.transpose("run", "task", "iteration").values >= share[None, :, None] - 1e-12).all(axis=1)
            stays = np.flip(np.logical_and.accumulate(np.flip(full, axis=1), axis=1), axis=1)
            first = np.where(stays.any(axis=1), np.argmax(stays, axis=1).astype(float), np.nan)
            n_at, at_when = mean_of(first)
            arrived = f"{n_at} of {R}"
        else:
            arrived, at_when = "n/a (no per-run curves)", "n/a"
        at = ", ".join(f"{float(x):.2f}" for x in d.at_target.isel(iteration=-1).values)
        with np.errstate(divide="ignore", invalid="ignore"):
            msd = ", ".join(f"{10 * np.log10(float(x)):.1f}" for x in d.msd_target.isel(iteration=-1).values)
        purity = "n/a (no combining link)" if not np.isfinite(p) else f"{p:.3f} ± {SPREAD * pse:.3f}"
        lines.append(f"| {a} | {purity} | {n} of {R} | {when} | {arrived} | {at_when} | {at} | {msd} |")
    return "\n".join(lines) + "\n"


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
             "| algorithm | simulated steady MSD (dB) | ± 2 s.e. (dB) | theory (dB; exact unless marked) | first order (dB) | Lyapunov, tier 2 (dB) | sim / theory (± 2 s.e.) |",
             "|---|---|---|---|---|---|---|"]
    value = lambda d, name: float(d[name]) if name in d else np.nan  # noqa: E731  (no theory variable: none computed)
    runs = int(ds.attrs.get("runs", ds.sizes.get("run", 2)))
    approximate = _approximate(ds)
    for s in ds.algorithm.values:
        d = ds.sel(algorithm=s)
        m, se, th = float(d.msd_steady), float(d.msd_steady_se), value(d, "msd_steady_theory")
        ratio = _ratio(m, se, th, runs)
        band = _band(m, se, runs)
        mark = " (approximation)" if str(s) in approximate and np.isfinite(th) else ""
        lines.append(f"| {s} | {db(m)} | {band} | {db(th)}{mark} | {db(value(d, 'msd_steady_first_order'))} | "
                     f"{db(value(d, 'msd_steady_lyapunov'))} | {ratio} |")
    lines += ["", "The exact theory is tier 3 of docs/model.md 3.3 (the q-form uses tier 2, exact there), or an algorithm's own "
              "exact theory (its update order's). The first-order formula holds for mu << 1 - |lambda_2(A)|. sim / theory "
              "carries the simulation's 2 s.e. (for an approximate theory it measures the approximation). First order and Lyapunov "
              "are n/a where those tiers do not describe the order or the data (clustered data: only the exact theory models "
              "each node's own w°).", ""]
    if approximate:
        lines += ["**Approximate theory** (marked above; sim / theory then measures the approximation, not the simulation): "
                  + "; ".join(f"{k}: {v}" for k, v in approximate.items()) + ".", ""]
    if "theory_not_computed" in ds.attrs:
        lines += ["**No theory** (n/a above) where it does not describe the algorithm: "
                  + ds.attrs["theory_not_computed"] + ".", ""]
    if "diverged" in ds.attrs:
        lines += [f"**Diverged:** {ds.attrs['diverged']}.", ""]
    return "\n".join(lines)



def _approximate(ds) -> dict:
    """{algorithm: note} of the algorithms whose theory is an approximation (``theory_approximate``)."""
    text = ds.attrs.get("theory_approximate", "")
    out = {}
    for part in filter(None, (p.strip() for p in text.split("; "))):
        name, _, note = part.partition(": ")
        if name in [str(a) for a in ds.algorithm.values]:
            out[name] = note
        elif out:  # a note that itself contained "; "
            last = next(reversed(out))
            out[last] += "; " + part
    return out


def _band(m, se, runs) -> str:
    """The upper half-width in dB of the 2 s.e. band of a run mean m (no ``nan``: one run says so)."""
    if runs < 2:
        return "no s.e. (one run)"
    return f"{10 * np.log10((m + 2 * se) / m):.2f}" if np.isfinite(se) and np.isfinite(m) and m > 0 else "n/a"


def _ratio(m, se, th, runs) -> str:
    """sim / theory with the simulation's 2 s.e. (the theory is exact)."""
    if not (np.isfinite(th) and th > 0):
        return "n/a (noise-free: 0)" if th == 0 else "n/a"
    if not np.isfinite(m):
        return "n/a"
    if runs < 2:
        return f"{m / th:.3f} (one run: no s.e.)"
    return f"{m / th:.3f} ± {2 * se / th:.3f}" if np.isfinite(se) else f"{m / th:.3f} (no s.e.)"


def _tail_db(ds, a, frac=0.25):
    """The run-mean MSD over the last ``frac`` of the iterations, in dB."""
    m = ds.msd.sel(algorithm=a).values
    tail = m[int(len(m) * (1 - frac)):]
    return 10 * np.log10(np.nanmean(tail)) if np.isfinite(tail).any() else float("nan")


def late_runs(ds, a, frac: float = 0.25):
    """Per run, the MSD (linear) averaged over the last ``frac`` of the iterations: the per-run
    values behind the summaries' 'late MSD' (None without per-run curves).

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result, with ``msd_run`` for per-run values.
    a : str
        The algorithm.
    frac : float, optional
        The late fraction of the iterations.

    Returns
    -------
    numpy.ndarray or None
        (run,) late MSD per run, +inf for a run that diverged; None without ``msd_run``.
    """
    if "msd_run" not in ds:
        return None
    x = ds.msd_run.sel(algorithm=a).transpose("run", "iteration").values
    tail = x[:, int(x.shape[1] * (1 - frac)):]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(tail, axis=1)


def _same_runs(ds, b) -> bool:
    """Whether two results hold the same runs (so their differences can be paired run by run)."""
    return "run" in ds.coords and "run" in b.coords and np.array_equal(ds.run.values, b.run.values)


def _cost(ds, b, a) -> str:
    """The change's cost in late MSD: this scenario minus its baseline in dB, and on the linear
    per-run values ± 2 SE paired over the runs."""
    gap = f"{_tail_db(ds, a) - _tail_db(b, a):+.1f}"
    x, y = late_runs(ds, a), late_runs(b, a)
    if x is None or y is None or not _same_runs(ds, b):
        return f"{gap} (no SE: per-run curves of both are needed)"
    d = paired_difference(x, y)
    return f"{gap} (linear {format_difference(d.mean, d.se, d.n, note=False)})"


def ranking(ds, algs, what: str = "late MSD") -> list:
    """The algorithms ranked by late MSD, lowest first, in groups the runs cannot tell apart: each
    entry of a group is within 2 SE of the group's best (the paired difference of the linear per-run
    late MSD over the common runs; :func:`diffswarm.core.stats.tiers`), and each group's best is
    told apart from the previous group's.

    Parameters
    ----------
    ds : xarray.Dataset
        A mobile result (``msd``; ``msd_run`` for the standard errors).
    algs : sequence of str
        The algorithms ranked.
    what : str, optional
        What is ranked, for the text.

    Returns
    -------
    list of str
        Markdown lines.
    """
    algs = list(algs)
    values = [_tail_db(ds, a) for a in algs]
    runs = [late_runs(ds, a) for a in algs]
    gone = [a for a, v in zip(algs, values) if not np.isfinite(v)]
    tail = [f"- diverged or undefined, not ranked: {', '.join(gone)}"] if gone else []
    if runs[0] is None:
        order = [a for v, a in sorted(zip(values, algs)) if np.isfinite(v)]
        return [f"{what[0].upper()}{what[1:]}, run means lowest first: " + ", ".join(f"{a} ({_tail_db(ds, a):.1f} dB)" for a in order)
                + ". Without per-run curves (keep_runs=True) no standard error tells them apart, so this is no ranking."] + tail

    def diff(i, j):
        d = paired_difference(runs[i], runs[j])
        return d.mean, d.se

    groups = tiers(values, diff)
    lines = [f"{what[0].upper()}{what[1:]}, lowest first, in groups the runs cannot tell apart (each within 2 SE of its group's "
             f"best). Differences: {SIGN_CONVENTION}; the dB gap of the run means, then the linear late MSD's paired "
             f"difference ± 2 SE over the {ds.sizes['run']} common runs:", ""]
    for rank, g in enumerate(groups, 1):
        best = g[0]
        text = f"{rank}. " + ", ".join(f"**{algs[k]}** {values[k]:.1f} dB" for k in g)
        notes = []
        if rank > 1:
            prev = groups[rank - 2][0]
            notes.append(f"{algs[best]} - {algs[prev]}: {_fmt_pair(values, runs, best, prev)}")
        notes += [f"{algs[k]} - {algs[best]}: {_fmt_pair(values, runs, k, best)}" for k in g[1:]]
        lines.append(text + (": cannot tell" if len(g) > 1 else "") + (f" ({'; '.join(notes)})" if notes else ""))
    return lines + ([""] + tail if tail else [])


def _fmt_pair(values, runs, i, j) -> str:
    d = paired_difference(runs[i], runs[j])
    return f"{values[i] - values[j]:+.1f} dB, linear {format_difference(d.mean, d.se, d.n, note=False)}"


def _num(x, fmt="{:.2f}", none="n/a (no capture)") -> str:
    return fmt.format(x) if np.isfinite(x) else none


def world_summary(ds, baselines: dict) -> str:
    """The comparison of a scenario with a moving target, faults or adversaries against its
    baselines (diffswarm.pursuit): the same seed without the change. Costs are the scenario minus
    its baseline (:data:`~diffswarm.core.stats.SIGN_CONVENTION`), ± 2 SE paired over the common
    runs when both have per-run curves; rankings group what the runs cannot tell apart
    (:func:`ranking`); a capture that no run makes reads "no run captured (0 of R)".

    Parameters
    ----------
    ds : xarray.Dataset
        The result of the scenario with its changes.
    baselines : dict
        {kind: baseline Dataset}, kind in ``"pursuit"``, ``"faults"``, ``"attack"``, ``"links"``.

    Returns
    -------
    str
        Markdown tables, one per change ("" without baselines).
    """
    if not baselines:
        return ""
    lines = ["## Against the baseline", "",
             "Each baseline is this scenario on the same seed without the change (same placements and noise per run). "
             "MSD is over the live honest nodes; 'late' is the run mean over the last quarter of the iterations. "
             f"A cost is this scenario minus its baseline ({SIGN_CONVENTION}), as the dB gap of the run means, then the "
             "linear late MSD's paired difference ± 2 SE over the common runs.", ""]
    why = incomplete(ds)
    if why:
        lines += [f"**Incomplete evidence**: {why}; the diverged rows' late MSD is +inf and they are not ranked.", ""]
    algs = list(ds.algorithm.values)
    if "pursuit" in baselines:
        b = baselines["pursuit"]
        lines += ["### Moving target (baseline: the target stands still at its start)", "",
                  "| algorithm | capture | capture i (mean ± 1 s.e. of the runs that capture) | still target: capture i | "
                  "distance after capture | tracking lag (time) | late MSD (dB) | still target: late MSD (dB) | "
                  "cost: moving - still target (dB; linear ± 2 SE) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for a in algs:
            d, e = ds.sel(algorithm=a), b.sel(algorithm=a)
            lines.append(f"| {a} | {float(d.captured):.0%} | {capture_text(d.capture.values)} | {capture_text(e.capture.values)} | "
                         f"{_num(float(d.distance_after_capture_mean))} | {_num(float(d.tracking_lag_mean))} | "
                         f"{_tail_db(ds, a):.1f} | {_tail_db(b, a):.1f} | {_cost(ds, b, a)} |")
        lines += [""] + ranking(ds, algs, "late MSD while tracking") + [""]
    if "faults" in baselines:
        b = baselines["faults"]
        lines += ["### Faults (baseline: nothing fails)", "",
                  "| algorithm | mean live fraction | mean largest component | capture | late MSD (dB) | nothing fails: late MSD (dB) | "
                  "cost: with faults - nothing fails (dB; linear ± 2 SE) |",
                  "|---|---|---|---|---|---|---|"]
        for a in algs:
            d = ds.sel(algorithm=a)
            lines.append(f"| {a} | {float(d.live_fraction.mean()):.3f} | {float(d.component.mean()):.3f} | {float(d.captured):.0%} | "
                         f"{_tail_db(ds, a):.1f} | {_tail_db(b, a):.1f} | {_cost(ds, b, a)} |")
        lines.append("")
    if "links" in baselines:
        b = baselines["links"]
        lines += ["### Imperfect links (baseline: perfect, synchronous links)", "",
                  "| algorithm | capture | bits / iteration, broadcast (perfect links) | late MSD (dB) | perfect links: late MSD (dB) | "
                  "cost: imperfect - perfect links (dB; linear ± 2 SE) |",
                  "|---|---|---|---|---|---|"]
        for a in algs:
            d, e = ds.sel(algorithm=a), b.sel(algorithm=a)
            lines.append(f"| {a} | {float(d.captured):.0%} | {float(d.bits_broadcast.mean()):.4g} ({float(e.bits_broadcast.mean()):.4g}) | "
                         f"{_tail_db(ds, a):.1f} | {_tail_db(b, a):.1f} | {_cost(ds, b, a)} |")
        lines.append("")
    if "attack" in baselines:
        b = baselines["attack"]
        lines += ["### Adversaries (baseline: nobody lies)", "",
                  "| algorithm | capture | late MSD of honest nodes (dB) | nobody lies (dB) | cost: attack - nobody lies (dB; linear ± 2 SE) |",
                  "|---|---|---|---|---|"]
        for a in algs:
            d = ds.sel(algorithm=a)
            lines.append(f"| {a} | {float(d.captured):.0%} | {_tail_db(ds, a):.1f} | {_tail_db(b, a):.1f} | {_cost(ds, b, a)} |")
        lines += [""] + ranking(ds, algs, "late MSD of the honest nodes under attack (lowest: most resistant)") + [""]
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
             "| algorithm | mu | simulated (dB) | ± 2 s.e. (dB) | exact theory (dB) | sim / theory (± 2 s.e.) |", "|---|---|---|---|---|---|"]
    runs = int(sweep.attrs.get("runs", 2))
    for s in sweep.algorithm.values:
        for mu in sweep.mu.values:
            d = sweep.sel(algorithm=s, mu=mu)
            m, se, th = float(d.msd_steady), float(d.msd_steady_se), float(d.msd_steady_theory)
            lines.append(f"| {s} | {mu:.4g} | {10 * np.log10(m):.2f} | {_band(m, se, runs)} | "
                         f"{10 * np.log10(th):.2f} | {_ratio(m, se, th, runs)} |")
    lines += ["", "| algorithm | optimal mu | minimal tracking MSD (dB) | stability edge |", "|---|---|---|---|"]
    for s in sweep.algorithm.values:
        d = sweep.sel(algorithm=s)
        lines.append(f"| {s} | {float(d.mu_opt):.4g} | {10 * np.log10(float(d.msd_opt)):.2f} | {float(d.mu_edge):.4g} |")
    return "\n".join(lines) + "\n"
