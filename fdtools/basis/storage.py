"""A blendshape basis as a store dataset, so a rig dataset can name the basis it was solved on.

The basis is a vertex dataset of one sequence, ``shapes``, whose frame ``s`` is the mesh of shape
``s`` at weight 1 (neutral + delta), at 1 fps: ``view`` and ``render`` show it shape by shape. The
subject ``basis`` has the neutral as its template; faces and regions are the basis's. The dataset's
``extra.blendshape_basis`` holds the shape names, units and source; that key is what marks a basis.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.basis.model import BlendshapeBasis
from fdtools.errors import ConfigError, FormatError

BASIS_KEY = "blendshape_basis"
BASIS_SEQUENCE = "shapes"
BASIS_SUBJECT = "basis"


def basis_digest(basis: BlendshapeBasis) -> str:
    """sha256 over names, neutral, deltas and faces: identifies a basis wherever it was read from."""
    h = hashlib.sha256()
    h.update("\n".join(basis.names).encode())
    for array in (basis.neutral, basis.deltas, basis.faces if basis.faces is not None else np.zeros(0)):
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()


def basis_reference(basis: BlendshapeBasis) -> dict[str, Any]:
    """What a rig or mesh dataset records about the basis it came from."""
    return {"source": basis.source, "sha256": basis_digest(basis), "shapes": list(basis.names), "n_vertices": basis.n_vertices,
            "units": basis.units}


def write_basis_dataset(basis: BlendshapeBasis, store: str | Path, name: str = "basis", *, overwrite: bool = False) -> Path:
    """Write ``basis`` as dataset ``name`` of ``store`` (atomic, through the store writer)."""
    from fdtools.formats.base import DatasetDescription, RegionSet, SourceSequence
    from fdtools.store.writer import DatasetWriter

    desc = DatasetDescription(
        kind="vertex", fps=1.0, units=basis.units, source_format="blendshape-basis",
        coordinates="as the basis source", n_vertices=basis.n_vertices, faces=basis.faces,
        templates={BASIS_SUBJECT: basis.neutral}, regions={k: RegionSet(np.asarray(v, np.int64), source="basis") for k, v in basis.regions.items()},
        extra={BASIS_KEY: basis_reference(basis)},
    )
    frames = (basis.neutral[None] + basis.deltas).reshape(basis.n_shapes, -1)
    with DatasetWriter(store, name, desc, provenance={"source_root": basis.source}, overwrite=overwrite) as writer:
        writer.add(SourceSequence(name=BASIS_SEQUENCE, subject=BASIS_SUBJECT, frames=frames, fps=1.0, source_file=Path(basis.source).name,
                                  source_sha256=basis_digest(basis), notes={"frame_names": list(basis.names)}))
    return Path(store)


def is_store_path(path: Path) -> bool:
    """A store folder, or ``STORE/DATASET`` inside one."""
    return (path / "zarr.json").is_file()


def _is_store_root(path: Path) -> bool:
    from fdtools.store.reader import open_store

    try:
        open_store(path)
    except Exception:  # anything not a readable fdtools store root
        return False
    return True


def basis_in_store(path: str | Path) -> BlendshapeBasis:
    """The basis dataset at ``STORE/DATASET``, or the one basis dataset of ``STORE``."""
    from fdtools.store.reader import open_store

    path = Path(path)
    if _is_store_root(path):
        store = open_store(path)
        names = [ds.name for ds in store if BASIS_KEY in ds.attrs.get("extra", {})]
        if len(names) != 1:
            raise ConfigError(f"{path}: {len(names)} basis datasets ({', '.join(names) or 'none'}); name one as STORE/DATASET")
        ds = store[names[0]]
    else:
        store = open_store(path.parent)
        ds = store[path.name]
    info = ds.attrs.get("extra", {}).get(BASIS_KEY)
    where = f"{store.path}/{ds.name}"
    if ds.kind != "vertex" or not isinstance(info, dict) or BASIS_SEQUENCE not in ds.sequences:
        raise FormatError(where, "not a blendshape basis dataset (no extra.blendshape_basis)")
    neutral = ds.templates.get(BASIS_SUBJECT)
    shapes = ds.sequence(BASIS_SEQUENCE).frames.reshape(-1, ds.n_vertices, 3)
    names = tuple(info.get("shapes", []))
    if neutral is None or len(names) != len(shapes):
        raise FormatError(where, f"{len(names)} shape names for {len(shapes)} stored shapes")
    return BlendshapeBasis(neutral, names, shapes - neutral, ds.faces, ds.units, dict(ds.regions), where)
