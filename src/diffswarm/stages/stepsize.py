"""Step rules for the target estimate (model.md E2, E5-E7, 3.7; section 2.2 step 5).

A rule maps mu_{k,i-1} (rows, N) to mu_{k,i}, given everything a node knows at that point
(:class:`StepContext`: u, d, the a-priori error e, w, x, the noise estimate) and its parameters
as keyword-only arguments. It returns mu_{k,i}, or a :class:`Step` that also carries a gain g_l
(rows, N) on each node's data term wherever it is used (node k adapts with
mu_k sum_l c_lk g_l u_l^T (d_l - u_l w_k)), which is how normalised LMS normalises per neighbour.

A keyword-only parameter is either

- a config field of that name shared by several rules (``mu`` is ``diffusion.mu``; ``alpha``,
  ``beta``, ... are the mobile ``stepsize`` fields), arriving per batch row as a column (rows, 1)
  or per node (rows, N); or
- declared by the rule itself with :func:`~diffswarm.core.constraints.param` (default, constraint,
  doc, per-row flag), the way config fields are; its value lives in the rule's own table of the
  scenario's ``stepsize`` section (TOML ``[stepsize.nlms]`` ``eps = 1e-6``), validated the same on
  static and mobile networks.

``lms_theory=True`` says the LMS theory (model.md 3) describes the rule: only the fixed step. For example::

    @policy("halving")
    def halving(mu_prev, ctx, *, mu_min):
        return np.maximum(0.5 * mu_prev, mu_min)
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core.batch import column, take_rows
from ..core.constraints import Real, param
from ..core.registry import Registry
from ..core.stage import writes
from ..core.vec import dot, sq_norm
from ..errors import ConfigError


class Step(NamedTuple):
    """What a rule may return instead of mu alone: mu (rows, N) and the data gains g (rows, N)."""

    mu: np.ndarray
    gain: np.ndarray | None = None


class StepContext:
    """What node k knows when it chooses its step (rows of the batch, all arrays (rows, N, ...)).

    Attributes
    ----------
    u, d : (rows, N, M), (rows, N) or None
        The row regressors u_{k,i} and data d_k(i) (u-form; None in the q-form).
    q : (rows, N, M) or None
        The q-form's data (noisy target positions or identity-regressor data).
    w : (rows, N, M)
        w_{k,i-1}.
    x : (rows, N, M) or None
        x_{k,i} (None on a static network).
    dn : (rows, N) or None
        The measured range (mobile range model).
    sig2 : (rows, N) or None
        sigma^2-hat_{k,i}, the noise-variance estimate (None where it is not estimated: static networks).
    e, e2, u2 : see the properties.
    """

    def __init__(self, obs, w, x=None, e2=None, sig2=None):
        self.obs, self.w, self.x, self.sig2 = obs, w, x, sig2
        self.u, self.d, self.q, self.dn = obs.u, obs.d, obs.q, obs.dn
        self._e2 = e2

    @property
    def e(self) -> np.ndarray:
        """The a-priori error at the node's own data: d_k - u_k w_{k,i-1} (rows, N), or q_k - w_{k,i-1} (rows, N, M)."""
        return self.d - dot(self.u, self.w) if self.u is not None else self.q - self.w

    @property
    def e2(self) -> np.ndarray:
        """``e_k(i)^2 = |e_k|^2`` (model.md E3), (rows, N)."""
        if self._e2 is None:
            e = self.e
            self._e2 = e * e if e.ndim == 2 else sq_norm(e)
        return self._e2

    @property
    def u2(self) -> np.ndarray:
        """||u_{k,i}||^2 (rows, N); 1 in the q-form (the identity regressor's rows are unit vectors)."""
        return sq_norm(self.u) if self.u is not None else np.ones(self.w.shape[:2])


@dataclass(frozen=True)
class StepRule:
    """A registered step rule: its function, the parameters it declares and whether the LMS theory describes it."""

    name: str
    fn: Callable
    declared: dict  # parameter name -> dataclasses.Field made by param(...)
    lms_theory: bool
    doc: str

    @property
    def parameters(self) -> tuple:
        """Every keyword-only parameter of the function (declared or config fields)."""
        return parameters(self.fn)


STEP_SIZE_POLICIES = Registry("step rule")


