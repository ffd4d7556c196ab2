# The two commands of the README: `make demo` and `make test`. Each creates .venv when missing
# and installs what it needs; a stamp per extra makes a second run quick.
PYTHON ?= python3.11
TORCH ?= torch==2.13.0
VENV ?= .venv
BIN := $(VENV)/bin
PIP := $(BIN)/python -m pip --disable-pip-version-check -q

# Torch threads: one per process keeps parallel actors and test workers from oversubscribing 2 cores.
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: demo test lint bench clean install

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(PIP) install --upgrade pip
	# The pinned torch is installed first so that the open range in pyproject.toml pulls nothing larger.
	$(PIP) install $(TORCH)

$(VENV)/.stamp-base: $(BIN)/python pyproject.toml
	$(PIP) install -e ".[plots,video]"
	touch $@

$(VENV)/.stamp-dev: $(BIN)/python pyproject.toml
	$(PIP) install -e ".[dev,zoo,plots,video,postgres,ray]"
	touch $@

install: $(VENV)/.stamp-base

demo: $(VENV)/.stamp-base
	$(BIN)/rd2 demo

lint: $(VENV)/.stamp-dev
	$(BIN)/ruff check sb3_rd2 rd2_envs tests benchmarks
	$(BIN)/ruff format --check sb3_rd2 rd2_envs tests benchmarks
	$(BIN)/mypy sb3_rd2 rd2_envs

test: lint
	$(BIN)/python -m pytest -n 2 --dist loadgroup -q -rs --durations=15

bench: $(VENV)/.stamp-dev
	$(BIN)/rd2 bench

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .mypy_cache .ruff_cache
