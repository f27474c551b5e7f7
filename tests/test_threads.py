"""Numba threads: the setting (argument, --threads, DIFFSWARM_THREADS, auto), the governor that
gives way to other running work, and that the numbers never depend on the thread count."""

import subprocess
import sys
import time

import numba
import numpy as np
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


@pytest.fixture
def machine(monkeypatch):
    """numba on a fake machine of ``top`` cores and a fake clock: ``run`` ticks the governor through
    iterations whose duration depends on the thread count it set, and records (start, count)."""

    class Machine:
        def __init__(self):
            self.calls, self.now, self.counts, self.at = [], 0.0, [], []

        def cores(self, top):
            monkeypatch.setattr(threads, "most", lambda: top)
            self.calls.append(top)
            return self

        def clock(self):
            return self.now

        def run(self, gov, seconds, speed):
            """Iterations for ``seconds`` (fake), each taking speed[thread count] seconds."""
            end = self.now + seconds
            while self.now < end - 1e-12:
                gov.tick()
                n = numba.get_num_threads()
                self.counts.append(n)
                self.at.append(self.now)
                self.now += speed[n]

        def count_at(self, t):
            return self.counts[np.searchsorted(self.at, t, side="right") - 1]

    m = Machine()
    monkeypatch.setattr(numba, "set_num_threads", lambda n: m.calls.append(n))
    monkeypatch.setattr(numba, "get_num_threads", lambda: m.calls[-1] if m.calls else 2)
    return m


IDLE = {1: 0.0025, 2: 0.0016, 3: 0.001, 4: 0.0009}  # seconds per iteration, paper workload, idle cores
CHECK = threads.CHECK_SECONDS


def whys(gov):
    return [why for _, _, why in gov.switches]


def test_one_busy_process_keeps_auto_on_one_thread_through_miscounted_samples(machine):
    """Beside a busy process the probe reads 1, and now and then 0 (it raced a thread): not one
    iteration runs on two threads (the smallest of 3 samples took 0 and went back to two)."""
    machine.cores(2)
    with threads.Governor("auto", sample=FakeLoad([1, 1, 0] * 200), clock=machine.clock) as gov:
        machine.run(gov, 30.0, IDLE)
    assert set(machine.counts) == {1}


def test_auto_starts_on_one_thread_then_tries_the_free_cores(machine):
    machine.cores(4)
    with threads.Governor("auto", sample=lambda: 1, clock=machine.clock) as gov:
        assert numba.get_num_threads() == 1
        machine.run(gov, 1.0, IDLE)
    # 50 ms measured on one thread; both samples (0 and 50 ms) leave 3 cores: on trial, and kept
    assert [(n, why) for _, n, why in gov.switches] == [(1, "start"), (3, "trial"), (3, "kept: faster")]
    assert gov.switches[1][0] == pytest.approx(CHECK, abs=0.003)
    assert machine.calls[-1] == 4  # restored on exit


def test_auto_gives_way_after_two_busy_samples_not_one(machine):
    machine.cores(4)
    load = FakeLoad([0] * 6 + [1, 0, 0, 2, 2, 2])  # sample k at k x 50 ms
    with threads.Governor("auto", sample=load, clock=machine.clock) as gov:
        machine.run(gov, 0.6, IDLE)
    assert [machine.count_at(t) for t in (0.01, 0.2, 0.32, 0.42, 0.47, 0.52)] == [1, 4, 4, 4, 4, 2]
    assert whys(gov) == ["start", "trial", "kept: faster", "load"]


def test_auto_takes_a_core_back_only_after_a_hold_and_keeps_it_when_faster(machine):
    machine.cores(2)
    with threads.Governor("auto", sample=FakeLoad([1] * 10 + [0]), clock=machine.clock) as gov:
        machine.run(gov, 5.0, IDLE)  # busy for 0.5 s (samples 0-9), then idle
    ups = [t for t, n, why in gov.switches if why == "trial"]
    assert len(ups) == 1 and whys(gov) == ["start", "trial", "kept: faster"]
    # the first idle sample is the 11th (t = 0.5 s); the hold asks for HOLD of them in a row
    assert (10 + threads.HOLD - 1) * CHECK - 0.003 <= ups[0] < (10 + threads.HOLD) * CHECK + 0.003
    assert machine.counts[-1] == 2 and gov.iterations[2] > 0.8 * len(machine.counts)


def test_more_threads_that_are_not_faster_are_given_back_and_tried_ever_less_often(machine):
    """The probe sees nothing, but two threads are no faster (a core shared with work it cannot
    see): every trial fails, and each one doubles the wait before the next."""
    machine.cores(2)
    with threads.Governor("auto", sample=lambda: 0, clock=machine.clock) as gov:
        machine.run(gov, 60.0, {1: 0.0025, 2: 0.0026})
    trials = [t for t, n, why in gov.switches if why == "trial"]
    assert "kept: faster" not in whys(gov) and len(trials) >= 6
    gaps = np.diff(trials)
    capped = threads.HOLD_MAX * CHECK
    assert np.all((gaps[1:] > 1.8 * gaps[:-1]) | (gaps[1:] > 0.95 * capped)), gaps
    assert gov.hold == threads.HOLD_MAX
    assert gov.iterations[2] < 0.02 * len(machine.counts)


def test_load_back_soon_after_a_core_was_taken_doubles_the_hold(machine):
    """A bursty neighbour (0.6 s busy, 0.55 s idle): its return within the hold doubles it, so
    auto stops chasing the gaps; a long idle stretch is taken."""
    machine.cores(2)
    bursts = ([1] * 12 + [0] * 11) * 20 + [0] * 100
    with threads.Governor("auto", sample=FakeLoad(bursts), clock=machine.clock) as gov:
        holds = []
        for _ in range(len(bursts) // 10):
            machine.run(gov, 10 * CHECK, IDLE)
            holds.append(gov.hold)
    assert whys(gov) == ["start", "trial", "kept: faster", "load", "trial", "kept: faster"]
    assert max(holds) == 2 * threads.HOLD and gov.hold == 2 * threads.HOLD
    assert machine.counts[-1] == 2


def test_a_trial_cut_short_by_load_counts_as_lost(machine):
    machine.cores(2)
    load = FakeLoad([1] * 2 + [0] * threads.HOLD + [1, 1, 1])
    with threads.Governor("auto", sample=load, clock=machine.clock) as gov:
        machine.run(gov, (threads.HOLD + 6) * CHECK, {1: 0.001, 2: 0.06})  # long iterations: not yet measured
    assert whys(gov) == ["start", "trial", "load"]
    assert gov.hold == 2 * threads.HOLD


def test_unknown_load_is_left_to_the_trials(machine):
    machine.cores(2)
    with threads.Governor("auto", sample=lambda: None, clock=machine.clock) as gov:
        machine.run(gov, 1.0, IDLE)
    assert machine.counts[0] == 1 and machine.counts[-1] == 2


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
