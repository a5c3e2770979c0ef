"""BIWI 3D Audiovisual Corpus (B3D(AC)^2): the raw release and the FaceFormer/CodeTalker layout.

Raw layout (formats.md §1.1)::

    faces/<SUBJ>/<SEQ>/frame_NNN.vl      one vertex file per frame (or faces/<SUBJ>/<SEQ>.tar of them)
    rigid_scans/<SUBJ>.obj               personalised neutral template (also accepted: faces/<SUBJ>.obj)
    audio/<SUBJ>_<SEQ>_cut.wav           speech cut to the sequence

Processed layout (FaceFormer, CodeTalker, FaceDiffuser; formats.md §1.6)::

    wav/F2_e01.wav   vertices_npy/F2_e01.npy (T, 70110)   templates.pkl {subject: (23370, 3)}

``<SEQ>`` is ``01``..``40`` (neutral) or ``e01``..``e40`` (emotional). A ``.vl`` file is a uint32
vertex count N followed by N*3 little-endian float32 (x, y, z per vertex). Frames are ordered by
their frame number, never by directory order. BIWI runs at 25 fps; raw units are the scanner's
(not documented, probably mm). Option ``normalize=codetalker`` applies the paper-standard recipe:
per frame, rotate pi about X, subtract the frame's centroid and divide by the square root of the
frame's total surface area on the template's triangles; templates get the same treatment.
"""

from __future__ import annotations

import hashlib
import re
import tarfile
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import FormatError, SourceNotFoundError
from fdtools.untrusted.archives import open_tar
from fdtools.formats.base import (
    DatasetDescription,
    FormatOption,
    FormatReader,
    SourceItem,
    SourceSequence,
    check_finite,
    sha256_file,
)
from fdtools.formats.common import complete_numbered_frames, fill_gaps_option, frame_number_notes, load_sequence_audio, open_npy, vertices_option
from fdtools.formats.meshes import read_mesh, surface_area
from fdtools.formats.safe_pickle import safe_load

COMPRESSED_ARCHIVE = re.compile(r"(.+?)\.(?:tar\.gz|tgz|tar\.bz2|tbz2|tar\.xz|txz|tar\.zst|zip|7z|rar)", re.IGNORECASE)

BIWI_VERTICES = 23370
BIWI_FPS = 25.0
# Subjects of the corpus: CodeTalker BIWI/data_preprocess/creatDataset_BIWI.m.
BIWI_SUBJECTS: tuple[str, ...] = (
    "F1", "F2", "F3", "F4", "F5", "F6", "F7", "F8", "M1", "M2", "M3", "M4", "M5", "M6",
)  # fmt: skip
BIWI_SENTENCES_PER_MODE = 40  # 01..40 neutral, e01..e40 emotional
RAW_UNITS = "unknown (BIWI scanner units)"
NORMALIZED_UNITS = "unitless (CodeTalker BIWI normalisation: unit total surface area per frame)"
CODETALKER_RECIPE = {
    "recipe": "codetalker_biwi",
    "steps": [
        "rotate by pi about the X axis (y -> -y, z -> -z)",
        "subtract the frame's vertex centroid",
        "divide by the square root of the frame's total surface area on the template triangles",
    ],
    "applies_to": "every frame and every template, each centred on its own mean",
    "reference": "Doubiiu/CodeTalker BIWI/data_preprocess (compute_normalize.m, process_BIWI_template.m)",
}

_FRAME_RE = re.compile(r"frame_(\d+)\.vl$", re.IGNORECASE)
_SEQ_RE = re.compile(r"^(e?)(\d+)$", re.IGNORECASE)


# --------------------------------------------------------------------------------------- .vl files


MAX_TAR_FRAMES = 100_000  # over an hour at 25 fps; BIWI sequences hold a few hundred frames


