# Two commands matter (see README.md):
#   make book   build the rendered book into _build/html (sets up .venv and MathJax on first use)
#   make test   run the whole suite: tests/ (the book is built once and read in Chromium) and
#               every notebook in book/ via nbmake
# and one for reading the notebooks live:
#   make lab    open JupyterLab on book/ (sets up .venv on first use; MyST roles render there)
#
# Works on a fresh Debian machine with Python >= 3.11, make and npm; as root it also installs
# Chromium (Debian's package) for the browser test when /usr/bin/chromium is missing.

PYTHON ?= python3
VENV   := .venv
VPY    := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

# MathJax 3 for the rendered book, so that its math typesets offline (no CDN). Installed from the
# npm registry into the ignored folder _mathjax/ (never committed, never under _static/: Jupyter
# Book 1.x would add every *.js there to every page); _config.yml points Sphinx at it. The
# browser test checks that exactly this version typesets every page.
MATHJAX_VERSION := 3.2.2
MATHJAX_STAMP   := _mathjax/.installed-$(MATHJAX_VERSION)

# Debian's Chromium, driven by Playwright in tests/test_browser.py (never `playwright install`).
CHROMIUM ?= /usr/bin/chromium

# Seconds a notebook cell may run under nbmake (matches execute.timeout in _config.yml).
NB_TIMEOUT ?= 600

.PHONY: venv mathjax chromium book test lab clean

# One BLAS thread per process: the book's linear algebra is on small matrices, where OpenBLAS's
# threads only wait on each other, and `make test` already runs two processes on the two cores.
# Measured on the widget test's grid for one system (tests/test_widgets.py, "two masses", twice
# each, the machine loaded): 3.0-4.4 s of CPU with one thread against 6.2-6.5 s with the default.
test book: export OPENBLAS_NUM_THREADS ?= 1
test book: export OMP_NUM_THREADS ?= 1

venv: $(STAMP)

# Reinstall only when the package metadata or the pins change. The install goes through uv
# (from PyPI, pinned in constraints.txt, into the venv itself): the same pinned packages as pip
# installs (same `pip freeze`); `make venv` in a fresh clone, caches warm, took 31 s against pip's
# 86 s on this machine under load. Where uv cannot be installed, pip does it all.
$(STAMP): pyproject.toml constraints.txt
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	if $(VPY) -m pip install -q -c constraints.txt uv; then \
	  $(VPY) -m uv pip install --python $(VPY) -c constraints.txt -e '.[dev]'; \
	else \
	  $(VPY) -m pip install --upgrade pip && \
	  $(VPY) -m pip install -c constraints.txt -e '.[dev]'; \
	fi
	touch $@

mathjax: $(MATHJAX_STAMP)

$(MATHJAX_STAMP):
	@command -v npm >/dev/null || { echo "make: npm is needed to install MathJax $(MATHJAX_VERSION) (apt-get install npm)"; exit 1; }
	rm -rf _mathjax
	npm install --prefix _mathjax --no-save --no-package-lock --no-audit --no-fund mathjax@$(MATHJAX_VERSION)
	test -f _mathjax/node_modules/mathjax/es5/tex-mml-chtml.js
	touch $@

