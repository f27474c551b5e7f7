"""A release is known to install: the wheel and the sdist build, the wheel installs into a fresh
virtual environment, and ``diffswarm --version`` and one tiny simulation run from it.

The default test installs the wheel without its dependencies and lends the fresh environment this
one's site-packages (a ``.pth`` line, which adds a directory but processes no ``.pth`` file in it,
so this checkout's editable install stays invisible): it checks what the wheel holds and that it
runs, offline and in seconds. ``pytest -m slow -k packaging`` installs the wheel with its
dependencies from the package index, as a user's ``pip install`` does.
"""

import os
import subprocess
import sys
import sysconfig
import tarfile
import venv
import zipfile
from pathlib import Path

import pytest

import diffswarm

ROOT = Path(__file__).resolve().parents[1]
TINY = ("import diffswarm, numpy as np; "
        "cfg = diffswarm.presets.static().replace(**{'graph.nodes': 4, 'data.taps': 2, 'simulation.iterations': 20, "
        "'simulation.algorithms': ['atc']}); "
        "ds = diffswarm.simulate_static(cfg, runs=2, seed=1); "
        "assert np.isfinite(ds.msd.values).all(); print(diffswarm.__file__)")


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    r = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--wheel", "--sdist", "--outdir", str(out), str(ROOT)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    wheels, sdists = list(out.glob("*.whl")), list(out.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, list(out.iterdir())
    return wheels[0], sdists[0]


def _fresh_env(path: Path) -> Path:
    venv.EnvBuilder(with_pip=True, clear=True).create(path)
    return path / "bin" / "python"


def _run(python: Path, *args, cwd: Path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    return subprocess.run([str(python), *args], capture_output=True, text=True, timeout=900, cwd=cwd, env=env)


def test_the_wheel_and_the_sdist_hold_the_package_its_licence_and_its_marker(dist):
    wheel, sdist = dist
    version = diffswarm.__version__
    assert wheel.name.startswith(f"diffswarm-{version}-") and sdist.name == f"diffswarm-{version}.tar.gz"
    names = zipfile.ZipFile(wheel).namelist()
    assert "diffswarm/py.typed" in names and "diffswarm/stages/channel.py" in names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names), [n for n in names if "dist-info" in n]
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    assert f"Version: {version}" in meta and "License-Expression: MIT" in meta
    members = tarfile.open(sdist).getnames()
    top = f"diffswarm-{version}"
    for f in ("LICENSE", "CITATION.cff", "CHANGELOG.md", "README.md", "pyproject.toml", "src/diffswarm/py.typed"):
        assert f"{top}/{f}" in members, f


def test_the_citation_and_the_changelog_name_this_version():
    version = diffswarm.__version__
    cff = (ROOT / "CITATION.cff").read_text(encoding="utf-8")
    assert f"\nversion: {version}\n" in cff and "cff-version: 1.2.0" in cff
    assert f"## [{version}]" in (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    r = subprocess.run([sys.executable, "-m", "diffswarm.cli", "--version"], capture_output=True, text=True, timeout=120)
    assert r.stdout.strip() == f"diffswarm {version}", r.stdout + r.stderr


def test_the_wheel_installs_into_a_fresh_environment_and_runs(dist, tmp_path):
    wheel, _ = dist
    python = _fresh_env(tmp_path / "env")
    r = _run(python, "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    site = Path(_run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=tmp_path).stdout.strip())
    (site / "_lent_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    cli = tmp_path / "env" / "bin" / "diffswarm"
    r = subprocess.run([str(cli), "--version"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == f"diffswarm {diffswarm.__version__}", r.stdout + r.stderr
    r = _run(python, "-c", TINY, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    # the installed wheel ran, not this checkout
    assert Path(r.stdout.strip().splitlines()[-1]).resolve().is_relative_to((tmp_path / "env").resolve())


@pytest.mark.slow
def test_the_wheel_installs_with_its_dependencies_from_the_index(dist, tmp_path):
    wheel, _ = dist
    python = _fresh_env(tmp_path / "env")
    r = _run(python, "-m", "pip", "install", "-q", str(wheel), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    r = subprocess.run([str(tmp_path / "env" / "bin" / "diffswarm"), "--version"], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert r.stdout.strip() == f"diffswarm {diffswarm.__version__}", r.stdout + r.stderr
    r = _run(python, "-c", TINY, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
