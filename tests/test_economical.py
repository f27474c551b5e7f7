"""The communication-saving orders (stages/economical.py): each reduces to ATC where it should, bit
for bit; one iteration of each matches a plain per-node loop; their traffic has its closed form;
their random choices have the right frequencies and are common to the algorithms and batches of a
run; censored diffusion holds each link's copy as received."""

import numpy as np
import pytest

import diffswarm
from diffswarm import presets
from diffswarm.errors import ConfigError
from diffswarm.stages import channel, draws, economical
from diffswarm.stages.graph import table_of
from diffswarm.static import resolve

STATIC = presets.static().replace(**{"simulation.runs": 2, "simulation.iterations": 30, "simulation.theory": False})
SHARED = STATIC.replace(**{"diffusion.share_data": True})
SWARM = presets.paper().replace(**{"simulation.runs": 1, "simulation.iterations": 15, "simulation.snapshots": []})


def _run(cfg, algs, **changes):
    return diffswarm.simulate_static(cfg.replace(**{"simulation.algorithms": algs, **changes}))


def _curves(ds, alg, names=None):
    names = names or [n for n, v in ds.data_vars.items() if "algorithm" in v.dims]
    return {n: ds[n].sel(algorithm=alg).values for n in names}


def _equal(ds, a, b, names=None):
    ca, cb = _curves(ds, a, names), _curves(ds, b, names)
    return all(np.array_equal(ca[n], cb[n], equal_nan=True) for n in ca)


def _degrees(cfg):
    adj = np.asarray(resolve(cfg).adjacency) != 0
    np.fill_diagonal(adj, False)
    return adj.sum(axis=0)


# ----------------------------------------------------------------------------------------------
# where they are ATC


def test_the_orders_that_reduce_to_atc_are_atc_bit_for_bit():
    ds = _run(SHARED, ["atc", "partial", "reduced", "censored"], **{
        "orders.partial.entries": 2, "orders.reduced.neighbours": 9, "orders.censored.threshold": 0.0})
    for alg in ("partial", "reduced", "censored"):  # L = M, m >= every degree, tau = 0; the traffic too
        assert _equal(ds, "atc", alg), alg


def test_on_a_swarm_they_reduce_to_atc_bit_for_bit_and_the_others_run():
    algs = ["atc", "partial", "reduced", "censored", "compressed", "doubly-compressed", "single-neighbour"]
    ds = diffswarm.simulate(SWARM.replace(**{"simulation.algorithms": algs, "orders.partial.entries": 2,
                                             "orders.reduced.neighbours": 10}))
    for alg in ("partial", "reduced", "censored"):  # positions, velocities, v^g, traffic: everything
        assert _equal(ds, "atc", alg), alg
    assert all(np.isfinite(ds.msd.sel(algorithm=a).values).all() for a in algs[4:])
    q = diffswarm.simulate(SWARM.replace(**{"simulation.algorithms": algs[4:], "sensing.model": "position"}))
    assert np.isfinite(q.msd.values).all()  # the q-form's gradients q_l - w


def test_single_neighbour_at_random_is_reduced_with_one_neighbour():
    ds = _run(SHARED, ["reduced", "single-neighbour"], **{"orders.reduced.neighbours": 1})
    assert _equal(ds, "reduced", "single-neighbour")


def test_doubly_compressed_with_every_gradient_entry_is_compressed_and_without_data_sharing_too():
    full = _run(SHARED, ["compressed", "doubly-compressed"], **{"orders.doubly_compressed.gradient_entries": 2})
    assert _equal(full, "compressed", "doubly-compressed")
    local = _run(STATIC, ["compressed", "doubly-compressed"])  # C = I: no gradient travels
    assert _equal(local, "compressed", "doubly-compressed")
    shared = _run(SHARED, ["compressed", "doubly-compressed"])
    assert not _equal(shared, "compressed", "doubly-compressed", ["msd"])


def test_more_entries_than_the_estimate_has_names_the_field():
    for path in ("orders.partial.entries", "orders.compressed.entries", "orders.doubly_compressed.gradient_entries"):
        alg = {"partial": "partial", "compressed": "compressed", "doubly_compressed": "doubly-compressed"}[path.split(".")[1]]
        with pytest.raises(ConfigError, match=path.replace(".", r"\.") + r".*<= M = 2"):
            _run(STATIC, [alg], **{path: 3})


