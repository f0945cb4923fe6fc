# Two commands for a fresh machine: `make run` (set up, fly two_obstacles) and `make test` (set up, run the tests).
VENV   ?= .venv
PYTHON ?= python3
PY     := $(VENV)/bin/python

# Headless rendering through Mesa EGL; the rerun CLI collects no usage data when CI is set.
export MUJOCO_GL ?= egl
export CI ?= 1

.PHONY: setup run test test-fast lint bench soak paper-table ppo clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,ray]'
	touch $@

run: setup
	$(PY) -m tasks.run --task two_obstacles

test: setup lint
	$(PY) -m pytest -q

# Lint and types: ruff (rules and format in pyproject.toml) and mypy on the packages; part of `make test`.
lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

# The edit loop: every test but the slow ones (~2 minutes); `make test` remains the gate.
test-fast: setup
	$(PY) -m pytest -q -m "not slow"

bench: setup
	$(PY) -m bench

soak: setup
	$(PY) -m bench.soak

paper-table: setup
	$(PY) -m tasks.paper_table

# The rl extra (torch's CPU wheel first, see pyproject.toml), then PPO against the three laws (docs/rl.md).
ppo: setup
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[rl]'
	$(PY) examples/train_ppo.py

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache .hypothesis
