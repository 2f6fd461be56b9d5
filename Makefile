# The two set-up commands (see README): `make demo` and `make test`.
# Each creates .venv if it is absent, installs swell (editable) with what it needs, then runs.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint format install bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e ".[test,view]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/swell demo

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

test: lint
	MPLBACKEND=Agg $(BIN)/python -m pytest -n 2 tests

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks
	$(BIN)/ruff check --fix src tests benchmarks

# Benchmarks (issue 15): each script times swell's step beside its floor and peers, interleaved
# in one process, and prints the ratios first; tables and JSON go to $(BENCH_OUT) (gitignored).
# The peers (pink, cvxpy) come from the optional `bench` extra.
BENCH_OUT ?= bench
BENCH_STAMP := $(VENV)/.installed-bench
BENCHMARKS := robot_step control_step torque_step forecast_step estimator_step

$(BENCH_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e ".[test,bench]"
	touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)
	mkdir -p $(BENCH_OUT)
	for b in $(BENCHMARKS); do \
		MPLBACKEND=Agg $(BIN)/python benchmarks/$$b.py --json $(BENCH_OUT)/$$b.json \
			> $(BENCH_OUT)/$$b.txt || exit 1; \
		cat $(BENCH_OUT)/$$b.txt; echo; \
	done

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
