"""The error-against-bits study: several study files of one folder (each scheme over its own knob,
ATC over its neighbours, the baselines), run with common random numbers and read as one set of
design points per network kind; the summary and the fronts of the whole set.

A folder holds study files ``*.toml`` (each a :mod:`diffswarm.study.spec` study, run into the
sub-folder of its name: ``static-schemes.toml`` -> ``static-schemes/``). Studies of one kind must
share the seed and the runs, so that run j is the same draw in all of them, and the same
environment (``study.environment``: the link noise and the bits, the world rather than a design
choice). Then::

    python -m diffswarm.study.communication docs/studies/communication --run --executor processes
    python -m diffswarm.study.communication docs/studies/communication      # the summary and figures only

Each study can also be run alone with ``diffswarm sweep FILE --out DIR`` (any executor); its own
summary then has its part of the front.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .. import plots
from ..errors import ConfigError
from ..scenario.schema import WrongKindError
from . import analysis, figures, report, store
from .spec import load_study

#: the figures' names of the network kinds
KIND_NAMES = {"static": "static network", "mobile": "the paper's swarm"}
#: the costs a front is drawn on
COSTS = ("bits_unicast", "bits_broadcast")


def study_files(root) -> list:
    """The study files of ``root`` (``*.toml`` with a [study] table), sorted by name.

    Parameters
    ----------
    root : str or pathlib.Path
        The folder.

    Returns
    -------
    list of pathlib.Path
        The study files (scenario files beside them are skipped).
    """
    out = []
    for p in sorted(Path(root).glob("*.toml")):
        try:
            load_study(p)
        except WrongKindError:  # a scenario file, not a study
            continue
        out.append(p)
    return out


def run(root, executor="inline", *, workers=None, resume: bool = False, force: bool = False, progress: bool = False,
        formats=("png",)) -> dict:
    """Run every study of ``root`` into its folder (resuming or replacing as asked), write each
    study's own summary.md, then the folder's summary and figures (:func:`write`).

    Parameters
    ----------
    root : str or pathlib.Path
        The folder of the study files.
    executor : str
        inline, processes or dask (:func:`diffswarm.study.execute.run`).
    workers : int, optional
        Worker processes.
    resume, force : bool
        Continue the studies, or start them over.
    progress : bool
        Progress bars.
    formats : sequence of str
        Figure formats.

    Returns
    -------
    dict
        {study name: seconds}, and ``total``.
    """
    from . import execute

    root = Path(root)
    seconds = {}
    t0 = time.perf_counter()
    own = isinstance(executor, str)
    ex, close, _ = execute.make_executor(executor, workers) if own and executor != "inline" else (executor, lambda: None, 0)
    try:  # one pool for every study: its workers start (and load the kernels) once
        for f in study_files(root):
            out = root / f.stem
            info = execute.run(load_study(f), out, ex, resume=resume or (store.is_study(out) and not force), force=force,
                               workers=workers, progress=progress)
            (out / "summary.md").write_text(report.summary(store.open_study(out, runs=True)), encoding="utf-8")
            seconds[f.stem] = info["seconds"]
    finally:
        close()
    write(root, formats)
    seconds["total"] = time.perf_counter() - t0
    return seconds


def load(root) -> dict:
    """{kind: [study Dataset, ...]} of the study folders of ``root`` (per-run values; each
    Dataset's ``source`` attribute is its folder's name).

    Parameters
    ----------
    root : str or pathlib.Path
        The folder.

    Returns
    -------
    dict
        The studies by network kind, in file order.
    """
    root = Path(root)
    out = {}
    for f in study_files(root):
        folder = root / f.stem
        if not store.is_study(folder):
            continue
        ds = store.open_study(folder, runs=True)
        ds.attrs["source"] = f.stem
        out.setdefault(ds.attrs["kind"], []).append(ds)
    return out


def task_seconds(folder) -> float:
    """The compute time of a study folder: the sum of its tasks' seconds (their done marks).

    Parameters
    ----------
    folder : str or pathlib.Path
        A study folder.

    Returns
    -------
    float
        Seconds.
    """
    total = 0.0
    for p in (Path(folder) / store.DONE).glob("*.json"):
        try:
            total += float(json.loads(p.read_text(encoding="utf-8"))["seconds"])
        except (OSError, ValueError, KeyError):
            pass
    return total


def _grid(points) -> int:
    """Panels per row: the number of values of the last environment dimension."""
    envs = analysis.environments_of(points)
    return max(1, len({e[-1][1] for e in envs if e})) if envs and envs[0] else 1


def summary(by_kind: dict, root=None) -> str:
    """The folder's summary.md: what ran, then per network kind the fronts on unicast and broadcast
    links, the best scheme at each budget, where selective cooperation stands, the cost of each
    imperfect link and the quantiser as a design choice.

    Parameters
    ----------
    by_kind : dict
        :func:`load`'s {kind: [Dataset, ...]}.
    root : str or pathlib.Path, optional
        The folder (for the compute time of each study).

    Returns
    -------
    str
        The Markdown text.
    """
    lines = ["# The communication study: steady MSD against bits per iteration", ""]
    for kind, sets in by_kind.items():
        first = sets[0]
        lines.append(f"- {KIND_NAMES.get(kind, kind)}: studies " + ", ".join(
            f"`{ds.attrs['source']}` ({', '.join(map(str, ds.algorithm.values))}"
            + (f"; {task_seconds(Path(root) / ds.attrs['source']):.0f} s of worker time" if root is not None else "") + ")"
            for ds in sets) + f"; {first.attrs['runs']} runs per point, seed {first.attrs['seed']} (common random numbers "
            "across every study of the kind).")
        incomplete = [ds.attrs["source"] for ds in sets if not ds.attrs.get("complete", 1)]
        if incomplete:
            lines.append(f"  - INCOMPLETE: {', '.join(incomplete)} (resume them; the answers below are of the points done)")
    lines.append("")
    for kind, sets in by_kind.items():
        name = KIND_NAMES.get(kind, kind)
        for cost in COSTS:
            points = analysis.design_points(sets, cost=cost)
            pooled = analysis.design_points(sets, cost=cost, pool=("communication.bits",)) if _has_bits(sets) else None
            lines.append(report.communication_section(  # broadcast links: the perfect link's front and the pooled ones
                points, cost=cost, title=f"{name}: steady MSD against bits per iteration, {cost.split('_')[1]} links",
                pooled=pooled, imperfection=cost == COSTS[0], every_environment=cost == COSTS[0]))
    return "\n".join(lines) + "\n"


def _has_bits(sets) -> bool:
    return any("communication.bits" in figures.environment(ds) for ds in sets)


def write(root, formats=("png",), dpi: int = 120) -> list:
    """The folder's summary.md and figures, from the study folders in it.

    Figures per kind: ``fig_front_KIND_COST`` (a panel per environment), ``fig_front_KIND_perfect``
    (the perfect link, unicast and broadcast), ``fig_pooled_KIND`` (the quantiser's bits as a knob,
    a panel per noise level) and ``fig_cost_KIND`` (what each imperfect link costs each scheme).

    Parameters
    ----------
    root : str or pathlib.Path
        The folder.
    formats : sequence of str
        Figure formats.
    dpi : int
        Resolution.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    root = Path(root)
    by_kind = load(root)
    if not by_kind:
        raise ConfigError("root", f"{root} has no study folder yet: run the studies first (--run)")
    written = []
    text = summary(by_kind, root)
    (root / "summary.md").write_text(text, encoding="utf-8")
    written.append(root / "summary.md")
    for kind, sets in by_kind.items():
        name = KIND_NAMES.get(kind, kind)
        figs = {}
        for cost in COSTS:
            points = analysis.design_points(sets, cost=cost)
            figs[f"fig_front_{kind}_{cost}"] = figures.fronts(
                points, kind=kind, cost=cost, ncols=_grid(points),
                title=f"{name}: steady MSD against {cost.replace('_', ' ')} per iteration, each scheme over its knob, "
                      "per link environment")
        uc = analysis.design_points(sets, cost=COSTS[0])
        bc = analysis.design_points(sets, cost=COSTS[1])
        envs = analysis.environments_of(uc)
        ref = analysis.reference_environment(uc, {d: 0 for e in envs for d, _ in e if d.startswith("communication.")})
        if ref is not None:
            figs[f"fig_front_{kind}_perfect"] = perfect(uc, bc, ref, kind, name)
            costs = analysis.imperfection_cost(uc, ref)
            if costs:
                figs[f"fig_cost_{kind}"] = figures.cost_map(costs, title=f"{name}: what each imperfect link costs each scheme")
        if _has_bits(sets):
            pooled = analysis.design_points(sets, cost=COSTS[0], pool=("communication.bits",))
            figs[f"fig_pooled_{kind}"] = figures.fronts(
                pooled, kind=kind, cost=COSTS[0], ncols=len(analysis.environments_of(pooled)),
                title=f"{name}: the quantiser as a design choice (every bits level pooled, unicast links)", lines=False)
        for stem, fig in figs.items():
            written += plots.save(fig, root / stem, formats, dpi)
    return written