def policy(name: str, *, lms_theory: bool = False, **declared):
    """Register a step rule under ``name``.

    Parameters
    ----------
    name : str
        What an algorithm's ``step_size`` names.
    lms_theory : bool
        True only for rules the LMS theory describes (a fixed step).
    **declared
        The rule's own parameters, each ``param(default, constraint, doc, row=...)``; the
        function takes them as keyword-only arguments.

    Returns
    -------
    callable
        A decorator registering ``fn(mu_prev, ctx, *, ...)`` and returning it unchanged; it raises
        TypeError when a declared parameter is not a keyword-only parameter of ``fn``.
    """

    def deco(fn):
        missing = set(declared) - set(parameters(fn))
        if missing:
            raise TypeError(f"step rule {name!r} declares {sorted(missing)} but {fn.__name__} has no such keyword-only parameter")
        STEP_SIZE_POLICIES[name] = StepRule(name, fn, dict(declared), lms_theory, (fn.__doc__ or "").strip())
        return fn

    return deco


def parameters(fn) -> tuple[str, ...]:
    """The keyword-only parameters a rule (or any stage function) asks for.

    Parameters
    ----------
    fn : callable
        The function.

    Returns
    -------
    tuple of str
        Its keyword-only parameter names, in order.
    """
    return tuple(n for n, p in inspect.signature(fn).parameters.items() if p.kind is p.KEYWORD_ONLY)


def rule_arguments(name: str, rows, per_row: dict, fields, tables, field: str) -> dict:
    """The keyword arguments of rule ``name`` on the batch ``rows``.

    Parameters
    ----------
    name : str
        The rule.
    rows : slice or index array
        Its rows of the batch.
    per_row : dict
        The batch's per-row values (``Batch.params``): shared fields by bare name, a declared
        per-row parameter as ``"RULE.NAME"``.
    fields : object or None
        The scenario's shared ``stepsize`` fields (attributes by name), or None.
    tables : RuleValues
        The scenario's rule tables (declared parameters that are not per row).
    field : str
        The config field that named the rule (for the error).

    Returns
    -------
    dict
        name -> value (per-row values as columns (rows, 1) or per node (rows, N)).
    """
    r = STEP_SIZE_POLICIES[name]
    out = {}
    for k in r.parameters:
        if k in r.declared:
            key = f"{name}.{k}"
            out[k] = column(per_row[key][rows]) if key in per_row else tables.get(name, k)
        elif k in per_row:
            out[k] = column(per_row[k][rows])
        elif fields is not None and hasattr(fields, k):
            out[k] = getattr(fields, k)
        else:
            raise ConfigError(field, f"step rule {name!r} needs {k!r}, which this network has no field for "
                              "(declare it with the rule: @policy(name, NAME=param(...)))")
    return out


def declared_units(path: str) -> str | None:
    """The units of a step rule's own parameter 'stepsize.RULE.NAME' (its declaration's, else "1"),
    or None when ``path`` names none.

    Parameters
    ----------
    path : str
        A config path, e.g. 'stepsize.nlms.eps'.

    Returns
    -------
    str or None
        The parameter's units, or None.
    """
    parts = path.split(".")
    if len(parts) != 3 or parts[0] != "stepsize" or parts[1] not in STEP_SIZE_POLICIES:
        return None
    f = STEP_SIZE_POLICIES[parts[1]].declared.get(parts[2])
    return None if f is None else (f.metadata.get("units") or "1")


@policy("fixed", lms_theory=True)
def fixed(mu_prev, ctx: StepContext, *, mu):
    """mu_{k,i} = mu_k (the baseline's constant step; one value per row or per node).

    Parameters
    ----------
    mu_prev : numpy.ndarray
        (B, N) mu_{k,i-1}.
    ctx : StepContext
        What each node knows at this point.
    mu : float or numpy.ndarray
        mu_k, (B, 1) or (B, N).

    Returns
    -------
    numpy.ndarray
        (B, N) mu_{k,i}.
    """
    out = np.empty_like(mu_prev)
    out[...] = mu
    return out


@policy("nlms", eps=param(1e-6, Real(0, lo_open=True), "eps, regularisation of normalised LMS: mu_k / (eps + ||u_l||^2)",
                          row=True, units="regressor power"))
def nlms(mu_prev, ctx: StepContext, *, mu, eps):
    """Normalised LMS: mu_{k,i} = mu_k and each data term normalised by its own regressor,

        psi_k = w_k + mu_k sum_l c_lk u_l^T (d_l - u_l w_k) / (eps + ||u_l||^2),

    i.e. the gain g_l = 1 / (eps + ||u_{l,i}||^2) on node l's data (per neighbour term when data are shared).

    Parameters
    ----------
    mu_prev : numpy.ndarray
        (B, N) mu_{k,i-1}.
    ctx : StepContext
        What each node knows at this point.
    mu : float or numpy.ndarray
        mu_k, (B, 1) or (B, N).
    eps : float or numpy.ndarray
        Regularisation eps, (B, 1).

    Returns
    -------
    Step
        ``mu``: (B, N) mu_{k,i}; ``gain``: (B, N) g_l.
    """
    return Step(fixed(mu_prev, ctx, mu=mu), 1.0 / (eps + ctx.u2))


