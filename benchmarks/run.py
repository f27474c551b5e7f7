"""diffswarm benchmarks: one command, a printed table, a JSON file.

    python benchmarks/run.py                 # everything (a few minutes on 2 cores)
    python benchmarks/run.py --only a,c      # a subset
    python benchmarks/run.py --json benchmarks/results.json

(a) the numerical work of `diffswarm reproduce`: 2 algorithms x 50 runs x 400 iterations x 50 nodes.
(b) time per iteration and peak RSS of one run at N = 1e3 .. 1e6, 2-D and 3-D, both neighbour
    rules, at the paper's swarm density (50 nodes in [0, 10]^M); each case in a fresh process.
(c) the work of (a) by the naive per-node reference (benchmarks/naive_reference.py). Runs are
    independent and cost the same, so by default it times --naive-runs runs of each algorithm and
    scales linearly to 50 (say --naive-runs 50 to time all of it).

(e) threading: workload (a) with the default (auto) and with one thread, each sample a fresh
    process (warm-up: 2 runs x 20 iterations, twice), the two back to back in each round, 5 rounds
    (--e-rounds), beside one busy process that the benchmark starts and stops itself and then
    without it; medians, the per-round ratio and the load (--e-extra: the other settings too).
(f) start-up: a fresh install's first run (empty kernel cache) to its first iteration, and a warm start.

(g) the communication stage (issue 20): workload (a) with the links perfect (the stage off), with
    noise on the exchanged estimates (communication.noise_w, the classic noisy-links model), and with
    noise on every exchange of the swarm (estimates, v_l and psi^v_l, sigma^2-hat); interleaved,
    --g-rounds rounds, best of each. Target: noisy estimates cost at most 20 % more than off.

(d) studies: a 20-point sweep (diffusion.mu, 2 algorithms x 50 runs x 400 iterations x 50 nodes)
    run inline, against the single-scenario engine on the same 2000 rows (1000 runs) and against a
    shell-style loop of 20 separate runs; and the per-task overhead of the process pool and of Dask.

    python benchmarks/run.py --baseline DIR  # also: (a) and the (b) cases on another checkout
                                             # (e.g. `git worktree add DIR <rev>`), interleaved
                                             # with this one in the same run, --rounds times
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

TARGETS = {"a_seconds": 1.0, "a_floor_seconds": 0.35, "n1e5_it_per_s": 10.0, "n1e6_it_per_s": 1.0, "n1e6_rss_mb": 2048.0, "c_speedup": 200.0}


def machine() -> dict:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import numpy
    import scipy

    import diffswarm

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": numpy.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__, "diffswarm": diffswarm.__version__,
            "numba_threads": numba.get_num_threads()}


def bench_a(repeats: int = 3) -> dict:
    import diffswarm

    cfg = diffswarm.presets.paper()
    diffswarm.simulate(cfg, runs=2, iterations=3)  # compile / load the kernels
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=50, iterations=400)
        times.append(time.perf_counter() - t)
    return {"best_s": min(times), "median_s": sorted(times)[len(times) // 2], "repeats": repeats}


STUDY_D = """
[study]
base = "paper"
algorithms = ["atc", "proposed"]
runs = 50
seed = 1
[sweep]
"diffusion.mu" = { linspace = [0.1, 0.6, 20] }
"""

TINY_D = """
[study]
base = "paper"
algorithms = ["atc"]
runs = 16
runs_per_task = 1
seed = 1
[sweep]
"simulation.iterations" = [2]
"""


def bench_d(repeats: int = 3) -> dict:
    """Sweep throughput (node-iterations per second) against the engine, and executor overheads."""
    import tempfile

    import diffswarm
    from diffswarm.study import execute, from_toml

    study = from_toml(STUDY_D)
    cfg = diffswarm.presets.paper().replace(**{"simulation.snapshots": []})
    rows, N, T = 20 * 2 * 50, 50, 400
    diffswarm.simulate(cfg, runs=2, iterations=3)
    best = {"engine": math.inf, "sweep": math.inf, "loop": math.inf}
    ratios = []
    for _ in range(repeats):  # interleaved, so that a slow spell of the machine hits all three
        t = time.perf_counter()
        diffswarm.simulate(cfg, runs=1000)
        engine_s = time.perf_counter() - t
        best["engine"] = min(best["engine"], engine_s)
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            execute.run(study, Path(tmp) / "s")
            diffswarm.open_study(Path(tmp) / "s")
            sweep_s = time.perf_counter() - t
            best["sweep"] = min(best["sweep"], sweep_s)
        ratios.append(engine_s / sweep_s)
        t = time.perf_counter()
        for mu in study.dims[0].axes[0].values:
            diffswarm.simulate(cfg.replace(**{"diffusion.mu": mu}), runs=50)
        best["loop"] = min(best["loop"], time.perf_counter() - t)
    work = rows * N * T
    out = {k + "_s": v for k, v in best.items()}
    out.update({k + "_node_it_per_s": work / v for k, v in best.items()})
    out["sweep_vs_engine"] = best["engine"] / best["sweep"]
    out["sweep_vs_engine_rounds"] = ratios  # engine / sweep time in each round, measured back to back
    out["sweep_vs_loop"] = best["loop"] / best["sweep"]
    # few runs per point, where a loop pays Python's per-iteration overhead 20 times over
    few = from_toml(STUDY_D.replace("runs = 50", "runs = 2"))
    small = {"sweep": math.inf, "loop": math.inf}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            execute.run(few, Path(tmp) / "s")
            small["sweep"] = min(small["sweep"], time.perf_counter() - t)
        t = time.perf_counter()
        for mu in few.dims[0].axes[0].values:
            diffswarm.simulate(cfg.replace(**{"diffusion.mu": mu}), runs=2)
        small["loop"] = min(small["loop"], time.perf_counter() - t)
    out["few_runs_sweep_s"], out["few_runs_loop_s"] = small["sweep"], small["loop"]
    # per-task overhead: 16 tasks of one run x 2 iterations, on warm executors
    tiny = from_toml(TINY_D)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        execute.run(tiny, Path(tmp) / "i")
        inline = time.perf_counter() - t
        for kind in ("processes", "dask"):
            try:
                t = time.perf_counter()
                ex, close, n = execute.make_executor(kind, workers=2)
                list(ex.map(_warm, range(n)))  # start the workers and load the kernels
                start = time.perf_counter() - t
                t = time.perf_counter()
                execute.run(tiny, Path(tmp) / kind, ex)
                out[f"{kind}_start_s"] = start
                out[f"{kind}_per_task_ms"] = 1000 * max(0.0, (time.perf_counter() - t) - inline / 2) * 2 / 16
                close()
            except Exception as exc:  # noqa: BLE001 (dask is an optional extra)
                out[f"{kind}_error"] = str(exc)
    out["inline_per_task_ms"] = 1000 * inline / 16
    return out


LOAD = "import time\nend = time.time() + {seconds}\nwhile time.time() < end:\n    pass\n"


THREAD_CASES = (("2 threads, fixed", {"DIFFSWARM_THREADS": "2"}),
                ("2 threads, OpenMP passive wait", {"DIFFSWARM_THREADS": "2", "OMP_WAIT_POLICY": "PASSIVE"}),
                ("2 threads, workqueue layer", {"DIFFSWARM_THREADS": "2", "NUMBA_THREADING_LAYER": "workqueue"}))
PAIR = (("auto", "auto (default)"), ("1", "1 thread"))


def load_now() -> dict:
    """The machine's load: os.getloadavg() and /proc/loadavg's runnable/total tasks (this reader included)."""
    out = {"loadavg": list(os.getloadavg())}
    try:
        out["runnable"] = Path("/proc/loadavg").read_text().split()[3]
    except (OSError, IndexError):
        pass
    return out


def sample_e() -> dict:
    """In a fresh process (the setting from DIFFSWARM_THREADS): the issue's warm-up (2 runs x 20
    iterations, twice), then workload (a) once, with the load around it and what the governor did."""
    import diffswarm
    from diffswarm import engine

    made = []

    class Recording(engine.Governor):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            made.append(self)

    engine.Governor = Recording
    cfg = diffswarm.presets.paper()
    for _ in range(2):
        diffswarm.simulate(cfg, runs=2, iterations=20)
    made.clear()
    before = load_now()
    t = time.perf_counter()
    diffswarm.simulate(cfg, algorithms=["atc", "proposed"], runs=50, iterations=400)
    seconds = time.perf_counter() - t
    iterations = {}
    for g in made:
        for k, v in g.iterations.items():
            iterations[str(k)] = iterations.get(str(k), 0) + v
    return {"seconds": seconds, "before": before, "after": load_now(), "iterations_at": iterations,
            "switches": sum(len(g.switches) - 1 for g in made if g.setting == "auto")}


def _fresh(setting: str, extra: dict | None = None) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "DIFFSWARM_THREADS"}
    if setting != "auto":
        env["DIFFSWARM_THREADS"] = setting
    env.update(extra or {})
    r = subprocess.run([sys.executable, "-c", "import json, run; print(json.dumps(run.sample_e()))"], cwd=HERE,
                       capture_output=True, text=True, env=env)
    if r.returncode != 0:
        return {"error": r.stderr.strip().splitlines()[-1:]}
    return json.loads(r.stdout.strip().splitlines()[-1])


def _median(values):
    v = sorted(values)
    return (v[(len(v) - 1) // 2] + v[len(v) // 2]) / 2 if v else math.nan


def bench_e(rounds: int = 5, extra: bool = False) -> dict:
    """The default (auto) against one thread, as issue 22 measures it: beside one busy process
    (started here, stopped after), then on the machine as it is ("idle": no process of ours);
    each sample a fresh process (warm-up, then workload (a) once), the two settings back to back
    in each round (order alternating), ``rounds`` rounds; medians and the per-round ratio.
    ``extra`` adds one sample per round of the other settings (THREAD_CASES)."""
    out = {"rounds": rounds}
    for condition in ("busy", "idle"):
        load = subprocess.Popen([sys.executable, "-c", LOAD.format(seconds=900)]) if condition == "busy" else None
        samples = {name: [] for _, name in PAIR}
        samples.update({name: [] for name, _ in THREAD_CASES} if extra else {})
        try:
            if load is not None:
                time.sleep(1.0)
            for rnd in range(rounds):
                order = PAIR if rnd % 2 == 0 else PAIR[::-1]
                for setting, name in order:
                    res = _fresh(setting)
                    samples[name].append(res)
                    print(f"  (e) {condition} round {rnd} {name}: {res.get('seconds', math.nan):.3f} s "
                          f"(load {res.get('before', {}).get('loadavg', [math.nan])[0]:.2f}, runnable "
                          f"{res.get('before', {}).get('runnable', '?')} -> {res.get('after', {}).get('runnable', '?')}, "
                          f"iterations at {res.get('iterations_at')})", file=sys.stderr)
                if extra:
                    for name, env in THREAD_CASES:
                        samples[name].append(_fresh(env.get("DIFFSWARM_THREADS", "auto"), env))
        finally:
            if load is not None:
                load.kill()
                load.wait()
        out[condition] = samples
        ok = {name: [r["seconds"] for r in rows if "seconds" in r] for name, rows in samples.items()}
        pairs = [a["seconds"] / b["seconds"] for a, b in zip(samples[PAIR[0][1]], samples[PAIR[1][1]])
                 if "seconds" in a and "seconds" in b]
        out[condition + "_summary"] = {"median_s": {name: _median(v) for name, v in ok.items()},
                                       "ratio_rounds": pairs, "ratio_median": _median(pairs),
                                       "loadavg_1min": [r["before"]["loadavg"][0] for rows in samples.values() for r in rows if "before" in r]}
    return out


STARTUP = """
import json, time
t0 = time.perf_counter()
import diffswarm
t1 = time.perf_counter()
diffswarm.simulate(diffswarm.presets.paper(), runs=2, iterations=1)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_iteration_s": t2 - t1, "total_s": t2 - t0}))
"""


def bench_f(rounds: int = 2) -> dict:
    """Start-up of the paper scenario in a fresh process: with an empty kernel cache (a fresh
    install: every kernel the run uses is compiled) and again with the cache it left (every later run)."""
    import tempfile

    out = {"cold": [], "warm": []}
    for _ in range(rounds):
        with tempfile.TemporaryDirectory() as cache:
            for kind in ("cold", "warm"):
                r = subprocess.run([sys.executable, "-c", STARTUP], capture_output=True, text=True,
                                   env=dict(os.environ, NUMBA_CACHE_DIR=cache))
                out[kind].append(json.loads(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else {"error": r.stderr[-300:]})
    return out


def _warm(_):
    import diffswarm

    diffswarm.simulate(diffswarm.presets.paper(), runs=1, iterations=2)
    return os.getpid()


def _scaled_config(N: int, M: int, rule: str, iterations: int):
    import diffswarm

    side = 10.0 * (N / 50) ** (1 / M)  # the paper's density: 50 nodes in [0, 10]^M
    return diffswarm.presets.paper().replace(**{
        "network.nodes": N, "network.dim": M, "initial.size": side, "neighbors.rule": rule,
        "simulation.iterations": iterations, "simulation.snapshots": [], "simulation.algorithms": ["atc"]})


def case_b(N: int, M: int, rule: str) -> dict:
    """In a fresh process: seconds per iteration (difference of a long and a short run) and peak RSS."""
    import resource

    import diffswarm

    diffswarm.simulate(_scaled_config(200, M, rule, 3), runs=1)  # load the compiled kernels
    long_T = 7 if N >= 10**6 else (12 if N >= 10**5 else 40)
    t = {}
    for T in (3, long_T):
        t0 = time.perf_counter()
        ds = diffswarm.simulate(_scaled_config(N, M, rule, T), runs=1)
        t[T] = time.perf_counter() - t0
    per_it = max(t[long_T] - t[3], 1e-9) / (long_T - 3)
    nbrs = ds.neighbors.values[0]
    return {"N": N, "M": M, "rule": rule, "s_per_it": per_it, "it_per_s": 1 / per_it,
            "neighbors_first": float(nbrs[0]), "neighbors_last": float(nbrs[-1]),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


#: (g)'s cases: name -> [communication] changes of the paper scenario
COMMUNICATION_CASES = {"off": {}, "noisy estimates": {"communication.noise_w": 0.01},
                       "noisy everything": {"communication.noise_w": 0.01, "communication.noise_v": 0.01,
                                            "communication.noise_sigma": 1.0}}


def bench_g(rounds: int = 3) -> dict:
    import diffswarm

    base = diffswarm.presets.paper()
    cfgs = {k: base.replace(**v) for k, v in COMMUNICATION_CASES.items()}
    for c in cfgs.values():
        diffswarm.simulate(c, runs=2, iterations=3)  # compile / load the kernels
    times = {k: [] for k in cfgs}
    for _ in range(rounds):
        for k, c in cfgs.items():
            t = time.perf_counter()
            diffswarm.simulate(c, algorithms=["atc", "proposed"], runs=50, iterations=400)
            times[k].append(time.perf_counter() - t)
    best = {k: min(v) for k, v in times.items()}
    return {"best_s": best, "rounds": rounds, "ratio": {k: best[k] / best["off"] for k in best}}


def bench_b(sizes, dims, rules) -> list[dict]:
    out = []
    for rule in rules:
        for M in dims:
            for N in sizes:
                code = f"import json, run; print(json.dumps(run.case_b({N}, {M}, {rule!r})))"
                r = subprocess.run([sys.executable, "-c", code], cwd=HERE, capture_output=True, text=True)
                if r.returncode != 0:
                    out.append({"N": N, "M": M, "rule": rule, "error": r.stderr.strip().splitlines()[-1:]})
                else:
                    out.append(json.loads(r.stdout.strip().splitlines()[-1]))
                print(f"  (b) N={N:>8} M={M} {rule:<8} done", file=sys.stderr)
    # growth: exponent of time per iteration between successive sizes (1 = linear)
    for row in out:
        prev = [p for p in out if p["M"] == row["M"] and p["rule"] == row["rule"] and p["N"] == row["N"] // 10 and "s_per_it" in p]
        if prev and "s_per_it" in row:
            row["growth_exponent"] = math.log10(row["s_per_it"] / prev[0]["s_per_it"])
            row["vs_NlogN"] = (row["s_per_it"] / prev[0]["s_per_it"]) / (10 * math.log(row["N"]) / math.log(row["N"] // 10))
    return out


def bench_c(naive_runs: int, engine_seconds: float | None) -> dict:
    from naive_reference import naive_run

    import diffswarm
    from diffswarm.core.rng import run_generators

    cfg = diffswarm.presets.paper()
    t = time.perf_counter()
    for alg in ("atc", "proposed"):
        for j in range(naive_runs):
            naive_run(cfg, alg, run_generators(cfg.simulation.seed, [j])[0])
    measured = time.perf_counter() - t
    full = measured * 50 / naive_runs
    if engine_seconds is None:
        engine_seconds = bench_a(1)["best_s"]
    return {"naive_runs_timed": naive_runs, "naive_measured_s": measured, "naive_full_s": full,
            "extrapolated": naive_runs != 50, "engine_s": engine_seconds, "speedup": full / engine_seconds}


def _in_tree(tree: Path, code: str) -> dict:
    """Run ``code`` (printing JSON last) in a fresh process on the checkout ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    r = subprocess.run([sys.executable, "-c", code], cwd=tree / "benchmarks", capture_output=True, text=True, env=env)
    if r.returncode != 0:
        return {"error": r.stderr.strip().splitlines()[-1:]}
    return json.loads(r.stdout.strip().splitlines()[-1])


