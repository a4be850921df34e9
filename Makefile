# aocs-workbench — every target installs what it needs (from environment.lock) first.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-$(shell sha256sum environment.lock pyproject.toml 2>/dev/null | sha256sum | cut -c1-12)
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9]*.ipynb))
LIB := $(wildcard aocs_lib/*.py aocs_lib/*/*.py) $(wildcard data/scenarios/*.toml data/designs/*.nc)
PROFILE ?= paper
export PYTHONHASHSEED := 0
export MPLBACKEND := Agg

.PHONY: setup test quick reproduce lab bench lock fetch-bugsat1 lint docs clean help

help:
	@echo "make reproduce  run every notebook at paper scale into reports/ (+ reports/index.html)"
	@echo "make test       the test suite, including the notebooks at quick profile"
	@echo "make lint       ruff and the import layers (lint-imports)"
	@echo "make quick      every notebook at quick profile into reports/quick/"
	@echo "make lab        JupyterLab on the project's environment"
	@echo "make docs       the documentation site -> docs/_build/html/index.html"
	@echo "make bench      kernel benchmark -> reports/bench.json"
	@echo "make lock       regenerate environment.lock from pyproject.toml"
	@echo "make fetch-bugsat1  download real BugSat-1 frames and TLEs (network, SATNOGS_DB_TOKEN)"

$(STAMP): environment.lock pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --require-hashes --no-deps -r environment.lock
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
		--config-settings editable_mode=compat -e .
	@rm -f $(VENV)/.installed-*
	@touch $@

setup: $(STAMP)

# the test files spread over the cores (pytest-xdist; a file's tests and its module
# fixtures stay on one worker): TEST_JOBS=0 runs them in this process, one after another
TEST_JOBS ?= auto
test: $(STAMP)
	$(PY) -m pytest -q $(if $(filter 0,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist loadfile)

# ruff, then the layers of pyproject.toml's [tool.importlinter] (README.md, "Layout")
lint: $(STAMP)
	$(VENV)/bin/ruff check aocs_lib tests benchmarks
	$(VENV)/bin/lint-imports

# ---------------------------------------------------------------- notebooks
reports/%.ipynb: notebooks/%.ipynb $(LIB) | $(STAMP)
	@mkdir -p reports results reports/figures
	$(PY) -m aocs_lib run $< $@ --profile paper

reports/quick/%.ipynb: notebooks/%.ipynb $(LIB) | $(STAMP)
	@mkdir -p reports/quick results/quick reports/quick/figures
	$(PY) -m aocs_lib run $< $@ --profile quick

reports/index.html: $(NOTEBOOKS:notebooks/%=reports/%) | $(STAMP)
	$(PY) -m aocs_lib index reports results $@

reports/quick/index.html: $(NOTEBOOKS:notebooks/%=reports/quick/%) | $(STAMP)
	$(PY) -m aocs_lib index reports/quick results/quick $@

reproduce: reports/index.html

quick: reports/quick/index.html

# the site (docs/conf.py): API reference, docs/*.md, the notebooks of the last
# reproduce/quick as executed; warnings are errors, as in .ci/run
docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html
	@echo "docs/_build/html/index.html"

lab: $(STAMP)
	$(VENV)/bin/jupyter lab --notebook-dir=notebooks

bench: $(STAMP)
	@mkdir -p reports
	$(PY) benchmarks/bench.py --out reports/bench.json

# uv is a maintainer's tool, installed into the project's venv (not part of the lock)
lock: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check uv
	$(VENV)/bin/uv pip compile pyproject.toml --extra test --extra build --extra docs --generate-hashes \
		--python-version 3.11 --no-header --quiet -o environment.lock

fetch-bugsat1: $(STAMP)
	$(PY) -m aocs_lib fetch --out data/bugsat1/raw

clean:
	rm -rf reports results docs/_build docs/api docs/guide docs/notebooks
