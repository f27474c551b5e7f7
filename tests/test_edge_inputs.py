"""Edge inputs that used to crash with a traceback (issue 22): each is refused in one line, exit
status 2, naming the field or option: an integral float or a bool for a choice of integers, TOML
nested too deep at every TOML entry point, a field named without its section, a file of the other
kind, a scheduler address that is malformed, answers HTTP or never answers, duplicate sweep values
of the field's type, and files named by a config that do not hold finite numbers."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_hardening import one_line_error  # one line on stderr, no traceback

from diffswarm import Config, StaticConfig, presets
from diffswarm.cli import main
from diffswarm.core.constraints import Choice, Int
from diffswarm.core.inputs import read_matrix
from diffswarm.errors import ConfigError
from diffswarm.scenario import overrides
from diffswarm.study import execute
from diffswarm.study.spec import from_toml as study_from_toml
from diffswarm.study.spec import load_study

DEEP = 600  # deeper than tomllib can follow within Python's recursion limit
DEEP_ARRAY = "[" * DEEP + "]" * DEEP
DEEP_TABLE = "{a = " * DEEP + "1" + "}" * DEEP


def refused(capsys, argv, *needles) -> str:
    """main(argv) exits 2 with one line on stderr holding every needle."""
    assert main(argv) == 2, argv
    return one_line_error(capsys, *needles)


# ----------------------------------------------------------------------------------------------
# a choice of integers refuses what an integer field refuses


@pytest.mark.parametrize("value", [2.0, 3.0, True, False, np.float64(2.0), "2", [2]])
def test_a_choice_of_integers_refuses_floats_bools_and_strings(value):
    with pytest.raises(ConfigError, match=r"network\.dim: must be one of 2, 3"):
        Choice((2, 3))(value, "network.dim")
    with pytest.raises(ConfigError, match="must be an integer"):  # the same values an integer field refuses
        Int(2, 3)(value, "x")


def test_a_choice_takes_its_own_values_and_gives_them_back():
    c = Choice((2, 3))
    assert c(2, "p") == 2 and type(c(np.int64(3), "p")) is int
    assert Choice((True, False))(True, "p") is True
    with pytest.raises(ConfigError):
        Choice((True, False))(1, "p")
    assert Choice(("a", "b"))("b", "p") == "b"
    with pytest.raises(ConfigError, match="did you mean 'bb'"):
        Choice(("a", "bb"))("b", "p")
    with pytest.raises(ConfigError, match=r"a float: write an integer"):
        Choice((2, 3))(2.0, "p")


def test_numbers_past_the_largest_float_and_numpy_scalars():
    for digits in ("9" * 400, "-" + "9" * 400):  # TOML integers have no bound; float() overflows
        with pytest.raises(ConfigError, match=r"motion\.xi1: must be >= 0, got an integer of 400 digits"):
            Config.from_toml(f"[motion]\nxi1 = {digits}\n")
    cfg = Config().replace(**{"motion.xi1": np.float32(0.5), "diffusion.share_data": np.False_})
    assert cfg.motion.xi1 == 0.5 and type(cfg.motion.xi1) is float and cfg.diffusion.share_data is False
    with pytest.raises(ConfigError, match="must be a number"):
        Config().replace(**{"motion.xi1": np.True_})


def test_network_dim_2_0_is_refused_by_the_loader_and_the_cli(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"network\.dim: .*got 2\.0"):
        Config.from_toml("[network]\ndim = 2.0\n")
    (tmp_path / "c.toml").write_text("[network]\ndim = 2.0\n")
    refused(capsys, ["run", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o"), "--quiet"], "network.dim", "2.0")
    refused(capsys, ["reproduce", "--set", "network.dim=3.0", "--out", str(tmp_path / "o"), "--quiet"], "network.dim", "3.0")
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------------------------
# TOML nested too deep, at every entry point


@pytest.mark.parametrize("deep", [DEEP_ARRAY, DEEP_TABLE], ids=["arrays", "inline-tables"])
def test_toml_nested_too_deep_is_malformed_toml(deep):
    for read in (Config.from_toml, StaticConfig.from_toml, study_from_toml):
        with pytest.raises(ConfigError, match="malformed TOML: arrays or inline tables nested too deep"):
            read(f"[simulation]\nx = {deep}\n")
    with pytest.raises(ConfigError, match=r"--set: motion\.xi1: malformed TOML value"):
        overrides.parse_set(f"motion.xi1={deep}")


def test_toml_nested_too_deep_through_the_cli(tmp_path, capsys):
    deep = tmp_path / "deep.toml"
    deep.write_text(f"[simulation]\nx = {DEEP_ARRAY}\n")
    out = str(tmp_path / "o")
    refused(capsys, ["run", str(deep), "--out", out], "deep.toml", "nested too deep")
    refused(capsys, ["static", str(deep), "--out", out], "nested too deep")
    refused(capsys, ["sweep", str(deep), "--out", out], "nested too deep")
    refused(capsys, ["reproduce", "--set", f"motion.xi1={DEEP_ARRAY}", "--out", out], "--set", "nested too deep")
    (tmp_path / "s.toml").write_text('[study]\nbase = "deep.toml"\n[sweep]\n"motion.xi1" = [0.5]\n')
    refused(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", out], "study.base", "nested too deep")
    assert not Path(out).exists()


# ----------------------------------------------------------------------------------------------
# a field named without its section


@pytest.mark.parametrize("name, meant", [("xi1", "motion.xi1"), ("xl1", "motion.xi1"), ("s", "stepsize.s"),
                                         ("eps", "stepsize.nlms.eps"), ("radius", "neighbors.radius")])
def test_a_bare_field_name_suggests_its_path(name, meant):
    with pytest.raises(ConfigError, match="did you mean") as info:
        overrides.apply(presets.paper(), sets=[f"{name}=0.5"])
    assert meant in str(info.value).split("did you mean", 1)[1]
    assert str(info.value).startswith("--set: expected section.key=value")


def test_a_name_like_no_field_gets_no_suggestion_and_a_wrong_section_names_the_right_one():
    with pytest.raises(ConfigError) as info:
        overrides.apply(presets.paper(), sets=["zzzz=1"])
    assert "did you mean" not in str(info.value)
    with pytest.raises(ConfigError, match=r"diffusion\.xi1: unknown key; did you mean motion\.xi1\?"):
        overrides.apply(presets.paper(), sets=["diffusion.xi1=0.5"])
    with pytest.raises(ConfigError, match=r"diffusion\.xi1: unknown key; did you mean motion\.xi1\?"):
        Config.from_toml("[diffusion]\nxi1 = 0.5\n")
    with pytest.raises(ConfigError, match="did you mean diffusion.mu"):
        overrides.apply(StaticConfig(), sets=["mu=[0.1]"])


def test_a_bare_name_in_replace_and_a_single_set_string():
    with pytest.raises(ConfigError, match=r"xi1: not a section\.field path \(did you mean motion\.xi1\?\)"):
        Config().replace(xi1=0.5)
    cfg, _ = overrides.apply(Config(), sets="motion.xi1=0.25")  # one assignment, not its characters
    assert cfg.motion.xi1 == 0.25


def test_a_bare_name_through_the_cli_and_as_a_study_axis(tmp_path, capsys):
    refused(capsys, ["reproduce", "--set", "xi1=0.5", "--out", str(tmp_path / "o")], "--set", "did you mean motion.xi1?")
    with pytest.raises(ConfigError, match=r"sweep\.xi1: an axis is a config path .*did you mean motion\.xi1\?"):
        study_from_toml('[study]\nbase = "paper"\n[sweep]\n"xi1" = [0.2, 0.8]\n')


# ----------------------------------------------------------------------------------------------
# a file of the other kind says which command runs it


def test_a_file_of_another_kind_names_its_command(tmp_path, capsys):
    mobile, static, study = tmp_path / "m.toml", tmp_path / "st.toml", tmp_path / "sw.toml"
    mobile.write_text("[motion]\nxi1 = 0.5\n")
    static.write_text("[graph]\nnodes = 5\n")
    study.write_text('[study]\nbase = "paper"\n[sweep]\n"motion.xi1" = [0.5]\n')
    out = str(tmp_path / "o")
    refused(capsys, ["static", str(mobile), "--out", out], "this is a mobile scenario", f"`diffswarm run {mobile}`")
    refused(capsys, ["run", str(static), "--out", out], "this is a static scenario", f"`diffswarm static {static}`")
    refused(capsys, ["run", str(study), "--out", out], "this is a study file", f"`diffswarm sweep {study}`")
    refused(capsys, ["sweep", str(mobile), "--out", out], "this is a mobile scenario", f"`diffswarm run {mobile}`")
    refused(capsys, ["sweep", str(static), "--out", out], "this is a static scenario", f"`diffswarm static {static}`")
    assert not Path(out).exists()
    # sections both kinds have, with a key only the other kind's has
    static.write_text("[simulation]\ntheory = false\n[diffusion]\nmu = [0.02]\n")
    refused(capsys, ["run", str(static), "--out", out], f"`diffswarm static {static}`")
    mobile.write_text("[simulation]\nsnapshots = [10]\n")
    refused(capsys, ["static", str(mobile), "--out", out], f"`diffswarm run {mobile}`")
    # a value wrong for the kind asked for is reported as such, though the other kind would read it
    mobile.write_text("[simulation]\niterations = 100\n")  # the default snapshots go up to 150
    refused(capsys, ["run", str(mobile), "--out", out], "simulation.snapshots")
    mobile.write_text("[motion]\nxi1 = -1.0\n")
    refused(capsys, ["run", str(mobile), "--out", out], "motion.xi1")


def test_a_study_base_of_the_wrong_kind_names_the_study_field(tmp_path):
    (tmp_path / "m.toml").write_text("[motion]\nxi1 = 0.5\n")
    (tmp_path / "sw.toml").write_text('[study]\nbase = "paper"\n')
    (tmp_path / "a.toml").write_text('[study]\nbase = "m.toml"\nkind = "static"\n')
    with pytest.raises(ConfigError, match=r"study\.kind: .*m\.toml is a mobile scenario, not 'static'"):
        load_study(tmp_path / "a.toml")
    (tmp_path / "b.toml").write_text('[study]\nbase = "sw.toml"\n')
    with pytest.raises(ConfigError, match=r"study\.base: must be a scenario file, but .*sw\.toml is a study file"):
        load_study(tmp_path / "b.toml")
    with pytest.raises(ConfigError, match="read it as a StaticConfig"):
        Config.from_toml("[graph]\nnodes = 5\n")


# ----------------------------------------------------------------------------------------------
# a scheduler that cannot be reached: one line, exit 2, bounded


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:87x6", "tcp://127.0.0.1:0", "tcp://127.0.0.1:65536", "127.0.0.1",
                                     "http://127.0.0.1:8787", "inproc://x", "tcp://:8786", "tcp://a b:8786", "", "tcp://h:8786/x",
                                     "tcp://::1:8786"])
def test_a_malformed_scheduler_address_is_refused(address):
    with pytest.raises(ConfigError, match=r"--scheduler: must be \[SCHEME://\]HOST:PORT"):
        execute.scheduler_address(address)


def test_well_formed_scheduler_addresses():
    assert execute.scheduler_address("10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    assert execute.scheduler_address("tls://host.example:1") == "tls://host.example:1"
    assert execute.scheduler_address("tcp://[::1]:65535") == "tcp://[::1]:65535"


class _Server:
    """A loopback TCP server that answers every connection as ``reply`` says (None: never)."""

    def __init__(self, reply: bytes | None):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.reply is not None:
                try:
                    c.settimeout(2)
                    c.recv(65536)
                    c.sendall(self.reply)
                except OSError:
                    pass

    def close(self):
        self.sock.close()
        for c in self.conns:
            c.close()


HTTP = b"HTTP/1.1 200 OK\r\nContent-Type: text/html\r\nContent-Length: 5\r\n\r\nhello"


@pytest.mark.parametrize("reply, needle", [(HTTP, "not as a Dask scheduler"), (None, "gave no answer")], ids=["http", "silent"])
def test_a_scheduler_that_answers_http_or_never_is_one_line_and_bounded(reply, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(execute, "SCHEDULER_TIMEOUT", 0.5)
    server = _Server(reply)
    (tmp_path / "s.toml").write_text('[study]\nbase = "paper"\nruns = 1\n[sweep]\n"motion.xi1" = [0.5]\n')
    try:
        t0 = time.perf_counter()
        refused(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--executor", "dask",
                         "--scheduler", f"tcp://127.0.0.1:{server.port}", "--quiet"], "--scheduler", "cannot reach", needle)
        assert time.perf_counter() - t0 < 15
    finally:
        server.close()
    assert not (tmp_path / "o").exists()


def test_nothing_listening_and_a_malformed_port_through_the_cli(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(execute, "SCHEDULER_TIMEOUT", 0.5)
    free = socket.create_server(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()  # nothing listens there now
    (tmp_path / "s.toml").write_text('[study]\nbase = "paper"\nruns = 1\n[sweep]\n"motion.xi1" = [0.5]\n')
    argv = ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--executor", "dask", "--quiet", "--scheduler"]
    refused(capsys, argv + [f"tcp://127.0.0.1:{port}"], "--scheduler", "could not connect within 0.5 s")
    refused(capsys, argv + ["tcp://127.0.0.1:87x6"], "--scheduler: must be", "87x6")
    assert not (tmp_path / "o").exists()


def test_the_default_scheduler_deadline_is_about_30_s_or_less():
    assert 1 <= execute.SCHEDULER_TIMEOUT and execute.SCHEDULER_TIMEOUT + 2 <= 30


# ----------------------------------------------------------------------------------------------
# sweep duplicates compared as values of the field's type


def test_sweep_duplicates_are_compared_as_values_of_the_field():
    study = '[study]\nbase = "paper"\n[sweep]\n'
    with pytest.raises(ConfigError, match=r"sweep\.motion\.xi1: lists 6 and 6\.0, the same value"):
        study_from_toml(study + '"motion.xi1" = [6, 6.0]\n')
    with pytest.raises(ConfigError, match=r"sweep\.motion\.xi1: lists 0\.0 and -0\.0"):
        study_from_toml(study + '"motion.xi1" = [0.0, -0.0]\n')
    with pytest.raises(ConfigError, match=r"sweep\.network\.nodes\[1\]: .*must be an integer.*got 6\.0"):
        study_from_toml(study + '"network.nodes" = [6, 6.0]\n')
    assert len(study_from_toml(study + '"motion.xi1" = [6, 7.0]\n').points()) == 2


def test_a_range_axis_is_counted_before_it_is_made():
    for stop in (10**30, 100_002):  # 10**30 values would never finish (len() of it overflows)
        with pytest.raises(ConfigError, match=r"sweep\.simulation\.iterations\.range: gives more than the 100000 values"):
            study_from_toml(f'[study]\nbase = "paper"\n[sweep]\n"simulation.iterations" = {{ range = [1, {stop}] }}\n')


def test_sweep_duplicates_through_the_cli(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('[study]\nbase = "paper"\nruns = 1\n[sweep]\n"motion.xi1" = [6, 6.0]\n')
    refused(capsys, ["sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"), "--quiet"], "sweep.motion.xi1", "6.0")
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------------------------
# files that a config names


def _files(d: Path) -> dict:
    """name -> what read_matrix must say of it."""
    np.save(d / "strings.npy", np.array([["a", "b"]] * 3))
    np.save(d / "objects.npy", np.array([[1, None]], dtype=object), allow_pickle=True)
    np.save(d / "complex.npy", np.ones((3, 2)) * 1j)
    np.save(d / "records.npy", np.zeros(3, dtype=[("a", float), ("b", float)]))
    np.save(d / "bools.npy", np.ones((3, 2), bool))
    np.save(d / "nan.npy", np.array([[1.0, np.nan]]))
    np.save(d / "flat.npy", np.arange(3.0))
    np.save(d / "none.npy", np.zeros((0, 2)))
    np.savez(d / "archive.npz", a=np.ones((3, 2)))
    (d / "archive.npz").rename(d / "archive.npy")
    (d / "pickle.npy").write_bytes(b"\x80\x04\x95\x05\x00\x00\x00\x00\x00\x00\x00]\x94K\x01a.")
    (d / "truncated.npy").write_bytes((d / "nan.npy").read_bytes()[:70])
    (d / "text.csv").write_text("1,2\n3,x\n")
    (d / "ragged.csv").write_text("1,2\n3\n")
    (d / "empty.csv").write_text("")
    (d / "binary.csv").write_bytes(b"\xff\xfe\x00\x01")
    (d / "inf.csv").write_text("1,inf\n")
    (d / "folder.npy").mkdir()
    return {"strings.npy": "array of strings", "objects.npy": "pickled Python objects", "complex.npy": "complex numbers",
            "records.npy": "records", "bools.npy": "booleans", "nan.npy": "finite numbers", "flat.npy": "2-D array",
            "none.npy": "no numbers", "archive.npy": "not a single .npy array", "pickle.npy": "pickled Python objects",
            "truncated.npy": "cannot read", "text.csv": "cannot read", "ragged.csv": "cannot read", "empty.csv": "no numbers",
            "binary.csv": "cannot read", "inf.csv": "finite numbers", "folder.npy": "is a folder", "missing.npy": "file not found",
            "/dev/zero": "not a regular file"}


def test_read_matrix_refuses_every_file_that_is_not_a_table_of_finite_numbers(tmp_path):
    for name, needle in _files(tmp_path).items():
        with pytest.raises(ConfigError, match="initial.file: ") as info:
            read_matrix(name, "initial.file", tmp_path)
        assert needle in str(info.value) and "\n" not in str(info.value), (name, str(info.value))
    np.save(tmp_path / "ok.npy", np.arange(6).reshape(3, 2))
    (tmp_path / "ok.csv").write_text("1,2\n3,4\n")
    assert read_matrix("ok.npy", "f", tmp_path).dtype == float
    assert read_matrix(tmp_path / "ok.csv", "f").tolist() == [[1, 2], [3, 4]]
    assert read_matrix("bools.npy", "f", tmp_path, booleans=True).tolist() == [[1, 1]] * 3


def test_files_named_by_a_config_are_refused_in_one_line_through_the_cli(tmp_path, capsys):
    np.save(tmp_path / "strings.npy", np.array([["a", "b"]] * 5))
    (tmp_path / "m.toml").write_text('[network]\nnodes = 5\n[initial]\nplacement = "file"\nfile = "strings.npy"\n')
    refused(capsys, ["run", str(tmp_path / "m.toml"), "--runs", "1", "--iterations", "5", "--out", str(tmp_path / "o"), "--quiet"],
            "initial.file", "strings")
    (tmp_path / "s.toml").write_text('[graph]\nkind = "adjacency"\nadjacency_file = "strings.npy"\n')
    refused(capsys, ["static", str(tmp_path / "s.toml"), "--runs", "1", "--iterations", "5", "--out", str(tmp_path / "o"), "--quiet"],
            "graph.adjacency_file", "strings")
    np.save(tmp_path / "objects.npy", np.array([[0, None]], dtype=object), allow_pickle=True)
    (tmp_path / "s.toml").write_text('[graph]\nkind = "adjacency"\nadjacency_file = "objects.npy"\n')
    refused(capsys, ["static", str(tmp_path / "s.toml"), "--runs", "1", "--iterations", "5", "--out", str(tmp_path / "o"), "--quiet"],
            "graph.adjacency_file", "never loaded")
    assert not (tmp_path / "o").exists()


def test_an_explorer_host_that_does_not_resolve_is_named_as_the_host():
    from diffswarm.explore import serve

    with pytest.raises(ConfigError, match=r"--host.*no such host"):
        serve(port=5999, host="no such host", show=False, warm=False)


def test_the_integer_hint_is_only_for_a_choice_of_integers():
    with pytest.raises(ConfigError, match="write an integer") as info:
        Choice((2, 3))(2.0, "network.dim")
    with pytest.raises(ConfigError) as info:
        Choice((0.5, 1.0))(0.7, "x.y")
    assert "integer" not in str(info.value) and "must be one of 0.5, 1.0, got 0.7" in str(info.value)


def test_a_text_file_named_npy_is_not_called_a_pickle(tmp_path):
    (tmp_path / "x.npy").write_text("1,2\n3,4\n")
    with pytest.raises(ConfigError, match=r"initial\.file: .*x\.npy is not a \.npy file \(it has no NumPy header\)"):
        read_matrix("x.npy", "initial.file", tmp_path)
    import pickle

    (tmp_path / "p.npy").write_bytes(pickle.dumps([[1.0, 2.0]]))
    with pytest.raises(ConfigError, match="pickled Python objects, which are never loaded"):
        read_matrix("p.npy", "initial.file", tmp_path)
