# In-air-capturing simulation: the two commands are `make sim` and `make test`; both set up first.
# `make lint` (ruff + mypy, configured in pyproject.toml) runs before the tests; `make test-fast` runs the tests that
# start neither ROS nor processes (markers `ros`, `subprocess`).
SHELL := /bin/bash
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
PY := .venv/bin/python
OUT ?= runs/latest
BOOTSTRAP_PY ?= $(shell command -v python3.11 || command -v python3.12 || command -v python3)

.PHONY: setup sim lint test test-fast bench clean

setup:
	@$(BOOTSTRAP_PY) scripts/iac_setup.py

sim: setup
	$(PY) scripts/make_sim.py --out $(OUT)

lint: setup
	$(PY) -m ruff check .
	$(PY) -m mypy

test: setup lint
	$(PY) -m pytest tests -q -p no:cacheprovider

test-fast: setup
	$(PY) -m pytest tests -q -p no:cacheprovider -m "not ros and not subprocess"

bench: setup
	$(PY) scripts/bench_cable.py
	$(PY) scripts/bench.py --json $(OUT)/bench.json

clean:
	rm -rf .venv build runs
