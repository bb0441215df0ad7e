# ccoc_ros: `make test` runs the whole suite, `make demo` the main job. Both create (or reuse)
# the virtual environment in .venv/ and install everything from requirements.txt first.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
unexport ROS_STATIC_PEERS ROS_LOCALHOST_ONLY

.PHONY: all venv test test-fast docs demo paper bench clean

# The package is installed editable, so pip compiles none of it; where PYTHONDONTWRITEBYTECODE is
# set (as in many containers) every process would compile its ~130 modules again (0.25 s of CPU
# a node or command; the suite starts ~150), and each pytest worker would rewrite every test
# module (3.4 s a worker). Compiled here, up to date after any edit, and cached by Python
# (__pycache__/, ignored by git) for the runs of this Makefile.
BYTECODE = $(PY) -m compileall -q ccoc_ros > /dev/null
unexport PYTHONDONTWRITEBYTECODE

all: test

$(STAMP): requirements.txt setup.py
	@if [ ! -x $(PY) ]; then \
	  $(PYTHON) -m venv $(VENV) 2>/dev/null || { \
	    echo "python3 -m venv failed; installing python3-venv"; \
	    if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv && \
	      rm -rf $(VENV) && $(PYTHON) -m venv $(VENV); \
	    else echo "run: sudo apt-get install python3-venv" >&2; exit 1; fi; }; \
	fi
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps -e .
	@# numba compiles the default solve's Newton phases once (~20-40 s) and the sampled draws'
	@# bulk pass (~1 s), into its disk cache
	$(PY) -m ccoc_ros.solvers.joint.kernels
	$(PY) -m ccoc_ros.model.bin_kernels
	touch $(STAMP)

venv: $(STAMP)

# Tests get a ROS domain of their own and, where permitted, a network namespace with only
# loopback, so DDS cannot reach any other host. Three pytest-xdist workers share the tests file by
# file (a module's fixtures are built once); each worker takes a domain of its own
# (test/conftest.py). XDIST= runs the suite in one process.
XDIST ?= -n 3 --dist loadfile
test: $(STAMP)
	@$(BYTECODE)
	@domain=$${ROS_DOMAIN_ID:-$$($(PY) -c 'import random; print(random.SystemRandom().randrange(1, 100))')}; \
	echo "ROS_DOMAIN_ID=$$domain ROS_AUTOMATIC_DISCOVERY_RANGE=$$ROS_AUTOMATIC_DISCOVERY_RANGE"; \
	cmd="ROS_DOMAIN_ID=$$domain $(PY) -m pytest $(XDIST) $(PYTEST_ARGS)"; \
	if [ "$$(id -u)" = 0 ] && command -v unshare >/dev/null && command -v ip >/dev/null \
	   && unshare -n -- true 2>/dev/null; then \
	  echo "running the suite in a fresh network namespace (loopback only)"; \
	  unshare -n -- sh -c "ip link set lo up && $$cmd"; \
	else sh -c "$$cmd"; fi

# The edit loop: the suite without the tests marked slow (processes, clusters, DDS, linters;
# see SLOW_MODULES in test/conftest.py). CI and the README run `make test`, all of it.
test-fast: $(STAMP)
	@$(MAKE) --no-print-directory test PYTEST_ARGS="-m 'not slow' $(PYTEST_ARGS)"

# The docs (doc/, rosdoc2 layout: Sphinx, Markdown through myst-parser, numpydoc API pages):
# build/docs/index.html; warnings are errors.
docs: $(STAMP)
	$(PY) -m sphinx -W --keep-going -b html -q doc build/docs
	@echo "wrote build/docs/index.html"

# The closed-loop demo: simulator and planner as two processes over DDS on loopback.
# PLANT=basilisk flies the deputy on Basilisk instead of the planner's CWH model.
PLANT ?= cwh
demo: $(STAMP)
	@$(BYTECODE)
	$(PY) -m ccoc_ros.tools.demo --out runs/demo --plant $(PLANT)

paper: $(STAMP)
	$(VENV)/bin/ccoc paper --out runs/paper

bench: $(STAMP)
	$(VENV)/bin/ccoc bench

clean:
	rm -rf $(VENV) build install log runs .pytest_cache .mypy_cache *.egg-info
