# Every target creates its own virtual environment on first use, so one command does all the
# set-up on a fresh machine. torch: the CPU build 2.13.0 goes in first, so that nothing pulls a
# multi-GB CUDA build (the project's range admits it).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
TORCH := torch==2.13.0

.PHONY: demo test lint bench reproduce train clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(VENV)/.demo-installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e ".[eval,planning,render]"
	touch $@

$(VENV)/.test-installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet $(TORCH)
	$(BIN)/pip install --quiet -e ".[test,train,eval,planning,render,video,dev,ray,rllib,torchrl]"
	touch $@ $(VENV)/.demo-installed

## demo: install and run the main job, a default comparison of the search baselines
demo: $(VENV)/.demo-installed
	$(BIN)/python -m baselines.evaluate

## test: install everything and run lint (below) and the test suite
test: lint
	$(BIN)/python -m pytest

## lint: ruff (lint and format) over the tree, mypy over uavsurv_envs ([tool.mypy] in
## pyproject.toml), and the typed signatures written from PARAMS are current (uavsurv_envs/_core/stubs.py)
lint: $(VENV)/.test-installed
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy uavsurv_envs
	$(BIN)/python -m uavsurv_envs._core.stubs --check

bench: $(VENV)/.test-installed
	$(BIN)/pip install --quiet -e ".[bench]"
	$(BIN)/python -m benchmarks.bench_search
	$(BIN)/python -m benchmarks.bench_observation
	$(BIN)/python -m benchmarks.bench_vector
	$(BIN)/python -m benchmarks.bench_scale
	$(BIN)/python -m benchmarks.bench_planning --quick
	$(BIN)/python -m benchmarks.bench_observation_policies

## reproduce: regenerate every experiment of the thesis and beyond it on both seed sets (seeds
## 0 ... and 100000 ...; outputs <name>.* and <name>_seed100000.*; long: docs/reproduction.md)
## into the committed docs/figures, named explicitly (the command's default is results/reproduction)
reproduce: $(VENV)/.test-installed
	$(BIN)/python -m baselines.reproduce all beyond --jobs 2 --seed 0 100000 --out docs/figures

## train: the default search training (see docs/training.md)
train: $(VENV)/.test-installed
	$(BIN)/python -m training.train --config training/configs/search.yaml --out runs/search_ppo_shared

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
