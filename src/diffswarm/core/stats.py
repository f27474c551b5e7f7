"""Run statistics: means and standard errors over Monte Carlo runs, dB, order-fixed accumulation."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np
from numba import njit

#: The one sign convention of every difference diffswarm reports (summaries, the difference API,
#: heat maps, figures): the first-named minus the second, run by run, in the variable's own units
#: (dB for an MSD in dB). Negative means the first-named has the lower value (for an error: better).
SIGN_CONVENTION = "difference = first named - second named, run by run; negative: the first is lower"


def run_mean(values: np.ndarray, axis: int) -> np.ndarray:
    """Mean over runs, ignoring NaN (runs not computed, or metrics undefined in a run).

    The mean over the n finite runs is mean = (1/n) sum_r x_r.

    Parameters
    ----------
    values : numpy.ndarray
        Per-run values, e.g. (runs, T) or (runs, T, N).
    axis : int
        The run axis.

    Returns
    -------
    numpy.ndarray
        ``values`` averaged over ``axis`` (NaN where no run is finite).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=axis)


def run_se(values: np.ndarray, axis: int) -> np.ndarray:
    """Standard error of :func:`run_mean` (NaN with fewer than two finite runs).

    SE = s / sqrt(n), with s the sample standard deviation (ddof = 1) of the n finite runs.

    Parameters
    ----------
    values : numpy.ndarray
        Per-run values, e.g. (runs, T).
    axis : int
        The run axis.

    Returns
    -------
    numpy.ndarray
        Standard errors, the shape of ``values`` without ``axis``.
    """
    n = np.isfinite(values).sum(axis=axis)
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanstd(values, axis=axis, ddof=1) / np.sqrt(n)


def db(x):
    """10 log10(x) (NaN / -inf where x <= 0, without warnings).

    Parameters
    ----------
    x : array_like
        Linear-scale values (e.g. an MSD averaged over runs).

    Returns
    -------
    numpy.ndarray or float
        10 log10(x), in dB.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return 10 * np.log10(x)


@njit(cache=True)
def accumulate_rows(acc, x, square):
    """acc += sum_r x[r] (or x[r]^2), adding the rows one by one in run order.

    A sequential sum over runs gives the same bits however the runs were chunked (numpy's
    reduction over the leading axis is the same sequential sum when done in one piece).

    Parameters
    ----------
    acc : numpy.ndarray
        (...) running sum, updated in place (contiguous).
    x : numpy.ndarray
        (runs, ...) per-run values, the trailing shape of ``acc``.
    square : bool
        Add x[r]^2 instead of x[r] (for second moments).
    """
    n_runs = x.shape[0]
    flat_acc = acc.reshape(-1)
    flat_x = x.reshape(n_runs, -1)
    for r in range(n_runs):
        for j in range(flat_x.shape[1]):
            v = flat_x[r, j]
            flat_acc[j] += v * v if square else v


# ---- paired comparisons and rankings (summaries, the study report, the difference API) ----------

#: a paired difference is told apart from zero when ``|mean| > SPREAD x SE`` (a 2-standard-error margin)
SPREAD = 2.0


class PairedDifference(NamedTuple):
    """A paired difference over runs (see :data:`SIGN_CONVENTION`): its ``mean``, its standard
    error ``se`` (NaN with fewer than two runs, or when a run diverged: +inf) and ``n``, the runs
    it is taken over (those where both values are present, i.e. not NaN; a run where both sides
    diverged counts, and makes the mean and the SE NaN)."""

    mean: np.ndarray
    se: np.ndarray
    n: np.ndarray


def paired_difference(x, y, axis: int = -1) -> PairedDifference:
    """The paired difference x - y over runs, run by run (:data:`SIGN_CONVENTION`).

    d_r = x_r - y_r over the runs where neither is NaN; mean = (1/n) sum_r d_r, se = s_d / sqrt(n)
    with s_d the sample standard deviation (ddof = 1). A run where one side diverged (+inf) is
    kept: the mean is then infinite and the SE NaN (nothing but the divergence decides). A run
    where both sides diverged has no difference (inf - inf): the mean and the SE are NaN, and
    ``n`` still counts it, so no decision is drawn from the runs that are left.

    Parameters
    ----------
    x, y : array_like
        Per-run values of the first-named and second-named side, the same shape.
    axis : int, optional
        The run axis.

    Returns
    -------
    PairedDifference
        ``mean``, ``se`` and ``n`` over the remaining axes.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    with np.errstate(invalid="ignore"):
        d = x - y
    missing = np.isnan(x) | np.isnan(y)
    d = np.where(missing, np.nan, d)
    # a run where both sides diverged (inf - inf) has no difference, and it must not vanish from
    # the count: the mean and the SE are then undefined (NaN), so nothing is decided from the rest
    undefined = (np.isnan(d) & ~missing).any(axis=axis)
    mean, se = run_mean(d, axis), run_se(d, axis)
    return PairedDifference(np.where(undefined, np.nan, mean), np.where(undefined, np.nan, se),
                            (~missing).sum(axis=axis))


