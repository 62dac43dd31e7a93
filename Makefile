# rtla — set-up, demo, tests and benchmarks.
#
#   make demo    create .venv (if missing), install rtla (and its robots and mujoco
#                extras), run a short end-to-end job whose figures land in demo-output/
#   make test    create .venv (if missing), install rtla[test], ruff check, pytest,
#                and the strict documentation build (what CI runs)
#   make docs    build the documentation site into site/ (mkdocs, strict)
#   make bench   run every benchmarks/bench_*.py (results in benchmarks/results/)
#   make lint    ruff check + ruff format --check
#   make clean   remove generated files (demo-output/, caches, build/); keeps .venv
#   make distclean   clean, and remove .venv too
#
# Every target is idempotent: the virtual environment is created once and the
# package re-installed only when pyproject.toml changes. Later stages add their demo
# steps to DEMO_TARGETS (e.g. `DEMO_TARGETS += demo-pdff` and a `demo-pdff:` rule).

SHELL := bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := help

# The interpreter that creates .venv: python3.11 if present, else python3 (>= 3.11).
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3 2>/dev/null)
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check
RTLA := $(VENV)/bin/rtla
DEMO_DIR := demo-output
# Single-threaded BLAS keeps runs reproducible and polite on shared machines.
export OMP_NUM_THREADS ?= 1
export OPENBLAS_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1
export MPLBACKEND := Agg

DEMO_TARGETS := demo-reach
DEMO_TARGETS += demo-pdff
DEMO_TARGETS += demo-babble
DEMO_TARGETS += demo-robot
DEMO_TARGETS += demo-closed-loop

.PHONY: help venv install install-test demo $(DEMO_TARGETS) demo-closed-loop test docs lint format bench clean distclean

help:
	@sed -n '2,12p' Makefile | sed 's/^# \{0,1\}//'

# --------------------------------------------------------------------- environment
$(PY):
	@test -n "$(PYTHON)" || { echo "make: no python3.11 or python3 found" >&2; exit 1; }
	@"$(PYTHON)" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)' \
		|| { echo "make: rtla needs Python >= 3.11; $(PYTHON) is older (set PYTHON=...)" >&2; exit 1; }
	"$(PYTHON)" -m venv $(VENV)

venv: $(PY)

# Stamps record that the install is current for this pyproject.toml.
$(VENV)/.installed: pyproject.toml | $(PY)
	$(PIP) install --quiet -e .
	@touch $@

$(VENV)/.installed-test: pyproject.toml | $(PY)
	$(PIP) install --quiet -e ".[test]"
	@touch $@ $(VENV)/.installed $(VENV)/.installed-docs

# The test extra includes the docs tools, so a test install is a docs install too.
$(VENV)/.installed-docs: pyproject.toml | $(PY)
	$(PIP) install --quiet -e ".[docs]"
	@touch $@ $(VENV)/.installed

$(VENV)/.installed-robots: pyproject.toml | $(PY)
	$(PIP) install --quiet -e ".[robots,mujoco]"
	@touch $@ $(VENV)/.installed

# The benchmarks also compare rtla with its peers (bench extra: cma, roboticstoolbox, ...).
$(VENV)/.installed-bench: pyproject.toml | $(PY)
	$(PIP) install --quiet -e ".[test,bench]"
	@touch $@ $(VENV)/.installed-test $(VENV)/.installed $(VENV)/.installed-docs

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

# ---------------------------------------------------------------------------- demo
demo: $(DEMO_TARGETS)
	@echo
	@echo "demo figures and results:"
	@find $(DEMO_DIR) -name '*.png' | sort | sed 's/^/  /'

# One reach learnt from scratch by the 6-DOF "human" arm of the PDFF study, and one
# by a 3-link arm starting bent, to a goal behind it.
demo-reach: $(VENV)/.installed
	$(RTLA) reach --arm human --goal 0 0.5 --seed 0 --out $(DEMO_DIR)/reach
	$(RTLA) reach --arm planar:0.5,0.3,0.2 --goal -0.3 -0.4 --start 0.5 0.2 -0.3 \
		--seed 0 --out $(DEMO_DIR)/reach-3link

# A real robot: a Franka Panda (URDF from example-robot-data) learns a reach, once on
# its kinematic model and once in MuJoCo with servo-driven joints (extras robots, mujoco).
demo-robot: $(VENV)/.installed-robots
	$(RTLA) reach --arm panda --goal 0.5 0.2 0.4 --seed 0 --out $(DEMO_DIR)/reach-panda
	$(RTLA) reach --arm panda --goal 0.5 0.2 0.4 --seed 0 --simulator mujoco \
		--out $(DEMO_DIR)/reach-panda-mujoco

# Closed-loop correction on the Panda in MuJoCo: a small servo-corrected model (about a
# minute of training), then one reach on a perturbed arm (masses, damping and servo gains
# off the model's), executed open loop and re-planned every 0.1 s from the simulated state
# (predictive re-plans on the arm identified from its measured motion).
demo-closed-loop: $(VENV)/.installed-robots
	rm -rf $(DEMO_DIR)/model-panda-closed-loop
	$(PY) examples/closed_loop_panda.py $(DEMO_DIR)/model-panda-closed-loop panda 1.0
	$(RTLA) predict $(DEMO_DIR)/model-panda-closed-loop --goal 0.5 0.2 0.4 --simulator mujoco \
		--perturb 1 --replan-every 0.1 --out $(DEMO_DIR)/model-panda-closed-loop/prediction

# Proximodistal freeing of joints: three arms and the decay control side by side.
demo-pdff: $(VENV)/.installed
	$(RTLA) pdff --compare --seed 0 --out $(DEMO_DIR)/pdff

# Goal babbling on a 3-link arm, the default (amortised) reach task model judged on
# held-out goals, and one predicted reach (about a minute).
demo-babble: $(VENV)/.installed
	rm -rf $(DEMO_DIR)/model
	$(RTLA) babble --arm planar:0.5,0.3,0.2 --goals 1000 --seed 0 --out $(DEMO_DIR)/model
	$(RTLA) evaluate $(DEMO_DIR)/model --n 1000 --seed 1 --out $(DEMO_DIR)/model/evaluation
	$(RTLA) predict $(DEMO_DIR)/model --goal -0.3 0.5 --start 0.2 0 0 \
		--out $(DEMO_DIR)/model/prediction

# ---------------------------------------------------------------------- test, lint
test: $(VENV)/.installed-test
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy
	$(VENV)/bin/pytest -q
	$(MAKE) --no-print-directory docs

# The site: a broken link or anchor, or a docstring mkdocstrings cannot render, fails.
docs: $(VENV)/.installed-docs
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --quiet --site-dir site

lint: $(VENV)/.installed-test
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

format: $(VENV)/.installed-test
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# --------------------------------------------------------------------------- bench
bench: $(VENV)/.installed-bench
	@shopt -s nullglob; benches=(benchmarks/bench_*.py); \
	if [ $${#benches[@]} -eq 0 ]; then echo "no benchmarks/bench_*.py yet"; exit 0; fi; \
	for bench in "$${benches[@]}"; do echo "== $$bench"; $(PY) "$$bench"; done

# --------------------------------------------------------------------------- clean
clean:
	rm -rf $(DEMO_DIR) site build dist .pytest_cache .ruff_cache .hypothesis
	find . -path ./$(VENV) -prune -o -type d -name __pycache__ -print0 | xargs -0 rm -rf

distclean: clean
	rm -rf $(VENV)
