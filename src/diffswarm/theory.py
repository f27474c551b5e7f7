"""MSD theory for diffusion LMS (model.md section 3), on plain arrays.

Conventions (model.md 3.0): data d_k(i) = u_{k,i} w° + v_k(i); LMS step w <- w + mu u^T (d - u w);
A and C are N x N with column k holding node k's weights (A left-stochastic); the error is
w~ = w° - w, stacked as col{w~_k}; network MSD = (1/N) sum_k E||w~_k||^2.

- :func:`single_node` — the exact closed forms of 3.1 (Gaussian, sphere, identity regressors).
- :func:`first_order_msd` — tier 1, the small-mu closed form of 3.3.
- :func:`lyapunov_msd` — tier 2, W = B W B^T + Q (exact for deterministic regressors and the q-form).
- :func:`exact_msd` — tier 3, the exact second-moment recursion for iid Gaussian (or sphere)
  regressors R_l = sigma_{u,l}^2 I, with its transient and steady state (:class:`ExactRecursion`).
- :func:`mean_error` — the exact mean recursion (3.4); :func:`check_stability` — spectral radii.
- :func:`velocity_fixed_point` — the centre-of-gravity velocity diffusion's limit (3.5).
- :func:`combination_matrix` — A (or a data-sharing C) of any combination rule on a graph, the
  matrix a static simulation uses, so no simulation is needed to get it.

Inputs. Every function that takes A or C checks them (:func:`check_weights`): A must be
left-stochastic (a_lk >= 0, every column sums to 1 within round-off) and C nonnegative (its sums
are free, model.md E13), both N x N with the N of the other inputs and finite; a ValueError names
the matrix, the entry or column and its value.

Tracking. ``Q=`` on :func:`single_node`, :func:`lyapunov_msd`, :func:`exact_msd` and
:class:`ExactRecursion` adds a random walk w°(i) = w°(i-1) + q_i, q_i ~ N(0, Q) iid, independent
of data and noise, w°(-1) = w°; :func:`first_order_tracking_msd` is its tier 1 and
:func:`optimal_tracking_step` the common step that minimises the steady-state tracking MSD.

Update orders. Every network function takes ``order=`` (default ``"atc"``): the name of an order in
:data:`diffswarm.stages.orders.ORDERS` that declares a :class:`~diffswarm.stages.orders.Recursion`
``Recursion(X, Y, Z, network)``, the error recursion

    w~_i = B_i w~_{i-1} - calY calM s_i,      B_i = calX - calY calM calR_i calZ,

with calX = X kron I_M (likewise Y, Z) for N x N node matrices X, Y, Z ("I", "A^T" or a function of
A), calM = diag(mu) kron I_M, calR_i = blockdiag_k(sum_l c_lk u_{l,i}^T u_{l,i}) and
s_i = col_k(sum_l c_lk u_{l,i}^T v_l(i)). The built-in orders::

    atc          X = A^T  Y = A^T  Z = I      B_i = A^T (I - M R_i)     adapt then combine
    cta          X = A^T  Y = I    Z = A^T    B_i = (I - M R_i) A^T     combine then adapt
    consensus    X = A^T  Y = I    Z = I      B_i = A^T - M R_i         Tu & Sayed 2012
    centralized  ATC, with network (A, C, mu) -> (I, 11^T/N, mu-bar)    a fusion centre

The declaration's ``network``, if any, is applied to (A, C, mu) first. The registry is read at
call time, so orders registered after import are found; an order without a recursion is refused.
Non-cooperative LMS is A = C = I.

Tracking recursion: the data at iteration i measure w°(i), so node k adapts on w°(i) - w_{k,i-1} =
w~_{k,i-1} + q_i, and the combination keeps 1 kron q_i (A^T 1 = 1). The recursion therefore acts
on w~_{i-1} + 1 kron q_i (for a user's recursion this assumes X and Z keep 1 kron w fixed).
q_i is zero-mean and independent of w~_{i-1} and of the data at i, so for every order
W_i = T(W_{i-1} + (1 1^T) kron Q) with T the Q = 0 affine map, and the mean recursion is unchanged.
"""

# every import is private (underscored), so that the module's namespace is its API (__all__)
import functools as _functools
import inspect as _inspect
from dataclasses import dataclass as _dataclass

import numpy as _np
from scipy import linalg as _linalg

from .errors import DiffswarmError as _DiffswarmError
from .stages.orders import ORDERS as _ORDERS
from .stages.orders import Recursion as _Recursion

__all__ = [
    "UnstableError", "SingleNode", "MSDResult", "TrackingStep", "ExactRecursion",
    "single_node", "first_order_msd", "first_order_tracking_msd", "error_recursion", "error_recursion_radius",
    "lyapunov_msd", "exact_msd", "mean_error", "check_stability", "optimal_tracking_step", "velocity_fixed_point",
    "combination_matrix", "noise_measure", "perron_vector", "isotropic", "regressor_variances",
    "check_weights", "checked",
]


class UnstableError(_DiffswarmError):
    """The error recursion is not (mean or mean-square) stable: a spectral radius is >= 1."""


# ----------------------------------------------------------------------------------------------
# 3.1 single node


@_dataclass(frozen=True)
class SingleNode:
    """Single-node LMS in closed form (model.md 3.1), as :func:`single_node` returns it: the exact
    MSD recursion MSD_i = rho MSD_{i-1} + b, its steady state and the mean's contraction factor.

    Every value is linear (not dB); :meth:`transient` gives the curve from any ||w~_{-1}||^2.
    With a random walk Q, b already includes the walk (b + rho Tr Q) and msd is the tracking MSD.

    Attributes
    ----------
    rho : float
        The MSD's contraction factor, < 1 (mean-square stable).
    b : float
        The MSD added per iteration (noise, and the walk when there is one).
    msd : float
        The steady-state MSD b / (1 - rho).
    mean_factor : float
        E w~_i = mean_factor E w~_{i-1} (1 - mu sigma_u^2, 1 - mu/M or 1 - mu).
    """

    rho: float
    b: float
    msd: float
    mean_factor: float

    def transient(self, msd_initial: float, iterations: int) -> _np.ndarray:
        """MSD_i = rho^{i+1}(||w~_{-1}||^2 - MSD_inf) + MSD_inf, i = 0..iterations-1.

        Parameters
        ----------
        msd_initial : float
            ||w~_{-1}||^2 (||w°||^2 from w_{-1} = 0).
        iterations : int
            Length of the curve.

        Returns
        -------
        (iterations,) ndarray
            MSD_0, ..., MSD_{iterations-1} (linear).
        """
        i = _np.arange(iterations)
        return self.rho ** (i + 1) * (msd_initial - self.msd) + self.msd


# ----------------------------------------------------------------------------------------------
# argument checks (every public function): wrong types raise TypeError, wrong values ValueError,
# each naming the function and the argument


def _as_float(fn, name, value):
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise TypeError(f"{fn}: {name} must be a number or an array of numbers, got {value!r}")
    try:
        return _np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{fn}: {name} must be a number or an array of numbers, got {type(value).__name__}") from None


def _numeric(fn, name, value):
    x = _as_float(fn, name, value)
    if not _np.isfinite(x).all():
        raise ValueError(f"{fn}: {name} must be finite")
    return x


# a column sum of A passes within _SUM_TOL per node (at least 100 nodes' worth, 1e-10): the round-off
# of summing N weights is ~N eps = 2.2e-16 N, so only matrices that are not stochastic are refused
_SUM_TOL = 1e-12

_LEFT_STOCHASTIC = "must be left-stochastic: a_lk >= 0, sum_l a_lk = 1 (column k holds node k's weights)"


def _sum_tol(N: int) -> float:
    return _SUM_TOL * max(N, 100)


def check_weights(fn: str, A=None, C=None, *, N: int | None = None) -> int | None:
    """Check a combination matrix A and a data-sharing matrix C (model.md 3.3, E13) for theory function ``fn``.

    A must be square, finite and left-stochastic: a_lk >= 0 and every column sums to 1 within
    round-off (1e-12 per node, at least 1e-10). C must be square, finite and nonnegative;
    its rows or columns need not sum to 1 (the theory holds for any nonnegative C; the seed's
    C is left-stochastic, Sayed's right-stochastic). Both must have the same N, and ``N`` if given.
    Every theory function that takes A or C calls this (through :func:`checked`).

    Parameters
    ----------
    fn : str
        The function named in the messages.
    A, C : (N, N) array_like, optional
        The matrices (None: not checked).
    N : int, optional
        The number of nodes they must have.

    Returns
    -------
    int or None
        N (None when neither matrix nor ``N`` is given).

    Raises
    ------
    TypeError
        When a matrix is not numeric.
    ValueError
        Naming the matrix, the entry or column and its value: a wrong shape, a non-finite or
        negative entry, or a column of A that does not sum to 1.
    """
    for name, W in (("A", A), ("C", C)):
        if W is None:
            continue
        x = _as_float(fn, name, W)
        if x.ndim != 2 or x.shape[0] != x.shape[1] or (N is not None and x.shape[0] != N):
            raise ValueError(f"{fn}: {name} must be an N x N matrix{f' with N = {N}' if N else ''}, got shape {x.shape}")
        N = x.shape[0]
        rule = f"A {_LEFT_STOCHASTIC}" if name == "A" else "C must be nonnegative: c_lk >= 0 (its rows and columns need not sum to 1)"
        for bad, what in ((~_np.isfinite(x), f"{name} must be finite"), (x < -_sum_tol(N), f"it is negative; {rule}")):
            where = _np.argwhere(bad)
            if where.size:
                l, k = where[0]
                raise ValueError(f"{fn}: {name}[{l}, {k}] = {x[l, k]:.6g}; {what}")
        if name == "A":
            _check_columns(fn, x)
    return N


