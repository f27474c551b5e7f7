"""The summary of a study (summary.md): what was run, and what the numbers say, with the paired
standard errors of common random numbers.

For every algorithm against the study's first one (the reference) it counts the points where
the algorithm reaches a lower error with fewer messages; "lower" means the paired difference is
more than 2 standard errors below zero, so a point where the runs cannot tell the two apart is
counted as such, not as a win or a loss. Every difference follows the one sign convention
(:data:`diffswarm.core.stats.SIGN_CONVENTION`): the algorithm minus the reference, so negative
means the algorithm is lower; each is given with its paired ± 2 SE. A "NO" needs every task done:
an incomplete study's answer is "not decided".
"""

from __future__ import annotations

import json

import numpy as np

from ..core.stats import SIGN_CONVENTION, SPREAD, db, db_half_width, format_difference, told_apart
from .analysis import COMMUNICATION_SCHEMES, difference, is_communication, pareto_front, unused  # noqa: F401 (re-exported)
from .figures import describe_at, env_text, environments, fmt, point_label, study_dims


def _where(ds, flat_index, dims=None, ignored=()):
    """The grid values of a point; dimensions in ``ignored`` (that do not change an algorithm's
    numbers) are written ``any``."""
    dims = study_dims(ds) if dims is None else dims
    ix = np.unravel_index(flat_index, [ds.sizes[d] for d in dims])
    return ", ".join(f"{d} = any" if d in ignored else point_label(ds, d, j) for d, j in zip(dims, ix))


def _band(m, se) -> str:
    """`` ± x dB``: the half-width in dB of a run mean's 2 s.e. band (by the delta method), or why none."""
    if not (np.isfinite(se) and np.isfinite(m) and m > 0):
        return " (no s.e.)"
    return f" ± {db_half_width(m, se):.2f}"


def compare(ds, a: str, ref: str, error: str = "msd_steady", cost: str = "messages") -> dict:
    """Per point: the paired difference of ``error`` (a - ref, linear: the sign convention of
    :data:`~diffswarm.core.stats.SIGN_CONVENTION`), its SE and z, the dB gap, and whether ``a``
    sends fewer messages; and counts over the grid.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results with per-run values (``runs=True``).
    a : str
        The algorithm compared.
    ref : str
        The reference algorithm.
    error : str
        The error variable.
    cost : str
        The cost variable (messages per iteration).

    Returns
    -------
    dict
        Flat arrays over the grid: ``z``, ``mean`` and ``se`` (a - ref, linear), ``n`` (runs paired),
        ``diff_db`` (dB of a minus dB of ref: negative, a lower), ``lower``, ``higher``, ``undecided``
        and, with the cost, ``cheaper``, ``saving``; and ``points``, the grid size.
    """
    d = difference(ds, error, "algorithm", a, ref)
    dims = study_dims(ds)
    z = d["z"].transpose(*dims).values.ravel()
    mean = d["mean"].transpose(*dims).values.ravel()
    se = d["se"].transpose(*dims).values.ravel()
    n = d["n"].transpose(*dims).values.ravel()
    err_a = ds[error].sel(algorithm=a).transpose(*dims).values.ravel()
    err_r = ds[error].sel(algorithm=ref).transpose(*dims).values.ravel()
    apart = told_apart(mean, se)  # the one 2-SE rule of every output
    lower, higher = apart & (mean < 0), apart & (mean > 0)
    # a diverged side (+inf) against a finite one is decided whatever the standard error says
    lower |= np.isinf(err_r) & np.isfinite(err_a)
    higher |= np.isinf(err_a) & np.isfinite(err_r)
    with np.errstate(invalid="ignore", divide="ignore"):
        gap = db(err_a) - db(err_r)
    out = {"z": z, "mean": mean, "se": se, "n": n, "diff_db": gap, "points": z.size, "lower": lower, "higher": higher}
    if cost in ds:
        cost_a = ds[cost].sel(algorithm=a).transpose(*dims).values.ravel()
        cost_r = ds[cost].sel(algorithm=ref).transpose(*dims).values.ravel()
        with np.errstate(invalid="ignore", divide="ignore"):
            out["cheaper"] = cost_a < cost_r
            out["saving"] = 1 - cost_a / cost_r
    out["undecided"] = ~(out["lower"] | out["higher"])
    return out


