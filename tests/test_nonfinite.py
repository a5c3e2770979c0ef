"""No NaN/Inf leaves fdtools: the store writer, every export format, retarget apply and evaluation
refuse non-finite values with one line naming them; a truncated WAV is never read as shorter audio."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fdtools.errors import FormatError, NonFiniteError, StoreError
from fdtools.store import DatasetWriter, open_store
from tests.store_factory import rig_description, toy_sequences, write_toy


def _poison_first_frame(store: Path, dataset: str) -> None:
    """Overwrite frame 0, channel 0 of an uncompressed store with NaN in place (as a damaged or old store could hold)."""
    chunk = store / dataset / "frames" / "c" / "0" / "0"
    data = bytearray(chunk.read_bytes())
    data[:4] = np.array([np.nan], "<f4").tobytes()
    chunk.write_bytes(bytes(data))


@pytest.mark.parametrize("where", ["frames", "audio"])
def test_writer_refuses_non_finite_and_commits_nothing(tmp_path, where):
    desc = rig_description()
    seq = next(toy_sequences(desc, 1))
    getattr(seq, where)[3] = np.inf
    store = tmp_path / "s.zarr"
    with pytest.raises(StoreError, match=rf"^rig/F1_e01: {where}: \d+ NaN/Inf value"):
        with DatasetWriter(store, "rig", desc, provenance={}) as writer:
            writer.add(seq)
    assert not (store / "rig" / "zarr.json").exists()


def test_streamed_writer_refuses_a_nan_chunk(tmp_path):
    desc = rig_description()
    seq = next(toy_sequences(desc, 1))
    bad = seq.frames.copy()
    bad[5, 2] = np.nan
    with pytest.raises(StoreError, match=r"rig/F1_e01: frames 4..7: 1 NaN/Inf value\(s\) of 16, first at frame 1, channel 2"):
        with DatasetWriter(tmp_path / "s.zarr", "rig", desc, provenance={}) as writer:
            writer.add_streamed(seq, [bad[i:i + 4] for i in range(0, len(bad), 4)])


@pytest.fixture
def poisoned_rig(tmp_path) -> Path:
    store = tmp_path / "s.zarr"
    write_toy(store, "rig", rig_description(), n=1)
    _poison_first_frame(store, "rig")
    return store


@pytest.mark.parametrize("fmt", ["livelink", "gltf", "glb", "usd", "maya", "maya-csv", "npy"])
def test_every_export_format_refuses_nan_frames(poisoned_rig, tmp_path, fmt):
    from fdtools.export import export_dataset

    if fmt == "usd":
        pytest.importorskip("pxr")
    if fmt in ("gltf", "glb"):
        pytest.importorskip("pygltflib")
    out = tmp_path / "out"
    with pytest.raises(NonFiniteError, match=r"rig/F1_e01: frames: 1 NaN/Inf value\(s\) .* first at frame 0, channel 0"):
        export_dataset(open_store(poisoned_rig)["rig"], fmt, out)
    assert not out.exists() or not any(p.is_file() and not p.name.startswith(".") for p in out.rglob("*"))


def test_evaluation_refuses_nan_predictions(tmp_path):
    from fdtools.evaluate.score import PredictionStore

    desc = rig_description()
    store = tmp_path / "pred.zarr"
    with DatasetWriter(store, "rig", desc, provenance={}) as writer:
        for seq in toy_sequences(desc, 1):
            seq.labels = {"source": "F1_e01", "condition": "F1", "sample": 0}
            writer.add(seq)
    _poison_first_frame(store, "rig")
    with pytest.raises(NonFiniteError, match=r"pred.zarr/rig/F1_e01: predicted frames: 1 NaN/Inf"):
        PredictionStore(store).samples("F1_e01", "F1")


def test_retarget_map_that_overflows_is_refused_not_clamped():
    from fdtools.retarget.mapfile import check_map_document

    doc = {"format": "fdtools-retarget-map", "version": 1, "name": "huge", "source": {"channels": ["a"]}, "target": {"channels": ["b"]},
           "mappings": [{"target": "b", "sources": [{"channel": "a", "weight": 1e38}], "gain": 100.0, "clamp": [0, 1]}]}
    rmap, problems = check_map_document(doc)
    assert rmap is not None, problems
    compiled = rmap.compile(["a"])
    assert np.isfinite(compiled.apply(np.array([[0.0], [1e-40]], np.float32))).all()  # large but finite: clamped as asked
    with pytest.raises(NonFiniteError, match="F1_e01: frames retargeted: 1 NaN/Inf value"):
        compiled.apply(np.array([[0.0], [1.0]], np.float32), "F1_e01: frames retargeted")


def test_truncated_wav_is_refused_by_every_audio_read_path(tmp_path):
    import soundfile as sf

    from fdtools.audio.io import load_wav
    from fdtools.sample.sources import read_audio_file

    path = tmp_path / "speech.wav"
    sf.write(str(path), np.zeros(16000, np.float32), 16000, subtype="PCM_16")
    path.write_bytes(path.read_bytes()[: 44 + 16000])  # half of the samples
    for read in (load_wav, read_audio_file):
        with pytest.raises(FormatError, match="truncated: the data chunk declares 32000 bytes but the file holds 16000"):
            read(path)


def test_non_finite_values_name_their_first_position():
    from fdtools.finite import require_finite

    require_finite("fine", np.ones((3, 2), np.float32))
    require_finite("integers are always finite", np.arange(4))
    values = np.ones((3, 2))
    values[2, 1] = -math.inf
    with pytest.raises(NonFiniteError, match=r"^what: 1 NaN/Inf value\(s\) of 6, first at frame 2, channel 1"):
        require_finite("what", values)
