"""Incremental LMS (Lopes & Sayed 2007) on static networks: its exact theory against the simulation
within Monte Carlo error, the engine against a plain per-node loop on the engine's own noise stream
(with and without failures and adversaries), the Hamiltonian cycle (found, given, refused) and the CLI."""

import numpy as np
import pytest

import diffswarm
from diffswarm import presets, theory
from diffswarm.algorithms import ALGORITHMS, Algorithm, register
from diffswarm.core.rng import NoiseStream, run_generators
from diffswarm.errors import ConfigError
from diffswarm.stages.incremental import check_cycle, cycle_msd, hamiltonian_cycle, network_cycle

N = 8
RING = np.roll(np.eye(N), 1, axis=1) + np.roll(np.eye(N), -1, axis=1)
GRAPH = np.clip(RING + np.roll(np.eye(N), 3, axis=1) + np.roll(np.eye(N), -3, axis=1), 0, 1)  # a ring with chords
MU = [0.03, 0.05, 0.04, 0.06, 0.02, 0.05, 0.03, 0.04]
SU = [1.0, 0.8, 1.2, 1.0, 0.9, 1.1, 1.0, 0.7]
SV = [0.1, 0.05, 0.2, 0.1, 0.15, 0.08, 0.1, 0.12]
BASE = presets.static().replace(**{
    "graph.kind": "adjacency", "graph.adjacency": GRAPH.tolist(), "data.taps": 2, "data.w_o": [0.6, -0.8],
    "diffusion.mu": MU, "data.sigma_u2": SU, "data.sigma_v2": SV,
    "simulation.algorithms": ["incremental"], "simulation.runs": 80, "simulation.iterations": 300})


def _within(sim, th, se, k=4.0):
    return np.abs(np.asarray(sim) - np.asarray(th)) < k * np.asarray(se)


# ---- theory against simulation -------------------------------------------------------------------