def bench_baseline(baseline: Path, sizes, dims, rules, rounds: int) -> list[dict]:
    """(a) and the (b) cases on this checkout and on ``baseline``, alternating, ``rounds`` times."""
    cases = [("a", "import json, run; print(json.dumps(run.bench_a(5)))")]
    cases += [(f"b {N:.0e} {M}-D {rule}", f"import json, run; print(json.dumps(run.case_b({N}, {M}, {rule!r})))")
              for rule in rules for M in dims for N in sizes]
    out = []
    for rnd in range(rounds):
        for name, code in cases:
            for tree, label in ((HERE.parent, "this"), (baseline, "baseline")):
                res = _in_tree(tree, code)
                out.append({"round": rnd, "case": name, "tree": label, **res})
                print(f"  baseline comparison: round {rnd} {name} {label} done", file=sys.stderr)
    return out


def baseline_table(rows: list[dict]) -> str:
    lines = ["(baseline) the same cases on this checkout and the baseline, interleaved; best over rounds",
             "    | case | this | baseline | this / baseline |", "    |---|---|---|---|"]
    for case in dict.fromkeys(r["case"] for r in rows):
        def best(tree):
            vals = [r for r in rows if r["case"] == case and r["tree"] == tree and "error" not in r]
            if not vals:
                return None
            return min(v["best_s"] for v in vals) if case == "a" else max(v["it_per_s"] for v in vals)
        t, b = best("this"), best("baseline")
        unit = "s" if case == "a" else "it/s"
        ratio = f"{t / b:.2f}" if t and b else ""
        lines.append(f"    | {case} | {t:.3f} {unit} | {b:.3f} {unit} | {ratio} |" if t and b else f"    | {case} | {t} | {b} | |")
    lines.append("    ((a) is seconds, lower is better; (b) iterations per second, higher is better)")
    return "\n".join(lines)


