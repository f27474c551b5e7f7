"""Theory of imperfect and asynchronous communication on static networks (issue 20), on plain arrays.

The channel is that of the communication stage (noisy links, quantisation, asynchronous steps and
links, partial diffusion). Notation as model.md 3: w~ = w° - w, W = E[w~ w~^T] as (N, N, M, M) blocks,
A left-stochastic (column k holds node k's weights), R_l = sigma_{u,l}^2 I (Gaussian) or I/M (sphere).
Every recursion here is :class:`diffswarm.theory.ExactRecursion`'s, with the channel's terms added.

- :func:`quantisation_variance` — Delta^2/12 of a b-bit quantiser (exact with subtractive dither).
- :func:`link_noise_forcing`, :func:`data_noise_forcing` — the constant terms that noise (and
  quantisation, as additive noise) on the exchanged estimates and data add to the exact recursion.
- :func:`activation_moments` — E[A_i] and E[a_lk(i) a_nm(i)] of random link activation.
- :class:`ChannelRecursion`, :func:`channel_msd` — the exact second-moment recursion with link and
  data noise, random step activation and random link activation (atc, cta, consensus).
- :func:`regressor_noise_bias` — the biased limit of E w_k under noise on shared regressors.
- :func:`selection_moments`, :func:`partial_moments`, :class:`PartialRecursion`, :func:`partial_msd`
  — partial diffusion (Arablouei et al. 2014), random and sequential entry selection.
- :func:`channel_settings`, :func:`check_quantiser` — a scenario's [communication] section as these
  recursions take it, and where they do not describe it (an overloaded or undithered quantiser).

What is exact. With Gaussian or sphere regressors, iid over time and nodes, and noises independent
of the data: the link and data noise forcings (and quantisation as noise when it is subtractively
dithered without overload), random step activation, random link activation with C having no
off-diagonal entries (or all links active), partial diffusion with random or sequential selection;
the mean under regressor noise. Not derived: random links with data sharing (C != I), whose weights
A_i and C_i share one link draw (a ValueError says so); random links on top of partial diffusion
(:class:`PartialRecursion` takes no link activation). Not exact:
the MSD under regressor noise (u' enters the update quadratically and d' - u' w° carries the
regressor noise), and quantisation without dither (its error depends on the quantised value).
"""

# every import is private (underscored), so that the module's namespace is its API (__all__)
import copy as _copy
import math as _math
from dataclasses import dataclass as _dataclass

import numpy as _np

from .theory import ExactRecursion as _ExactRecursion
from .theory import MSDResult as _MSDResult
from .theory import UnstableError as _UnstableError
from .theory import _blocks_of, _check_arguments, _check_radius, _flat, _network, _order_recursion, _vec
from .theory import check_weights as _check_weights
from .theory import regressor_variances as _regressor_variances

__all__ = [
    "quantisation_variance", "link_noise_forcing", "data_noise_forcing", "activation_moments",
    "ChannelRecursion", "channel_msd", "RegressorBias", "regressor_noise_bias",
    "selection_moments", "partial_moments", "PartialRecursion", "partial_msd",
    "channel_settings", "check_quantiser",
]


# ----------------------------------------------------------------------------------------------
# argument checks


def _nonnegative(fn, name, value, N=None):
    """A finite value >= 0: a float, or with ``N`` a scalar or one value per node as an (N,) array."""
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise TypeError(f"{fn}: {name} must be a number, got {value!r}")
    x = _np.asarray(value, dtype=float)
    if not _np.isfinite(x).all() or (x < 0).any():
        raise ValueError(f"{fn}: {name} must be finite and >= 0, got {value!r}")
    if N is None:
        if x.ndim:
            raise ValueError(f"{fn}: {name} must be a scalar, got shape {x.shape}")
        return float(x)
    if x.ndim > 1 or (x.ndim == 1 and x.size not in (1, N)):
        raise ValueError(f"{fn}: {name} must be a scalar, one value, or one value per node ({N}), got shape {x.shape}")
    return _vec(x, N, name)


def _probability(fn, name, value, N=None):
    x = _nonnegative(fn, name, value, N)
    if _np.any(_np.asarray(x) > 1):
        raise ValueError(f"{fn}: {name} is a probability and must be in [0, 1], got {value!r}")
    return x


_KINDS = {("A^T", "A^T", "I"): "atc", ("A^T", "I", "A^T"): "cta", ("A^T", "I", "I"): "consensus"}


def _kind(fn, order, allowed=("atc", "cta", "consensus")):
    """'atc', 'cta' or 'consensus': the order's recursion read from its declaration, or ValueError."""
    rec = _order_recursion(fn, order)
    decl = (rec.X, rec.Y, rec.Z)
    kind = _KINDS.get(decl) if all(isinstance(d, str) for d in decl) and rec.network is None else None
    if kind not in allowed:
        raise ValueError(f"{fn}: the channel theory is derived for the {', '.join(allowed)} recursions; order {order!r} "
                         f"({rec.describe()}{', with a network map' if rec.network is not None else ''}) is not one of them")
    return kind


def _off(P):
    """P with its diagonal set to zero (the neighbour weights l != k)."""
    P = _np.array(P, dtype=float)
    _np.fill_diagonal(P, 0.0)
    return P


# ----------------------------------------------------------------------------------------------
# quantisation as additive noise


def quantisation_variance(bits: int, range: float = 1.0) -> float:  # noqa: A002 (the config field's name)
    """Variance of the error of the spec's b-bit uniform mid-rise quantiser, Delta^2 / 12.

        Delta = 2 range / 2^b,   sigma_q^2 = Delta^2 / 12,

    for Q(x) = clip(Delta (floor(x / Delta) + 1/2), -range + Delta/2, range - Delta/2).
    Exact for subtractive dither (Q(x + delta) - delta, delta ~ U(-Delta/2, Delta/2) known to the
    receiver) without overload (``|x| + Delta/2 <= range``): the error is then U(-Delta/2, Delta/2),
    independent of x and across scalars (Schuchman 1964), so the theory may treat it as additive
    white noise. Without dither it is an approximation (the error is a deterministic function of x,
    close to uniform only when x spreads over many steps), and overload adds clipping error.

    Parameters
    ----------
    bits : int
        b >= 0 (0: exact 64-bit floats, variance 0).
    range : float
        The quantiser's range, > 0.

    Returns
    -------
    float
        Delta^2 / 12 (0 for b = 0).
    """
    if isinstance(bits, bool) or not isinstance(bits, (int, _np.integer)) or bits < 0:
        raise ValueError(f"quantisation_variance: bits must be an integer >= 0 (0: no quantisation), got {bits!r}")
    r = _nonnegative("quantisation_variance", "range", range)
    if not r > 0:
        raise ValueError(f"quantisation_variance: range must be > 0, got {range!r}")
    if bits == 0:
        return 0.0
    delta = 2.0 * r / 2.0 ** int(bits)
    return delta * delta / 12.0