def _check_columns(fn: str, A) -> None:
    """ValueError naming the first column of A (nonnegative) that does not sum to 1, and how many do not."""
    N = A.shape[0]
    s = A.sum(axis=0)
    bad = _np.flatnonzero(~(_np.abs(s - 1) <= _sum_tol(N)))
    if not bad.size:
        return
    k = bad[0]
    more = f" ({bad.size - 1} more column{'s' if bad.size > 2 else ''} do{'' if bad.size > 2 else 'es'} not sum to 1)" if bad.size > 1 else ""
    if _np.all(_np.abs(A.sum(axis=1) - 1) <= _sum_tol(N)):
        hint = "; its rows sum to 1 instead: pass A.T (A[l, k] is the weight node k gives to node l)"
    else:
        hint = "; theory.combination_matrix(adjacency, rule) builds A from a graph"
    raise ValueError(f"{fn}: A's column {k} sums to {s[k]:.12g}{more}; A {_LEFT_STOCHASTIC}{hint}")


def _check_arguments(fn, args: dict, N: int | None = None) -> None:
    for name in ("A", "C"):
        if name in args and args[name] is None:
            _numeric(fn, name, None)  # TypeError: None is not a matrix
    N = check_weights(fn, args.get("A"), args.get("C"), N=N)
    for name, lo, strict in (("mu", 0.0, False), ("sigma_u2", 0.0, True), ("sigma_v2", 0.0, False)):
        if name in args and args[name] is not None:
            x = _numeric(fn, name, args[name])
            if x.ndim > 1 or (x.ndim == 1 and N is not None and x.size not in (1, N)):
                raise ValueError(f"{fn}: {name} must be a scalar, one value, or one value per node ({N}), got shape {x.shape}")
            if (x <= lo).any() if strict else (x < lo).any():
                raise ValueError(f"{fn}: {name} must be {'>' if strict else '>='} {lo:g}, got {x.min():g}")
            if name == "mu" and not (x > 0).any():
                raise ValueError(f"{fn}: mu must be > 0 at some node (0 marks an uninformed node), got all zeros")
    if "M" in args:
        M = args["M"]
        if isinstance(M, bool) or not isinstance(M, (int, _np.integer)):
            raise TypeError(f"{fn}: M must be an integer (the number of taps), got {M!r}")
        if M < 1:
            raise ValueError(f"{fn}: M must be >= 1, got {M}")
    if "R_u" in args:
        R = _numeric(fn, "R_u", args["R_u"])
        if R.ndim != 3 or R.shape[1] != R.shape[2] or (N is not None and R.shape[0] != N):
            raise ValueError(f"{fn}: R_u must be (N, M, M) regressor covariances, got shape {R.shape}")
    if "order" in args:
        _order_recursion(fn, args["order"])
    if "regressor" in args and args["regressor"] not in ("gaussian", "sphere", "identity"):
        raise ValueError(f"{fn}: regressor must be 'gaussian', 'sphere' or 'identity', got {args['regressor']!r}")


def _order_recursion(fn: str, order) -> _Recursion:
    """The :class:`Recursion` that the update order named ``order`` declares, read from the
    registry now (orders registered after import count); ValueError naming ``fn`` otherwise."""
    if not isinstance(order, str):
        raise TypeError(f"{fn}: order must be the name of a registered update order, got {order!r}")
    entry = _ORDERS.get(order)
    if entry is None:
        names = ", ".join(n for n, o in _ORDERS.items() if o.recursion is not None)
        raise ValueError(f"{fn}: order {order!r} is not a registered update order (registered with a recursion: {names})")
    if entry.recursion is None:
        raise ValueError(f"{fn}: order {order!r} declares no error recursion: the LMS theory does not describe it")
    return entry.recursion


def checked(fn):
    """Decorator: check the arguments of a theory function by name before it runs (see _check_arguments).

    Parameters
    ----------
    fn : callable
        A theory function whose arguments carry the names _check_arguments knows (A, C, mu, ..., order).

    Returns
    -------
    callable
        ``fn`` raising TypeError/ValueError, naming itself and the argument, on a bad argument.
    """
    sig = _inspect.signature(fn)

    @_functools.wraps(fn)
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

    Gaussian: rho = 1 - 2 mu sigma_u^2 + mu^2 (M + 2) sigma_u^4, b = mu^2 M sigma_u^2 sigma_v^2;
    sphere: rho = 1 - mu (2 - mu)/M, b = mu^2 sigma_v^2; identity: rho = (1 - mu)^2, b = mu^2 M sigma_v^2.

    Parameters
    ----------
    mu : float
        Step size.
    M : int
        Number of taps.
    sigma_u2, sigma_v2 : float
        Regressor variance (Gaussian) and noise variance.
    regressor : {"gaussian", "sphere", "identity"}
    Q : None, float or (M, M) array_like
        Random-walk covariance (a scalar q means q I_M).

    Returns
    -------
    SingleNode
        UnstableError if rho >= 1.

    Examples
    --------
    >>> from diffswarm import theory
    >>> r = theory.single_node(0.01, M=2, sigma_u2=1.0, sigma_v2=0.1)
    >>> print(f"{r.msd:.6f}")  # b / (1 - rho) = mu M sigma_v^2 / (2 - mu (M + 2) sigma_u^2)
    0.001020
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
        b = b + rho * float(_np.trace(Qw))  # the walk enters before the update, so it is filtered by rho
    return SingleNode(rho=rho, b=b, msd=b / (1 - rho), mean_factor=mean)


# ----------------------------------------------------------------------------------------------
# helpers


@checked
def perron_vector(A: _np.ndarray) -> _np.ndarray:
    """The Perron vector p: A p = p, 1^T p = 1 (A left-stochastic and primitive).

    Parameters
    ----------
    A : (N, N) array_like

    Returns
    -------
    (N,) ndarray
        The eigenvector for the eigenvalue nearest 1, normalised to sum 1.
    """
    vals, vecs = _np.linalg.eig(_np.asarray(A, float))
    p = _np.real(vecs[:, _np.argmin(_np.abs(vals - 1))])
    return p / p.sum()


def _vec(x, N, name):
    """One value per node: a scalar or a one-element list/array is broadcast to N."""
    x = _np.asarray(x, float)
    x = _np.full(N, float(x.reshape(-1)[0])) if x.ndim == 0 or x.shape == (1,) else x
    if x.shape != (N,):
        raise ValueError(f"{name} must be a scalar, one value, or one value per node ({N}), got shape {x.shape}")
    return x


def _network(rec: _Recursion, A, C, mu):
    """(A, C, mu) as float arrays, mu one value per node, after the recursion's ``network`` map."""
    A, C = _np.asarray(A, float), _np.asarray(C, float)
    N = A.shape[0]
    mu = _vec(mu, N, "mu")
    if rec.network is not None:
        A, C, mu = rec.network(A, C, mu)
        A, C = _np.asarray(A, float), _np.asarray(C, float)
        if A.shape != (N, N) or C.shape != (N, N):
            raise ValueError(f"a recursion's network must return N x N matrices A and C (N = {N}), got {A.shape} and {C.shape}")
        check_weights("a recursion's network map", A, C)  # the recursion is written for a left-stochastic A
        mu = _vec(mu, N, "mu")
    return A, C, mu


def _form(rec: _Recursion) -> str:
    """'outer' (Y is X, Z = I: B_i = X (I - M R_i)), 'inner' (Y = I, Z is X: B_i = (I - M R_i) X)
    or 'general', read from the declaration strings (functions are never called for this)."""
    decl = (rec.X, rec.Y, rec.Z)
    if all(isinstance(m, str) for m in decl):
        X, Y, Z = decl
        if Y == X and Z == "I":
            return "outer"
        if Y == "I" and Z == X:
            return "inner"
    return "general"


def _walk_covariance(Q, M: int) -> _np.ndarray | None:
    """The random-walk covariance as a symmetric PSD M x M array, or None for no walk (None, 0, a zero matrix).

    A scalar q means Q = q I_M."""
    if Q is None:
        return None
    try:
        Q = _np.asarray(Q, float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"Q must be None, a scalar or an {M} x {M} matrix: {exc}") from None
    if not _np.all(_np.isfinite(Q)):
        raise ValueError("Q must be finite")
    if Q.ndim == 0:
        if Q < 0:
            raise ValueError(f"the random-walk variance Q must be >= 0, got {float(Q):g}")
        return None if Q == 0 else float(Q) * _np.eye(M)
    if Q.shape != (M, M):
        raise ValueError(f"Q must be a scalar or an {M} x {M} matrix (M = {M}), got shape {Q.shape}")
    scale = float(_np.max(_np.abs(Q)))
    if scale == 0:
        return None
    if _np.max(_np.abs(Q - Q.T)) > 1e-12 * scale:
        raise ValueError("Q must be symmetric")
    Q = 0.5 * (Q + Q.T)
    lam = float(_np.min(_np.linalg.eigvalsh(Q)))
    if lam < -1e-12 * scale:
        raise ValueError(f"Q must be positive semidefinite, its smallest eigenvalue is {lam:.4g}")
    return Q


def regressor_variances(sigma_u2, M: int, regressor: str) -> _np.ndarray:
    """Per-node sigma_{u,l}^2 with R_l = sigma_{u,l}^2 I: as given (Gaussian), 1/M (unit sphere), 1 (identity).

    Parameters
    ----------
    sigma_u2 : (N,) ndarray
    M : int
    regressor : {"gaussian", "sphere", "identity"}

    Returns
    -------
    (N,) ndarray
    """
    if regressor == "sphere":
        return _np.full_like(sigma_u2, 1.0 / M)
    if regressor == "identity":
        return _np.ones_like(sigma_u2)
    return sigma_u2


# ----------------------------------------------------------------------------------------------
# combination matrices from a graph (model.md 4), the A and C a static simulation uses


def noise_measure(mu, sigma_v2, sigma_u2, M: int, regressor: str = "gaussian") -> _np.ndarray:
    """gamma_l^2 = mu_l^2 sigma_{v,l}^2 Tr R_l (model.md 4), the per-node noise that the
    variance-based combination rules weigh, with R_l of :func:`regressor_variances`.

    Parameters
    ----------
    mu, sigma_v2, sigma_u2 : (N,) array_like
        Step sizes, noise and regressor variances per node.
    M : int
        Number of taps.
    regressor : {"gaussian", "sphere", "identity"}
        The regressors' distribution (data.regressors), which sets Tr R_l.

    Returns
    -------
    (N,) ndarray
        gamma_l^2 = mu_l^2 sigma_{v,l}^2 sigma_{u,l}^2 M (Tr R_l = M sigma_{u,l}^2; 1 for the sphere, M for identity).
    """
    su = regressor_variances(_np.asarray(sigma_u2, float), M, regressor)
    return _np.asarray(mu, float) ** 2 * _np.asarray(sigma_v2, float) * su * M


