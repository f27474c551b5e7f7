"""Command-line habits: no abbreviated options, progress without carriage returns in logs and with
a count that never goes back, refusals before the heavy imports, plain --status wording, outputs
that cannot be written (every command: exit 2, one line naming the path, nothing half-written),
and a CSV whose units column reads without a pandas DtypeWarning."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest
import xarray as xr

import diffswarm
from diffswarm import cli
from diffswarm.cli import main
from diffswarm.core import progress
from diffswarm.export import csv_units, to_csv

TINY = {"network.nodes": 6, "simulation.runs": 2, "simulation.iterations": 12, "simulation.snapshots": [1, 3]}


def one_line(capsys, *needles):
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("diffswarm: error: "), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A tiny mobile scenario, static scenario and study; a mobile results file with frames."""
    d = tmp_path_factory.mktemp("habits")
    (d / "tiny.toml").write_text(diffswarm.presets.paper().replace(**TINY).to_toml())
    (d / "static.toml").write_text(diffswarm.presets.static().replace(**{"graph.nodes": 5, "simulation.runs": 2,
                                                                           "simulation.iterations": 10}).to_toml())
    (d / "study.toml").write_text('[study]\nbase = "paper"\nruns = 2\nmsd_at = [2, 7]\n[sweep]\n'
                                  '"diffusion.mu" = [0.2]\n"simulation.iterations" = [8]\n')
    ds = diffswarm.simulate(diffswarm.presets.paper().replace(**{**TINY, "simulation.record_every": 4}), keep_runs=True)
    diffswarm.save_results(ds, d / "results.nc")
    (d / "afile").write_text("a regular file, so nothing can be made under it")
    return d


# ----------------------------------------------------------------------------------------------
# abbreviations


def _subparsers():
    parser = cli._parser()
    action = next(a for a in parser._actions if isinstance(a, cli.argparse._SubParsersAction))
    return action.choices


def _argv(name, sub):
    """The least command line the sub-command takes (its positionals and required options)."""
    argv = [name]
    for a in sub._actions:
        if not a.option_strings and a.nargs != "?":
            argv.append("x.toml")
        elif a.required:
            argv += [a.option_strings[0], "csv"]
    return argv


def test_no_option_is_taken_for_an_abbreviation_of_a_longer_one(capsys):
    checked = 0
    for name, sub in _subparsers().items():
        options = {o for a in sub._actions for o in a.option_strings}
        for a in sub._actions:
            for opt in a.option_strings:
                short = opt[:-1]
                if not opt.startswith("--") or len(short) < 3 or short in options:
                    continue
                argv = _argv(name, sub) + [short] + (["5"] if a.nargs != 0 else [])
                with pytest.raises(SystemExit) as exc:
                    cli._parser().parse_args(argv)
                assert exc.value.code == 2, argv
                err = capsys.readouterr().err
                assert "unrecognized arguments" in err and short in err and len(err.strip().splitlines()) == 1, argv
                checked += 1
    assert checked > 40  # every sub-command's long options


