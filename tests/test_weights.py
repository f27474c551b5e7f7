"""Combination rules (model.md section 4): left-stochastic, supported on the neighbourhood, Perron vectors."""

import numpy as np
import pytest

from diffswarm.stages import neighbors as nb
from diffswarm.stages.weights import COMBINATION_RULES, as_matrix, combination_weights


def _graph(rng, N=12):
    while True:
        x = rng.random((1, N, 2))
        g = nb.geometric(x, "radius", 0.45, N, "dense")
        A = as_matrix(*combination_weights("uniform", g.table), g.table)
        if np.all(np.linalg.matrix_power((A > 0).astype(float), N) > 0):  # connected
            return g.table


def _perron(A):
    vals, vecs = np.linalg.eig(A)
    p = np.real(vecs[:, np.argmin(np.abs(vals - 1))])
    return p / p.sum()


@pytest.mark.parametrize("name", list(COMBINATION_RULES))
def test_left_stochastic_and_supported(name, rng):
    table = _graph(rng)
    var = rng.uniform(0.1, 2.0, (1, 12))
    A = as_matrix(*combination_weights(name, table, var), table)
    np.testing.assert_allclose(A.sum(axis=0), 1.0, atol=1e-14)
    assert np.all(A >= -1e-15)
    support = as_matrix(*combination_weights("uniform", table), table) > 0
    assert np.all(A[~support] == 0)


def test_perron_vectors(rng):
    table = _graph(rng)
    n = table.count[0] + 1.0
    var = rng.uniform(0.1, 2.0, (1, 12))
    p = _perron(as_matrix(*combination_weights("uniform", table), table))
    np.testing.assert_allclose(p, n / n.sum(), atol=1e-12)
    for name in ("metropolis", "max_degree"):
        p = _perron(as_matrix(*combination_weights(name, table), table))
        np.testing.assert_allclose(p, 1 / 12, atol=1e-12)
    p = _perron(as_matrix(*combination_weights("hastings", table, var), table))
    np.testing.assert_allclose(p, (1 / var[0]) / (1 / var[0]).sum(), atol=1e-12)


def test_variance_rules_need_variances(rng):
    with pytest.raises(ValueError, match="needs per-node variances"):
        combination_weights("hastings", _graph(rng))