def _adjacency(fn: str, adjacency) -> _np.ndarray:
    """A symmetric 0/1 square matrix as bool with a zero diagonal (self-loops are implied), or ValueError."""
    x = _as_float(fn, "adjacency", adjacency)
    if x.ndim != 2 or x.shape[0] != x.shape[1] or x.shape[0] == 0:
        raise ValueError(f"{fn}: adjacency must be a square N x N matrix, got shape {x.shape}")
    bad = _np.argwhere(~((x == 0) | (x == 1)))
    if bad.size:
        l, k = bad[0]
        raise ValueError(f"{fn}: adjacency[{l}, {k}] = {x[l, k]:.6g}; its entries must be 0 or 1 (1: the nodes are linked)")
    bad = _np.argwhere(x != x.T)
    if bad.size:
        l, k = bad[0]
        raise ValueError(f"{fn}: adjacency[{l}, {k}] = {x[l, k]:g} but adjacency[{k}, {l}] = {x[k, l]:g}; it must be "
                         "symmetric (an undirected graph, as every static network is)")
    adj = x.astype(bool)
    _np.fill_diagonal(adj, False)
    return adj


def combination_matrix(adjacency, rule: str, *, mu=None, sigma_v2=None, sigma_u2=1.0, M: int | None = None,
                       regressor: str = "gaussian") -> _np.ndarray:
    """The combination matrix A (column k: node k's weights) of combination rule ``rule`` on a graph:
    the A that a static simulation of that graph uses (model.md 4), so no simulation is needed to get it.

    ``rule`` is any rule of :data:`diffswarm.stages.weights.COMBINATION_RULES` (read now, so rules
    registered later count): uniform, max_degree, metropolis, relative_degree,
    relative_degree_variance, relative_variance, hastings. The weights come from the rule functions
    themselves (:func:`diffswarm.stages.weights.combination_weights` on the graph's table), not from a
    copy of their formulas. The same call gives a data-sharing C of that rule
    (``diffusion.data_combination``); C = I without data sharing. The adaptive relative-variance rule
    has no fixed A (it learns A during a run) and is refused.

    The adjacency is symmetric with 0/1 entries (adjacency[k, l] = 1: k and l are linked); the diagonal
    may hold 0s or 1s (self-loops or not): it is ignored, as k always belongs to its own neighbourhood
    N_k. The graph need not be connected (tier 1 needs A primitive: a connected graph).

    Parameters
    ----------
    adjacency : (N, N) array_like
        Symmetric 0/1 (or bool) adjacency matrix.
    rule : str
        A registered combination rule.
    mu, sigma_v2, sigma_u2 : float or array_like, optional
        Step sizes, noise and regressor variances (a scalar, one value, or one per node); used
        only by the variance-based rules (relative_degree_variance, relative_variance, hastings),
        which weigh gamma_l^2 = mu_l^2 sigma_{v,l}^2 Tr R_l (:func:`noise_measure`) as a
        simulation does; they need ``mu``, ``sigma_v2`` and ``M``.
    M : int, optional
        Number of taps (variance-based rules).
    regressor : {"gaussian", "sphere", "identity"}
        The regressors, for Tr R_l (variance-based rules).

    Returns
    -------
    (N, N) ndarray
        A, left-stochastic (every column sums to 1), zero off the links and the diagonal.

    Raises
    ------
    ValueError
        An unknown or adaptive rule, an adjacency that is not square, 0/1 and symmetric, or missing
        or invalid data parameters for a variance-based rule.
    """
    from .stages.graph import table_of  # here: the stages import numba, which the theory does not need
    from .stages.weights import ADAPTIVE_RULE, COMBINATION_RULES, as_matrix, combination_weights

    fn = "combination_matrix"
    if rule == ADAPTIVE_RULE:
        raise ValueError(f"{fn}: rule {rule!r} learns A from the estimates during a run, so there is no fixed A "
                         "(a static simulation starts it at 'uniform'); the theory does not describe it")
    if not isinstance(rule, str) or rule not in COMBINATION_RULES:
        raise ValueError(f"{fn}: rule must be a registered combination rule ({', '.join(COMBINATION_RULES)}), got {rule!r}")
    adj = _adjacency(fn, adjacency)
    N = adj.shape[0]
    table = table_of(adj)
    var = None
    if COMBINATION_RULES[rule].needs_var:
        missing = [n for n, v in (("mu", mu), ("sigma_v2", sigma_v2), ("M", M)) if v is None]
        if missing:
            raise ValueError(f"{fn}: rule {rule!r} weighs the nodes' noise gamma_l^2 = mu_l^2 sigma_v,l^2 Tr R_l; "
                             f"give {', '.join(missing)}")
        _check_arguments(fn, dict(mu=mu, sigma_v2=sigma_v2, sigma_u2=sigma_u2, M=M, regressor=regressor), N=N)
        var = noise_measure(_vec(mu, N, "mu"), _vec(sigma_v2, N, "sigma_v2"), _vec(sigma_u2, N, "sigma_u2"), M, regressor)[None]
    return as_matrix(*combination_weights(rule, table, var), table)


# ----------------------------------------------------------------------------------------------
# 3.3 tier 1


def _check_tier1_form(fn, order, rec, A):
    """ValueError unless X = A^T and Y, Z are each I or A^T (checked on the matrices, after the network map)."""
    X, Y, Z = rec.matrices(A)
    I = _np.eye(A.shape[0])

    def near(P, Q):
        return _np.allclose(P, Q, rtol=0.0, atol=1e-12)

    if not (near(X, A.T) and all(near(P, I) or near(P, A.T) for P in (Y, Z))):
        raise ValueError(f"{fn}: tier 1 does not describe order {order!r} ({rec.describe()}): the small-mu closed form "
                         "needs X = A^T and Y, Z each I or A^T; use lyapunov_msd or exact_msd")


def _tier1(fn, A, C, mu, sigma_v2, sigma_u2, M, order):
    """(base MSD, q, sigma_u2 per node) of tier 1 for ``order`` after its network map; ValueError if its recursion is
    not of the form tier 1 describes (X = A^T, Y and Z each I or A^T)."""
    rec = _order_recursion(fn, order)
    A, C, mu = _network(rec, A, C, mu)
    N = A.shape[0]
    _check_tier1_form(fn, order, rec, A)
    sv, su = _vec(sigma_v2, N, "sigma_v2"), _vec(sigma_u2, N, "sigma_u2")
    q = C @ (mu * perron_vector(A))
    return 0.5 * M * _np.sum(q**2 * sv * su) / _np.sum(q * su), q, su


@checked
def first_order_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, order: str = "atc") -> float:
    """Tier 1 (small mu, A primitive): the network MSD to first order in mu (model.md 3.3).

    MSD ~ 1/2 Tr[(sum_l q_l R_l)^{-1} (sum_l q_l^2 sigma_{v,l}^2 R_l)],  q = C diag(mu) p,  A p = p, 1^T p = 1;
    with R_l = sigma_{u,l}^2 I: MSD ~ (M/2) sum_l q_l^2 sigma_{v,l}^2 sigma_{u,l}^2 / sum_l q_l sigma_{u,l}^2.

    It follows the Perron centroid sum_k p_k w~_k, so it holds for recursions with X = A^T and Y, Z
    each I or A^T (p^T Y = p^T, Z (1 kron w) = 1 kron w): ATC, CTA, consensus and, through its
    network map, the centralised order. Other forms are refused.

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices (column k: node k's weights): A left-stochastic, C
        nonnegative (:func:`check_weights`; :func:`combination_matrix` builds them from a graph).
    mu, sigma_u2, sigma_v2 : float or array_like
        Step sizes, regressor and noise variances: a scalar, one value, or one value per node.
    M : int
        Number of taps.
    order : str
        A registered update order with a recursion (default ``"atc"``).

    Returns
    -------
    float
        The first-order network MSD.
    """
    return float(_tier1("first_order_msd", A, C, mu, sigma_v2, sigma_u2, M, order)[0])


@checked
def first_order_tracking_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, Q, order: str = "atc") -> float:
    """Tier 1 with a random walk Q (small mu, small Q; A primitive), q = C diag(mu) p as in
    :func:`first_order_msd`:

        MSD ~ 1/2 Tr[H^{-1} (sum_l q_l^2 sigma_{v,l}^2 R_l + Q)],  H = sum_l q_l R_l
            = (M/2) sum_l q_l^2 sigma_{v,l}^2 sigma_{u,l}^2 / sum_l q_l sigma_{u,l}^2 + Tr Q / (2 sum_l q_l sigma_{u,l}^2).

    Why: near consensus the Perron centroid w~_c = sum_k p_k w~_k obeys
    w~_{c,i} ~ (I - sum_l q_l R_{l,i})(w~_{c,i-1} + q_i) - sum_l q_l u_l^T v_l, whose steady covariance
    solves H P + P H ~ G + Q to first order, and Tr P = Tr[H^{-1}(G + Q)]/2.
    Non-cooperative LMS (A = C = I, identical nodes), R = sigma_u^2 I: MSD ~ mu M sigma_v^2/2 + Tr Q/(2 mu sigma_u^2).
    For a common step (q = mu C p) MSD ~ a mu + c/mu, minimal at mu* = sqrt(Tr Q / (M sum_l (C p)_l^2
    sigma_{v,l}^2 sigma_{u,l}^2)) with MSD* = 2 sqrt(a c). (A = I is not primitive: perron_vector then
    reads node 1, as in first_order_msd.) The same forms of recursion as :func:`first_order_msd`.

    Parameters
    ----------
    A, C, mu, sigma_u2, sigma_v2, M, order
        As in :func:`first_order_msd`.
    Q : None, float or (M, M) array_like
        The random-walk covariance (a scalar q means q I_M; None or 0: no walk).

    Returns
    -------
    float
        The first-order tracking network MSD.
    """
    base, q, su = _tier1("first_order_tracking_msd", A, C, mu, sigma_v2, sigma_u2, M, order)
    Qw = _walk_covariance(Q, M)
    if Qw is None:
        return float(base)
    return float(base + 0.5 * float(_np.trace(Qw)) / float(_np.sum(q * su)))


