#!/usr/bin/env bash
# Wheel smoke test: build the wheel, install it into a fresh virtualenv OUTSIDE the checkout and run
# the main job from that install, in a folder outside the checkout:
#   synth -> ingest -> split -> validate -> train (a few steps) -> sample -> export-run -> sample,
#   then the bundled starter model: models -> animate
# A file the wheel forgot (a schema, a bundled pipeline) fails here, not on a user's machine.
#
#   .ci/smoke_wheel.sh            (make smoke-wheel; part of make test and .ci/run)
#   SMOKE_VENV=/tmp/fdtools-smoke .ci/smoke_wheel.sh   reuse a virtualenv (torch and deps already in it)
set -euo pipefail
REPO="$(cd "$(dirname "$0")/.." && pwd)"
PYTHON="${PYTHON:-python3}"
WORK="$(mktemp -d "${TMPDIR:-/tmp}/fdtools-smoke.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT
case "$WORK/" in "$REPO"/*) echo "smoke: scratch folder $WORK is inside the checkout" >&2; exit 1;; esac

echo "== build the wheel"
"$PYTHON" -m pip wheel --no-deps --quiet --wheel-dir "$WORK/dist" "$REPO"
WHEEL="$(ls "$WORK"/dist/fdtools-*.whl)"

VENV="${SMOKE_VENV:-$WORK/venv}"
if [ ! -x "$VENV/bin/python" ]; then
    echo "== fresh virtualenv $VENV"
    "$PYTHON" -m venv "$VENV"
    # the local CPU wheel first; an unpinned torch would pull a multi-GB CUDA build
    "$VENV/bin/python" -m pip install --quiet torch==2.13.0
fi
echo "== install $(basename "$WHEEL")"
"$VENV/bin/python" -m pip install --quiet "$WHEEL"
"$VENV/bin/python" -m pip install --quiet --force-reinstall --no-deps "$WHEEL"   # a reused venv gets this build

cd "$WORK"   # nothing from the checkout is importable from here
export PYTHONPATH=
FD="$VENV/bin/fdtools"
"$VENV/bin/python" - "$REPO" <<'PY'
import sys
from pathlib import Path
import fdtools
where = Path(fdtools.__file__).resolve()
assert Path(sys.argv[1]).resolve() not in where.parents, f"fdtools imported from the checkout: {where}"
print(f"fdtools {fdtools.__version__} from {where.parent}")
PY

echo "== synth -> ingest -> split -> validate -> train -> sample -> export-run -> sample"
"$FD" synth biwi src --subjects 2 --sentences 4 --seconds 2 --vertices 200
"$FD" ingest biwi src --out store.zarr --vertices 200 --normalize codetalker --regions src/regions
"$FD" split store.zarr --scheme random --by sequence --dataset biwi
"$FD" info store.zarr
"$FD" validate store.zarr
"$FD" train store.zarr --pipeline biwi-demo --out run train.epochs=1 train.max_steps_per_epoch=2 train.batch_size=2
test -f run/last.pt
CLIP="$(ls src/audio/*.wav | head -n 1)"
"$FD" sample run --audio "$CLIP" --out animation.zarr --steps 5
"$FD" validate animation.zarr
"$FD" export-run run --out published
"$FD" sample published --audio "$CLIP" --out animation-from-export.zarr --steps 5
"$FD" validate animation-from-export.zarr
"$FD" models | grep -q facegood-starter   # the bundled starter model travels in the wheel
"$FD" animate "$CLIP" --out take --no-blinks
ls take/*.csv >/dev/null
echo "smoke: the wheel runs the main job from $VENV"
