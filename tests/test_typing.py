"""The public API's type hints, checked by mypy ([tool.mypy] in pyproject.toml).

What it covers: ``tests/typing/public_api.py`` calls the public API as a user does (the top-level
names, the scenarios' ``replace`` / ``from_toml`` / ``from_dict``, simulate, save and load,
studies) with the types the documentation promises, and mypy checks it together with the modules
that define those names (``CHECKED`` below). The rest of the package is followed silently: its
own errors are not reported. Under ``-m slow``: mypy takes 30-45 s from an empty cache here.
"""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ["tests/typing/public_api.py", "src/diffswarm/__init__.py", "src/diffswarm/errors.py", "src/diffswarm/kinds.py",
           "src/diffswarm/scenario/__init__.py", "src/diffswarm/scenario/presets.py", "src/diffswarm/core/dataset.py"]


@pytest.mark.slow
def test_the_public_api_type_checks(tmp_path):
    r = subprocess.run([sys.executable, "-m", "mypy", "--cache-dir", str(tmp_path / "cache"), *CHECKED],
                       capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert r.returncode == 0, r.stdout[-6000:] + r.stderr[-2000:]
