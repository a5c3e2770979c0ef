"""Vertex-dataset readers (BIWI, VOCASET, Multiface, generic mesh sequences) on synthetic trees."""

from __future__ import annotations

import os
import pickle
import shutil
import struct
import tarfile
from pathlib import Path

import numpy as np
import pytest

from fdtools.audio.io import write_wav
from fdtools.errors import FormatError, UnsafePickleError
from fdtools.formats import get_reader
from fdtools.formats.biwi import parse_vl, read_vl, write_vl
from fdtools.formats.meshes import read_mesh, surface_area, write_obj
from fdtools.formats.multiface import match_ordered_subset, read_bin
from fdtools.synth import biwi as synth_biwi
from fdtools.synth import meshseq as synth_meshseq
from fdtools.synth import multiface as synth_multiface
from fdtools.synth import vocaset as synth_vocaset

SHARED = Path(os.environ.get("FDTOOLS_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
V = 300  # reduced meshes keep the tests fast
SIZES = dict(subjects=2, sentences=2, seconds=1.6, vertices=V, seed=0)


def shared(*parts: str) -> Path:
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared data file {path} not available")
    return path


@pytest.fixture(scope="module")
def trees(tmp_path_factory):
    root = tmp_path_factory.mktemp("vertex_trees")
    synth_biwi.write(root / "biwi", **SIZES)
    synth_biwi.write_processed(root / "biwi_processed", **SIZES)
    synth_vocaset.write(root / "vocaset", **SIZES)
    synth_multiface.write(root / "multiface", **{**SIZES, "vertices": 400})
    synth_meshseq.write(root / "meshseq", **SIZES)
    return root


def copy_tree(trees: Path, name: str, tmp_path: Path) -> Path:
    return Path(shutil.copytree(trees / name, tmp_path / name))


def one_line(err: pytest.ExceptionInfo) -> str:
    message = str(err.value)
    assert "\n" not in message
    return message


# ------------------------------------------------------------------------------------------ BIWI


def test_vl_header_rules(tmp_path):
    vertices = np.arange(12, dtype=np.float32).reshape(4, 3)
    write_vl(tmp_path / "a.vl", vertices)
    assert (tmp_path / "a.vl").stat().st_size == 4 + 12 * 4
    np.testing.assert_array_equal(read_vl(tmp_path / "a.vl"), vertices)
    eight = struct.pack("<Q", 4) + vertices.astype("<f4").tobytes()
    np.testing.assert_array_equal(parse_vl(eight, "b.vl"), vertices)
    with pytest.raises(FormatError, match=r"c\.vl.*truncated"):
        parse_vl(eight[:-5], "c.vl")


def test_biwi_items_names_labels_and_subset(trees):
    reader = get_reader("biwi")(trees / "biwi", vertices=V)
    assert [i.name for i in reader.items()] == ["F1_e01", "F1_e02", "F2_e01", "F2_e02"]
    neutral = get_reader("biwi")(trees / "biwi", vertices=V, subset="neutral")
    assert [i.name for i in neutral.items()] == ["F1_01", "F1_02", "F2_01", "F2_02"]
    assert len(get_reader("biwi")(trees / "biwi", vertices=V, subset="all").items()) == 8
    seq = reader.load(reader.items()[1])
    assert seq.name == "F1_e02" and seq.subject == "F1" and seq.sentence == "e02"
    assert seq.labels == {"emotional": True, "sentence_token": "e02", "sentence_index": 2}
    seq_n = neutral.load(neutral.items()[0])
    assert seq_n.labels["emotional"] is False and seq_n.labels["sentence_index"] == 1


def test_biwi_frames_in_numeric_order_templates_audio(trees):
    reader = get_reader("biwi")(trees / "biwi", vertices=V)
    desc = reader.describe()
    assert desc.kind == "vertex" and desc.fps == 25.0 and desc.n_vertices == V
    assert desc.topology_id == f"biwi_{V}" and desc.normalization["recipe"] == "none"
    assert sorted(desc.templates) == ["F1", "F2"]
    assert desc.templates["F1"].shape == (V, 3) and desc.templates["F1"].dtype == np.float32
    assert not np.allclose(desc.templates["F1"], desc.templates["F2"])
    np.testing.assert_array_equal(desc.templates["F1"], read_mesh(trees / "biwi" / "rigid_scans" / "F1.obj")[0])
    assert desc.faces is not None and desc.faces.max() == V - 1
    item = reader.items()[0]
    seq = reader.load(item)
    folder = trees / "biwi" / "faces" / "F1" / "e01"
    n = len(list(folder.glob("*.vl")))
    assert seq.frames.shape == (n, 3 * V) and seq.frames.dtype == np.float32
    for k in (0, n // 2, n - 1):
        np.testing.assert_array_equal(seq.frames[k], read_vl(folder / f"frame_{k + 1:03d}.vl").reshape(-1))
    assert seq.audio_source_rate == 44100
    assert abs(len(seq.audio) / 16000 - n / 25) < 0.1
    assert seq.audio.dtype == np.float32 and np.abs(seq.audio).max() > 0.05
    assert seq.source_file == "faces/F1/e01" and len(seq.source_sha256) == 64


def test_biwi_unpadded_frame_numbers_sort_numerically(tmp_path):
    root = tmp_path / "biwi"
    vertices, faces = np.random.default_rng(0).normal(size=(20, 3)).astype(np.float32), np.array([[0, 1, 2], [2, 3, 4]])
    write_obj(root / "rigid_scans" / "F3.obj", vertices, faces)
    for number in (10, 2, 1, 33, 9):  # lexicographic order would be 1, 10, 2, 33, 9
        write_vl(root / "faces" / "F3" / "e05" / f"frame_{number}.vl", vertices + number)
    write_wav(root / "audio" / "F3_e05_cut.wav", np.zeros(4410), 44100)
    reader = get_reader("biwi")(root, vertices=20)
    with pytest.raises(FormatError, match="28 frame.s. missing inside the sequence"):  # gaps would shift frames against the audio
        reader.load(reader.items()[0])
    seq = get_reader("biwi")(root, vertices=20, fill_gaps=True).load(reader.items()[0])
    assert len(seq.frames) == 33 and np.flatnonzero(seq.valid).tolist() == [0, 1, 8, 9, 32]
    offsets = seq.frames.reshape(33, 20, 3)[seq.valid, 0, 0] - vertices[0, 0]
    np.testing.assert_allclose(offsets, [1, 2, 9, 10, 33], rtol=1e-5)
    assert seq.notes["missing_frame_ids"][:3] == [3, 4, 5]


def test_biwi_codetalker_normalization_matches_processed_layout(trees):
    raw = get_reader("biwi")(trees / "biwi", vertices=V, normalize="codetalker")
    desc = raw.describe()
    assert desc.normalization["recipe"] == "codetalker_biwi" and "unitless" in desc.units
    seq = raw.load(raw.items()[0])
    frames = seq.frames.reshape(len(seq.frames), V, 3).astype(np.float64)
    np.testing.assert_allclose(frames.mean(axis=1), 0.0, atol=1e-6)
    np.testing.assert_allclose(surface_area(frames, desc.faces), 1.0, rtol=1e-4)
    np.testing.assert_allclose(surface_area(desc.templates["F1"].astype(np.float64), desc.faces), 1.0, rtol=1e-4)
    # the synthetic raw face is stored upside down (rotated pi about X); the recipe turns it upright
    lips = np.array([int(t) for t in (trees / "biwi" / "regions" / "lve.txt").read_text().split(", ")])
    assert frames[0, lips, 1].mean() < 0  # mouth below the centre
    processed = get_reader("biwi")(trees / "biwi_processed", vertices=V)
    pdesc = processed.describe()
    assert pdesc.extra["layout"] == "processed" and pdesc.faces is not None
    pseq = processed.load(processed.items()[0])
    assert pseq.name == seq.name
    np.testing.assert_allclose(pseq.frames, seq.frames, atol=1e-6)
    np.testing.assert_allclose(pdesc.templates["F1"], desc.templates["F1"], atol=1e-6)
    assert pseq.notes["source_dtype"] == "float64"


def test_biwi_processed_facexhubert_numbering(trees, tmp_path):
    root = copy_tree(trees, "biwi_processed", tmp_path)
    (root / "vertices_npy" / "F1_e01.npy").rename(root / "vertices_npy" / "F1_41.npy")
    (root / "wav" / "F1_e01.wav").rename(root / "wav" / "F1_41.wav")
    reader = get_reader("biwi")(root, vertices=V)
    item = next(i for i in reader.items() if i.name == "F1_41")
    assert reader.load(item).labels == {"emotional": True, "sentence_token": "41", "sentence_index": 1}


def test_biwi_tar_sequences(trees, tmp_path):
    root = copy_tree(trees, "biwi", tmp_path)
    folder = root / "faces" / "F2" / "e02"
    expected = get_reader("biwi")(root, vertices=V).load(next(i for i in get_reader("biwi")(root, vertices=V).items() if i.name == "F2_e02")).frames
    with tarfile.open(root / "faces" / "F2" / "e02.tar", "w") as archive:
        for path in sorted(folder.iterdir(), reverse=True):
            archive.add(path, arcname=f"e02/{path.name}")
    shutil.rmtree(folder)
    reader = get_reader("biwi")(root, vertices=V)
    item = next(i for i in reader.items() if i.name == "F2_e02")
    assert item.paths[0] == "faces/F2/e02.tar"
    np.testing.assert_array_equal(reader.load(item).frames, expected)


def test_biwi_bad_inputs_are_one_line_format_errors(trees, tmp_path):
    root = copy_tree(trees, "biwi", tmp_path)
    reader = get_reader("biwi")(root, vertices=V)
    items = {i.name: i for i in reader.items()}
    truncated = root / "faces" / "F1" / "e01" / "frame_004.vl"
    truncated.write_bytes(truncated.read_bytes()[:-7])
    with pytest.raises(FormatError) as err:
        reader.load(items["F1_e01"])
    assert "frame_004.vl" in one_line(err) and "truncated" in str(err.value)

    write_vl(root / "faces" / "F1" / "e02" / "frame_002.vl", np.zeros((V - 5, 3)))
    with pytest.raises(FormatError) as err:
        reader.load(items["F1_e02"])
    assert "frame_002.vl" in one_line(err) and f"{V - 5} vertices" in str(err.value)

    nan_frame = np.full((V, 3), np.nan, dtype=np.float32)
    write_vl(root / "faces" / "F2" / "e01" / "frame_003.vl", nan_frame)
    with pytest.raises(FormatError, match="NaN"):
        reader.load(items["F2_e01"])

    (root / "audio" / "F2_e02_cut.wav").unlink()
    with pytest.raises(FormatError) as err:
        reader.load(items["F2_e02"])
    assert "F2_e02_cut.wav" in one_line(err)
    (root / "audio" / "F2_e02_cut.wav").write_bytes(b"RIFF....garbage")
    with pytest.raises(FormatError, match="F2_e02_cut.wav"):
        reader.load(items["F2_e02"])

    with pytest.raises(FormatError, match="template has 300 vertices, expected 23370"):
        get_reader("biwi")(root).describe()
    (root / "rigid_scans" / "F2.obj").unlink()
    with pytest.raises(FormatError, match="F2.obj"):
        get_reader("biwi")(root, vertices=V).describe()


def test_biwi_reader_is_picklable(trees):
    reader = get_reader("biwi")(trees / "biwi", vertices=V, normalize="codetalker")
    clone = pickle.loads(pickle.dumps(reader))
    item = reader.items()[0]
    np.testing.assert_array_equal(clone.load(item).frames, reader.load(item).frames)


# --------------------------------------------------------------------------------------- VOCASET


def test_vocaset_reads_release_layout(trees):
    reader = get_reader("vocaset")(trees / "vocaset", vertices=V)
    items = reader.items()
    assert [i.name for i in items] == [
        "FaceTalk_170728_03272_TA_sentence01",
        "FaceTalk_170728_03272_TA_sentence02",
        "FaceTalk_170904_00128_TA_sentence01",
        "FaceTalk_170904_00128_TA_sentence02",
    ]
    desc = reader.describe()
    assert desc.fps == 60.0 and desc.units == "m" and desc.topology_id == f"flame_{V}"
    assert desc.faces is not None and desc.extra["faces_from"] == "templates/FLAME_sample.ply"
    assert desc.templates["FaceTalk_170904_00128_TA"].shape == (V, 3)
    seq = reader.load(items[2])
    assert seq.subject == "FaceTalk_170904_00128_TA" and seq.sentence == "sentence01"
    with open(trees / "vocaset" / "subj_seq_to_idx.pkl", "rb") as fh:
        index = pickle.load(fh)["FaceTalk_170904_00128_TA"]["sentence01"]
    verts = np.load(trees / "vocaset" / "data_verts.npy", mmap_mode="r")
    assert seq.frames.shape == (len(index), 3 * V)
    np.testing.assert_array_equal(seq.frames[5], verts[index[5]].reshape(-1))
    assert seq.audio_source_rate == 22000 and seq.fps == 60.0
    assert abs(len(seq.audio) / 16000 - len(seq.frames) / 60) < 0.06  # a few frames of mismatch, not trimmed
    assert seq.labels["sentence_index"] == 1


def test_vocaset_rate_from_pickle_and_missing_sequences(trees, tmp_path):
    root = copy_tree(trees, "vocaset", tmp_path)
    with open(root / "raw_audio_fixed.pkl", "rb") as fh:
        audio = pickle.load(fh)
    entry = audio["FaceTalk_170728_03272_TA"]["sentence01"]
    entry["audio"], entry["sample_rate"] = entry["audio"][::2].copy(), 11000
    with open(root / "raw_audio_fixed.pkl", "wb") as fh:
        pickle.dump(audio, fh, protocol=2)
    with open(root / "subj_seq_to_idx.pkl", "rb") as fh:
        index = pickle.load(fh)
    del index["FaceTalk_170904_00128_TA"]["sentence02"]
    with open(root / "subj_seq_to_idx.pkl", "wb") as fh:
        pickle.dump(index, fh, protocol=2)
    reader = get_reader("vocaset")(root, vertices=V)
    names = [i.name for i in reader.items()]
    assert "FaceTalk_170904_00128_TA_sentence02" not in names and len(names) == 3
    assert reader.describe().extra["skipped"] == [{"name": "FaceTalk_170904_00128_TA_sentence02", "reason": "sequence data missing from subj_seq_to_idx.pkl"}]
    seq = reader.load(reader.items()[0])
    assert seq.audio_source_rate == 11000
    assert abs(len(seq.audio) / 16000 - len(seq.frames) / 60) < 0.06


def test_vocaset_rejects_unsafe_pickle_and_bad_values(trees, tmp_path):
    root = copy_tree(trees, "vocaset", tmp_path)
    marker = tmp_path / "ran"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    with open(root / "templates.pkl", "wb") as fh:
        pickle.dump({"FaceTalk_170728_03272_TA": Evil()}, fh, protocol=2)
    reader = get_reader("vocaset")(root, vertices=V)
    with pytest.raises(UnsafePickleError, match="templates.pkl"):
        reader.describe()
    assert not marker.exists()
    verts = np.load(root / "data_verts.npy")
    verts[3, 7, 1] = np.nan
    np.save(root / "data_verts.npy", verts)
    with pytest.raises(FormatError, match="NaN"):
        reader.load(reader.items()[0])
    with pytest.raises(FormatError, match=r"data_verts\.npy.*expected shape \(N, 5023, 3\)"):
        get_reader("vocaset")(root).describe()


# ------------------------------------------------------------------------------------- Multiface


def _multiface_gap(trees: Path) -> tuple[str, int]:
    summary = {}
    for entity_dir in (trees / "multiface").glob("m--*"):
        for segment in (entity_dir / "tracked_mesh").glob("SEN_*"):
            ids = sorted(int(p.stem) for p in segment.glob("*.bin"))
            missing = sorted(set(range(ids[0], ids[-1] + 1)) - set(ids))
            if missing:
                summary[f"{entity_dir.name.split('--')[3]}_{segment.name}"] = missing
    assert len(summary) == 1 and len(next(iter(summary.values()))) == 1  # exactly one dropped frame
    name, (missing_id,) = next(iter(summary.items()))
    return name, missing_id


def test_multiface_names_gaps_timestamps(trees):
    reader = get_reader("multiface")(trees / "multiface", vertices=400)
    items = reader.items()
    assert [i.name for i in items][:2] == ["002643814_SEN_alfalfa_is_healthy_for_you", "002643814_SEN_allow_each_child_to_have_an_ice_pop"]
    assert {i.subject for i in items} == {"002643814", "002645310"}
    desc = reader.describe()
    assert desc.units == "mm" and desc.fps == 30.0 and desc.topology_id == "multiface_400" and desc.faces is not None
    assert desc.extra["template_sources"]["002645310"]["kind"] == "neutral"
    gap_name, missing_id = _multiface_gap(trees)
    item = next(i for i in items if i.name == gap_name)
    seq = reader.load(item)
    first = seq.notes["frame_ids_first"]
    assert first > 0 and seq.notes["gaps"] == [{"after": missing_id - 1, "before": missing_id + 1, "missing": 1}]
    assert seq.notes["interpolated_frame_ids"] == [missing_id]
    assert len(seq.frames) == seq.notes["frame_ids_last"] - first + 1
    k = missing_id - first
    np.testing.assert_allclose(seq.frames[k], 0.5 * (seq.frames[k - 1] + seq.frames[k + 1]), rtol=1e-6)
    segment = trees / "multiface" / item.paths[0]
    np.testing.assert_array_equal(seq.frames[k + 1], read_bin(segment / f"{missing_id + 1:06d}.bin", 400).reshape(-1))
    np.testing.assert_allclose(seq.timestamps, np.arange(len(seq.frames)) / 30.0)
    assert seq.audio_source_rate == 48000 and abs(len(seq.audio) - 16000 * len(seq.frames) / 30) <= 2
    assert seq.labels == {"sentence": "SEN_alfalfa_is_healthy_for_you", "sentence_index": 1}

    assert np.flatnonzero(~seq.valid).tolist() == [k]
    with pytest.raises(FormatError, match="1 frame.s. missing inside the sequence"):  # never compacted against the audio
        get_reader("multiface")(trees / "multiface", vertices=400, fill_gaps=False).load(item)


def test_multiface_obj_fallback_and_template_fallback(trees, tmp_path):
    root = copy_tree(trees, "multiface", tmp_path)
    reader = get_reader("multiface")(root, vertices=400)
    item = reader.items()[0]
    expected = reader.load(item).frames
    for path in (root / item.paths[0]).glob("*.bin"):
        path.unlink()
    seq = reader.load(item)
    assert seq.notes["mesh_files"] == "obj"
    np.testing.assert_allclose(seq.frames, expected, atol=1e-5)
    shutil.rmtree(root / item.paths[0].split("/")[0] / "tracked_mesh" / "E001_Neutral_Eyes_Open")
    desc = get_reader("multiface")(root, vertices=400).describe()
    assert desc.extra["template_sources"][item.subject]["kind"] == "first_sentence_frame"


def test_multiface_bad_bin_and_missing_audio(trees, tmp_path):
    root = copy_tree(trees, "multiface", tmp_path)
    reader = get_reader("multiface")(root, vertices=400)
    item = reader.items()[1]
    victim = sorted((root / item.paths[0]).glob("*.bin"))[3]
    victim.write_bytes(victim.read_bytes()[:-12])
    with pytest.raises(FormatError) as err:
        reader.load(item)
    assert victim.name in one_line(err) and "4788 bytes, expected 4800" in str(err.value)
    other = reader.items()[2]
    (root / other.paths[1]).unlink()
    with pytest.raises(FormatError, match=Path(other.paths[1]).name):
        reader.load(other)


def test_multiface_meshtalk_topology(trees):
    assets = trees / "multiface" / "meshtalk_assets"
    truth = np.array([int(t) for t in (assets / "ignored_vertices.txt").read_text().split(", ")])
    raw = get_reader("multiface")(trees / "multiface", vertices=400)
    raw_seq = raw.load(raw.items()[0])
    for option in ({"meshtalk_template": assets / "face_template.obj"}, {"meshtalk_indices": assets / "ignored_vertices.txt"}):
        reader = get_reader("multiface")(trees / "multiface", vertices=400, topology="meshtalk_6172", **option)
        desc = reader.describe()
        kept = np.setdiff1d(np.arange(400), truth)
        assert desc.n_vertices == len(kept) and desc.topology_id == f"meshtalk_{len(kept)}"
        assert desc.extra["meshtalk_ignored_ids"] == truth.tolist()
        assert desc.faces is not None and desc.faces.max() < len(kept)
        seq = pickle.loads(pickle.dumps(reader)).load(reader.items()[0])
        np.testing.assert_array_equal(seq.frames, raw_seq.frames.reshape(-1, 400, 3)[:, kept].reshape(len(seq.frames), -1))
    with pytest.raises(FormatError, match="meshtalk_indices or meshtalk_template"):
        get_reader("multiface")(trees / "multiface", vertices=400, topology="meshtalk_6172")


def test_ordered_subset_match_on_the_real_meshtalk_template():
    template, _ = read_mesh(shared("topology", "face_template.obj"))
    rng = np.random.default_rng(1)
    ignored = np.sort(rng.choice(7306, 1134, replace=False))
    kept = np.setdiff1d(np.arange(7306), ignored)
    raw = np.zeros((7306, 3))
    raw[kept] = template + rng.normal(0, 0.05, template.shape)  # a re-measured copy, in mm
    raw[ignored] = template[rng.integers(0, 6172, len(ignored))] + rng.normal(0, 3.0, (len(ignored), 3))
    angle = 0.1
    rotation = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    found, residual = match_ordered_subset(template, raw @ rotation.T + [5.0, -3.0, 2.0])
    np.testing.assert_array_equal(found, kept)
    assert residual < 0.2


# ---------------------------------------------------------------------------------------- meshseq


def test_meshseq_reader(trees):
    reader = get_reader("meshseq")(trees / "meshseq")
    items = reader.items()
    assert [i.name for i in items] == [f"speaker0{s}_take0{t}" for s in (1, 2) for t in (1, 2)]
    assert items[1].paths[1] == "speaker01_take02/audio.wav" and items[0].paths[1] == "speaker01_take01.wav"
    desc = reader.describe()
    assert desc.fps == 30.0 and desc.topology_id == f"meshseq_{V}" and desc.extra["template_files"]["speaker02"] == "templates/speaker02.obj"
    for item in items[:2]:  # OBJ frames, then PLY frames
        seq = reader.load(item)
        folder = trees / "meshseq" / item.name
        files = sorted(folder.glob("*.obj")) or sorted(folder.glob("*.ply"))
        assert seq.frames.shape == (len(files), 3 * V)
        last = folder / f"{len(files)}{files[0].suffix}"  # "10.obj" sorts before "2.obj" by name
        np.testing.assert_allclose(seq.frames[-1], read_mesh(last)[0].reshape(-1), atol=1e-6)
        np.testing.assert_allclose(seq.frames[9], read_mesh(folder / f"10{files[0].suffix}")[0].reshape(-1), atol=1e-6)
        assert seq.audio_source_rate == 24000 and abs(len(seq.audio) / 16000 - len(files) / 30) < 0.1
    custom = get_reader("meshseq")(trees / "meshseq", subject_pattern=r"^speaker(?P<subject>\d+)", fps=25.0, units="m")
    assert {i.subject for i in custom.items()} == {"01", "02"}


def test_meshseq_bad_inputs(trees, tmp_path):
    root = copy_tree(trees, "meshseq", tmp_path)
    reader = get_reader("meshseq")(root)
    items = reader.items()
    write_obj(root / items[0].name / "3.obj", np.zeros((V - 1, 3)))
    with pytest.raises(FormatError) as err:
        reader.load(items[0])
    assert "3.obj" in one_line(err) and f"{V - 1} vertices" in str(err.value)
    (root / f"{items[2].name}.wav").unlink()
    with pytest.raises(FormatError, match=f"{items[2].name}.wav"):
        reader.load(items[2])
    (root / items[3].name / "frame.obj").write_text("v 0 0 0\n")
    with pytest.raises(FormatError, match="no frame number"):
        reader.load(items[3])


# --------------------------------------------------------------------------- real topology files


def test_real_topology_files():
    for name, n_vertices, n_faces in (("BIWI.ply", 23370, 46068), ("FLAME_sample.ply", 5023, 9976), ("face_template.obj", 6172, 12294)):
        vertices, faces = read_mesh(shared("topology", name))
        assert vertices.shape == (n_vertices, 3) and faces.shape == (n_faces, 3)
        assert faces.min() == 0 and faces.max() == n_vertices - 1
    first = next(line for line in shared("topology", "face_template.obj").read_text().splitlines() if line.startswith("v "))
    np.testing.assert_allclose(read_mesh(shared("topology", "face_template.obj"))[0][0], [float(t) for t in first.split()[1:]], rtol=1e-6)
