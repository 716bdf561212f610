# Two entry points: `make run` (the main job) and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-dev

.PHONY: run test lint bench clean wheel-check

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hrc-asp reproduce --quick

# lint-imports checks the layers contract of pyproject.toml; pytest runs on every core.
test: $(STAMP)
	$(BIN)/ruff check hrc_asp tests scripts
	$(BIN)/lint-imports
	$(BIN)/pytest -n auto

# The package as users get it: build the wheel, install it alone in a clean venv (outside the
# source tree, so nothing is imported from here) and run the command line once.
WHEEL_DIR := build/wheel-check
wheel-check: $(STAMP)
	rm -rf $(WHEEL_DIR)
	$(BIN)/python -m build --wheel --outdir $(WHEEL_DIR)/dist .
	$(PYTHON) -m venv $(WHEEL_DIR)/venv
	$(WHEEL_DIR)/venv/bin/pip install --quiet -c constraints.txt $(WHEEL_DIR)/dist/*.whl
	cd $(WHEEL_DIR) && venv/bin/hrc-asp stats airplane

bench: $(STAMP)
	$(BIN)/python scripts/benchmarks/bench_env.py
	$(BIN)/python scripts/benchmarks/bench_solver.py
	$(BIN)/python scripts/benchmarks/bench_overhead.py
	$(BIN)/python scripts/benchmarks/bench_team.py
	$(BIN)/python scripts/benchmarks/bench_planning.py
	$(BIN)/python scripts/benchmarks/bench_env_scale.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
