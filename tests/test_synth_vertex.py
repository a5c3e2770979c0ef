"""Synthetic vertex-dataset trees: byte layouts of the real releases, determinism, audio-driven lips."""

from __future__ import annotations

import os
import pickle
import wave
from pathlib import Path

import numpy as np
import pytest

from fdtools.formats.biwi import read_vl
from fdtools.formats.meshes import read_mesh
from fdtools.formats.multiface import SENTENCES
from fdtools.synth import get_synth
from fdtools.synth.face_model import procedural_face

SHARED = Path(os.environ.get("FDTOOLS_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
SIZES = dict(subjects=2, sentences=2, seconds=2.0, vertices=300, seed=0)


def wav_info(path: Path) -> tuple[int, int, int, int]:
    with wave.open(str(path)) as fh:
        return fh.getframerate(), fh.getnchannels(), fh.getsampwidth(), fh.getnframes()


@pytest.mark.parametrize("name", ["biwi", "biwi-processed", "vocaset", "multiface", "meshseq"])
def test_registry_and_defaults(name):
    writer, defaults = get_synth(name)
    assert callable(writer)
    assert set(defaults) == {"subjects", "sentences", "seconds", "vertices", "seed"} and defaults["seed"] == 0
    real = {"biwi": 23370, "biwi-processed": 23370, "vocaset": 5023, "multiface": 7306}
    if name in real:
        assert defaults["vertices"] == real[name]


def test_procedural_face_has_exact_count_and_covering_triangles():
    for n in (12, 300, 301, 1999):
        vertices, faces = procedural_face(n)
        assert vertices.shape == (n, 3) and faces.max() == n - 1
        assert np.unique(faces).size == n  # every vertex belongs to a triangle
        a, b, c = (vertices[faces[:, k]] for k in range(3))
        assert (np.linalg.norm(np.cross(b - a, c - a), axis=1) > 0).all()


def test_biwi_raw_layout(tmp_path):
    writer, _ = get_synth("biwi")
    summary = writer(tmp_path, **SIZES)
    assert summary["subjects"] == ["F1", "F2"] and summary["sequences"] == 8
    for token in ("e01", "e02", "01", "02"):
        folder = tmp_path / "faces" / "F2" / token
        files = sorted(folder.glob("frame_*.vl"))
        assert files[0].name == "frame_001.vl" and len(files) > 40
        assert all(f.stat().st_size == 4 + 12 * 300 for f in files)
        assert np.frombuffer(files[0].read_bytes()[:4], "<u4")[0] == 300
        rate, channels, width, n = wav_info(tmp_path / "audio" / f"F2_{token}_cut.wav")
        assert (rate, channels, width) == (44100, 1, 2) and abs(n / rate - len(files) / 25) < 0.1
    vertices, faces = read_mesh(tmp_path / "rigid_scans" / "F1.obj")
    assert vertices.shape == (300, 3) and faces is not None
    assert (tmp_path / "regions" / "lve.txt").read_text().count(", ") > 5
    assert not (tmp_path / "regions" / "lve.txt").read_text().endswith("\n")


def test_biwi_processed_layout(tmp_path):
    writer, _ = get_synth("biwi-processed")
    writer(tmp_path, **SIZES)
    assert sorted(p.name for p in (tmp_path / "vertices_npy").iterdir()) == ["F1_e01.npy", "F1_e02.npy", "F2_e01.npy", "F2_e02.npy"]
    array = np.load(tmp_path / "vertices_npy" / "F1_e01.npy")
    assert array.dtype == np.float64 and array.ndim == 2 and array.shape[1] == 900
    raw = (tmp_path / "templates.pkl").read_bytes()
    assert raw[:2] == b"\x80\x02"  # protocol 2
    templates = pickle.loads(raw)
    assert set(templates) == {"F1", "F2"} and templates["F1"].shape == (300, 3)
    assert wav_info(tmp_path / "wav" / "F1_e01.wav")[0] == 44100
    assert read_mesh(tmp_path / "templates" / "BIWI.ply")[1] is not None


def test_vocaset_layout(tmp_path):
    writer, _ = get_synth("vocaset")
    summary = writer(tmp_path, **SIZES)
    verts = np.load(tmp_path / "data_verts.npy", mmap_mode="r")
    assert verts.dtype == np.float32 and verts.shape == (summary["frames"], 300, 3)
    pickles = {}
    for name in ("subj_seq_to_idx.pkl", "raw_audio_fixed.pkl", "templates.pkl"):
        raw = (tmp_path / name).read_bytes()
        assert raw[:2] == b"\x80\x02"
        pickles[name] = pickle.loads(raw)
    subject = "FaceTalk_170728_03272_TA"
    index = pickles["subj_seq_to_idx.pkl"][subject]["sentence02"]
    assert sorted(index) == list(range(len(index)))
    entry = pickles["raw_audio_fixed.pkl"][subject]["sentence02"]
    assert entry["sample_rate"] == 22000 and entry["audio"].dtype == np.int16 and entry["audio"].ndim == 1
    mismatches = []
    for subj, sentences in pickles["raw_audio_fixed.pkl"].items():
        for sentence, item in sentences.items():
            mismatches.append(len(item["audio"]) / 22000 * 60 - len(pickles["subj_seq_to_idx.pkl"][subj][sentence]))
    assert max(abs(m) for m in mismatches) <= 4 and any(abs(m) >= 0.5 for m in mismatches)
    assert pickles["templates.pkl"][subject].shape == (300, 3)
    assert ", " not in (tmp_path / "regions" / "lve.txt").read_text()
    ply = (tmp_path / "templates" / "FLAME_sample.ply").read_bytes()
    assert ply.startswith(b"ply\nformat binary_little_endian 1.0\n") and b"property list uchar int vertex_indices" in ply


def test_multiface_layout(tmp_path):
    writer, _ = get_synth("multiface")
    summary = writer(tmp_path, **{**SIZES, "vertices": 400})
    entity = tmp_path / "m--20180227--0000--002645310--GHS"
    segment = entity / "tracked_mesh" / SENTENCES[0]
    ids = sorted(int(p.stem) for p in segment.glob("*.bin"))
    assert all(len(p.stem) == 6 for p in segment.glob("*.bin")) and ids[0] > 0
    assert len(set(range(ids[0], ids[-1] + 1)) - set(ids)) == 1
    assert summary["dropped_frames"] == {f"002645310_{SENTENCES[0]}": next(iter(set(range(ids[0], ids[-1] + 1)) - set(ids)))}
    assert all(p.stat().st_size == 400 * 12 for p in segment.glob("*.bin"))
    assert all((segment / f"{i:06d}.obj").is_file() for i in ids)
    pose = np.loadtxt(segment / f"{ids[0]:06d}_transform.txt")
    assert pose.shape == (3, 4)
    rate, channels, _, n = wav_info(entity / "audio" / f"{SENTENCES[0]}.wav")
    assert rate == 48000 and channels == 1 and n == 1600 * (ids[-1] - ids[0] + 1)
    assert (entity / "tracked_mesh" / "E001_Neutral_Eyes_Open" / "000102.bin").is_file()
    masks = tmp_path / "meshtalk_assets" / "regions"
    weights = np.loadtxt(masks / "weighted_mouth_mask.txt")
    assert len(weights) == summary["meshtalk_vertices"] and weights.max() == pytest.approx(1.0)
    template, _ = read_mesh(tmp_path / "meshtalk_assets" / "face_template.obj")
    assert len(template) == summary["meshtalk_vertices"] < 400


def test_seed_determinism_and_subject_differences(tmp_path):
    writer, _ = get_synth("biwi")
    writer(tmp_path / "a", **SIZES)
    writer(tmp_path / "b", **SIZES)
    writer(tmp_path / "c", **{**SIZES, "seed": 1})
    rel = Path("faces/F1/e01/frame_010.vl")
    assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes()
    assert (tmp_path / "a" / rel).read_bytes() != (tmp_path / "c" / rel).read_bytes()
    t1, _ = read_mesh(tmp_path / "a" / "rigid_scans" / "F1.obj")
    t2, _ = read_mesh(tmp_path / "a" / "rigid_scans" / "F2.obj")
    assert np.abs(t1 - t2).max() > 0.5  # subjects differ in shape (raw units are about mm)


def test_lip_motion_follows_audio_upper_face_does_not(tmp_path):
    writer, _ = get_synth("meshseq")
    writer(tmp_path, subjects=1, sentences=2, seconds=6.0, vertices=600, seed=3)
    from fdtools.formats import get_reader

    reader = get_reader("meshseq")(tmp_path)
    lips = np.array([int(t) for t in (tmp_path / "regions" / "lve.txt").read_text().split(", ")])
    upper = np.array([int(t) for t in (tmp_path / "regions" / "fdd.txt").read_text().split(", ")])
    desc = reader.describe()
    lip_corr, upper_corr = [], []
    for item in reader.items():
        seq = reader.load(item)
        frames = seq.frames.reshape(len(seq.frames), -1, 3)
        offset = frames - desc.templates[item.subject][None]
        lip_motion = np.linalg.norm(offset[:, lips], axis=2).mean(axis=1)
        upper_motion = np.linalg.norm(offset[:, upper] - offset[:, upper].mean(axis=0), axis=2).mean(axis=1)
        hop = 16000 // 30
        envelope = np.array([np.sqrt(np.mean(seq.audio[k * hop : (k + 1) * hop] ** 2)) for k in range(len(frames))])
        lip_corr.append(np.corrcoef(lip_motion, envelope)[0, 1])
        upper_corr.append(np.corrcoef(upper_motion, envelope)[0, 1])
    assert min(lip_corr) > 0.5
    assert max(abs(c) for c in upper_corr) < 0.35
    assert np.ptp(upper_motion) > 0  # the upper face does move


def test_real_topologies_used_at_default_vertex_counts(tmp_path):
    if not (SHARED / "topology" / "BIWI.ply").is_file() or not (SHARED / "regions" / "biwi" / "lve.txt").is_file():
        pytest.skip("shared BIWI topology/regions not available")
    writer, _ = get_synth("biwi")
    summary = writer(tmp_path / "biwi", subjects=1, sentences=1, seconds=0.5, vertices=23370, seed=0)
    assert summary["base_mesh"] == "real:BIWI.ply"
    assert read_vl(tmp_path / "biwi" / "faces" / "F1" / "e01" / "frame_001.vl").shape == (23370, 3)
    _, faces = read_mesh(tmp_path / "biwi" / "rigid_scans" / "F1.obj")
    _, real_faces = read_mesh(SHARED / "topology" / "BIWI.ply")
    np.testing.assert_array_equal(faces, real_faces)
    assert (tmp_path / "biwi" / "regions" / "lve.txt").read_bytes() == (SHARED / "regions" / "biwi" / "lve.txt").read_bytes()
    assert (tmp_path / "biwi" / "regions" / "fdd.txt").read_bytes() == (SHARED / "regions" / "biwi" / "fdd.txt").read_bytes()
    if (SHARED / "topology" / "FLAME_sample.ply").is_file():
        writer, _ = get_synth("vocaset")
        assert writer(tmp_path / "voca", subjects=1, sentences=1, seconds=0.5, vertices=5023, seed=0)["base_mesh"] == "real:FLAME_sample.ply"
        assert np.load(tmp_path / "voca" / "data_verts.npy", mmap_mode="r").shape[1:] == (5023, 3)