# ----------------------------------------------------------------------------------------------
# forcings


def _link_forcing_nodes(A, p_link, sigma_w2, sigma_q2):
    """(N, N) node factors F_km of the link-noise forcing F = F kron I_M with link activation p:

    F_km = delta_km sigma_w^2 sum_{l != k} E[a_lk(i)^2] + sigma_q^2 sum_{l != k, m} E[a_lk(i) a_lm(i)]
         = sigma_w^2 p diag(s) + sigma_q^2 (p^2 Ao^T Ao + p (1 - p) diag(s)),   s_k = sum_{l != k} a_lk^2."""
    Ao = _off(A)
    G = Ao.T @ Ao  # sum_{l != k, m} a_lk a_lm (Ao's zero diagonal drops l = k and l = m)
    s = _np.diag(G).copy()
    return sigma_w2 * p_link * _np.diag(s) + sigma_q2 * (p_link**2 * G + p_link * (1 - p_link) * _np.diag(s))


def _data_forcing_nodes(C, mu, su, sigma_d2, sigma_qd2):
    """(N, N) node factors of the data-noise forcing at the adapt step's output (psi, before a combine):

    F_km = mu_k mu_m sum_{l != k, m} c_lk c_lm sigma_{u,l}^2 (delta_km sigma_d^2 + sigma_qd^2)."""
    Co = _off(C)
    H = Co.T @ (su[:, None] * Co)
    return _np.outer(mu, mu) * (sigma_d2 * _np.diag(_np.diag(H)) + sigma_qd2 * H)


def link_noise_forcing(A, *, sigma_w2: float, sigma_q2: float = 0.0, order: str = "atc", M: int,
                       link_activation: float = 1.0, C=None, mu=None, sigma_u2=None,
                       regressor: str = "gaussian") -> _np.ndarray:
    """The constant term that noise on the exchanged estimates adds to the exact recursion W_i = T(W_{i-1}).

    ATC receives psi_l: w_k = a_kk psi_k + sum_{l != k} a_lk (psi_l + q_l + n_lk), so
    w~_k = sum_l a_lk psi~_l - sum_{l != k} a_lk (q_l + n_lk). The link noise n_lk ~ N(0, sigma_w^2 I)
    is independent per directed link (l, k); the quantisation error q_l (variance sigma_q^2 per
    entry) is the sender's, the same at every receiver of l. Both are zero-mean and independent of
    psi~ and of each other, so W gains F with blocks

        F_km = [delta_km sigma_w^2 sum_{l != k} a_lk^2 + sigma_q^2 sum_{l != k, l != m} a_lk a_lm] I_M:

    link noise only on the diagonal blocks, the sender's quantisation on every pair of receivers
    that l serves. With random link activation (probability p, a dropped weight moved to a_kk, a
    dropped link carrying nothing) a_lk a_lm becomes E[a_lk(i) a_lm(i)]:
    F_km = [delta_km p sigma_w^2 s_k + sigma_q^2 (p^2 (Ao^T Ao)_km + delta_km p(1 - p) s_k)] I_M,
    s_k = sum_{l != k} a_lk^2, Ao = A off its diagonal.

    Consensus receives w_{l,i-1} and adds the same F after its update: W_i = T(W_{i-1}) + F.
    CTA receives w_{l,i-1} before its adapt step, so the noise goes through the bracket:
    W_i = bracket(A^T W_{i-1} A + F) and the constant it adds is the bracket's linear part of F,

        F - M Rbar F - F Rbar M + M E[R_i F R_i] M      (needs ``C``, ``mu``, ``sigma_u2``).

    Parameters
    ----------
    A : (N, N) array_like
        Combination matrix, left-stochastic.
    sigma_w2 : float
        Link-noise variance sigma_w^2 per entry (noise_w).
    sigma_q2 : float
        Quantisation-error variance per entry (:func:`quantisation_variance`; 0 without quantisation).
    order : {"atc", "cta", "consensus"}
        The update order.
    M : int
        Number of taps.
    link_activation : float
        Probability p that a directed link is active (1: always).
    C : (N, N) array_like, optional
        Data-sharing matrix (CTA only).
    mu, sigma_u2 : float or array_like, optional
        Step sizes and regressor variances (CTA only).
    regressor : {"gaussian", "sphere"}
        The regressors (CTA only).

    Returns
    -------
    (N, N, M, M) ndarray
        The constant added to T, as blocks.
    """
    fn = "link_noise_forcing"
    _check_arguments(fn, dict(A=A, M=M, order=order))
    kind = _kind(fn, order)
    sw = _nonnegative(fn, "sigma_w2", sigma_w2)
    sq = _nonnegative(fn, "sigma_q2", sigma_q2)
    p = _probability(fn, "link_activation", link_activation)
    A = _np.asarray(A, float)
    F = _link_forcing_nodes(A, p, sw, sq)[:, :, None, None] * _np.eye(M)
    if kind != "cta":
        return F
    if C is None or mu is None or sigma_u2 is None:
        raise ValueError(f"{fn}: under CTA the link noise goes through the adapt step; give C, mu and sigma_u2")
    rec = ChannelRecursion(A, C, mu, 0.0, sigma_u2, M, regressor, order)
    return rec._bracket(F) - rec._bracket(_np.zeros_like(F))


