"""Adapt and combine, the two halves of ATC diffusion (model.md 1.2, 1.3, 2.2 steps 6-7).

Weights come as (self, neighbours) pairs from :mod:`diffswarm.network.weights`: ``c_self`` (R, N)
is c_kk and ``c_nbr`` (R, N, K) is c_lk on the table's slots. The sums over neighbours run in the
compiled kernels of :mod:`diffswarm.network.kernels`, in slot order and skipping unused slots, so a
run's numbers do not depend on which runs share its batch.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .neighbors import _rows
from .vec import dot


def adapt_lms(w, u, d, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l w_k)      (seed eq. (eqwup)).

    w (R, N, M) estimates w_{k,i-1}; u (R, N, M) row regressors; d (R, N); mu (R, N).
    """
    R, N, M = w.shape
    fi, fv = table.flat()
    nbr = kernels.lms_sum(_rows(w), _rows(u), _rows(d), fi, fv, _rows(c_nbr).reshape(R * N, -1)).reshape(R, N, M)
    e_own = d - dot(u, w)
    return w + mu[..., None] * ((c_self * e_own)[..., None] * u + nbr)


def adapt_identity(w, q, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk (q_l - w_k)    (identity regressor: q-form, and v^g).

    For the centre-of-gravity velocity, w = v^g_{k,i-1}, q = v_{l,i} and mu = delta (model.md 1.3).
    """
    R, N, M = w.shape
    fi, fv = table.flat()
    nbr = kernels.difference_sum(_rows(q), _rows(w), fi, fv, _rows(c_nbr).reshape(R * N, -1)).reshape(R, N, M)
    return w + np.asarray(mu)[..., None] * (c_self[..., None] * (q - w) + nbr)


def combine(psi, table, a_self, a_nbr):
    """w_k = sum_{l in N_k} a_lk psi_l  (A left-stochastic: column k is node k's weights)."""
    return a_self[..., None] * psi + table.weighted_sum(psi, a_nbr)