# ----------------------------------------------------------------------------------------------
# tier 2 and the mean recursion: block matrices


def _blocks(C, mu, R, sigma_v2):
    """(calM, calR, calG) of model.md 3.3 tier 2 for R (N, M, M) regressor covariances."""
    C = _np.asarray(C, float)
    N, M = R.shape[:2]
    I = _np.eye(M)
    calM = _np.kron(_np.diag(mu), I)
    Rbar = _np.einsum("lk,lab->kab", C, R)  # sum_l c_lk R_l
    calR = _linalg.block_diag(*Rbar)
    G = _np.einsum("lk,lm,l,lab->kmab", C, C, sigma_v2, R)  # sum_l c_lk c_lm sigma_l^2 R_l
    calG = G.transpose(0, 2, 1, 3).reshape(N * M, N * M)
    return calM, calR, calG


def _tier2(rec, A, C, mu, R, sigma_v2):
    """(B, Q) of tier 2 for a Recursion: B = calX - calY calM calR calZ, Q = calY calM calG calM calY^T."""
    R = _np.asarray(R, float)
    N, M = R.shape[:2]
    A, C, mu = _network(rec, A, C, mu)
    calM, calR, calG = _blocks(C, mu, R, _vec(sigma_v2, N, "sigma_v2"))
    # calP = P kron I_M, or None for a declared "I"; built as (P^T kron I)^T (the layout the ATC/CTA code always had)
    cal = [None if isinstance(d, str) and d == "I" else _np.kron(_np.ascontiguousarray(P.T), _np.eye(M)).T
           for d, P in zip((rec.X, rec.Y, rec.Z), rec.matrices(A))]
    calX, calY, calZ = cal
    I = _np.eye(N * M)
    form = _form(rec)
    if form == "outer":  # X (I - M R)
        B = I - calM @ calR if calX is None else calX @ (I - calM @ calR)
    elif form == "inner":  # (I - M R) X
        B = I - calM @ calR if calX is None else (I - calM @ calR) @ calX
    else:
        YMRZ = calM @ calR
        YMRZ = YMRZ if calY is None else calY @ YMRZ
        YMRZ = YMRZ if calZ is None else YMRZ @ calZ
        B = (I if calX is None else calX) - YMRZ
    Qv = calM @ calG @ calM if calY is None else calY @ calM @ calG @ calM @ calY.T
    return B, Qv


@checked
def error_recursion(A, C, mu, R_u, *, sigma_v2, order: str = "atc"):
    """(B, Q) of the mean-regressor recursion W_i = B W_{i-1} B^T + Q (tier 2).

    B = calX - calY calM calR calZ,   Q = calY calM calG calM calY^T,

    with X, Y, Z of the order's :class:`~diffswarm.stages.orders.Recursion` (its ``network``
    applied to (A, C, mu) first), calR = blockdiag_k(sum_l c_lk R_l) and calG the blocks
    sum_l c_lk c_lm sigma_{v,l}^2 R_l. ATC: B = calA^T (I - calM calR), Q = calA^T calM calG calM calA;
    CTA: B = (I - calM calR) calA^T, Q = calM calG calM; consensus: B = calA^T - calM calR, Q = calM calG calM.

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices: A left-stochastic, C nonnegative (:func:`check_weights`).
    mu, sigma_v2 : float or array_like
        Step sizes and noise variances (a scalar, one value, or one per node).
    R_u : (N, M, M) array_like
        Regressor covariances R_l.
    order : str
        A registered update order with a recursion (default ``"atc"``).

    Returns
    -------
    B, Q : (N M, N M) ndarray
    """
    R = _np.asarray(R_u, float)  # the regressor covariances R_{u,l} (N, M, M)
    return _tier2(_order_recursion("error_recursion", order), A, C, mu, R, sigma_v2)


def isotropic(sigma_u2, M: int) -> _np.ndarray:
    """R_l = sigma_{u,l}^2 I_M as an (N, M, M) array.

    Parameters
    ----------
    sigma_u2 : (N,) array_like
        Per-node regressor variances.
    M : int
        Number of taps.

    Returns
    -------
    (N, M, M) ndarray
    """
    return _np.asarray(sigma_u2, float)[:, None, None] * _np.eye(M)


@_dataclass(frozen=True)
class MSDResult:
    """The MSD of a network, as :func:`lyapunov_msd` (tier 2) and :func:`exact_msd` (tier 3) return it:
    the steady state, network and per node, and, when ``iterations`` was asked, the transient.

    Every value is linear (not dB; 10 log10 for dB), from W = E[w~ w~^T] of the tier, with the random
    walk's tracking MSD when ``Q`` was given.

    Attributes
    ----------
    network : float
        Steady-state network MSD (1/N) sum_k Tr W_kk.
    per_node : (N,) ndarray
        Steady-state MSD of each node, MSD_k = Tr W_kk.
    transient : (iterations,) ndarray or None
        Network MSD_i for i = 0..iterations-1 from w_{k,-1} = 0 (None when no transient was asked).
    """

    network: float
    per_node: _np.ndarray
    transient: _np.ndarray | None = None


@checked
def lyapunov_msd(A, C, mu, R_u, *, sigma_v2, order: str = "atc", iterations: int | None = None, w_o=None, change=None,
                 Q=None) -> MSDResult:
    """Tier 2: the steady state of W = B W B^T + Q_v and, if asked, its transient.

    B, Q_v are those of :func:`error_recursion` for ``order``; the steady state comes from scipy's
    discrete Lyapunov solver, the transient W_i = B W_{i-1} B^T + Q_v from W_{-1} = (1 1^T) kron w° w°^T
    (w_{k,-1} = 0), with an optional jump ``change = (i, w_new)`` of w° (the mean m_i = B m_{i-1}
    runs alongside, for the cross terms the jump adds). Exact when the regressors are
    deterministic (R_l = u_l^T u_l) and in the q-form; close to exact for Gaussian data at small mu.

    ``Q`` adds the random walk of w°: W_i = B (W_{i-1} + (1 1^T) kron Q) B^T + Q_v, i.e. the
    Lyapunov equation with the forcing B ((1 1^T) kron Q) B^T + Q_v in place of Q_v.

    Parameters
    ----------
    A, C, mu, R_u, sigma_v2, order
        As in :func:`error_recursion`.
    iterations : int, optional
        Length of the transient (needs ``w_o``).
    w_o : (M,) array_like, optional
        The true w° (the transient starts at w_{k,-1} = 0).
    change : (int, (M,) array_like), optional
        w° jumps to w_new at that iteration.
    Q : None, float or (M, M) array_like
        Random-walk covariance (keyword; a scalar q means q I_M).

    Returns
    -------
    MSDResult
    """
    R = _np.asarray(R_u, float)  # the regressor covariances R_{u,l} (N, M, M)
    B, Qv = error_recursion(A, C, mu, R, sigma_v2=sigma_v2, order=order)
    _check_radius(B, "mean")
    N, M = _np.asarray(R).shape[:2]
    Qw = _walk_covariance(Q, M)
    if Qw is not None:
        Qv = Qv + B @ _np.kron(_np.ones((N, N)), Qw) @ B.T
    W = _linalg.solve_discrete_lyapunov(B, Qv)
    per_node = _np.array([_np.trace(W[k * M:(k + 1) * M, k * M:(k + 1) * M]) for k in range(N)])
    trans = None
    if iterations is not None:
        w_o = _np.asarray(w_o, float)
        m = _np.tile(w_o, N)
        Wi = _np.outer(m, m)
        trans = _np.empty(iterations)
        for i in range(iterations):
            if change is not None and i == change[0]:
                dlt = _np.tile(_np.asarray(change[1], float) - w_o, N)
                Wi = Wi + _np.outer(dlt, m) + _np.outer(m, dlt) + _np.outer(dlt, dlt)
                m = m + dlt
            Wi = B @ Wi @ B.T + Qv
            m = B @ m
            trans[i] = _np.trace(Wi) / N
    return MSDResult(network=float(_np.trace(W) / N), per_node=per_node, transient=trans)


@checked
def error_recursion_radius(A, C, mu, R_u, *, order: str = "atc") -> float:
    """Spectral radius rho(B) of the tier-2 (and mean) error recursion B = calX - calY calM calR calZ.

    Parameters
    ----------
    A, C, mu, R_u, order
        As in :func:`error_recursion`.

    Returns
    -------
    float
        rho(B); UnstableError if it is >= 1.
    """
    B, _ = error_recursion(A, C, mu, R_u, sigma_v2=_np.zeros(_np.asarray(R_u).shape[0]), order=order)
    return _check_radius(B, "mean")


@checked
def mean_error(A, C, mu, R_u, *, w_o, iterations: int, order: str = "atc") -> _np.ndarray:
    """The exact mean error (model.md 3.4): E w~_i = B E w~_{i-1}, E w~_{-1} = 1 kron w° (w_{k,-1} = 0),
    B = calX - calY calM calR calZ of :func:`error_recursion`.

    Parameters
    ----------
    A, C, mu, R_u, order
        As in :func:`error_recursion`.
    w_o : (M,) array_like
        The true w°.
    iterations : int
        Number of iterations.

    Returns
    -------
    (iterations, N, M) ndarray
        E w~_{k,i}.
    """
    R = _np.asarray(R_u, float)  # the regressor covariances R_{u,l} (N, M, M)
    N, M = R.shape[:2]
    B, _ = _tier2(_order_recursion("mean_error", order), A, C, mu, R, _np.zeros(N))
    m = _np.tile(_np.asarray(w_o, float), N)
    out = _np.empty((iterations, N, M))
    for i in range(iterations):
        m = B @ m
        out[i] = m.reshape(N, M)
    return out


def _check_radius(B, what):
    r = float(_np.max(_np.abs(_np.linalg.eigvals(B))))
    if r >= 1:
        raise UnstableError(f"the {what} error recursion is unstable: spectral radius {r:.6g} >= 1; reduce the step sizes")
    return r


# ----------------------------------------------------------------------------------------------
# tier 3: exact second moments for iid isotropic regressors


