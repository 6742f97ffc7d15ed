# The two commands a newcomer needs: `make run` and `make test`.
# Both create .venv from requirements.txt when it is missing or out of date.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# The kernel sources (rig/base/jit.py and every module with a @jit function): a change re-warms the cache.
KERNELS := rig/base/jit.py $(shell grep -rlE --include=*.py '^@jit(_noalloc)?$$' rig robot_sim_node encoder_node controller_node)

.PHONY: run test bench clean

$(STAMP): requirements.txt setup.py setup.cfg package.xml $(KERNELS)
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else "dd_rig needs Python 3.11 (the ROS 2 Jazzy wheels are built for it); set PYTHON=python3.11")'
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	touch $(VENV)/COLCON_IGNORE
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.txt
	$(BIN)/python -m pip install -q --no-deps -e .
	$(BIN)/python -m rig.engines.batch
	touch $@

run: $(STAMP)
	$(BIN)/rig run

test: $(STAMP)
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) build install log .pytest_cache
