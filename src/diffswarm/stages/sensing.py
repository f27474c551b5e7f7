"""Measurement models (model.md 1.1, 3.0, E3, E9; section 2.2 step 1).

A model turns this iteration's target w°(i) (B, M), the positions x_{k,i} (mobile) and a block of
standard normals z into an :class:`Observation`, gives the a-priori error e_k(i)^2 at the node's own
data, and names the adapt rule that uses its data. Per-node data corruption enters as
``noise_scale`` (B, N): the factor on a node's noise this iteration (None: no corruption).

Mobile models draw exactly M standard normals per node per iteration, so two configs that differ
only in sigma_theta (or the model) see the same noise stream.

- ``range`` (the seed; compiled in :func:`range_observe`): r_k = w° - x_k, rho_k = ||r_k||,
  u_k = r_k^T / rho_k (angle noise sigma_theta on the azimuth [and elevation]),
  d^n_k = rho_k + sqrt(kappa) rho_k z_0, d_k = d^n_k + u_k x_k = u_k w° + n_k. sigma^2_k(i) = kappa rho_k^2.
- ``position`` (Tu & Sayed 2011): q_k = w° + eta_k, eta_k ~ N(0, kappa rho_k^2 I_M). sigma^2_k(i) = M kappa rho_k^2.

Static networks (model.md 3.0) use :class:`Regression`: d_k(i) = u_{k,i} w° + v_k(i) with
Gaussian (R_u = sigma_{u,k}^2 I), unit-sphere or identity (q-form) regressors, from M + 1 normals
per node and iteration (the regressor, then the noise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from ..core.batch import take_rows
from ..core.stage import writes
from ..core.vec import dot, norm, rows, sq_norm
from .diffusion import adapt_identity, adapt_lms


@dataclass(frozen=True)
class Observation:
    """One iteration's data of every node; the u-form fills ``u`` and ``d``, the q-form ``q``.

    Parameters
    ----------
    sig2_true : numpy.ndarray
        (B, N) true noise variance sigma^2_k(i).
    dn : numpy.ndarray, optional
        (B, N) measured range (used by far_test = "range").
    u : numpy.ndarray, optional
        (B, N, M) row regressors u_{k,i} (u-form).
    d : numpy.ndarray, optional
        (B, N) data d_k(i) (u-form).
    q : numpy.ndarray, optional
        (B, N, M) noisy target positions q_{k,i} (q-form).
    """

    sig2_true: np.ndarray  # (B, N) true noise variance sigma^2_k(i)
    dn: np.ndarray | None = None  # (B, N) measured range (used by far_test = "range")
    u: np.ndarray | None = None  # (B, N, M) row regressors (u-form)
    d: np.ndarray | None = None  # (B, N) data d_k(i) (u-form)
    q: np.ndarray | None = None  # (B, N, M) noisy target positions (q-form)

    def select(self, rows) -> Observation:
        """The observation of some batch rows.

        Parameters
        ----------
        rows : slice or numpy.ndarray
            Batch rows (a slice, an index or a bool array).

        Returns
        -------
        Observation
            Every field restricted to those rows (``self`` for ``slice(None)``).
        """
        if isinstance(rows, slice) and rows == slice(None):
            return self
        return Observation(*(take_rows(getattr(self, f), rows) for f in ("sig2_true", "dn", "u", "d", "q")))


class _UForm:
    """Data {d_l, u_l}: the LMS adapt step and its error."""

    @staticmethod
    def data_scalars(M: int) -> int:
        return 1 + M  # d_l and u_l

    @staticmethod
    def error2(obs: Observation, w):
        """e_k(i)^2 = (d_k(i) - u_{k,i} w_{k,i-1})^2   (model.md E3)."""
        e = obs.d - dot(obs.u, w)
        return e * e

    @staticmethod
    def adapt(w, obs, table, c_self, c_nbr, mu):
        return adapt_lms(w, obs.u, obs.d, table, c_self, c_nbr, mu)

    @staticmethod
    def mean_gradient(obs, wc, alive=None, gain=None):
        """(1/N) sum_l g_l u_l^T (d_l - u_l w_c), the centralised update's gradient, (B, 1, M); with
        ``alive``, the mean over the live nodes (``gain`` g (B, N); None: 1)."""
        e = obs.d - dot(obs.u, wc)
        return _mean_over_nodes(_gained(e[..., None] * obs.u, gain), alive)


class _QForm:
    """Data {q_l}: the identity-regressor adapt step and its error."""

    @staticmethod
    def data_scalars(M: int) -> int:
        return M  # q_l

    @staticmethod
    def error2(obs: Observation, w):
        """||q_{k,i} - w_{k,i-1}||^2."""
        return sq_norm(obs.q - w)

    @staticmethod
    def adapt(w, obs, table, c_self, c_nbr, mu):
        return adapt_identity(w, obs.q, table, c_self, c_nbr, mu)

    @staticmethod
    def mean_gradient(obs, wc, alive=None, gain=None):
        return _mean_over_nodes(_gained(obs.q - wc, gain), alive)


def _gained(terms, gain):
    return terms if gain is None else terms * gain[..., None]


def _mean_over_nodes(g, alive):
    if alive is None:
        return g.mean(axis=1, keepdims=True)
    return (g * alive[..., None]).sum(axis=1, keepdims=True) / np.maximum(alive.sum(axis=1), 1)[:, None, None]


def _scaled(z, noise_scale):
    return z if noise_scale is None else z * noise_scale[..., None]


def _corrupted(sig2, noise_scale):
    """The true variance of corrupted data: noise scaled by s has variance s^2 sigma^2."""
    return sig2 if noise_scale is None else sig2 * noise_scale * noise_scale


class RangeDirection(_UForm):
    """The seed's u-form: d_k(i) = u_{k,i} w° + n_k(i)."""

    name = "range"

    @staticmethod
    def observe(x, w_o, z, kappa, sigma_theta, eps, noise_scale=None) -> Observation:
        """kappa, sigma_theta: (B,) per row; w_o (B, M).

        rho_k = ||w° - x_k||, u_k = (w° - x_k)^T / rho_k (with angle noise), d^n_k = rho_k + sqrt(kappa) rho_k z_0,
        d_k = d^n_k + u_k x_k = u_k w° + n_k, sigma^2_k(i) = kappa rho_k^2.

        Parameters
        ----------
        x : numpy.ndarray
            (B, N, M) positions x_{k,i}.
        w_o : numpy.ndarray
            (B, M) target w°(i), or (B, N, M) each node's own target w°_k(i).
        z : numpy.ndarray
            (B, N, M) standard normals.
        kappa : numpy.ndarray
            (B,) noise factor kappa.
        sigma_theta : numpy.ndarray
            (B,) angle-noise standard deviation (radians), on the azimuth [and elevation].
        eps : float
            Distance below which a node is at the target (u = 0, d = 0).
        noise_scale : numpy.ndarray, optional
            (B, N) factor on each node's noise (None: no corruption).

        Returns
        -------
        Observation
            ``u``, ``d``, ``dn`` and ``sig2_true`` (s^2 kappa rho^2 under a noise factor s).
        """
        B, N, M = x.shape
        if w_o.ndim == 3:  # each node its own target: the kernel's rows are then the flat nodes
            u, d, dn, rho = range_observe(rows(x), rows(np.ascontiguousarray(w_o, float)), rows(_scaled(z, noise_scale)),
                                          np.repeat(np.sqrt(kappa), N), np.repeat(np.asarray(sigma_theta, float), N), eps, 1)
        else:
            u, d, dn, rho = range_observe(rows(x), np.ascontiguousarray(w_o, float), rows(_scaled(z, noise_scale)),
                                          np.sqrt(kappa), np.ascontiguousarray(sigma_theta, float), eps, N)
        rho = rho.reshape(B, N)
        return Observation(dn=dn.reshape(B, N), sig2_true=_corrupted(kappa[:, None] * rho * rho, noise_scale),
                           u=u.reshape(B, N, M), d=d.reshape(B, N))