class ExactRecursion:
    """The exact second-moment recursion W_i = T(W_{i-1}) of tier 3 (model.md 3.3), W = E[w~ w~^T]
    stored as blocks (N, N, M, M), for iid Gaussian (R_l = sigma_{u,l}^2 I) or unit-sphere regressors.

    For B_i = calX - calY calM calR_i calZ (the order's :class:`~diffswarm.stages.orders.Recursion`),
    with W = W_{i-1}:

        T(W) = X W X^T - Y M Rbar Z W X^T - X W Z^T Rbar M Y^T + Y M E[R_i (Z W Z^T) R_i] M Y^T + Y M G M Y^T,

    on blocks (P W Q^T)_km = sum_{l,n} P_kl Q_mn W_ln, Rbar = diag(r_k), r_k = sum_l c_lk sigma_{u,l}^2,
    G_km = sum_l c_lk c_lm sigma_{v,l}^2 sigma_{u,l}^2 I and E[R_i V R_i] from :meth:`expected_RXR`.
    Factorised when the declaration says so: Y is X and Z = I (ATC) gives T(W) = X bracket(W) X^T,
    Y = I and Z is X (CTA) gives T(W) = bracket(X W X^T), with

        bracket(V) = V - M Rbar V - V Rbar M + M E[R_i V R_i] M + M G M.

    With a random walk ``Q`` the call is T(W_{i-1} + (1 1^T) kron Q); :meth:`linear` stays the
    homogeneous part, so :meth:`radius` does not depend on Q.

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices: A left-stochastic, C nonnegative (:func:`check_weights`).
    mu, sigma_v2, sigma_u2 : float or array_like
        Steps, noise and regressor variances (a scalar, one value, or one per node); sigma_u2 is
        ignored for sphere regressors (R = I/M).
    M : int
        Number of taps.
    regressor : {"gaussian", "sphere"}
    order : str
        A registered update order with a recursion (default ``"atc"``); ignored if ``recursion`` is given.
    Q : None, float or (M, M) array_like
        Random-walk covariance (keyword).
    recursion : Recursion, optional
        A user's own error recursion B_i = calX - calY calM calR_i calZ instead of a registered order.
    """

    def __init__(self, A, C, mu, sigma_v2, sigma_u2=1.0, M: int = 2, regressor: str = "gaussian", order: str = "atc",
                 *, Q=None, recursion: _Recursion | None = None):
        args = dict(A=A, C=C, mu=mu, sigma_v2=sigma_v2, sigma_u2=sigma_u2, M=M, regressor=regressor)
        if recursion is None:
            args["order"] = order
        elif not isinstance(recursion, _Recursion):
            raise TypeError(f"ExactRecursion: recursion must be a diffswarm.stages.orders.Recursion, got {type(recursion).__name__}")
        _check_arguments("ExactRecursion", args)
        if regressor not in ("gaussian", "sphere"):
            raise ValueError(f"exact recursion: regressor must be 'gaussian' or 'sphere', got {regressor!r}")
        rec = recursion if recursion is not None else _order_recursion("ExactRecursion", order)
        N = _np.asarray(A).shape[0]
        A, C, self.mu = _network(rec, A, C, mu)
        self.A, self.C, self.N, self.M = A, C, N, M
        self.sv = _vec(sigma_v2, N, "sigma_v2")
        self.su = regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
        self.regressor, self.order, self.recursion = regressor, (order if recursion is None else None), rec
        self.form = _form(rec)
        # node matrices, transposed as the contraction reads them (P^T; None for a declared "I")
        self._t = [None if isinstance(d, str) and d == "I" else _np.ascontiguousarray(P.T)
                   for d, P in zip((rec.X, rec.Y, rec.Z), rec.matrices(A))]
        # the contraction path of _sandwich, found once (optimize=True each call spent most of the time finding it)
        self._path = _np.einsum_path("lk,nm,lnab->kmab", A, A, _np.empty((N, N, M, M)), optimize=True)[0]
        self.r = C.T @ self.su  # r_k
        cc = C[:, :, None] * C[:, None, :]  # (l, k, m): c_lk c_lm
        if regressor == "gaussian":
            self.S = _np.einsum("lkm,l->km", cc, self.su**2)
        else:
            self.S = cc.sum(axis=0)
        G = _np.einsum("lkm,l,l->km", cc, self.sv, self.su)  # noise: sum_l c_lk c_lm sigma_v^2 sigma_u^2 (R_l = sigma_u^2 I)
        self.noise = (self.mu[:, None] * self.mu[None, :] * G)[:, :, None, None] * _np.eye(M)
        self.Q = _walk_covariance(Q, M)
        self._walk = None if self.Q is None else _np.broadcast_to(self.Q, (N, N, M, M))  # (1 1^T) kron Q on blocks

    def _sandwich(self, Pt, Qt, W):
        """P W Q^T on blocks, (P W Q^T)_km = sum_{l,n} P_kl Q_mn W_ln, from Pt = P^T, Qt = Q^T (None: I)."""
        if Pt is None and Qt is None:
            return W
        N = self.N
        return _np.einsum("lk,nm,lnab->kmab", _np.eye(N) if Pt is None else Pt, _np.eye(N) if Qt is None else Qt, W,
                         optimize=self._path)

    def expected_RXR(self, X):
        """E[calR_i X calR_i] on blocks, for calR_i = blockdiag_k(sum_l c_lk u_{l,i}^T u_{l,i}).

        E[calR_i X calR_i]_km = r_k r_m X_km + sum_l c_lk c_lm beta_l(X_km), r_k = sum_l c_lk sigma_{u,l}^2,
        beta_l(X) = sigma_{u,l}^4 (X^T + Tr(X) I) (Gaussian: E[x x^T X x x^T] = R X R + R X^T R + Tr(X R) R)
        or (X + X^T + Tr(X) I)/(M(M+2)) - X/M^2 (unit sphere, R = I/M).

        Parameters
        ----------
        X : (N, N, M, M) array_like
            Any N M x N M matrix as blocks X[k, m].

        Returns
        -------
        (N, N, M, M) ndarray
        """
        X = _np.asarray(X, float)
        M, r = self.M, self.r
        Xt = X.swapaxes(2, 3)
        tr = _np.trace(X, axis1=2, axis2=3)[:, :, None, None] * _np.eye(M)
        if self.regressor == "gaussian":
            beta = self.S[:, :, None, None] * (Xt + tr)
        else:
            beta = self.S[:, :, None, None] * ((X + Xt + tr) / (M * (M + 2)) - X / M**2)
        return (r[:, None] * r[None, :])[:, :, None, None] * X + beta

    def _bracket(self, X):
        mu, r = self.mu, self.r
        mr = mu * r
        return (X - (mr[:, None] + mr[None, :])[:, :, None, None] * X
                + (mu[:, None] * mu[None, :])[:, :, None, None] * self.expected_RXR(X) + self.noise)

    def _affine(self, W):
        """T without the random walk."""
        Xt, Yt, Zt = self._t
        if self.form == "outer":  # X bracket(W) X^T
            return self._sandwich(Xt, Xt, self._bracket(W))
        if self.form == "inner":  # bracket(X W X^T)
            return self._bracket(self._sandwich(Xt, Xt, W))
        mu, mr = self.mu, self.mu * self.r
        # Y M Rbar Z as one node matrix (transposed): (Y diag(mu r) Z)^T
        YDZ = mr[:, None] * (_np.eye(self.N) if Zt is None else Zt.T)
        YDZ = YDZ if Yt is None else Yt.T @ YDZ
        YDZt = _np.ascontiguousarray(YDZ.T)
        # Y M Rbar Z W X^T and X W Z^T Rbar M Y^T: transposes of each other only for symmetric W, and
        # dense_operator applies T to unit (non-symmetric) blocks
        cross = self._sandwich(YDZt, Xt, W) + self._sandwich(Xt, YDZt, W)
        inner = (mu[:, None] * mu[None, :])[:, :, None, None] * self.expected_RXR(self._sandwich(Zt, Zt, W)) + self.noise
        return self._sandwich(Xt, Xt, W) - cross + self._sandwich(Yt, Yt, inner)

    def mean_step(self, m):
        """E w~_i from E w~_{i-1} (rows = nodes, (N, M)): m <- X m - Y diag(mu r) Z m (R isotropic).

        Parameters
        ----------
        m : (N, M) ndarray
            E w~_{i-1}, one row per node.

        Returns
        -------
        (N, M) ndarray
            E w~_i.
        """
        Xt, Yt, Zt = self._t
        f = 1 - self.mu * self.r
        X = None if Xt is None else Xt.T
        if self.form == "outer":
            return f[:, None] * m if X is None else X @ (f[:, None] * m)
        if self.form == "inner":
            return f[:, None] * m if X is None else f[:, None] * (X @ m)
        Zm = m if Zt is None else Zt.T @ m
        YDZm = (self.mu * self.r)[:, None] * Zm
        YDZm = YDZm if Yt is None else Yt.T @ YDZm
        return (m if X is None else X @ m) - YDZm

    def __call__(self, W):
        """W_i from W_{i-1}: T(W_{i-1}), or T(W_{i-1} + (1 1^T) kron Q) with a random walk."""
        return self._affine(W if self._walk is None else W + self._walk)

    def linear(self, W):
        """The homogeneous part T(W) - T(0) (without the walk, which only shifts the constant).

        Parameters
        ----------
        W : (N, N, M, M) ndarray
            A second-moment matrix as blocks W[k, m].

        Returns
        -------
        (N, N, M, M) ndarray
            T(W) - T(0).
        """
        return self._affine(W) - self._affine(_np.zeros_like(W))

    def initial(self, w_o):
        """W_{-1} for w_{k,-1} = 0: every block w° w°^T.

        Parameters
        ----------
        w_o : (M,) array_like
            The target w°.

        Returns
        -------
        (N, N, M, M) ndarray
            W_{-1} = (1 1^T) kron w° w°^T as blocks.
        """
        w_o = _np.asarray(w_o, float)
        return _np.broadcast_to(_np.outer(w_o, w_o), (self.N, self.N, self.M, self.M)).copy()

    _DENSE = 24  # N M up to this: build the (N M)^2 x (N M)^2 operator and use dense linear algebra

    def dense_operator(self) -> _np.ndarray:
        """The homogeneous part of T as a matrix on vec(W) (columns: T applied to unit blocks).

        Returns
        -------
        ((N M)^2, (N M)^2) ndarray
            The matrix of T_lin on vec(W) (blocks flattened row-major by (k, a, m, b)).
        """
        n = self.N * self.M
        T = _np.empty((n * n, n * n))
        lin = self._flat_linear()
        for j in range(n * n):
            e = _np.zeros(n * n)
            e[j] = 1.0
            T[:, j] = lin(e)
        return T

    def _flat_linear(self):
        """T_lin on vec(W), a function of a flat vector (T(0) computed once): what the dense
        operator, the Arnoldi iteration and GMRES apply."""
        zero = self._affine(_np.zeros((self.N, self.N, self.M, self.M)))
        return lambda x: _flat(self._affine(_blocks_of(_np.ravel(x), self.N, self.M)) - zero)

    def radius(self, tol: float = 1e-12) -> float:
        """Spectral radius of the mean-square operator: dense eigenvalues for small N M, else an
        implicitly restarted Arnoldi iteration (ARPACK) on the operator to relative accuracy
        ``tol``, for the few eigenvalues of largest modulus, so that a small gap between the top
        eigenvalues (nearly equal nodes) cannot hide the largest one.

        Parameters
        ----------
        tol : float
            Relative accuracy of the Arnoldi iteration.

        Returns
        -------
        float
            rho(T_lin); mean-square stable when < 1.
        """
        n = self.N * self.M
        if n <= self._DENSE:
            return float(_np.max(_np.abs(_np.linalg.eigvals(self.dense_operator()))))
        from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

        op = LinearOperator((n * n, n * n), matvec=self._flat_linear(), dtype=float)
        k = min(6, n * n - 2)
        v0 = _np.random.default_rng(0).standard_normal(n * n)
        try:
            vals = eigs(op, k=k, which="LM", tol=tol, v0=v0, ncv=min(n * n - 1, max(2 * k + 1, 40)), maxiter=100_000,
                        return_eigenvectors=False)
        except ArpackNoConvergence as exc:
            if len(exc.eigenvalues) == 0:
                raise UnstableError("cannot determine the mean-square spectral radius (ARPACK did not converge)") from None
            vals = exc.eigenvalues
        return float(_np.max(_np.abs(vals)))

    def _solve(self, rhs, tol: float):
        """GMRES on (I - T_lin) vec W = vec rhs (tens of applications of T, where the plain
        iteration takes ~ 1/(1 - rho) of them); None when it does not converge."""
        from scipy.sparse.linalg import LinearOperator, gmres

        n = self.N * self.M
        lin = self._flat_linear()
        b = _flat(rhs)
        op = LinearOperator((n * n, n * n), dtype=float, matvec=lambda x: _np.ravel(x) - lin(x))
        with _np.errstate(all="ignore"):
            x, info = gmres(op, b, x0=b, rtol=tol, atol=0.0, restart=min(n * n, 200), maxiter=50)
            if info != 0 or not _np.isfinite(x).all() or _np.linalg.norm(op.matvec(x) - b) > 10 * tol * _np.linalg.norm(b):
                return None
        return _blocks_of(x, self.N, self.M)

    def certify_stable(self) -> bool:
        """Whether the mean-square recursion is certified stable without its spectral radius: the
        solution of W = T_lin(W) + I is positive definite. T_lin(W) = E[B_i W B_i^T] maps positive
        semidefinite matrices to positive semidefinite ones, so rho = rho(T_lin) is an eigenvalue of
        its adjoint with a PSD eigenvector V* != 0 (Krein-Rutman), and (1 - rho) <V*, W> = tr V* > 0
        with <V*, W> > 0 gives rho < 1. (For a stable recursion W = sum_j T_lin^j(I) >= I.)

        Returns
        -------
        bool
            True when certified; False says nothing (the radius decides then).
        """
        n = self.N * self.M
        W = self._solve(_np.broadcast_to(_np.eye(self.M), (self.N, self.N, self.M, self.M)) * _np.eye(self.N)[:, :, None, None], 1e-10)
        if W is None:
            return False
        full = _flat(W).reshape(n, n)
        return bool(_np.linalg.eigvalsh(0.5 * (full + full.T)).min() > 0.5)

    def steady(self, tol: float = 1e-13, max_iter: int = 2_000_000) -> _np.ndarray:
        """The fixed point W = T(W) (with a walk, W = T(W + (1 1^T) kron Q)): a direct solve
        (I - T_lin) vec W = vec T(0) for small N M; else GMRES once stability is certified
        (:meth:`certify_stable`), and otherwise the spectral radius and iteration to relative
        change < tol.

        Parameters
        ----------
        tol : float
            Relative change at which the iteration stops (large N M).
        max_iter : int
            Iteration limit.

        Returns
        -------
        (N, N, M, M) ndarray
            The steady-state W_inf; MSD_k = Tr W_kk and the network MSD Tr W / N.

        Raises
        ------
        UnstableError
            When rho(T_lin) >= 1, or the solution is not finite or does not converge.
        """
        n = self.N * self.M
        if n > self._DENSE and self.certify_stable():
            W = self._solve(self(_np.zeros((self.N, self.N, self.M, self.M))), tol)
            if W is not None:
                return W
        rad = self.radius()
        if rad >= 1:
            raise UnstableError(f"the mean-square error recursion is unstable: spectral radius {rad:.6g} >= 1; reduce the step sizes")
        if n <= self._DENSE:
            T = self.dense_operator()
            const = _flat(self(_np.zeros((self.N, self.N, self.M, self.M))))
            W = _blocks_of(_np.linalg.solve(_np.eye(n * n) - T, const), self.N, self.M)
            if not _np.isfinite(W).all():
                raise UnstableError("the exact steady state is not finite")
            return W
        W = self(_np.zeros((self.N, self.N, self.M, self.M)))
        for _ in range(max_iter):
            Wn = self(W)
            if not _np.isfinite(Wn).all():  # an overflow must never pass the convergence test below
                raise UnstableError("the exact recursion overflowed: the network is not mean-square stable")
            if _np.linalg.norm(Wn - W) <= tol * _np.linalg.norm(Wn):
                return Wn
            W = Wn
        raise UnstableError("the exact recursion did not converge")


