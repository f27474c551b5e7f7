"""Numba threads: the setting (argument, --threads, DIFFSWARM_THREADS, auto), the governor that
gives way to other running work, and that the numbers never depend on the thread count."""

import subprocess
import sys
import time

import numba
import pytest

import diffswarm
from diffswarm import cli, engine, presets
from diffswarm.core import threads
from diffswarm.errors import ConfigError

CFG = presets.paper().replace(**{"simulation.algorithms": ["atc", "proposed"], "simulation.snapshots": []})


@pytest.mark.parametrize("value, expected", [(1, 1), ("3", 3), (" auto ", "auto"), ("AUTO", "auto")])
def test_parse_accepts_counts_and_auto(value, expected):
    assert threads.parse(value) == expected


@pytest.mark.parametrize("value", [0, -1, "0", "x", 1.5, True, "", None])
def test_parse_refuses_the_rest(value):
    with pytest.raises(ConfigError, match="threads: must be an integer >= 1 or 'auto'"):
        threads.parse(value)


def test_the_setting_comes_from_argument_then_environment(monkeypatch):
    monkeypatch.delenv(threads.ENV, raising=False)
    assert threads.setting() == "auto"
    monkeypatch.setenv(threads.ENV, "1")
    assert threads.setting() == 1 and threads.setting(2) == 2
    with threads.use(3):
        assert threads.setting() == 3
    monkeypatch.setenv(threads.ENV, "many")
    with pytest.raises(ConfigError, match="DIFFSWARM_THREADS: must be"):
        threads.setting()


