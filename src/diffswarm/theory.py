"""MSD theory for diffusion LMS (model.md section 3), on plain arrays.

Conventions (model.md 3.0): data d_k(i) = u_{k,i} w° + v_k(i); LMS step w <- w + mu u^T (d - u w);
A and C are N x N with column k holding node k's weights (A left-stochastic); the error is
w~ = w° - w, stacked as col{w~_k}; network MSD = (1/N) sum_k E||w~_k||^2.

- :func:`single_node` — the exact closed forms of 3.1 (Gaussian, sphere, identity regressors).
- :func:`first_order_msd` — tier 1, the small-mu closed form of 3.3.
- :func:`lyapunov_msd` — tier 2, W = B W B^T + Q (exact for deterministic regressors and the q-form).
- :func:`exact_msd` — tier 3, the exact second-moment recursion for iid Gaussian (or sphere)
  regressors R_l = sigma_{u,l}^2 I, with its transient and steady state.
- :func:`mean_error` — the exact mean recursion (3.4); :func:`check_stability` — spectral radii.
- :func:`velocity_fixed_point` — the centre-of-gravity velocity diffusion's limit (3.5).
- Tracking: ``Q=`` on :func:`single_node`, :func:`lyapunov_msd`, :func:`exact_msd` and
  :class:`ExactRecursion` adds a random walk w°(i) = w°(i-1) + q_i, q_i ~ N(0, Q) iid, independent
  of data and noise, w°(-1) = w°; :func:`first_order_tracking_msd` is its tier 1 and
  :func:`optimal_tracking_step` the common step that minimises the steady-state tracking MSD.

Tracking recursion: the data at iteration i measure w°(i), so node k adapts on w°(i) - w_{k,i-1} =
w~_{k,i-1} + q_i, and for CTA calA^T (w~_{i-1} + 1 kron q_i) = calA^T w~_{i-1} + 1 kron q_i (A^T 1 = 1).
q_i is zero-mean and independent of w~_{i-1} and of the data at i, so for both strategies
W_i = T(W_{i-1} + (1 1^T) kron Q) with T the Q = 0 affine map, and the mean recursion is unchanged.

Strategies: "atc" (adapt then combine), "cta" (combine then adapt); non-cooperative LMS is
A = C = I, and centralised LMS is A = I, C = 11^T/N (every node runs the same average-gradient
update, so every node holds the centralised estimate).
"""

from __future__ import annotations

from dataclasses import dataclass

import functools
import inspect

import numpy as np
import scipy.linalg

from .errors import DiffswarmError


class UnstableError(DiffswarmError):
    """The error recursion is not (mean or mean-square) stable: a spectral radius is >= 1."""


# ----------------------------------------------------------------------------------------------
# 3.1 single node


@dataclass(frozen=True)
class SingleNode:
    rho: float  # MSD_i = rho MSD_{i-1} + b
    b: float
    msd: float  # steady state
    mean_factor: float  # E w~_i = mean_factor E w~_{i-1}

    def transient(self, msd_initial: float, iterations: int) -> np.ndarray:
        """MSD_i = rho^{i+1}(||w~_{-1}||^2 - MSD_inf) + MSD_inf, i = 0..iterations-1."""
        i = np.arange(iterations)
        return self.rho ** (i + 1) * (msd_initial - self.msd) + self.msd


# ----------------------------------------------------------------------------------------------
# argument checks (every public function): wrong types raise TypeError, wrong values ValueError,
# each naming the function and the argument


def _numeric(fn, name, value):
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise TypeError(f"{fn}: {name} must be a number or an array of numbers, got {value!r}")
    try:
        x = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{fn}: {name} must be a number or an array of numbers, got {type(value).__name__}") from None
    if not np.isfinite(x).all():
        raise ValueError(f"{fn}: {name} must be finite")
    return x