def _flat(W):
    N, _, M, _ = W.shape
    return W.transpose(0, 2, 1, 3).reshape(-1)


def _blocks_of(x, N, M):
    return x.reshape(N, M, N, M).transpose(0, 2, 1, 3)


@checked
def exact_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", order: str = "atc",
              iterations: int | None = None, w_o=None, change=None, Q=None) -> MSDResult:
    """Tier 3: the exact network MSD for iid Gaussian (R = sigma_u^2 I) or unit-sphere regressors.

    Steady state W = T(W) and transient W_i = T(W_{i-1}) of :class:`ExactRecursion` for ``order``
    (its ``network`` applied first), from W_{-1} = (1 1^T) kron w° w°^T (w_{k,-1} = 0), with the mean
    E w~_i = (calX - calY calM calRbar calZ) E w~_{i-1} alongside. ``change = (i, w_new)`` models a
    jump of w° at iteration i (tracking): it adds 1 kron delta to E w~ and the matching cross terms
    to W; the steady state is that of the new w° (the same: it does not depend on w°).

    ``Q`` adds the random walk w°(i) = w°(i-1) + q_i: steady state W = T(W + (1 1^T) kron Q) and
    transient W_i = T(W_{i-1} + (1 1^T) kron Q); the mean is unchanged.

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices: A left-stochastic, C nonnegative (:func:`check_weights`).
    mu, sigma_u2, sigma_v2 : float or array_like
        Steps, regressor and noise variances (a scalar, one value, or one per node).
    M : int
        Number of taps.
    regressor : {"gaussian", "sphere"}
    order : str
        A registered update order with a recursion (default ``"atc"``).
    iterations : int, optional
        Length of the transient (needs ``w_o``).
    w_o : (M,) array_like, optional
        The true w°.
    change : (int, (M,) array_like), optional
        w° jumps to w_new at that iteration.
    Q : None, float or (M, M) array_like
        Random-walk covariance (a scalar q means q I_M).

    Returns
    -------
    MSDResult
        UnstableError if the mean-square recursion is not stable.
    """
    rec = ExactRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, order, Q=Q)
    Wss = rec.steady()
    per_node = _np.trace(Wss[_np.arange(rec.N), _np.arange(rec.N)], axis1=1, axis2=2)
    trans = None
    if iterations is not None:
        w_o = _np.asarray(w_o, float)
        W = rec.initial(w_o)
        m = _np.tile(w_o, (rec.N, 1))
        trans = _np.empty(iterations)
        for i in range(iterations):
            if change is not None and i == change[0]:
                delta = _np.asarray(change[1], float) - w_o
                m_new = m + delta
                W = W + _np.einsum("ka,mb->kmab", _np.broadcast_to(delta, m.shape), m) + \
                    _np.einsum("ka,mb->kmab", m, _np.broadcast_to(delta, m.shape)) + \
                    _np.broadcast_to(_np.outer(delta, delta), W.shape)
                m = m_new
            W = rec(W)
            m = rec.mean_step(m)
            trans[i] = _np.trace(W[_np.arange(rec.N), _np.arange(rec.N)], axis1=1, axis2=2).mean()
    return MSDResult(network=float(per_node.mean()), per_node=per_node, transient=trans)


@checked
def check_stability(A, C, mu, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", order: str = "atc",
                    quick: bool = False) -> dict:
    """Spectral radii of the mean and mean-square error recursions of ``order``.

    mean: rho(calX - calY calM calR calZ) (tier 2's B, R_l = sigma_{u,l}^2 I, or I/M for the sphere);
    mean-square: the spectral radius of the homogeneous part of :class:`ExactRecursion`'s T.

    Parameters
    ----------
    A, C, mu, sigma_u2, sigma_v2, M, regressor, order
        As in :func:`exact_msd`.
    quick : bool, optional
        For N M above the dense size, certify mean-square stability by a positive definite fixed
        point (:meth:`ExactRecursion.certify_stable`) instead of computing the radius, which is
        then NaN; the radius is still computed when the certificate fails.

    Returns
    -------
    dict
        ``{"mean": float, "mean_square": float}``; UnstableError if either is >= 1.
    """
    N = _np.asarray(A).shape[0]
    su = regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
    B, _ = error_recursion(A, C, mu, isotropic(su, M), sigma_v2=sigma_v2, order=order)
    mean = _check_radius(B, "mean")
    rec = ExactRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, order)
    if quick and N * M > rec._DENSE and rec.certify_stable():
        return {"mean": mean, "mean_square": float("nan")}  # certified below 1 without the (costly) radius
    ms = rec.radius()
    if ms >= 1:
        raise UnstableError(f"the mean-square error recursion is unstable: spectral radius {ms:.6g} >= 1; reduce the step sizes")
    return {"mean": mean, "mean_square": ms}