def parse_vl(data: bytes, path: str | Path) -> np.ndarray:
    """Decode the bytes of one ``.vl`` file into (N, 3) float32 (formats.md §10 rule 2).

    A 4-byte uint32 count is accepted when the size is exactly 4 + 12 N; otherwise an 8-byte
    uint64 count when the size is exactly 8 + 12 N. Anything else (truncated, padded) is rejected.
    """
    size = len(data)
    if size < 4:
        raise FormatError(path, f".vl file too short ({size} bytes)")
    n32 = int(np.frombuffer(data, dtype="<u4", count=1)[0])
    if size == 4 + 12 * n32:
        offset, count = 4, n32
    elif size >= 8 and size == 8 + 12 * int(np.frombuffer(data, dtype="<u8", count=1)[0]):
        offset, count = 8, int(np.frombuffer(data, dtype="<u8", count=1)[0])
    else:
        raise FormatError(
            path,
            f".vl header says {n32} vertices ({4 + 12 * n32} bytes expected) but the file has {size} bytes (truncated or corrupt)",
        )
    if count == 0:
        raise FormatError(path, ".vl file holds no vertices")
    # A read-only view of ``data`` (no copy on little-endian hosts); callers copy it where they keep it.
    return np.frombuffer(data, dtype="<f4", count=3 * count, offset=offset).reshape(count, 3).astype(np.float32, copy=False)


