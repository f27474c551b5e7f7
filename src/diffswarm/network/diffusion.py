"""Adapt and combine, the two halves of ATC diffusion (model.md 1.2, 1.3, 2.2 steps 6-7).

Weights come as (self, neighbours) pairs from :mod:`diffswarm.network.weights`: ``c_self`` (R, N)
is c_kk and ``c_nbr`` (R, N, K) is c_lk on the table's slots. The sums over neighbours run in the
compiled kernels of :mod:`diffswarm.network.kernels`, in slot order and skipping unused slots, so a
run's numbers do not depend on which runs share its batch.
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .vec import rows


def adapt_lms(w, u, d, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l w_k)      (seed eq. (eqwup)).

    w (R, N, M) estimates w_{k,i-1}; u (R, N, M) row regressors; d (R, N); mu (R, N).
    """
    R, N, M = w.shape
    fi, fv = table.flat()
    out = kernels.adapt_lms_rows(rows(w), rows(u), rows(d), fi, fv, rows(c_self), rows(c_nbr).reshape(R * N, -1), rows(mu))
    return out.reshape(R, N, M)


def adapt_identity(w, q, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk (q_l - w_k)    (identity regressor: q-form, and v^g).

    For the centre-of-gravity velocity, w = v^g_{k,i-1}, q = v_{l,i} and mu = delta (model.md 1.3).
    """
    R, N, M = w.shape
    mu = np.broadcast_to(np.asarray(mu, float), (R, N))
    fi, fv = table.flat()
    out = kernels.adapt_identity_rows(rows(w), rows(q), fi, fv, rows(c_self), rows(c_nbr).reshape(R * N, -1), rows(mu))
    return out.reshape(R, N, M)


def combine(psi, table, a_self, a_nbr):
    """w_k = sum_{l in N_k} a_lk psi_l  (A left-stochastic: column k is node k's weights)."""
    R, N, M = psi.shape
    fi, fv = table.flat()
    return kernels.combine_rows(rows(psi), fi, fv, rows(a_self), rows(a_nbr).reshape(R * N, -1)).reshape(R, N, M)
