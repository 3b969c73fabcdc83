# Quick start:  make demo   (install, then map the bundled Plaza1 data set)
#               make test   (install, then run the whole test suite)
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out

.PHONY: install demo test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml plugins/sosbox-range/pyproject.toml
	$(BIN)/pip install -e ".[dev]" -e plugins/sosbox-range
	touch $@

$(VENV)/.test-installed: $(VENV)/.installed tests/fixtures/sosbox-testplugin/pyproject.toml
	$(BIN)/pip install -e tests/fixtures/sosbox-testplugin
	touch $@

install: $(VENV)/.installed

demo: install
	$(BIN)/sosbox map plugins/sosbox-range/src/sosbox_range/data/plaza1/ranges.csv \
	    --truth plugins/sosbox-range/src/sosbox_range/data/plaza1/beacons.csv \
	    --trajectory plugins/sosbox-range/src/sosbox_range/data/plaza1/trajectory.csv \
	    --outliers 0.2 --error-bound 4 --min-size 0.01 \
	    -o $(OUT)/plaza1.json --plot $(OUT)/plaza1.png

test: $(VENV)/.test-installed
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check src plugins tests examples benchmarks
	$(BIN)/ruff format --check src plugins tests examples benchmarks
	$(BIN)/mypy
	$(BIN)/mypy plugins/sosbox-range/src

bench: install
	$(BIN)/python benchmarks/bench_backends.py
	$(BIN)/python benchmarks/bench_plaza1.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
