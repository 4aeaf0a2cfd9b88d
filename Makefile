# Quick start: `make demo` (the main job) and `make test` (the suite).
# Both create .venv when it is missing and install the pinned dependencies.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): requirements.txt requirements-dev.txt pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements-dev.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	@# compile and cache the numba kernels once (a test session's workers would each compile them)
	-$(BIN)/python -m digtwin._warm
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/digtwin dig --out out/demo

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2

bench: $(STAMP)
	$(BIN)/digtwin bench all --out out/bench

clean:
	rm -rf out .pytest_cache