class NoisyPosition(_QForm):
    """Tu & Sayed's q-form: q_{k,i} = x_{k,i} + d_k(i) u_{k,i}^T = w° + eta_{k,i}."""

    name = "position"

    @staticmethod
    def observe(x, w_o, z, kappa, sigma_theta, eps, noise_scale=None) -> Observation:
        """The noisy target position of every node (Tu & Sayed's q-form).

        q_{k,i} = w° + eta_{k,i}, eta_{k,i} = sqrt(kappa) rho_k z_k ~ N(0, kappa rho_k^2 I_M),
        rho_k = ||w° - x_k||, sigma^2_k(i) = M kappa rho_k^2.

        Parameters
        ----------
        x : numpy.ndarray
            (B, N, M) positions x_{k,i}.
        w_o : numpy.ndarray
            (B, M) target w°(i), or (B, N, M) each node's own target w°_k(i).
        z : numpy.ndarray
            (B, N, M) standard normals.
        kappa : numpy.ndarray
            (B,) noise factor kappa.
        sigma_theta : numpy.ndarray
            (B,) angle-noise standard deviation (radians) (unused).
        eps : float
            Distance below which a node is at the target (unused).
        noise_scale : numpy.ndarray, optional
            (B, N) factor on each node's noise (None: no corruption).

        Returns
        -------
        Observation
            ``q``, ``dn`` = ||q_k - x_k|| and ``sig2_true``.
        """
        w_o = w_o if w_o.ndim == 3 else w_o[:, None, :]
        r = w_o - x
        rho = norm(r)
        q = w_o + (np.sqrt(kappa)[:, None] * rho)[..., None] * _scaled(z, noise_scale)
        M = x.shape[-1]
        return Observation(dn=norm(q - x), sig2_true=_corrupted(M * kappa[:, None] * rho * rho, noise_scale), q=q)


