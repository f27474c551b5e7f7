"""Step-size policies for the target estimate (model.md E2, E5-E7, 3.7; section 2.2 step 5).

A policy maps mu_{k,i-1} (rows, N) to mu_{k,i}, given what the iteration has sensed
(:class:`StepContext`) and its parameters as keyword-only arguments. Parameters are named as the
config fields they come from (``stepsize.alpha`` -> ``alpha``, ``diffusion.mu`` -> ``mu``) and
arrive per batch row, as columns (rows, 1) or per-node arrays (rows, N), so one call serves rows
with different values. Register a new policy with :func:`policy`; an algorithm names its policy
(see :mod:`diffswarm.algorithms`).

    @policy("halving")
    def halving(mu_prev, ctx, *, mu_min):
        return np.maximum(0.5 * mu_prev, mu_min)
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
import numpy as np

from ..core.batch import take_rows
from ..core.registry import Registry

from ..core.vec import sq_norm


@dataclass(frozen=True)
class StepContext:
    e2: np.ndarray  # (rows, N) a-priori error e_k(i)^2 at the node's own data
    w: np.ndarray  # (rows, N, M) w_{k,i-1}
    x: np.ndarray | None  # (rows, N, M) x_{k,i} (None on a static network)
    dn: np.ndarray | None  # (rows, N) measured range (None on a static network)


STEP_SIZE_POLICIES = Registry("step-size policy")
policy = STEP_SIZE_POLICIES.register  # the decorator: @policy("name")


def parameters(fn) -> tuple[str, ...]:
    """The keyword-only parameters a policy (or any stage function) asks for."""
    return tuple(n for n, p in inspect.signature(fn).parameters.items() if p.kind is p.KEYWORD_ONLY)


@policy("fixed")
def fixed(mu_prev, ctx: StepContext, *, mu):
    """mu_{k,i} = mu_k (the baseline's constant step; one value per row or per node)."""
    out = np.empty_like(mu_prev)
    out[...] = mu
    return out


@policy("distance")
def distance(mu_prev, ctx: StepContext, *, alpha, beta, gamma, mu_min, mu_max, s, far_test):
    """The seed's rule (model.md E2, E6, E7).

    far_k(i) = ||w_{k,i-1} - x_{k,i}||^2 > s   (far_test "estimate"; "range": (d^n_k)^2 > s)
    mu_{k,i} = min(alpha mu_{k,i-1}, mu_max)                          if far
             = clip(beta mu_{k,i-1} + gamma e_k(i)^2, mu_min, mu_max)  otherwise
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
    """Kwong-Johnston VSS-LMS (model.md 3.7): mu = clip(beta mu + gamma e^2, mu_min, mu_max) everywhere."""
    return np.clip(beta * mu_prev + gamma * ctx.e2, mu_min, mu_max)


def step_sizes(mu, e2, w, x, obs, faults, *, groups):
    """Step 5: every algorithm's policy on its rows. ``groups``: [(policy, rows, params)]. A failed
    node's step size stays."""
    new = np.empty_like(mu)
    for fn, rows, params in groups:
        ctx = StepContext(e2=take_rows(e2, rows), w=w[rows], x=take_rows(x, rows), dn=take_rows(obs.dn, rows))
        new[rows] = fn(mu[rows], ctx, **params)
    if faults.alive is not None:
        new = np.where(faults.alive, new, mu)
    return {"mu": new}
