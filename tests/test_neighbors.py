"""Neighbour tables: rules against brute force, backends against each other, the selective rule (model.md 5 item 7)."""

import numpy as np
import pytest

from diffswarm.network import neighbors as nb
from diffswarm.network.diffusion import slot_sum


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
@pytest.mark.parametrize("backend", ["dense", "kdtree"])
@pytest.mark.parametrize("M", [2, 3])
def test_tables_match_brute_force(rule, backend, M, rng):
    x = rng.random((3, 120, M)) * 12
    g = nb.geometric(x, rule, 3.0, 4, backend)
    for r in range(3):
        assert _sets(g.table, r) == _brute(x[r], rule, 3.0, 4)
    np.testing.assert_allclose(g.dist[g.table.valid], np.linalg.norm(g.disp[g.table.valid], axis=-1))
    assert np.all(np.isinf(g.dist[~g.table.valid]))
    # unused slots point at the node itself, so gathers are always safe
    own = np.broadcast_to(np.arange(120)[None, :, None], g.table.shape)
    assert np.all(g.table.idx[~g.table.valid] == own[~g.table.valid])


def test_auto_backend_is_kdtree_above_threshold(rng):
    x = rng.random((1, nb.DENSE_MAX_NODES + 50, 2)) * 20
    a = nb.geometric(x, "nearest", 2.0, 4, "auto")
    b = nb.geometric(x, "nearest", 2.0, 4, "dense")
    assert _sets(a.table, 0) == _sets(b.table, 0)


def test_isolated_and_tiny_networks():
    x = np.array([[[0.0, 0.0], [100.0, 0.0]]])
    g = nb.geometric(x, "nearest", 6.0, 4, "dense")
    assert g.table.count.tolist() == [[0, 0]]
    g1 = nb.geometric(np.zeros((2, 1, 2)), "radius", 6.0, 4, "kdtree")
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


def test_slot_sum_is_bit_stable_under_padding(rng):
    a = rng.standard_normal((4, 30, 9, 2))
    padded = np.concatenate([a, np.zeros((4, 30, 7, 2))], axis=2)
    assert np.array_equal(slot_sum(a), slot_sum(padded))
