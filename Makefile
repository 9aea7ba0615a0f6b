# coactive: `make demo` and `make test` each do the whole set-up on a fresh machine.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.coactive-installed
SYSSTAMP := $(VENV)/.coactive-system
DEMO_OUT ?= demo-output
PYTEST_ARGS ?=

.PHONY: setup system demo test bench clean help

help:
	@echo "make demo   - set up everything and run the main job on the embedded defaults"
	@echo "make test   - set up everything and run the test suite"
	@echo "make bench  - set up everything and print the benchmarks (ratios against in-process baselines)"

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip "setuptools>=77" wheel

$(STAMP): pyproject.toml | $(VENV)/bin/python
	$(PY) -m pip install -q -e ".[test]"
	@touch $@

# System packages (software Vulkan for SAPIEN, Chromium for the browser tests); re-checked
# each time, quickly, because they live outside the virtual environment.
system:
	@bash scripts/setup-system.sh

setup: system $(STAMP)

demo: setup
	$(VENV)/bin/coactive demo --out $(DEMO_OUT)

test: setup
	$(PY) -m pytest $(PYTEST_ARGS)

bench: setup
	$(PY) -m coactive.reports.bench

clean:
	rm -rf $(VENV) $(DEMO_OUT)
