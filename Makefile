# The two set-up commands (see README): `make demo` and `make test`.
# Each creates .venv if it is absent, installs swell (editable) with what it needs, then runs:
# `make demo` the core only, `make test` the core with the test extras and every optional
# feature (`all`), `make docs` the core with the docs extra.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: demo test lint format install docs wheel-check bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e .
	touch $(STAMP)

$(TEST_STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e ".[test,all]"
	touch $(TEST_STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/swell demo

lint: $(TEST_STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

test: lint
	MPLBACKEND=Agg $(BIN)/python -m pytest -n 2 tests

format: $(TEST_STAMP)
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

# The documentation site (mkdocs.yml): the figure runs (docs/figures/, redone only when the code
# or a scenario changed), then a strict build into site/; both are gitignored. (The variable
# silences mkdocs-material's banner about its end of life in 2027; it is not a build warning.)
$(DOCS_STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	MPLBACKEND=Agg $(BIN)/python scripts/docs_figures.py
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

# The wheel, installed in a clean virtual environment outside the repository (.ci/run runs it).
wheel-check: $(BIN)/python
	PYTHON=$(BIN)/python scripts/check_wheel.sh

# Benchmarks (issue 15): each script times swell's step beside its floor and peers, interleaved
# in one process, and prints the ratios first; tables and JSON go to $(BENCH_OUT) (gitignored).
# The peers (pink, cvxpy) come from the optional `bench` extra.
BENCH_OUT ?= bench
BENCH_STAMP := $(VENV)/.installed-bench
BENCHMARKS := robot_step control_step peec_breakdown torque_step forecast_step estimator_step

$(BENCH_STAMP): $(TEST_STAMP)
	$(BIN)/pip install --quiet -e ".[test,all,bench]"
	touch $(BENCH_STAMP)

# The wall-clock runtime scripts run short here (one round of 5 s; 2 pairs of 5 s); their
# docstrings give the longer runs RESULTS.md reports.
RUNTIME_BENCHMARKS := "runtime_rate --seconds 5 --rounds 1 --gc both" "recording_cost --pairs 2 --seconds 5"

bench: $(BENCH_STAMP)
	mkdir -p $(BENCH_OUT)
	for b in $(BENCHMARKS) $(RUNTIME_BENCHMARKS); do \
		set -- $$b; name=$$1; shift; \
		MPLBACKEND=Agg $(BIN)/python benchmarks/$$name.py "$$@" --json $(BENCH_OUT)/$$name.json \
			> $(BENCH_OUT)/$$name.txt || exit 1; \
		cat $(BENCH_OUT)/$$name.txt; echo; \
	done

clean:
	rm -rf $(VENV) build site docs/figures *.egg-info src/*.egg-info
