"""Vertex data as files: OBJ / PLY sequences (re-ingestible with ``fdtools ingest meshseq``) and npy.

OBJ / PLY: ``<seq>/frame_000000.obj`` ... one mesh per frame with the dataset's faces, the audio as
``<seq>.wav`` beside the folder, and each subject's template as ``templates/<subject>.obj|ply`` -
exactly the ``meshseq`` layout (give ``--fps`` when ingesting; the fps is also in
``<seq>/fps.txt`` and the export manifest). npy: ``<seq>.npy`` holding (T, V, 3) vertices, or
(T, C) channels for rig data, with ``<seq>.json`` beside it (fps, kind, shape, channel names).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.export.common import ExportInfo, atomic_file, atomic_folder, file_stem, require_kind, vertex_frames, write_audio_beside
from fdtools.formats.meshes import write_obj, write_ply


def _mesh_sequence(seq: Any, info: ExportInfo, out_dir: Path, suffix: str) -> list[Path]:
    require_kind(info, "vertex", suffix)
    if suffix == "ply" and info.faces is None:
        from fdtools.errors import ConfigError

        raise ConfigError(f"{info.store}/{info.dataset}: PLY export needs the dataset's faces")
    stem = file_stem(seq.name)
    frames = vertex_frames(seq)
    folder = out_dir / stem
    with atomic_folder(folder) as tmp:
        for k, vertices in enumerate(frames):
            target = tmp / f"frame_{k:06d}.{suffix}"
            if suffix == "obj":
                write_obj(target, vertices, info.faces)
            else:
                write_ply(target, vertices, info.faces)
        (tmp / "fps.txt").write_text(f"{seq.fps:g}\n")
    files = [folder]
    if seq.template is not None:
        template = out_dir / "templates" / f"{seq.subject}.{suffix}"
        if not template.exists():
            with atomic_file(template) as tmp_t:
                (write_obj if suffix == "obj" else write_ply)(tmp_t, seq.template, info.faces)
        files.append(template)
    audio = write_audio_beside(seq, out_dir / f"{stem}.wav")
    return files + ([audio] if audio else [])


def export_obj(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    return _mesh_sequence(seq, info, out_dir, "obj")


def export_ply(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    return _mesh_sequence(seq, info, out_dir, "ply")


def export_npy(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    stem = file_stem(seq.name)
    data = vertex_frames(seq) if info.kind == "vertex" else seq.frames
    path = out_dir / f"{stem}.npy"
    with atomic_file(path) as tmp:
        with open(tmp, "wb") as fh:
            np.save(fh, np.ascontiguousarray(data, np.float32), allow_pickle=False)
    meta = {"sequence": seq.name, "subject": seq.subject, "kind": info.kind, "fps": float(seq.fps), "shape": list(data.shape),
            "dtype": "float32", "channel_names": list(info.channel_names) if info.channel_names else None,
            "store": info.store, "dataset": info.dataset}
    side = out_dir / f"{stem}.json"
    with atomic_file(side) as tmp:
        tmp.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    audio = write_audio_beside(seq, out_dir / f"{stem}.wav")
    return [path, side] + ([audio] if audio else [])
