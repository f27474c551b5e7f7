"""What a study's numbers say: paired differences (common random numbers) and Pareto fronts.

Run j of every point and algorithm uses the draws of child j of SeedSequence(seed): the same
initial positions, velocities and noise. A difference between two points or two algorithms is
therefore best estimated run by run, d_j = x_j(a) - x_j(b); its standard error comes from the
spread of d_j, which is far smaller than sqrt(se_a^2 + se_b^2) when the runs are positively
correlated.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..core.stats import SIGN_CONVENTION, paired_difference, paired_z, run_se
from ..errors import ConfigError


def difference(ds: xr.Dataset, variable: str, dim: str, a, b) -> xr.Dataset:
    """The paired difference ``variable`` at ``dim = a`` minus at ``dim = b``, run by run:
    ``mean``, ``se`` (standard error of the paired mean), ``n`` (the runs it is taken over),
    ``se_unpaired`` (what independent runs would give) and ``z = mean / se`` (NaN where the SE is
    zero up to rounding). ``ds`` must come from ``open_study(..., runs=True)``.

    The sign is the one convention of diffswarm (:data:`diffswarm.core.stats.SIGN_CONVENTION`,
    also in the result's ``sign_convention`` attribute): the first named (``a``) minus the second
    (``b``), so a negative mean says ``a`` is lower. d_j = x_j(a) - x_j(b) over the n runs where
    both are present; mean = (1/n) sum_j d_j, se = std(d_j) / sqrt(n)
    (:func:`diffswarm.core.stats.paired_difference`).

    Parameters
    ----------
    ds : xarray.Dataset
        A study opened with per-run values (``<variable>_run`` over (..., run)).
    variable : str
        The variable, without the ``_run`` suffix (e.g. ``"msd"``).
    dim : str
        The dimension compared along (an axis of the study, or ``algorithm``).
    a, b
        The two values of ``dim``.

    Returns
    -------
    xarray.Dataset
        ``mean``, ``se``, ``n``, ``se_unpaired`` and ``z`` over the remaining dimensions of the
        variable; attributes ``sign_convention``, ``first`` (a) and ``second`` (b).
    """
    name = f"{variable}_run"
    if name not in ds:
        have = [v[:-4] for v in ds.data_vars if v.endswith("_run")]
        raise ConfigError("variable", f"must be one of {', '.join(have)}, got {variable!r}" if have else
                          "needs the per-run values: open the study with open_study(..., runs=True)")
    if dim not in ds[name].dims:
        raise ConfigError("dim", f"must be one of {', '.join(ds[name].dims)}, got {dim!r}")
    x = ds[name]
    for label, v in (("a", a), ("b", b)):
        if v not in list(x[dim].values):
            raise ConfigError(label, f"must be a value of {dim} ({', '.join(map(str, x[dim].values))}), got {v!r}")
    xa, xb = x.sel({dim: a}, drop=True), x.sel({dim: b}, drop=True)
    xb = xb.transpose(*xa.dims)
    axis = xa.dims.index("run")
    dims = tuple(k for k in xa.dims if k != "run")
    mean, se, n = paired_difference(xa.values, xb.values, axis)
    unpaired = np.sqrt(run_se(xa.values, axis) ** 2 + run_se(xb.values, axis) ** 2)
    z = np.asarray(paired_z(mean, se))  # a zero SE (identical runs) decides nothing: z = NaN
    coords = {k: c for k, c in xa.coords.items() if "run" not in c.dims}
    sign = f"{variable}({dim}={a}) - {variable}({dim}={b}); {SIGN_CONVENTION}"
    return xr.Dataset({"mean": (dims, mean, {"long_name": f"run mean of {variable}({dim}={a}) - {variable}({dim}={b})",
                                             "sign_convention": sign}),
                       "se": (dims, se, {"long_name": "standard error of the paired differences"}),
                       "n": (dims, n, {"long_name": "runs in the paired difference (both values present)"}),
                       "se_unpaired": (dims, unpaired, {"long_name": "standard error if the runs were independent"}),
                       "z": (dims, z, {"long_name": "mean / se"})}, coords=coords,
                      attrs={"sign_convention": SIGN_CONVENTION, "first": str(a), "second": str(b)})


def pareto_front(cost, error) -> np.ndarray:
    """Mask of the points no other point beats on both ``cost`` and ``error`` (lower is better;
    a point with a non-finite value is never on the front).

    Parameters
    ----------
    cost : array_like
        Cost of each point (e.g. messages per iteration); flattened.
    error : array_like
        Error of each point (e.g. steady MSD), the same size.

    Returns
    -------
    numpy.ndarray of bool
        Flat mask, True on the front.
    """
    cost, error = np.asarray(cost, float).ravel(), np.asarray(error, float).ravel()
    ok = np.isfinite(cost) & np.isfinite(error)
    front = np.zeros(cost.shape, bool)
    order = np.lexsort((error, cost))  # by cost, ties by error
    best = np.inf
    for k in order:
        if ok[k] and error[k] < best:
            front[k] = True
            best = error[k]
    return front


__all__ = ["difference", "pareto_front"]
