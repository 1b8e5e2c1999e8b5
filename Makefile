# Developer and CI entry points. `make test` is what .ci/run calls.
#
#   make setup      .venv with the project (editable, [test,analyze,sweep] extras) and the ROS wheels
#   make run        the simulator node on the default scenario -> results/edt_sim_<UTC>.mcap
#   make run-core   the same scenario through the core alone -> results/default
#   make sweep      the length x current campaign on a local Dask cluster -> results/sweeps/length_current
#   make test       fast test suite (CI=true unless set: a missing rclpy is an error)
#   make test-slow  the slow verification studies (-m slow)
#   make lint       ruff
#   make bench      benchmarks/bench.py
#   make clean      remove caches, build outputs and results (keeps .venv)
#   make distclean  clean, and remove .venv
#
# Every install is constrained by constraints.txt (pip freeze of a good install in
# a fresh venv). To refresh it: see the comment at the top of constraints.txt.

SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := test
.DELETE_ON_ERROR:

PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3)
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip --disable-pip-version-check
STAMP  := $(VENV)/.setup-stamp
CONSTRAINTS := constraints.txt
SETUP_INPUTS := pyproject.toml $(CONSTRAINTS) requirements-ros.txt

.PHONY: setup run run-core sweep test test-slow lint bench clean distclean

setup: $(STAMP)

# The stamp is newer than every input once an install has succeeded, so a second
# `make setup` does nothing. Editing pyproject.toml, constraints.txt or
# requirements-ros.txt reinstalls (pip then only changes what differs).
$(STAMP): $(SETUP_INPUTS)
	@test -x $(PY) || { echo "creating $(VENV) with $(PYTHON)"; $(PYTHON) -m venv $(VENV); }
	$(PIP) install -q -c $(CONSTRAINTS) --upgrade pip
	$(PIP) install -q -c $(CONSTRAINTS) -e '.[test,analyze,sweep]' -r requirements-ros.txt
	$(PIP) check
	touch $@

# The simulator node on the default scenario (one orbit, as fast as possible);
# it writes results/edt_sim_<UTC time>.mcap and prints where. Discovery stays on
# this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise.
run: setup
	mkdir -p results/ros_log
	ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} \
	ROS_LOG_DIR=$${ROS_LOG_DIR:-$(CURDIR)/results/ros_log} \
	$(VENV)/bin/edt-sim --ros-args --params-file config/default.yaml

# The same scenario through the core alone (no ROS): summary + results/default/
run-core: setup
	$(VENV)/bin/edt-run --config config/default.yaml --out results/default

# The grid example on a local Dask cluster; --resume: a second `make sweep` only runs what is missing.
sweep: setup
	$(VENV)/bin/edt-sweep config/sweeps/length_current.yaml --out results/sweeps/length_current --resume

test: setup
	CI=$${CI:-true} $(VENV)/bin/pytest -q

test-slow: setup
	CI=$${CI:-true} $(VENV)/bin/pytest -q -m slow

lint: setup
	$(VENV)/bin/ruff check $(wildcard edt_dynamics edt_ros edt_sweep tests benchmarks examples setup.py)

bench: setup
	$(PY) benchmarks/bench.py

# Keeps .venv (slow to rebuild); `make distclean` removes it too.
clean:
	rm -rf results .pytest_cache .ruff_cache build *.egg-info
	find . \( -path ./.git -o -path ./$(VENV) \) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
