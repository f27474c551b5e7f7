"""The initial state (model.md E14, 2.1): x_{k,0}, v_{k,0}, w_{k,-1}, v^g_{k,-1}.

Draw order of run j's generator (child j of SeedSequence(seed)), whatever the placement:
N x M uniforms for the positions (spent even when the positions come from a file or from the
fixed stream, so the velocities and the noise never depend on the placement), then N x M normals
for the velocity directions, then the noise of the iterations.

- ``box``: x = c - L/2 + L U, U ~ U([0, 1]^M): the cube of side L = ``size`` centred at c
  (default c = L/2 in every coordinate: the seed's [0, 10]^M).
- ``disc``: uniform in the disc (ball in 3-D) of diameter ``size`` centred at c, from the same M
  uniforms per node: radius (L/2) U_0^{1/M}, azimuth 2 pi U_1 (and cos(polar angle) = 2 U_2 - 1).
- ``file``: an N x M array from ``.npy`` or CSV, the same in every run.

``draw = "fixed"`` takes the uniforms from a stream shared by all runs
(:func:`~diffswarm.core.rng.shared_generator` of ``initial.seed``), so every run starts from the
same geometry and differs in its velocities and noise only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.inputs import read_matrix
from ..core.rng import shared_generator
from ..core.vec import norm
from ..errors import ConfigError

PLACEMENTS = ("box", "disc", "file")


def positions(U: np.ndarray, *, placement: str, centre, size: float, file_positions=None) -> np.ndarray:
    """x_{k,0} (runs, N, M) from uniforms U (runs, N, M).

    Parameters
    ----------
    U : numpy.ndarray
        (runs, N, M) uniforms on [0, 1), one row per run.
    placement : str
        'box', 'disc' or 'file'.
    centre : sequence of float
        Centre c (M,); empty: c = size/2 in every coordinate.
    size : float
        Side L of the box, or diameter of the disc.
    file_positions : numpy.ndarray, optional
        (N, M) positions of the 'file' placement.

    Returns
    -------
    numpy.ndarray
        (runs, N, M) initial positions x_{k,0}.
    """
    M = U.shape[-1]
    c = np.full(M, size / 2.0) if len(centre) == 0 else np.asarray(centre, float)
    if placement == "box":
        return (c - size / 2.0) + size * U
    if placement == "disc":
        radius = (size / 2.0) * U[..., 0] ** (1.0 / M)
        az = 2 * np.pi * U[..., 1]
        if M == 2:
            unit = np.stack([np.cos(az), np.sin(az)], axis=-1)
        else:
            cz = 2 * U[..., 2] - 1
            sz = np.sqrt(1 - cz * cz)
            unit = np.stack([sz * np.cos(az), sz * np.sin(az), cz], axis=-1)
        return c + radius[..., None] * unit
    return np.broadcast_to(file_positions, U.shape).copy()


def read_positions(path: str, N: int, M: int, base_dir: Path | None = None) -> np.ndarray:
    """An N x M array of initial positions from a .npy or CSV file, validated.

    Parameters
    ----------
    path : str
        The .npy or CSV file.
    N : int
        Nodes.
    M : int
        Dimension.
    base_dir : pathlib.Path, optional
        Directory a relative ``path`` is resolved against.

    Returns
    -------
    numpy.ndarray
        (N, M) finite positions.

    Raises
    ------
    ConfigError
        When the file is unreadable, of the wrong shape or not finite.
    """
    x = read_matrix(path, "initial.file", base_dir)
    if x.shape != (N, M):
        raise ConfigError("initial.file", f"must hold network.nodes x network.dim = {N} x {M} positions, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ConfigError("initial.file", "positions must be finite")
    return x


def initial_draws(gens, N: int, M: int):
    """(U, Z) of every run, in run order: the placement uniforms (runs, N, M), then the velocity normals (runs, N, M).

    Parameters
    ----------
    gens : sequence of numpy.random.Generator
        One generator per run.
    N : int
        Nodes.
    M : int
        Dimension.

    Returns
    -------
    U : numpy.ndarray
        (runs, N, M) placement uniforms.
    Z : numpy.ndarray
        (runs, N, M) standard normals for the velocity directions.
    """
    U = np.stack([g.random((N, M)) for g in gens])
    Z = np.stack([g.standard_normal((N, M)) for g in gens])
    return U, Z


def fixed_uniforms(seed: int, N: int, M: int) -> np.ndarray:
    """The placement uniforms (N, M) of ``draw = "fixed"``: one stream for all runs.

    Parameters
    ----------
    seed : int
        Seed of the shared stream (``initial.seed``).
    N : int
        Nodes.
    M : int
        Dimension.

    Returns
    -------
    numpy.ndarray
        (N, M) uniforms on [0, 1).
    """
    return shared_generator(seed).random((N, M))


def velocities(Z: np.ndarray, *, speed: float) -> np.ndarray:
    """v_{k,0}: random directions (normalised normals) of the given speed.

    v_{k,0} = speed Z_k / ||Z_k||

    Parameters
    ----------
    Z : numpy.ndarray
        (runs, N, M) standard normals.
    speed : float
        Initial speed ||v_{k,0}||.

    Returns
    -------
    numpy.ndarray
        (runs, N, M) initial velocities v_{k,0}.
    """
    v = Z.copy()
    v *= speed / norm(v)[..., None]
    return v


def estimates(shape, *, w) -> np.ndarray:
    """w_{k,-1}: zero ([]), or the given point for every node.

    Parameters
    ----------
    shape : tuple of int
        Output shape, e.g. (runs, N, M).
    w : sequence of float
        The initial estimate (M,), or empty for zero.

    Returns
    -------
    numpy.ndarray
        The initial estimates w_{k,-1}, of shape ``shape``.
    """
    if len(w) == 0:
        return np.zeros(shape)
    return np.broadcast_to(np.asarray(w, float), shape).copy()
