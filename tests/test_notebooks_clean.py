"""Hygiene of the notebooks in book/ and their agreement with _toc.yml and the Makefile.

Notebooks are stored stripped: no outputs, no execution counts, no saved widget state, and
the kernelspec ``python3`` (the kernel of the environment the book is built in). Every
notebook in book/ is a chapter listed in _toc.yml, and every entry of _toc.yml exists. The
Makefile's NOTEBOOKS (the order in which `make test` gives the chapters to nbmake) lists each
chapter once.

To strip a notebook before committing, e.g.::

    .venv/bin/jupyter nbconvert --clear-output --inplace book/NN_slug.ipynb

and remove ``metadata.widgets`` if Jupyter saved widget state (Settings → "Save Widget State
Automatically" off avoids it).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
BOOK = ROOT / "book"
TOC = ROOT / "_toc.yml"
MAKEFILE = ROOT / "Makefile"


def _is_hidden(path: Path) -> bool:
    return any(part.startswith(".") for part in path.relative_to(ROOT).parts)


def _notebooks() -> list[Path]:
    return sorted(p for p in BOOK.rglob("*.ipynb") if not _is_hidden(p))


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _toc_files(node) -> list[str]:
    """All ``file:`` entries of a jb-book / jb-article toc, at any depth (root included)."""
    found: list[str] = []
    if isinstance(node, dict):
        for key, value in node.items():
            if key in ("root", "file") and isinstance(value, str):
                found.append(value)
            else:
                found.extend(_toc_files(value))
    elif isinstance(node, list):
        for item in node:
            found.extend(_toc_files(item))
    return found


def _strip_suffix(entry: str) -> str:
    for suffix in (".ipynb", ".md"):
        if entry.endswith(suffix):
            return entry[: -len(suffix)]
    return entry


def _problems(path: Path) -> list[str]:
    nb = json.loads(path.read_text(encoding="utf-8"))
    problems: list[str] = []
    for index, cell in enumerate(nb.get("cells", [])):
        where = f"cell {index} ({cell.get('id', 'no id')})"
        if cell.get("cell_type") != "code":
            continue
        if cell.get("outputs"):
            problems.append(f"{where}: has {len(cell['outputs'])} output(s)")
        if cell.get("execution_count") is not None:
            problems.append(f"{where}: execution_count = {cell['execution_count']}")
    metadata = nb.get("metadata", {})
    if "widgets" in metadata:
        problems.append("metadata.widgets: saved widget state")
    kernelspec = metadata.get("kernelspec")
    if not isinstance(kernelspec, dict):
        problems.append("metadata.kernelspec: missing")
    elif kernelspec.get("name") != "python3":
        problems.append(f"metadata.kernelspec.name = {kernelspec.get('name')!r}, expected 'python3'")
    return problems


@pytest.mark.parametrize("path", _notebooks(), ids=_rel)
def test_notebook_is_stripped(path: Path) -> None:
    problems = _problems(path)
    assert not problems, f"{_rel(path)} is not stripped:\n  " + "\n  ".join(problems)


def test_toc_lists_exactly_the_notebooks() -> None:
    toc = yaml.safe_load(TOC.read_text(encoding="utf-8"))
    entries = [_strip_suffix(e) for e in _toc_files(toc)]
    assert entries, "_toc.yml lists no files"

    duplicates = sorted({e for e in entries if entries.count(e) > 1})
    assert not duplicates, f"listed more than once in _toc.yml: {duplicates}"

    missing_files = [
        e for e in entries if not any((ROOT / (e + s)).is_file() for s in (".ipynb", ".md"))
    ]
    assert not missing_files, f"in _toc.yml but no such .ipynb/.md file: {missing_files}"

    listed = set(entries)
    unlisted = [_rel(p) for p in _notebooks() if _strip_suffix(_rel(p)) not in listed]
    assert not unlisted, (
        f"notebooks in book/ missing from _toc.yml: {unlisted} "
        "(add `- file: book/NN_slug` under `chapters`)"
    )


def test_the_makefile_runs_every_chapter_once() -> None:
    text = MAKEFILE.read_text(encoding="utf-8").replace("\\\n", " ")
    match = re.search(r"^NOTEBOOKS\s*:=(.*)$", text, re.M)
    assert match, "the Makefile defines no NOTEBOOKS"
    listed = match.group(1).split()
    chapters = [p.stem for p in _notebooks() if p.parent == BOOK]
    assert sorted(listed) == sorted(chapters), (
        f"Makefile NOTEBOOKS {listed} is not the chapters of book/ {chapters}, each once "
        "(add a new chapter where benchmarks/bench_notebooks.py puts it)"
    )
