"""HDF5 mesh sequences: `ingest meshseq` reads <sequence>.h5 as it reads folders of OBJ frames."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from fdtools.errors import FormatError

h5py = pytest.importorskip("h5py")
from fdtools.formats.h5seq import read_h5_sequence, write_h5_sequence  # noqa: E402


@pytest.fixture(scope="module")
def obj_tree(tmp_path_factory):
    from fdtools.synth import get_synth

    root = tmp_path_factory.mktemp("meshseq") / "src"
    write, _ = get_synth("meshseq")
    write(root, subjects=2, sentences=1, seconds=1.0, vertices=120, seed=0)
    return root


def _as_h5_tree(obj_root, out, fps):
    from fdtools.formats.meshseq import MeshSequenceReader

    reader = MeshSequenceReader(obj_root, fps=fps)
    shutil.copytree(obj_root / "templates", out / "templates") if (obj_root / "templates").is_dir() else None
    shutil.copy(obj_root / "template.obj", out / "template.obj")
    for item in reader.items():
        seq = reader.load(item)
        write_h5_sequence(out / f"{item.name}.h5", seq.frames.reshape(len(seq.frames), -1, 3), fps)
        shutil.copy(obj_root / item.paths[1], out / f"{item.name}.wav")
    return out


def test_h5_round_trip_and_ingest_matches_obj_frames(obj_tree, tmp_path):
    from fdtools.ingest import ingest
    from fdtools.store import open_store

    h5_root = _as_h5_tree(obj_tree, tmp_path / "h5", fps=30.0)
    first = sorted(h5_root.glob("*.h5"))[0]
    vertices, attrs = read_h5_sequence(first)
    assert vertices.ndim == 3 and vertices.shape[1:] == (120, 3) and attrs["fps"] == 30.0
    ingest("meshseq", obj_tree, tmp_path / "obj.zarr", options={"fps": 30.0})
    ingest("meshseq", h5_root, tmp_path / "h5.zarr", options={"fps": 30.0})
    a, b = open_store(tmp_path / "obj.zarr")["meshseq"], open_store(tmp_path / "h5.zarr")["meshseq"]
    assert a.sequences == b.sequences and len(a.sequences) == 2
    for name in a.sequences:
        np.testing.assert_array_equal(a.sequence(name).frames, b.sequence(name).frames)
        np.testing.assert_array_equal(a.sequence(name).audio, b.sequence(name).audio)


def test_bad_h5_files_are_named(obj_tree, tmp_path):
    from fdtools.ingest import ingest

    h5_root = _as_h5_tree(obj_tree, tmp_path / "h5", fps=30.0)
    with pytest.raises(FormatError, match=r"\.h5.*says 30 fps"):
        ingest("meshseq", h5_root, tmp_path / "a.zarr", options={"fps": 25.0})
    victim = sorted(h5_root.glob("*.h5"))[0]
    with h5py.File(victim, "w") as handle:
        handle.create_dataset("verts", data=np.zeros((2, 120, 3), np.float32))
    with pytest.raises(FormatError, match=victim.name):
        read_h5_sequence(victim)
    victim.write_bytes(b"not hdf5")
    with pytest.raises(FormatError, match="not a readable HDF5"):
        read_h5_sequence(victim)
    assert not (tmp_path / "a.zarr").exists()
