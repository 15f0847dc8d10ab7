"""The rendered book builds with warnings as errors, from a clean execution cache.

This is what ``make book`` does; the ``built_book`` fixture (tests/conftest.py) does it once per
session, into ``_build``, and tests/test_browser.py then reads the result in a browser. A broken
reference, an unknown citation or a failing cell makes it fail.
"""

import re
from collections import Counter
from pathlib import Path

import pytest

BIB = Path(__file__).resolve().parents[1] / "book" / "references.bib"


def test_the_book_builds_without_warnings(built_book):
    if built_book.returncode is None:
        pytest.skip("--built-book: the book was not built in this session")
    assert built_book.returncode == 0, built_book.summary()
    assert (built_book.html / "book" / "06_simulation.html").exists()


def test_the_bibliography_is_written_in_unicode():
    """LaTeX accents in book/references.bib leak into the alpha labels ({\\'\\i} made
    [JNMartindDB24] of [JNMdDB24]); names are written in Unicode instead."""
    entries = [line for line in BIB.read_text(encoding="utf-8").splitlines() if not line.lstrip().startswith("%")]
    accents = [line.strip() for line in entries if re.search(r"\\['`\"^~=.uvHckbd]\s*\{?\\?[A-Za-z]|\{\\['`\"^~]", line)]
    assert not accents, accents


def test_no_page_declares_a_constant_twice(built_book):
    """An inline script that declares a ``const``, ``let`` or ``class`` and is emitted twice is a
    SyntaxError in the console on every page (sphinx-thebe's was; _config.yml leaves it out of
    the extensions). A repeated script of ``var`` statements only, such as
    sphinx-togglebutton's, is harmless and not counted."""
    pages = sorted(p for p in built_book.html.rglob("*.html") if "_static" not in p.parts)
    assert pages, f"no pages in {built_book.html}: {built_book.summary()}"
    for page in pages:
        scripts = re.findall(r"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", page.read_text(encoding="utf-8"), re.S)
        declaring = [s for s in scripts if re.search(r"(^|[;{}\s])(const|let|class)\s", s)]
        twice = [body.strip()[:80] for body, n in Counter(declaring).items() if n > 1]
        assert not twice, f"{page.relative_to(built_book.html)}: inline scripts emitted twice: {twice}"
