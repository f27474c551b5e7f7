"""The motion law (model.md 1.4, E14-E16; section 2.2 step 8).

v_{k,i+1} = xi1 h(w_{k,i} - x_{k,i}) + xi2 v^g_{k,i} + xi3 delta_{k,i} [+ xi_g g_{k,i}/||g_{k,i}||]
x_{k,i+1} = x_{k,i} + dt v_{k,i+1}
h(y) = y/||y|| ('unit', the seed) or y if ||y|| <= s_h else s_h y/||y|| ('saturated', Tu & Sayed); h(0) := 0
delta_{k,i} = sum_{l in G_k\\{k}} (||x_l - x_k|| - r) (x_l - x_k)/||x_l - x_k||     (spacing spring)
g_{k,i}     = -sum_{l in G_k\\{k}} (sigma^2_l - sigma^2_k) (x_l - x_k)/||x_l - x_k|| (toward less noise)

The sums run over the geometric neighbourhood G (sensing, not communication: model.md E15).
All weights are per batch row. A node that is not ``alive`` (the failure models' hook; None:
every node moves) stops (``failed = "stop"``: x stays, v = 0) or drifts at its last velocity
(``"drift"``), and live nodes no longer keep their spacing to it (a wreck leaves the swarm).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..core.stage import writes
from ..core.vec import rows
from .neighbors import Geometry, available

PULLS = ("unit", "saturated")


def move(w, x, vg, geom, sig2, *, xi1, xi2, xi3, xi_g, dt, r, s_h, h, normalize_spacing):
    """(v_{k,i+1}, x_{k,i+1}) from the new estimates w_{k,i}, v^g_{k,i} and positions x_{k,i}.

    xi1 ... s_h: (B,) per row; h: 'unit' or 'saturated'; normalize_spacing: divide delta by ``|G_k| - 1``.

    v_{k,i+1} = xi1 h(w_{k,i} - x_{k,i}) + xi2 v^g_{k,i} + xi3 delta_{k,i} [+ xi_g g_{k,i}/||g_{k,i}||]
    x_{k,i+1} = x_{k,i} + dt v_{k,i+1}

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) target estimates w_{k,i}.
    x : numpy.ndarray
        (B, N, M) positions x_{k,i}.
    vg : numpy.ndarray
        (B, N, M) centroid-velocity estimates v^g_{k,i}.
    geom : Geometry
        The geometric neighbourhoods G_{k,i} and their distances.
    sig2 : numpy.ndarray
        (B, N) noise variances sigma^2_k(i) (for the g term).
    xi1, xi2, xi3, xi_g : numpy.ndarray
        (B,) weights of the target pull, velocity alignment, spacing and noise-gradient terms.
    dt : numpy.ndarray
        (B,) time step.
    r : numpy.ndarray
        (B,) desired spacing r.
    s_h : numpy.ndarray
        (B,) saturation distance of the 'saturated' pull.
    h : str
        'unit' or 'saturated'.
    normalize_spacing : bool
        Divide delta by ``|G_k| - 1``.

    Returns
    -------
    v : numpy.ndarray
        (B, N, M) velocities v_{k,i+1}.
    x : numpy.ndarray
        (B, N, M) positions x_{k,i+1}.
    """
    B, N, M = x.shape
    v, xn = motion_rows(rows(w), rows(x), rows(vg), *geom.table.csr(), geom.dist, rows(sig2),
                        xi1, xi2, xi3, xi_g, r, h == "saturated", s_h, normalize_spacing, dt, N)
    return v.reshape(B, N, M), xn.reshape(B, N, M)


@njit(parallel=True, cache=True, nogil=True)
def motion_rows(w, x, vg, start, nbr, valid, dist, sig2, xi1, xi2, xi3, xi_g, r, saturate, s_h, normalize, dt, N):
    """The motion law for every flat row b = q N + k (batch row q):

    v_b = xi1 h(w_b - x_b) + xi2 v^g_b + xi3 delta_b [+ xi_g g_b/||g_b||],   x_b <- x_b + dt v_b
    delta_b = sum_l (||x_l - x_b|| - r)(x_l - x_b)/||x_l - x_b||  (optionally / ``|G_b|``)
    g_b = -sum_l (sig2_l - sig2_b)(x_l - x_b)/||x_l - x_b||;  coincident neighbours are skipped.
    ``dist`` (L,) holds ||x_l - x_b|| per slot from the neighbour search; the weights are (B,) per
    batch row. Returns (v_new, x_new).

    Parameters
    ----------
    w : numpy.ndarray
        (B*N, M) target estimates w_b.
    x : numpy.ndarray
        (B*N, M) positions x_b.
    vg : numpy.ndarray
        (B*N, M) centroid-velocity estimates v^g_b.
    start, nbr, valid : numpy.ndarray
        The geometric table in CSR form (see :meth:`Table.csr`).
    dist : numpy.ndarray
        (L,) ||x_l - x_b|| per slot.
    sig2 : numpy.ndarray
        (B*N,) noise variances sigma^2_b.
    xi1, xi2, xi3, xi_g : numpy.ndarray
        (B,) weights per batch row (xi_g <= 0 disables the g term).
    r : numpy.ndarray
        (B,) desired spacing r.
    saturate : bool
        Use the saturated pull h (else the unit pull).
    s_h : numpy.ndarray
        (B,) saturation distance.
    normalize : bool
        Divide delta by the number of used slots.
    dt : numpy.ndarray
        (B,) time step.
    N : int
        Nodes per batch row.

    Returns
    -------
    v_new : numpy.ndarray
        (B*N, M) velocities v_{k,i+1}.
    x_new : numpy.ndarray
        (B*N, M) positions x_{k,i+1}.
    """
    B, M = x.shape
    v = np.empty((B, M))
    xn = np.empty((B, M))
    for b in prange(B):
        q = b // N
        ny = 0.0
        for m in range(M):
            y = w[b, m] - x[b, m]
            ny += y * y
        ny = np.sqrt(ny)
        if ny == 0.0:
            ph = 0.0
        elif saturate and ny <= s_h[q]:
            ph = 1.0
        elif saturate:
            ph = s_h[q] / ny
        else:
            ph = 1.0 / ny
        cnt = 0
        gn = 0.0
        xg = xi_g[q]
        rq = r[q]
        for m in range(M):
            v[b, m] = 0.0
            xn[b, m] = 0.0  # holds g until the end
        for s in range(start[b], start[b + 1]):
            if valid[s]:
                cnt += 1
                l = nbr[s]
                dl = dist[s]
                if dl > 0:
                    for m in range(M):
                        v[b, m] += (dl - rq) * (x[l, m] - x[b, m]) / dl
                        if xg > 0:
                            xn[b, m] += -(sig2[l] - sig2[b]) * (x[l, m] - x[b, m]) / dl
        scale = xi3[q] / max(cnt, 1) if normalize else xi3[q]
        for m in range(M):
            gn += xn[b, m] * xn[b, m]
        gn = np.sqrt(gn)
        for m in range(M):
            vm = xi1[q] * ((w[b, m] - x[b, m]) * ph) + xi2[q] * vg[b, m] + scale * v[b, m]
            if xg > 0 and gn > 0:
                vm += xg * (xn[b, m] / gn)
            v[b, m] = vm
            xn[b, m] = x[b, m] + dt[q] * vm
    return v, xn


@writes('v_next', 'x_next')
def motion(w, x, v, vg, geom, rank_var, faults, *, xi1, xi2, xi3, xi_g, dt, r, s_h, h, normalize_spacing, failed="stop"):
    """Step 8: v_{k,i+1} and x_{k,i+1}; a node that is not alive stops or drifts (``failed``).

    v_{k,i+1} = xi1 h(w_{k,i} - x_{k,i}) + xi2 v^g_{k,i} + xi3 delta_{k,i} [+ xi_g g_{k,i}/||g_{k,i}||],
    x_{k,i+1} = x_{k,i} + dt v_{k,i+1} (see :func:`move`).

    Parameters
    ----------
    w : numpy.ndarray
        (B, N, M) target estimates w_{k,i}.
    x : numpy.ndarray
        (B, N, M) positions x_{k,i}.
    v : numpy.ndarray
        (B, N, M) current velocities v_{k,i} (kept by drifting failed nodes).
    vg : numpy.ndarray
        (B, N, M) centroid-velocity estimates v^g_{k,i}.
    geom : Geometry
        The geometric neighbourhoods G_{k,i}.
    rank_var : numpy.ndarray
        (B, N) noise variances sigma^2_k(i).
    faults : Availability
        The iteration's failures (``alive``: (B, N) bool or None).
    xi1, xi2, xi3, xi_g, dt, r, s_h : numpy.ndarray
        (B,) per-row weights and constants, as in :func:`move`.
    h : str
        'unit' or 'saturated'.
    normalize_spacing : bool
        Divide delta by ``|G_k| - 1``.
    failed : str, optional
        'stop' (x stays, v = 0) or 'drift' (keeps v) for nodes that are not alive.

    Returns
    -------
    dict
        ``v_next``, ``x_next``: (B, N, M) v_{k,i+1} and x_{k,i+1}.
    """
    alive = faults.alive
    if alive is not None:  # the spacing law among live nodes only
        t = available(geom.table, alive)
        geom = Geometry(t, np.where(t.valid, geom.dist, np.inf))
    v_next, x_next = move(w, x, vg, geom, rank_var, xi1=xi1, xi2=xi2, xi3=xi3, xi_g=xi_g, dt=dt, r=r, s_h=s_h, h=h,
                          normalize_spacing=normalize_spacing)
    if alive is not None:
        dead = ~alive[..., None]
        if failed == "drift":
            v_next = np.where(dead, v, v_next)
            x_next = np.where(dead, x + np.reshape(dt, (-1, 1, 1)) * v, x_next)
        else:
            x_next = np.where(dead, x, x_next)
            v_next = np.where(dead, 0.0, v_next)
    return {"v_next": v_next, "x_next": x_next}