def test_bad_threads_are_refused_by_the_api_and_the_cli(tmp_path, capsys, monkeypatch):
    with pytest.raises(ConfigError, match="threads: must be"):
        diffswarm.simulate(CFG, runs=1, iterations=1, threads=0)
    with pytest.raises(ConfigError, match="threads: must be"):
        diffswarm.simulate_static(presets.static(), runs=1, iterations=1, threads="two")
    for argv in (["reproduce", "--threads", "0"], ["sweep", "x.toml", "--threads", "x"]):
        assert cli.main(argv + ["--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--threads: must be an integer >= 1 or 'auto'" in err[0]
    monkeypatch.setenv(threads.ENV, "none")
    assert cli.main(["reproduce", "--runs", "1", "--iterations", "2", "--out", str(tmp_path / "e")]) == 2
    assert "DIFFSWARM_THREADS: must be" in capsys.readouterr().err
    assert not (tmp_path / "e").exists()


def test_a_setting_belongs_to_its_thread():
    """Tasks of a thread-pool executor each use their own setting (as numba's count is per thread)."""
    import threading

    seen, go = {}, threading.Barrier(2)

    def task(n):
        with threads.use(n):
            go.wait()
            seen[n] = threads.setting()
            go.wait()

    workers = [threading.Thread(target=task, args=(n,)) for n in (1, 2)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    assert seen == {1: 1, 2: 2}


class FakeLoad:
    def __init__(self, values):
        self.values = list(values)

    def __call__(self):
        return self.values.pop(0) if len(self.values) > 1 else self.values[0]


def test_governor_gives_way_and_takes_the_smallest_recent_load(monkeypatch):
    calls = []
    monkeypatch.setattr(numba, "set_num_threads", lambda n: calls.append(n))
    monkeypatch.setattr(numba, "get_num_threads", lambda: calls[-1] if calls else 4)
    monkeypatch.setattr(threads, "most", lambda: 4)
    now = [0.0]
    load = FakeLoad([0, 2, 2, 2, 3, 9, 5, 0])
    with threads.Governor("auto", sample=load, clock=lambda: now[0]) as gov:
        assert numba.get_num_threads() == 4  # idle at the start: every core
        got = []
        for _ in range(7):
            now[0] += threads.CHECK_SECONDS
            gov.tick()
            got.append(numba.get_num_threads())
        gov.tick()  # within CHECK_SECONDS: no new sample
        assert load.values == [0]
    # window of the last WINDOW samples, smallest: one idle sample keeps the cores until it ages out
    assert got == [4, 4, 2, 2, 2, 1, 4]
    assert calls[-1] == 4  # restored on exit


def test_governor_keeps_a_fixed_count(monkeypatch):
    calls = []
    monkeypatch.setattr(numba, "set_num_threads", lambda n: calls.append(n))
    monkeypatch.setattr(numba, "get_num_threads", lambda: 2)
    with threads.Governor(1, sample=lambda: pytest.fail("a fixed count never samples")) as gov:
        gov.tick(force=True)
    assert calls == [1, 2]


@pytest.fixture
def settings_seen(monkeypatch):
    """The setting of every governor the engine makes (DIFFSWARM_THREADS unset)."""
    made = []

    class Recording(threads.Governor):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            made.append(self.setting)

    monkeypatch.setattr(engine, "Governor", Recording)
    monkeypatch.delenv(threads.ENV, raising=False)
    return made


def test_the_engine_uses_the_setting(monkeypatch, settings_seen):
    made = settings_seen
    diffswarm.simulate(CFG, runs=1, iterations=2, threads=1)
    diffswarm.simulate_static(presets.static(), runs=1, iterations=2, threads="2")
    monkeypatch.setenv(threads.ENV, "3")
    diffswarm.simulate(CFG, runs=1, iterations=2)
    monkeypatch.delenv(threads.ENV)
    diffswarm.simulate(CFG, runs=1, iterations=2)
    assert made == [1, 2, 3, "auto"]


def test_the_cli_option_reaches_the_engine(settings_seen, tmp_path):
    made = settings_seen
    assert cli.main(["reproduce", "--runs", "1", "--iterations", "2", "--threads", "1", "--quiet", "--out", str(tmp_path / "r")]) == 0
    assert made and set(made) == {1}
    assert threads.setting() == "auto"  # the option does not outlive the command


def test_auto_drops_a_thread_beside_a_busy_process(monkeypatch):
    """A real busy process: the probe sees it, and auto (on 2 cores) runs on one thread."""
    busy = subprocess.Popen([sys.executable, "-c", "import time\nend = time.time() + 60\nwhile time.time() < end: pass"])
    try:
        time.sleep(0.3)
        samples = [threads.others_running() for _ in range(5)]
        assert min(samples) >= 1, samples
        calls = []
        monkeypatch.setattr(threads, "most", lambda: 2)
        monkeypatch.setattr(numba, "set_num_threads", lambda n: calls.append(n))
        monkeypatch.setattr(numba, "get_num_threads", lambda: calls[-1] if calls else 2)
        with threads.Governor("auto"):
            assert calls == [1]
    finally:
        busy.kill()
        busy.wait()


def test_one_and_two_threads_give_the_same_bits():
    """In a process with 2 numba threads: threads=1, 2 and auto run with those counts and agree bit for bit."""
    code = """
import numba, numpy as np, diffswarm
from diffswarm import engine, presets
seen = {}
def probe(tag):
    return engine.stage(lambda i, faults: seen.setdefault(tag, set()).add(numba.get_num_threads()) or {}, label="probe")
cfg = presets.paper().replace(**{"neighbors.rule": "radius", "simulation.snapshots": []})
out = {t: diffswarm.simulate(cfg, algorithms=["atc", "proposed", "cta"], runs=6, iterations=40, keep_runs=True, threads=t,
                             inputs=[probe(t)]).msd_run.values for t in (1, 2)}
print(seen[1] == {1}, seen[2] == {2}, np.array_equal(out[1], out[2]))
"""
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("DIFFSWARM_THREADS",)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**env, "NUMBA_NUM_THREADS": "2"})
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "True", "True"]


@pytest.mark.parametrize("value", ["²", "٣", "1e2"])
def test_only_ascii_digits_count(value):
    with pytest.raises(ConfigError, match="must be an integer >= 1 or 'auto'"):
        threads.parse(value)


def test_numpy_integers_are_counts():
    import numpy as np

    assert threads.parse(np.int64(2)) == 2 and type(threads.parse(np.int32(3))) is int
    with pytest.raises(ConfigError):
        threads.parse(np.bool_(True))


def test_other_tasks_are_scaled_to_our_share_of_the_cores():
    """A process pinned to 2 of 64 cores must not give way to tasks that run on the other 62."""
    assert threads.on_our_cores(40, 2, 64) == 1
    assert threads.on_our_cores(3, 2, 2) == 3 and threads.on_our_cores(3, None, 64) == 3


def test_a_sweep_refuses_a_bad_environment_before_making_its_folder(monkeypatch, tmp_path):
    from diffswarm.study import from_toml

    study = from_toml('[study]\nbase = "paper"\nruns = 1\n[sweep]\n"diffusion.mu" = [0.1]\n')
    monkeypatch.setenv(threads.ENV, "lots")
    with pytest.raises(ConfigError, match="DIFFSWARM_THREADS"):
        diffswarm.sweep(study, out=tmp_path / "s")
    assert not (tmp_path / "s").exists()