def _check_arguments(fn, args: dict) -> None:
    N = None
    for name in ("A", "C"):
        if name in args:
            x = _numeric(fn, name, args[name])
            if x.ndim != 2 or x.shape[0] != x.shape[1] or (N is not None and x.shape[0] != N):
                raise ValueError(f"{fn}: {name} must be an N x N matrix{f' with N = {N}' if N else ''}, got shape {x.shape}")
            N = x.shape[0]
    for name, lo, strict in (("mu", 0.0, False), ("sigma_u2", 0.0, True), ("sigma_v2", 0.0, False)):
        if name in args and args[name] is not None:
            x = _numeric(fn, name, args[name])
            if x.ndim > 1 or (x.ndim == 1 and N is not None and x.size != N):
                raise ValueError(f"{fn}: {name} must be a scalar or one value per node ({N}), got shape {x.shape}")
            if (x <= lo).any() if strict else (x < lo).any():
                raise ValueError(f"{fn}: {name} must be {'>' if strict else '>='} {lo:g}, got {x.min():g}")
            if name == "mu" and not (x > 0).any():
                raise ValueError(f"{fn}: mu must be > 0 at some node (0 marks an uninformed node), got all zeros")
    if "M" in args:
        M = args["M"]
        if isinstance(M, bool) or not isinstance(M, (int, np.integer)):
            raise TypeError(f"{fn}: M must be an integer (the number of taps), got {M!r}")
        if M < 1:
            raise ValueError(f"{fn}: M must be >= 1, got {M}")
    if "R" in args:
        R = _numeric(fn, "R", args["R"])
        if R.ndim != 3 or R.shape[1] != R.shape[2] or (N is not None and R.shape[0] != N):
            raise ValueError(f"{fn}: R must be (N, M, M) regressor covariances, got shape {R.shape}")
    if "strategy" in args and args["strategy"] not in ("atc", "cta"):
        raise ValueError(f"{fn}: strategy must be 'atc' or 'cta', got {args['strategy']!r}")
    if "regressor" in args and args["regressor"] not in ("gaussian", "sphere", "identity"):
        raise ValueError(f"{fn}: regressor must be 'gaussian', 'sphere' or 'identity', got {args['regressor']!r}")


def checked(fn):
    """Check the arguments of a theory function by name before it runs (see _check_arguments)."""
    sig = inspect.signature(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            bound = sig.bind(*args, **kwargs)
        except TypeError as exc:
            raise TypeError(f"{fn.__name__}: {exc}") from None
        bound.apply_defaults()
        _check_arguments(fn.__name__, bound.arguments)
        return fn(*args, **kwargs)

    return wrapper


@checked
def single_node(mu: float, *, M: int, sigma_u2: float, sigma_v2: float, regressor: str = "gaussian",
                Q=None) -> SingleNode:
    """Exact single-node LMS (model.md 3.1): Gaussian R = sigma_u^2 I, unit sphere R = I/M, or identity (q-form).

    For 'identity', sigma_v2 is the noise variance per coordinate (Tr C_eta = M sigma_v2).
    With a random walk ``Q`` (tracking): MSD_i = rho (MSD_{i-1} + Tr Q) + b, so the returned b is
    b + rho Tr Q and MSD_inf = (b + rho Tr Q) / (1 - rho). Exact for any Q: E[(u^T u)^2] =
    (M + 2) sigma_u^4 I (Gaussian), I/M (sphere), I (identity), so E||(I - mu u^T u) x||^2 =
    rho E||x||^2 whatever the covariance of x = w~_{i-1} + q_i.
    """
    Qw = _walk_covariance(Q, M)
    if regressor == "gaussian":
        rho = 1 - 2 * mu * sigma_u2 + mu**2 * (M + 2) * sigma_u2**2
        b = mu**2 * M * sigma_u2 * sigma_v2
        mean = 1 - mu * sigma_u2
    elif regressor == "sphere":
        rho, b, mean = 1 - mu * (2 - mu) / M, mu**2 * sigma_v2, 1 - mu / M
    elif regressor == "identity":
        rho, b, mean = (1 - mu) ** 2, mu**2 * M * sigma_v2, 1 - mu
    else:
        raise ValueError(f"unknown regressor {regressor!r}")
    if not rho < 1:
        raise UnstableError(f"single-node LMS is mean-square unstable: rho = {rho:.4g} >= 1 (mu = {mu:g})")
    if Qw is not None:
        b = b + rho * float(np.trace(Qw))  # the walk enters before the update, so it is filtered by rho
    return SingleNode(rho=rho, b=b, msd=b / (1 - rho), mean_factor=mean)


# ----------------------------------------------------------------------------------------------
# helpers


def perron_vector(A: np.ndarray) -> np.ndarray:
    """p with A p = p, 1^T p = 1 (A left-stochastic and primitive)."""
    vals, vecs = np.linalg.eig(np.asarray(A, float))
    p = np.real(vecs[:, np.argmin(np.abs(vals - 1))])
    return p / p.sum()


def _vec(x, N, name):
    x = np.asarray(x, float)
    x = np.full(N, float(x)) if x.ndim == 0 else x
    if x.shape != (N,):
        raise ValueError(f"{name} must be a scalar or have one value per node ({N}), got shape {x.shape}")
    return x


def _walk_covariance(Q, M: int) -> np.ndarray | None:
    """The random-walk covariance as a symmetric PSD M x M array, or None for no walk (None, 0, a zero matrix).

    A scalar q means Q = q I_M."""
    if Q is None:
        return None
    try:
        Q = np.asarray(Q, float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"Q must be None, a scalar or an {M} x {M} matrix: {exc}") from None
    if not np.all(np.isfinite(Q)):
        raise ValueError("Q must be finite")
    if Q.ndim == 0:
        if Q < 0:
            raise ValueError(f"the random-walk variance Q must be >= 0, got {float(Q):g}")
        return None if Q == 0 else float(Q) * np.eye(M)
    if Q.shape != (M, M):
        raise ValueError(f"Q must be a scalar or an {M} x {M} matrix (M = {M}), got shape {Q.shape}")
    scale = float(np.max(np.abs(Q)))
    if scale == 0:
        return None
    if np.max(np.abs(Q - Q.T)) > 1e-12 * scale:
        raise ValueError("Q must be symmetric")
    Q = 0.5 * (Q + Q.T)
    lam = float(np.min(np.linalg.eigvalsh(Q)))
    if lam < -1e-12 * scale:
        raise ValueError(f"Q must be positive semidefinite, its smallest eigenvalue is {lam:.4g}")
    return Q


def regressor_variances(sigma_u2, M: int, regressor: str) -> np.ndarray:
    """Per-node sigma_{u,l}^2 with R_l = sigma_{u,l}^2 I: as given (Gaussian), 1/M (unit sphere), 1 (identity)."""
    if regressor == "sphere":
        return np.full_like(sigma_u2, 1.0 / M)
    if regressor == "identity":
        return np.ones_like(sigma_u2)
    return sigma_u2


# ----------------------------------------------------------------------------------------------
# 3.3 tier 1


@checked
def first_order_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int) -> float:
    """Tier 1 (small mu): MSD ~ 1/2 Tr[(sum_l q_l R_l)^{-1} (sum_l q_l^2 sigma_l^2 R_l)], q = C diag(mu) p.

    With R_l = sigma_{u,l}^2 I: MSD ~ (M/2) sum_l q_l^2 sigma_{v,l}^2 sigma_{u,l}^2 / sum_l q_l sigma_{u,l}^2.
    """
    A = np.asarray(A, float)
    N = A.shape[0]
    mu, sv, su = _vec(mu, N, "mu"), _vec(sigma_v2, N, "sigma_v2"), _vec(sigma_u2, N, "sigma_u2")
    q = np.asarray(C, float) @ (mu * perron_vector(A))
    return 0.5 * M * np.sum(q**2 * sv * su) / np.sum(q * su)