def data_noise_forcing(A, C, mu, *, sigma_u2, sigma_d2: float, sigma_qd2: float = 0.0, M: int, order: str = "atc",
                       regressor: str = "gaussian") -> _np.ndarray:
    """The constant term that noise on the shared data d_l adds to the exact recursion.

    The adapt step uses d'_lk = d_l + q^d_l + n^d_lk for l != k: n^d_lk (variance sigma_d^2) is
    per link, independent per receiver; q^d_l (variance sigma_qd^2) is the sender's quantisation
    error, the same at all its receivers. psi~_k gains -mu_k sum_{l != k} c_lk u_l^T (q^d_l + n^d_lk),
    zero-mean and uncorrelated with the rest (E[u_l^T u_n] = delta_ln R_l), so E[psi~ psi~^T] gains

        F^d_km = mu_k mu_m sum_{l != k, l != m} c_lk c_lm sigma_{u,l}^2 (delta_km sigma_d^2 + sigma_qd^2) I_M:

    the link noise only where k = m, the sender's error for every pair of receivers. ATC combines
    psi afterwards, so T gains A^T F^d A (blocks sum_{l,n} a_lk a_nm F^d_ln); CTA and consensus gain
    F^d itself. (With bits > 0 the spec also quantises the shared regressors u_l: that error is
    regressor noise, :func:`regressor_noise_bias`, and is not in this term.)

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination (left-stochastic) and data-sharing (nonnegative) matrices.
    mu, sigma_u2 : float or array_like
        Step sizes and regressor variances (a scalar, one value or one per node; sphere: ignored, 1/M).
    sigma_d2 : float
        Link-noise variance on a received datum (noise_d).
    sigma_qd2 : float
        Quantisation-error variance of a sent datum (0 without quantisation).
    M : int
        Number of taps.
    order : {"atc", "cta", "consensus"}
        The update order.
    regressor : {"gaussian", "sphere"}
        The regressors.

    Returns
    -------
    (N, N, M, M) ndarray
        The constant added to T, as blocks.
    """
    fn = "data_noise_forcing"
    _check_arguments(fn, dict(A=A, C=C, mu=mu, sigma_u2=sigma_u2, M=M, order=order, regressor=regressor))
    kind = _kind(fn, order)
    sd = _nonnegative(fn, "sigma_d2", sigma_d2)
    sqd = _nonnegative(fn, "sigma_qd2", sigma_qd2)
    A, C = _np.asarray(A, float), _np.asarray(C, float)
    N = A.shape[0]
    su = _regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
    F = _data_forcing_nodes(C, _vec(mu, N, "mu"), su, sd, sqd)
    if kind == "atc":
        F = A.T @ F @ A
    return F[:, :, None, None] * _np.eye(M)


# ----------------------------------------------------------------------------------------------
# random link activation


def activation_moments(A, p_link: float):
    """First and second moments of the combination weights under random link activation.

    Every directed link l -> k (l != k) is active with probability p, e_lk ~ Bernoulli(p) iid; an
    inactive link's weight moves to the self weight: a_lk(i) = a_lk e_lk (l != k),
    a_kk(i) = a_kk + sum_{l != k} a_lk (1 - e_lk). Each a_lk(i) is affine in the e's,
    a_lk(i) = E a_lk(i) + sum_{j != k} D^k_lj (e_jk - p) with D^k_lj = a_jk (delta_lj - delta_lk), and
    links into different nodes are independent, so::

        E a_lk(i) = p a_lk (l != k),   E a_kk(i) = 1 - p (1 - a_kk),
        K[l, k, n, m] = E[a_lk(i) a_nm(i)] = E a_lk E a_nm
                        + delta_km p (1 - p) sum_{j != k} a_jk^2 (delta_lj - delta_lk)(delta_nj - delta_nk).

    Parameters
    ----------
    A : (N, N) array_like
        Combination matrix, left-stochastic.
    p_link : float
        Activation probability p in [0, 1].

    Returns
    -------
    EA : (N, N) ndarray
        E[A_i], left-stochastic.
    K : (N, N, N, N) ndarray
        K[l, k, n, m] = E[a_lk(i) a_nm(i)].
    """
    fn = "activation_moments"
    _check_weights(fn, A)
    p = _probability(fn, "p_link", p_link)
    A = _np.asarray(A, float)
    N = A.shape[0]
    EA = _expected_weights(A, p)
    v = _off(A) ** 2  # v[j, k] = a_jk^2, j != k
    s = v.sum(axis=0)
    I = _np.eye(N)
    # cov[k, l, n] = sum_{j != k} v_jk (delta_lj - delta_lk)(delta_nj - delta_nk)
    cov = (_np.einsum("lk,ln->kln", v, I) - _np.einsum("lk,nk->kln", v, I) - _np.einsum("nk,lk->kln", v, I)
           + s[:, None, None] * _np.einsum("lk,nk->kln", I, I))
    K = _np.einsum("lk,nm->lknm", EA, EA)
    K[:, _np.arange(N), :, _np.arange(N)] += p * (1 - p) * cov  # advanced indices first: (k, l, n)
    return EA, K


def _expected_weights(A, rho):
    """E of the weights when every neighbour weight is kept with probability rho and moved to a_kk otherwise."""
    if rho == 1:
        return _np.array(A, dtype=float)
    EA = rho * _off(A)
    _np.fill_diagonal(EA, 1.0 - rho * (1.0 - _np.diag(A)))
    return EA


def _spread(Ao, V, diagonal=False):
    """sum_{j != k, m} a_jk a_jm (V_jj - V_jm - V_kj + V_km) on blocks (k, m): the contraction
    sum_{l,n} sum_j D^k_lj D^m_nj V_ln with D^k_lj = a_jk (delta_lj - delta_lk) (Ao: A off its diagonal).
    With ``diagonal`` only the blocks k = m, as (N, M, M)."""
    N = Ao.shape[0]
    idx = _np.arange(N)
    Vd = V[idx, idx]  # V_jj
    if diagonal:
        v = Ao**2
        return (_np.einsum("jk,jab->kab", v, Vd) - _np.einsum("jk,jkab->kab", v, V) - _np.einsum("jk,kjab->kab", v, V)
                + v.sum(axis=0)[:, None, None] * Vd)
    return (_np.einsum("jk,jm,jab->kmab", Ao, Ao, Vd) - _np.einsum("jk,jm,jmab->kmab", Ao, Ao, V)
            - _np.einsum("jk,jm,kjab->kmab", Ao, Ao, V) + (Ao.T @ Ao)[:, :, None, None] * V)


# ----------------------------------------------------------------------------------------------
# the exact recursion with the channel


