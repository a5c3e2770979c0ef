"""UUDaMM-style Maya Ray-rig takes: 192 rig channels per CSV row, a take split over several files.

Layout (FaceDiffuser utils/maya_damm_import.py)::

    <root>/<date>/Session<N>/Take<M>/head_<actor>/head_<actor>_<start>-<end>-v2.csv

Only ``-v2`` files are read and any path containing ``60fps`` is skipped (the 30 fps export is the
one used). The files of one take are sorted by start frame and concatenated; overlapping frames are
kept once, from the earlier file (recorded in the notes). A gap between the files' frame ranges is an
error unless option ``fill_gaps`` fills it (marked invalid in the store), and a file whose row count
differs from the frame range its name declares is an error: later frames would shift. Rows are header-less comma-separated floats ending with a ``#EOF`` line; a
first row of channel names is accepted too, and its columns are then remapped by name.

Channel names are ``<control>.<attribute>`` from ``RayControls.txt`` + ``RayControls2.txt`` (options
``controls`` / ``attributes``, else the two files at the root of the tree). Without them, and without
a header row, the channels are named ``ch000`` ... and a warning is recorded in the description.

Sequence name: ``actor<n>_<date>_S<session>_T<take>`` (``actor1_2019-01-01_S1_T3``); subject
``actor<n>``. A ``head_<actor>.wav`` in the ``head_<actor>`` folder (or ``Take<M>.wav`` /
``head_<actor>.wav`` in the take folder) is loaded as the take's audio.
"""

from __future__ import annotations

import re
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import load_audio_16k
from fdtools.errors import ConfigError, FdtoolsDataWarning, FormatError, SourceNotFoundError
from fdtools.formats.base import (
    DatasetDescription,
    FormatOption,
    FormatReader,
    SourceItem,
    SourceSequence,
    check_finite,
    sha256_files,
)
from fdtools.formats.common import complete_numbered_frames, fill_gaps_option
from fdtools.rigs import name_permutation
from fdtools.rigs.ray import EOF_MARKER, generic_channel_names, parse_ray_controls, ray_channel_groups, split_namespace