def paired_z(mean, se):
    """z = mean / SE of a paired difference, NaN where the SE decides nothing: not finite, or zero
    up to rounding (identical runs: ``SE <= 1e-12 |mean|``), or the mean not finite.

    Parameters
    ----------
    mean, se : array_like
        The paired mean and its standard error.

    Returns
    -------
    numpy.ndarray or float
        mean / se, or NaN.
    """
    mean, se = np.asarray(mean, float), np.asarray(se, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(np.isfinite(mean) & np.isfinite(se) & (se > 1e-12 * np.abs(mean)), mean / se, np.nan)
    return z if z.ndim else float(z)


def db_half_width(m, se, spread: float = SPREAD):
    """Half-width in dB of the band m +- spread x SE of a run mean m, by the delta method:
    SE(10 log10 m) = (10 / ln 10) SE / m, so the band is symmetric in dB.

    Parameters
    ----------
    m, se : array_like
        The run mean (linear, > 0) and its standard error.
    spread : float, optional
        The margin in standard errors (default :data:`SPREAD`, 2).

    Returns
    -------
    numpy.ndarray or float
        spread (10 / ln 10) se / m.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        return spread * (10 / np.log(10)) * np.asarray(se, float) / np.asarray(m, float)


def ratio_db(x, y) -> tuple:
    """The paired difference of two run means in dB, 10 log10(x-bar / y-bar), and its standard
    error by the delta method over common runs: SE(ln(x-bar / y-bar)) = s_d / sqrt(n) with
    d_r = x_r / x-bar - y_r / y-bar (:data:`SIGN_CONVENTION`: x minus y; the comparison command and the gallery use it).

    Parameters
    ----------
    x, y : array_like
        Per-run values (linear, > 0) of the first- and second-named algorithm, run by run.

    Returns
    -------
    tuple
        ``(mean_db, se_db, n)``; the SE is NaN with fewer than two runs.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = int(x.size)
    if n == 0:
        return float("nan"), float("nan"), 0
    xb, yb = x.mean(), y.mean()
    mean = float(db(xb / yb))
    if n < 2:
        return mean, float("nan"), n
    d = x / xb - y / yb
    return mean, float(10 / np.log(10) * d.std(ddof=1) / np.sqrt(n)), n


def told_apart(mean, se, spread: float = SPREAD):
    """Whether a paired difference is told apart from zero: ``|mean| > spread x SE`` with a finite,
    non-zero SE. A zero SE (up to rounding: identical runs) or a NaN one (one run, a diverged
    run) tells nothing apart.

    Parameters
    ----------
    mean, se : array_like
        The paired mean and its standard error.
    spread : float, optional
        The margin in standard errors (default :data:`SPREAD`, 2).

    Returns
    -------
    numpy.ndarray of bool or bool
        True where the difference is told apart from zero.
    """
    with np.errstate(invalid="ignore"):
        out = np.abs(np.asarray(paired_z(mean, se))) > spread  # NaN z: not told apart
    return out if out.ndim else bool(out)


def tiers(means, difference, spread: float = SPREAD) -> list:
    """Group a ranking into tiers that the runs cannot tell apart, lowest mean first.

    The rule (compare with the tier's best): the entries with a finite mean are sorted by mean,
    lowest first; the first opens a tier and is its leader. Each next entry joins the current
    tier when its paired difference with the leader is not told apart from zero
    (:func:`told_apart`: within ``spread`` standard errors, or no SE at all), and otherwise opens
    a new tier as its leader. So every entry of a tier "cannot tell" from that tier's best, and
    each tier's leader is told apart from (higher than) the previous tier's leader. Entries with a
    non-finite mean (a diverged run: +inf; no value: NaN) are left out: the caller names them.

    Parameters
    ----------
    means : sequence of float
        The ranked quantity per entry (e.g. a late MSD in dB; lower ranks first).
    difference : callable
        ``difference(i, j) -> (mean, se)``: the paired difference entry i minus entry j.
    spread : float, optional
        The margin in standard errors (default 2).

    Returns
    -------
    list of list of int
        The tiers in order, each a list of entry indices sorted by mean.
    """
    means = np.asarray(means, float)
    order = [int(k) for k in np.argsort(means, kind="stable") if np.isfinite(means[k])]
    out = []
    for k in order:
        if out:
            m, se = difference(k, out[-1][0])
            if not told_apart(m, se, spread):
                out[-1].append(k)
                continue
        out.append([k])
    return out


def format_difference(mean: float, se: float, n: int, unit: str = "", digits: int | None = None, note: bool = True) -> str:
    """A paired difference as text: ``+0.2 ± 0.7 dB (± 2 SE, paired over 6 runs)``, or without an
    SE the reason (one run, a diverged run, no run in common), never ``nan``.

    Parameters
    ----------
    mean, se : float
        The paired mean and its standard error (:class:`PairedDifference`).
    n : int
        The runs it is taken over.
    unit : str, optional
        The unit written after the numbers (default none).
    digits : int, optional
        Decimals (default: the margin to 2 significant digits, the mean to the same decimals).
    note : bool, optional
        Add ``(± 2 SE, paired over n runs)``; without it, say so once nearby.

    Returns
    -------
    str
        The text.
    """
    u = f" {unit}" if unit else ""
    n = int(n)
    if n == 0:
        return "no run in common"
    if not np.isfinite(mean):
        return f"{'+' if mean > 0 else '-'}inf{u} (a run diverged)" if np.isinf(mean) else "undefined (both sides diverged in a run)"
    if digits is None:  # the margin's 2 significant digits set the decimals of both
        scale = SPREAD * se if np.isfinite(se) and se > 0 else abs(mean)
        digits = int(min(12, max(0, 1 - np.floor(np.log10(scale))))) if scale > 0 else 0
    m = f"{mean:+.{digits}f}"
    if n < 2:
        return f"{m}{u} (one run: no SE)"
    if not np.isfinite(se):
        return f"{m}{u} (no SE)"
    return f"{m} ± {SPREAD * se:.{digits}f}{u}" + (f" (± 2 SE, paired over {n} runs)" if note else "")
