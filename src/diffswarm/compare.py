"""One command for a new algorithm: ``diffswarm compare ALGORITHM`` runs a registered algorithm
(the user's included, from ``--plugin module.py``) against every baseline that runs on the same
network kind, on the gallery's standard settings (:data:`SETTINGS`), and writes one table and one
figure per setting.

Every algorithm of a setting sees the same random draws (run j draws from child j of
SeedSequence(seed), whatever the algorithm: common random numbers), so each baseline is compared
with the new algorithm run by run (:func:`ratio_db`, paired over the runs): the
difference in steady-state MSD, new minus baseline in dB, with +-2 SE, and a ranking in tiers
that the runs cannot tell apart. A baseline that cannot run on a setting (e.g. incremental LMS
on a graph without a Hamiltonian cycle) or diverges is named with its reason, never ranked.

A plug-in is a Python file that registers algorithms (and the orders or step rules they use)
when it is imported; loading it runs its code, as importing any module does. Results files are
never read for code.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .algorithms import ALGORITHMS
from .core.stats import (
    SIGN_CONVENTION,
    SPREAD,
    db,
    db_half_width,
    format_difference,
    ratio_db,
    tiers,
    told_apart,
)
from .errors import ConfigError, DiffswarmError, SimulationDiverged


@dataclass(frozen=True)
class Setting:
    """A standard setting of the comparison.

    Parameters
    ----------
    name : str
        Its file stem, e.g. "cooperation".
    kind : str
        "static" or "mobile".
    title : str
        One line: what it is and where it comes from.
    build : callable
        () -> the scenario (StaticConfig or Config), with its default runs and iterations.
    """

    name: str
    kind: str
    title: str
    build: Callable


def _cooperation():
    from .scenario.static import StaticConfig

    return StaticConfig().replace(**{"graph.nodes": 20, "graph.radius": 0.4, "graph.seed": 1, "data.taps": 10,
                                     "data.sigma_v2": [1e-3], "diffusion.mu": [0.01], "diffusion.combination": "metropolis",
                                     "simulation.iterations": 1500, "simulation.runs": 20, "simulation.steady_fraction": 0.3})


def _heterogeneous():
    from .scenario.static import StaticConfig

    N = 10
    return StaticConfig().replace(**{"graph.nodes": N, "data.taps": 2, "data.sigma_v2": np.linspace(0.02, 0.4, N).tolist(),
                                     "data.sigma_u2": np.linspace(0.5, 1.5, N).tolist(), "diffusion.mu": [0.03],
                                     "simulation.iterations": 1500, "simulation.runs": 20, "simulation.steady_fraction": 0.3})


def _paper():
    from .scenario import presets

    return presets.paper().replace(**{"simulation.runs": 20, "simulation.snapshots": []})


def _fish_school():
    from .scenario import presets

    return presets.tu_sayed().replace(**{"simulation.runs": 20, "simulation.snapshots": []})


#: the gallery's standard settings, by kind
SETTINGS = {
    "static": (Setting("cooperation", "static", "the cooperation-gain network: N = 20, M = 10, mu = 0.01, sigma_v^2 = 1e-3, "
                       "Metropolis A (gallery: plot_cooperation_gain.py)", _cooperation),
               Setting("heterogeneous", "static", "N = 10, M = 2, node-varying sigma_v^2 (0.02 .. 0.4) and sigma_u^2 (0.5 .. 1.5), "
                       "mu = 0.03, Metropolis A (examples/static_validation.py)", _heterogeneous)),
    "mobile": (Setting("paper", "mobile", "the seed paper's swarm: N = 50 nodes pursuing a target at (120, 120) "
                       "(docs/reproduction)", _paper),
               Setting("fish-school", "mobile", "Tu & Sayed 2011's fish school: N = 50, q-form sensing, target at (100, 100) "
                       "(gallery: plot_fish_school.py)", _fish_school)),
}


def load_plugin(path) -> str:
    """Import a user's plug-in file, which registers its algorithms (and their orders or step
    rules) as a side effect. This runs the file's code.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.py`` file.

    Returns
    -------
    str
        The module name it was imported under.

    Raises
    ------
    ConfigError
        If the file does not exist, is not a ``.py`` file or fails to import (the error names it).
    """
    path = Path(path)
    if path.suffix != ".py" or not path.is_file():
        raise ConfigError("--plugin", f"must be an existing .py file, got {str(path)!r}")
    name = f"diffswarm_plugin_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 (the user's code: any failure is one line naming the file)
        sys.modules.pop(name, None)
        raise ConfigError("--plugin", f"{path} failed to import: {type(exc).__name__}: {exc}") from None
    return name


def kinds_of(algorithm: str, kind: str | None = None) -> tuple:
    """The network kinds to compare ``algorithm`` on: ``kind``, else every kind it runs on.

    Parameters
    ----------
    algorithm : str
        A registered algorithm.
    kind : str, optional
        "static" or "mobile".

    Returns
    -------
    tuple of str

    Raises
    ------
    ConfigError
        For an unknown algorithm or kind, or a kind it does not run on.
    """
    if algorithm not in ALGORITHMS:
        raise ConfigError("algorithm", f"{algorithm!r} is not registered (registered: {', '.join(ALGORITHMS)}; "
                          "a plug-in's algorithm needs --plugin FILE.py)")
    runs_on = ALGORITHMS[algorithm].networks
    if kind is None:
        return tuple(k for k in SETTINGS if k in runs_on)
    if kind not in SETTINGS:
        raise ConfigError("--kind", f"must be one of {', '.join(SETTINGS)}, got {kind!r}")
    if kind not in runs_on:
        raise ConfigError("--kind", f"{algorithm!r} runs on {', '.join(runs_on)} networks, not on {kind}")
    return (kind,)


def baselines(algorithm: str, kind: str) -> list:
    """Every other registered algorithm that runs on ``kind`` (the built-in baselines and any
    other plug-in's), in registration order.

    Parameters
    ----------
    algorithm : str
        The algorithm under comparison.
    kind : str
        "static" or "mobile".

    Returns
    -------
    list of str
    """
    return [n for n, a in ALGORITHMS.items() if kind in a.networks and n != algorithm]


def _simulate(cfg, name: str, runs, iterations, seed, progress):
    """One algorithm on one setting, per-run curves kept; (Dataset or None, reason or None). The
    static theory's transient is left out (only its steady state is compared: ``Kind.steady_theory``)."""
    from . import kinds

    if hasattr(cfg.simulation, "theory"):
        cfg = cfg.replace(**{"simulation.theory": False})
    try:
        ds = kinds.simulate(cfg, algorithms=[name], runs=runs, iterations=iterations, seed=seed, keep_runs=True,
                            raise_on_divergence=False, progress=progress)
    except SimulationDiverged as exc:  # every row diverged (no partial worth keeping)
        return exc.partial, f"diverged at iteration {exc.iteration}"
    except DiffswarmError as exc:  # it cannot run here (a ConfigError, an unstable step the theory refuses)
        return None, f"not run: {exc}"
    diverged = ds.attrs.get("diverged_at_iteration")
    return ds, (None if diverged is None else f"diverged at iteration {diverged}")


def compare_setting(algorithm: str, setting: Setting, runs=None, iterations=None, seed=None, progress: bool = False) -> dict:
    """Run ``algorithm`` and every baseline of the setting's kind on it.

    Parameters
    ----------
    algorithm : str
        The algorithm under comparison.
    setting : Setting
        The standard setting.
    runs, iterations, seed : int, optional
        Override the setting's.
    progress : bool, optional
        Progress bars.

    Returns
    -------
    dict
        ``names`` (the algorithm first), ``steady`` {name: (runs,) per-run steady-state MSD},
        ``curves`` {name: (T,) run-mean MSD}, ``theory`` {name: (steady theory, exact) or None},
        ``reasons`` {name: why it is not ranked}, ``setting``, ``window`` (the steady iterations),
        ``runs``, ``drift`` {name: (dB, SE) of the window's second half against its first, paired
        over runs: a steady state drifts by nothing it can tell apart}.
    """
    from . import kinds

    cfg = setting.build()
    the_kind = kinds.of(cfg)
    frac = the_kind.steady_fraction(cfg)
    names = [algorithm] + baselines(algorithm, setting.kind)
    steady, curves, theory, reasons, drift = {}, {}, {}, {}, {}
    window, n_runs = None, 0
    for name in names:
        ds, reason = _simulate(cfg, name, runs, iterations, seed, progress)
        if ds is None:
            reasons[name] = reason
            continue
        d = ds.sel(algorithm=name)
        T = d.sizes["iteration"]
        start = int(T * (1 - frac))
        window = (start, T - 1)
        per_run = d.msd_run.values[:, start:]
        with np.errstate(invalid="ignore"):
            steady[name] = np.where(np.isfinite(per_run).all(axis=1), per_run.mean(axis=1), np.inf)
        half = per_run.shape[1] // 2
        if half:  # is the window still converging? the second half against the first, paired over runs
            drift[name] = ratio_db(per_run[:, half:].mean(axis=1), per_run[:, :half].mean(axis=1))[:2]
        n_runs = per_run.shape[0]
        curves[name] = d.msd.values
        theory[name] = None if the_kind.steady_theory is None else the_kind.steady_theory(cfg, name)
        if reason:
            reasons[name] = reason
    applied = cfg.replace(**{k: v for k, v in (("simulation.runs", runs), ("simulation.iterations", iterations),
                                               ("simulation.seed", seed)) if v is not None})
    return {"names": names, "steady": steady, "curves": curves, "theory": theory, "reasons": reasons, "setting": setting,
            "window": window, "runs": n_runs, "drift": drift, "config": applied.to_toml()}


def table(algorithm: str, result: dict) -> str:
    """The Markdown table of one setting: each algorithm's steady-state MSD (dB, +-2 SE), its
    theory where one describes it, the paired difference ``algorithm`` minus it (dB, +-2 SE) and
    the tier of the ranking; then the ones that did not run or diverged, with the reason.

    Parameters
    ----------
    algorithm : str
        The algorithm under comparison.
    result : dict
        :func:`compare_setting`'s.

    Returns
    -------
    str
        Markdown.
    """
    s, steady, reasons = result["setting"], result["steady"], result["reasons"]
    ranked = [n for n in result["names"] if n in steady and n not in reasons]
    mean_db = {n: float(db(np.mean(steady[n]))) for n in ranked}
    se = {n: float(np.std(steady[n], ddof=1) / np.sqrt(steady[n].size)) if steady[n].size > 1 else np.nan for n in ranked}

    def diff(i, j):
        return ratio_db(steady[ranked[i]], steady[ranked[j]])[:2]

    groups = tiers([mean_db[n] for n in ranked], diff)
    tier_of = {ranked[k]: t + 1 for t, g in enumerate(groups) for k in g}
    lo, hi = result["window"] or (0, 0)
    out = [f"## {s.name} ({s.kind})", "", f"{s.title}.", "",
           f"{result.get('runs', 0)} runs. Steady state: the mean of the MSD over iterations {lo}..{hi}, per run, then over "
           f"the runs, in dB of that mean (± {SPREAD:g} SE by the delta method); marked 'still converging' when the window's "
           f"second half is told apart from its first (paired, {SPREAD:g} SE) by more than 0.5 dB: then it is not a steady "
           f"state and its theory and ranking do not describe one. Difference ({SIGN_CONVENTION}; here {algorithm} minus the "
           f"row's algorithm): the dB ratio of the two run means, ± {SPREAD:g} SE paired over the runs (the delta method on "
           f"x_r / x-bar - y_r / y-bar), the same statistic as the MSD column. Tier: a ranking in groups, each entry within "
           f"{SPREAD:g} SE of its group's best (core.stats.tiers); two entries of different tiers need not be told apart "
           "from each other, only each from its group's best. Theory '-': no theory describes the algorithm here (a swarm, "
           "a learned or robust combiner, a step rule other than the fixed one, ...: `diffswarm static` says why).", "",
           f"| algorithm | steady MSD (dB, ± {SPREAD:g} SE) | theory (dB; exact unless marked) | {algorithm} minus it (dB) | tier |",
           "|---|---|---|---|---|"]
    for n in ranked:
        th = result["theory"].get(n)
        band = db_half_width(np.mean(steady[n]), se[n])
        level = f"{mean_db[n]:.2f} ± {band:.2f}" if np.isfinite(band) else f"{mean_db[n]:.2f} (one run: no SE)"
        dm, dse = result.get("drift", {}).get(n, (0.0, float("nan")))
        if told_apart(dm, dse) and abs(dm) > 0.5:
            level += f" (still converging: {dm:+.1f} dB across the window)"
        if n == algorithm or algorithm not in steady or algorithm in reasons:
            d = "-"
        else:
            m, e, k = ratio_db(steady[algorithm], steady[n])
            d = format_difference(m, e, k, note=False)
        name = f"**{n}**" if n == algorithm else n
        shown = "-" if th is None else f"{db(th[0]):.2f}" + ("" if th[1] else " (approximation)")
        out.append(f"| {name} | {level} | {shown} | {d} | {tier_of[n]} |")
    for n in result["names"]:
        if n in reasons:
            out.append(f"| {n} | {reasons[n]} | - | - | - |")
    return "\n".join(out) + "\n"


def figure(algorithm: str, result: dict):
    """The MSD curves (dB) of every algorithm of one setting, ``algorithm`` drawn thick.

    Parameters
    ----------
    algorithm : str
        The algorithm under comparison.
    result : dict
        :func:`compare_setting`'s.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    from .core.units import db_reference, lookup
    from .style import label, styles

    names = [n for n in result["names"] if n in result["curves"]]
    sty = styles(names)
    if algorithm in sty and any(sty[n]["color"] == sty[algorithm]["color"] for n in names if n != algorithm):
        sty[algorithm] = dict(sty[algorithm], color="#000000")  # the compared algorithm's own colour
    fig = Figure(figsize=(9, 4.8), layout="constrained")
    ax = fig.subplots()
    for n in [m for m in names if m != algorithm] + ([algorithm] if algorithm in names else []):  # compared one on top
        y = db(result["curves"][n])
        ax.plot(np.arange(y.size), y, color=sty[n]["color"], lw=2.4 if n == algorithm else 1.1, zorder=3 if n == algorithm else 2,
                marker=sty[n]["marker"], markevery=max(1, y.size // 8), label=label(n) + (" (compared)" if n == algorithm else ""))
    lo, hi = result["window"] or (0, 0)
    ax.axvspan(lo, hi, color="0.9", zorder=0, label=f"steady window i = {lo}..{hi}")
    ax.set_xlabel("iteration i")
    ax.set_ylabel(f"network MSD ({db_reference(lookup('msd', result['setting'].kind)[1])})")
    ax.set_title(f"{algorithm} against the baselines, setting {result['setting'].name}, {result['runs']} runs", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1), fontsize="small")
    return fig


def settings_of(kinds_to_run, names=None) -> list:
    """The settings to compare on: every setting of the kinds, or those named.

    Parameters
    ----------
    kinds_to_run : sequence of str
        The kinds.
    names : sequence of str, optional
        Setting names (:data:`SETTINGS`); None: all of the kinds'.

    Returns
    -------
    list of Setting

    Raises
    ------
    ConfigError
        For a name that is not a setting of the kinds.
    """
    available = [s for k in kinds_to_run for s in SETTINGS[k]]
    if not names:
        return available
    by_name = {s.name: s for s in available}
    bad = [n for n in names if n not in by_name]
    if bad:
        raise ConfigError("--setting", f"must be one of {', '.join(by_name)} (the settings of {', '.join(kinds_to_run)}), got {bad[0]!r}")
    return [by_name[n] for n in dict.fromkeys(names)]


def run(algorithm: str, out, kind: str | None = None, runs=None, iterations=None, seed=None, force: bool = False,
        progress: bool = False, formats=("png",), dpi: int = 120, settings=None) -> list:
    """``diffswarm compare``: every setting of every kind ``algorithm`` runs on; writes
    ``SETTING.md``, ``SETTING.png`` per setting and ``compare.md`` (all tables) into ``out``.

    Parameters
    ----------
    algorithm : str
        A registered algorithm (a plug-in's once :func:`load_plugin` has imported it).
    out : str or pathlib.Path
        The output folder (refused when it holds an earlier comparison, unless ``force``).
    kind : str, optional
        "static" or "mobile" (default: every kind the algorithm runs on).
    runs, iterations, seed : int, optional
        Override every setting's.
    force : bool, optional
        Replace an earlier comparison in ``out``.
    progress : bool, optional
        Progress bars.
    formats : tuple of str, optional
        Figure formats.
    dpi : int, optional
        PNG resolution.
    settings : sequence of str, optional
        Only these settings (:data:`SETTINGS` names); default: all of the kinds'.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from .core.outputs import OutputSet
    from .plots import save

    kinds_to_run = kinds_of(algorithm, kind)
    chosen = settings_of(kinds_to_run, settings)
    outputs = OutputSet(Path(out), force, "compare")
    outputs.check()
    results = [compare_setting(algorithm, s, runs, iterations, seed, progress) for s in chosen]
    plugins = [n for n in sys.modules if n.startswith("diffswarm_plugin_")]
    how = (f"settings {', '.join(s.name for s in chosen)}; runs {runs or 'each setting’s'}, iterations "
           f"{iterations or 'each setting’s'}, seed {seed if seed is not None else 'each setting’s'}"
           + (f"; plug-ins {', '.join(sys.modules[n].__file__ for n in plugins)}" if plugins else ""))
    tmp = outputs.begin()
    try:
        texts = []
        for r in results:
            text = table(algorithm, r)
            texts.append(text)
            (tmp / f"{r['setting'].name}.md").write_text(text, encoding="utf-8")
            save(figure(algorithm, r), tmp / r["setting"].name, formats, dpi)
        head = (f"# {algorithm} against the baselines\n\nEvery algorithm that runs on the kind, on the gallery's standard "
                "settings, with common random numbers (the same draws for every algorithm of a setting).\n\n"
                f"Run as: {how}.\n\n")
        (tmp / "compare.md").write_text(head + "\n".join(texts), encoding="utf-8")
    except BaseException:
        outputs.abort()
        raise
    outputs.commit(f"# diffswarm compare {algorithm}: {how}\n" + "".join(f"\n# ---- setting {r['setting'].name} ----\n" +
                   r["config"] for r in results), "" if seed is None else seed, "complete")
    return sorted(p for p in Path(out).iterdir() if not p.name.startswith("."))
