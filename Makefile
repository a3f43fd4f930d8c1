# The two commands of a fresh machine (see README.md):
#   make demo   set up a virtual environment from constraints.txt and run the main job
#   make test   set up the same environment and run the test suite
PYTHON ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test venv clean

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	@if $(BIN)/python -m pip list 2>/dev/null | grep -qi '^nvidia-'; then \
	  echo "error: CUDA packages (nvidia-*) were installed; torch must be the CPU build (see README)" >&2; \
	  exit 1; fi
	touch $@

demo: venv
	$(BIN)/contactbench demo --out contactbench-demo

test: venv
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) contactbench-task.png contactbench-demo
