"""Property-based: random truncations, byte flips and column drops of synthetic source trees.

For every reader, a damaged tree must either ingest into a store that validates and loses no frames
without saying so (a warning or note naming the file), or fail with an fdtools error that names a
file of the tree. Never a traceback, never a silently shorter sequence.

``FDTOOLS_PROPERTY_EXAMPLES`` raises the number of examples per format (default 6, CI-sized);
``FDTOOLS_PROPERTY_TALLY=path.json`` appends per-class counts (tried, behaved well) to that file.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import fdtools  # noqa: E402
from fdtools.errors import FdtoolsError  # noqa: E402
from fdtools.ingest import ingest  # noqa: E402
from fdtools.store.validate import validate_store  # noqa: E402
from fdtools.synth import get_synth  # noqa: E402

EXAMPLES = int(os.environ.get("FDTOOLS_PROPERTY_EXAMPLES", "6"))
SIZES = {
    "biwi": dict(subjects=1, sentences=2, seconds=1.0, vertices=60),
    "vocaset": dict(subjects=2, sentences=1, seconds=1.0, vertices=60),
    "multiface": dict(subjects=1, sentences=2, seconds=1.0, vertices=60),
    "meshseq": dict(subjects=1, sentences=2, seconds=1.0, vertices=40),
    "beat": dict(subjects=1, sentences=2, seconds=1.0, vertices=None),
    "maya": dict(subjects=1, sentences=2, seconds=1.0, vertices=None),
    "livelink": dict(subjects=1, sentences=2, seconds=1.0, vertices=None),
}
OPTIONS = {"biwi": {"vertices": 60}, "vocaset": {"vertices": 60}, "multiface": {"vertices": 60}}
TEXT_SUFFIXES = {".csv", ".txt", ".obj"}


@pytest.fixture(scope="module")
def trees(tmp_path_factory):
    """fmt -> (tree, per-sequence frame counts of a clean ingest)."""
    out = {}
    for fmt, sizes in SIZES.items():
        root = tmp_path_factory.mktemp(f"prop_{fmt}") / "src"
        write, _ = get_synth(fmt)
        write(root, seed=0, **sizes)
        store = root.parent / "clean.zarr"
        ingest(fmt, root, store, options=OPTIONS.get(fmt))
        ds = fdtools.open_store(store)[fmt]
        out[fmt] = (root, {name: ds.sequence(name).n_frames for name in ds.sequences})
    return out


def _mutate(path: Path, kind: str, data: st.DataObject) -> str:
    raw = path.read_bytes()
    if kind == "drop_column" and path.suffix.lower() in TEXT_SUFFIXES and raw:
        text = raw.decode("utf-8", errors="replace")
        sep = "," if path.suffix.lower() == ".csv" else " "
        width = max(len(line.split(sep)) for line in text.splitlines() or [""])
        column = data.draw(st.integers(0, max(0, width - 1)), label="column")
        lines = [sep.join(p for i, p in enumerate(line.split(sep)) if i != column) for line in text.splitlines()]
        path.write_text("\n".join(lines) + "\n")
        return f"drop column {column}"
    if kind == "flip" and raw:
        offset = data.draw(st.integers(0, len(raw) - 1), label="offset")
        bit = data.draw(st.integers(0, 7), label="bit")
        buf = bytearray(raw)
        buf[offset] ^= 1 << bit
        path.write_bytes(bytes(buf))
        return f"flip bit {bit} at {offset}"
    cut = data.draw(st.integers(0, max(0, len(raw) - 1)), label="cut")
    path.write_bytes(raw[:cut])
    return f"truncate to {cut} of {len(raw)} bytes"


def _tally(fmt: str, kind: str, good: bool) -> None:
    target = os.environ.get("FDTOOLS_PROPERTY_TALLY")
    if not target:
        return
    with open(target, "a") as fh:
        fh.write(json.dumps({"format": fmt, "class": "drop_column" if kind == "drop_column" else kind, "good": good}) + "\n")


def _check(fmt: str, tree: Path, clean_counts: dict[str, int], data: st.DataObject) -> None:
    files = sorted(p for p in tree.rglob("*") if p.is_file())
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "src"
        shutil.copytree(tree, copy)
        target = copy / data.draw(st.sampled_from(files), label="file").relative_to(tree)
        kind = data.draw(st.sampled_from(["truncate", "flip", "drop_column"]), label="kind")
        what = _mutate(target, kind, data)
        store = Path(tmp) / "s.zarr"
        problem = None
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                report = ingest(fmt, copy, store, options=OPTIONS.get(fmt))
        except FdtoolsError as err:
            if not any(part in str(err) for part in (str(copy), target.name)):
                problem = f"error does not name a file: {err}"
        except Exception as err:  # noqa: BLE001 - the property: nothing else escapes
            problem = f"{type(err).__name__}: {err}"
        else:
            issues = validate_store(store)
            ds = fdtools.open_store(store)[fmt]
            said = " ".join(report.warnings) + json.dumps([ds.sequence(n).notes for n in ds.sequences], default=str)
            for name in ds.sequences:
                n = ds.sequence(name).n_frames
                if name in clean_counts and n < clean_counts[name] and target.name not in said and target.stem not in said:
                    issues.append(f"{name}: {n} frames instead of {clean_counts[name]}, nothing said")
            if issues:
                problem = "; ".join(issues[:3])
        _tally(fmt, kind if target.suffix.lower() in TEXT_SUFFIXES or kind != "drop_column" else "truncate", problem is None)
        assert problem is None, f"{fmt}: {target.relative_to(copy)}: {what}: {problem}"


def _property(fmt: str):
    @pytest.mark.slow
    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(data=st.data())
    def test(trees, data):
        tree, counts = trees[fmt]
        _check(fmt, tree, counts, data)

    test.__name__ = f"test_damaged_{fmt}_tree_never_silently_accepted"
    return test


for _fmt in SIZES:
    globals()[f"test_damaged_{_fmt}_tree_never_silently_accepted"] = _property(_fmt)