def read_vl(path: str | Path) -> np.ndarray:
    """Read one ``.vl`` vertex file as (N, 3) float32."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise FormatError(path, f"unreadable .vl file ({err})") from err
    return parse_vl(data, path).copy()


def write_vl(path: str | Path, vertices: np.ndarray) -> None:
    """Write (N, 3) vertices as a ``.vl`` file: uint32 N, then N*3 float32, little-endian."""
    vertices = np.ascontiguousarray(vertices, dtype="<f4").reshape(-1, 3)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(np.uint32(len(vertices)).astype("<u4").tobytes())
        fh.write(vertices.tobytes())


def frame_number(name: str) -> int | None:
    """The integer of ``frame_NNN.vl`` (any padding), or None for other names."""
    match = _FRAME_RE.search(name)
    return int(match.group(1)) if match else None


# ------------------------------------------------------------------------------------ normalisation


def codetalker_normalize(frames: np.ndarray, faces: np.ndarray, chunk: int = 32) -> np.ndarray:
    """Apply the CodeTalker BIWI recipe to (T, V, 3) frames (or one (V, 3) mesh); returns float32.

    The total surface area equals the sum of the mixed-Voronoi vertex areas CodeTalker computes,
    because those areas partition the surface; it is evaluated with the frame's own positions.
    """
    single = frames.ndim == 2
    batch = np.asarray(frames, dtype=np.float64).reshape(-1, *frames.shape[-2:])
    out = np.empty(batch.shape, dtype=np.float32)
    for start in range(0, len(batch), chunk):
        block = batch[start : start + chunk] * np.array([1.0, -1.0, -1.0])  # rotate pi about X
        block = block - block.mean(axis=1, keepdims=True)
        area = surface_area(block, faces)
        if np.any(area <= 0):
            raise ValueError("degenerate frame with zero surface area")
        out[start : start + chunk] = block / np.sqrt(area)[:, None, None]
    return out[0] if single else out


# ----------------------------------------------------------------------------------------- reader


@lru_cache(maxsize=32)
def _mesh_faces(path: str) -> np.ndarray:
    # Workers normalise many sequences of one subject; parse its template's triangles once.
    _, faces = read_mesh(path, need_faces=True)
    assert faces is not None
    return faces


def parse_sequence_token(token: str) -> tuple[bool, int] | None:
    """``'e01'`` -> (True, 1), ``'01'`` -> (False, 1); None when the token is not a BIWI sequence."""
    match = _SEQ_RE.match(token)
    if not match:
        return None
    return bool(match.group(1)), int(match.group(2))


class BiwiReader(FormatReader):
    """Reader for the raw BIWI release and the FaceFormer/CodeTalker processed layout."""

    name = "biwi"
    kind = "vertex"
    description = "BIWI 3D audiovisual corpus: raw faces/*.vl + rigid_scans + audio, or the FaceFormer wav/ + vertices_npy/ layout"
    options = (
        FormatOption(
            "subset",
            str,
            "emotional",
            "which sequences to read: e01..e40 (the paper's subset), 01..40, or all",
            ("emotional", "neutral", "all"),
        ),
        FormatOption(
            "normalize",
            str,
            "none",
            "coordinate normalisation of the raw layout: none, or the CodeTalker recipe",
            ("none", "codetalker"),
        ),
        vertices_option(BIWI_VERTICES, "BIWI"),
        fill_gaps_option(),
        FormatOption("layout", str, "auto", "source layout: raw release, FaceFormer processed, or detect", ("auto", "raw", "processed")),
    )

    def __init__(self, root: str | Path, **options: Any) -> None:
        super().__init__(root, **options)
        if not self.root.is_dir():
            raise SourceNotFoundError(f"{self.root}: BIWI root not found")
        layout = self.opts["layout"]
        if layout == "auto":
            if (self.root / "faces").is_dir():
                layout = "raw"
            elif (self.root / "vertices_npy").is_dir():
                layout = "processed"
            else:
                raise SourceNotFoundError(f"{self.root}: neither a raw BIWI tree (faces/) nor a processed one (vertices_npy/)")
        self.layout: str = layout
        self._n_vertices = int(self.opts["vertices"])

    @classmethod
    def detect(cls, root: Path) -> bool:
        root = Path(root)
        if (root / "faces").is_dir() and ((root / "rigid_scans").is_dir() or any((root / "faces").glob("*.obj"))):
            return True
        return (root / "vertices_npy").is_dir() and (root / "templates.pkl").is_file()

    # ------------------------------------------------------------------ describe

    def describe(self) -> DatasetDescription:
        subjects = sorted({item.subject for item in self.items()})
        if not subjects:
            raise SourceNotFoundError(f"{self.root}: no BIWI sequences found for subset {self.opts['subset']!r}")
        if self.layout == "raw":
            return self._describe_raw(subjects)
        return self._describe_processed(subjects)

    def _describe_raw(self, subjects: list[str]) -> DatasetDescription:
        templates: dict[str, np.ndarray] = {}
        faces = None
        template_files: dict[str, str] = {}
        for subject in subjects:
            path = self._template_path(subject)
            vertices, subject_faces = read_mesh(path)
            if len(vertices) != self._n_vertices:
                raise FormatError(path, f"template has {len(vertices)} vertices, expected {self._n_vertices}")
            check_finite(path, vertices, "template coordinates")
            if subject_faces is not None:
                if faces is None:
                    faces = subject_faces
                elif not np.array_equal(faces, subject_faces):
                    raise FormatError(path, "template triangles differ from the other subjects' templates")
            templates[subject] = vertices
            template_files[subject] = path.relative_to(self.root).as_posix()
        if faces is None:
            raise FormatError(self._template_path(subjects[0]), "no template has triangles ('f' lines); the topology is needed")
        normalization: dict[str, Any] = {"recipe": "none"}
        units = RAW_UNITS
        if self.opts["normalize"] == "codetalker":
            templates = {s: codetalker_normalize(t, faces) for s, t in templates.items()}
            normalization, units = dict(CODETALKER_RECIPE), NORMALIZED_UNITS
        return DatasetDescription(
            kind="vertex",
            fps=BIWI_FPS,
            units=units,
            source_format=self.name,
            coordinates="scanner frame, head pose removed" if normalization["recipe"] == "none" else "CodeTalker frame (rotated pi about X, centred)",
            normalization=normalization,
            n_vertices=self._n_vertices,
            faces=faces,
            topology_id=f"biwi_{self._n_vertices}",
            templates=templates,
            extra={"layout": "raw", "subset": self.opts["subset"], "template_files": template_files},
        )

    def _describe_processed(self, subjects: list[str]) -> DatasetDescription:
        pkl = self.root / "templates.pkl"
        raw = safe_load(pkl)
        if not isinstance(raw, dict):
            raise FormatError(pkl, f"expected a dict of subject -> (V, 3) array, got {type(raw).__name__}")
        templates: dict[str, np.ndarray] = {}
        for subject in subjects:
            if subject not in raw:
                raise FormatError(pkl, f"no template for subject {subject!r} (has {sorted(map(str, raw))})")
            array = np.asarray(raw[subject], dtype=np.float32)
            if array.size != 3 * self._n_vertices:
                raise FormatError(pkl, f"template of {subject} has {array.size // 3} vertices, expected {self._n_vertices}")
            array = array.reshape(self._n_vertices, 3)
            check_finite(pkl, array, f"template values of {subject}")
            templates[subject] = array
        faces = None
        for candidate in (self.root / "templates" / "BIWI.ply", self.root / "BIWI.ply"):
            if candidate.is_file():
                _, faces = read_mesh(candidate)
                break
        return DatasetDescription(
            kind="vertex",
            fps=BIWI_FPS,
            units=NORMALIZED_UNITS,
            source_format=self.name,
            coordinates="CodeTalker frame (rotated pi about X, centred)",
            normalization={**CODETALKER_RECIPE, "applied_by": "the processed release (not re-applied)"},
            n_vertices=self._n_vertices,
            faces=faces,
            topology_id=f"biwi_{self._n_vertices}",
            templates=templates,
            extra={"layout": "processed", "subset": self.opts["subset"], "faces_from": "BIWI.ply" if faces is not None else None},
        )

    def _template_path(self, subject: str) -> Path:
        for candidate in (self.root / "rigid_scans" / f"{subject}.obj", self.root / "faces" / f"{subject}.obj"):
            if candidate.is_file():
                return candidate
        raise FormatError(
            self.root / "rigid_scans" / f"{subject}.obj",
            f"template of subject {subject} not found (also looked for faces/{subject}.obj)",
        )

    # --------------------------------------------------------------------- items

    def _wanted(self, emotional: bool) -> bool:
        subset = self.opts["subset"]
        return subset == "all" or (subset == "emotional") == emotional

    def items(self) -> list[SourceItem]:
        return self._raw_items() if self.layout == "raw" else self._processed_items()

    def _raw_items(self) -> list[SourceItem]:
        faces_dir = self.root / "faces"
        found: dict[str, SourceItem] = {}
        for subject_dir in sorted(p for p in faces_dir.iterdir() if p.is_dir()):
            subject = subject_dir.name
            for entry in sorted(subject_dir.iterdir()):
                token = entry.name[:-4] if entry.suffix.lower() == ".tar" and entry.is_file() else entry.name if entry.is_dir() else None
                packed = COMPRESSED_ARCHIVE.fullmatch(entry.name) if entry.is_file() else None
                if packed and parse_sequence_token(packed[1]) is not None:
                    self.report(entry, "a compressed archive is not read: unpack it, or keep the sequence as an uncompressed .tar")
                    continue
                parsed = parse_sequence_token(token) if token else None
                if parsed is None or not self._wanted(parsed[0]):
                    continue
                name = f"{subject}_{token}"
                if name in found and entry.is_file():
                    continue  # an extracted folder wins over its .tar
                audio = f"audio/{subject}_{token}_cut.wav"
                found[name] = SourceItem(
                    name=name,
                    subject=subject,
                    paths=(entry.relative_to(self.root).as_posix(), audio),
                    info=(("token", token), ("emotional", parsed[0]), ("index", parsed[1]), ("tar", entry.is_file())),
                )
        return [found[k] for k in sorted(found)]

    def _processed_items(self) -> list[SourceItem]:
        items = []
        for npy in sorted((self.root / "vertices_npy").glob("*.npy")):
            stem = npy.stem
            subject, _, token = stem.rpartition("_")
            parsed = parse_sequence_token(token)
            if not subject or parsed is None:
                continue
            emotional, index = parsed
            if not emotional and index > BIWI_SENTENCES_PER_MODE:  # FaceXHuBERT numbering: 41..80 are e01..e40
                emotional, index = True, index - BIWI_SENTENCES_PER_MODE
            if not self._wanted(emotional):
                continue
            items.append(
                SourceItem(
                    name=stem,
                    subject=subject,
                    paths=(npy.relative_to(self.root).as_posix(), f"wav/{stem}.wav"),
                    info=(("token", token), ("emotional", emotional), ("index", index)),
                )
            )
        return items

    # ---------------------------------------------------------------------- load

    def load(self, item: SourceItem) -> SourceSequence:
        if self.layout == "raw":
            frames, source_sha, notes = self._load_raw_frames(item)
        else:
            frames, source_sha, notes = self._load_processed_frames(item)
        valid = notes.pop("_valid", None)
        audio, rate = load_sequence_audio(self.root, item.paths[1], item.name)
        token = item.hint("token")
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=frames.reshape(len(frames), -1),
            fps=BIWI_FPS,
            source_file=item.paths[0],
            source_sha256=source_sha,
            sentence=token,
            audio=audio,
            audio_source_rate=rate,
            audio_file=item.paths[1],
            labels={"emotional": bool(item.hint("emotional")), "sentence_token": token, "sentence_index": int(item.hint("index"))},
            notes=notes,
            valid=valid,
        )

    def _load_raw_frames(self, item: SourceItem) -> tuple[np.ndarray, str, dict[str, Any]]:
        source = self.root / item.paths[0]
        if item.hint("tar"):
            numbered, digest = self._read_tar_frames(source)
        else:
            files = [(frame_number(p.name), p) for p in source.iterdir() if p.is_file()]
            ordered = sorted((n, p) for n, p in files if n is not None)
            if not ordered:
                raise FormatError(source, "sequence folder holds no frame_NNN.vl files")
            numbered, hasher = [], hashlib.sha256()
            for n, p in ordered:  # each file is read once: hashed and parsed from the same bytes
                try:
                    data = p.read_bytes()
                except OSError as err:
                    raise FormatError(p, f"unreadable .vl file ({err})") from err
                hasher.update(data)
                numbered.append((n, parse_vl(data, p), str(p)))
            digest = hasher.hexdigest()
        frames = np.empty((len(numbered), self._n_vertices, 3), dtype=np.float32)
        for k, (_, vertices, where) in enumerate(numbered):
            if len(vertices) != self._n_vertices:
                raise FormatError(where, f"frame has {len(vertices)} vertices but the template has {self._n_vertices}")
            frames[k] = vertices
        check_finite(source, frames, "vertex coordinates")
        notes = frame_number_notes([n for n, _, _ in numbered])
        frames, valid = complete_numbered_frames(source, frames, [n for n, _, _ in numbered], bool(self.opts["fill_gaps"]), notes)
        if valid is not None:
            notes["_valid"] = valid  # handed to load(), not stored in the notes
        if self.opts["normalize"] == "codetalker":
            faces = self._template_faces(item.subject)
            try:
                frames = codetalker_normalize(frames, faces)
            except ValueError as err:
                raise FormatError(source, str(err)) from err
            notes["normalization"] = "codetalker_biwi"
        return frames, digest, notes

    def _read_tar_frames(self, tar_path: Path) -> tuple[list[tuple[int, np.ndarray, str]], str]:
        """Read the .vl members of a per-sequence tar without extracting anything to disk."""
        numbered = []
        max_member = 8 + 12 * self._n_vertices  # a .vl frame of this topology is never larger
        try:
            with open_tar(tar_path) as archive:
                for member in archive:
                    number = frame_number(member.name) if member.isfile() else None
                    if number is None:
                        continue
                    if member.size > max_member:  # refuse before decompressing it (archive bombs)
                        raise FormatError(f"{tar_path}:{member.name}", f"member declares {member.size} bytes; a .vl frame of {self._n_vertices} vertices has at most {max_member}")
                    if len(numbered) >= MAX_TAR_FRAMES:
                        raise FormatError(tar_path, f"more than {MAX_TAR_FRAMES} frame members")
                    handle = archive.extractfile(member)
                    if handle is None:
                        continue
                    where = f"{tar_path}:{member.name}"
                    numbered.append((number, parse_vl(handle.read(), where), where))
        except (tarfile.TarError, OSError, EOFError) as err:
            raise FormatError(tar_path, f"unreadable tar archive ({err})") from err
        if not numbered:
            raise FormatError(tar_path, "tar archive holds no frame_NNN.vl members")
        numbered.sort(key=lambda entry: entry[0])
        return numbered, sha256_file(tar_path)

    def _template_faces(self, subject: str) -> np.ndarray:
        return _mesh_faces(str(self._template_path(subject)))

    def _load_processed_frames(self, item: SourceItem) -> tuple[np.ndarray, str, dict[str, Any]]:
        path = self.root / item.paths[0]
        array = open_npy(path)
        if array.ndim != 2 or array.shape[1] != 3 * self._n_vertices:
            raise FormatError(path, f"expected shape (T, {3 * self._n_vertices}), got {tuple(array.shape)}")
        if array.shape[0] == 0:
            raise FormatError(path, "sequence holds no frames")
        frames = np.asarray(array, dtype=np.float32)
        check_finite(path, frames, "vertex coordinates")
        return frames.reshape(len(frames), self._n_vertices, 3), sha256_file(path), {"source_dtype": str(array.dtype)}


__all__ = [
    "BIWI_FPS",
    "BIWI_SENTENCES_PER_MODE",
    "BIWI_SUBJECTS",
    "BIWI_VERTICES",
    "BiwiReader",
    "codetalker_normalize",
    "frame_number",
    "parse_sequence_token",
    "parse_vl",
    "read_vl",
    "write_vl",
]