class ChannelRecursion(_ExactRecursion):
    """The exact second-moment recursion of tier 3 with the communication channel of issue 20:
    noisy and quantised exchanges, random step activation and random link activation.

    Per iteration (ATC written out), b_k ~ Bernoulli(p_k) (step activation, mu_k(i) = mu_k b_k) and
    A_i the randomly activated combination matrix (:func:`activation_moments`), all independent of
    the data and of each other:

        psi~_k = (I - mu_k b_k R_{k,i}) w~_k - mu_k b_k s_k - mu_k b_k sum_{l != k} c_lk u_l^T (q^d_l + n^d_lk),
        w~_k,i = sum_l a_lk(i) psi~_l - sum_{l != k} a_lk(i) (q_l + n_lk).

    With E[b_k] = p_k, E[b_k b_m] = p_k p_m + delta_km p_k (1 - p_k) =: beta_km, the adapt step's
    second moment is the bracket

        bracket(V)_km = V_km - (p_k mu_k r_k + p_m mu_m r_m) V_km + beta_km mu_k mu_m E[R_i V R_i]_km
                        + beta_km (mu_k mu_m G_km + F^d_km),

    (F^d of :func:`data_noise_forcing` before the combine), and the combine's is
    combine(V)_km = sum_{l,n} E[a_lk(i) a_nm(i)] V_ln, so that

        atc:        W_i = combine(bracket(W_{i-1})) + F
        cta:        W_i = bracket(combine(W_{i-1}) + F)
        consensus:  W_i = combine(W) - E[A_i]^T W D - D W E[A_i] + beta o (mu mu^T o E[R W R] + noise) + F,

    D = diag(p_k mu_k r_k) kron I_M, F the link forcing of :func:`link_noise_forcing` (before the
    bracket). The mean is E w~_i = E[A_i]^T (I - D) E w~_{i-1} (atc) and likewise. Exact for iid
    Gaussian or sphere regressors with the noises independent of the data (quantisation: dithered
    without overload). Random links with data sharing (C off-diagonal nonzero) are not derived
    (A_i and C_i share one link draw): ValueError. Everything off gives ExactRecursion's T.

    Parameters
    ----------
    A, C, mu, sigma_v2, sigma_u2, M, regressor, Q
        As in :class:`diffswarm.theory.ExactRecursion`.
    order : {"atc", "cta", "consensus"}
        The update order.
    noise_w : float
        Link-noise variance on a received estimate entry (sigma_w^2).
    noise_d : float
        Link-noise variance on a received datum (sigma_d^2).
    sigma_q2 : float
        Quantisation-error variance of a sent estimate entry (:func:`quantisation_variance`).
    sigma_qd2 : float, optional
        Quantisation-error variance of a sent datum (default: ``sigma_q2``, one quantiser for all).
    step_activation : float or array_like
        Probability p_k that node k adapts in an iteration (a scalar or one per node).
    link_activation : float
        Probability that a directed link is active in an iteration.
    """

    def __init__(self, A, C, mu, sigma_v2, sigma_u2=1.0, M: int = 2, regressor: str = "gaussian", order: str = "atc",
                 *, Q=None, noise_w: float = 0.0, noise_d: float = 0.0, sigma_q2: float = 0.0, sigma_qd2=None,
                 step_activation=1.0, link_activation: float = 1.0):
        fn = type(self).__name__
        super().__init__(A, C, mu, sigma_v2, sigma_u2, M, regressor, order, Q=Q)
        self.kind = _kind(fn, order)
        N = self.N
        self.noise_w = _nonnegative(fn, "noise_w", noise_w)
        self.noise_d = _nonnegative(fn, "noise_d", noise_d)
        self.sigma_q2 = _nonnegative(fn, "sigma_q2", sigma_q2)
        self.sigma_qd2 = self.sigma_q2 if sigma_qd2 is None else _nonnegative(fn, "sigma_qd2", sigma_qd2)
        self.p_step = _probability(fn, "step_activation", step_activation, N)
        self.p_link = _probability(fn, "link_activation", link_activation)
        if self.p_link < 1 and _off(self.C).any():
            raise ValueError(f"{fn}: random link activation (link_activation = {self.p_link:g}) with data sharing "
                             "(C with off-diagonal weights) is not derived: A_i and C_i share one link draw, so the "
                             "recursion needs their joint moments; use C = I or link_activation = 1")
        self._Ao = _off(self.A)
        self.EA = self.A if self.p_link == 1 else _expected_weights(self.A, self.p_link)
        # the adapt step: linear terms with E[mu_k b_k], quadratic ones with E[mu_k b_k mu_m b_m]
        p = self.p_step
        asyn = bool((p < 1).any())
        self.beta = _np.outer(p, p) + _np.diag(p * (1 - p))
        self.mu_mean = p * self.mu if asyn else self.mu
        self.mu2 = _np.outer(self.mu, self.mu) * self.beta if asyn else self.mu[:, None] * self.mu[None, :]
        Fd = None
        if (self.noise_d > 0 or self.sigma_qd2 > 0) and _off(self.C).any():
            Fd = _data_forcing_nodes(self.C, self.mu, self.su, self.noise_d, self.sigma_qd2)
        adapt = self.noise
        if asyn:
            adapt = self.beta[:, :, None, None] * adapt
        if Fd is not None:
            adapt = adapt + ((self.beta if asyn else 1.0) * Fd)[:, :, None, None] * _np.eye(M)
        self.adapt_noise = adapt
        self.forcing = self._link_forcing()

    def _link_forcing(self):
        """The link forcing F (N, N, M, M) of the exchanged estimates, or None when there is none."""
        if self.noise_w == 0 and self.sigma_q2 == 0:
            return None
        return _link_forcing_nodes(self.A, self.p_link, self.noise_w, self.sigma_q2)[:, :, None, None] * _np.eye(self.M)

    def combine(self, V):
        """E[A_i^T V A_i] on blocks: sum_{l,n} E[a_lk(i) a_nm(i)] V_ln (:func:`activation_moments`).

        Parameters
        ----------
        V : (N, N, M, M) ndarray
            A second moment (of psi~ under ATC, of w~ under CTA) as blocks.

        Returns
        -------
        (N, N, M, M) ndarray
            E[A_i]^T V E[A_i] plus, on the diagonal blocks, p(1 - p) sum_{j != k} a_jk^2 (V_jj - V_jk - V_kj + V_kk).
        """
        if self.p_link == 1:
            return self._sandwich(self._t[0], self._t[0], V)
        out = self._sandwich(self.EA, self.EA, V)
        idx = _np.arange(self.N)
        out[idx, idx] += self.p_link * (1 - self.p_link) * _spread(self._Ao, V, diagonal=True)
        return out

    def combine_mean(self, m):
        """E[A_i]^T m on rows (N, M): the combine's mean.

        Parameters
        ----------
        m : (N, M) ndarray
            A mean error, one row per node.

        Returns
        -------
        (N, M) ndarray
            sum_l E[a_lk(i)] m_l for each k.
        """
        return self.EA.T @ m

    def _bracket(self, X):
        mr = self.mu_mean * self.r
        return (X - (mr[:, None] + mr[None, :])[:, :, None, None] * X
                + self.mu2[:, :, None, None] * self.expected_RXR(X) + self.adapt_noise)

    def _affine(self, W):
        F = self.forcing
        if self.kind == "atc":
            out = self.combine(self._bracket(W))
            return out if F is None else out + F
        if self.kind == "cta":
            return self._bracket(self.combine(W) if F is None else self.combine(W) + F)
        D = _np.diag(self.mu_mean * self.r)
        EA = self._t[0] if self.p_link == 1 else self.EA
        cross = self._sandwich(D, EA, W) + self._sandwich(EA, D, W)
        inner = self.mu2[:, :, None, None] * self.expected_RXR(W) + self.adapt_noise
        out = self.combine(W) - cross + inner
        return out if F is None else out + F

    def mean_step(self, m):
        """E w~_i from E w~_{i-1} (rows = nodes, (N, M)); the noises are zero-mean and leave it alone.

        atc: E[A_i]^T (I - D) m, cta: (I - D) E[A_i]^T m, consensus: E[A_i]^T m - D m, D = diag(p_k mu_k r_k).

        Parameters
        ----------
        m : (N, M) ndarray
            E w~_{i-1}, one row per node.

        Returns
        -------
        (N, M) ndarray
            E w~_i.
        """
        f = (self.mu_mean * self.r)[:, None]
        if self.kind == "atc":
            return self.combine_mean((1 - f) * m)
        if self.kind == "cta":
            return (1 - f) * self.combine_mean(m)
        return self.combine_mean(m) - f * m


