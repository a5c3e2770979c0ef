# Two commands on a fresh machine:  `make demo`  (install + run the demo)  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.fdtools-installed
DEMO   ?= demo

.PHONY: install demo test docs smoke-wheel bench clean system-deps node-deps

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	# the local CPU wheel; an unpinned torch would pull a multi-GB CUDA build
	$(BIN)/python -m pip install torch==2.13.0
	$(BIN)/python -m pip install -e '.[dev,hf,tensorboard,remote,mesh,h5,export,docs,dask]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/fdtools demo --out $(DEMO)

test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadgroup
	$(MAKE) smoke-wheel

# the documentation site into site/ (also built, into a temporary folder, by tests/test_docs.py)
docs: $(STAMP)
	$(BIN)/mkdocs build --strict

# build the wheel, install it into a fresh virtualenv outside the checkout, run the main job from it
smoke-wheel: $(STAMP)
	PYTHON=$(BIN)/python .ci/smoke_wheel.sh

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_store.py
	$(BIN)/python benchmarks/bench_ingest.py

# System packages for `fdtools render` (Mesa EGL for offscreen OpenGL), the viewer's and the glTF
# exports' browser tests (Debian's chromium) and the Blender import test (Debian's blender; its glTF
# importer needs python3-numpy). Idempotent and never fatal: without them those tests skip.
system-deps: node-deps
	@if command -v chromium >/dev/null 2>&1 && command -v blender >/dev/null 2>&1 && ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1'; then exit 0; fi; \
	if command -v apt-get >/dev/null 2>&1; then \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
	      chromium libegl1 libgl1-mesa-dri blender python3-numpy >/dev/null; } || echo "system-deps: apt-get failed; the render/browser/Blender tests will skip"; \
	else echo "system-deps: no apt-get; install chromium, Mesa EGL and blender yourself (the render/browser/Blender tests skip)"; fi

# The Khronos glTF validator (npm gltf-validator) and three.js's GLTFLoader (npm three, the version
# the viewer vendors) for the export checks in real consumers, into .node/.
# Never fatal: without node or npm those checks skip.
node-deps:
	@if [ -d .node/node_modules/gltf-validator ] && [ -f .node/node_modules/three/examples/jsm/loaders/GLTFLoader.js ]; then exit 0; fi; \
	if command -v npm >/dev/null 2>&1; then \
	  npm install --prefix .node --no-audit --no-fund --silent gltf-validator@2.0.0-dev.3.10 three@0.187.0 >/dev/null \
	    || echo "node-deps: npm install failed; the glTF validator and three.js checks will skip"; \
	else echo "node-deps: no npm; the glTF validator and three.js checks skip"; fi

clean:
	rm -rf $(DEMO) .pytest_cache site