def _diff_text(c, k) -> str:
    """One point's difference: the dB gap, then the linear paired difference ± 2 SE and z."""
    z = f", z = {c['z'][k]:.1f}" if np.isfinite(c["z"][k]) else ""
    return f"{c['diff_db'][k]:+.2f} dB (linear {format_difference(c['mean'][k], c['se'][k], c['n'][k], note=False)}{z})"


def _against_reference(ds, algs, error, cost) -> list:
    lines = []
    ref = algs[0]
    complete = bool(ds.attrs.get("complete", True))
    lines.append(f"## Against {ref} ({error}; paired over common random numbers)")
    lines.append("")
    lines.append(f"Differences are each algorithm minus {ref} ({SIGN_CONVENTION}): the dB gap of the run means, then "
                 f"the linear paired difference ± {SPREAD:g} SE over the runs, which decides (z = mean / SE).")
    if int(ds.attrs.get("runs", 2)) < 2:
        lines.append("With one run per point there is no standard error: every point is 'cannot tell'.")
    lines.append("")
    for a in algs[1:]:
        c = compare(ds, a, ref, error, cost)
        lower, higher, und = int(c["lower"].sum()), int(c["higher"].sum()), int(c["undecided"].sum())
        lines.append(f"### {a}")
        lines.append("")
        lines.append(f"- Lower {error} than {ref} (paired z < -2) at {lower} of {c['points']} points, higher (z > 2) at "
                     f"{higher}, cannot tell (|z| <= 2) at {und}.")
        if "cheaper" in c:
            both = c["lower"] & c["cheaper"]
            lines.append(f"- Fewer messages per iteration at {int(c['cheaper'].sum())} of {c['points']} points "
                         f"(median saving {100 * np.nanmedian(c['saving']):.0f} %).")
            if both.any():
                answer = "YES" if complete else "YES (among the points done so far)"
            else:
                answer = "NO" if complete else (f"not decided: only {ds.attrs.get('tasks_done')} of "
                                                f"{ds.attrs.get('tasks_total')} tasks done")
            lines.append(f"- **Lower {error} at fewer messages: {answer}** ({int(both.sum())} of {c['points']} points).")
            if both.any():
                dims = study_dims(ds)
                ix = np.unravel_index(np.arange(both.size), [ds.sizes[d] for d in dims])
                for d, j in zip(dims, ix):
                    counts = [f"{fmt(v)}: {int(both[j == k].sum())}/{int((j == k).sum())}" for k, v in enumerate(ds[d].values)]
                    lines.append(f"  - by {d}: " + ", ".join(counts))
                best = np.flatnonzero(both)[np.nanargmin(c["diff_db"][both])]
                lines.append(f"  - Largest reduction: {a} - {ref} = {_diff_text(c, best)} with "
                             f"{100 * c['saving'][best]:.0f} % fewer messages, at {_where(ds, best)}.")
                for k in np.flatnonzero(both)[:12]:
                    lines.append(f"  - {_where(ds, k)}: {_diff_text(c, k)}, {100 * c['saving'][k]:.0f} % fewer messages")
                if both.sum() > 12:
                    lines.append(f"  - ... and {int(both.sum()) - 12} more")
        finite = c["diff_db"][np.isfinite(c["diff_db"])]
        if finite.size:
            lines.append(f"- {a} - {ref} in {error} (dB; negative: {a} lower): from {finite.min():+.2f} to {finite.max():+.2f}, "
                         f"median {np.median(finite):+.2f}.")
        lines.append("")
    return lines