@checked
def first_order_tracking_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, Q) -> float:
    """Tier 1 with a random walk Q (small mu, small Q; A primitive): q = C diag(mu) p as in
    :func:`first_order_msd`, and

        MSD ~ 1/2 Tr[H^{-1} (sum_l q_l^2 sigma_{v,l}^2 R_l + Q)],  H = sum_l q_l R_l
            = (M/2) sum_l q_l^2 sigma_{v,l}^2 sigma_{u,l}^2 / sum_l q_l sigma_{u,l}^2 + Tr Q / (2 sum_l q_l sigma_{u,l}^2).

    Why: near consensus the Perron centroid w~_c = sum_k p_k w~_k obeys
    w~_{c,i} ~ (I - sum_l q_l R_{l,i})(w~_{c,i-1} + q_i) - sum_l q_l u_l^T v_l, whose steady covariance
    solves H P + P H ~ G + Q to first order, and Tr P = Tr[H^{-1}(G + Q)]/2.
    Non-cooperative LMS (A = C = I, identical nodes), R = sigma_u^2 I: MSD ~ mu M sigma_v^2/2 + Tr Q/(2 mu sigma_u^2).
    For a common step (q = mu C p) MSD ~ a mu + c/mu, minimal at mu* = sqrt(Tr Q / (M sum_l (C p)_l^2
    sigma_{v,l}^2 sigma_{u,l}^2)) with MSD* = 2 sqrt(a c). (A = I is not primitive: perron_vector then
    reads node 1, as in first_order_msd.)
    """
    base = first_order_msd(A, C, mu, sigma_v2=sigma_v2, sigma_u2=sigma_u2, M=M)
    Qw = _walk_covariance(Q, M)
    if Qw is None:
        return base
    A = np.asarray(A, float)
    N = A.shape[0]
    q = np.asarray(C, float) @ (_vec(mu, N, "mu") * perron_vector(A))
    return base + 0.5 * float(np.trace(Qw)) / float(np.sum(q * _vec(sigma_u2, N, "sigma_u2")))


# ----------------------------------------------------------------------------------------------
# tier 2 and the mean recursion: block matrices