def perfect(uc, bc, ref, kind: str, name: str):
    """The perfect link's fronts on unicast and broadcast links, side by side.

    Parameters
    ----------
    uc, bc : sequence of DesignPoint
        The points with unicast and with broadcast bits.
    ref : tuple
        The perfect link's environment.
    kind, name : str
        The network kind and its name for the title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from ..core.units import variable_label
    from ..style import label, styles

    fig = Figure(figsize=(12.0, 6.4), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    schemes = list(dict.fromkeys(p.scheme for p in uc))
    colors = styles(schemes)
    for ax, pts, cost in zip(axes, (uc, bc), COSTS):
        sub = [p for p in pts if p.env == ref]
        figures.front_panel(ax, sub, colors=colors)
        on = analysis.front_of(sub)
        ax.set_title(f"{cost.split('_')[1]} links, front: " + figures.shares(on), fontsize=9)
        ax.set_xlabel(variable_label(cost, kind))
    axes[0].set_ylabel(variable_label("msd_steady", kind, db=True))
    handles = [Line2D([], [], color=colors[a]["color"], marker=colors[a]["marker"], label=label(a)) for a in schemes]
    handles += [Line2D([], [], color="k", lw=1.3, marker="o", mfc="none", ms=9, label="Pareto front (label: its knob)"),
                Line2D([], [], ls="none", label="bars: ±2 SE of the run mean")]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    fig.suptitle(f"{name}, perfect links ({report.env_text(ref)}): steady MSD against bits per iteration", fontsize=10)
    return fig


def main(argv=None) -> int:
    """``python -m diffswarm.study.communication ROOT [--run] [--executor E] [--workers N] [--resume | --force]``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    ap = argparse.ArgumentParser(prog="python -m diffswarm.study.communication", description=__doc__.split("\n\n")[0])
    ap.add_argument("root", help="the folder of the study files (e.g. docs/studies/communication)")
    ap.add_argument("--run", action="store_true", help="run (or resume) every study first")
    ap.add_argument("--executor", default="inline", help="inline, processes or dask")
    ap.add_argument("--workers", type=int, default=None, help="worker processes")
    ap.add_argument("--force", action="store_true", help="start every study over")
    ap.add_argument("--format", default="png", help="figure formats, comma-separated")
    args = ap.parse_args(argv)
    formats = tuple(f.strip() for f in args.format.split(",") if f.strip())
    try:
        if args.run:
            seconds = run(args.root, args.executor, workers=args.workers, force=args.force, progress=True, formats=formats)
            print(", ".join(f"{k} {v:.0f} s" for k, v in seconds.items()), file=sys.stderr)
        else:
            write(args.root, formats)
    except ConfigError as exc:
        print(f"diffswarm: {exc}", file=sys.stderr)
        return 2
    return 0


__all__ = ["COSTS", "KIND_NAMES", "load", "main", "perfect", "run", "study_files", "summary", "task_seconds", "write"]


if __name__ == "__main__":
    raise SystemExit(main())