@policy("distance")
def distance(mu_prev, ctx: StepContext, *, alpha, beta, gamma, mu_min, mu_max, s, far_test):
    """The seed's rule (model.md E2, E6, E7).

    The step of node k at iteration i::

        far_k(i) = ||w_{k,i-1} - x_{k,i}||^2 > s   (far_test "estimate"; "range": (d^n_k)^2 > s)
        mu_{k,i} = min(alpha mu_{k,i-1}, mu_max)                          if far
                 = clip(beta mu_{k,i-1} + gamma e_k(i)^2, mu_min, mu_max)  otherwise

    Parameters
    ----------
    mu_prev : numpy.ndarray
        (B, N) mu_{k,i-1}.
    ctx : StepContext
        What each node knows at this point.
    alpha : float or numpy.ndarray
        Growth factor alpha in the far field, (B, 1).
    beta : float or numpy.ndarray
        Forgetting factor beta in the near field, (B, 1).
    gamma : float or numpy.ndarray
        Error gain gamma, (B, 1).
    mu_min, mu_max : float or numpy.ndarray
        Step bounds, (B, 1).
    s : float or numpy.ndarray
        Far-field threshold on the squared distance, (B, 1).
    far_test : str
        'estimate' (||w_{k,i-1} - x_{k,i}||^2) or 'range' ((d^n_k)^2).

    Returns
    -------
    numpy.ndarray
        (B, N) mu_{k,i}.
    """
    if far_test == "estimate":
        far = sq_norm(ctx.w - ctx.x) > s
    else:
        far = ctx.dn * ctx.dn > s
    grow = np.minimum(alpha * mu_prev, mu_max)
    near = np.clip(beta * mu_prev + gamma * ctx.e2, mu_min, mu_max)
    return np.where(far, grow, near)


@policy("kwong_johnston")
def kwong_johnston(mu_prev, ctx: StepContext, *, beta, gamma, mu_min, mu_max):
    """Kwong-Johnston VSS-LMS (model.md 3.7): mu = clip(beta mu + gamma e^2, mu_min, mu_max) everywhere.

    mu_{k,i} = clip(beta mu_{k,i-1} + gamma e_k(i)^2, mu_min, mu_max)

    Parameters
    ----------
    mu_prev : numpy.ndarray
        (B, N) mu_{k,i-1}.
    ctx : StepContext
        What each node knows at this point.
    beta : float or numpy.ndarray
        Forgetting factor beta, (B, 1).
    gamma : float or numpy.ndarray
        Error gain gamma, (B, 1).
    mu_min, mu_max : float or numpy.ndarray
        Step bounds, (B, 1).

    Returns
    -------
    numpy.ndarray
        (B, N) mu_{k,i}.
    """
    return np.clip(beta * mu_prev + gamma * ctx.e2, mu_min, mu_max)


@writes('mu', 'gain')
def step_sizes(mu, e2, sig2, w, x, obs, faults, *, groups):
    """Step 5: every algorithm's rule on its rows.

    Parameters
    ----------
    mu : (B, N)
        mu_{k,i-1}.
    e2, sig2 : (B, N) or None
        e_k(i)^2 and sigma^2-hat_{k,i} where the composition computes them.
    w, x, obs, faults
        w_{k,i-1}, x_{k,i} (None on static networks), this iteration's observation and availability.
    groups : list
        [(rule function, rows, keyword arguments)].

    Returns
    -------
    dict
        ``mu``: mu_{k,i} (a failed node's stays); ``gain``: the data gains g_l (B, N), or None
        when no rule gives one.
    """
    new = np.empty_like(mu)
    gain = None
    for fn, rows, params in groups:
        ctx = StepContext(obs.select(rows), w[rows], take_rows(x, rows), take_rows(e2, rows), take_rows(sig2, rows))
        out = fn(mu[rows], ctx, **params)
        step = Step(*out) if isinstance(out, tuple) else Step(out)
        new[rows] = step.mu
        if step.gain is not None:
            if gain is None:
                gain = np.ones_like(mu)
            gain[rows] = step.gain
    if faults.alive is not None:
        new = np.where(faults.alive, new, mu)
    return {"mu": new, "gain": gain}