FILE_PATTERN = re.compile(r"^head_(?P<actor>\d+)_(?P<start>\d+)-(?P<end>\d+)-v2$")
SESSION_PATTERN = re.compile(r"^Session(?P<n>\d+)$", re.IGNORECASE)
TAKE_PATTERN = re.compile(r"^Take(?P<n>\d+)$", re.IGNORECASE)
CONTROLS_FILE, ATTRIBUTES_FILE = "RayControls.txt", "RayControls2.txt"
MAYA_FPS = 30.0  # UUDaMM exports one CSV row per frame at 30 fps


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def read_rig_csv(path: Path, channel_names: list[str] | None) -> tuple[np.ndarray, list[str] | None, bool]:
    """Read one take CSV: (rows (n, C) float32, header names or None, whether ``#EOF`` was found).

    With ``channel_names`` the column count must match it and a header is remapped onto it by name.

    Raises:
        FormatError: unreadable file, a row of the wrong length or with a non-number (naming the
            line), unknown or missing header names, content after ``#EOF``, NaN/Inf values.
    """
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(path, f"unreadable CSV ({err})") from err
    header: list[str] | None = None
    rows: list[list[float]] = []
    width = len(channel_names) if channel_names is not None else None
    eof_found = False
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if eof_found:
            raise FormatError(path, f"line {number}: content after {EOF_MARKER}")
        if line == EOF_MARKER:
            eof_found = True
            continue
        cells = [c.strip() for c in line.split(",")]
        if cells and cells[-1] == "":  # a trailing comma
            cells.pop()
        if header is None and not rows and not _is_number(cells[0]):
            header = [split_namespace(c)[1] for c in cells]
            if width is None:
                width = len(header)
            continue
        if width is None:
            width = len(cells)
        if len(cells) != width:
            raise FormatError(path, f"line {number}: {len(cells)} values, expected {width}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            bad = next(c for c in cells if not _is_number(c))
            raise FormatError(path, f"line {number}: {bad!r} is not a number") from None
    if not rows:
        raise FormatError(path, "no data rows")
    data = np.asarray(rows, dtype=np.float32)
    check_finite(path, data, "rig values")
    if header is not None and channel_names is not None and header != channel_names:
        try:
            index, missing, extra = name_permutation(header, channel_names)
        except ValueError as err:
            raise FormatError(path, f"header: {err}") from None
        if missing or extra:
            raise FormatError(path, f"header names differ from the rig: missing {missing[:5]}, unknown {extra[:5]}")
        data = data[:, index]
    return data, header, eof_found


class MayaRigReader(FormatReader):
    """UUDaMM Ray-rig take CSVs (192 channels at 30 fps), files of a take concatenated by start frame."""

    name = "maya"
    kind = "rig"
    description = "UUDaMM Maya Ray-rig take CSVs (<date>/Session<N>/Take<M>/head_<a>/head_<a>_<s>-<e>-v2.csv)"
    options = (
        FormatOption("controls", Path, None, "RayControls.txt (control list); default: the one at the tree root"),
        FormatOption("attributes", Path, None, "RayControls2.txt (attributes per control); default: at the tree root"),
        FormatOption("fps", float, MAYA_FPS, "frame rate of the CSV rows", bounds=(1.0, 1000.0)),
        fill_gaps_option(),
    )

    def __init__(self, root: str | Path, **options: Any) -> None:
        super().__init__(root, **options)
        if (self.opts["controls"] is None) != (self.opts["attributes"] is None):
            raise ConfigError("maya: give both --controls and --attributes, or neither")
        if not float(self.opts["fps"]) > 0:
            raise ConfigError(f"maya: fps must be positive, got {self.opts['fps']}")
        self._channels: tuple[list[str], dict[str, Any]] | None = None

    @classmethod
    def detect(cls, root: Path) -> bool:
        return any(FILE_PATTERN.match(p.stem) for p in Path(root).rglob("head_*-v2.csv"))

    # discovery -------------------------------------------------------------------------------
    def _scan(self) -> tuple[dict[tuple, list[tuple[int, int, Path]]], dict[str, list[str]]]:
        if not self.root.is_dir():
            raise SourceNotFoundError(f"{self.root}: Maya rig root folder not found")
        takes: dict[tuple, list[tuple[int, int, Path]]] = defaultdict(list)
        skipped: dict[str, list[str]] = {"60fps": [], "not_v2": [], "unrecognised": []}
        for path in sorted(self.root.rglob("*.csv")):
            rel = path.relative_to(self.root).as_posix()
            if "60fps" in rel:
                skipped["60fps"].append(rel)
                continue
            if "-v2" not in path.name:
                skipped["not_v2"].append(rel)
                continue
            match = FILE_PATTERN.match(path.stem)
            if not match:
                skipped["unrecognised"].append(rel)
                self.report(path, "a -v2 CSV whose name is not <actor>_<start>-<end>...: not ingested")
                continue
            key = self._take_key(path, int(match["actor"]))
            takes[key].append((int(match["start"]), int(match["end"]), path))
        return takes, skipped

    def _take_key(self, path: Path, actor: int) -> tuple:
        parts = path.relative_to(self.root).parts[:-1]
        session = take = date = None
        for i, part in enumerate(parts):
            if SESSION_PATTERN.match(part):
                session = int(SESSION_PATTERN.match(part)["n"])
                date = parts[i - 1] if i > 0 else None
            elif TAKE_PATTERN.match(part):
                take = int(TAKE_PATTERN.match(part)["n"])
        folder = path.parent.relative_to(self.root).as_posix()
        return (actor, date, session, take, folder)

    @staticmethod
    def _sequence_name(key: tuple) -> str:
        actor, date, session, take, folder = key
        if session is None or take is None:
            return f"actor{actor}_" + re.sub(r"[^A-Za-z0-9-]+", "_", folder).strip("_")
        return f"actor{actor}_{date}_S{session}_T{take}" if date else f"actor{actor}_S{session}_T{take}"

    # channel names ----------------------------------------------------------------------------
    def _resolve_channels(self) -> tuple[list[str], dict[str, Any]]:
        if self._channels is not None:
            return self._channels
        info: dict[str, Any] = {}
        controls, attributes = self.opts["controls"], self.opts["attributes"]
        if controls is None and (self.root / CONTROLS_FILE).is_file() and (self.root / ATTRIBUTES_FILE).is_file():
            controls, attributes = self.root / CONTROLS_FILE, self.root / ATTRIBUTES_FILE
            info["channel_names_source"] = "control lists at the tree root"
        elif controls is not None:
            info["channel_names_source"] = "control lists given as options"
        if controls is not None:
            rig = parse_ray_controls(controls, attributes)
            info.update(rig_namespace=rig.namespace, n_controls=len(rig.controls),
                        attribute_counts=rig.attribute_counts())  # fmt: skip
            self._channels = (rig.channel_names, info)
            return self._channels
        takes, _ = self._scan()
        if not takes:
            raise SourceNotFoundError(f"{self.root}: no head_<actor>_<start>-<end>-v2.csv take files")
        first = min(takes.items(), key=lambda kv: self._sequence_name(kv[0]))[1][0][2]
        data, header, _ = read_rig_csv(first, None)
        if header is not None:
            info["channel_names_source"] = f"header row of {first.relative_to(self.root).as_posix()}"
            self._channels = (header, info)
        else:
            width = data.shape[1]
            message = (f"no {CONTROLS_FILE}/{ATTRIBUTES_FILE} given or found at the root and the CSVs have no "
                       f"header: channels are named ch000..ch{width - 1:03d}")  # fmt: skip
            warnings.warn(f"{self.root}: {message}", FdtoolsDataWarning, stacklevel=2)
            info.update(channel_names_source="generic", warnings=[message])
            self._channels = (generic_channel_names(width), info)
        return self._channels

    # reader API --------------------------------------------------------------------------------
    def describe(self) -> DatasetDescription:
        names, info = self._resolve_channels()
        takes, skipped = self._scan()
        generic = info.get("channel_names_source") == "generic"
        return DatasetDescription(
            kind="rig",
            fps=float(self.opts["fps"]),
            units="rig units",
            coordinates="Maya attribute values of the Ray rig controls (translate in scene units, rotate in degrees); 0 = rest",
            source_format=self.name,
            channel_names=list(names),
            channel_groups={} if generic else ray_channel_groups(list(names)),
            extra={
                "annotation_type": "maya_ray_rig_channels",
                "rig": "CGTarian Ray (UUDaMM)",
                **info,
                "takes_found": len(takes),
                "skipped_files": {k: v[:50] for k, v in skipped.items() if v},
                "skipped_file_counts": {k: len(v) for k, v in skipped.items() if v},
            },
        )

    def _audio_for(self, csv_path: Path, actor: int, take: int | None) -> Path | None:
        head_folder = csv_path.parent
        candidates = [head_folder / f"head_{actor}.wav", head_folder.parent / f"head_{actor}.wav"]
        if take is not None:
            candidates += [head_folder / f"Take{take}.wav", head_folder.parent / f"Take{take}.wav"]
        return next((c for c in candidates if c.is_file() and "60fps" not in c.name), None)

    def items(self) -> list[SourceItem]:
        takes, _ = self._scan()
        items = []
        for key, files in takes.items():
            files = sorted(files, key=lambda f: (f[0], f[1]))
            actor, date, session, take, _ = key
            paths = [f[2].relative_to(self.root).as_posix() for f in files]
            info: list[tuple[str, Any]] = [("ranges", tuple((s, e) for s, e, _ in files)), ("actor", actor),
                                           ("date", date), ("session", session), ("take", take)]  # fmt: skip
            audio = self._audio_for(files[0][2], actor, take)
            if audio is not None:
                info.append(("audio", audio.relative_to(self.root).as_posix()))
            else:
                self.report(files[0][2], f"no audio beside it (head_{actor}.wav{f' or Take{take}.wav' if take is not None else ''}); "
                                         "the take is stored without audio")
            items.append(SourceItem(name=self._sequence_name(key), subject=f"actor{actor}", paths=tuple(paths), info=tuple(info)))
        names = [it.name for it in items]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise FormatError(self.root, f"several takes map to the same sequence name: {duplicates[:5]}")
        return sorted(items, key=lambda it: it.name)

    def load(self, item: SourceItem) -> SourceSequence:
        names, _ = self._resolve_channels()
        fps = float(self.opts["fps"])
        chunks, ids = [], []
        notes: dict[str, Any] = {"files": list(item.paths)}
        gaps, overlaps, mismatches, no_eof = [], [], [], []
        last_id: int | None = None
        for rel, (start, end) in zip(item.paths, item.hint("ranges")):
            data, _, eof_found = read_rig_csv(self.root / rel, list(names))
            if not eof_found:
                no_eof.append(rel)
            if len(data) != end - start + 1:  # rows lost (or extra) somewhere inside: nothing says where
                raise FormatError(self.root / rel, f"{len(data)} rows, but the file name declares frames {start}-{end} ({end - start + 1} rows)")
            frame_ids = start + np.arange(len(data))
            if last_id is not None:
                if start > last_id + 1:
                    gaps.append({"after_frame": last_id, "missing": start - last_id - 1})
                elif start <= last_id:
                    keep = frame_ids > last_id
                    overlaps.append({"file": rel, "frames_dropped": int((~keep).sum())})
                    data, frame_ids = data[keep], frame_ids[keep]
            if len(data):
                chunks.append(data)
                ids.append(frame_ids)
                last_id = int(frame_ids[-1])
        frames = np.ascontiguousarray(np.concatenate(chunks, axis=0))
        frame_ids = np.concatenate(ids)
        notes["frame_ids_first"] = int(frame_ids[0])
        frames, valid = complete_numbered_frames((self.root / item.paths[0]).parent, frames, frame_ids, bool(self.opts["fill_gaps"]), notes)
        if valid is not None:
            frame_ids = np.arange(frame_ids[0], frame_ids[-1] + 1)
        for key, value in (("gaps", gaps), ("overlaps", overlaps), ("row_count_mismatch", mismatches), ("eof_missing", no_eof)):
            if value:
                notes[key] = value
        if no_eof:
            warnings.warn(f"{self.root / no_eof[0]}: no {EOF_MARKER} line (truncated export?)", FdtoolsDataWarning, stacklevel=2)

        audio = rate = None
        audio_rel = item.hint("audio")
        if audio_rel is not None:
            wav = self.root / audio_rel
            if not wav.is_file():
                raise FormatError(wav, "audio file not found")
            audio, rate = load_audio_16k(wav)
        labels = {
            "actor": item.hint("actor"),
            "date": item.hint("date"),
            "session": item.hint("session"),
            "take": item.hint("take"),
            "files": len(item.paths),
        }
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=frames,
            fps=fps,
            source_file=item.paths[0],
            source_sha256=sha256_files([self.root / p for p in item.paths]),
            sentence=item.name.split("_", 1)[1] if "_" in item.name else None,
            audio=audio,
            audio_source_rate=rate,
            audio_file=audio_rel,
            labels=labels,
            timestamps=frame_ids.astype(np.float64) / fps,
            notes=notes,
            valid=valid,
        )