def _transient(maps, W, N, iterations):
    """The network MSD Tr W_i / N for i < iterations, W_i = maps[i % P](W_{i-1})."""
    out = _np.empty(iterations)
    idx = _np.arange(N)
    P = len(maps)
    for i in range(iterations):
        W = maps[i % P](W)
        out[i] = _np.trace(W[idx, idx], axis1=1, axis2=2).mean()
    return out


def _per_node(W):
    idx = _np.arange(W.shape[0])
    return _np.trace(W[idx, idx], axis1=1, axis2=2)


def channel_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", order: str = "atc",
                iterations: int | None = None, w_o=None, Q=None, noise_w: float = 0.0, noise_d: float = 0.0,
                sigma_q2: float = 0.0, sigma_qd2=None, step_activation=1.0, link_activation: float = 1.0) -> _MSDResult:
    """The exact network MSD with the communication channel: steady state W = T(W) and transient
    W_i = T(W_{i-1}) from W_{-1} = (1 1^T) kron w° w°^T (w_{k,-1} = 0) of :class:`ChannelRecursion`,
    with the same stability check as :func:`diffswarm.theory.exact_msd` (UnstableError when the
    mean-square operator's spectral radius is >= 1). With every channel term off it is exact_msd.

    Exact for iid Gaussian or sphere regressors with: link noise (``noise_w``) and data noise
    (``noise_d``); quantisation as additive noise (``sigma_q2``, ``sigma_qd2``) when dithered without
    overload (an approximation without dither); random step activation; random link activation with
    C = I (or without data sharing). Random links with C != I raise ValueError (not derived). With
    bits > 0 and C != I the shared regressors are quantised too, which this recursion leaves out
    (:func:`regressor_noise_bias`): then it is an approximation.

    Parameters
    ----------
    A, C, mu, sigma_u2, sigma_v2, M, regressor, order, Q
        As in :func:`diffswarm.theory.exact_msd` (order: "atc", "cta" or "consensus").
    iterations : int, optional
        Length of the transient (needs ``w_o``).
    w_o : (M,) array_like, optional
        The true w°.
    noise_w, noise_d, sigma_q2, sigma_qd2, step_activation, link_activation
        The channel, as in :class:`ChannelRecursion`.

    Returns
    -------
    MSDResult
        Steady state (network, per node) and, when asked, the transient.
    """
    rec = ChannelRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, order, Q=Q, noise_w=noise_w, noise_d=noise_d,
                           sigma_q2=sigma_q2, sigma_qd2=sigma_qd2, step_activation=step_activation,
                           link_activation=link_activation)
    per_node = _per_node(rec.steady())
    trans = None
    if iterations is not None:
        if w_o is None:
            raise ValueError("channel_msd: the transient (iterations) needs w_o")
        trans = _transient([rec], rec.initial(w_o), rec.N, iterations)
    return _MSDResult(network=float(per_node.mean()), per_node=per_node, transient=trans)


# ----------------------------------------------------------------------------------------------
# regressor noise: the mean's bias


@_dataclass(frozen=True)
class RegressorBias:
    """The biased limit of the mean under noise on shared regressors (:func:`regressor_noise_bias`).

    Attributes
    ----------
    bias : (N, M) ndarray
        lim_i E w_{k,i} - w°, one row per node.
    msd : float
        The squared bias's part of the network MSD, ||bias||^2 / N (the MSD is at least this).
    mean : (iterations, N, M) ndarray or None
        E w_{k,i} - w° for i = 0..iterations-1 from w_{k,-1} = 0, when asked.
    """

    bias: _np.ndarray
    msd: float
    mean: _np.ndarray | None = None


def regressor_noise_bias(A, C, mu, sigma_u2, sigma_n2, M: int, w_o, *, order: str = "atc", regressor: str = "gaussian",
                         iterations: int | None = None) -> RegressorBias:
    """The mean of diffusion LMS when the neighbours' regressors arrive noisy, and its biased limit.

    Node k adapts with u'_lk = u_l + z_lk, d'_lk = d_l + e_lk for l != k (its own u_k, d_k exact),
    z_lk zero-mean with variance sigma_{n,l}^2 per entry (link noise noise_u plus the sender's
    quantisation error), independent of the data and of e. Then E[u'^T u'] = R_l + sigma_{n,l}^2 I
    and E[u'^T d'] = R_l w° (z is uncorrelated with d), and w_{k,i-1} is independent of the data at
    i, so the mean obeys exactly (R isotropic, r_k = sum_l c_lk sigma_{u,l}^2,
    z_k = sum_{l != k} c_lk sigma_{n,l}^2)

        E w~_i = (X - Y D Z) E w~_{i-1} + Y diag(mu_k z_k) (1 kron w°),   D = diag(mu_k (r_k + z_k)),

    with X, Y, Z of the order's recursion (atc: A^T, A^T, I; cta: A^T, I, A^T; consensus: A^T, I, I),
    from E w~_{-1} = 1 kron w°. It converges (rho(X - Y D Z) < 1) to
    m = (I - X + Y D Z)^{-1} Y diag(mu z) (1 kron w°) != 0: E w_k -> w° - m_k, shrunk towards 0.
    The squared bias adds ||m||^2 / N to the network MSD. This is a mean-only theory: the MSD under
    regressor noise is not exact here (u' enters the update quadratically and d' - u' w° contains
    -z w°, so the effective noise is correlated with the regressor).

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination (left-stochastic) and data-sharing (nonnegative) matrices.
    mu, sigma_u2 : float or array_like
        Step sizes and regressor variances (a scalar, one value or one per node; sphere: 1/M).
    sigma_n2 : float or array_like
        Variance per entry of the error on a received regressor, per sender (a scalar or one per node).
    M : int
        Number of taps.
    w_o : (M,) array_like
        The true w°.
    order : str
        A registered order with an isotropic recursion (atc, cta, consensus).
    regressor : {"gaussian", "sphere"}
        The regressors.
    iterations : int, optional
        Also return the mean's transient E w_{k,i} - w°.

    Returns
    -------
    RegressorBias
        The limit of E w_k - w°, ||bias||^2 / N and the optional transient; UnstableError if the
        mean recursion is unstable.
    """
    fn = "regressor_noise_bias"
    _check_arguments(fn, dict(A=A, C=C, mu=mu, sigma_u2=sigma_u2, M=M, order=order, regressor=regressor))
    if regressor not in ("gaussian", "sphere"):
        raise ValueError(f"{fn}: regressor must be 'gaussian' or 'sphere' (the q-form shares no regressors), got {regressor!r}")
    rec = _order_recursion(fn, order)
    A, C, mu = _network(rec, A, C, mu)
    N = A.shape[0]
    sn = _nonnegative(fn, "sigma_n2", sigma_n2, N)
    su = _regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
    w_o = _np.asarray(w_o, float)
    if w_o.shape != (M,):
        raise ValueError(f"{fn}: w_o must have shape ({M},), got {w_o.shape}")
    X, Y, Z = rec.matrices(A)
    r = C.T @ su
    z = _off(C).T @ sn
    B = X - Y @ _np.diag(mu * (r + z)) @ Z
    _check_radius(B, "mean")
    f = (Y @ (mu * z))[:, None] * w_o[None, :]  # Y diag(mu z) (1 kron w°), rows = nodes
    m = _np.linalg.solve(_np.eye(N) - B, f)
    mean = None
    if iterations is not None:
        mi = _np.tile(w_o, (N, 1))
        mean = _np.empty((iterations, N, M))
        for i in range(iterations):
            mi = B @ mi + f
            mean[i] = -mi
    return RegressorBias(bias=-m, msd=float((m**2).sum() / N), mean=mean)


