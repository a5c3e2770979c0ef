"""Nothing a user gave vanishes: a file ingest does not read is a warning naming it, an error with --strict."""

from __future__ import annotations

import re
import shutil
import tarfile
from pathlib import Path

import pytest

from fdtools.errors import FdtoolsDataWarning, FormatError
from fdtools.ingest import ingest
from fdtools.synth import biwi as synth_biwi
from fdtools.synth import livelink as synth_livelink
from fdtools.synth import maya as synth_maya


def _ingest_warns(fmt: str, tree: Path, store: Path, needle: str, **options) -> None:
    with pytest.warns(FdtoolsDataWarning, match=needle):
        report = ingest(fmt, tree, store, options=options or None)
    assert any(re.search(needle, w) for w in report.warnings), report.warnings
    with pytest.raises(FormatError, match=needle + r".*\(--strict\)"):
        ingest(fmt, tree, store.with_name("strict.zarr"), options=options or None, strict=True)
    assert not store.with_name("strict.zarr").exists() or not any(store.with_name("strict.zarr").glob("*/zarr.json"))


@pytest.mark.parametrize("content, needle", [
    (b"", "empty.csv: 0 bytes: an empty take"),
    (b"Time,jawOpen\n00:00:00:00.000,0.5\n", "empty.csv: first column is 'Time', not 'Timecode'"),
], ids=["zero-bytes", "no-timecode"])
def test_livelink_csv_that_is_not_a_take_is_named(tmp_path, content, needle):
    tree = tmp_path / "ll"
    synth_livelink.write(tree, subjects=1, sentences=1, seconds=1.0, vertices=None, seed=1)
    (tree / "performer1" / "empty.csv").write_bytes(content)
    _ingest_warns("livelink", tree, tmp_path / "s.zarr", needle)


def test_biwi_sequence_shipped_compressed_is_named(tmp_path):
    tree = tmp_path / "biwi"
    synth_biwi.write(tree, subjects=1, sentences=2, seconds=1.0, vertices=100, seed=1)
    folder = next(p for p in (tree / "faces" / "F1").iterdir() if p.is_dir() and p.name == "e01")
    with tarfile.open(folder.with_name("e01.tar.gz"), "w:gz") as tar:
        tar.add(folder, arcname="e01")
    shutil.rmtree(folder)
    _ingest_warns("biwi", tree, tmp_path / "s.zarr", r"e01.tar.gz: a compressed archive is not read", vertices=100)


def test_maya_take_without_its_wav_is_named(tmp_path):
    tree = tmp_path / "maya"
    synth_maya.write(tree, subjects=1, sentences=1, seconds=1.0, vertices=None, seed=1)
    for wav in tree.rglob("*.wav"):
        wav.unlink()
    _ingest_warns("maya", tree, tmp_path / "s.zarr", r"-v2.csv: no audio beside it \(head_1.wav or Take1.wav\)")
