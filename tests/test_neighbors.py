"""Neighbour tables: rules against brute force, backends against each other, the selective rule (model.md 5 item 7)."""

import numpy as np
import pytest

from diffswarm.stages import neighbors as nb
from diffswarm.stages.diffusion import combine


def _sets(table, r):
    idx, valid = table.padded()
    return [set(idx[r, k][valid[r, k]].tolist()) for k in range(table.N)]


def _padded_dist(g):
    """The distances in the table's padded layout (+inf on unused slots)."""
    t = g.table
    K = int(t.sizes.max()) if t.n_slots else 0
    out = np.full((t.B * t.N, K), np.inf)
    row = np.repeat(np.arange(t.B * t.N), t.sizes)
    out[row, np.arange(t.n_slots) - t.start[row]] = g.dist
    return out.reshape(t.B, t.N, K)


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
    v = g.table.valid
    np.testing.assert_allclose(g.dist[v], np.linalg.norm(g.table.gather(x)[v] - g.table.own(x)[v], axis=-1))
    assert np.all(np.isinf(g.dist[~v]))
    assert np.all(g.table.gather(np.arange(3 * 120).reshape(3, 120)) // 120 == g.table.own(np.arange(3 * 120).reshape(3, 120)) // 120)
    if rule == "radius":  # one slot per link: memory proportional to the links, not N x (largest degree)
        assert v.all() and g.table.n_slots == sum(len(s) for r in range(3) for s in _brute(x[r], rule, 3.0, 4))
    else:
        assert g.table.n_slots == 3 * 120 * 4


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
        for a, b in zip(g.table.csr(), ref.table.csr()):
            assert np.array_equal(a, b), backend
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
        assert g1.table.n_slots == 0 and g1.table.count.shape == (2, 1)


def test_selective_structure(rng):
    """The global minimiser of sigma^2-hat combines with nobody; the relation is acyclic; mean degree < n_nn."""
    x = rng.random((20, 50, 2)) * 10
    sig2 = rng.random((20, 50))
    g = nb.geometric(x, "nearest", 6.0, 4, "dense")
    sel = nb.selective(g.table, sig2)
    best = sig2.argmin(axis=1)
    assert np.all(sel.count[np.arange(20), best] == 0)
    v = sel.valid  # every edge goes to a strictly smaller sigma^2: a topological order exists
    assert np.all(sel.gather(sig2)[v] < sel.own(sig2)[v])
    assert sel.count.mean() < 4
    assert set.union(*[s for s in _sets(sel, 0)]) <= set(range(50))
    for a, b in zip(_sets(sel, 0), _sets(g.table, 0)):
        assert a <= b  # the filter is applied after the 4-NN cap


def test_combine_is_bit_stable_under_padding(rng):
    """Unused slots are skipped, so a padded layout of the same table never changes a neighbourhood
    sum by a bit (the CSR radius table against its padded form with 5 spare slots per node)."""
    x = rng.random((2, 60, 2)) * 8
    g = nb.geometric(x, "radius", 3.0, 4, "dense")
    vals, own = rng.standard_normal((2, 60, 2)), rng.random((2, 60))
    idx, valid = g.table.padded()
    assert idx.shape[2] > 0 and not valid.all()  # degrees differ: the padded form has unused slots
    wts = rng.random(idx.shape)
    pad = nb.Table.from_padded(np.concatenate([idx, np.zeros((2, 60, 5), np.int64)], 2),
                               np.concatenate([valid, np.zeros((2, 60, 5), bool)], 2))
    wpad = np.concatenate([np.where(valid, wts, np.nan), np.full((2, 60, 5), np.nan)], 2).reshape(-1)
    assert np.array_equal(combine(vals, g.table, own, wts[valid]), combine(vals, pad, own, wpad))


def test_select_and_slots_keep_each_rows_table(rng):
    """A sub-batch's table (select) is each row's table renumbered; slots() finds the same slots."""
    x = rng.random((4, 40, 2)) * 8
    t = nb.geometric(x, "radius", 2.5, 4, "dense").table
    for rows in (slice(1, 3), np.array([3, 0]), np.array([2])):
        sub, slots = t.select(rows), t.slots(rows)
        ids = np.arange(4)[rows]
        assert sub.B == ids.size and np.array_equal(sub.valid, t.valid[slots])
        for j, r in enumerate(ids):
            assert _sets(sub, j) == _sets(t, r)
        vals = rng.random((4, 40))
        assert np.array_equal(sub.gather(vals[ids]), t.gather(vals)[slots])


@pytest.mark.parametrize("backend", ["dense", "cells"])
@pytest.mark.parametrize("M", [2, 3])
def test_hint_prunes_but_never_changes_the_table(backend, M, rng):
    """A stale, a wrong and a missing hint all give the table of the exact search."""
    x = rng.random((2, 300, M)) * 15
    prev = nb.geometric(x, "nearest", 3.0, 4, backend).table
    moved = x + rng.normal(0, 0.4, x.shape)
    exact = nb.geometric(moved, "nearest", 3.0, 4, backend)
    wrong = nb.Table.from_padded(rng.integers(0, 300, (2, 300, 4)), prev.padded()[1])
    for hint in (prev, wrong, None):
        g = nb.geometric(moved, "nearest", 3.0, 4, backend, hint)
        assert np.array_equal(g.table.nbr, exact.table.nbr) and np.array_equal(g.dist, exact.dist)


@pytest.mark.parametrize("rule", ["nearest", "radius"])
@pytest.mark.parametrize("backend", ["dense", "cells", "kdtree"])
def test_symmetry_flag_and_the_component_metric(rule, backend, rng):
    """Radius tables (and what failures leave of them) are symmetric, nearest and selective ones
    not; the component metric, which joins each link of a symmetric table once, matches scipy."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from diffswarm.core.record import largest_component

    x = rng.random((3, 80, 2)) * 14
    t = nb.geometric(x, rule, 2.2, 2, backend).table
    idx, valid = t.padded()
    mutual = all(((idx[r] == k) & valid[r])[l].any() for r in range(3) for k in range(80) for l in idx[r, k][valid[r, k]])
    assert t.symmetric == (rule == "radius") and (mutual or rule == "nearest")
    alive = rng.random((3, 80)) > 0.2
    cut = nb.available(t, alive)
    assert cut.symmetric == t.symmetric and not nb.selective(t, rng.random((3, 80))).symmetric
    got = largest_component(*cut.csr(), alive, cut.symmetric)
    idx, valid = cut.padded()
    for r in range(3):
        k, j = np.nonzero(valid[r])
        g = coo_matrix((np.ones(k.size), (k, idx[r][k, j])), shape=(80, 80))
        _, lab = connected_components(g, directed=False)
        assert got[r] == np.bincount(lab[alive[r]]).max() / alive[r].sum()


def test_graph_tables_are_symmetric():
    from diffswarm.stages.graph import table_of

    adj = np.zeros((5, 5), bool)
    for k, l in ((0, 1), (1, 2), (3, 4)):
        adj[k, l] = adj[l, k] = True
    t = table_of(adj, 2)
    assert t.symmetric and [sorted(s) for s in _sets(t, 1)] == [[1], [0, 2], [1], [4], [3]]


def test_identity_weights_combine_to_the_values_themselves(rng):
    """A = I (the zero view of identity_weights): every combine kernel skips the neighbour sums."""
    from diffswarm.stages.diffusion import combine_both
    from diffswarm.stages.weights import identity_weights

    x = rng.random((2, 60, 2)) * 8
    t = nb.geometric(x, "radius", 2.0, 4).table
    psi, psi_v = rng.standard_normal((2, 60, 2)), rng.standard_normal((2, 60, 2))
    a = identity_weights(t)
    assert t.n_slots > 0 and np.array_equal(combine(psi, t, *a), psi)
    w, v = combine_both(psi, psi_v, t, *a)
    assert np.array_equal(w, psi) and np.array_equal(v, psi_v)
