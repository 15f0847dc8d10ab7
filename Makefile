# Two commands matter (see README.md):
#   make book   build the rendered book into _build/html (sets up .venv on first use)
#   make test   run the whole suite: tests/ and every notebook in book/ via nbmake
#
# Works on a fresh machine with only Python >= 3.11 and make.

PYTHON ?= python3
VENV   := .venv
VPY    := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

# Seconds a notebook cell may run under nbmake (matches execute.timeout in _config.yml).
NB_TIMEOUT ?= 600

.PHONY: venv book test clean

venv: $(STAMP)

# Reinstall only when the package metadata or the pins change.
$(STAMP): pyproject.toml constraints.txt
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --upgrade pip
	$(VPY) -m pip install -c constraints.txt -e '.[dev]'
	touch $@

# A clean _build means a clean execution cache: every notebook is executed afresh.
book: venv
	rm -rf _build
	$(VENV)/bin/jupyter-book build . -W -n --keep-going
	@echo "Book built: _build/html/index.html"

# --nbmake makes pytest collect every *.ipynb under the given paths as a test item.
test: venv
	$(VPY) -m pytest --nbmake --nbmake-timeout=$(NB_TIMEOUT) tests book

clean:
	rm -rf _build .pytest_cache .hypothesis .jupyter_cache *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -exec rm -rf {} +
	rm -rf $(VENV)