def _blocks(A, C, mu, R, sigma_v2):
    """(calA, calM, calR, calG) of model.md 3.3 tier 2 for R (N, M, M) regressor covariances."""
    A, C = np.asarray(A, float), np.asarray(C, float)
    N, M = A.shape[0], R.shape[1]
    I = np.eye(M)
    calA = np.kron(A, I)
    calM = np.kron(np.diag(mu), I)
    Rbar = np.einsum("lk,lab->kab", C, R)  # sum_l c_lk R_l
    calR = scipy.linalg.block_diag(*Rbar)
    G = np.einsum("lk,lm,l,lab->kmab", C, C, sigma_v2, R)  # sum_l c_lk c_lm sigma_l^2 R_l
    calG = G.transpose(0, 2, 1, 3).reshape(N * M, N * M)
    return calA, calM, calR, calG


@checked
def error_recursion(A, C, mu, R, *, sigma_v2, strategy: str = "atc"):
    """(B, Q) of the mean-regressor recursion W_i = B W_{i-1} B^T + Q (tier 2).

    ATC: B = calA^T (I - calM calR), Q = calA^T calM calG calM calA;  CTA: B = (I - calM calR) calA^T, Q = calM calG calM.
    """
    R = np.asarray(R, float)
    N = R.shape[0]
    calA, calM, calR, calG = _blocks(A, C, _vec(mu, N, "mu"), R, _vec(sigma_v2, N, "sigma_v2"))
    I = np.eye(calA.shape[0])
    if strategy == "atc":
        return calA.T @ (I - calM @ calR), calA.T @ calM @ calG @ calM @ calA
    if strategy == "cta":
        return (I - calM @ calR) @ calA.T, calM @ calG @ calM
    raise ValueError(f"unknown strategy {strategy!r}")


def isotropic(sigma_u2, M: int) -> np.ndarray:
    """R_l = sigma_{u,l}^2 I_M as an (N, M, M) array."""
    return np.asarray(sigma_u2, float)[:, None, None] * np.eye(M)


@dataclass(frozen=True)
class MSDResult:
    network: float  # steady-state network MSD
    per_node: np.ndarray  # steady-state MSD_k
    transient: np.ndarray | None = None  # network MSD_i, i = 0..iterations-1 (when asked)


@checked
def lyapunov_msd(A, C, mu, R, *, sigma_v2, strategy: str = "atc", iterations: int | None = None, w_o=None, change=None,
                 Q=None) -> MSDResult:
    """Tier 2: steady state W = B W B^T + Q_v (Q_v: the Q of error_recursion; scipy's discrete
    Lyapunov solver) and, if asked, the transient from W_{-1} = (1 1^T) kron w° w°^T (w_{k,-1} = 0), with an optional jump
    ``change = (i, w_new)`` of w° (the mean recursion runs alongside). Exact when the regressors
    are deterministic (R_l = u_l^T u_l) and in the q-form; close to exact for Gaussian data at small mu.

    ``Q`` (keyword; None, a scalar q for q I_M, or M x M PSD) adds the random walk of w°:
    W_i = B (W_{i-1} + (1 1^T) kron Q) B^T + Q_v, i.e. the Lyapunov equation with the forcing
    B ((1 1^T) kron Q) B^T + Q_v in place of the noise term Q_v."""
    B, Qv = error_recursion(A, C, mu, R, sigma_v2=sigma_v2, strategy=strategy)
    _check_radius(B, "mean")
    N, M = np.asarray(R).shape[:2]
    Qw = _walk_covariance(Q, M)
    if Qw is not None:
        Qv = Qv + B @ np.kron(np.ones((N, N)), Qw) @ B.T
    W = scipy.linalg.solve_discrete_lyapunov(B, Qv)
    per_node = np.array([np.trace(W[k * M:(k + 1) * M, k * M:(k + 1) * M]) for k in range(N)])
    trans = None
    if iterations is not None:
        w_o = np.asarray(w_o, float)
        m = np.tile(w_o, N)
        Wi = np.outer(m, m)
        trans = np.empty(iterations)
        for i in range(iterations):
            if change is not None and i == change[0]:
                dlt = np.tile(np.asarray(change[1], float) - w_o, N)
                Wi = Wi + np.outer(dlt, m) + np.outer(m, dlt) + np.outer(dlt, dlt)
                m = m + dlt
            Wi = B @ Wi @ B.T + Qv
            m = B @ m
            trans[i] = np.trace(Wi) / N
    return MSDResult(network=float(np.trace(W) / N), per_node=per_node, transient=trans)


@checked
def error_recursion_radius(A, C, mu, R, *, strategy: str = "atc") -> float:
    """Spectral radius of the tier-2 error recursion B; UnstableError if >= 1."""
    B, _ = error_recursion(A, C, mu, R, sigma_v2=np.zeros(np.asarray(R).shape[0]), strategy=strategy)
    return _check_radius(B, "mean")