MEASUREMENT_MODELS = {m.name: m for m in (RangeDirection, NoisyPosition)}


class Regression:
    """Static data (model.md 3.0) from z (B, N, M + 1): u Gaussian (scaled by sigma_u) or unit-sphere
    (normalised), d = u w° + sigma_v z_M; or, for 'identity', q = w° + sigma_v z_{0..M-1}."""

    def __init__(self, kind: str, sigma_u2: np.ndarray, sigma_v2: np.ndarray):
        """sigma_u2, sigma_v2: per node (N,) or per row and node (B, N)."""
        self.kind = kind
        self.sigma_u2, self.sigma_v2 = np.atleast_2d(sigma_u2), np.atleast_2d(sigma_v2)
        self.form = _QForm if kind == "identity" else _UForm
        self.sqrt_sv = np.sqrt(self.sigma_v2)

    def observe(self, w_o, z, noise_scale=None) -> Observation:
        """This iteration's regression data of every node.

        d_k(i) = u_{k,i} w° + v_k(i), v_k(i) = sigma_v z_M (u-form),
        or q_{k,i} = w° + sigma_v z_{0..M-1} ('identity'); with clusters w°_{C(k)} in place of w°.

        Parameters
        ----------
        w_o : numpy.ndarray
            (B, M) target w°(i), or (B, N, M) each node's own w°_{C(k)} (multitask data).
        z : numpy.ndarray
            (B, N, M + 1) standard normals: the regressor, then the noise.
        noise_scale : numpy.ndarray, optional
            (B, N) factor on each node's noise (None: no corruption).

        Returns
        -------
        Observation
            ``u`` and ``d`` (or ``q``), and ``sig2_true`` = sigma_v^2 (times s^2 under a noise factor s).
        """
        M = z.shape[-1] - 1
        sv = self.sqrt_sv if noise_scale is None else self.sqrt_sv * noise_scale
        sig2 = _corrupted(np.broadcast_to(self.sigma_v2, z.shape[:2]), noise_scale)
        if self.kind == "identity":
            return Observation(sig2_true=sig2, q=(w_o if w_o.ndim == 3 else w_o[:, None, :]) + sv[..., None] * z[..., :M])
        u = z[..., :M]
        if self.kind == "sphere":
            u = u / norm(u)[..., None]
        else:
            u = u * np.sqrt(self.sigma_u2)[..., None]
        return Observation(sig2_true=sig2, u=u, d=_regress(u, w_o) + sv * z[..., M])


