# In-air-capturing simulation: the two commands are `make sim` and `make test`; both set up first.
SHELL := /bin/bash
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
PY := .venv/bin/python
OUT ?= runs/latest
BOOTSTRAP_PY ?= $(shell command -v python3.11 || command -v python3.12 || command -v python3)

.PHONY: setup sim test test-fast bench clean

setup:
	@$(BOOTSTRAP_PY) scripts/iac_setup.py

sim: setup
	$(PY) scripts/make_sim.py --out $(OUT)

test: setup
	$(PY) -m pytest tests -q -p no:cacheprovider

bench: setup
	$(PY) scripts/bench_cable.py
	$(PY) scripts/bench.py --json $(OUT)/bench.json

clean:
	rm -rf .venv build runs
