"""What every gallery entry (``examples/gallery/``) writes: one table that puts a classic paper's
published number or closed form beside diffswarm's theory and simulation (+-2 SE) and the gap,
and its figure, in one output folder.

An entry is a script that runs alone (``python examples/gallery/plot_cooperation_gain.py --out
DIR``); the test suite runs each at a reduced size (``DIFFSWARM_GALLERY_SCALE``, :func:`scale`).
A row's verdict is computed, never typed: the simulation agrees with the theory when they are
within 2 SE (:data:`diffswarm.core.stats.SPREAD`), and the verdict prints z = (simulation -
theory) / SE beside it, so that a row just outside the band (one in twenty by chance when the
theory is exact) reads as what it is. The gap to the paper is stated with its sign (diffswarm
minus paper).

An entry refuses to overwrite its outputs without ``--force``: :func:`write` records which files
each script wrote in the folder's ``.gallery.json``, and :func:`arguments` refuses at once, before
any simulation, when the calling script's files are there. Under sphinx-gallery (the docs site)
the outputs are always rewritten and :func:`figure` hands its figure to pyplot, whose figures the
docs build collects.
"""

from __future__ import annotations

import argparse
import atexit
import json
import math
import numbers
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core.outputs import check_file
from .core.stats import SPREAD, db_half_width, ratio_db
from .errors import OutputExistsError

#: the environment variable that shrinks every entry (runs and iterations) for the test suite
SCALE_VARIABLE = "DIFFSWARM_GALLERY_SCALE"

#: the file in an output folder that says which script wrote which outputs (for the early refusal)
MANIFEST = ".gallery.json"

#: the table's columns, in order (tests/test_gallery.py checks every entry's table has them)
COLUMNS = ("quantity", "paper", "diffswarm theory", "diffswarm simulation (+-2 SE)", "gap (diffswarm - paper)",
           "theory within 2 SE")


def _scale_factor() -> float:
    raw = os.environ.get(SCALE_VARIABLE, "1") or "1"
    try:
        s = float(raw)
    except ValueError:
        raise ValueError(f"{SCALE_VARIABLE} must be a positive number, got {raw!r}") from None
    if not (s > 0 and math.isfinite(s)):
        raise ValueError(f"{SCALE_VARIABLE} must be a positive number, got {raw!r}")
    return s


def scale(full: int, floor: int = 2) -> int:
    """A count (runs, iterations) at the gallery's scale: ``full`` times ``DIFFSWARM_GALLERY_SCALE``
    (default 1, the published size), at least ``floor``.

    Parameters
    ----------
    full : int
        The count at full size.
    floor : int, optional
        The smallest count returned.

    Returns
    -------
    int
        max(floor, round(full x scale)).
    """
    return max(int(floor), int(round(full * _scale_factor())))


def reduced() -> bool:
    """Whether the entry runs below its published size (a test run), so that its table says so.

    Returns
    -------
    bool
        True when ``DIFFSWARM_GALLERY_SCALE`` is set to anything but 1.
    """
    return _scale_factor() != 1


def _sphinx_gallery() -> bool:
    """Is the script run by sphinx-gallery (the docs build)?"""
    return "sphinx_gallery" in sys.modules


@dataclass(frozen=True)
class Row:
    """One quantity of a gallery table.

    Parameters
    ----------
    quantity : str
        What is compared, e.g. "ATC steady-state MSD".
    published : float or str or None
        The paper's number (in ``units``), or its closed form as text; None when it gives none.
    theory : float or None
        diffswarm's theory (in ``units``); None when no theory describes it. A NaN here or below
        prints as "n/a": defined in general, not in this run (e.g. a level the curve never reaches).
    simulated : float or None
        diffswarm's simulation (in ``units``).
    half_width : float or None
        Its +-2 SE half-width (in ``units``).
    units : str
        'dB', '1', 'iterations', ...
    digits : int, optional
        Decimals printed (default 2; e.g. 4 for spectral radii).
    approximate : bool, optional
        The theory is an approximation (marked "(approx.)" beside it and its verdict).
    """

    quantity: str
    published: float | str | None
    theory: float | None
    simulated: float | None
    half_width: float | None = None
    units: str = "dB"
    digits: int = 2
    approximate: bool = False

    @property
    def z(self) -> float | None:
        """(simulated - theory) / SE, with SE = half_width / 2 (None when either is missing or the SE is 0)."""
        if self.theory is None or self.simulated is None or self.half_width is None:
            return None
        if not (math.isfinite(self.theory) and math.isfinite(self.simulated) and math.isfinite(self.half_width)):
            return None
        if self.half_width <= 0:
            return None
        return (self.simulated - self.theory) / (self.half_width / SPREAD)

    @property
    def agrees(self) -> bool | None:
        """Theory and simulation within the +-2 SE band (None when either is missing)."""
        if self.theory is None or self.simulated is None or self.half_width is None:
            return None
        if not (math.isfinite(self.theory) and math.isfinite(self.simulated) and math.isfinite(self.half_width)):
            return None
        return abs(self.simulated - self.theory) <= self.half_width

    @property
    def gap(self) -> float | None:
        """diffswarm minus the paper: the theory's where there is one, else the simulation's."""
        if not isinstance(self.published, (int, float)) or self.published is None:
            return None
        ours = self.theory if self.theory is not None else self.simulated
        return None if ours is None else float(ours) - float(self.published)


