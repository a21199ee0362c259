# hiergame: idempotent setup, the main job and the test suite.
# `make demo` and `make test` are the two commands for a fresh machine.
PY ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.setup-stamp
PKGS := hiergame_planner hiergame_msgs_py replay

.PHONY: setup demo test bench clean

setup: $(STAMP)

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.py)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -r requirements.txt
	$(BIN)/python -m pip install -q $(foreach p,$(PKGS),-e $(p))
	touch $(STAMP)

demo: setup
	$(BIN)/hiergame demo

test: setup
	$(BIN)/python -m pytest -q tests

bench: setup
	$(BIN)/python bench/solve_bench.py --json

clean:
	rm -rf $(VENV) ros2_ws/build ros2_ws/install ros2_ws/log
