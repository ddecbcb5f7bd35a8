# The commands a person types. `make demo` and `make test` are the README's two set-up commands.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# torch first, pinned to the CPU wheel: an open range would pull a multi-GB CUDA build. The lock leaves it out.
TORCH := torch==2.13.0
LOCK := requirements.lock
UV := uv==0.13.15
LATEST_VENV := .venv-latest
# Where this machine keeps the CPU torch wheel (pip's own find-links setting), for the lock's resolver.
FIND_LINKS := $(if $(PIP_FIND_LINKS),--find-links $(PIP_FIND_LINKS))

.PHONY: install demo test test-all test-latest lint format lock clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# Exactly the locked versions, then the package itself without resolving anything again.
install: $(BIN)/python
	$(BIN)/pip install --quiet $(TORCH)
	$(BIN)/pip install --quiet -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps -e .

# The main job on a small default: a short prompted-QMIX run on spread-3 that prints its evaluation returns.
demo: install
	$(BIN)/marl train --algo qmix --env spread-3 --prompt tree --seed 0 -n 20000 --eval-freq 5000 -f logs/demo

lint: install
	$(BIN)/ruff check sb3_ctx marl tests benchmarks
	$(BIN)/ruff format --check sb3_ctx marl tests benchmarks
	$(BIN)/mypy sb3_ctx marl

test: lint
	$(BIN)/python -m pytest -q -m "not slow"

test-all: lint
	$(BIN)/python -m pytest -q

# Re-resolve pyproject.toml's ranges (with the dev extra) to the newest versions, for Python 3.11 on Linux.
lock: $(BIN)/python
	$(BIN)/pip install --quiet $(UV)
	echo "$(TORCH)" | $(BIN)/uv pip compile pyproject.toml --extra dev --python-version 3.11 $(FIND_LINKS) \
		--constraint - --no-emit-package torch --custom-compile-command "make lock" --quiet --output-file $(LOCK)

# For maintainers, not CI: the default tests against the newest releases the ranges allow (catches the next break);
# torch stays on the pinned CPU wheel.
test-latest:
	rm -rf $(LATEST_VENV)
	$(PYTHON) -m venv $(LATEST_VENV)
	$(LATEST_VENV)/bin/pip install --quiet --upgrade pip
	echo "$(TORCH)" > $(LATEST_VENV)/torch-pin.txt
	$(LATEST_VENV)/bin/pip install --quiet $(TORCH)
	$(LATEST_VENV)/bin/pip install --quiet --upgrade --upgrade-strategy eager -c $(LATEST_VENV)/torch-pin.txt -e ".[dev]"
	$(LATEST_VENV)/bin/pip freeze --exclude-editable > $(LATEST_VENV)/versions.txt
	$(LATEST_VENV)/bin/python -m pytest -q -m "not slow" -p no:cacheprovider

format: install
	$(BIN)/ruff format sb3_ctx marl tests benchmarks
	$(BIN)/ruff check --fix sb3_ctx marl tests benchmarks

clean:
	rm -rf $(VENV) $(LATEST_VENV) *.egg-info .pytest_cache .ruff_cache