def table(res: dict) -> str:
    lines = [f"machine: {res['machine']['cpu']}, {res['machine']['cores']} cores, Python {res['machine']['python']}, "
             f"numpy {res['machine']['numpy']}, numba {res['machine']['numba']}", ""]
    if "a" in res:
        a = res["a"]
        ok = "met" if a["best_s"] <= TARGETS["a_seconds"] else "MISSED"
        near = "met" if a["best_s"] <= TARGETS["a_floor_seconds"] else "MISSED"
        lines += ["(a) reproduce workload, 2 algorithms x 50 runs x 400 iterations x 50 nodes",
                  f"    best {a['best_s']:.3f} s, median {a['median_s']:.3f} s of {a['repeats']}   target <= 1.0 s: {ok}; "
                  f"nearer the floor, <= 0.35 s: {near}", ""]
    if "b" in res:
        lines += ["(b) one run, time per iteration and peak RSS (paper density)",
                  "    | N | M | rule | s / iteration | iterations / s | peak RSS (MB) | growth exponent vs N/10 | mean neighbours first -> last iteration |",
                  "    |---|---|---|---|---|---|---|---|"]
        for r in res["b"]:
            if "error" in r:
                lines.append(f"    | {r['N']:.0e} | {r['M']} | {r['rule']} | failed: {r['error']} | | | | |")
                continue
            g = f"{r['growth_exponent']:.2f}" if "growth_exponent" in r else ""
            lines.append(f"    | {r['N']:.0e} | {r['M']} | {r['rule']} | {r['s_per_it']:.4f} | {r['it_per_s']:.1f} | "
                         f"{r['peak_rss_mb']:.0f} | {g} | {r['neighbors_first']:.1f} -> {r['neighbors_last']:.1f} |")
        lines.append("    targets: nearest N = 1e5 >= 10 it/s, N = 1e6 >= 1 it/s with RSS < 2048 MB; radius (CSR tables) "
                     "N = 1e5 >= 3 it/s, N = 1e6 >= 0.3 it/s with RSS < 3072 MB; growth <= N log N (exponent ~1)")
        lines.append("")
    if "c" in res:
        c = res["c"]
        how = f"timed {c['naive_runs_timed']} runs per algorithm, scaled to 50" if c["extrapolated"] else "timed in full"
        ok = "met" if c["speedup"] >= TARGETS["c_speedup"] else "MISSED"
        lines += ["(c) naive per-node reference on the work of (a)",
                  f"    naive {c['naive_full_s']:.1f} s ({how}); engine {c['engine_s']:.3f} s; "
                  f"speed-up {c['speedup']:.0f}x   target >= 200x: {ok}", ""]
    if "e" in res:
        e = res["e"]
        if "busy_summary" in e:
            lines += [f"(e) threads: workload (a), the default against one thread, each a fresh process after a warm-up "
                      f"(2 runs x 20 iterations, twice), back to back, {e['rounds']} rounds; medians (s)",
                      "    | | auto (default) | 1 thread | auto / 1 thread: median of the rounds (each round) | 1-min load |",
                      "    |---|---|---|---|---|"]
            for condition, label in (("busy", "beside one busy process"), ("idle", "no busy process of ours")):
                sm = e[condition + "_summary"]
                med, la = sm["median_s"], sm["loadavg_1min"]
                lines.append(f"    | {label} | {med['auto (default)']:.3f} | {med['1 thread']:.3f} | {sm['ratio_median']:.2f} "
                             f"({', '.join(f'{r:.2f}' for r in sm['ratio_rounds'])}) | "
                             f"{min(la, default=math.nan):.2f}-{max(la, default=math.nan):.2f} |")
                for name, _ in THREAD_CASES:
                    if name in med:
                        lines.append(f"    | ... {label}: {name} | {med[name]:.3f} | | | |")
            for condition in ("busy", "idle"):
                its = [r.get("iterations_at", {}) for r in e[condition]["auto (default)"] if "seconds" in r]
                one, total = sum(i.get("1", 0) for i in its), sum(sum(i.values()) for i in its)
                lines.append(f"    auto, {condition}: {one} of {total} iterations on one thread "
                             f"({sum(r.get('switches', 0) for r in e[condition]['auto (default)'] if 'seconds' in r)} switches)")
            busy = e["busy_summary"]
            spread = sorted(busy["ratio_rounds"])
            lines.append(f"    target: auto never slower than one thread beside a busy process: ratio {busy['ratio_median']:.2f} "
                         f"(rounds {spread[0]:.2f}-{spread[-1]:.2f}; 1.05 allowed for noise): "
                         f"{'met' if busy['ratio_median'] <= 1.05 else 'MISSED'}" if spread else "    target: no rounds")
        else:
            lines.append("(e) an older format of the threading benchmark: rerun with --only e")
        lines.append("")
    if "f" in res:
        f = res["f"]
        lines += ["(f) start-up, paper scenario, fresh process: import + the first iteration (2 runs)"]
        for kind, label in (("cold", "fresh install (empty kernel cache)"), ("warm", "later runs (cached kernels)")):
            ok = [r for r in f[kind] if "total_s" in r]
            if ok:
                lines.append(f"    {label}: " + ", ".join(f"{r['total_s']:.2f} s (import {r['import_s']:.2f})" for r in ok))
        lines.append("    target: <= 5 s from a fresh install")
        lines.append("")
    if "g" in res:
        g = res["g"]
        lines += [f"(g) the communication stage on workload (a), best of {g['rounds']} interleaved rounds",
                  "    | links | seconds | / off |", "    |---|---|---|"]
        for k, v in g["best_s"].items():
            lines.append(f"    | {k} | {v:.3f} | {g['ratio'][k]:.2f} |")
        r = g["ratio"]["noisy estimates"]
        lines += [f"    target: noisy estimates <= 1.20 x off: {'met' if r <= 1.2 else 'MISSED'}", ""]
    if "d" in res:
        d = res["d"]
        ok = "met" if d["sweep_vs_engine"] >= 0.9 else "MISSED"
        lines += ["(d) studies: 20-point diffusion.mu sweep, 2 algorithms x 50 runs x 400 iterations x 50 nodes",
                  "    | how | seconds | node-iterations / s |", "    |---|---|---|"]
        for k, label in (("engine", "single-scenario engine, 1000 runs (the same 2000 rows)"), ("sweep", "diffswarm sweep, inline (one batch)"),
                         ("loop", "20 separate runs (a shell loop)")):
            lines.append(f"    | {label} | {d[k + '_s']:.3f} | {d[k + '_node_it_per_s']:.3g} |")
        if "few_runs_sweep_s" in d:
            lines.append(f"    | the same sweep with 2 runs per point: sweep | {d['few_runs_sweep_s']:.3f} | |")
            lines.append(f"    | ... and as 20 separate runs | {d['few_runs_loop_s']:.3f} | |")
        lines.append(f"    sweep / engine throughput {d['sweep_vs_engine']:.2f} (best times; per round "
                     + ", ".join(f"{r:.2f}" for r in d.get("sweep_vs_engine_rounds", [])) + f"; target >= 0.90: {ok}); "
                     f"batching pays {d['sweep_vs_loop']:.1f}x over the loop at 50 runs a point"
                     + (f", {d['few_runs_loop_s'] / d['few_runs_sweep_s']:.1f}x at 2" if "few_runs_sweep_s" in d else ""))
        for kind in ("processes", "dask"):
            if f"{kind}_per_task_ms" in d:
                lines.append(f"    {kind}: start {d[kind + '_start_s']:.2f} s, overhead {d[kind + '_per_task_ms']:.0f} ms per task "
                             f"(inline task {d['inline_per_task_ms']:.0f} ms)")
            elif f"{kind}_error" in d:
                lines.append(f"    {kind}: {d[kind + '_error']}")
        lines.append("")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", default="a,b,c,d,e,f,g", help="comma-separated subset of a,b,c,d,e,f,g")
    p.add_argument("--sizes", default="1e3,1e4,1e5,1e6")
    p.add_argument("--dims", default="2,3", help="comma-separated dimensions for (b)")
    p.add_argument("--rules", default="nearest,radius", help="comma-separated neighbour rules for (b)")
    p.add_argument("--naive-runs", type=int, default=5)
    p.add_argument("--json", default=str(HERE / "results.json"), help="where to write the results")
    p.add_argument("--baseline", default=None, help="another checkout to compare with (a and the b cases), interleaved")
    p.add_argument("--rounds", type=int, default=2, help="rounds of the baseline comparison")
    p.add_argument("--e-rounds", type=int, default=5, help="rounds of (e): the default and one thread, back to back")
    p.add_argument("--e-extra", action="store_true", help="(e) also times the other threading settings once a round")
    p.add_argument("--g-rounds", type=int, default=3, help="rounds of (g), the cases interleaved")
    args = p.parse_args(argv)
    which = set(args.only.split(","))
    res = {"machine": machine(), "date": time.strftime("%Y-%m-%d")}
    if "a" in which:
        res["a"] = bench_a()
    if "b" in which:
        sizes = [int(float(s)) for s in args.sizes.split(",")]
        res["b"] = bench_b(sizes, tuple(int(d) for d in args.dims.split(",")), tuple(args.rules.split(",")))
    if "c" in which:
        res["c"] = bench_c(args.naive_runs, res.get("a", {}).get("best_s"))
    if "d" in which:
        res["d"] = bench_d()
    if "e" in which:
        res["e"] = bench_e(args.e_rounds, args.e_extra)
    if "f" in which:
        res["f"] = bench_f()
    if "g" in which:
        res["g"] = bench_g(args.g_rounds)
    if args.baseline:
        res["baseline"] = {"tree": str(Path(args.baseline).resolve()), "rows": bench_baseline(
            Path(args.baseline).resolve(), [int(float(x)) for x in args.sizes.split(",")],
            tuple(int(d) for d in args.dims.split(",")), tuple(args.rules.split(",")), args.rounds)}
    path = Path(args.json)
    if path.exists():  # sections not rerun keep their earlier results (each with its date)
        try:
            old = json.loads(path.read_text())
        except ValueError:
            old = {}
        for k in ("a", "b", "c", "d", "e", "f", "g"):
            if k in res:
                res[f"{k}_date"] = res["date"]
            elif k in old:
                res[k], res[f"{k}_date"] = old[k], old.get(f"{k}_date", old.get("date"))
    path.write_text(json.dumps(res, indent=2))
    print(table({k: v for k, v in res.items() if k in which or k in ("machine", "date")}))
    if "baseline" in res:
        print(baseline_table(res["baseline"]["rows"]))
    print(f"\n(written to {args.json})")


if __name__ == "__main__":
    main()
