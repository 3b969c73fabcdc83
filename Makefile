# Quick start:  make demo   (install, then map the bundled Plaza1 data set)
#               make test   (install, then run the whole test suite)
# The tests register their test plugin (tests/fixtures/sosbox-testplugin) for the
# run only, from its prebuilt dist-info (see conftest.py): nothing is installed
# for them, so `sosbox plugins` shows the same before and after.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out

OLDEST ?= .venv-oldest
# The suite runs on every core (pytest-xdist; tests marked with one xdist_group share a
# worker and its session fixtures); PYTEST_JOBS= runs it in one process.
PYTEST_JOBS ?= -n auto --dist loadgroup

.PHONY: install demo test test-oldest lint bench bench-codac clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml plugins/sosbox-range/pyproject.toml \
    plugins/sosbox-paper/pyproject.toml
	$(BIN)/pip install -e ".[dev]" -e plugins/sosbox-range -e plugins/sosbox-paper
	touch $@

install: $(VENV)/.installed

# What the demo needs: the package with its plot extra and the range plugin, no dev tools.
$(VENV)/.runtime-installed: $(BIN)/python pyproject.toml plugins/sosbox-range/pyproject.toml
	$(BIN)/pip install -e ".[plot]" -e plugins/sosbox-range
	touch $@

# The same suite against the oldest dependency versions pyproject.toml admits, with
# the fast extra (numba): this run tests the compiled pair test, `make test` the
# default without it.
$(OLDEST)/.installed: pyproject.toml plugins/sosbox-range/pyproject.toml \
    plugins/sosbox-paper/pyproject.toml constraints/oldest.txt
	rm -rf $(OLDEST)
	$(PYTHON) -m venv $(OLDEST)
	$(OLDEST)/bin/python -m pip install --upgrade pip
	$(OLDEST)/bin/pip install -c constraints/oldest.txt -e ".[dev,fast]" -e plugins/sosbox-range \
	    -e plugins/sosbox-paper
	touch $@

demo: $(VENV)/.runtime-installed
	$(BIN)/sosbox map plugins/sosbox-range/src/sosbox_range/data/plaza1/ranges.csv \
	    --truth plugins/sosbox-range/src/sosbox_range/data/plaza1/beacons.csv \
	    --trajectory plugins/sosbox-range/src/sosbox_range/data/plaza1/trajectory.csv \
	    -o $(OUT)/plaza1.json --plot $(OUT)/plaza1.png

# Earlier versions installed the test plugin into $(VENV) (stamp .test-installed):
# that installation is removed once, the tests do not need it.
test: $(VENV)/.installed
	@if [ -e $(VENV)/.test-installed ]; then \
	    $(BIN)/pip uninstall -q -y sosbox-testplugin && rm -f $(VENV)/.test-installed; fi
	$(BIN)/python -m pytest $(PYTEST_JOBS)

# The oldest versions run every test but the documents' shell blocks: those check the
# documents (`make test` runs them), and the code they call is tested here anyway.
test-oldest: $(OLDEST)/.installed
	$(OLDEST)/bin/python -m pytest $(PYTEST_JOBS) --ignore=tests/docs/test_docs_commands.py

lint: install
	$(BIN)/ruff check src plugins tests examples benchmarks
	$(BIN)/ruff format --check src plugins tests examples benchmarks
	$(BIN)/mypy
	$(BIN)/mypy plugins/sosbox-range/src
	$(BIN)/mypy plugins/sosbox-paper/src

bench: install
	$(BIN)/python benchmarks/bench_backends.py
	$(BIN)/python benchmarks/bench_plaza1.py
	$(BIN)/python benchmarks/bench_calibration.py
	$(BIN)/python benchmarks/bench_soundness.py
	$(BIN)/python benchmarks/bench_containment.py
	$(BIN)/python benchmarks/bench_clusters.py
	$(BIN)/python benchmarks/bench_startup.py
	$(BIN)/python benchmarks/bench_scaling.py

# The comparison with codac (about 13 minutes; installs the optional bench extra).
bench-codac: install
	$(BIN)/pip install -e ".[bench]"
	$(BIN)/python benchmarks/bench_vs_codac.py

clean:
	rm -rf $(VENV) $(OLDEST) $(OUT) .pytest_cache .mypy_cache .ruff_cache