# ----------------------------------------------------------------------------------------------
# tracking: the common step that minimises the steady-state tracking MSD


@_dataclass(frozen=True)
class TrackingStep:
    """The common step that tracks a random walk best, as :func:`optimal_tracking_step` returns it.

    mu < mu_edge always: the optimum lies on the stable side of the edge, where the steady-state MSD
    (noise ~ mu plus lag ~ 1/mu) is smallest.

    Attributes
    ----------
    mu : float
        The common step (every node) minimising the steady-state tracking network MSD.
    msd : float
        That MSD, linear, of the tier asked ('exact', 'lyapunov' or 'first_order').
    mu_edge : float
        The mean-square stability edge of the common step (bisection to relative 1e-8).
    """

    mu: float
    msd: float
    mu_edge: float


def _tracking_model(A, C, sigma_v2, sigma_u2, M, regressor, order, Q, tier):
    """(msd(mu), radius(mu)) for a common step: the tier's steady-state tracking network MSD and the
    spectral radius of its mean-square operator (tier 2 and the q-form: rho(B), as W -> B W B^T has rho(B)^2)."""
    N = _np.asarray(A).shape[0]
    R = isotropic(regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor), M)
    if tier == "lyapunov" or regressor == "identity":  # tier 2 is exact in the q-form
        def msd(mu):
            return lyapunov_msd(A, C, mu, R, sigma_v2=sigma_v2, order=order, Q=Q).network

        def radius(mu):
            B, _ = error_recursion(A, C, mu, R, sigma_v2=_np.zeros(N), order=order)
            return float(_np.max(_np.abs(_np.linalg.eigvals(B))))
        return msd, radius

    def msd(mu):
        return exact_msd(A, C, mu, sigma_v2=sigma_v2, sigma_u2=sigma_u2, M=M, regressor=regressor, order=order, Q=Q).network

    def radius(mu):
        return ExactRecursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, order).radius()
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
def optimal_tracking_step(A, C, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", order: str = "atc",
                          Q, tier: str = "exact") -> TrackingStep:
    """The common step mu (every node) minimising the steady-state tracking network MSD of ``order``.

    The MSD against mu is U-shaped: ~ a mu (noise) + c/mu (lag behind the walk, Tr Q/(2 mu sum q_l sigma_{u,l}^2)),
    rising to infinity at the mean-square stability edge mu_edge (bisection on the spectral radius of the
    tier's mean-square operator: tier 3 for 'exact', rho(B) for 'lyapunov' and the identity q-form).
    tier 'exact' / 'lyapunov': scipy.optimize.minimize_scalar (bounded) over log mu on (0, mu_edge), the
    lower end far below the tier-1 optimum; 'first_order': the closed form mu* = sqrt(c/a) of
    :func:`first_order_tracking_msd` (UnstableError if it is not below mu_edge).
    ``Q`` (keyword, required) must be a nonzero walk: without one the MSD falls to 0 with mu.
    The tier-1 terms a, c (from the order's network map) also place the lower end of the search;
    tier 'first_order' needs a recursion of the form tier 1 describes (see :func:`first_order_msd`).

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices: A left-stochastic, C nonnegative (:func:`check_weights`).
    sigma_u2, sigma_v2 : float or array_like
        Regressor and noise variances (a scalar, one value, or one per node).
    M : int
        Number of taps.
    regressor : {"gaussian", "sphere", "identity"}
    order : str
        A registered update order with a recursion (default ``"atc"``).
    Q : float or (M, M) array_like
        The random-walk covariance, nonzero.
    tier : {"exact", "lyapunov", "first_order"}

    Returns
    -------
    TrackingStep
    """
    import scipy.optimize  # here, not at the top: the package imports theory, and scipy.optimize is slow to import

    A, C = _np.asarray(A, float), _np.asarray(C, float)
    N = A.shape[0]
    if tier not in ("exact", "lyapunov", "first_order"):
        raise ValueError(f"tier must be 'exact', 'lyapunov' or 'first_order', got {tier!r}")
    Qw = _walk_covariance(Q, M)
    if Qw is None:
        raise ValueError("optimal_tracking_step needs a nonzero random walk Q: with Q = 0 the MSD falls to 0 with mu")
    rec = _order_recursion("optimal_tracking_step", order)
    An, Cn, _ = _network(rec, A, C, _np.ones(N))  # the matrices the recursion is written for
    if tier == "first_order":
        _check_tier1_form("optimal_tracking_step", order, rec, An)
    su = regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
    sv = _vec(sigma_v2, N, "sigma_v2")
    msd, radius = _tracking_model(A, C, sv, sigma_u2, M, regressor, order, Qw, "exact" if tier == "first_order" else tier)
    lo, hi = _stability_edge(radius, 2.0 / float(_np.max(Cn.T @ su)))  # start at 2 / max r_k, the single-node mean edge
    edge = 0.5 * (lo + hi)
    # tier 1 for q = mu C p: MSD ~ a mu + c / mu
    qb = Cn @ perron_vector(An)
    a = 0.5 * M * _np.sum(qb**2 * sv * su) / _np.sum(qb * su)
    c = 0.5 * float(_np.trace(Qw)) / _np.sum(qb * su)
    mu1 = float(_np.sqrt(c / a)) if a > 0 else _np.inf  # no noise: tier 1 has no interior optimum
    if tier == "first_order":
        if not mu1 < lo:
            raise UnstableError(f"the first-order optimal step {mu1:.4g} is not below the stability edge {edge:.4g}")
        return TrackingStep(mu=mu1, msd=float(2 * _np.sqrt(a * c)), mu_edge=edge)
    # over log mu: the optimum can sit decades below mu_edge when Q is small; the lower end is far below
    # the tier-1 optimum, the upper end is the stable side of the bisection
    res = scipy.optimize.minimize_scalar(lambda t: msd(float(_np.exp(t))), bounds=(_np.log(1e-4 * min(mu1, lo)), _np.log(lo)),
                                         method="bounded", options={"xatol": 1e-10})
    mu = float(_np.exp(res.x))
    return TrackingStep(mu=mu, msd=float(msd(mu)), mu_edge=edge)


# ----------------------------------------------------------------------------------------------
# 3.5


@checked
def velocity_fixed_point(A, C, delta: float, V) -> _np.ndarray:
    """v^g_inf = delta (I - (1 - delta) A^T)^{-1} A^T C^T V for frozen velocities V (N x M), 0 < delta < 2.

    The limit of s = (1 - delta) v^g + delta C^T V, v^g <- A^T s (left-stochastic C).

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices: A left-stochastic, C nonnegative (:func:`check_weights`).
    delta : float
        The velocity step, 0 < delta < 2.
    V : (N, M) array_like
        The frozen velocities, one row per node.

    Returns
    -------
    (N, M) ndarray
        v^g_inf, one row per node.
    """
    A, C, V = _np.asarray(A, float), _np.asarray(C, float), _numeric("velocity_fixed_point", "V", V)
    N = A.shape[0]
    d = _numeric("velocity_fixed_point", "delta", delta)
    if d.ndim != 0 or not 0 < d < 2:
        raise ValueError(f"velocity_fixed_point: delta must be one number in (0, 2) (where the recursion converges), got {delta!r}")
    if V.ndim != 2 or V.shape[0] != N:
        raise ValueError(f"velocity_fixed_point: V must be an N x M array of velocities (N = {N}), got shape {V.shape}")
    return delta * _np.linalg.solve(_np.eye(N) - (1 - delta) * A.T, A.T @ C.T @ V)


# ----------------------------------------------------------------------------------------------
# multitask networks: each node its own w°_k, an l2 pull between tasks (Chen, Richard & Sayed 2014)


class _TraceRecursion(ExactRecursion):
    """:class:`ExactRecursion` on the N x N matrix x_km = Tr W_km / M (stored as 1 x 1 blocks) for
    iid isotropic regressors. Every term of T acts on the node indices of the blocks and on each
    block W_km through W_km, W_km^T and Tr(W_km) I only, so the traces evolve on their own; the
    fourth-moment excess E[u u^T X u u^T] - R X R has trace s Tr X, s = sigma_u^4 (M + 1)
    (Gaussian; ``S`` holds the sigma_u^4), 1/M - 1/M^2 (unit sphere) or 0 (identity, the q-form),
    taken from ``excess``. ``extra`` (N, N, 1, 1), when set, is added to every step (a drift's
    terms at a fixed mean), so that :meth:`ExactRecursion.steady` solves x = T(x) + extra."""

    excess = 1.0
    extra = None
    _DENSE = 32  # N up to this: the dense (N^2 x N^2) operator

    def expected_RXR(self, X):
        return (self.r[:, None] * self.r[None, :])[:, :, None, None] * X + self.excess * self.S[:, :, None, None] * X

    def __call__(self, W):
        out = super().__call__(W)
        return out if self.extra is None else out + self.extra

    def dense_operator(self) -> _np.ndarray:
        """The linear part of T on vec(x) (row-major), in Kronecker form (vec(P x Q^T) = (P kron Q) vec x):

            X kron X - YDZ kron X - X kron YDZ + (Y kron Y) diag(vec(mu mu^T o (r r^T + s S))) (Z kron Z),

        YDZ = Y diag(mu r) Z; the same matrix as :meth:`ExactRecursion.dense_operator` builds column by column.

        Returns
        -------
        (N^2, N^2) ndarray
            The matrix of T_lin on vec(x).
        """
        I = _np.eye(self.N)
        X, Y, Z = (I if t is None else t.T for t in self._t)
        mu = self.mu
        YDZ = Y @ ((mu * self.r)[:, None] * Z)
        coef = _np.outer(mu, mu) * (_np.outer(self.r, self.r) + self.excess * self.S)
        return (_np.kron(X, X) - _np.kron(YDZ, X) - _np.kron(X, YDZ)
                + _np.kron(Y, Y) @ (coef.reshape(-1)[:, None] * _np.kron(Z, Z)))


