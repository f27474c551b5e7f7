"""Measurement models (model.md 1.1, E3, E9; section 2.2 step 1).

A model turns positions x_{k,i} and a block of standard normals z (R, N, M) into an
:class:`Observation`, gives the a-priori error e_k(i)^2 at the node's own data, and names the adapt
rule that uses its data. Both models draw exactly M standard normals per node per iteration, so two
configs that differ only in sigma_theta (or the model) see the same noise stream.

- ``range`` (the seed; compiled in :func:`diffswarm.network.kernels.range_observe`):
  r_k = w° - x_k, rho_k = ||r_k||, u_k = r_k^T / rho_k (angle noise
  sigma_theta on the azimuth [and elevation]), d^n_k = rho_k + sqrt(kappa) rho_k z_0,
  d_k = d^n_k + u_k x_k = u_k w° + n_k.  sigma^2_k(i) = kappa rho_k^2.
- ``position`` (Tu & Sayed 2011): q_k = w° + eta_k, eta_k ~ N(0, kappa rho_k^2 I_M).
  sigma^2_k(i) = Tr C_k = M kappa rho_k^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .diffusion import adapt_identity, adapt_lms
from . import kernels
from .vec import dot, norm, rows, sq_norm


@dataclass(frozen=True)
class Observation:
    dn: np.ndarray  # (R, N) measured range (used by far_test = "range")
    sig2_true: np.ndarray  # (R, N) true noise variance sigma^2_k(i)
    u: np.ndarray | None = None  # (R, N, M) row regressors (range model)
    d: np.ndarray | None = None  # (R, N) shifted ranges d_k(i) (range model)
    q: np.ndarray | None = None  # (R, N, M) noisy target positions (position model)


class RangeDirection:
    """The seed's u-form: d_k(i) = u_{k,i} w° + n_k(i)."""

    name = "range"

    @staticmethod
    def data_scalars(M: int) -> int:
        return 1 + M  # d_l and u_l

    @staticmethod
    def observe(x, w_o, z, kappa, sigma_theta, eps) -> Observation:
        R, N, M = x.shape
        u, d, dn, rho = kernels.range_observe(rows(x), np.asarray(w_o, float), rows(z), np.sqrt(kappa), sigma_theta, eps)
        rho = rho.reshape(R, N)
        return Observation(dn=dn.reshape(R, N), sig2_true=kappa * rho * rho, u=u.reshape(R, N, M), d=d.reshape(R, N))

    @staticmethod
    def error2(obs: Observation, w):
        """e_k(i)^2 = (d_k(i) - u_{k,i} w_{k,i-1})^2   (model.md E3)."""
        e = obs.d - dot(obs.u, w)
        return e * e

    @staticmethod
    def adapt(w, obs, table, c_self, c_nbr, mu):
        return adapt_lms(w, obs.u, obs.d, table, c_self, c_nbr, mu)


class NoisyPosition:
    """Tu & Sayed's q-form: q_{k,i} = x_{k,i} + d_k(i) u_{k,i}^T = w° + eta_{k,i}."""

    name = "position"

    @staticmethod
    def data_scalars(M: int) -> int:
        return M  # q_l

    @staticmethod
    def observe(x, w_o, z, kappa, sigma_theta, eps) -> Observation:
        r = w_o - x
        rho = norm(r)
        q = w_o + (np.sqrt(kappa) * rho)[..., None] * z
        dq = q - x
        M = x.shape[-1]
        return Observation(dn=norm(dq), sig2_true=M * kappa * rho * rho, q=q)

    @staticmethod
    def error2(obs: Observation, w):
        """||q_{k,i} - w_{k,i-1}||^2."""
        return sq_norm(obs.q - w)

    @staticmethod
    def adapt(w, obs, table, c_self, c_nbr, mu):
        return adapt_identity(w, obs.q, table, c_self, c_nbr, mu)


MEASUREMENT_MODELS = {m.name: m for m in (RangeDirection, NoisyPosition)}
