"""Adapt and combine, the two halves of ATC diffusion (model.md 1.2, 1.3, 2.2 steps 6-7).

Weights come as (self, neighbours) pairs from :mod:`diffswarm.network.weights`: ``c_self`` (R, N)
is c_kk and ``c_nbr`` (R, N, K) is c_lk on the table's slots. Sums over the K slots run in slot
order (:func:`slot_sum`), so padding a table with unused slots never changes a result by a bit:
a run's numbers do not depend on which runs share its batch.
"""

from __future__ import annotations

import numpy as np


def slot_sum(a: np.ndarray) -> np.ndarray:
    """sum_j a[:, :, j, ...], accumulated in slot order (bit-stable under zero padding)."""
    acc = np.zeros(a.shape[:2] + a.shape[3:])
    for j in range(a.shape[2]):
        acc += a[:, :, j]
    return acc


def adapt_lms(w, u, d, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l w_k)      (seed eq. (eqwup)).

    w (R, N, M) estimates w_{k,i-1}; u (R, N, M) row regressors; d (R, N); mu (R, N).
    """
    U = table.gather(u)  # (R, N, K, M)
    e_nbr = table.gather(d) - (U * w[:, :, None, :]).sum(-1)  # d_l - u_l w_k
    e_own = d - (u * w).sum(-1)
    grad = (c_self * e_own)[..., None] * u + slot_sum((c_nbr * e_nbr)[..., None] * U)
    return w + mu[..., None] * grad


def adapt_identity(w, q, table, c_self, c_nbr, mu):
    """psi_k = w_k + mu_k sum_{l in N_k} c_lk (q_l - w_k)    (identity regressor: q-form, and v^g).

    For the centre-of-gravity velocity, w = v^g_{k,i-1}, q = v_{l,i} and mu = delta (model.md 1.3).
    """
    grad = c_self[..., None] * (q - w) + slot_sum(c_nbr[..., None] * (table.gather(q) - w[:, :, None, :]))
    return w + np.asarray(mu)[..., None] * grad


def combine(psi, table, a_self, a_nbr):
    """w_k = sum_{l in N_k} a_lk psi_l  (A left-stochastic: column k is node k's weights)."""
    return a_self[..., None] * psi + slot_sum(a_nbr[..., None] * table.gather(psi))