# ----------------------------------------------------------------------------------------------
# partial diffusion (Arablouei, Werner, Huang & Dogancay 2014)


def selection_moments(M: int, L: int):
    """Moments of the indicator h of a uniformly random L-subset of the M entries.

        E h_a = L / M,   E[h_a h_b] = L / M (a = b),  L (L - 1) / (M (M - 1)) (a != b).

    Parameters
    ----------
    M : int
        Number of entries.
    L : int
        Entries selected, 1 <= L <= M.

    Returns
    -------
    Eh : (M,) ndarray
        E h.
    Ehh : (M, M) ndarray
        E[h h^T].
    """
    _check_partial("selection_moments", M, L)
    rho = L / M
    off = L * (L - 1) / (M * (M - 1)) if M > 1 else 0.0
    Ehh = _np.full((M, M), off)
    _np.fill_diagonal(Ehh, rho)
    return _np.full(M, rho), Ehh


def _check_partial(fn, M, L, selection="random"):
    for name, v in (("M", M), ("L", L)):
        if isinstance(v, bool) or not isinstance(v, (int, _np.integer)):
            raise TypeError(f"{fn}: {name} must be an integer, got {v!r}")
    if M < 1 or not 1 <= L <= M:
        raise ValueError(f"{fn}: L must be in 1..M (M = {M}), got {L}")
    if selection not in ("random", "sequential"):
        raise ValueError(f"{fn}: selection must be 'random' or 'sequential', got {selection!r}")


def _selection_cov(M, L):
    """c_ab = Cov(h_a, h_b) of a uniformly random L-subset."""
    Eh, Ehh = selection_moments(M, L)
    return Ehh - _np.outer(Eh, Eh)


def partial_moments(A, M: int, L: int):
    """Moments of partial diffusion's per-entry combination weights under random selection.

    Node l sends the entries h_l (a uniformly random L-subset, independent over nodes and
    iterations); receiver k uses its own psi_k for the others, so entry a combines with weights
    a^(a)_lk = a_lk h_l^(a) (l != k), a^(a)_kk = a_kk + sum_{l != k} a_lk (1 - h_l^(a)) (left-stochastic
    for every a; h_l is the sender's, shared by all its receivers). Affine in the h's with
    D^k_lj = a_jk (delta_lj - delta_lk) (j != k), rho = L/M and c_ab = Cov(h_a, h_b)
    (:func:`selection_moments`: rho (1 - rho) for a = b, L(L-1)/(M(M-1)) - rho^2 for a != b):

        E a^(a)_lk = rho a_lk (l != k),   E a^(a)_kk = 1 - rho (1 - a_kk),
        E[a^(a)_lk a^(b)_nm] = E a_lk E a_nm + c_ab sum_{j != k, m} a_jk a_jm (delta_lj - delta_lk)(delta_nj - delta_nm).

    Parameters
    ----------
    A : (N, N) array_like
        Combination matrix, left-stochastic.
    M : int
        Number of entries of an estimate.
    L : int
        Entries each node sends, 1 <= L <= M.

    Returns
    -------
    EA : (N, N) ndarray
        E[A^(a)_i], the same for every entry a.
    K : (N, N, N, N, M, M) ndarray
        K[l, k, n, m, a, b] = E[a^(a)_lk(i) a^(b)_nm(i)].
    """
    fn = "partial_moments"
    _check_weights(fn, A)
    _check_partial(fn, M, L)
    A = _np.asarray(A, float)
    N = A.shape[0]
    EA = _expected_weights(A, L / M)
    Ao = _off(A)
    I = _np.eye(N)
    Dl = Ao[None, :, :] * I[:, :, None] - Ao[None, :, :] * I[:, None, :]  # Dl[l, j, k] = a_jk (d_lj - d_lk)
    S = _np.einsum("ljk,njm->lknm", Dl, Dl)
    return EA, EA[:, :, None, None, None, None] * EA[None, None, :, :, None, None] + S[..., None, None] * _selection_cov(M, L)


def _sequential_selection(M, L, t):
    """h(t): the entries (t L .. t L + L - 1) mod M."""
    h = _np.zeros(M)
    h[(t * L + _np.arange(L)) % M] = 1.0
    return h