# Installs Chromium where it can (root with apt-get); elsewhere the browser test skips with a
# message, except in CI (CI set), where it fails.
chromium:
	@if [ -x $(CHROMIUM) ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  set -e; apt-get update; DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; \
	else \
	  echo "make: $(CHROMIUM) is missing and cannot be installed here (needs root and apt-get);"; \
	  echo "      tests/test_browser.py will be skipped (install Debian's chromium to run it)"; \
	fi


# The notebooks live, as a Jupyter reader sees them: JupyterLab with jupyterlab-myst (the lab
# extra, part of dev), so that {cite}, {doc} and {numref} render; the kernel is .venv's Python.
# Extra options go through LAB_ARGS, e.g. `make lab LAB_ARGS="--port 8890 --no-browser"`.
LAB_ARGS ?=

lab: venv
	$(VENV)/bin/jupyter lab --notebook-dir=book $(if $(filter 0,$(shell id -u)),--allow-root) $(LAB_ARGS)

# Every notebook is executed once. `make test` runs in two phases, the first failing fast:
#   1. nbmake executes every notebook of a copy of the sources (.executed/: nbmake collects
#      nothing under a _build folder), two at a time (pytest-xdist), keeping their outputs there
#      (--overwrite touches only the copy). The chapters go in the order of NOTEBOOKS: longest
#      first, so that no long one starts last (xdist gives each worker its next chapter in
#      advance: the first worker takes the first two, the second the next two, and so on).
#   2. Two runs side by side, so that neither core waits:
#      - the tests marked `book` (tests/conftest.py: those that read the rendered book, among
#        them the browser test) build the book from that copy without executing it again
#        (--executed-book), with warnings as errors, into _build/html, and read it; their
#        output goes to _build/book-tests.log and is printed when they end;
#      - every other test: the unit, property-based and JupyterLab tests and the doctests of
#        fldisc/ (--doctest-modules, set in pyproject.toml), on two workers; --dist loadfile
#        keeps each test file, and its session fixtures, on one worker.
# Screenshots of every page land in _build/screenshots/.
EXECUTED  := .executed
PYTEST    := $(VPY) -m pytest -p no:cacheprovider
BOOK_LOG  := _build/book-tests.log

# The chapters, longest first as benchmarks/bench_notebooks.py measured them, except that the
# shortest comes second: the first worker runs it after the longest while the second worker
# takes the next two. tests/test_notebooks_clean.py checks that this lists every chapter.
NOTEBOOKS := 09_sampled_data 01_feedback_linearization 07_gallery 10_higher_order \
             11_forward_flatness 06_simulation 08_your_own_system 05_grizzle_test \
             03_main_theorem 04_example_scheme 02_discretization_maps

# Copies the sources into $(EXECUTED) and executes every chapter there, keeping the outputs.
EXECUTE = mkdir -p $(EXECUTED) && cp -a book _config.yml _toc.yml $(EXECUTED)/ && \
	$(PYTEST) -n 2 --nbmake --overwrite --nbmake-timeout=$(NB_TIMEOUT) \
	  $(patsubst %,$(EXECUTED)/book/%.ipynb,$(NOTEBOOKS))

# A clean _build means a clean execution: every notebook is executed afresh, by nbmake on both
# cores in a copy of the sources (as `make test` does, below), and the book is built from that
# copy with execution off (its _config.yml says so; MathJax is reached through a link).
book: venv mathjax
	rm -rf _build $(EXECUTED)
	$(EXECUTE)
	sed -i 's/^\(  *\)execute_notebooks: force$$/\1execute_notebooks: "off"/' $(EXECUTED)/_config.yml
	grep -q 'execute_notebooks: "off"' $(EXECUTED)/_config.yml
	ln -s $(CURDIR)/_mathjax $(EXECUTED)/_mathjax
	$(VENV)/bin/jupyter-book build $(EXECUTED) --path-output . -W -n --keep-going
	@echo "Book built: _build/html/index.html"

test: venv mathjax chromium
	rm -rf _build $(EXECUTED)
	$(EXECUTE)
	mkdir -p _build
	$(PYTEST) --executed-book=$(EXECUTED) -m book tests > $(BOOK_LOG) 2>&1 & book=$$!; \
	$(PYTEST) -n 2 --dist loadfile -m "not book" tests fldisc; others=$$?; \
	wait $$book; book=$$?; \
	echo; echo "== the tests that read the rendered book ($(BOOK_LOG)) =="; cat $(BOOK_LOG); \
	test $$others = 0 && test $$book = 0

clean:
	rm -rf _build .executed .pytest_cache .hypothesis .jupyter_cache *.egg-info _mathjax
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -exec rm -rf {} +
	rm -rf $(VENV)
