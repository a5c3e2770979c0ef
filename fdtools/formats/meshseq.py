"""Generic per-frame mesh sequences ("my own dataset").

Layout::

    <root>/template.obj|ply                 one template for every subject, and/or
    <root>/templates/<subject>.obj|ply      one per subject (preferred when present)
    <root>/<sequence>/<frame>.obj|ply       one mesh per frame; frames sorted by the number in the stem
    <root>/<sequence>.h5                    or a whole sequence in one HDF5 file (see formats/h5seq.py)
    <root>/<sequence>.wav  or  <root>/<sequence>/audio.wav

The subject is taken from the sequence name with ``subject_pattern`` (a regex whose first group,
or group ``subject``, is the subject; default: everything before the last ``_``; a name that does
not match is its own subject). Every frame must have the template's vertex count. fps and units
are options because plain mesh files do not carry them.

What ``fdtools export --format obj|ply`` writes reads back with no option: its manifest
(``fdtools-export.json``) names each sequence folder's sequence (``test@F1``, written as folder
``test_F1``), subject and fps, which then stand unless ``--subject-pattern`` / ``--fps`` are given;
without a manifest, a sequence folder's ``fps.txt`` (also written by the export) gives its fps, else
30 fps.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import ConfigError, FormatError, SourceNotFoundError
from fdtools.formats.base import DatasetDescription, FormatOption, FormatReader, SourceItem, SourceSequence, check_finite, sha256_files
from fdtools.records import file_stem
from fdtools.formats.common import complete_numbered_frames, fill_gaps_option, frame_number_notes, load_sequence_audio
from fdtools.formats.h5seq import H5_SUFFIXES, read_h5_sequence
from fdtools.formats.meshes import MESH_SUFFIXES, read_mesh

DEFAULT_SUBJECT_PATTERN = r"^(.+)_[^_]+$"
DEFAULT_FPS = 30.0
EXPORT_MANIFEST = "fdtools-export.json"  # fdtools.export.MANIFEST (not imported: readers stay free of the exporters)
MAX_MANIFEST_BYTES = 16 * 1024 * 1024
_NUMBER_RE = re.compile(r"(\d+)(?!.*\d)")  # the last run of digits in the stem
_RESERVED = {"templates", "regions"}


def frame_files(folder: Path) -> list[tuple[int, Path]]:
    """(frame number, path) of the mesh files in ``folder``, sorted numerically.

    Raises FormatError when a mesh file's stem has no number or two files share a number.
    """
    numbered: dict[int, Path] = {}
    for path in folder.iterdir():
        if not path.is_file() or path.suffix.lower() not in MESH_SUFFIXES:
            continue
        match = _NUMBER_RE.search(path.stem)
        if not match:
            raise FormatError(path, "frame file name has no frame number")
        number = int(match.group(1))
        if number in numbered:
            raise FormatError(path, f"frame number {number} also used by {numbered[number].name}")
        numbered[number] = path
    return sorted(numbered.items())


class MeshSequenceReader(FormatReader):
    """Reader for folders of per-frame OBJ/PLY meshes with a wav per sequence."""

    name = "meshseq"
    kind = "vertex"
    description = "generic mesh sequences: <root>/<sequence>/<frame>.obj|ply + <sequence>.wav + template.obj|ply"
    options = (
        FormatOption("fps", float, None, "frame rate of the mesh sequences; default: an fdtools export's own (its manifest or fps.txt), else 30",
                     bounds=(1.0, 1000.0)),
        FormatOption(
            "subject_pattern",
            str,
            None,
            "regex whose first group (or group 'subject') is the subject in a sequence name; "
            "default: an fdtools export's own subjects, else everything before the last '_'",
        ),
        FormatOption("units", str, "unknown", "units of the vertex coordinates (m, mm, ...)"),
        FormatOption("topology_id", str, "", "name of the mesh topology (default meshseq_<V>)"),
        fill_gaps_option(),
    )

    def __init__(self, root: str | Path, **options: Any) -> None:
        super().__init__(root, **options)
        if not self.root.is_dir():
            raise SourceNotFoundError(f"{self.root}: mesh-sequence root not found")
        pattern = self.opts["subject_pattern"]
        try:
            self._pattern = re.compile(pattern if pattern is not None else DEFAULT_SUBJECT_PATTERN)
        except re.error as err:
            raise ConfigError(f"subject_pattern {pattern!r} is not a valid regex ({err})") from err
        if self.opts["fps"] is not None and not (math.isfinite(float(self.opts["fps"])) and float(self.opts["fps"]) > 0):
            raise ConfigError(f"--fps must be a positive number of frames per second, got {self.opts['fps']}")
        self._exported = read_export_manifest(self.root)

    def _fps(self, folder: str | None = None) -> float:
        """--fps, else the export's rate for ``folder`` (manifest, then its fps.txt), else the first sequence's, else 30."""
        if self.opts["fps"] is not None:
            return float(self.opts["fps"])
        folders = [folder] if folder is not None else sorted(self._exported) + [p.name for p in sorted(self.root.iterdir()) if p.is_dir()]
        for name in folders:
            if name in self._exported and self._exported[name]["fps"] is not None:
                return self._exported[name]["fps"]
            fps_file = self.root / name / "fps.txt"
            if fps_file.is_file():
                return _read_fps_file(fps_file)
        return DEFAULT_FPS

    @classmethod
    def detect(cls, root: Path) -> bool:
        root = Path(root)
        has_template = any((root / f"template{s}").is_file() for s in MESH_SUFFIXES) or (root / "templates").is_dir()
        return has_template and any((p.is_dir() and p.name not in _RESERVED) or p.suffix.lower() in H5_SUFFIXES for p in root.iterdir())

    def subject_of(self, sequence: str, folder: str | None = None) -> str:
        if self.opts["subject_pattern"] is None and folder in self._exported:
            return self._exported[folder]["subject"]
        match = self._pattern.search(sequence)
        if not match:
            return sequence
        if "subject" in match.groupdict():
            return match.group("subject")
        return match.group(1) if match.groups() else match.group(0)

    def _template_path(self, subject: str) -> Path:
        for suffix in MESH_SUFFIXES:
            candidate = self.root / "templates" / f"{subject}{suffix}"
            if candidate.is_file():
                return candidate
        for suffix in MESH_SUFFIXES:
            candidate = self.root / f"template{suffix}"
            if candidate.is_file():
                return candidate
        raise FormatError(
            self.root / "templates" / f"{subject}.obj",
            f"no template for subject {subject!r} (nor a shared template.obj/.ply)",
        )

    def items(self) -> list[SourceItem]:
        items = []
        for folder in sorted(self.root.iterdir()):
            if not folder.is_dir() or folder.name in _RESERVED or folder.name.startswith("."):
                continue
            if not any(p.suffix.lower() in MESH_SUFFIXES for p in folder.iterdir()):
                continue
            audio = folder / "audio.wav" if (folder / "audio.wav").is_file() else self.root / f"{folder.name}.wav"
            exported = self._exported.get(folder.name)
            name = exported["sequence"] if exported else folder.name
            items.append(
                SourceItem(
                    name=name,
                    subject=self.subject_of(name, folder.name),
                    paths=(folder.relative_to(self.root).as_posix(), audio.relative_to(self.root).as_posix()),
                )
            )
        names = [item.name for item in items]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise FormatError(self.root / EXPORT_MANIFEST, f"sequence name(s) {', '.join(repeated[:5])} given to several folders")
        taken = set(names)
        for path in sorted(p for p in self.root.iterdir() if p.is_file() and p.suffix.lower() in H5_SUFFIXES):
            if path.stem in taken:
                raise FormatError(path, f"sequence {path.stem!r} is also a folder of frames; keep one of them")
            items.append(SourceItem(name=path.stem, subject=self.subject_of(path.stem), paths=(path.name, f"{path.stem}.wav")))
        return sorted(items, key=lambda item: item.name)

    def describe(self) -> DatasetDescription:
        subjects = sorted({item.subject for item in self.items()})
        if not subjects:
            raise SourceNotFoundError(f"{self.root}: no sequence folders with .obj/.ply frames (nor .h5 sequences)")
        templates: dict[str, np.ndarray] = {}
        template_files: dict[str, str] = {}
        faces = None
        n_vertices = None
        for subject in subjects:
            path = self._template_path(subject)
            vertices, subject_faces = read_mesh(path)
            check_finite(path, vertices, "template coordinates")
            if n_vertices is None:
                n_vertices = len(vertices)
            elif len(vertices) != n_vertices:
                raise FormatError(path, f"template has {len(vertices)} vertices, other templates have {n_vertices}")
            if faces is None:
                faces = subject_faces
            templates[subject] = vertices
            template_files[subject] = path.relative_to(self.root).as_posix()
        assert n_vertices is not None
        return DatasetDescription(
            kind="vertex",
            fps=self._fps(),
            units=str(self.opts["units"]),
            coordinates="as in the source meshes",
            source_format=self.name,
            n_vertices=n_vertices,
            faces=faces,
            topology_id=self.opts["topology_id"] or f"meshseq_{n_vertices}",
            templates=templates,
            extra={"template_files": template_files,
                   "subject_pattern": self.opts["subject_pattern"] or ("from the export manifest" if self._exported else DEFAULT_SUBJECT_PATTERN)},
        )

    def load(self, item: SourceItem) -> SourceSequence:
        if Path(item.paths[0]).suffix.lower() in H5_SUFFIXES:
            return self._load_h5(item)
        folder = self.root / item.paths[0]
        template_path = self._template_path(item.subject)
        n_vertices = len(read_mesh(template_path)[0])
        numbered = frame_files(folder)
        if not numbered:
            raise FormatError(folder, "sequence folder holds no .obj/.ply frames")
        frames = np.empty((len(numbered), n_vertices, 3), dtype=np.float32)
        for k, (_, path) in enumerate(numbered):
            vertices, _ = read_mesh(path)
            if len(vertices) != n_vertices:
                raise FormatError(path, f"frame has {len(vertices)} vertices but the template {template_path.name} has {n_vertices}")
            frames[k] = vertices
        check_finite(folder, frames, "vertex coordinates")
        audio, rate = load_sequence_audio(self.root, item.paths[1], item.name, also_looked_for=f"{item.paths[0]}/audio.wav")
        notes = frame_number_notes([n for n, _ in numbered])
        frames, valid = complete_numbered_frames(folder, frames, [n for n, _ in numbered], bool(self.opts["fill_gaps"]), notes)
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=frames.reshape(len(frames), -1),
            fps=self._fps(Path(item.paths[0]).name),
            source_file=item.paths[0],
            source_sha256=sha256_files([p for _, p in numbered]),
            audio=audio,
            audio_source_rate=rate,
            audio_file=item.paths[1],
            notes=notes,
            valid=valid,
        )

    def _load_h5(self, item: SourceItem) -> SourceSequence:
        path = self.root / item.paths[0]
        template_path = self._template_path(item.subject)
        n_vertices = len(read_mesh(template_path)[0])
        vertices, attrs = read_h5_sequence(path)
        if vertices.shape[1] != n_vertices:
            raise FormatError(path, f"frames have {vertices.shape[1]} vertices but the template {template_path.name} has {n_vertices}")
        fps = self._fps()
        if "fps" in attrs and abs(float(attrs["fps"]) - fps) > 1e-6:
            raise FormatError(path, f"file says {float(attrs['fps']):g} fps but the ingest uses {fps:g}; pass --fps {float(attrs['fps']):g}")
        if not len(vertices):
            raise FormatError(path, "sequence holds no frames")
        check_finite(path, vertices, "vertex coordinates")
        audio, rate = load_sequence_audio(self.root, item.paths[1], item.name)
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=vertices.reshape(len(vertices), -1),
            fps=fps,
            source_file=item.paths[0],
            source_sha256=sha256_files([path]),
            audio=audio,
            audio_source_rate=rate,
            audio_file=item.paths[1],
            notes={},
        )


def _read_fps_file(path: Path) -> float:
    try:
        fps = float(path.read_text(encoding="utf-8", errors="replace")[:64].strip())
    except ValueError:
        raise FormatError(path, "not a frame rate (one number expected)") from None
    if not (math.isfinite(fps) and fps > 0):
        raise FormatError(path, f"frame rate must be positive, got {fps}")
    return fps


def read_export_manifest(root: Path) -> dict[str, dict[str, Any]]:
    """Sequence folder -> {sequence, subject, fps} from the OBJ/PLY entries of an fdtools export manifest
    at ``root`` ({} when there is none). JSON only: nothing in it is executed."""
    path = root / EXPORT_MANIFEST
    if not path.is_file():
        return {}
    if path.stat().st_size > MAX_MANIFEST_BYTES:
        raise FormatError(path, f"export manifest larger than {MAX_MANIFEST_BYTES // 2**20} MiB")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise FormatError(path, f"not a readable export manifest ({err})") from None
    exports = doc.get("exports") if isinstance(doc, dict) else None
    folders: dict[str, dict[str, Any]] = {}
    for fmt in ("obj", "ply"):
        report = exports.get(fmt) if isinstance(exports, dict) else None
        for entry in report.get("sequences", []) if isinstance(report, dict) and isinstance(report.get("sequences"), list) else []:
            files = entry.get("files") if isinstance(entry, dict) else None
            if not (files and isinstance(files, list) and isinstance(files[0], str) and isinstance(entry.get("sequence"), str)
                    and isinstance(entry.get("subject"), str)):
                raise FormatError(path, f"{fmt} entry {entry!r:.80} lacks its sequence, subject or files")
            folder, name, subject = files[0], entry["sequence"], entry["subject"]
            if folder != file_stem(name) or not subject.isprintable() or not name.isprintable() or len(name) > 256 or len(subject) > 256:
                raise FormatError(path, f"{fmt} entry {name!r:.80}: its folder {folder!r:.80} is not the one the export writes for it")
            fps = entry.get("fps")
            fps = float(fps) if isinstance(fps, (int, float)) and not isinstance(fps, bool) and math.isfinite(fps) and fps > 0 else None
            folders[folder] = {"sequence": entry["sequence"], "subject": entry["subject"], "fps": fps}
    return folders


__all__ = ["MeshSequenceReader", "frame_files", "read_export_manifest"]
