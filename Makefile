# The two commands of a fresh machine (see README.md):
#   make demo   set up a virtual environment from constraints.txt and run the main job
#   make test   set up the same environment and run the test suite
#   make test-fast  the unit tests alone (tests marked slow left out), for a quick check
# Python 3.11 runs both engines (pybullet publishes wheels up to 3.11 only); 3.12 and 3.13 run
# the cell in MuJoCo. Another interpreter: make demo PYTHON=/path/to/python3.12 (after make clean
# if .venv was made with another). EXTRAS: what to install (without learned or all, no torch:
# the learned methods and their tests are left out).
PYTHON ?= python3.11
VENV ?= .venv
EXTRAS ?= all,test
BIN := $(VENV)/bin

.PHONY: demo test test-fast venv clean

venv: $(VENV)/.installed

# torch: the CPU build. Where pip can find the pinned torch without an index (a local wheel,
# as on CI), it installs that; elsewhere it fetches the CPU build from PyTorch's own index
# first, so that PyPI's CUDA build (gigabytes) is never downloaded.
TORCH_CPU_INDEX ?= https://download.pytorch.org/whl/cpu

$(VENV)/.installed: pyproject.toml constraints.txt
	@found=$$($(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null); \
	case "$$found" in \
	  3.11) ;; \
	  3.12|3.13) echo "Python $$found: pybullet has no wheels past 3.11, so the cell runs in MuJoCo (the default engine here) and PyBullet's tests are skipped";; \
	  *) echo "error: PYTHON=$(PYTHON) is $${found:-not a Python interpreter}; contactbench needs Python 3.11 (both engines), 3.12 or 3.13 (MuJoCo). Install one and run: make $(MAKECMDGOALS) PYTHON=python3.11" >&2; \
	     exit 1;; \
	esac
	$(PYTHON) -m venv $(VENV)
	@case ",$(EXTRAS)," in *,all,*|*,learned,*) ;; *) echo "torch: not installed (EXTRAS=$(EXTRAS))"; exit 0;; esac; \
	torch=$$(grep -E '^torch==' constraints.txt); \
	if $(BIN)/python -m pip install --quiet --dry-run --no-index --no-deps "$$torch" >/dev/null 2>&1; then \
	  echo "torch: $$torch from a local wheel"; \
	else \
	  echo "torch: $$torch (CPU build) from $(TORCH_CPU_INDEX)"; \
	  $(BIN)/python -m pip install --quiet "$$torch" --index-url $(TORCH_CPU_INDEX) || exit 1; \
	fi
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[$(EXTRAS)]'
	@if $(BIN)/python -m pip list 2>/dev/null | grep -qi '^nvidia-'; then \
	  echo "error: CUDA packages (nvidia-*) were installed; torch must be the CPU build (see README)" >&2; \
	  exit 1; fi
	touch $@

# a rerun replaces the demo's own report (never a file it did not write) and reuses its datasets
demo: venv
	$(BIN)/contactbench demo --out contactbench-demo --overwrite

# the tests in a random order within each module (the seed is printed; pass it back with
# --random-order-seed=N): each test stands alone
test: venv
	$(BIN)/python -m pytest --random-order-bucket=module

# the unit tests alone, for a one-line change: every test marked slow (over 2 s on 2 cores, or an
# integration test: a study, executions, a served model) left out; `make test` and CI run them all
test-fast: venv
	$(BIN)/python -m pytest --random-order-bucket=module -m "not slow" -q

# build artefacts only: the virtual environment, the package's build metadata and Python's caches
# (never an output: contactbench-demo/, figures and datasets are the user's to keep or remove)
clean:
	rm -rf $(VENV) contactbench.egg-info build .pytest_cache
	find . -path './.venv*' -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