class PartialRecursion(ChannelRecursion):
    """The exact second-moment recursion of partial diffusion (Arablouei et al. 2014), ATC or CTA:

        w_k = a_kk psi_k + sum_{l != k} a_lk [H_l psi_l + (I - H_l) psi_k],   H_l = diag(h_l), L ones,

    i.e. entry a combines with the weights a^(a)_lk of :func:`partial_moments`, so on blocks

        combine(V)[k, m, a, b] = sum_{l,n} E[a^(a)_lk a^(b)_nm] V[l, n, a, b]
                               = (E A^T V E A)[k, m, a, b] + c_ab sum_{j != k,m} a_jk a_jm (V_jj - V_jm - V_kj + V_km)[a, b]

    for "random" selection (h_l uniformly random per node and iteration, independent of the data),
    and with A^(a)(t) = A (entry a sent at t) or I (not sent) for "sequential" selection
    (h(t) = entries (t L .. t L + L - 1) mod M, the same at every node: a periodic recursion of
    period M / gcd(M, L); :meth:`at` gives iteration t's map). The adapt step is ChannelRecursion's
    (step activation and data noise included); link noise and quantisation reach only the sent
    entries: F[k, m, a, a] = E h^(a) (delta_km sigma_w^2 s_k + sigma_q^2 (Ao^T Ao)_km). Exact for
    Gaussian or sphere regressors. Random link activation on top is not derived (no link_activation here).

    Parameters
    ----------
    A, C, mu, sigma_v2, sigma_u2, M, regressor, Q
        As in :class:`diffswarm.theory.ExactRecursion`.
    order : {"atc", "cta"}
        The update order.
    L : int
        Entries each node sends, 1 <= L <= M.
    selection : {"random", "sequential"}
        How the entries are chosen.
    noise_w, noise_d, sigma_q2, sigma_qd2, step_activation
        The channel, as in :class:`ChannelRecursion`.
    """

    def __init__(self, A, C, mu, sigma_v2, sigma_u2=1.0, M: int = 2, regressor: str = "gaussian", order: str = "atc",
                 *, L: int, selection: str = "random", Q=None, noise_w: float = 0.0, noise_d: float = 0.0,
                 sigma_q2: float = 0.0, sigma_qd2=None, step_activation=1.0):
        fn = type(self).__name__
        _kind(fn, order, allowed=("atc", "cta"))
        _check_partial(fn, M, L, selection)
        self.L, self.selection = int(L), selection
        self.period = M // _math.gcd(M, L) if selection == "sequential" else 1
        self._h = _sequential_selection(M, L, 0) if selection == "sequential" else None
        super().__init__(A, C, mu, sigma_v2, sigma_u2, M, regressor, order, Q=Q, noise_w=noise_w, noise_d=noise_d,
                         sigma_q2=sigma_q2, sigma_qd2=sigma_qd2, step_activation=step_activation)
        self.EA = _expected_weights(self.A, L / M)
        self._c = _selection_cov(M, L)
        self._phase()

    def _phase(self):
        """The per-entry matrices and forcing of the current selection (sequential) or of its moments (random)."""
        N, M = self.N, self.M
        h = _np.full(M, self.L / M) if self._h is None else self._h
        if self._h is not None:
            self._Aa = _np.where(self._h[:, None, None] > 0, self.A[None], _np.eye(N)[None])  # A^(a)(t)
        self.forcing = None
        if self.noise_w > 0 or self.sigma_q2 > 0:
            F = _link_forcing_nodes(self.A, 1.0, self.noise_w, self.sigma_q2)
            self.forcing = F[:, :, None, None] * _np.diag(h)

    def at(self, t: int) -> "PartialRecursion":
        """The map of iteration t: sequential selection h(t) = entries (t L .. t L + L - 1) mod M
        (random selection: the same map at every t).

        Parameters
        ----------
        t : int
            The iteration (0 is the first).

        Returns
        -------
        PartialRecursion
            A copy whose T is iteration t's.
        """
        if self._h is None:
            return self
        rec = _copy.copy(self)
        rec._h = _sequential_selection(self.M, self.L, int(t))
        rec._phase()
        return rec

    def combine(self, V):
        """E[combine's second moment] on blocks, entry by entry (see the class).

        Parameters
        ----------
        V : (N, N, M, M) ndarray
            A second moment as blocks.

        Returns
        -------
        (N, N, M, M) ndarray
            sum_{l,n} E[a^(a)_lk a^(b)_nm] V[l, n, a, b].
        """
        if self._h is not None:  # A^(a) is A (sent) or I: A^T on the sent rows' entries, then A on the columns'
            h = self._h > 0
            left = _np.where(h[None, None, :, None], _np.einsum("lk,lnab->knab", self.A, V), V)
            return _np.where(h[None, None, None, :], _np.einsum("knab,nm->kmab", left, self.A), left)
        return self._sandwich(self.EA, self.EA, V) + self._c * _spread(self._Ao, V)

    def combine_mean(self, m):
        """The combine's mean on rows (N, M): E[A]^T m (random), A^(a)(t)^T per entry (sequential).

        Parameters
        ----------
        m : (N, M) ndarray
            A mean error, one row per node.

        Returns
        -------
        (N, M) ndarray
            sum_l E[a^(a)_lk] m_l^(a).
        """
        if self._h is not None:
            return _np.einsum("alk,la->ka", self._Aa, m)
        return self.EA.T @ m

    def steady_period(self, tol: float = 1e-13, max_iter: int = 2_000_000) -> list:
        """The periodic steady state: W_t for the P = period phases, W_{t} = T_t(W_{t-1}) and
        W_{P-1} = Phi(W_{P-1}) with Phi = T_{P-1} o ... o T_0 (random selection: P = 1, :meth:`steady`).
        Small N M: (I - Phi_lin) vec W = vec Phi(0) solved directly after checking rho(Phi_lin) < 1;
        otherwise Phi iterated to relative change < tol.

        Parameters
        ----------
        tol : float
            Relative change at which the iteration stops (large N M).
        max_iter : int
            Iteration limit (periods).

        Returns
        -------
        list of (N, N, M, M) ndarray
            W after the iterations of phase 0, 1, ..., P - 1 (phase t: iterations i = t mod P).

        Raises
        ------
        UnstableError
            When the period map is not mean-square stable, or the iteration does not converge.
        """
        if self.period == 1:
            return [self.steady(tol, max_iter)]
        maps = [self.at(t) for t in range(self.period)]
        N, M = self.N, self.M
        n = N * M

        def phi(W):
            for T in maps:
                W = T(W)
            return W

        zero = _np.zeros((N, N, M, M))
        c = phi(zero)
        if n <= self._DENSE:
            cf = _flat(c)
            P = _np.empty((n * n, n * n))
            for j in range(n * n):
                e = _np.zeros(n * n)
                e[j] = 1.0
                P[:, j] = _flat(phi(_blocks_of(e, N, M))) - cf
            rad = float(_np.max(_np.abs(_np.linalg.eigvals(P))))
            if rad >= 1:
                raise _UnstableError(f"the periodic mean-square recursion is unstable: spectral radius of one period "
                                     f"{rad:.6g} >= 1; reduce the step sizes")
            W = _blocks_of(_np.linalg.solve(_np.eye(n * n) - P, cf), N, M)
        else:
            W = c
            for _ in range(max_iter):
                Wn = phi(W)
                if not _np.isfinite(Wn).all():
                    raise _UnstableError("the periodic recursion overflowed: the network is not mean-square stable")
                if _np.linalg.norm(Wn - W) <= tol * _np.linalg.norm(Wn):
                    break
                W = Wn
            else:
                raise _UnstableError("the periodic recursion did not converge")
            W = Wn
        out = []
        for T in maps:
            W = T(W)
            out.append(W)
        return out