def test_run_5_is_not_runs_5(files, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", str(files / "tiny.toml"), "--run", "5", "--out", str(files / "never")])
    assert exc.value.code == 2 and "unrecognized arguments: --run 5" in capsys.readouterr().err
    assert not (files / "never").exists()


# ----------------------------------------------------------------------------------------------
# progress


@pytest.fixture
def no_figures(monkeypatch):
    """The progress tests look at stderr only: the figures (most of a tiny run's time) are skipped."""
    from diffswarm import plots

    monkeypatch.setattr(plots, "paper_figures", lambda *a, **k: None)
    monkeypatch.setattr(plots, "world_figures", lambda *a, **k: None)


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _counts(text):
    """The n of every n/total tqdm drew."""
    return [int(n) for n, _ in re.findall(r"(\d+)/(\d+) \[", text)]


def test_no_carriage_returns_where_stderr_is_not_a_terminal(files, capsys, monkeypatch, no_figures):
    monkeypatch.setattr(progress, "SLOW", 0.0)  # a bar would be drawn at once
    out = files / "logged"
    assert main(["run", str(files / "tiny.toml"), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err and "\x1b" not in err
    lines = err.splitlines()
    assert any(line.startswith("diffswarm run: 12 of 12 steps in ") for line in lines), lines
    assert lines[-1].startswith("wrote ")


def test_one_count_that_never_goes_back_for_a_scenario_and_its_baseline(files, monkeypatch, no_figures):
    monkeypatch.setattr(progress, "SLOW", 0.0)
    monkeypatch.setattr(progress, "REFRESH", 0.0)  # draw every step
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    cfg = diffswarm.presets.PRESETS["pursuit"]().replace(**TINY)
    from diffswarm import pursuit

    assert pursuit.changes(cfg)  # a moving target: the scenario and its still-target baseline
    (files / "pursuit.toml").write_text(cfg.to_toml())
    assert main(["run", str(files / "pursuit.toml"), "--out", str(files / "pursuit"), "--quiet"]) == 0
    assert _counts(term.getvalue()) == []  # --quiet: nothing drawn
    assert main(["run", str(files / "pursuit.toml"), "--out", str(files / "pursuit2")]) == 0
    counts = _counts(term.getvalue())
    assert counts and all(b >= a for a, b in zip(counts, counts[1:])), counts
    assert max(counts) == 2 * 12  # both simulations' steps in the one count
    assert "diffswarm run" in term.getvalue()


def test_a_resumed_study_bar_never_drops_to_zero_after_a_slow_first_task(monkeypatch):
    monkeypatch.setattr(progress, "SLOW", 0.0)  # every first step counts as slow: the clock restarts
    monkeypatch.setattr(progress, "REFRESH", 0.0)
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    b = progress.tasks_bar(10, 6, "diffswarm sweep", True)
    for _ in range(4):
        b.update(1)
    b.close()
    counts = _counts(term.getvalue())
    assert counts[0] == 6 and min(counts) == 6 and counts[-1] == 10, counts
    assert b.bar.format_dict["initial"] == 7  # the rate counts the tasks after the slow one


def test_lines_where_stderr_is_a_log(monkeypatch):
    log = io.StringIO()
    monkeypatch.setattr(sys, "stderr", log)
    monkeypatch.setattr(progress, "SLOW", 60.0)
    quick = progress.bar(5, "x", True)
    quick.update(5)
    quick.close()
    assert log.getvalue() == ""  # shorter than SLOW: nothing said
    sweep = progress.tasks_bar(4, 1, "diffswarm sweep", True)
    sweep.update(2)
    sweep.close()
    assert re.fullmatch(r"diffswarm sweep: 3 of 4 tasks in \d+\.\d s\n", log.getvalue())


# ----------------------------------------------------------------------------------------------
# refusals before the work


def test_an_existing_output_folder_is_refused_before_the_config_is_read(files, capsys, monkeypatch):
    out = files / "taken"
    out.mkdir()
    (out / "thesis.tex").write_text("keep")
    import diffswarm.scenario as scenario

    def never(*a, **k):
        raise AssertionError("the config was read before --out was checked")

    monkeypatch.setattr(scenario, "load_config", never)
    for argv in (["run", str(files / "tiny.toml")], ["static", str(files / "static.toml")], ["reproduce"]):
        assert main(argv + ["--out", str(out)]) == 2
        one_line(capsys, str(out), "not a diffswarm output folder")
    study = files / "study_done"
    study.mkdir()
    (study / cli.STUDY_META).write_text("{}")
    import diffswarm.study.spec as spec

    monkeypatch.setattr(spec, "load_study", never)
    assert main(["sweep", str(files / "study.toml"), "--out", str(study)]) == 2
    one_line(capsys, "holds a study; pass --resume")


def test_the_cli_names_the_library_constants_it_checks_against():
    from diffswarm.study import execute, store

    assert cli.EXECUTORS == tuple(execute.EXECUTORS) and cli.STUDY_META == store.META


def test_a_refusal_imports_no_simulation_module(files):
    out = files / "refused"
    out.mkdir()
    (out / "x").write_text("not a set")
    code = ("import sys\n"
            "import diffswarm.cli as cli\n"
            "eager = 'numba' in sys.modules\n"
            f"rc = cli.main(['run', {str(files / 'tiny.toml')!r}, '--out', {str(out)!r}])\n"
            "print(rc, eager, *[m in sys.modules for m in ('numba', 'xarray', 'dask', 'matplotlib')])\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    rc, eager, *heavy = r.stdout.split()
    assert rc == "2" and "not a diffswarm output folder" in r.stderr
    assert eager == "False", "import diffswarm loads numba: the package's names must stay lazy"
    assert heavy == ["False"] * 4, heavy


# ----------------------------------------------------------------------------------------------
# --status


def test_status_says_done_running_and_left_plainly(tmp_path):
    st = {"total": 10, "done": 3, "running": 2, "left": 5, "active": True}
    head = f"{tmp_path}: 3 of 10 tasks done, 2 running, 5 left (not started)"
    assert cli.status_text(tmp_path, st) == head + "; a process is computing the study now"
    done = {"total": 4, "done": 4, "running": 0, "left": 0, "active": False}
    assert cli.status_text(tmp_path, done).endswith("4 of 4 tasks done, 0 running, 0 left (not started); the study is complete")
    stopped = {"total": 10, "done": 3, "running": 0, "left": 7, "active": False}
    assert cli.status_text(tmp_path, stopped) == (f"{tmp_path}: 3 of 10 tasks done, 0 running, 7 left (not started); nothing "
                                                  f"is computing it: continue with diffswarm sweep STUDY.toml --out {tmp_path} --resume")
    (tmp_path / "running.json").write_text(json.dumps({"pid": 999999999, "host": "h", "in_flight": ["g0"]}))
    stale = cli.status_text(tmp_path, stopped)
    assert "running.json names process 999999999, which has ended: the tasks it had started count as left" in stale


def test_status_on_the_command_line(tmp_path, capsys, monkeypatch):
    from diffswarm.study import store

    monkeypatch.setattr(store, "status", lambda out: {"total": 2, "done": 1, "running": 1, "left": 0, "active": True})
    assert main(["sweep", "--status", str(tmp_path)]) == 0
    assert capsys.readouterr().out == f"{tmp_path}: 1 of 2 tasks done, 1 running, 0 left (not started); a process is computing the study now\n"


# ----------------------------------------------------------------------------------------------
# outputs that cannot be written


def _commands(d, out_file, out_dir):
    return {
        "run": ["run", str(d / "tiny.toml"), "--out", out_dir],
        "reproduce": ["reproduce", "--runs", "2", "--iterations", "12", "--out", out_dir],
        "static": ["static", str(d / "static.toml"), "--out", out_dir],
        "sweep": ["sweep", str(d / "study.toml"), "--out", out_dir],
        "export csv": ["export", str(d / "results.nc"), "--to", "csv", "--out", out_file + ".csv"],
        "export mat": ["export", str(d / "results.nc"), "--to", "mat", "--out", out_file + ".mat"],
        "animate": ["animate", str(d / "results.nc"), "--out", out_file + ".gif"],
    }


WHERE = ["under a file", "missing parents under a file"] + (["in /proc"] if os.path.isdir("/proc/self") else [])
COMMANDS = list(_commands(__import__("pathlib").Path("."), "", ""))


@pytest.mark.parametrize("where", WHERE)
@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_refuses_an_output_it_cannot_write(files, capsys, command, where):
    base = {"under a file": files / "afile", "missing parents under a file": files / "afile" / "a" / "b",
            "in /proc": __import__("pathlib").Path("/proc")}[where]  # /proc: nothing can be made there, even by root
    argv = _commands(files, str(base / "out"), str(base / "o"))[command]
    before = sorted(os.listdir(files))
    assert main(argv) == 2
    line = one_line(capsys)
    target = argv[argv.index("--out") + 1]
    assert target in line or (where != "in /proc" and f"{base} does not exist" in line), line
    assert sorted(os.listdir(files)) == before  # nothing made, nothing half-written


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root writes into any folder")
def test_a_folder_without_write_permission(files, capsys, tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        for argv in _commands(files, str(locked / "out"), str(locked / "o")).values():
            assert main(argv) == 2
            one_line(capsys, "Permission denied")
        assert os.listdir(locked) == []
    finally:
        locked.chmod(0o700)


def test_an_error_while_exporting_is_one_line_and_leaves_no_part_file(files, capsys, monkeypatch, tmp_path):
    export = sys.modules["diffswarm.export"]  # diffswarm.export is the function

    def full(ds, path):
        with open(path, "w") as f:
            f.write("half a csv")
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(export, "to_csv", full)
    out = tmp_path / "r.csv"
    assert main(["export", str(files / "results.nc"), "--to", "csv", "--out", str(out)]) == 2
    one_line(capsys, f"cannot write {out}: No space left on device")
    assert os.listdir(tmp_path) == []


def test_an_error_while_a_study_writes_is_one_line(files, capsys, monkeypatch, tmp_path):
    from diffswarm.study import execute

    def full(*a, **k):
        raise OSError(28, "No space left on device", str(tmp_path / "o" / "results.zarr"))

    monkeypatch.setattr(execute, "run", full)
    assert main(["sweep", str(files / "study.toml"), "--out", str(tmp_path / "o")]) == 2
    one_line(capsys, f"cannot write the study in {tmp_path / 'o'}: No space left on device")


def test_a_scheduler_lost_during_a_study_is_one_line(files, capsys, monkeypatch, tmp_path):
    from diffswarm.study import execute

    class CommClosedError(OSError):  # what distributed raises: an OSError with no file name
        pass

    def lost(*a, **k):
        raise CommClosedError("in <TCP (closed) ConnectionPool.gather local=tcp://127.0.0.1:5 remote=tcp://127.0.0.1:8786>: Stream is closed")

    monkeypatch.setattr(execute, "run", lost)
    assert main(["sweep", str(files / "study.toml"), "--out", str(tmp_path / "o")]) == 2
    one_line(capsys, "the study stopped: CommClosedError: in <TCP (closed)")


class _FullStdout(io.StringIO):
    def write(self, text):
        raise OSError(28, "No space left on device")

    def fileno(self):
        raise io.UnsupportedOperation("no file descriptor")  # never the real one: the test process keeps its stdout


@pytest.mark.parametrize("preset", ["paper", "study"])
def test_a_config_that_cannot_be_written_to_stdout(capsys, monkeypatch, preset):
    monkeypatch.setattr(sys, "stdout", _FullStdout())
    assert main(["config", "--preset", preset]) == 2
    one_line(capsys, "cannot write to standard output: No space left on device")


# ----------------------------------------------------------------------------------------------
# the CSV's units column


def _units_dataset(n_iter=140_000):
    """A dimensionless curve longer than pandas' first chunk (2^17 rows), then short variables in
    dB and without units: the units column in one long stretch and then others."""
    ds = xr.Dataset({"msd": (("algorithm", "iteration"), np.ones((1, n_iter)), {"units": "1"}),
                     "msd_db": (("algorithm", "short"), np.zeros((1, 100)), {"units": "dB"}),
                     "odd": (("algorithm", "short"), np.zeros((1, 100)), {"units": ""})},
                    coords={"algorithm": ["atc"], "iteration": np.arange(n_iter)})
    ds.attrs["kind"] = "static"
    return ds


def test_the_units_column_is_text_in_every_row(tmp_path):
    ds = _units_dataset(2000)
    to_csv(ds, tmp_path / "u.csv")
    import csv

    with open(tmp_path / "u.csv", newline="") as f:
        units = [row["units"] for row in csv.DictReader(f)]
    assert len(units) == 2000 + 2 * 100 and set(units) == {"dimensionless", "dB", "unspecified"}
    for u in set(units):  # neither empty (missing) nor a number in any row
        with pytest.raises(ValueError):
            float(u)
    assert csv_units("1") == "dimensionless" and csv_units("") == "unspecified" and csv_units(None) == "unspecified"
    assert csv_units("distance unit^2") == "distance unit^2" and csv_units("10") == "units 10"
    assert csv_units("NaN") == "units NaN" and csv_units("null") == "units null"


def test_the_units_column_reads_without_a_dtype_warning(tmp_path):
    pd = pytest.importorskip("pandas")
    to_csv(_units_dataset(), tmp_path / "u.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a DtypeWarning (mixed types across chunks) fails here
        df = pd.read_csv(tmp_path / "u.csv")
    assert df.units.map(type).eq(str).all() and df.units.nunique() == 3
