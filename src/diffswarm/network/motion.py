"""The motion law (model.md 1.4, E14-E16; section 2.2 step 8).

v_{k,i+1} = xi1 h(w_{k,i} - x_{k,i}) + xi2 v^g_{k,i} + xi3 delta_{k,i} [+ xi_g g_{k,i}/||g_{k,i}||]
x_{k,i+1} = x_{k,i} + dt v_{k,i+1}
delta_{k,i} = sum_{l in G_k\\{k}} (||x_l - x_k|| - r) (x_l - x_k)/||x_l - x_k||     (spacing spring)
g_{k,i}     = -sum_{l in G_k\\{k}} (sigma^2_l - sigma^2_k) (x_l - x_k)/||x_l - x_k|| (toward less noise)
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .neighbors import _rows
from .vec import norm


def pull(y, h: str, s_h: float):
    """h(y): 'unit' y/||y|| (seed); 'saturated' y if ||y|| <= s_h else s_h y/||y||. h(0) := 0."""
    n = norm(y)
    safe = np.where(n > 0, n, 1.0)
    if h == "unit":
        scale = np.where(n > 0, 1.0 / safe, 0.0)
    elif h == "saturated":
        scale = np.where(n > s_h, s_h / safe, 1.0)
    else:
        raise ValueError(f"unknown pull {h!r}")
    return y * scale[..., None]


def _springs(x, geom, r, scalar, mode):
    R, N, M = x.shape
    fi, fv = geom.table.flat()
    return kernels.spring_sum(_rows(x), fi, fv, float(r), _rows(scalar), mode).reshape(R, N, M)


def spacing(x, geom, r: float, normalize: bool = False):
    """delta_{k,i} over the geometric neighbours (plain sum; optionally / |G_k\\{k}|)."""
    delta = _springs(x, geom, r, np.zeros(x.shape[:2]), 0)
    if normalize:
        delta = delta / np.maximum(geom.table.count, 1)[..., None]
    return delta


def noise_gradient(x, geom, sig2):
    """g_{k,i} = -sum_l (sigma^2_l - sigma^2_k) (x_l - x_k)/||x_l - x_k||."""
    return _springs(x, geom, 0.0, sig2, 1)


def velocity(w, x, vg, geom, sig2, m):
    """v_{k,i+1} from the new estimates w_{k,i}, v^g_{k,i} and positions x_{k,i}; ``m`` is config.motion."""
    v = m.xi1 * pull(w - x, m.h, m.s_h) + m.xi2 * vg + m.xi3 * spacing(x, geom, m.r, m.normalize_spacing)
    if m.xi_g > 0:
        v = v + m.xi_g * pull(noise_gradient(x, geom, sig2), "unit", 1.0)
    return v
