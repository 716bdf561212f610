# Two entry points: `make run` (the main job) and `make test`. Both create .venv on first use.
PYTHON ?= python3
# The published data the benchmark suite reads (tests and CI): ../shared/data beside the checkout.
export HRC_ASP_DATA ?= $(abspath ../shared/data)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-dev

.PHONY: run test browser lint bench clean wheel-check rllib-check

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hrc-asp reproduce --quick

# The browser test (tests/test_web_browser.py) drives Debian's headless chromium through
# Playwright (whose own browser download is not used): installed here when missing, with sudo
# unless root. $HRC_ASP_CHROMIUM names another chromium instead.
CHROMIUM := $(or $(HRC_ASP_CHROMIUM),/usr/bin/chromium)
browser:
	@if [ -x "$(CHROMIUM)" ]; then \
		echo "chromium: $(CHROMIUM)"; \
	elif [ -n "$$HRC_ASP_CHROMIUM" ]; then \
		echo "HRC_ASP_CHROMIUM=$$HRC_ASP_CHROMIUM: no such program" >&2; exit 1; \
	else \
		sudo=$$([ "$$(id -u)" = 0 ] || echo sudo); \
		export DEBIAN_FRONTEND=noninteractive; \
		$$sudo apt-get install -y --no-install-recommends chromium \
			|| { $$sudo apt-get update && $$sudo apt-get install -y --no-install-recommends chromium; }; \
	fi

# lint-imports checks the layers contract of pyproject.toml; pytest runs on every core.
test: $(STAMP) browser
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

# RLlib pins its own Gymnasium (ray[rllib] 2.61: gymnasium==1.2.2), so its example runs in a venv
# of its own: the package with the [rllib] extra, the versions pip chose, then the RLlib tests
# (tests/rllib, which the main suite does not collect) and the environments' tests under that
# Gymnasium.
RLLIB_VENV := .venv-rllib
RLLIB_STAMP := $(RLLIB_VENV)/.installed-rllib
$(RLLIB_STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(RLLIB_VENV)
	$(RLLIB_VENV)/bin/pip install --quiet -c constraints.txt -e '.[rllib]' 'pytest>=8,<10' \
		'hypothesis>=6.100,<7'
	touch $(RLLIB_STAMP)

rllib-check: $(RLLIB_STAMP)
	$(RLLIB_VENV)/bin/python -c "import importlib.metadata as m; print(' '.join(f'{p} {m.version(p)}' for p in ('ray', 'gymnasium', 'pettingzoo', 'supersuit', 'torch', 'numpy')))"
	$(RLLIB_VENV)/bin/pytest -q tests/rllib tests/test_env_checkers.py tests/test_env.py \
		tests/test_hrc_env.py tests/test_env_conventions.py

bench: $(STAMP)
	$(BIN)/python scripts/benchmarks/bench_env.py
	$(BIN)/python scripts/benchmarks/bench_solver.py
	$(BIN)/python scripts/benchmarks/bench_overhead.py
	$(BIN)/python scripts/benchmarks/bench_team.py
	$(BIN)/python scripts/benchmarks/bench_planning.py
	$(BIN)/python scripts/benchmarks/bench_env_scale.py
	$(BIN)/python scripts/benchmarks/bench_study.py

clean:
	rm -rf $(VENV) $(RLLIB_VENV) .pytest_cache .ruff_cache .hypothesis