def test_a_learned_combination_is_refused():
    with pytest.raises(ConfigError, match=r"diffusion\.combination"):
        STATIC.replace(**{"simulation.algorithms": ["partial"], "diffusion.combination": "adaptive_relative_variance"})


# ----------------------------------------------------------------------------------------------
# traffic


def test_traffic_has_its_closed_form():
    N, M = 10, 2
    deg = _degrees(STATIC).sum()  # directed links
    ds = _run(STATIC, ["atc", "partial", "compressed", "reduced"], **{"orders.reduced.neighbours": 1})
    atc, part, comp, red = (_curves(ds, a, channel.TRAFFIC) for a in ("atc", "partial", "compressed", "reduced"))
    L = 1  # partial: L scalars of psi per sender instead of M (the adapt step's exchange as ATC's)
    assert np.array_equal(part["scalars_broadcast"] - atc["scalars_broadcast"], np.full(30, N * (L - M)))
    assert np.array_equal(part["scalars_unicast"] - atc["scalars_unicast"], np.full(30, deg * (L - M)))
    assert np.array_equal(part["transmissions_unicast"], atc["transmissions_unicast"])
    # compressed without data sharing: one broadcast of M_w = 1 entries per node, nothing else
    assert np.array_equal(comp["scalars_broadcast"], np.full(30, N * 1.0))
    assert np.array_equal(comp["transmissions_broadcast"], np.full(30, float(N)))
    assert np.array_equal(comp["scalars_unicast"], np.full(30, float(deg)))
    assert np.array_equal(comp["bits_broadcast"], 64 * comp["scalars_broadcast"])
    # reduced with m = 1: one directed link per node on unicast links
    assert np.array_equal(red["transmissions_unicast"] - atc["transmissions_unicast"], np.full(30, float(N - deg)))
    assert np.array_equal(red["scalars_unicast"] - atc["scalars_unicast"], np.full(30, float(M * (N - deg))))


def test_compressed_traffic_with_returned_gradients():
    N, M = 10, 2
    deg = float(_degrees(SHARED).sum())
    ds = _run(SHARED, ["compressed", "doubly-compressed"], **{"orders.compressed.entries": 2,
                                                               "orders.doubly_compressed.gradient_entries": 1})
    c, d = _curves(ds, "compressed", channel.TRAFFIC), _curves(ds, "doubly-compressed", channel.TRAFFIC)
    # the broadcast of M_w entries, then one gradient back on every consulted link (M, or M_grad = 1)
    assert np.all(c["transmissions_broadcast"] == N + deg) and np.all(c["scalars_broadcast"] == N * 2 + deg * M)
    assert np.all(c["transmissions_unicast"] == 2 * deg) and np.all(c["scalars_unicast"] == deg * 2 + deg * M)
    assert np.all(d["scalars_broadcast"] == N * 1 + deg * 1) and np.all(d["scalars_unicast"] == deg * 1 + deg * 1)


def test_bits_follow_what_each_message_holds():
    N, M, b = 10, 2, 8
    deg = float(_degrees(SHARED).sum())
    cfg = SHARED.replace(**{"communication.bits": b, "communication.range": 4.0, "communication.quantise": ["w", "d"]})
    ds = _run(cfg, ["atc", "partial", "compressed"])
    atc, part, comp = (_curves(ds, a, channel.TRAFFIC) for a in ("atc", "partial", "compressed"))
    # partial: L = 1 entry of psi at b bits instead of M; the data exchange as ATC's
    assert np.array_equal(part["bits_broadcast"] - atc["bits_broadcast"], np.full(30, b * N * (1.0 - M)))
    # compressed: M_w = 1 entry of w, and the returned gradients (as data, "d"), all at b bits
    assert np.array_equal(comp["bits_broadcast"], np.full(30, b * (N * 1.0 + deg * M)))
    assert np.array_equal(comp["bits_unicast"], np.full(30, b * (deg * 1.0 + deg * M)))


def test_censored_with_a_large_threshold_sends_only_at_its_first_iteration():
    N, M = 10, 2
    deg = float(_degrees(STATIC).sum())
    ds = _run(STATIC, ["atc", "censored"], **{"orders.censored.threshold": 1e9})
    atc, cen = _curves(ds, "atc", channel.TRAFFIC), _curves(ds, "censored", channel.TRAFFIC)
    assert all(cen[k][0] == atc[k][0] for k in channel.TRAFFIC)  # everyone's first message
    assert np.all(atc["transmissions_broadcast"][1:] - cen["transmissions_broadcast"][1:] == N)
    assert np.all(atc["scalars_broadcast"][1:] - cen["scalars_broadcast"][1:] == N * M)
    assert np.all(atc["scalars_unicast"][1:] - cen["scalars_unicast"][1:] == deg * M)