def summary(ds, error: str = "msd_steady", cost: str = "messages") -> str:
    """The summary.md of a study: the axes, the tasks done, divergences, the dimensions each algorithm
    does not depend on, each algorithm against the first (paired z over common random numbers) and
    the Pareto front of error against cost.

    Parameters
    ----------
    ds : xarray.Dataset
        A study's results (per-run values for the paired comparisons).
    error : str
        The error variable.
    cost : str
        The cost variable.

    Returns
    -------
    str
        The Markdown text.
    """
    study = json.loads(ds.attrs["study"])
    dims = study_dims(ds)
    algs = list(ds.algorithm.values)
    lines = ["# Study summary", ""]
    lines.append(f"- Base: `{study['settings']['base']}` ({ds.attrs['kind']}), algorithms {', '.join(algs)}, "
                 f"{ds.attrs['runs']} runs per point, seed {ds.attrs['seed']}, diffswarm {ds.attrs['diffswarm_version']}.")
    for d in study["dims"]:
        for a in d["axes"]:
            group = "" if d["name"] == a["path"] else f" (zipped in {d['name']})"
            lines.append(f"- Axis `{a['path']}`{group}: " + ", ".join(fmt(v) if not isinstance(v, list) else str(v) for v in a["values"]))
    n_points = int(np.prod([ds.sizes[d] for d in dims])) if dims else 1
    lines.append(f"- {n_points} points x {len(algs)} algorithms; tasks done {ds.attrs['tasks_done']} of {ds.attrs['tasks_total']}"
                 + ("" if ds.attrs["complete"] else " (INCOMPLETE: resume with --resume)") + ".")
    if "diverged" in ds and np.nanmax(ds["diverged"].values, initial=0) > 0:
        frac = ds["diverged"].transpose(*dims, "algorithm").values
        bad = np.argwhere(frac > 0)
        lines.append(f"- Diverged: {len(bad)} (point, algorithm) pair(s) had runs that diverged; their MSD is +inf "
                     "(a static point that the theory shows unstable is not simulated and counts as all runs diverged):")
        for k in bad[:10]:
            flat = int(np.ravel_multi_index(tuple(k[:-1]), frac.shape[:-1])) if dims else 0
            lines.append(f"  - {algs[k[-1]]} at {_where(ds, flat) if dims else 'the base'}: "
                         f"{100 * frac[tuple(k)]:.0f} % of the runs")
        if len(bad) > 10:
            lines.append(f"  - ... and {len(bad) - 10} more")
    for a in algs:
        ignored = sorted(unused(ds, a))
        if ignored:
            lines.append(f"- {a} does not depend on {', '.join(ignored)} (identical numbers along them: common random numbers).")
    lines.append("")
    if len(algs) >= 2 and f"{error}_run" not in ds:
        lines += ["(Paired comparisons need the per-run values: open the study with runs=True.)", ""]
    if len(algs) >= 2 and f"{error}_run" in ds:
        lines += _against_reference(ds, algs, error, cost)

    if cost in ds:
        for at in environments(ds):
            sub = ds.sel(at) if at else ds
            sub_dims = [d for d in dims if d not in at]
            errs = np.stack([db(sub[error].sel(algorithm=a).transpose(*sub_dims).values.ravel()) for a in algs])
            costs = np.stack([sub[cost].sel(algorithm=a).transpose(*sub_dims).values.ravel() for a in algs])
            front = pareto_front(costs, errs).reshape(errs.shape)
            where = f" at {describe_at(at)}" if at else ""
            lines.append(f"## Pareto front of {error} against {cost}{where}")
            lines.append("")
            lines.append("- Points on the front by algorithm: " + ", ".join(f"{a} {int(front[j].sum())}" for j, a in enumerate(algs))
                         + f". The front is drawn through the run means; each point's {error} carries its ± 2 s.e. band in dB.")
            se = (np.stack([sub[f"{error}_se"].sel(algorithm=a).transpose(*sub_dims).values.ravel() for a in algs])
                  if f"{error}_se" in sub else np.full(errs.shape, np.nan))
            for j, a in enumerate(algs):
                ignored = unused(sub, a, (error, cost))
                for k in np.flatnonzero(front[j])[:8]:
                    lines.append(f"  - {a} at {_where(sub, k, sub_dims, ignored)}: {errs[j, k]:.2f} dB{_band(10 ** (errs[j, k] / 10), se[j, k])}, "
                                 f"{costs[j, k]:.1f} messages per iteration")
            lines.append("")
    if is_communication(ds) and "bits_unicast_run" in ds:  # an error-against-bits study (issue 20)
        from .analysis import design_points

        lines.append(communication_section(design_points([ds])))
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------
# error against communication (bits): the front, the best scheme at each budget, where selective
# cooperation stands and what an imperfect link costs

#: a study that runs one of analysis.COMMUNICATION_SCHEMES, or sweeps a [communication] field,
#: gets the error-against-bits section (analysis.is_communication)

#: the seed's selective cooperation, placed against the front
SELECTIVE = ("selective", "proposed")
#: the link models a cost is counted on (variable, words)
LINKS = {"bits_unicast": "unicast links (one transmission per receiver)",
         "bits_broadcast": "broadcast links (one transmission reaches every neighbour)"}