@checked
def mean_error(A, C, mu, R, *, w_o, iterations: int, strategy: str = "atc") -> np.ndarray:
    """E w~_{k,i} (exact, model.md 3.4), shape (iterations, N, M), for w_{k,-1} = 0."""
    R = np.asarray(R, float)
    N, M = R.shape[:2]
    calA, calM, calR, _ = _blocks(A, C, _vec(mu, N, "mu"), R, np.zeros(N))
    I = np.eye(N * M)
    B = calA.T @ (I - calM @ calR) if strategy == "atc" else (I - calM @ calR) @ calA.T
    m = np.tile(np.asarray(w_o, float), N)
    out = np.empty((iterations, N, M))
    for i in range(iterations):
        m = B @ m
        out[i] = m.reshape(N, M)
    return out


def _check_radius(B, what):
    r = float(np.max(np.abs(np.linalg.eigvals(B))))
    if r >= 1:
        raise UnstableError(f"the {what} error recursion is unstable: spectral radius {r:.6g} >= 1; reduce the step sizes")
    return r


# ----------------------------------------------------------------------------------------------
# tier 3: exact second moments for iid isotropic regressors


class ExactRecursion:
    """W_i = T(W_{i-1}) for W = E[w~ w~^T] stored as blocks (N, N, M, M) (model.md 3.3 tier 3).

    ATC: W_i = calA^T [ X - calM calR X - X calR calM + calM E(calR_i X calR_i) calM + calM calG calM ] calA, X = W_{i-1}
    CTA: the bracket evaluated at X = calA^T W_{i-1} calA, without the outer calA^T . calA.
    E(calR_i X calR_i)_km = r_k r_m X_km + sum_l c_lk c_lm beta_l(X_km), r_k = sum_l c_lk sigma_{u,l}^2,
    beta_l(X) = sigma_{u,l}^4 (X^T + Tr(X) I) (Gaussian) or (X + X^T + Tr(X) I)/(M(M+2)) - X/M^2 (sphere).

    With a random walk ``Q`` (keyword: a scalar q for q I_M, or M x M PSD) the call is
    T(W_{i-1} + (1 1^T) kron Q), for ATC and CTA alike (calA^T (J kron Q) calA = J kron Q);
    :meth:`linear` stays the homogeneous part, so :meth:`radius` does not depend on Q.
    """

    def __init__(self, A, C, mu, sigma_v2, sigma_u2=1.0, M: int = 2, regressor: str = "gaussian", strategy: str = "atc",
                 *, Q=None):
        A, C = np.asarray(A, float), np.asarray(C, float)
        N = A.shape[0]
        self.A, self.C, self.N, self.M = A, C, N, M
        self.mu = _vec(mu, N, "mu")
        self.sv = _vec(sigma_v2, N, "sigma_v2")
        if regressor not in ("gaussian", "sphere"):
            raise ValueError(f"exact recursion: regressor must be 'gaussian' or 'sphere', got {regressor!r}")
        self.su = regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
        self.regressor, self.strategy = regressor, strategy
        # the contraction path of _combine, found once (optimize=True each call spent most of the time finding it)
        self._path = np.einsum_path("lk,nm,lnab->kmab", A, A, np.empty((N, N, M, M)), optimize=True)[0]
        self.r = C.T @ self.su  # r_k
        cc = C[:, :, None] * C[:, None, :]  # (l, k, m): c_lk c_lm
        if regressor == "gaussian":
            self.S = np.einsum("lkm,l->km", cc, self.su**2)
        else:
            self.S = cc.sum(axis=0)
        G = np.einsum("lkm,l,l->km", cc, self.sv, self.su)  # noise: sum_l c_lk c_lm sigma_v^2 sigma_u^2 (R_l = sigma_u^2 I)
        self.noise = (self.mu[:, None] * self.mu[None, :] * G)[:, :, None, None] * np.eye(M)
        self.Q = _walk_covariance(Q, M)
        self._walk = None if self.Q is None else np.broadcast_to(self.Q, (N, N, M, M))  # (1 1^T) kron Q on blocks

    def _combine(self, X):
        """calA^T X calA on blocks: (calA^T X calA)_km = sum_{l,n} a_lk a_nm X_ln."""
        return np.einsum("lk,nm,lnab->kmab", self.A, self.A, X, optimize=self._path)

    def _bracket(self, X):
        mu, r, M = self.mu, self.r, self.M
        Xt = X.swapaxes(2, 3)
        tr = np.trace(X, axis1=2, axis2=3)[:, :, None, None] * np.eye(M)
        if self.regressor == "gaussian":
            beta = self.S[:, :, None, None] * (Xt + tr)
        else:
            beta = self.S[:, :, None, None] * ((X + Xt + tr) / (M * (M + 2)) - X / M**2)
        mr = mu * r
        ERXR = (r[:, None] * r[None, :])[:, :, None, None] * X + beta
        return (X - (mr[:, None] + mr[None, :])[:, :, None, None] * X
                + (mu[:, None] * mu[None, :])[:, :, None, None] * ERXR + self.noise)

    def _affine(self, W):
        """T without the random walk."""
        if self.strategy == "atc":
            return self._combine(self._bracket(W))
        if self.strategy == "cta":
            return self._bracket(self._combine(W))
        raise ValueError(f"unknown strategy {self.strategy!r}")

    def __call__(self, W):
        """W_i from W_{i-1}: T(W_{i-1}), or T(W_{i-1} + (1 1^T) kron Q) with a random walk."""
        return self._affine(W if self._walk is None else W + self._walk)

    def linear(self, W):
        """The homogeneous part T(W) - T(0) (without the walk, which only shifts the constant)."""
        return self._affine(W) - self._affine(np.zeros_like(W))

    def initial(self, w_o):
        """W_{-1} for w_{k,-1} = 0: every block w° w°^T."""
        w_o = np.asarray(w_o, float)
        return np.broadcast_to(np.outer(w_o, w_o), (self.N, self.N, self.M, self.M)).copy()

    _DENSE = 24  # N M up to this: build the (N M)^2 x (N M)^2 operator and use dense linear algebra

    def dense_operator(self) -> np.ndarray:
        """The homogeneous part of T as a matrix on vec(W) (columns: T applied to unit blocks)."""
        n = self.N * self.M
        T = np.empty((n * n, n * n))
        zero = self._affine(np.zeros((self.N, self.N, self.M, self.M)))  # = linear(E) column by column, T(0) once
        for j in range(n * n):
            e = np.zeros(n * n)
            e[j] = 1.0
            T[:, j] = _flat(self._affine(_blocks_of(e, self.N, self.M)) - zero)
        return T

    def radius(self, tol: float = 1e-12) -> float:
        """Spectral radius of the mean-square operator: dense eigenvalues for small N M, else an
        implicitly restarted Arnoldi iteration (ARPACK) on the operator to relative accuracy
        ``tol``, for the few eigenvalues of largest modulus, so that a small gap between the top
        eigenvalues (nearly equal nodes) cannot hide the largest one."""
        n = self.N * self.M
        if n <= self._DENSE:
            return float(np.max(np.abs(np.linalg.eigvals(self.dense_operator()))))
        from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

        shape = (self.N, self.N, self.M, self.M)
        zero = self._affine(np.zeros(shape))
        op = LinearOperator((n * n, n * n), matvec=lambda x: _flat(self._affine(_blocks_of(np.ravel(x), self.N, self.M)) - zero),
                            dtype=float)
        k = min(6, n * n - 2)
        v0 = np.random.default_rng(0).standard_normal(n * n)
        try:
            vals = eigs(op, k=k, which="LM", tol=tol, v0=v0, ncv=min(n * n - 1, max(2 * k + 1, 40)), maxiter=100_000,
                        return_eigenvectors=False)
        except ArpackNoConvergence as exc:
            if len(exc.eigenvalues) == 0:
                raise UnstableError("cannot determine the mean-square spectral radius (ARPACK did not converge)") from None
            vals = exc.eigenvalues
        return float(np.max(np.abs(vals)))

    def steady(self, tol: float = 1e-13, max_iter: int = 2_000_000) -> np.ndarray:
        """The fixed point W = T(W) (with a walk, W = T(W + (1 1^T) kron Q)): a direct solve
        (I - T_lin) vec W = vec T(0) for small N M, else iteration to relative change < tol."""
        n = self.N * self.M
        rad = self.radius()
        if rad >= 1:
            raise UnstableError(f"the mean-square error recursion is unstable: spectral radius {rad:.6g} >= 1; reduce the step sizes")
        if n <= self._DENSE:
            T = self.dense_operator()
            const = _flat(self(np.zeros((self.N, self.N, self.M, self.M))))
            W = _blocks_of(np.linalg.solve(np.eye(n * n) - T, const), self.N, self.M)
            if not np.isfinite(W).all():
                raise UnstableError("the exact steady state is not finite")
            return W
        W = self(np.zeros((self.N, self.N, self.M, self.M)))
        for _ in range(max_iter):
            Wn = self(W)
            if not np.isfinite(Wn).all():  # an overflow must never pass the convergence test below
                raise UnstableError("the exact recursion overflowed: the network is not mean-square stable")
            if np.linalg.norm(Wn - W) <= tol * np.linalg.norm(Wn):
                return Wn
            W = Wn
        raise UnstableError("the exact recursion did not converge")