# ----------------------------------------------------------------------------------------------
# one iteration against a plain per-node loop


def _capture(cfg, alg, **changes):
    """The state before and after the diffuse stage at every iteration."""
    cfg = cfg.replace(**{"simulation.algorithms": [alg], **changes})
    name = diffswarm.algorithms.ALGORITHMS[alg].order
    seen = []

    def before(w, obs, mu, order_state, i, rows, table):
        seen.append({"w": w.copy(), "u": obs.u.copy(), "d": obs.d.copy(), "mu": mu.copy(), "i": i, "rows": rows,
                     "table": table, "state": {k: v.copy() for k, v in order_state.get(name, {}).items()}})
        return {}

    def after(w, order_state, traffic):
        seen[-1].update(new=w.copy(), new_state={k: v.copy() for k, v in order_state.get(name, {}).items()},
                        traffic={k: v.copy() for k, v in traffic.items()})
        return {}

    diffswarm.simulate_static(cfg, stages={"before": {"diffuse": before}, "after": {"diffuse": after}})
    net = resolve(cfg)
    adj = np.asarray(net.adjacency) != 0
    np.fill_diagonal(adj, False)
    return seen, np.asarray(net.A), np.asarray(net.C), adj


def _psi(s, C, adj):
    """ATC's adapt step, node by node."""
    w, u, d, mu = s["w"], s["u"], s["d"], s["mu"]
    B, N, M = w.shape
    psi = np.empty_like(w)
    for b in range(B):
        for k in range(N):
            g = np.zeros(M)
            for l in [k] + list(np.flatnonzero(adj[k])):
                g += C[l, k] * u[b, l] * (d[b, l] - u[b, l] @ w[b, k])
            psi[b, k] = w[b, k] + mu[b, k] * g
    return psi


def _smallest(values, n):
    """The positions of the n smallest values (a plain sort)."""
    return set(np.argsort(values, kind="stable")[:n].tolist())


def _entries(s, tag, B, N, M, L):
    """The entries each node sends: the L smallest of its counter-based uniforms."""
    key = draws.run_keys(s["rows"])
    U = channel.node_uniforms(key, channel._counter(s["i"], 0, tag), N, M)
    h = np.zeros((B, N, M))
    for b in range(B):
        for k in range(N):
            h[b, k, list(_smallest(U[b, k], L))] = 1.0
    return h


