"""VOCASET "Training Data" release (voca.is.tue.mpg.de), formats.md §2.

Files in the root::

    data_verts.npy          (N_total, 5023, 3) every frame of every sequence, memory-mapped here
    subj_seq_to_idx.pkl     {subject: {sentence: {frame_idx: global_idx}}}
    raw_audio_fixed.pkl     {subject: {sentence: {"audio": 1-D array, "sample_rate": int}}}
    templates.pkl           {subject: (5023, 3)} neutral templates, metres
    templates/FLAME_sample.ply   (optional) FLAME topology, 9976 triangles

The pickles are Python-2-era and are read through :func:`fdtools.formats.safe_pickle.safe_load`
(``encoding="latin1"``, numpy and builtins only). The native 60 fps is kept (decimating to 30 is a
separate, recorded step). The audio rate is read from each pickle entry. Sequences present in the
audio pickle but missing from ``subj_seq_to_idx.pkl`` are skipped and listed in
``describe().extra["skipped"]``, as voca does ("sequence data missing").
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import resample, to_float_pcm
from fdtools.errors import FormatError, SourceNotFoundError
from fdtools.formats.base import DatasetDescription, FormatOption, FormatReader, SourceItem, SourceSequence, check_finite
from fdtools.formats.common import open_npy, vertices_option
from fdtools.formats.meshes import read_mesh
from fdtools.formats.safe_pickle import safe_load

FLAME_VERTICES = 5023
VOCASET_FPS = 60.0
VOCASET_SENTENCES = 40  # sentence01..sentence40 per subject
# The 12 subjects in the voca/FaceFormer split order: 8 train, 2 val, 2 test (formats.md §2.2;
# TimoBolkart/voca config_parser.py, FaceFormer main.py defaults, CodeTalker config/vocaset/stage2.yaml).
VOCASET_SUBJECTS: tuple[str, ...] = (
    "FaceTalk_170728_03272_TA",
    "FaceTalk_170904_00128_TA",
    "FaceTalk_170725_00137_TA",
    "FaceTalk_170915_00223_TA",
    "FaceTalk_170811_03274_TA",
    "FaceTalk_170913_03279_TA",
    "FaceTalk_170904_03276_TA",
    "FaceTalk_170912_03278_TA",
    "FaceTalk_170811_03275_TA",
    "FaceTalk_170908_03277_TA",
    "FaceTalk_170809_00138_TA",
    "FaceTalk_170731_00024_TA",
)
FILES = ("data_verts.npy", "subj_seq_to_idx.pkl", "raw_audio_fixed.pkl", "templates.pkl")


@lru_cache(maxsize=4)
def _cached_pickle(path: str, mtime_ns: int) -> Any:
    # Each worker unpickles the audio/index pickles once and reuses them for all its sequences.
    return safe_load(path)


def _load_pickle(path: Path) -> Any:
    if not path.is_file():
        raise SourceNotFoundError(f"{path}: VOCASET file not found")
    return _cached_pickle(str(path), path.stat().st_mtime_ns)


class VocasetReader(FormatReader):
    """Reader for the VOCASET training-data release (one big vertex array plus pickles)."""

    name = "vocaset"
    kind = "vertex"
    description = "VOCASET: data_verts.npy + subj_seq_to_idx.pkl + raw_audio_fixed.pkl + templates.pkl (FLAME, 60 fps, metres)"
    options = (
        vertices_option(FLAME_VERTICES, "FLAME"),
        FormatOption("flame_ply", Path, None, "FLAME_sample.ply giving the triangles (default: searched in the tree)"),
    )

    def __init__(self, root: str | Path, **options: Any) -> None:
        super().__init__(root, **options)
        missing = [f for f in FILES if not (self.root / f).is_file()]
        if missing:
            raise SourceNotFoundError(f"{self.root}: not a VOCASET tree (missing {', '.join(missing)})")
        self._n_vertices = int(self.opts["vertices"])

    @classmethod
    def detect(cls, root: Path) -> bool:
        return all((Path(root) / f).is_file() for f in FILES)

    # ------------------------------------------------------------------ helpers

    def _index(self) -> dict:
        path = self.root / "subj_seq_to_idx.pkl"
        index = _load_pickle(path)
        if not isinstance(index, dict) or not all(isinstance(v, dict) for v in index.values()):
            raise FormatError(path, "expected {subject: {sentence: {frame_idx: global_idx}}}")
        return index

    def _audio(self) -> dict:
        path = self.root / "raw_audio_fixed.pkl"
        audio = _load_pickle(path)
        if not isinstance(audio, dict) or not all(isinstance(v, dict) for v in audio.values()):
            raise FormatError(path, "expected {subject: {sentence: {'audio': array, 'sample_rate': int}}}")
        return audio

    def _verts(self) -> np.ndarray:
        path = self.root / "data_verts.npy"
        verts = open_npy(path)
        if verts.ndim != 3 or verts.shape[1:] != (self._n_vertices, 3):
            raise FormatError(path, f"expected shape (N, {self._n_vertices}, 3), got {tuple(verts.shape)}")
        return verts

    def _faces(self) -> tuple[np.ndarray | None, str | None]:
        option = self.opts["flame_ply"]
        candidates = [Path(option)] if option else [
            self.root / "templates" / "FLAME_sample.ply",
            self.root / "template" / "FLAME_sample.ply",
            self.root / "FLAME_sample.ply",
        ]
        for candidate in candidates:
            if candidate.is_file():
                vertices, faces = read_mesh(candidate, need_faces=True)
                if len(vertices) != self._n_vertices:
                    raise FormatError(candidate, f"topology has {len(vertices)} vertices, expected {self._n_vertices}")
                try:
                    where = candidate.resolve().relative_to(self.root.resolve()).as_posix()
                except ValueError:
                    where = str(candidate)
                return faces, where
        if option:
            raise SourceNotFoundError(f"{option}: FLAME_sample.ply not found")
        return None, None

    # --------------------------------------------------------------- interface

    def describe(self) -> DatasetDescription:
        verts = self._verts()
        pkl = self.root / "templates.pkl"
        raw_templates = _load_pickle(pkl)
        if not isinstance(raw_templates, dict):
            raise FormatError(pkl, f"expected a dict of subject -> (V, 3) array, got {type(raw_templates).__name__}")
        subjects = sorted({item.subject for item in self.items()})
        templates = {}
        for subject in subjects:
            if subject not in raw_templates:
                raise FormatError(pkl, f"no template for subject {subject!r}")
            array = np.asarray(raw_templates[subject], dtype=np.float32)
            if array.shape != (self._n_vertices, 3):
                raise FormatError(pkl, f"template of {subject} has shape {array.shape}, expected ({self._n_vertices}, 3)")
            check_finite(pkl, array, f"template values of {subject}")
            templates[subject] = array
        faces, faces_from = self._faces()
        return DatasetDescription(
            kind="vertex",
            fps=VOCASET_FPS,
            units="m",
            source_format=self.name,
            coordinates="FLAME frame: y up, z towards the viewer",
            n_vertices=self._n_vertices,
            faces=faces,
            topology_id=f"flame_{self._n_vertices}",
            templates=templates,
            extra={
                "skipped": self._skipped(),
                "faces_from": faces_from,
                "total_frames": int(verts.shape[0]),
                "data_verts_dtype": str(verts.dtype),
            },
        )

    def _skipped(self) -> list[dict[str, str]]:
        index, audio = self._index(), self._audio()
        skipped = []
        for subject in sorted(audio):
            for sentence in sorted(audio[subject]):
                if sentence not in index.get(subject, {}):
                    skipped.append({"name": f"{subject}_{sentence}", "reason": "sequence data missing from subj_seq_to_idx.pkl"})
        return skipped

    def items(self) -> list[SourceItem]:
        index = self._index()
        items = []
        for subject in sorted(index):
            for sentence in sorted(index[subject]):
                items.append(
                    SourceItem(
                        name=f"{subject}_{sentence}",
                        subject=str(subject),
                        paths=("data_verts.npy", "raw_audio_fixed.pkl"),
                        info=(("sentence", str(sentence)),),
                    )
                )
        return items

    def load(self, item: SourceItem) -> SourceSequence:
        sentence = item.hint("sentence")
        index_path = self.root / "subj_seq_to_idx.pkl"
        frame_map = self._index().get(item.subject, {}).get(sentence)
        if not isinstance(frame_map, dict) or not frame_map:
            raise FormatError(index_path, f"no frame indices for {item.name}")
        try:
            pairs = sorted((int(k), int(v)) for k, v in frame_map.items())
        except (TypeError, ValueError):
            raise FormatError(index_path, f"non-integer frame index for {item.name}") from None
        local = np.array([p[0] for p in pairs])
        global_idx = np.array([p[1] for p in pairs])
        verts = self._verts()
        if local[0] < 0 or global_idx.min() < 0 or global_idx.max() >= len(verts):
            raise FormatError(index_path, f"{item.name}: global frame index outside 0..{len(verts) - 1}")
        # voca: the frame count is max key + 1; frames missing in between are reported, not invented.
        notes: dict[str, Any] = {"global_frame_first": int(global_idx[0])}
        missing = sorted(set(range(int(local[-1]) + 1)) - set(local.tolist()))
        if missing:
            notes["missing_frame_ids"] = missing
        frames = np.asarray(verts[global_idx], dtype=np.float32)
        check_finite(self.root / "data_verts.npy", frames, f"vertex coordinates of {item.name}")

        audio_path = self.root / "raw_audio_fixed.pkl"
        entry = self._audio().get(item.subject, {}).get(sentence)
        if not isinstance(entry, dict) or "audio" not in entry or "sample_rate" not in entry:
            raise FormatError(audio_path, f"no audio entry with 'audio' and 'sample_rate' for {item.name}")
        samples = np.asarray(entry["audio"])
        if samples.dtype.kind not in "iuf":
            raise FormatError(audio_path, f"audio of {item.name} has dtype {samples.dtype}, expected integer or float PCM")
        if samples.ndim == 2:  # (n, channels)
            samples = to_float_pcm(samples).mean(axis=1)
        if samples.ndim != 1 or samples.size == 0:
            raise FormatError(audio_path, f"audio of {item.name} is not a non-empty 1-D array (shape {samples.shape})")
        raw_rate = entry["sample_rate"]
        if isinstance(raw_rate, (bool, np.bool_)) or not isinstance(raw_rate, (int, np.integer, float, np.floating)) or not np.isfinite(raw_rate) or float(raw_rate) != int(raw_rate):
            raise FormatError(audio_path, f"audio of {item.name} has sample rate {raw_rate!r} ({type(raw_rate).__name__}), expected an integer")
        rate = int(raw_rate)
        if rate <= 0:
            raise FormatError(audio_path, f"audio of {item.name} has sample rate {rate}")
        pcm = to_float_pcm(samples)
        check_finite(audio_path, pcm, f"audio samples of {item.name}")
        digest = hashlib.sha256(np.ascontiguousarray(frames).tobytes())
        digest.update(np.ascontiguousarray(samples).tobytes())
        notes["audio_dtype"] = str(samples.dtype)
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=frames.reshape(len(frames), -1),
            fps=VOCASET_FPS,
            source_file="data_verts.npy",
            # The release is one file for all sequences: hash this sequence's frame and audio bytes.
            source_sha256=digest.hexdigest(),
            sentence=sentence,
            audio=resample(pcm, rate),
            audio_source_rate=rate,
            audio_file="raw_audio_fixed.pkl",
            labels={"sentence_index": _sentence_index(sentence)},
            notes=notes,
        )


def _sentence_index(sentence: str) -> int | None:
    digits = "".join(ch for ch in sentence[-2:] if ch.isdigit())
    return int(digits) if digits else None


__all__ = ["FLAME_VERTICES", "VOCASET_FPS", "VOCASET_SENTENCES", "VOCASET_SUBJECTS", "VocasetReader"]
