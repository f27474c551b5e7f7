"""Run statistics: means and standard errors over Monte Carlo runs, dB, order-fixed accumulation."""

from __future__ import annotations

import warnings

import numpy as np
from numba import njit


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
