"""Array helpers: row vectors over the last (coordinate) axis of length M = 2 or 3, and flat rows.

numpy reduces a short last axis slowly (per-row overhead); summing the M coordinate planes is
several times faster and gives the same result bit for bit as a sequential sum.
"""

from __future__ import annotations

import numpy as np


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """sum_m a[..., m] b[..., m].

    Parameters
    ----------
    a, b : numpy.ndarray
        (..., M) arrays of the same shape.

    Returns
    -------
    numpy.ndarray
        (...) inner products over the last axis.
    """
    out = a[..., 0] * b[..., 0]
    for m in range(1, a.shape[-1]):
        out += a[..., m] * b[..., m]
    return out


def sq_norm(a: np.ndarray) -> np.ndarray:
    """||a||^2 over the last axis.

    Parameters
    ----------
    a : numpy.ndarray
        (..., M) array.

    Returns
    -------
    numpy.ndarray
        (...) squared Euclidean norms.
    """
    return dot(a, a)


def norm(a: np.ndarray) -> np.ndarray:
    """||a|| over the last axis.

    Parameters
    ----------
    a : numpy.ndarray
        (..., M) array.

    Returns
    -------
    numpy.ndarray
        (...) Euclidean norms.
    """
    return np.sqrt(dot(a, a))


def rows(a: np.ndarray) -> np.ndarray:
    """(R, N, ...) -> contiguous float (R*N, ...): the flat rows the compiled kernels work on.

    Parameters
    ----------
    a : array_like
        (R, N, ...) array, e.g. (B, N, M).

    Returns
    -------
    numpy.ndarray
        C-contiguous float64 array of shape (R*N, ...).
    """
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.reshape(a.shape[0] * a.shape[1], *a.shape[2:])