def partial_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, L: int, selection: str = "random", regressor: str = "gaussian",
                order: str = "atc", iterations: int | None = None, w_o=None, noise_w: float = 0.0,
                sigma_q2: float = 0.0, step_activation=1.0) -> _MSDResult:
    """The exact network MSD of partial diffusion (Arablouei et al. 2014, IEEE TSP 62(2)) for iid
    Gaussian or sphere regressors (:class:`PartialRecursion`).

    "random": the time-invariant recursion with the per-entry weight moments of :func:`partial_moments`,
    steady state W = T(W). "sequential": the periodic recursion W_i = T_{i mod P}(W_{i-1}),
    P = M / gcd(M, L); its steady state is the average of the network MSD over one period of the
    periodic limit. Transient from w_{k,-1} = 0. With L = M it is :func:`diffswarm.theory.exact_msd`.

    Parameters
    ----------
    A, C, mu, sigma_u2, sigma_v2, M, regressor
        As in :func:`diffswarm.theory.exact_msd`.
    L : int
        Entries each node sends, 1 <= L <= M.
    selection : {"random", "sequential"}
        How the entries are chosen.
    order : {"atc", "cta"}
        The update order.
    iterations : int, optional
        Length of the transient (needs ``w_o``).
    w_o : (M,) array_like, optional
        The true w°.
    noise_w, sigma_q2, step_activation
        Link noise and quantisation of the sent entries, step activation (:class:`ChannelRecursion`).

    Returns
    -------
    MSDResult
        Steady state (network, per node: the period averages) and, when asked, the transient.
    """
    rec = PartialRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, order, L=L, selection=selection,
                           noise_w=noise_w, sigma_q2=sigma_q2, step_activation=step_activation)
    per_node = _np.mean([_per_node(W) for W in rec.steady_period()], axis=0)
    trans = None
    if iterations is not None:
        if w_o is None:
            raise ValueError("partial_msd: the transient (iterations) needs w_o")
        trans = _transient([rec.at(t) for t in range(rec.period)], rec.initial(w_o), rec.N, iterations)
    return _MSDResult(network=float(per_node.mean()), per_node=per_node, transient=trans)


# ----------------------------------------------------------------------------------------------
# a scenario's channel as these recursions take it (static_theory and the orders' own theories)

def channel_settings(cfg, alg, C=None) -> tuple:
    """The channel as :func:`diffswarm.channel_theory.channel_msd` takes it, whether that is exact,
    and what an approximation assumes.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    alg : Algorithm
        The algorithm.
    C : numpy.ndarray, optional
        The C the algorithm runs with (a caller's C may share data whatever diffusion.share_data
        says); None: from ``diffusion.share_data``.

    Returns
    -------
    tuple
        ``(keywords, exact, note)``.

    Raises
    ------
    ValueError
        Where the theory does not describe the channel: noise or quantisation on shared regressors.
    """
    com = cfg.communication
    q2 = quantisation_variance(com.bits, com.range) if com.bits > 0 else 0.0
    if C is None:
        shares = alg.cooperative and cfg.diffusion.share_data
    else:
        C = _np.asarray(C, float)
        shares = alg.cooperative and bool((C - _np.diag(_np.diag(C)) != 0).any())
    if shares and (com.noise_u > 0 or (com.bits > 0 and "u" in com.quantise)):
        raise ValueError("noise or quantisation on the shared regressors biases the estimate: only its mean is derived "
                         "(diffswarm.channel_theory.regressor_noise_bias)")
    kw = {"noise_w": com.noise_w if alg.cooperative else 0.0, "noise_d": com.noise_d if shares else 0.0,
          "sigma_q2": q2 if "w" in com.quantise and alg.cooperative else 0.0,
          "sigma_qd2": q2 if "d" in com.quantise and shares else 0.0,
          "step_activation": com.step_activation, "link_activation": com.link_activation if alg.cooperative else 1.0}
    if (kw["sigma_q2"] > 0 or kw["sigma_qd2"] > 0) and not com.dither:
        raise ValueError("without dither the quantisation error is a function of the value, not the additive noise the "
                         "theory models (measured 0.3 % off in one setting, 5 to 15 times in others), so none is reported; "
                         "communication.dither makes it exact")
    return kw, True, ""


def check_quantiser(cfg, net, kw, steady: float) -> None:
    """Refuse (ValueError) a quantiser the additive-noise model does not describe: one whose range
    the estimates (w° +- 4 x their steady spread, per entry) or the shared data (4.5 standard
    deviations) overload.

    Parameters
    ----------
    cfg : StaticConfig
        The scenario.
    net : Network
        Its resolved network.
    kw : dict
        The channel's keywords (:func:`channel_settings`).
    steady : float
        The predicted steady-state network MSD.
    """
    com = cfg.communication
    if com.bits == 0:
        return
    M = cfg.data.taps
    delta, spread = 2 * com.range / 2 ** com.bits, (max(steady, 0.0) / M) ** 0.5
    w_o = _np.abs(_np.asarray(net.w_o, float))
    if kw["sigma_q2"] > 0:
        peak = float(w_o.max()) + 4 * spread + delta / 2
        if peak > com.range:
            raise ValueError(f"the quantiser overloads: the estimates reach |w°| + 4 x their spread = {peak:.3g} > "
                             f"communication.range = {com.range:g}, where its error is no longer additive noise")
    if kw["sigma_qd2"] > 0:
        su = _np.asarray(net.sigma_u2, float) if cfg.data.regressors == "gaussian" else _np.full(net.N, 1.0 / M)
        sd = float(_np.sqrt(su.max() * (w_o ** 2).sum() + _np.max(net.sigma_v2)))  # d_l = u_l w° + v_l
        if 4.5 * sd + delta / 2 > com.range:
            raise ValueError(f"the quantiser overloads on the shared data: 4.5 standard deviations of d_l = {4.5 * sd:.3g} "
                             f"exceed communication.range = {com.range:g}")
