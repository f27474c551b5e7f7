"""Neighbour tables: rules against brute force, backends against each other, the selective rule (model.md 5 item 7)."""

import numpy as np
import pytest

from diffswarm.stages import neighbors as nb
from diffswarm.stages.diffusion import combine


def _sets(table, r):
    return [set(table.idx[r, k][table.valid[r, k]].tolist()) for k in range(table.idx.shape[1])]


def _brute(x, rule, radius, n_nn):
    N = len(x)
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)
    out = []
    for k in range(N):
        others = [l for l in np.argsort(d[k], kind="stable") if l != k and d[k, l] <= radius]
        out.append(set(others[:n_nn]) if rule == "nearest" else set(others))
    return out


@pytest.mark.parametrize("rule", ["nearest", "radius"])
@pytest.mark.parametrize("backend", ["dense", "cells", "kdtree"])
@pytest.mark.parametrize("M", [2, 3])
def test_tables_match_brute_force(rule, backend, M, rng):
    x = rng.random((3, 120, M)) * 12
    g = nb.geometric(x, rule, 3.0, 4, backend)
    for r in range(3):
        assert _sets(g.table, r) == _brute(x[r], rule, 3.0, 4)
    for r in range(3):
        k = np.broadcast_to(np.arange(120)[:, None], g.table.shape[1:])
        v = g.table.valid[r]
        np.testing.assert_allclose(g.dist[r][v], np.linalg.norm(x[r][g.table.idx[r][v]] - x[r][k[v]], axis=-1))
    assert np.all(np.isinf(g.dist[~g.table.valid]))
    # unused slots point at the node itself, so gathers are always safe
    own = np.broadcast_to(np.arange(120)[None, :, None], g.table.shape)
    assert np.all(g.table.idx[~g.table.valid] == own[~g.table.valid])


@pytest.mark.parametrize("rule", ["nearest", "radius"])
def test_backends_build_identical_tables(rule, rng):
    """Canonical order (nearest: by distance then index; radius: by index): the tables are equal, not just the sets."""
    x = rng.random((2, 400, 2)) * 25
    x[0, 1] = x[0, 0]  # a coincident pair and a distance tie
    x[0, 3] = x[0, 2] + [1.0, 0.0]
    x[0, 4] = x[0, 2] - [1.0, 0.0]
    ref = nb.geometric(x, rule, 2.5, 4, "dense")
    for backend in ("cells", "kdtree"):
        g = nb.geometric(x, rule, 2.5, 4, backend)
        assert np.array_equal(g.table.idx, ref.table.idx) and np.array_equal(g.table.valid, ref.table.valid), backend
        assert np.array_equal(g.dist, ref.dist), backend
    assert nb.choose_backend(nb.DENSE_MAX_NODES) == "dense" and nb.choose_backend(nb.DENSE_MAX_NODES + 1) == "cells"


def test_cells_with_a_far_outlier(rng):
    x = rng.random((1, 300, 3)) * 10
    x[0, 0] = [1e7, -1e7, 3e6]
    assert [_sets(nb.geometric(x, "nearest", 3.0, 4, "cells").table, 0)] == [_brute(x[0], "nearest", 3.0, 4)]


def test_isolated_and_tiny_networks():
    x = np.array([[[0.0, 0.0], [100.0, 0.0]]])
    g = nb.geometric(x, "nearest", 6.0, 4, "dense")
    assert g.table.count.tolist() == [[0, 0]]
    for backend in ("dense", "cells", "kdtree"):
        g1 = nb.geometric(np.zeros((2, 1, 2)), "radius", 6.0, 4, backend)
        assert g1.table.shape == (2, 1, 0)


def test_selective_structure(rng):
    """The global minimiser of sigma^2-hat combines with nobody; the relation is acyclic; mean degree < n_nn."""
    x = rng.random((20, 50, 2)) * 10
    sig2 = rng.random((20, 50))
    g = nb.geometric(x, "nearest", 6.0, 4, "dense")
    sel = nb.selective(g.table, sig2)
    best = sig2.argmin(axis=1)
    assert np.all(sel.count[np.arange(20), best] == 0)
    for r in range(20):  # every edge goes to a strictly smaller sigma^2: a topological order exists
        k = np.broadcast_to(np.arange(50)[:, None], sel.idx.shape[1:])
        v = sel.valid[r]
        assert np.all(sig2[r][sel.idx[r][v]] < sig2[r][k[v]])
    assert sel.count.mean() < 4
    assert set.union(*[s for s in _sets(sel, 0)]) <= set(range(50))
    for a, b in zip(_sets(sel, 0), _sets(g.table, 0)):
        assert a <= b  # the filter is applied after the 4-NN cap


def test_combine_is_bit_stable_under_padding(rng):
    """Unused slots are skipped, so padding a table never changes a neighbourhood sum by a bit."""
    x = rng.random((2, 60, 2)) * 8
    g = nb.geometric(x, "radius", 3.0, 4, "dense")
    vals, wts, own = rng.standard_normal((2, 60, 2)), rng.random(g.table.shape), rng.random((2, 60))
    assert g.table.shape[2] > 0
    pad = nb.Table(np.concatenate([g.table.idx, np.zeros((2, 60, 5), np.int64)], 2),
                   np.concatenate([g.table.valid, np.zeros((2, 60, 5), bool)], 2))
    wpad = np.concatenate([wts, np.full((2, 60, 5), np.nan)], 2)
    assert np.array_equal(combine(vals, g.table, own, wts), combine(vals, pad, own, wpad))


@pytest.mark.parametrize("backend", ["dense", "cells"])
@pytest.mark.parametrize("M", [2, 3])
def test_hint_prunes_but_never_changes_the_table(backend, M, rng):
    """A stale, a wrong and a missing hint all give the table of the exact search."""
    x = rng.random((2, 300, M)) * 15
    prev = nb.geometric(x, "nearest", 3.0, 4, backend).table
    moved = x + rng.normal(0, 0.4, x.shape)
    exact = nb.geometric(moved, "nearest", 3.0, 4, backend)
    wrong = nb.Table(rng.integers(0, 300, prev.idx.shape), prev.valid)
    for hint in (prev, wrong, None):
        g = nb.geometric(moved, "nearest", 3.0, 4, backend, hint)
        assert np.array_equal(g.table.idx, exact.table.idx) and np.array_equal(g.dist, exact.dist)