def _flat(W):
    N, _, M, _ = W.shape
    return W.transpose(0, 2, 1, 3).reshape(-1)


def _blocks_of(x, N, M):
    return x.reshape(N, M, N, M).transpose(0, 2, 1, 3)


@checked
def exact_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", strategy: str = "atc",
              iterations: int | None = None, w_o=None, change=None, Q=None) -> MSDResult:
    """Tier 3: exact network MSD for iid Gaussian (R = sigma_u^2 I) or unit-sphere regressors.

    ``iterations`` with ``w_o`` adds the transient from w_{k,-1} = 0. ``change = (i, w_new)``
    models a jump of w° at iteration i (tracking); the steady state is then that of the new w°
    (the same: it does not depend on w°). The mean recursion runs alongside, since the jump adds
    1 kron delta to E w~ and the matching cross terms to W.

    ``Q`` (keyword; None, a scalar q for q I_M, or M x M PSD) adds the random walk
    w°(i) = w°(i-1) + q_i: steady state W = T(W + (1 1^T) kron Q) and transient
    W_i = T(W_{i-1} + (1 1^T) kron Q) from W_{-1} = (1 1^T) kron w° w°^T; the mean is unchanged.
    """
    rec = ExactRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, strategy, Q=Q)
    Wss = rec.steady()
    per_node = np.trace(Wss[np.arange(rec.N), np.arange(rec.N)], axis1=1, axis2=2)
    trans = None
    if iterations is not None:
        w_o = np.asarray(w_o, float)
        mean_B = (1 - rec.mu * rec.r)  # mean recursion factors per node (R isotropic)
        W = rec.initial(w_o)
        m = np.tile(w_o, (rec.N, 1))
        trans = np.empty(iterations)
        for i in range(iterations):
            if change is not None and i == change[0]:
                delta = np.asarray(change[1], float) - w_o
                m_new = m + delta
                W = W + np.einsum("ka,mb->kmab", np.broadcast_to(delta, m.shape), m) + \
                    np.einsum("ka,mb->kmab", m, np.broadcast_to(delta, m.shape)) + \
                    np.broadcast_to(np.outer(delta, delta), W.shape)
                m = m_new
            W = rec(W)
            if strategy == "atc":
                m = rec.A.T @ (mean_B[:, None] * m)
            else:
                m = mean_B[:, None] * (rec.A.T @ m)
            trans[i] = np.trace(W[np.arange(rec.N), np.arange(rec.N)], axis1=1, axis2=2).mean()
    return MSDResult(network=float(per_node.mean()), per_node=per_node, transient=trans)


