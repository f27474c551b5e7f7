"""Step-size policies for the target estimate (model.md E2, E5-E7, 3.7; section 2.2 step 5).

A policy maps mu_{k,i-1} (R, N) to mu_{k,i} given the iteration's context. Register a new one with
:func:`policy`; an algorithm names its policy (see :mod:`diffswarm.algorithms`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .vec import sq_norm


@dataclass(frozen=True)
class StepContext:
    e2: np.ndarray  # (R, N) a-priori error e_k(i)^2 at the node's own data
    w: np.ndarray  # (R, N, M) w_{k,i-1}
    x: np.ndarray  # (R, N, M) x_{k,i}
    dn: np.ndarray  # (R, N) measured range


STEP_SIZE_POLICIES: dict[str, Callable] = {}


def policy(name):
    def deco(fn):
        STEP_SIZE_POLICIES[name] = fn
        return fn

    return deco


@policy("fixed")
def fixed(mu_prev, ctx: StepContext, cfg):
    """mu_{k,i} = mu (the baseline's constant step)."""
    return np.full_like(mu_prev, cfg.diffusion.mu)


@policy("distance")
def distance(mu_prev, ctx: StepContext, cfg):
    """The seed's rule (model.md E2, E6, E7).

    far_k(i) = ||w_{k,i-1} - x_{k,i}||^2 > s   (far_test "estimate"; "range": (d^n_k)^2 > s)
    mu_{k,i} = min(alpha mu_{k,i-1}, mu_max)                          if far
             = clip(beta mu_{k,i-1} + gamma e_k(i)^2, mu_min, mu_max)  otherwise
    """
    p = cfg.stepsize
    if p.far_test == "estimate":
        far = sq_norm(ctx.w - ctx.x) > p.s
    else:
        far = ctx.dn * ctx.dn > p.s
    grow = np.minimum(p.alpha * mu_prev, p.mu_max)
    near = np.clip(p.beta * mu_prev + p.gamma * ctx.e2, p.mu_min, p.mu_max)
    return np.where(far, grow, near)


@policy("kwong_johnston")
def kwong_johnston(mu_prev, ctx: StepContext, cfg):
    """Kwong-Johnston VSS-LMS (model.md 3.7): mu = clip(beta mu + gamma e^2, mu_min, mu_max) everywhere."""
    p = cfg.stepsize
    return np.clip(p.beta * mu_prev + p.gamma * ctx.e2, p.mu_min, p.mu_max)
