# The commands a person types. `make demo` and `make test` are the README's two set-up commands.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: install demo test test-all lint format clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# torch first, pinned to the local CPU wheel: an open range would pull a multi-GB CUDA build.
install: $(BIN)/python
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[dev]"

# The main job on a small default: a short prompted-QMIX run on spread-3 that prints its evaluation returns.
demo: install
	$(BIN)/marl train --algo qmix --env spread-3 --prompt tree --seed 0 -n 20000 --eval-freq 5000 -f logs/demo

lint: install
	$(BIN)/ruff check sb3_ctx marl tests benchmarks
	$(BIN)/ruff format --check sb3_ctx marl tests benchmarks

test: lint
	$(BIN)/python -m pytest -q -m "not slow"

test-all: lint
	$(BIN)/python -m pytest -q

format: install
	$(BIN)/ruff format sb3_ctx marl tests benchmarks
	$(BIN)/ruff check --fix sb3_ctx marl tests benchmarks

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache .ruff_cache
