"""The motion law (model.md 1.4, E14-E16; section 2.2 step 8).

v_{k,i+1} = xi1 h(w_{k,i} - x_{k,i}) + xi2 v^g_{k,i} + xi3 delta_{k,i} [+ xi_g g_{k,i}/||g_{k,i}||]
x_{k,i+1} = x_{k,i} + dt v_{k,i+1}
h(y) = y/||y|| ('unit', the seed) or y if ||y|| <= s_h else s_h y/||y|| ('saturated', Tu & Sayed); h(0) := 0
delta_{k,i} = sum_{l in G_k\\{k}} (||x_l - x_k|| - r) (x_l - x_k)/||x_l - x_k||     (spacing spring)
g_{k,i}     = -sum_{l in G_k\\{k}} (sigma^2_l - sigma^2_k) (x_l - x_k)/||x_l - x_k|| (toward less noise)

The sums run over the geometric neighbourhood G (sensing, not communication: model.md E15), in the
compiled kernel :func:`diffswarm.network.kernels.motion_rows`.
"""

from __future__ import annotations

from . import kernels
from .vec import rows


def move(w, x, vg, geom, sig2, m):
    """(v_{k,i+1}, x_{k,i+1}) from the new estimates w_{k,i}, v^g_{k,i} and positions x_{k,i}; ``m`` is config.motion."""
    R, N, M = x.shape
    fi, fv = geom.table.flat()
    v, xn = kernels.motion_rows(rows(w), rows(x), rows(vg), fi, fv, geom.dist.reshape(R * N, -1), rows(sig2),
                                m.xi1, m.xi2, m.xi3, m.xi_g,
                                m.r, m.h == "saturated", m.s_h, m.normalize_spacing, m.dt)
    return v.reshape(R, N, M), xn.reshape(R, N, M)