def _bits(c) -> str:
    """Bits per iteration as text (three significant digits; 0 stays 0)."""
    if not np.isfinite(c):
        return "n/a"
    if c == 0:
        return "0"
    return f"{c / 1e3:.3g} k" if c >= 1e4 else (f"{c:.0f}" if c >= 100 else f"{c:.3g}")


def _level(p) -> str:
    """A point's steady error in dB with its ± 2 SE band."""
    if not np.isfinite(p.error):
        return "diverged" if np.isinf(p.error) else "n/a"
    return f"{float(db(p.error)):.2f}{_band(p.error, p.se)}"


def _versus(c, word: str = "runner-up") -> str:
    """A comparison as text: the dB gap, z, and 'cannot tell' inside 2 SE."""
    if c is None:
        return "no other scheme within this budget"
    if c.mean == 0 and c.se == 0:
        return f"cannot tell: {c.first.name} and {c.second.name} give identical numbers"
    z = f"z = {c.z:.1f}" if np.isfinite(c.z) else "no z"
    verdict = "" if c.apart else "cannot tell: "
    return f"{verdict}{c.first.name} − {c.second.name} = {c.gap_db:+.2f} dB ({z})"


def _knobs(points) -> list:
    """'- scheme: its knob values' lines, from the points of one environment."""
    by = {}
    for p in points:
        by.setdefault(p.scheme, []).append(p.knob)
    return [f"  - {a}: " + (", ".join(k for k in ks if k) or "no knob") for a, ks in by.items()]


def _front_table(points) -> list:
    """The front of one environment, one row per front point: its cost, its error and whether the
    runs tell it from the best other scheme at that budget."""
    from .analysis import best_at_budget, front_of

    lines = ["| bits per iteration | best point (by run mean) | steady MSD (dB ± 2 SE) | against the best other scheme within the budget |",
             "|---|---|---|---|"]
    for f in front_of(points):
        b = best_at_budget(points, f.cost)
        tied = [p.name for p in b.tied[1:]]
        extra = f"; tied with the best: {', '.join(tied)}" if len(tied) > 1 else ""
        lines.append(f"| {_bits(f.cost)} | {f.name} | {_level(f)} | {_versus(b.runner_up)}{extra} |")
    return lines


def _answer(points, env, cost) -> list:
    """Bullets: the front's make-up, the best at the largest and at the cheaper budgets."""
    from .analysis import best_at_budget, front_of

    front = front_of(points)
    if not front:
        return ["- No point computed yet."]
    share = {}
    for f in front:
        share[f.scheme] = share.get(f.scheme, 0) + 1
    lines = [f"- The front ({len(front)} of {len(points)} points): " + ", ".join(f"{a} {n}" for a, n in share.items()) + "."]
    top = best_at_budget(points, max(p.cost for p in points if np.isfinite(p.cost)))
    if top.best:
        lines.append(f"- With every bit allowed the lowest steady MSD is **{top.best[0].name}**, {_level(top.best[0])} dB at "
                     f"{_bits(top.best[0].cost)} bits per iteration; {_versus(top.runner_up)}.")
    decided = [best_at_budget(points, f.cost) for f in front]
    told = [b for b in decided if b.runner_up is not None and b.runner_up.apart]
    unsure = [b for b in decided if b.runner_up is not None and not b.runner_up.apart]
    if told:
        lines.append(f"- Told apart from the runner-up (|z| > 2) at {len(told)} of the {len(decided)} front budgets; "
                     f"cannot tell at {len(unsure)}" + (f" ({', '.join(_bits(b.budget) for b in unsure)} bits)" if unsure else "") + ".")
    return lines


def _selective_lines(points) -> list:
    from .analysis import standing

    rows = standing(points, SELECTIVE)
    if not rows:
        return []
    lines = ["", "Where the seed's selective cooperation stands (each point against the best point of any other scheme "
             "that costs no more; negative: the selective point is lower):", ""]
    for p, on, c in rows:
        where = "on the front" if on else "off the front"
        lines.append(f"- {p.name}: {_level(p)} dB at {_bits(p.cost)} bits per iteration, {where}; "
                     + (_versus(c, "best") if c is not None else "no other scheme costs as little") + ".")
    return lines


