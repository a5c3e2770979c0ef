# Two commands on a fresh machine:  `make demo`  (install + run the demo)  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.fdtools-installed
DEMO   ?= demo

.PHONY: install demo test smoke-wheel bench clean system-deps node-deps

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	# the local CPU wheel; an unpinned torch would pull a multi-GB CUDA build
	$(BIN)/python -m pip install torch==2.13.0
	$(BIN)/python -m pip install -e '.[dev,hf,tensorboard,remote,mesh,h5,export,dask]'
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

# System packages for `fdtools render` (Mesa EGL for offscreen OpenGL) and the viewer's browser test
# (Debian's chromium). Idempotent and never fatal: without them those tests skip.
system-deps: node-deps
	@if command -v chromium >/dev/null 2>&1 && ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1'; then exit 0; fi; \
	if command -v apt-get >/dev/null 2>&1; then \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	      chromium libegl1 libgl1-mesa-dri >/dev/null; } || echo "system-deps: apt-get failed; the render/browser tests will skip"; \
	else echo "system-deps: no apt-get; install chromium and Mesa EGL yourself (the render/browser tests skip)"; fi

# The Khronos glTF validator (npm gltf-validator) for the animate end-to-end test, into .node/.
# Never fatal: without node or npm that check skips.
node-deps:
	@if [ -d .node/node_modules/gltf-validator ]; then exit 0; fi; \
	if command -v npm >/dev/null 2>&1; then \
	  npm install --prefix .node --no-audit --no-fund --silent gltf-validator@2.0.0-dev.3.10 >/dev/null \
	    || echo "node-deps: npm install failed; the glTF validator check will skip"; \
	else echo "node-deps: no npm; the glTF validator check skips"; fi

clean:
	rm -rf $(DEMO) .pytest_cache
