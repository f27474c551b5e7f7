"""Run statistics: means and standard errors over Monte Carlo runs, dB, order-fixed accumulation."""

from __future__ import annotations

import warnings

import numpy as np
from numba import njit


def run_mean(values: np.ndarray, axis: int) -> np.ndarray:
    """Mean over runs, ignoring NaN (runs not computed, or metrics undefined in a run)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(values, axis=axis)


def run_se(values: np.ndarray, axis: int) -> np.ndarray:
    """Standard error of :func:`run_mean` (NaN with fewer than two finite runs)."""
    n = np.isfinite(values).sum(axis=axis)
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanstd(values, axis=axis, ddof=1) / np.sqrt(n)


def db(x):
    """10 log10(x) (NaN / -inf where x <= 0, without warnings)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return 10 * np.log10(x)


@njit(cache=True)
def accumulate_rows(acc, x, square):
    """acc += sum_r x[r] (or x[r]^2), adding the rows one by one in run order.

    A sequential sum over runs gives the same bits however the runs were chunked (numpy's
    reduction over the leading axis is the same sequential sum when done in one piece)."""
    R = x.shape[0]
    flat_acc = acc.reshape(-1)
    flat_x = x.reshape(R, -1)
    for r in range(R):
        for j in range(flat_x.shape[1]):
            v = flat_x[r, j]
            flat_acc[j] += v * v if square else v