@pytest.mark.parametrize("regressor", ["gaussian", "sphere", "identity"])
def test_exact_theory_matches_the_simulation(regressor):
    cfg = BASE.replace(**{"data.regressors": regressor})
    if regressor == "sphere":  # R = I/M: larger steps for the same speed
        cfg = cfg.replace(**{"diffusion.mu": [4 * m for m in MU]})
    ds = diffswarm.simulate_static(cfg)
    sim, se, th = ds.msd.values[0], ds.msd_se.values[0], ds.msd_theory.values[0]
    at = [0, 3, 10, 40, 150]
    assert _within(sim[at], th[at], se[at]).all(), (sim[at], th[at], se[at])
    steady, steady_se = float(ds.msd_steady.values[0]), float(ds.msd_steady_se.values[0])
    # the simulated steady state averages the tail of the transient: compare with the theory's own tail mean
    tail = th[len(th) // 2:].mean()
    assert abs(steady - tail) < 4 * steady_se, (steady, tail, steady_se)
    assert abs(float(ds.msd_steady_theory.values[0]) - th[-1]) < 1e-3 * th[-1]  # the transient reaches the fixed point
    assert "theory_approximate" not in ds.attrs


def test_the_trace_follows_the_single_node_chain_and_the_small_step_closed_form():
    """For R_k = s_k I, Tr P obeys x <- rho_k x + b_k along the cycle (theory.single_node's rho, b):
    an independent check of the matrix recursion; and the first-order form is its small-mu limit."""
    c = network_cycle(GRAPH)
    out = cycle_msd(c, MU, SV, SU, 2, "gaussian", iterations=50, w_o=[0.6, -0.8])
    x = 1.0  # ||w°||^2
    curve = []
    for _ in range(50):
        nodes = np.empty(N)
        for k in c:
            sn = theory.single_node(MU[k], M=2, sigma_u2=SU[k], sigma_v2=SV[k])
            x = sn.rho * x + sn.b
            nodes[k] = x
        curve.append(nodes.mean())
    np.testing.assert_allclose(out.transient, curve, rtol=1e-12)
    # steady state: the fixed point of the chain, node by node
    rho = [theory.single_node(MU[k], M=2, sigma_u2=SU[k], sigma_v2=SV[k]) for k in c]
    x0 = 0.0
    for sn in rho:
        x0 = sn.rho * x0 + sn.b
    x0 = x0 / (1 - np.prod([sn.rho for sn in rho]))  # x_last = prod rho x_last + (the chain from 0)
    fixed = []
    for sn in rho:
        x0 = sn.rho * x0 + sn.b
        fixed.append(x0)
    np.testing.assert_allclose(np.sort(out.per_node), np.sort(fixed), rtol=1e-10)
    small = [cycle_msd(c, np.asarray(MU) * f, SV, SU, 2) for f in (1e-2, 1e-3)]
    errs = [abs(s.network - s.first_order) / s.first_order for s in small]
    assert errs[1] < errs[0] / 5 and errs[1] < 1e-2  # the error of the closed form is O(mu)


def test_jump_and_random_walk_are_in_the_theory():
    cfg = BASE.replace(**{"data.change_at": 100, "data.w_o_after": [-0.5, 1.0], "simulation.iterations": 200})
    ds = diffswarm.simulate_static(cfg)
    sim, se, th = ds.msd.values[0], ds.msd_se.values[0], ds.msd_theory.values[0]
    at = [99, 100, 102, 110, 130]
    assert th[100] > 10 * th[99] and _within(sim[at], th[at], se[at]).all(), (sim[at], th[at], se[at])
    walk = BASE.replace(**{"data.q2": 1e-3, "simulation.iterations": 200})
    ds = diffswarm.simulate_static(walk)
    th = ds.msd_theory.values[0]
    assert abs(float(ds.msd_steady.values[0]) - th[100:].mean()) < 4 * float(ds.msd_steady_se.values[0])
    assert float(ds.msd_steady_theory.values[0]) > 1.5 * cycle_msd(network_cycle(GRAPH), MU, SV, SU, 2).network  # the walk's lag


# ---- the engine against a plain loop over the cycle ------------------------------------------------


def _reference(cfg, runs, failed=(), fail_at=0, liars=(), decoy=None, eps=None):
    """Incremental LMS by hand from the engine's own noise stream: along the cycle, each node starts
    from what its live predecessor sent (the decoy, from a liar), else from its own last estimate."""
    net = diffswarm.static.resolve(cfg)
    M, T = cfg.data.taps, cfg.simulation.iterations
    c = network_cycle(net.adjacency, cfg.orders.rules.get("incremental", "cycle"))
    noise = NoiseStream(run_generators(cfg.simulation.seed, range(runs)), (net.N, M + 1), T)
    w = np.zeros((runs, net.N, M))
    out = np.empty((T, runs, net.N, M))
    identity = cfg.data.regressors == "identity"
    for i in range(T):
        z = noise.next()
        if identity:
            q = net.w_o + np.sqrt(net.sigma_v2)[:, None] * z[..., :M]
        else:
            u = z[..., :M] * np.sqrt(net.sigma_u2)[:, None]
            d = u @ net.w_o + np.sqrt(net.sigma_v2) * z[..., M]
        alive = np.array([not (k in failed and i >= fail_at) for k in range(net.N)])
        for r in range(runs):
            new = w[r].copy()
            sent = decoy if c[-1] in liars else w[r, c[-1]]
            for j, k in enumerate(c):
                if not alive[k]:
                    continue
                x = sent if alive[c[j - 1]] else w[r, k]
                step = net.mu[k] if eps is None else net.mu[k] / (eps + u[r, k] @ u[r, k])  # NLMS: the data gain
                if identity:
                    new[k] = x + step * (q[r, k] - x)
                else:
                    new[k] = x + step * u[r, k] * (d[r, k] - u[r, k] @ x)
                sent = decoy if k in liars else new[k]
            w[r] = new
        out[i] = w
    return (net.w_o - out).mean(axis=1)  # the run mean of w~, as the Dataset's w_error


@pytest.mark.parametrize("regressor", ["gaussian", "identity"])
def test_the_engine_is_the_plain_loop_to_round_off(regressor):
    cfg = BASE.replace(**{"simulation.iterations": 60, "data.regressors": regressor, "simulation.theory": False})
    ds = diffswarm.simulate_static(cfg, runs=3)
    np.testing.assert_allclose(ds.w_error.values[0], _reference(cfg, 3), rtol=1e-10, atol=1e-13)


def test_the_step_rules_gain_makes_incremental_nlms():
    register(Algorithm("incremental-nlms", "incremental NLMS", step_size="nlms", order="incremental", networks=("static",)))
    try:
        cfg = BASE.replace(**{"simulation.iterations": 60, "simulation.algorithms": ["incremental-nlms"], "diffusion.mu": [0.3],
                              "stepsize.nlms.eps": 0.1})
        ds = diffswarm.simulate_static(cfg, runs=2)
        np.testing.assert_allclose(ds.w_error.values[0], _reference(cfg, 2, eps=0.1), rtol=1e-10, atol=1e-13)
        assert "msd_steady_theory" not in ds  # the theory is the fixed LMS step's
    finally:
        ALGORITHMS.pop("incremental-nlms")


def test_a_failed_node_breaks_the_chain_and_a_liar_forwards_its_decoy():
    cfg = BASE.replace(**{"simulation.iterations": 60, "simulation.theory": False, "faults.nodes": [2], "faults.fail_at": 20,
                          "adversaries.nodes": [5], "adversaries.attack": "decoy", "adversaries.decoy": [3.0, 3.0]})
    ds = diffswarm.simulate_static(cfg, runs=3)
    ref = _reference(cfg, 3, failed=(2,), fail_at=20, liars=(5,), decoy=np.array([3.0, 3.0]))
    np.testing.assert_allclose(ds.w_error.values[0], ref, rtol=1e-10, atol=1e-13)
    # every link down: every node adapts alone (non-cooperative LMS)
    down = BASE.replace(**{"simulation.iterations": 60, "simulation.theory": False, "faults.p_link": 1.0,
                           "simulation.algorithms": ["incremental", "noncooperative"]})
    ds = diffswarm.simulate_static(down, runs=3)
    np.testing.assert_allclose(ds.w_error.values[0], ds.w_error.values[1], rtol=1e-12, atol=1e-15)


# ---- the cycle ----------------------------------------------------------------------------------


def _is_cycle(c, adj):
    return sorted(c) == list(range(adj.shape[0])) and all(adj[c[j - 1], c[j]] for j in range(len(c)))


def test_the_search_finds_a_cycle_and_the_simulation_uses_it():
    for n, radius, seed in [(12, 0.7, 1), (12, 0.7, 2), (30, 0.4, 1), (50, 0.3, 2)]:  # random geometric graphs that have one
        adj = diffswarm.stages.graph.random_geometric_graph(n, radius, seed)[0]
        assert _is_cycle(list(hamiltonian_cycle(adj)), adj)
    c = hamiltonian_cycle(GRAPH)
    assert _is_cycle(list(c), GRAPH) and c[0] == 0 and np.array_equal(c, hamiltonian_cycle(GRAPH))  # deterministic
    # the given cycle is the one run: another direction gives other numbers (and the TOML carries it)
    cfg = BASE.replace(**{"simulation.iterations": 40, "simulation.theory": False, "simulation.runs": 2})
    given = cfg.replace(**{"orders.incremental.cycle": [int(k) for k in c[::-1]]})
    assert "[orders.incremental]" in given.to_toml()
    a, b = diffswarm.simulate_static(cfg), diffswarm.simulate_static(given)
    assert not np.array_equal(a.msd.values, b.msd.values)
    np.testing.assert_allclose(b.w_error.values[0], _reference(given, 2), rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize("name, adj, why", [
    ("star", np.pad(np.ones((1, 5)), ((0, 5), (1, 0))), "node 1 has 1 neighbour"),
    ("path", np.eye(6, k=1), "node 0 has 1 neighbour"),
    ("bowtie", np.array([[0, 1, 1, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 1, 1], [0, 0, 0, 0, 1], [0, 0, 0, 0, 0]]), "cut vertex"),
    ("petersen", None, "exhaustive search shows it has none"),
])
def test_a_graph_without_a_cycle_is_refused_saying_how_to_give_one(name, adj, why):
    if adj is None:  # 3-regular, 3-connected and famously not Hamiltonian: only the search can tell
        outer = [(k, (k + 1) % 5) for k in range(5)]
        inner = [(5 + k, 5 + (k + 2) % 5) for k in range(5)]
        adj = np.zeros((10, 10))
        for a, b in outer + inner + [(k, k + 5) for k in range(5)]:
            adj[a, b] = 1
    adj = np.clip(adj + adj.T, 0, 1)
    with pytest.raises(ConfigError, match=rf"^graph: incremental LMS needs a Hamiltonian cycle.*{why}.*orders\.incremental\] cycle ="):
        hamiltonian_cycle(adj)
    cfg = BASE.replace(**{"graph.adjacency": adj.tolist(), "diffusion.mu": [0.05], "data.sigma_u2": [1.0], "data.sigma_v2": [0.1]})
    with pytest.raises(ConfigError, match="^graph: .*Hamiltonian"):
        diffswarm.simulate_static(cfg, runs=1, iterations=5)


def test_the_search_budget_is_stated():
    adj = diffswarm.stages.graph.random_geometric_graph(14, 0.55, 3)[0]
    with pytest.raises(ConfigError, match="within its budget of 3 steps"):
        hamiltonian_cycle(adj, budget=3)


def test_a_bad_cycle_is_refused_naming_the_field():
    for bad, why in (([0, 1, 2], "exactly once"), ([0, 0, 1, 2, 3, 4, 5, 6], r"appear twice: \[0\]; missing nodes: \[7\]"),
                     ([0, 2, 1, 3, 4, 5, 6, 7], "nodes 0 and 2 follow each other")):
        with pytest.raises(ConfigError, match=rf"^orders\.incremental\.cycle: .*{why}"):
            check_cycle(bad, GRAPH)
        with pytest.raises(ConfigError, match=r"^orders\.incremental\.cycle"):
            diffswarm.simulate_static(BASE.replace(**{"orders.incremental.cycle": bad}), runs=1, iterations=5)
    for bad in ("ring", [0.5, 1], [-1, 2], []):
        with pytest.raises(ConfigError, match=r"orders\.incremental\.cycle"):
            BASE.replace(**{"orders.incremental.cycle": bad})


def test_the_cli_runs_incremental_beside_atc(tmp_path):
    from diffswarm.cli import main

    text = BASE.replace(**{"simulation.algorithms": ["incremental", "atc"], "data.taps": 1, "data.w_o": [1.0]}).to_toml()
    (tmp_path / "s.toml").write_text(text)
    assert main(["static", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--runs", "3", "--iterations", "40", "--quiet"]) == 0
    ds = diffswarm.load_results(tmp_path / "o" / "results.nc")
    assert list(ds.algorithm.values) == ["incremental", "atc"]
    assert np.isfinite(ds.msd_steady_theory.values).all()
    assert "incremental" in (tmp_path / "o" / "summary.md").read_text()