def db_row(quantity: str, published, theory_linear, mean_linear, se_linear, approximate: bool = False) -> Row:
    """A Row in dB from linear values: the theory, the run mean and its standard error.

    Parameters
    ----------
    quantity : str
        What is compared.
    published : float or str or None
        The paper's number in dB (or its closed form).
    theory_linear : float or None
        The theory (linear).
    mean_linear, se_linear : float
        The simulated run mean and its SE (linear).
    approximate : bool, optional
        The theory is an approximation (the ``approximate`` field of :class:`Row`).

    Returns
    -------
    Row
        In dB, with the delta-method +-2 SE half-width (:func:`diffswarm.core.stats.db_half_width`).
    """
    th = None if theory_linear is None or not np.isfinite(theory_linear) else 10 * math.log10(theory_linear)
    return Row(quantity, published, th, 10 * math.log10(mean_linear), float(db_half_width(mean_linear, se_linear)), "dB",
               approximate=approximate)


def runs_row(quantity: str, published, theory, runs, units: str = "1") -> Row:
    """A Row from per-run values in linear units: their mean +- 2 SE (NaN runs left out).

    Parameters
    ----------
    quantity : str
        What is compared.
    published : float or str or None
        The paper's number (in ``units``) or its closed form.
    theory : float or None
        The theory (in ``units``).
    runs : array_like
        One value per run.
    units : str, optional
        The values' units.

    Returns
    -------
    Row
        mean and SPREAD x s / sqrt(n) (s with ddof = 1; no half-width with fewer than two runs).
    """
    x = np.asarray(runs, float).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Row(quantity, published, theory, None, None, units)
    hw = float(SPREAD * x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else None
    return Row(quantity, published, None if theory is None else float(theory), float(x.mean()), hw, units)


def gain_row(quantity: str, published, theory_num, theory_den, runs_num, runs_den) -> Row:
    """A gain in dB, 10 log10(mean(num) / mean(den)), from paired per-run values (common random
    numbers: run r of both algorithms saw the same data), with its delta-method +-2 SE.

    SE(ln(xbar / ybar)) = s_d / sqrt(n), d_r = x_r / xbar - y_r / ybar, so that the pairing's
    correlation narrows the band; in dB it is (10 / ln 10) times that.

    Parameters
    ----------
    quantity : str
        What is compared, e.g. "cooperation gain, non-cooperative / ATC".
    published : float or str or None
        The paper's gain in dB (or its closed form).
    theory_num, theory_den : float or None
        The theory of the numerator and denominator (linear); None: no theory.
    runs_num, runs_den : array_like
        Per-run values (linear) of the numerator and denominator, run by run.

    Returns
    -------
    Row
        In dB.
    """
    th = None
    if theory_num is not None and theory_den is not None and np.isfinite(theory_num) and np.isfinite(theory_den):
        th = 10 * math.log10(theory_num / theory_den)
    sim, se, n = ratio_db(np.asarray(runs_num, float).ravel(), np.asarray(runs_den, float).ravel())
    if n == 0:
        return Row(quantity, published, th, None, None, "dB")
    return Row(quantity, published, th, sim, float(SPREAD * se) if n > 1 else None, "dB")


def tail_mean(curve_runs, fraction: float) -> np.ndarray:
    """Per run, the mean of a curve over the last ``fraction`` of its iterations (a steady state).

    Parameters
    ----------
    curve_runs : array_like
        (runs, T) per-run values.
    fraction : float
        The share of the iterations averaged, in (0, 1].

    Returns
    -------
    numpy.ndarray
        (runs,) the time averages (the steady-state window of ``simulation.steady_fraction``).
    """
    x = np.asarray(curve_runs, float)
    T = x.shape[-1]
    return x[..., int(T * (1 - fraction)):].mean(axis=-1)


def _fmt(x, digits=2, small=True):
    """A table cell: '-' for None, text as it is, a number with ``digits`` decimals; with ``small``, a
    number too small for them in 3 significant digits (a linear MSD of 2.5e-06), else 0.00."""
    if x is None:
        return "-"
    if isinstance(x, str):
        return x
    x = float(x)
    if math.isnan(x):
        return "n/a"  # not defined in this run (e.g. a level the curve never reaches)
    if not math.isfinite(x):
        return str(x)
    if small and x != 0 and abs(x) < 0.5 * 10 ** -digits:
        return f"{x:.3g}"
    if round(x, digits) == 0:
        x = 0.0  # no "-0.00" for a round-off difference
    return f"{x:.{digits}f}" if abs(x) < 1e5 else f"{x:.3g}"


def _verdict(r: Row) -> str:
    if r.agrees is None:
        return "-"
    z = r.z
    word = "yes" if r.agrees else "no"
    return word if z is None else f"{word} (z = {z:+.1f})"


def table(title: str, setting: str, rows, source: str, note: str = "") -> str:
    """The entry's Markdown table (and its heading, setting, source and note).

    Parameters
    ----------
    title : str
        The classic result, e.g. "Cooperation gain of diffusion".
    setting : str
        The paper's setting in one sentence (N, M, mu, noise, ...).
    rows : sequence of Row
        The quantities compared.
    source : str
        The paper it reproduces.
    note : str, optional
        Where diffswarm disagrees with the paper, and why.

    Returns
    -------
    str
        Markdown.
    """
    out = [f"## {title}", "", f"Source: {source}.", "", f"Setting: {setting}.", ""]
    if reduced():
        out += [f"*Reduced size ({SCALE_VARIABLE} = {os.environ.get(SCALE_VARIABLE)}): a test run, not the published size.*", ""]
    out += ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        n = r.digits
        u = "" if r.units in ("1", "") else f" {r.units}"

        def cell(x, small=True, unit=True):
            text = _fmt(x, n, small)
            return text + (u if unit and isinstance(x, numbers.Real) and math.isfinite(x) else "")

        hw = r.half_width
        if hw is not None and r.simulated is not None and abs(hw) <= 1e-9 * abs(r.simulated):
            hw = 0.0  # identical runs (up to round-off): no spread to print
        sim = cell(r.simulated, unit=False)
        if r.simulated is not None and math.isfinite(r.simulated):
            sim += ("" if hw is None else f" +- {_fmt(hw, n)}") + u
        mark = " (approx.)" if r.approximate and r.theory is not None else ""
        out.append(f"| {r.quantity} | {cell(r.published)} | {cell(r.theory)}{mark} | {sim} | {cell(r.gap, small=False)} | "
                   f"{_verdict(r)}{mark} |")
    out += ["", f"Theory and simulation agree when they are within {SPREAD:g} standard errors of the run mean "
            f"(z = (simulation - theory) / SE; with an exact theory about one row in twenty falls outside by chance)."]
    if note:
        out += ["", note]
    return "\n".join(out) + "\n"


def figure(width: float, height: float, nrows: int = 1, ncols: int = 1, **kw):
    """A figure and its axes for an entry: a plain :class:`matplotlib.figure.Figure` (no pyplot
    state to close), or a pyplot figure under sphinx-gallery, which collects pyplot's figures.

    Parameters
    ----------
    width, height : float
        Size in inches.
    nrows, ncols : int, optional
        The grid of axes.
    **kw
        Passed to ``subplots`` (e.g. ``sharex``).

    Returns
    -------
    tuple
        (figure, axes): axes as ``Figure.subplots`` returns them (one Axes, or an array).
    """
    if _sphinx_gallery():
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(width, height), layout="constrained")
    else:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=True, **kw)


