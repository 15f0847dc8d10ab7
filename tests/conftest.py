"""Shared fixtures and hypothesis profiles for the fldisc test suite.

Profiles (select with ``--hypothesis-profile=<name>`` or ``HYPOTHESIS_PROFILE=<name>``; "ci" is
the default):

- ``ci``: no deadline (symbolic work has very uneven run times), a modest number of examples
  and a fixed seed, so that the whole suite runs in a couple of minutes on two cores;
- ``dev``: fewer examples, for a quick edit–test loop;
- ``thorough``: many more examples, for an occasional long run.
"""

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

import fldisc
from fldisc.numeric import ccode

_COMMON = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True)

# "ci" is derandomized: the same examples on every run, so its run time and its verdict are
# reproducible; "dev" and "thorough" explore new examples each time.
settings.register_profile("ci", max_examples=20, derandomize=True, **_COMMON)
settings.register_profile("dev", max_examples=5, **_COMMON)
settings.register_profile("thorough", max_examples=200, **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def paper():
    """The paper's Example 1 as ready objects (fldisc.examples.paper_example())."""
    return fldisc.examples.paper_example()


# ---------------------------------------------------------------------------------------------
# The rendered book, built once per session (tests/test_book_build.py, tests/test_browser.py)
# ---------------------------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[1]


def pytest_addoption(parser):
    parser.addoption("--built-book", action="store_true", default=False,
                     help="check the book already built in _build/html instead of building it "
                          "(the build test is then skipped)")
    parser.addoption("--executed-book", metavar="DIR", default=None,
                     help="build the book from DIR, a copy of the sources whose notebooks nbmake "
                          "has already executed (pytest --nbmake --overwrite DIR/book), without "
                          "executing them again; the HTML goes to _build/html as usual")


@dataclass(frozen=True)
class BuiltBook:
    html: Path
    returncode: int | None      # None: not built in this session (--built-book)
    log: str = ""

    def summary(self) -> str:
        if self.returncode is None:
            return "reused with --built-book (run `make book` first)"
        return f"jupyter-book exited with {self.returncode}\n{self.log[-6000:]}"


def _jupyter_book() -> str | None:
    beside = Path(sys.executable).parent / "jupyter-book"
    return str(beside) if beside.exists() else shutil.which("jupyter-book")


@pytest.fixture(scope="session")
def built_book(request) -> BuiltBook:
    """The rendered book, once per session, with warnings as errors (``-W -n --keep-going``).

    Three ways, by option:

    - none: ``make book``: a clean ``_build`` (hence a clean execution cache, every notebook
      executed afresh), then ``jupyter-book build .``;
    - ``--executed-book DIR``: DIR holds a copy of the sources whose notebooks nbmake has just
      executed, outputs kept (``make test`` does this, so that every notebook runs once): the book
      is built from it with execution turned off, into ``_build/html``;
    - ``--built-book``: no build; the existing ``_build/html`` is checked.

    After ``make test``, ``_build/html`` and ``_build/screenshots`` are what was checked."""
    html = ROOT / "_build" / "html"
    if request.config.getoption("--built-book"):
        return BuiltBook(html, None)
    exe = _jupyter_book()
    if exe is None:
        pytest.skip("jupyter-book is not installed (make venv installs it)")
    executed = request.config.getoption("--executed-book")
    if executed is None:
        shutil.rmtree(ROOT / "_build", ignore_errors=True)
        command = [exe, "build", str(ROOT), "-W", "-n", "--keep-going"]
    else:
        source = without_execution(Path(executed).resolve())
        shutil.rmtree(html, ignore_errors=True)
        command = [exe, "build", str(source), "--path-output", str(ROOT), "-W", "-n", "--keep-going"]
    result = subprocess.run(command, capture_output=True, text=True, cwd=ROOT)
    return BuiltBook(html, result.returncode, result.stdout + result.stderr)


def without_execution(source: Path) -> Path:
    """``source`` (a copy of the book's sources with executed notebooks) made ready to build
    as it is: its ``_config.yml`` turns execution off, and MathJax is reached through a link to
    the repository's ``_mathjax``. Returns ``source``."""
    config = source / "_config.yml"
    text = config.read_text(encoding="utf-8")
    if "execute_notebooks: force" not in text:
        raise RuntimeError(f"{config}: expected 'execute_notebooks: force' to turn off")
    config.write_text(text.replace("execute_notebooks: force", 'execute_notebooks: "off"'),
                      encoding="utf-8")
    link = source / "_mathjax"
    if not link.exists():
        link.symlink_to(ROOT / "_mathjax", target_is_directory=True)
    return source


# ---------------------------------------------------------------------------------------------
# Doctests (pytest --doctest-modules over fldisc/): examples whose output needs a C compiler
# ---------------------------------------------------------------------------------------------

#: Doctests that build generated C (or print which fast methods apply): skipped, like the C
#: tests of tests/test_numeric.py, on a machine without a C compiler.
NEEDS_C_COMPILER = ("fldisc.numeric.toolchain.build", "fldisc.numeric.ccode.build",
                    "fldisc.simulation.kernel.Kernel", "fldisc.simulation.kernel.LoopLibrary",
                    "fldisc.simulation.digital.DigitalKernel", "fldisc.simulation.driver.run_compiled",
                    "fldisc.simulation.loops.methods_for")


#: The test files that drive Chromium (marked ``browser``).
BROWSER_FILES = ("test_browser.py", "test_jupyterlab.py")


@pytest.hookimpl(tryfirst=True)   # before -m deselects by these markers
def pytest_collection_modifyitems(config, items):
    for item in items:
        if "built_book" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.book)
        if item.path.name in BROWSER_FILES:
            item.add_marker(pytest.mark.browser)
    if not os.environ.get("FLDISC_SLOW"):
        slow = pytest.mark.skip(reason="slow (set FLDISC_SLOW=1 to run)")
        for item in items:
            if item.get_closest_marker("slow"):
                item.add_marker(slow)
    if ccode.compiler() is not None:
        return
    skip = pytest.mark.skip(reason="no C compiler on this machine")
    for item in items:
        if isinstance(item, pytest.DoctestItem) and item.name.startswith(NEEDS_C_COMPILER):
            item.add_marker(skip)