def _link_uniforms(s, N):
    """{(b, k, l): the uniform of link l -> k}."""
    t = s["table"]
    U = channel.slot_uniforms(t.start, t.nbr, N, draws.run_keys(s["rows"]), channel._counter(s["i"], 0, draws.NEIGHBOURS_TAG))
    owner = np.repeat(np.arange(t.B * N), t.sizes)
    return {(o // N, o % N, l % N): U[j] for j, (o, l) in enumerate(zip(owner, t.nbr))}


@pytest.mark.parametrize("selection", ["sequential", "random"])
def test_partial_is_the_per_node_loop(selection):
    seen, A, C, adj = _capture(SHARED.replace(**{"data.taps": 3, "data.w_o": [1.0, -0.5, 0.3]}), "partial",
                               **{"orders.partial.entries": 2, "orders.partial.selection": selection})
    s = seen[3]
    B, N, M = s["w"].shape
    psi = _psi(s, C, adj)
    if selection == "random":
        h = _entries(s, draws.ENTRIES_TAG, B, N, M, 2)
    else:
        h = np.zeros((B, N, M))
        h[:, :, [(3 * 2 + j) % M for j in range(2)]] = 1.0
    ref = np.empty_like(psi)
    for b in range(B):
        for k in range(N):
            ref[b, k] = A[k, k] * psi[b, k] + sum(A[l, k] * (h[b, l] * psi[b, l] + (1 - h[b, l]) * psi[b, k])
                                                  for l in np.flatnonzero(adj[k]))
    assert np.max(np.abs(ref - s["new"])) < 1e-12


@pytest.mark.parametrize("alg", ["compressed", "doubly-compressed"])
def test_compressed_is_the_per_node_loop(alg):
    seen, A, C, adj = _capture(SHARED.replace(**{"data.taps": 3, "data.w_o": [1.0, -0.5, 0.3]}), alg,
                               **{"orders.compressed.entries": 2, "orders.doubly_compressed.entries": 2,
                                  "orders.doubly_compressed.gradient_entries": 1})
    s = seen[3]
    w, u, d, mu = s["w"], s["u"], s["d"], s["mu"]
    B, N, M = w.shape
    h = _entries(s, draws.ENTRIES_TAG, B, N, M, 2)
    hg = _entries(s, draws.GRADIENT_TAG, B, N, M, 1) if alg == "doubly-compressed" else np.ones((B, N, M))
    ref = np.empty_like(w)
    for b in range(B):
        psi = np.empty((N, M))
        for k in range(N):
            own = u[b, k] * (d[b, k] - u[b, k] @ w[b, k])
            g = C[k, k] * own
            for l in np.flatnonzero(adj[k]):
                at = h[b, k] * w[b, k] + (1 - h[b, k]) * w[b, l]  # k's entries, l's for the others
                q = u[b, l] * (d[b, l] - u[b, l] @ at)
                g += C[l, k] * (hg[b, l] * q + (1 - hg[b, l]) * own)
            psi[k] = w[b, k] + mu[b, k] * g
        for k in range(N):
            ref[b, k] = A[k, k] * psi[k] + sum(A[l, k] * (h[b, l] * w[b, l] + (1 - h[b, l]) * psi[k])
                                               for l in np.flatnonzero(adj[k]))
    assert np.max(np.abs(ref - s["new"])) < 1e-12


@pytest.mark.parametrize("alg, changes", [("reduced", {"orders.reduced.neighbours": 2}),
                                          ("single-neighbour", {"orders.single.criterion": "random"}),
                                          ("single-neighbour", {"orders.single.criterion": "weight"})])
def test_reduced_and_single_neighbour_are_the_per_node_loop(alg, changes):
    seen, A, C, adj = _capture(SHARED, alg, **changes)
    s = seen[3]
    B, N, M = s["w"].shape
    psi = _psi(s, C, adj)
    m = changes.get("orders.reduced.neighbours", 1)
    U = _link_uniforms(s, N)
    ref, senders, links = np.empty_like(psi), np.zeros(B), np.zeros(B)
    for b in range(B):
        heard = set()
        for k in range(N):
            nbrs = np.flatnonzero(adj[k])
            if changes.get("orders.single.criterion") == "weight":
                take = {int(nbrs[np.argmax(A[nbrs, k])])}  # the first largest a_lk
            else:
                take = {int(nbrs[j]) for j in _smallest(np.array([U[b, k, l] for l in nbrs]), m)}
            heard |= take
            links[b] += len(take)
            ref[b, k] = A[k, k] * psi[b, k] + sum(A[l, k] * (psi[b, l] if l in take else psi[b, k]) for l in nbrs)
        senders[b] = len(heard)
    assert np.max(np.abs(ref - s["new"])) < 1e-12
    t = s["traffic"]  # ATC's data exchange (every node to every neighbour), then psi on the links taken
    deg = adj.sum()
    assert np.array_equal(t["transmissions_broadcast"], N + senders)
    assert np.array_equal(t["scalars_broadcast"], N * (M + 1) + M * senders)
    assert np.array_equal(t["transmissions_unicast"], deg + links)
    assert np.array_equal(t["scalars_unicast"], deg * (M + 1) + M * links)


def test_censored_is_the_per_node_loop():
    seen, A, C, adj = _capture(SHARED, "censored", **{"orders.censored.threshold": 1e-4, "simulation.iterations": 40})
    tau = 1e-4
    mixed = 0
    for s in seen[1:]:
        B, N, M = s["w"].shape
        psi = _psi(s, C, adj)
        last, held = s["state"]["last"], s["state"]["held"].copy()
        send = np.sum((psi - last) ** 2, axis=2) > tau
        mixed += send.any() and (~send).any()
        ref = np.empty_like(psi)
        for b in range(B):
            for k in range(N):
                acc = A[k, k] * psi[b, k]
                for l in np.flatnonzero(adj[k]):
                    if send[b, l]:
                        held[b, k, l] = psi[b, l]
                    acc = acc + A[l, k] * held[b, k, l]
                ref[b, k] = acc
        assert np.max(np.abs(ref - s["new"])) < 1e-12
        got = s["new_state"]["held"]
        assert np.array_equal(np.isnan(got), np.isnan(held)) and np.nanmax(np.abs(got - held)) < 1e-12
        assert np.nanmax(np.abs(s["new_state"]["last"] - np.where(send[..., None], psi, last))) < 1e-12
    assert mixed >= 5  # iterations where some nodes sent and others did not


def test_censored_keeps_each_links_noisy_copy_until_the_next_message():
    var = 0.01
    cfg = SHARED.replace(**{"communication.noise_w": var, "simulation.runs": 4})
    seen, A, C, adj = _capture(cfg, "censored", **{"orders.censored.threshold": 1e9, "simulation.iterations": 6})
    psi0 = _psi(seen[0], C, adj)
    held = seen[0]["new_state"]["held"]
    for s in seen[1:]:  # nobody sends again: every copy stays as it arrived, noise and all
        assert np.array_equal(s["new_state"]["held"], held, equal_nan=True)
    B, N, M = psi0.shape
    err = np.array([held[b, k, l] - psi0[b, l] for b in range(B) for k in range(N) for l in np.flatnonzero(adj[k])])
    n = err.size
    assert abs(err.var() - var) < 4 * var * np.sqrt(2.0 / n)  # the link noise of the first exchange
    s = seen[-1]
    psi = _psi(s, C, adj)
    ref = np.array([[A[k, k] * psi[b, k] + sum(A[l, k] * held[b, k, l] for l in np.flatnonzero(adj[k])) for k in range(N)]
                    for b in range(B)])
    assert np.max(np.abs(ref - s["new"])) < 1e-12


# ----------------------------------------------------------------------------------------------
# the random choices


def _draws(i, B=2):
    return draws.Draws(np.array([12345, 987654321], dtype=np.uint64)[:B], i)


def test_random_entries_are_uniform_subsets():
    T, B, N, M, L = 1500, 2, 4, 5, 2
    h = np.array([economical.random_entries(_draws(i), draws.ENTRIES_TAG, B, N, M, np.full(B, L)) for i in range(T)])
    assert (h.sum(axis=3) == L).all()
    n = T * B * N
    f = h.reshape(n, M).mean(axis=0)
    p = L / M
    assert np.all(np.abs(f - p) < 4 * np.sqrt(p * (1 - p) / n)), f
    pair = (h[..., 0] & h[..., 1]).mean()  # two given entries together: L (L - 1) / (M (M - 1))
    p2 = L * (L - 1) / (M * (M - 1))
    assert abs(pair - p2) < 4 * np.sqrt(p2 * (1 - p2) / n)


@pytest.mark.parametrize("m", [1, 2])
def test_random_neighbours_are_uniform_subsets(m):
    T, B, N = 1500, 2, 5
    table = table_of(np.ones((N, N)) - np.eye(N), B)  # every node has 4 neighbours
    keep = np.array([economical.chosen_neighbours(_draws(i), table, np.full(B, m)) for i in range(T)])
    per_node = keep.reshape(T, B * N, N - 1)
    assert (per_node.sum(axis=2) == m).all()
    f, p, n = keep.mean(axis=0), m / (N - 1), T
    assert np.all(np.abs(f - p) < 4 * np.sqrt(p * (1 - p) / n)), f


def test_the_orders_draw_the_channels_key_common_to_the_algorithms_and_batches_of_a_run():
    keys = []

    def spy(channel, rows):
        keys.append((channel.key.copy(), draws.run_keys(rows)))
        return {}

    diffswarm.simulate_static(STATIC.replace(**{"communication.noise_w": 1e-3, "simulation.iterations": 2}),
                              stages={"before": {"diffuse": spy}})
    assert all(np.array_equal(a, b) for a, b in keys)
    cfg = STATIC.replace(**{"simulation.runs": 4, "orders.partial.selection": "random", "orders.reduced.neighbours": 2,
                            "simulation.algorithms": ["partial", "reduced"]})
    together = diffswarm.simulate_static(cfg.replace(**{"simulation.algorithms": ["atc", "partial", "reduced"]}), keep_runs=True)
    apart = diffswarm.simulate_static(cfg, keep_runs=True, chunk_runs=1)
    for alg in ("partial", "reduced"):
        assert np.array_equal(together.msd_run.sel(algorithm=alg).values, apart.msd_run.sel(algorithm=alg).values)