def _regress(u, w_o):
    """u_{k,i} w°(i) for every row: (B, N, M) x (B, M) -> (B, N); or u_{k,i} w°_k with a per-node
    w° (B, N, M)."""
    if w_o.ndim == 3:
        return np.einsum("bkm,bkm->bk", u, w_o)
    return np.matmul(u, w_o[:, :, None])[..., 0]


@njit(parallel=True, cache=True, nogil=True)
def range_observe(x, w_o, z, sqrt_kappa, sigma_theta, eps, N):
    """The seed's measurement for every flat row b = r N + k (model.md 1.1, E9, 2.2 step 1):

    rho = ||w° - x||, u = (w° - x)^T/rho [angle noise sigma_theta z_1 (, z_2) on azimuth (, elevation)],
    d^n = rho + sqrt(kappa) rho z_0, d = d^n + u x. Nodes closer than eps to w° get u = 0, d = 0.
    w_o (B, M), sqrt_kappa and sigma_theta (B,) per batch row r. Returns u (B, M), d, dn, rho (B,).

    Parameters
    ----------
    x : numpy.ndarray
        (B, M) positions of the flat rows (B = R N here).
    w_o : numpy.ndarray
        (B, M) target w°(i) per batch row.
    z : numpy.ndarray
        (B, M) standard normals.
    sqrt_kappa : numpy.ndarray
        (B,) sqrt(kappa).
    sigma_theta : numpy.ndarray
        (B,) angle-noise standard deviation.
    eps : float
        Distance below which a node is at the target.
    N : int
        Nodes per batch row.

    Returns
    -------
    u : numpy.ndarray
        (B, M) regressors u_k.
    d : numpy.ndarray
        (B,) data d_k.
    dn : numpy.ndarray
        (B,) measured ranges d^n_k.
    rho : numpy.ndarray
        (B,) true ranges rho_k.
    """
    B, M = x.shape
    u = np.empty((B, M))
    d = np.empty(B)
    dn = np.empty(B)
    rho = np.empty(B)
    for b in prange(B):
        r = b // N
        s = 0.0
        for m in range(M):
            rm = w_o[r, m] - x[b, m]
            s += rm * rm
        rr = np.sqrt(s)
        rho[b] = rr
        dn[b] = rr + sqrt_kappa[r] * rr * z[b, 0]
        if rr < eps:
            for m in range(M):
                u[b, m] = 0.0
            d[b] = 0.0
            continue
        for m in range(M):
            u[b, m] = (w_o[r, m] - x[b, m]) / rr
        st = sigma_theta[r]
        if st > 0:
            th = np.arctan2(u[b, 1], u[b, 0]) + st * z[b, 1]
            if M == 2:
                u[b, 0] = np.cos(th)
                u[b, 1] = np.sin(th)
            else:
                ph = np.arcsin(min(1.0, max(-1.0, u[b, 2]))) + st * z[b, 2]
                u[b, 0] = np.cos(th) * np.cos(ph)
                u[b, 1] = np.sin(th) * np.cos(ph)
                u[b, 2] = np.sin(ph)
        acc = dn[b]
        for m in range(M):
            acc += u[b, m] * x[b, m]
        d[b] = acc
    return u, d, dn, rho


# ----------------------------------------------------------------------------------------------
# stages


