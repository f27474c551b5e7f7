"""Sparse diffusion LMS: zero-attracting ATC (Liu, Li & Zhang 2012, "Diffusion sparse least-mean
squares over networks", IEEE TSP 60(8)) and reweighted zero-attracting ATC (Di Lorenzo & Sayed
2013, "Sparse distributed learning based on diffusion adaptation", IEEE TSP 61(6)).

Both add to ATC's adapt step the subgradient of a sparsity penalty f, scaled by mu_k rho::

    psi_k = w_k + mu_k sum_{l in N_k} c_lk u_l^T (d_l - u_l w_k) - mu_k rho df(w_k),
    w_k   = sum_{l in N_k} a_lk psi_l,

    za:   f(w) = ||w||_1,                       df(w)_m = sign(w_m)
    rza:  f(w) = sum_m log(1 + |w_m| / eps),    df(w)_m = sign(w_m) / (eps + |w_m|)

The form is Di Lorenzo & Sayed's, whose zero attractor is mu_k rho df(w_{k,i-1}) (rho scaled by
the step). Liu, Li & Zhang write the attractor of ZA-ATC as rho' sign(w_{k,i-1}) with rho' not
scaled by the step (as in Chen, Gu & Hero's ZA-LMS): their rho' is mu_k rho here, and a
reweighted attractor ``rho' sign(w_m) / (1 + eps' |w_m|)`` is this one with eps' = 1/eps and
rho' = mu_k rho / eps.

No theory: the error recursion holds E sign(w_{k,i-1}) (and ``E sign(w) / (eps + |w|)``), for which
no closed form is known; Di Lorenzo & Sayed bound the steady state under further approximations,
which diffswarm does not implement. The orders declare neither a recursion nor a theory, so the
Dataset carries no theory for them (``theory_not_computed`` says why).

Defaults (rho = 0.01 for ZA, rho = 0.005 and eps = 0.1 for RZA) are a starting point: the best rho
grows with the noise and the sparsity of w° and shrinks with the number of nonzero taps, since the
attractor biases those by about rho / sigma_u^2 (ZA) each.

Static networks only: the attractor pulls each coordinate of w towards 0, which on a mobile
network is a position in the plane (a 2-D target location has no sparsity to exploit).
"""

from __future__ import annotations

import numpy as np

from ..core.constraints import Real, param
from .orders import Estimates, order

_RHO_DOC = "rho, the zero attractor's strength: psi_k -= mu_k rho df(w_{k,i-1})"


def _column(value):
    """A declared parameter as a scalar or a (B, 1, 1) column (per-row values come as (B, 1))."""
    return np.reshape(value, (-1, 1, 1)) if np.ndim(value) else value


@order("za", combines_psi=True, kinds=("static",), rho=param(0.01, Real(0), _RHO_DOC, row=True, units="1"))
def za(x, op, *, rho):
    """Zero-attracting ATC (Liu, Li & Zhang 2012; Di Lorenzo & Sayed 2013, f = ||w||_1):

    psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k) - mu_k rho sign(w_k),   w_k <- sum_l a_lk psi_l

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, None), (B, N, M).
    op : Operators
        This iteration's adapt and combine operators.
    rho : float or numpy.ndarray
        rho >= 0 (one value, or (B, 1) per row).

    Returns
    -------
    Estimates
        (w_{k,i}, None).
    """
    psi = op.adapt(x)
    return op.combine(Estimates(psi.w - _column(rho) * op.mu[..., None] * np.sign(x.w), psi.vg))


@order("rza", combines_psi=True, kinds=("static",), rho=param(0.005, Real(0), _RHO_DOC, row=True, units="1"),
       eps=param(0.1, Real(0, lo_open=True), "eps, the reweighting of RZA: df(w)_m = sign(w_m) / (eps + |w_m|)", row=True,
                 units="1"))
def rza(x, op, *, rho, eps):
    """Reweighted zero-attracting ATC (Di Lorenzo & Sayed 2013, ``f = sum_m log(1 + |w_m| / eps)``)::

        psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k) - mu_k rho sign(w_k) / (eps + |w_k|),   w_k <- sum_l a_lk psi_l

    (element-wise), which attracts the small coefficients strongly and leaves the large ones nearly alone.

    Parameters
    ----------
    x : Estimates
        (w_{k,i-1}, None), (B, N, M).
    op : Operators
        This iteration's adapt and combine operators.
    rho : float or numpy.ndarray
        rho >= 0 (one value, or (B, 1) per row).
    eps : float or numpy.ndarray
        eps > 0 (one value, or (B, 1) per row).

    Returns
    -------
    Estimates
        (w_{k,i}, None).
    """
    psi = op.adapt(x)
    attract = np.sign(x.w) / (_column(eps) + np.abs(x.w))
    return op.combine(Estimates(psi.w - _column(rho) * op.mu[..., None] * attract, psi.vg))