def plot_db(ax, x, mean, se, st: dict, label: str, theory=None, marks: int = 8):
    """Draw a run mean in dB with its +-2 SE band (delta method, :func:`diffswarm.core.stats.db_half_width`)
    in an algorithm's colour and marker, and its theory (linear, same length) dashed on top.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    x : array_like
        (T,) iterations.
    mean, se : array_like
        (T,) the run mean (linear) and its standard error.
    st : dict
        {"color", "marker"} (:func:`diffswarm.style.styles`).
    label : str
        The legend label.
    theory : array_like, optional
        (T,) the theory (linear); not drawn where not finite.
    marks : int, optional
        Markers along each line.

    Returns
    -------
    matplotlib.lines.Line2D
        The simulated line (for a legend).
    """
    from .style import BAND_ALPHA

    x, mean, se = np.asarray(x), np.asarray(mean, float), np.asarray(se, float)
    every = max(1, len(x) // marks)
    with np.errstate(divide="ignore", invalid="ignore"):
        db = 10 * np.log10(mean)
        half = np.where(np.isfinite(se), db_half_width(mean, se), np.nan)
    ax.fill_between(x, db - half, db + half, color=st["color"], alpha=BAND_ALPHA, lw=0)
    line, = ax.plot(x, db, color=st["color"], lw=1.0, marker=st["marker"], markevery=every, ms=4, label=label)
    if theory is not None:
        th = np.asarray(theory, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ax.plot(x, np.where(th > 0, 10 * np.log10(np.where(th > 0, th, 1.0)), np.nan), color=st["color"], lw=1.6,
                    ls="--", zorder=4)
    return line


def _caller_script(depth: int = 2) -> str:
    """The file name of the script that called the public function (the manifest's key)."""
    return Path(sys._getframe(depth).f_code.co_filename).name


def _manifest(out: Path) -> dict:
    p = Path(out) / MANIFEST
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def arguments(description: str) -> argparse.Namespace:
    """The command line every entry takes: ``--out DIR`` (default: gallery_output/ in the working
    directory) and ``--force``. Without ``--force``, refuses at once (one line, exit status 1)
    when the calling script's outputs from an earlier run are in ``DIR`` (:data:`MANIFEST`), before
    anything is simulated; under sphinx-gallery, ``force`` is always set and the default folder is a
    new temporary one (the docs build runs the entries in the source tree).

    Parameters
    ----------
    description : str
        The entry's one-line description.

    Returns
    -------
    argparse.Namespace
        ``out`` (Path) and ``force`` (bool).
    """
    p = argparse.ArgumentParser(description=description, allow_abbrev=False)
    p.add_argument("--out", type=Path, default=None, help="output folder (default: gallery_output/ in the working directory)")
    p.add_argument("--force", action="store_true", help="overwrite the entry's files")
    args, _ = p.parse_known_args()  # sphinx-gallery runs scripts with its own argv
    if args.out is None:
        # the docs build runs the entries in the source tree: their files go to a temporary folder
        if _sphinx_gallery():
            args.out = Path(tempfile.mkdtemp(prefix="diffswarm-gallery-"))
            atexit.register(shutil.rmtree, args.out, ignore_errors=True)
        else:
            args.out = Path("gallery_output")
    if _sphinx_gallery():
        args.force = True  # the docs build regenerates every entry
    if not args.force:
        script = _caller_script()
        present = [str(args.out / f) for f in _manifest(args.out).get(script, []) if (args.out / f).exists()]
        if present:
            raise SystemExit(f"{' and '.join(present)} exist{'s' if len(present) == 1 else ''} (an earlier run of "
                             f"{script}); pass --force to overwrite")
    return args


def write(out: Path, name: str, fig, markdown: str, force: bool = False) -> tuple:
    """Write the entry's figure (``NAME.png``) and table (``NAME.md``) into ``out``, refusing to
    overwrite either unless ``force``; records them in ``out``'s :data:`MANIFEST` under the
    calling script's file name, for :func:`arguments`' early refusal.

    Parameters
    ----------
    out : pathlib.Path
        The output folder (made if missing).
    name : str
        The entry's file stem.
    fig : matplotlib.figure.Figure
        Its figure.
    markdown : str
        Its table (:func:`table`).
    force : bool, optional
        Overwrite existing files.

    Returns
    -------
    tuple of pathlib.Path
        (figure, table).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    png, md = out / f"{name}.png", out / f"{name}.md"
    for p in (png, md):
        check_file(p, "--out")
        if p.exists() and not force:
            raise OutputExistsError(f"{p} exists; pass --force to overwrite it")
    fig.savefig(png, dpi=110, bbox_inches="tight")
    md.write_text(markdown)
    script, manifest = _caller_script(), _manifest(out)
    manifest[script] = sorted(set(manifest.get(script, [])) | {png.name, md.name})
    (out / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return png, md