@checked
def check_stability(A, C, mu, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", strategy: str = "atc") -> dict:
    """Spectral radii of the mean and mean-square error recursions; UnstableError if either is >= 1."""
    N = np.asarray(A).shape[0]
    su = regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
    B, _ = error_recursion(A, C, mu, isotropic(su, M), sigma_v2=sigma_v2, strategy=strategy)
    mean = _check_radius(B, "mean")
    ms = ExactRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, strategy).radius()
    if ms >= 1:
        raise UnstableError(f"the mean-square error recursion is unstable: spectral radius {ms:.6g} >= 1; reduce the step sizes")
    return {"mean": mean, "mean_square": ms}


# ----------------------------------------------------------------------------------------------
# tracking: the common step that minimises the steady-state tracking MSD


@dataclass(frozen=True)
class TrackingStep:
    mu: float  # the common step minimising the steady-state tracking network MSD
    msd: float  # that MSD (of the tier asked)
    mu_edge: float  # the mean-square stability edge of the common step


def _tracking_model(A, C, sigma_v2, sigma_u2, M, regressor, strategy, Q, tier):
    """(msd(mu), radius(mu)) for a common step: the tier's steady-state tracking network MSD and the
    spectral radius of its mean-square operator (tier 2 and the q-form: rho(B), as W -> B W B^T has rho(B)^2)."""
    N = np.asarray(A).shape[0]
    R = isotropic(regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor), M)
    if tier == "lyapunov" or regressor == "identity":  # tier 2 is exact in the q-form
        def msd(mu):
            return lyapunov_msd(A, C, mu, R, sigma_v2=sigma_v2, strategy=strategy, Q=Q).network

        def radius(mu):
            B, _ = error_recursion(A, C, mu, R, sigma_v2=np.zeros(N), strategy=strategy)
            return float(np.max(np.abs(np.linalg.eigvals(B))))
        return msd, radius

    def msd(mu):
        return exact_msd(A, C, mu, sigma_v2=sigma_v2, sigma_u2=sigma_u2, M=M, regressor=regressor, strategy=strategy, Q=Q).network

    def radius(mu):
        return ExactRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, strategy).radius()
    return msd, radius


