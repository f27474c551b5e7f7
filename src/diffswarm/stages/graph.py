"""Fixed-graph neighbourhoods (static networks, model.md 3): random geometric graphs and given
adjacency matrices, validated, as neighbour tables (:class:`~diffswarm.stages.neighbors.Table`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.inputs import read_matrix
from ..errors import ConfigError
from .neighbors import Table


def random_geometric_graph(N: int, radius: float, seed: int, attempts: int = 1000) -> tuple[np.ndarray, np.ndarray]:
    """(adjacency, positions) of a connected random geometric graph: nodes uniform in [0, 1]^2,
    linked when within ``radius``; attempt a draws from SeedSequence(seed, spawn_key=(a,)).

    Parameters
    ----------
    N : int
        Nodes.
    radius : float
        Link radius in the unit square.
    seed : int
        Root seed.
    attempts : int, optional
        Draws tried before giving up.

    Returns
    -------
    adjacency : numpy.ndarray
        (N, N) bool, symmetric, zero diagonal.
    positions : numpy.ndarray
        (N, 2) node positions.

    Raises
    ------
    ConfigError
        When no draw is connected.
    """
    for a in range(attempts):
        x = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(a,))).random((N, 2))
        adj = np.linalg.norm(x[:, None] - x[None], axis=-1) <= radius
        np.fill_diagonal(adj, False)
        if connected(adj):
            return adj, x
    raise ConfigError("graph.radius", f"no connected graph of {N} nodes with radius {radius:g} in {attempts} attempts; use a larger radius")


def connected(adj: np.ndarray) -> bool:
    """Whether the graph of an adjacency matrix is connected (depth-first search from node 0).

    Parameters
    ----------
    adj : numpy.ndarray
        (N, N) bool adjacency.

    Returns
    -------
    bool
        True when every node is reachable from node 0.
    """
    N = adj.shape[0]
    seen = np.zeros(N, bool)
    seen[0] = True
    frontier = [0]
    while frontier:
        k = frontier.pop()
        for l in np.flatnonzero(adj[k] & ~seen):
            seen[l] = True
            frontier.append(l)
    return bool(seen.all())


def load_adjacency(inline, file: str, base_dir: Path | None = None) -> np.ndarray:
    """A validated adjacency (square, 0/1, symmetric, connected) from a file (.npy or CSV) or inline rows.

    Parameters
    ----------
    inline : sequence of sequences or None
        The matrix's rows, used when ``file`` is empty.
    file : str
        Path of a .npy or CSV file ('' for none).
    base_dir : pathlib.Path, optional
        Directory a relative ``file`` is resolved against.

    Returns
    -------
    numpy.ndarray
        (N, N) bool adjacency with a zero diagonal.

    Raises
    ------
    ConfigError
        When the matrix is missing, unreadable or invalid.
    """
    if file:
        adj = read_matrix(file, "graph.adjacency_file", base_dir, booleans=True)
        where = "graph.adjacency_file"
    elif inline:
        try:
            adj = np.array(inline, float)
        except ValueError:
            raise ConfigError("graph.adjacency", "rows must all have the same length") from None
        where = "graph.adjacency"
    else:
        raise ConfigError("graph.adjacency", "kind 'adjacency' needs graph.adjacency or graph.adjacency_file")
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1]:
        raise ConfigError(where, f"must be a square matrix, got shape {adj.shape}")
    if not np.all((adj == 0) | (adj == 1)):
        raise ConfigError(where, "entries must be 0 or 1")
    if not np.array_equal(adj, adj.T):
        raise ConfigError(where, "must be symmetric (an undirected graph)")
    adj = adj.astype(bool)
    np.fill_diagonal(adj, False)
    if not connected(adj):
        raise ConfigError(where, "the graph is not connected")
    return adj


def table_of(adj: np.ndarray, B: int = 1) -> Table:
    """The neighbour table (index order) of an adjacency matrix, repeated for B rows.

    Parameters
    ----------
    adj : numpy.ndarray
        (N, N) bool adjacency.
    B : int, optional
        Batch rows.

    Returns
    -------
    Table
        Symmetric, all-valid table of ``N_k\\{k}`` over B x N flat rows.
    """
    N = adj.shape[0]
    k, l = np.nonzero(adj)  # row-major: by k, then l (index order)
    sizes = np.bincount(k, minlength=N)
    return Table.from_rows(np.tile(sizes, B), np.tile(l, B), B, N, symmetric=True)
