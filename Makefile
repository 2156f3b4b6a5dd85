# One command runs the main job on the embedded default, one runs the tests; both set
# themselves up (a .venv with the CPU build of torch, then this package with its extras).
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.stt-bench-installed
# torch==2.13.0 is the CPU wheel; any other spec can pull a multi-GB CUDA build.
TORCH_SPEC ?= torch==2.13.0

.PHONY: setup demo test lint bench clean

$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	@$(PY) -m pip install -q --upgrade pip
	@$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q "$(TORCH_SPEC)"
	@$(PY) -m pip install -q -e ".[test,train,mat]"
	@touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(VENV)/bin/stt-bench run --trackers ours,rtmdnet,csrt

test: setup
	$(PY) -m pytest

lint: setup
	$(VENV)/bin/ruff check .

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) results .pytest_cache .ruff_cache
