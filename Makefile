# Two commands on a fresh machine:  `make demo`  (install + run the demo)  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.fdtools-installed
DEMO   ?= demo

.PHONY: install demo test smoke-wheel bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	# the local CPU wheel; an unpinned torch would pull a multi-GB CUDA build
	$(BIN)/python -m pip install torch==2.13.0
	$(BIN)/python -m pip install -e '.[dev,hf,tensorboard,remote,mesh,h5]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/fdtools demo --out $(DEMO)

test: $(STAMP)
	$(BIN)/python -m pytest -q
	$(MAKE) smoke-wheel

# build the wheel, install it into a fresh virtualenv outside the checkout, run the main job from it
smoke-wheel: $(STAMP)
	PYTHON=$(BIN)/python .ci/smoke_wheel.sh

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_store.py
	$(BIN)/python benchmarks/bench_ingest.py

clean:
	rm -rf $(DEMO) .pytest_cache
