"""The rendered book builds with warnings as errors, from a clean execution cache.

This is what ``make book`` does, into a temporary folder so that every notebook is executed
afresh; a broken reference, an unknown citation or a failing cell makes it fail.
"""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _jupyter_book() -> str | None:
    beside = Path(sys.executable).parent / "jupyter-book"
    return str(beside) if beside.exists() else shutil.which("jupyter-book")


@pytest.mark.skipif(_jupyter_book() is None, reason="jupyter-book is not installed (make venv installs it)")
def test_the_book_builds_without_warnings(tmp_path):
    result = subprocess.run([_jupyter_book(), "build", str(ROOT), "-W", "-n", "--keep-going",
                             "--path-output", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    assert (tmp_path / "_build" / "html" / "book" / "06_simulation.html").exists()