def _trace_recursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, **kw):
    """The :class:`_TraceRecursion` of an order (``order=``) or a recursion (``recursion=``)."""
    N = _np.asarray(A).shape[0]
    su = _np.ones(N) if regressor == "identity" else regressor_variances(_vec(sigma_u2, N, "sigma_u2"), M, regressor)
    rec = _TraceRecursion(A, C, mu, sigma_v2, su, 1, "gaussian", **kw)  # rec.S = sum_l c_lk c_lm sigma_u,l^4
    if regressor == "gaussian":
        rec.excess = M + 1.0
    elif regressor == "sphere":
        rec.S = (rec.C[:, :, None] * rec.C[:, None, :]).sum(axis=0)
        rec.excess = 1.0 / M - 1.0 / M**2
    else:  # identity: R_k = sum_l c_lk I is deterministic
        rec.excess = 0.0
    return rec


@checked
def multitask_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, w_o, P=None, eta: float = 0.0, regressor: str = "gaussian",
                  iterations: int | None = None) -> MSDResult:
    """The exact network MSD of multitask diffusion LMS (Chen, Richard & Sayed 2014), every node k
    estimating its own w°_k, for iid Gaussian (R_l = sigma_{u,l}^2 I), unit-sphere or identity
    (q-form) regressors:

        psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k) + mu_k eta sum_l rho_kl (w_l - w_k),
        w_k   = sum_l a_lk psi_l,        d_l = u_l w°_l + v_l,

    with C sharing data only between nodes of one task (c_lk > 0 for l != k needs w°_l = w°_k).
    With w~_k = w°_k - w_k the error recursion is linear with a deterministic drift g:

        w~_i = B_i w~_{i-1} - A^T M s_i + g,    B_i = A^T (I - eta M Q) - A^T M R_i,
        g = (I - A^T) w° - eta A^T M r,         r_k = sum_l rho_kl (w°_l - w°_k),

    Q = diag(P 1) - P (kron I_M). The mean m_i = Bbar m_{i-1} + g and the second moment

        W_i = T(W_{i-1}) + (Bbar m_{i-1}) g^T + g (Bbar m_{i-1})^T + g g^T

    (T of :class:`ExactRecursion` for X = A^T (I - eta M Q), Y = A^T, Z = I, with the Gaussian
    fourth moments) are exact. The MSD needs only the block traces Tr W_km, which evolve on their
    own for isotropic regressors (see :func:`isotropic_msd`), so the recursion runs on N x N
    matrices whatever M: from w_{k,-1} = 0 (m_{-1} = w°, Tr W_km = w°_k . w°_m) and at the fixed
    point m = (I - Bbar)^{-1} g, W = T(W) + (Bbar m) g^T + g (Bbar m)^T + g g^T. An A within the
    tasks has (I - A^T) w° = 0; a full A (diffusion LMS run on multitask data with C = I and
    eta = 0) leaves the bias (I - A^T) w° that the compromise between the tasks costs.

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices (column k: node k's weights; A left-stochastic).
    mu, sigma_u2, sigma_v2 : float or array_like
        Steps, regressor and noise variances (a scalar, one value, or one per node); sigma_u2 is
        unused for sphere (R = I/M) and identity regressors.
    M : int
        Number of taps.
    w_o : (N, M) array_like
        Every node's own w°_k (rows), or one (M,) w° for all.
    P : (N, N) array_like, optional
        The regulariser's weights rho_kl >= 0 (row k: node k's, zero diagonal); None: no regulariser.
    eta : float
        Regularisation strength eta >= 0.
    regressor : {"gaussian", "sphere", "identity"}
    iterations : int, optional
        Length of the transient.

    Returns
    -------
    MSDResult
        Steady state (network and per node) and the transient; UnstableError when the mean or the
        mean-square recursion (on the traces) is not stable.
    """
    A, C = _np.asarray(A, float), _np.asarray(C, float)
    N = A.shape[0]
    mu = _vec(mu, N, "mu")
    w_o = _np.asarray(w_o, float)
    w_o = _np.broadcast_to(w_o, (N, M)).copy() if w_o.shape == (M,) else w_o
    if w_o.shape != (N, M) or not _np.isfinite(w_o).all():
        raise ValueError(f"multitask_msd: w_o must be finite, (M,) or (N, M) = ({N}, {M}), got shape {w_o.shape}")
    P = _np.zeros((N, N)) if P is None else _numeric("multitask_msd", "P", P)
    if P.shape != (N, N) or (P < 0).any() or _np.any(_np.diag(P) != 0):
        raise ValueError(f"multitask_msd: P must be N x N ({N}), nonnegative, with a zero diagonal")
    eta = float(_numeric("multitask_msd", "eta", eta))
    if not eta >= 0:
        raise ValueError(f"multitask_msd: eta must be >= 0, got {eta!r}")
    l, k = _np.nonzero((C > 0) & ~_np.eye(N, dtype=bool))
    mixed = _np.flatnonzero(_np.abs(w_o[l] - w_o[k]).max(axis=1, initial=0) > 0) if l.size else _np.zeros(0, int)
    if mixed.size:
        raise ValueError(f"multitask_msd: C[{l[mixed[0]]}, {k[mixed[0]]}] > 0 shares data between nodes of different "
                         "w°; the exact theory needs data shared within a task only")
    X = A.T @ (_np.eye(N) - eta * mu[:, None] * (_np.diag(P.sum(axis=1)) - P))
    X.flags.writeable = False
    rec = _trace_recursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, recursion=_Recursion(X=lambda _A: X, Y="A^T", Z="I"))
    Bbar = X - A.T * (mu * rec.r)[None, :]  # X - A^T diag(mu r)
    _check_radius(Bbar, "mean")
    r = P @ w_o - P.sum(axis=1)[:, None] * w_o
    g = (w_o - A.T @ w_o) - eta * A.T @ (mu[:, None] * r)

    def drift(Bm):  # Tr of E[B_i w~_{i-1}] g^T + g E[B_i w~_{i-1}]^T + g g^T, over M
        return ((Bm @ g.T + g @ Bm.T + g @ g.T) / M)[:, :, None, None]

    rec.extra = drift(Bbar @ _np.linalg.solve(_np.eye(N) - Bbar, g))
    per_node = M * _np.diag(rec.steady()[:, :, 0, 0]).copy()
    rec.extra = None
    trans = None
    if iterations is not None:
        x, m = (w_o @ w_o.T / M)[:, :, None, None], w_o.copy()
        trans = _np.empty(iterations)
        for i in range(iterations):
            Bm = Bbar @ m
            x = rec(x) + drift(Bm)
            m = Bm + g
            trans[i] = M * _np.trace(x[:, :, 0, 0]) / N
    return MSDResult(network=float(per_node.mean()), per_node=per_node, transient=trans)


@checked
def isotropic_msd(A, C, mu, *, sigma_u2, sigma_v2, M: int, regressor: str = "gaussian", order: str = "atc",
                  iterations: int | None = None, w_o=None) -> MSDResult:
    """Tier 3's exact MSD (:func:`exact_msd`) at the cost of an N x N recursion, for iid isotropic
    regressors (Gaussian R_l = sigma_{u,l}^2 I, or unit sphere). Every term of T acts on the node
    indices of the blocks W_km and on each block through W_km, W_km^T and Tr(W_km) I only, so the
    block traces t_km = Tr W_km evolve on their own: x = t / M obeys

        x_i = T_iso(x_{i-1}),   E[R_i X R_i]_km -> (r_k r_m + s sum_l c_lk c_lm sigma_{u,l}^4) x_km

    (s = M + 1, Gaussian; sum_l c_lk c_lm and s = 1/M - 1/M^2 for the sphere, R = I/M), the noise
    sum_l c_lk c_lm sigma_{v,l}^2 sigma_{u,l}^2 as in :class:`ExactRecursion`, from x_{-1} =
    w° . w° / M (w_{k,-1} = 0); MSD_k = M x_kk. The same numbers as :func:`exact_msd`, transient and
    steady state, for any M (e.g. M = 50, where the N M x N M recursion is slow).

    Parameters
    ----------
    A, C : (N, N) array_like
        Combination and data-sharing matrices (A left-stochastic).
    mu, sigma_u2, sigma_v2 : float or array_like
        Steps, regressor and noise variances (a scalar, one value, or one per node).
    M : int
        Number of taps.
    regressor : {"gaussian", "sphere"}
    order : str
        A registered update order with a recursion.
    iterations : int, optional
        Length of the transient (needs ``w_o``).
    w_o : (M,) array_like, optional
        The true w°.

    Returns
    -------
    MSDResult
        The steady state (network and per node) and the transient; UnstableError when T is not
        stable on the traces (necessary, not sufficient: :func:`check_stability` has the radius of
        the whole recursion).
    """
    if regressor not in ("gaussian", "sphere"):
        raise ValueError(f"isotropic_msd: regressor must be 'gaussian' or 'sphere', got {regressor!r}")
    N = _np.asarray(A).shape[0]
    rec = _trace_recursion(A, C, mu, sigma_v2, sigma_u2, M, regressor, order=order)
    per_node = M * _np.diag(rec.steady()[:, :, 0, 0]).copy()
    trans = None
    if iterations is not None:
        w_o = _np.asarray(w_o, float)
        if w_o.shape != (M,):
            raise ValueError(f"isotropic_msd: w_o must have M = {M} entries, got shape {w_o.shape}")
        x = _np.full((N, N, 1, 1), float(w_o @ w_o) / M)
        trans = _np.empty(iterations)
        for i in range(iterations):
            x = rec(x)
            trans[i] = M * _np.trace(x[:, :, 0, 0]) / N
    return MSDResult(network=float(per_node.mean()), per_node=per_node, transient=trans)


__all__ += ["multitask_msd", "isotropic_msd"]