def _stability_edge(radius, mu0: float, rtol: float = 1e-8) -> tuple[float, float]:
    """(lo, hi): radius(lo) < 1 <= radius(hi), hi - lo <= rtol hi, by bracketing from mu0 and bisection.

    Assumes one crossing: stable on (0, edge), unstable just above it."""
    lo, hi = 0.0, mu0
    for _ in range(200):
        if radius(hi) >= 1:
            break
        lo, hi = hi, 2 * hi
    else:
        raise UnstableError("no mean-square stability edge found for the common step")
    if lo == 0.0:
        lo = hi
        for _ in range(200):
            lo /= 2
            if radius(lo) < 1:
                break
            hi = lo
        else:
            raise UnstableError("the error recursion is unstable for every step tried")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if radius(mid) < 1:
            lo = mid
        else:
            hi = mid
    return lo, hi


@checked
def optimal_tracking_step(A, C, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", strategy: str = "atc",
                          Q, tier: str = "exact") -> TrackingStep:
    """The common step mu (every node) minimising the steady-state tracking network MSD.

    The MSD against mu is U-shaped: ~ a mu (noise) + c/mu (lag behind the walk, Tr Q/(2 mu sum q_l sigma_{u,l}^2)),
    rising to infinity at the mean-square stability edge mu_edge (bisection on the spectral radius of the
    tier's mean-square operator: tier 3 for 'exact', rho(B) for 'lyapunov' and the identity q-form).
    tier 'exact' / 'lyapunov': scipy.optimize.minimize_scalar (bounded) over log mu on (0, mu_edge), the
    lower end far below the tier-1 optimum; 'first_order': the closed form mu* = sqrt(c/a) of
    :func:`first_order_tracking_msd` (UnstableError if it is not below mu_edge).
    ``Q`` (keyword, required) must be a nonzero walk: without one the MSD falls to 0 with mu.
    """
    import scipy.optimize  # here, not at the top: the package imports theory, and scipy.optimize is slow to import

    A, C = np.asarray(A, float), np.asarray(C, float)
    N = A.shape[0]
    if tier not in ("exact", "lyapunov", "first_order"):
        raise ValueError(f"tier must be 'exact', 'lyapunov' or 'first_order', got {tier!r}")
    Qw = _walk_covariance(Q, M)
    if Qw is None:
        raise ValueError("optimal_tracking_step needs a nonzero random walk Q: with Q = 0 the MSD falls to 0 with mu")
    su = regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
    sv = _vec(sigma_v2, N, "sigma_v2")
    msd, radius = _tracking_model(A, C, sv, sigma_u2, M, regressor, strategy, Qw, "exact" if tier == "first_order" else tier)
    lo, hi = _stability_edge(radius, 2.0 / float(np.max(C.T @ su)))  # start at 2 / max r_k, the single-node mean edge
    edge = 0.5 * (lo + hi)
    # tier 1 for q = mu C p: MSD ~ a mu + c / mu
    qb = C @ perron_vector(A)
    a = 0.5 * M * np.sum(qb**2 * sv * su) / np.sum(qb * su)
    c = 0.5 * float(np.trace(Qw)) / np.sum(qb * su)
    mu1 = float(np.sqrt(c / a)) if a > 0 else np.inf  # no noise: tier 1 has no interior optimum
    if tier == "first_order":
        if not mu1 < lo:
            raise UnstableError(f"the first-order optimal step {mu1:.4g} is not below the stability edge {edge:.4g}")
        return TrackingStep(mu=mu1, msd=float(2 * np.sqrt(a * c)), mu_edge=edge)
    # over log mu: the optimum can sit decades below mu_edge when Q is small; the lower end is far below
    # the tier-1 optimum, the upper end is the stable side of the bisection
    res = scipy.optimize.minimize_scalar(lambda t: msd(float(np.exp(t))), bounds=(np.log(1e-4 * min(mu1, lo)), np.log(lo)),
                                         method="bounded", options={"xatol": 1e-10})
    mu = float(np.exp(res.x))
    return TrackingStep(mu=mu, msd=float(msd(mu)), mu_edge=edge)


# ----------------------------------------------------------------------------------------------
# 3.5


def velocity_fixed_point(A, C, delta: float, V) -> np.ndarray:
    """v^g_inf = delta (I - (1 - delta) A^T)^{-1} A^T C^T V for frozen velocities V (N x M), 0 < delta < 2.

    The limit of s = (1 - delta) v^g + delta C^T V, v^g <- A^T s (left-stochastic C)."""
    A, C, V = np.asarray(A, float), np.asarray(C, float), np.asarray(V, float)
    N = A.shape[0]
    return delta * np.linalg.solve(np.eye(N) - (1 - delta) * A.T, A.T @ C.T @ V)