@writes('obs')
def sense(x, w_o, w_o_k, z, faults, *, model, kappa, sigma_theta, eps):
    """Step 1 (mobile): the observation of every node at x_{k,i} of the target w°(i) (of its own
    target w°_k(i) when the scenario has several).

    Parameters
    ----------
    x : numpy.ndarray
        (B, N, M) positions x_{k,i}.
    w_o : numpy.ndarray
        (B, M) target w°(i).
    w_o_k : numpy.ndarray or None
        (B, N, M) each node's own target (several targets); None: every node measures ``w_o``.
    z : numpy.ndarray
        (B, N, M) standard normals.
    faults : Availability
        The iteration's failures (``noise_scale``).
    model : type
        :class:`RangeDirection` or :class:`NoisyPosition`.
    kappa, sigma_theta : numpy.ndarray
        (B,) noise factor and angle noise.
    eps : float
        Distance below which a node is at the target.

    Returns
    -------
    dict
        ``obs``: the :class:`Observation`.
    """
    return {"obs": model.observe(x, w_o if w_o_k is None else w_o_k, z, kappa, sigma_theta, eps, faults.noise_scale)}


@writes('obs')
def measure(w_o, w_o_k, z, faults, *, data: Regression):
    """Step 1 (static): this iteration's regression data.

    d_k(i) = u_{k,i} w° + v_k(i) (see :meth:`Regression.observe`), or u_{k,i} w°_{C(k)} + v_k(i)
    with clusters.

    Parameters
    ----------
    w_o : numpy.ndarray
        (B, M) target w°(i).
    w_o_k : numpy.ndarray or None
        (B, N, M) each node's own w°_{C(k)} (multitask data); None: every node measures w°.
    z : numpy.ndarray
        (B, N, M + 1) standard normals.
    faults : Availability
        The iteration's failures (``noise_scale``).
    data : Regression
        The data model.

    Returns
    -------
    dict
        ``obs``: the :class:`Observation`.
    """
    return {"obs": data.observe(w_o if w_o_k is None else w_o_k, z, faults.noise_scale)}


@writes('e2')
def a_priori_error(obs, w, *, form):
    """Step 2: e_k(i)^2 at the node's own data and w_{k,i-1} (model.md E3).

    e_k(i)^2 = (d_k(i) - u_{k,i} w_{k,i-1})^2 (u-form) or ||q_{k,i} - w_{k,i-1}||^2 (q-form).

    Parameters
    ----------
    obs : Observation
        This iteration's data.
    w : numpy.ndarray
        (B, N, M) estimates w_{k,i-1}.
    form : type
        The data form (u-form or q-form) giving the error.

    Returns
    -------
    dict
        ``e2``: (B, N) e_k(i)^2.
    """
    return {"e2": form.error2(obs, w)}


@writes('sig2', 'rank_var')
def noise_variance(i, e2, sig2, obs, faults, *, eta, oracle):
    """Step 3 (model.md E4): sigma^2-hat_{k,i} = eta sigma^2-hat_{k,i-1} + (1 - eta) e_k(i)^2,
    with sigma^2-hat_{k,-1} := e_k(0)^2. ``rank_var`` is what the selective rule, the
    variance-based weights and the noise gradient rank nodes by: the estimate, or the true
    variance when ``oracle`` (selective.oracle_variance). A failed node senses nothing: its
    estimate stays.

    Parameters
    ----------
    i : int
        Iteration.
    e2 : numpy.ndarray
        (B, N) e_k(i)^2.
    sig2 : numpy.ndarray
        (B, N) sigma^2-hat_{k,i-1}.
    obs : Observation
        This iteration's data (its ``sig2_true``).
    faults : Availability
        The iteration's failures (``alive``).
    eta : float or numpy.ndarray
        Forgetting factor eta (scalar or (B, 1)).
    oracle : bool
        Rank by the true variance sigma^2_k(i).

    Returns
    -------
    dict
        ``sig2``: (B, N) sigma^2-hat_{k,i}; ``rank_var``: (B, N) the variance nodes are ranked by.
    """
    new = e2 if i == 0 else eta * sig2 + (1.0 - eta) * e2
    sig2 = new if faults.alive is None or i == 0 else np.where(faults.alive, new, sig2)
    return {"sig2": sig2, "rank_var": obs.sig2_true if oracle else sig2}