def _cost_lines(points, reference) -> list:
    """Tables of the cost of each imperfect environment, per (scheme, knob), paired."""
    from .analysis import environments_of, imperfection_cost

    costs = imperfection_cost(points, reference)
    envs = [e for e in environments_of(points) if e != reference]
    if not costs or not envs:
        return []
    cell = {(c.first.scheme, c.first.knob, c.first.env): c for c in costs}
    names = list(dict.fromkeys((c.first.scheme, c.first.knob) for c in costs))
    lines = [f"### What an imperfect link costs (against {env_text(reference)})", "",
             "Each cell: the steady MSD in that environment minus on the perfect link, the same scheme and knob, paired "
             "over the runs (dB; z in brackets; '≈' where the runs cannot tell, |z| <= 2).", "",
             "| scheme | " + " | ".join(env_text(e) for e in envs) + " |", "|---|" + "---|" * len(envs)]
    for a, k in names:
        row = []
        for e in envs:
            c = cell.get((a, k, e))
            if c is None:
                row.append("")
            elif c.mean == 0 and c.se == 0:
                row.append("0 (identical)")
            elif not np.isfinite(c.gap_db):
                row.append("diverged" if np.isinf(c.first.error) else "n/a")
            else:
                z = f" ({c.z:.0f})" if np.isfinite(c.z) and abs(c.z) >= 10 else (f" ({c.z:.1f})" if np.isfinite(c.z) else "")
                row.append(f"{'' if c.apart else '≈ '}{c.gap_db:+.1f}{z}")
        lines.append(f"| {a + (' (' + k + ')' if k else '')} | " + " | ".join(row) + " |")
    return lines + [""]


def communication_section(points, cost: str = "bits_unicast", reference: dict | None = None, title: str = "",
                          pooled=None, imperfection: bool = True, every_environment: bool = True) -> str:
    """The error-against-bits part of a summary (Markdown): per environment the Pareto front of
    (bits per iteration, steady MSD) over every (scheme, knob) point, with the best scheme at each
    front budget against the runner-up (paired z over common random numbers, "cannot tell" inside
    2 SE), where the seed's selective cooperation stands, and the cost of every imperfect
    environment against the ``reference`` one (the perfect link).

    Parameters
    ----------
    points : sequence of DesignPoint
        :func:`diffswarm.study.analysis.design_points` of one network kind.
    cost : str
        The cost variable the points carry (its words in ``LINKS``).
    reference : dict, optional
        {environment dimension: value} of the reference environment (default: every
        ``communication.`` field off: 0).
    title : str
        The section's heading.
    pooled : sequence of DesignPoint, optional
        Points with the quantiser's bits as a knob (``design_points(..., pool=["communication.bits"])``):
        a front per remaining environment, "if the quantiser is yours to choose".
    imperfection : bool
        Include the table of what each imperfect environment costs (it does not depend on ``cost``).
    every_environment : bool
        A front per environment; False: the reference environment's only (and the pooled fronts).

    Returns
    -------
    str
        The Markdown text.
    """
    from .analysis import environments_of, reference_environment

    points = list(points)
    envs = environments_of(points)
    if reference is None:
        reference = {d: 0 for env in envs for d, _ in env if d.startswith("communication.")}
    ref = reference_environment(points, reference)
    lines = [f"## {title or 'Steady MSD against bits per iteration'}", "",
             f"Cost: bits per iteration on {LINKS.get(cost, cost)}, a time mean over the run, in the whole network. "
             f"Every difference is first named minus second named ({SIGN_CONVENTION}), in dB of the run means, decided "
             f"by the paired linear difference over the runs (z = mean / SE; |z| <= {SPREAD:g}: cannot tell).", ""]
    if envs:
        lines += ["Points (scheme: knob values):"] + _knobs([p for p in points if p.env == envs[0]]) + [""]
    order = ([ref] if ref is not None else []) + [e for e in envs if e != ref and (every_environment or ref is None)]
    for env in order:
        sub = [p for p in points if p.env == env]
        lines += [f"### {env_text(env)}" + (" (the perfect link)" if env == ref else ""), ""]
        lines += _answer(sub, env, cost) + [""] + _front_table(sub) + _selective_lines(sub) + [""]
    if ref is not None and imperfection:
        lines += _cost_lines(points, ref)
    if pooled:
        for env in environments_of(pooled):
            sub = [p for p in pooled if p.env == env]
            lines += [f"### The quantiser as a design choice: {env_text(env)}, every bits level pooled", ""]
            lines += _answer(sub, env, cost) + [""] + _front_table(sub) + [""]
    return "\n".join(lines) + "\n"


__all__ = ["COMMUNICATION_SCHEMES", "communication_section", "compare", "env_text", "is_communication", "summary", "unused"]
