"""Live Link Face (Epic, iPhone) CSV takes: ARKit blendshapes + head/eye rotations per row.

The header is ``Timecode,BlendShapeCount,<52 PascalCase blendshapes>,<9 rotations>`` (63 columns; LLF
lists ``JawRight`` before ``JawLeft`` and ``MouthRight`` before ``MouthLeft``). Header names are
matched case-insensitively (``BlendShapeCount`` / ``BlendshapeCount``) and remapped by name; 51, 52
or 61 value columns are accepted, and the rotation columns may be missing.

Channels: the ARKit blendshapes in Apple order (:data:`fdtools.rigs.arkit.ARKIT_52`), then the nine
rotations (``headYaw`` ... ``rightEyeRoll``, group ``head_eye_rotation``; option ``rotations=drop``
leaves them out). The dataset keeps the channels present in *every* CSV of the tree; any channel
missing from some take is dropped for all and listed in ``extra["dropped_channels"]``.

Rows are placed by their full timecode ``HH:MM:SS:FF.mmm`` (sub-frame part included) on the grid of
the rate the take itself shows (:mod:`fdtools.formats.timecode_grid`): 59.94, 60, 29.97, 30 or another
standard rate, against a 60/30/50/25/24 fps timecode, plain or drop-frame, each row allowed
``jitter`` (default 0.25) frames off its grid position. Frames no row holds (dropped rows) are filled
and marked invalid, so a take has as many frames as rows plus its dropped rows. A take no rate fits is
refused, naming what each rate missed by. Option ``fps`` skips all that: rows are consecutive frames.
A ``.wav`` with the CSV's stem beside it is loaded as the take's audio.

The subject is the name of the folder holding the CSV (or option ``subject``); the sequence name is
the CSV stem (``S07-001``), or the relative path joined by ``_`` when a stem repeats in the tree.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import load_audio_16k
from fdtools.errors import ConfigError, FormatError, SourceNotFoundError
from fdtools.formats.base import (
    DatasetDescription,
    FormatOption,
    FormatReader,
    SourceItem,
    SourceSequence,
    check_finite,
    sha256_file,
)
from fdtools.formats.common import place_frames
from fdtools.formats.timecode_grid import (
    DEFAULT_JITTER,
    DROP_FRAME_BASES,
    MAX_JITTER,
    TIMECODE_BASES,
    GridFit,
    NoRateFits,
    TimecodeLabels,
    label_seconds,
    parse_labels,
    place_rows,
    timecode_problem,
)
from fdtools.rigs.arkit import ARKIT_52, HEAD_EYE_ROTATIONS, arkit_channel_groups, canonicalize_names

TIMECODE = re.compile(r"^(?P<h>\d+):(?P<m>\d{1,2}):(?P<s>\d{1,2})[:;](?P<ff>\d+(?:\.\d*)?)$")
_COUNT_COLUMNS = ("blendshapecount",)


def parse_timecode(text: str, timecode_fps: float) -> float:
    """``HH:MM:SS:FF.mmm`` -> seconds since midnight; raises ValueError for anything else."""
    match = TIMECODE.match(text.strip())
    if not match:
        raise ValueError(f"timecode {text!r} is not HH:MM:SS:FF.mmm")
    return int(match["h"]) * 3600.0 + int(match["m"]) * 60.0 + int(match["s"]) + float(match["ff"]) / timecode_fps


def _read_header(path: Path) -> list[str]:
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            return [c.strip() for c in next(csv.reader(fh), [])]
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise FormatError(path, f"unreadable CSV ({err})") from err


def _is_llf_header(header: list[str]) -> bool:
    return bool(header) and header[0].lower() == "timecode"


def header_channels(path: Path, header: list[str]) -> tuple[dict[str, int], int | None]:
    """Map canonical channel name -> column index, and the BlendShapeCount column (or None).

    Raises FormatError for unknown or repeated column names, or no value column at all.
    """
    count_column = next((i for i, name in enumerate(header) if name.lower() in _COUNT_COLUMNS), None)
    value_columns = [i for i in range(1, len(header)) if i != count_column]
    canonical, unknown = canonicalize_names([header[i] for i in value_columns], rotations=True)
    if unknown:
        raise FormatError(path, f"unknown column name(s) {unknown}")
    columns: dict[str, int] = {}
    for i, name in zip(value_columns, canonical):
        if name in columns:
            raise FormatError(path, f"column {header[i]!r} repeats {header[columns[name]]!r}")
        columns[name] = i
    if not columns:
        raise FormatError(path, "no blendshape columns")
    return columns, count_column


class LiveLinkReader(FormatReader):
    """Live Link Face CSV takes (52 ARKit blendshapes + 9 head/eye rotations per row)."""

    name = "livelink"
    kind = "rig"
    description = "Live Link Face CSV takes (Timecode, BlendShapeCount, ARKit blendshapes, head/eye rotations)"
    options = (
        FormatOption("fps", float, None, "frame rate of the rows, which are then taken as consecutive frames; default: found from the timecodes",
                     bounds=(1.0, 1000.0)),
        FormatOption("timecode_fps", float, None, f"frame base of the FF timecode field, one of {TIMECODE_BASES}; default: found from the take",
                     bounds=(24.0, 60.0)),
        FormatOption("jitter", float, DEFAULT_JITTER, "how far (in frames) a row's timecode may sit off its frame", bounds=(0.01, MAX_JITTER)),
        FormatOption("rotations", str, "include", "keep the 9 head/eye rotation channels", choices=("include", "drop")),
        FormatOption("subject", str, None, "subject name for every take; default: the folder holding the CSV"),
        FormatOption("missing_channels", str, "fail", "a channel some takes lack: fail on those takes, or drop it from every take",
                     choices=("fail", "drop")),
    )

    def __init__(self, root: str | Path, **options: Any) -> None:
        super().__init__(root, **options)
        if self.opts["rotations"] not in ("include", "drop"):
            raise ConfigError(f"livelink: rotations must be include or drop, got {self.opts['rotations']!r}")
        if self.opts["timecode_fps"] is not None and float(self.opts["timecode_fps"]) not in TIMECODE_BASES:
            raise ConfigError(f"livelink: timecode_fps must be one of {', '.join(map(str, TIMECODE_BASES))}, got {self.opts['timecode_fps']}")
        if not 0.0 < float(self.opts["jitter"]) <= MAX_JITTER:
            raise ConfigError(f"livelink: jitter must be in (0, {MAX_JITTER}] frames, got {self.opts['jitter']}")
        if self.opts["missing_channels"] not in ("fail", "drop"):
            raise ConfigError(f"livelink: missing_channels must be fail or drop, got {self.opts['missing_channels']!r}")
        if self.opts["fps"] is not None and not 0.0 < float(self.opts["fps"]) <= 1000.0:
            raise ConfigError(f"livelink: fps must be in (0, 1000], got {self.opts['fps']}")
        self._channels: list[str] | None = None
        self._dropped: list[str] = []

    @classmethod
    def detect(cls, root: Path) -> bool:
        root = Path(root)
        files = [root] if root.is_file() else sorted(root.rglob("*.csv"))[:20]
        return any(_is_llf_header(_read_header(p)) for p in files if p.suffix.lower() == ".csv")

    def _base(self) -> Path:
        return self.root if self.root.is_dir() else self.root.parent

    def _scan(self) -> tuple[list[Path], list[str]]:
        if self.root.is_file():
            if not _is_llf_header(_read_header(self.root)):
                raise FormatError(self.root, "not a Live Link Face CSV (first column is not 'Timecode')")
            return [self.root], []
        if not self.root.is_dir():
            raise SourceNotFoundError(f"{self.root}: Live Link Face CSV or folder not found")
        takes, ignored = [], []
        for path in sorted(self.root.rglob("*.csv")):
            header = _read_header(path)
            (takes if _is_llf_header(header) else ignored).append(path)
            if not _is_llf_header(header):
                self.report(path, "0 bytes: an empty take, not ingested" if path.stat().st_size == 0 else
                            f"first column is {header[0]!r}, not 'Timecode': not a Live Link Face take, not ingested" if header else
                            "no header row: not a Live Link Face take, not ingested")
        return takes, [p.relative_to(self.root).as_posix() for p in ignored]

    def _resolve_channels(self) -> list[str]:
        """Channels present in every take, in canonical order (ARKit blendshapes, then rotations)."""
        if self._channels is not None:
            return self._channels
        takes, _ = self._scan()
        if not takes:
            raise SourceNotFoundError(f"{self.root}: no Live Link Face CSV (header starting with 'Timecode')")
        wanted = list(ARKIT_52) + (list(HEAD_EYE_ROTATIONS) if self.opts["rotations"] == "include" else [])
        common = set(wanted)
        seen: set[str] = set()
        for path in takes:
            columns, _ = header_channels(path, _read_header(path))
            common &= set(columns)
            seen |= set(columns)
        keep = common if self.opts["missing_channels"] == "drop" else seen
        self._channels = [n for n in wanted if n in keep]
        self._dropped = [n for n in wanted if n in seen and n not in keep]
        if not self._channels:
            raise FormatError(self.root, "the takes share no blendshape column")
        return self._channels

    def describe(self) -> DatasetDescription:
        names = self._resolve_channels()
        takes, ignored = self._scan()
        fps = self.opts["fps"]
        if fps is None:
            _, labels, _ = self._read_rows(takes[0], names, max_rows=300)
            fit = self._fit(takes[0], labels) if len(labels.frame) > 1 else None
            fps = fit.rate if fit is not None else 0.0
        return DatasetDescription(
            kind="rig",
            fps=float(fps),
            units="unitless",
            coordinates="ARKit blendshape weights in [0, 1]; head/eye rotations as Live Link Face exports them (units unverified)",
            source_format=self.name,
            channel_names=names,
            channel_groups=arkit_channel_groups(names),
            channel_ranges={n: _weight_range(n) for n in names if n not in HEAD_EYE_ROTATIONS},
            extra={
                "annotation_type": "arkit_blendshape_weight",
                "channel_order": "ARKit Apple order, then head/eye rotations",
                "rotation_units": "UNVERIFIED (radians or normalised)",
                "dropped_channels": list(self._dropped),
                "takes_found": len(takes),
                "ignored_files": ignored[:50],
                "fps_source": "option" if self.opts["fps"] is not None else f"timecodes of {takes[0].name}",
            },
        )

    def items(self) -> list[SourceItem]:
        takes, _ = self._scan()
        base = self._base()
        items = []
        stems = [p.stem for p in takes]
        for path in takes:
            rel = path.relative_to(base)
            subject = self.opts["subject"] or path.parent.resolve().name or "livelink"
            # the stem (S07-001) names a take; the relative path does when stems repeat across folders
            name = path.stem if stems.count(path.stem) == 1 else "_".join(rel.with_suffix("").parts)
            paths = [rel.as_posix()]
            wav = path.with_suffix(".wav")
            if wav.is_file() or wav.is_symlink():
                paths.append(wav.relative_to(base).as_posix())
            items.append(SourceItem(name=name, subject=subject, paths=tuple(paths)))
        if any(len(it.paths) > 1 for it in items):  # takes with audio: one without has lost its file
            items = [it if len(it.paths) > 1 else SourceItem(it.name, it.subject, it.paths, (("audio_missing", Path(it.paths[0]).with_suffix(".wav").as_posix()),))
                     for it in items]
        names = [it.name for it in items]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise FormatError(self.root, f"several CSVs map to the same sequence name: {duplicates[:5]}")
        return sorted(items, key=lambda it: it.name)

    def _read_rows(self, path: Path, names: list[str], max_rows: int | None = None) -> tuple[np.ndarray, TimecodeLabels, dict[str, Any]]:
        header = _read_header(path)
        columns, count_column = header_channels(path, header)
        absent = [n for n in names if n not in columns]
        if absent:
            raise FormatError(path, f"take lacks channel(s) {absent[:8]}{' ...' if len(absent) > 8 else ''} that other takes have; "
                                    "ingest with --missing-channels drop to keep only the channels every take has")
        index = [columns[n] for n in names]
        values: list[list[float]] = []
        times: list[str] = []
        info: dict[str, Any] = {}
        counts: set[str] = set()
        lost: list[bool] = []  # tracking-loss rows: a timecode and a zero count, no values
        try:
            with open(path, encoding="utf-8-sig", newline="") as fh:
                reader = csv.reader(fh)
                next(reader)
                for number, row in enumerate(reader, start=2):
                    if not row or all(not c.strip() for c in row):
                        continue
                    tracking_lost = (count_column is not None and len(row) > count_column and row[count_column].strip() == "0"
                                     and all(not c.strip() for c in row[count_column + 1:]))
                    if len(row) != len(header) and not tracking_lost:
                        raise FormatError(path, f"line {number}: {len(row)} columns, expected {len(header)}")
                    problem = timecode_problem(row[0])
                    if problem:
                        raise FormatError(path, f"line {number}: {problem}")
                    times.append(row[0])
                    lost.append(tracking_lost)
                    if tracking_lost:
                        values.append([np.nan] * len(index))
                        if max_rows is not None and len(values) >= max_rows:
                            break
                        continue
                    try:
                        values.append([float(row[i]) for i in index])
                    except ValueError:
                        bad = next(row[i] for i in index if not _is_float(row[i]))
                        raise FormatError(path, f"line {number}: {bad!r} is not a number") from None
                    if count_column is not None:
                        counts.add(row[count_column].strip())
                    if max_rows is not None and len(values) >= max_rows:
                        break
        except (OSError, UnicodeDecodeError, csv.Error) as err:
            raise FormatError(path, f"unreadable CSV ({err})") from err
        if not values:
            raise FormatError(path, "no data rows")
        data = np.asarray(values, dtype=np.float32)
        lost_rows = np.asarray(lost, dtype=bool)
        if lost_rows.all():
            raise FormatError(path, f"all {len(lost_rows)} rows are tracking-loss rows (no values)")
        check_finite(path, data[~lost_rows], "channel values")
        info["lost_rows"] = lost_rows
        info["blendshape_count"] = sorted(counts)
        info["value_columns"] = len(columns)
        return data, parse_labels(times), info

    def _fit(self, path: Path, labels: TimecodeLabels) -> GridFit:
        base = self.opts["timecode_fps"]
        try:
            return place_rows(labels, None if base is None else float(base), float(self.opts["jitter"]))
        except NoRateFits as err:
            raise FormatError(path, f"{err}; give --fps to take the rows as consecutive frames") from None

    def load(self, item: SourceItem) -> SourceSequence:
        names = self._resolve_channels()
        base = self._base()
        path = base / item.paths[0]
        frames, times, info = self._read_rows(path, names)
        notes: dict[str, Any] = {
            "timecode_start": _first_timecode(path),
            "value_columns": info["value_columns"],
        }
        count_header = next((h for h in _read_header(path) if h.lower() in _COUNT_COLUMNS), None)
        if count_header is not None:
            notes["blendshape_count_header"] = count_header  # the app's spelling (BlendShapeCount / BlendshapeCount), for export
        if info["blendshape_count"] and info["blendshape_count"] != [str(info["value_columns"])]:
            notes["blendshape_count_column"] = info["blendshape_count"]
        lost = info["lost_rows"]
        if self.opts["fps"] is not None:  # the user's rate: rows are consecutive frames, whatever the timecodes say
            fps = float(self.opts["fps"])
            tc_base = int(self.opts["timecode_fps"] or 60)
            relative = label_seconds(times, tc_base, times.drop_frame_marked and tc_base in DROP_FRAME_BASES)
            if len(relative) > 1:
                try:
                    notes["fps_from_timecode"] = round(self._fit(path, times).measured_rate, 4)
                except FormatError:
                    notes["fps_from_timecode"] = None
            deviation = float(np.abs(relative - np.arange(len(relative)) / fps).max())
            notes["timecode_max_deviation_s"] = deviation
            if deviation > 0.5 / fps:
                notes["timecode_irregular"] = True  # the timecodes disagree with the given rate
            frames, valid = place_frames(frames[~lost], np.flatnonzero(~lost), len(lost))
            if lost.any():
                notes["tracking_loss_rows"] = int(lost.sum())
                notes["fill"] = "linear interpolation between the nearest tracked frames (held at the ends)"
        elif len(times.frame) < 2:
            raise FormatError(path, "one data row: cannot find the frame rate from its timecode; give --fps")
        else:
            fit = self._fit(path, times)
            fps, tc_base = fit.rate, fit.base
            frames, valid, relative = self._place_on_grid(frames, label_seconds(times, fit.base, fit.drop_frame), lost, fit, notes)
        notes["timecode_start_s"] = float(times.seconds_of_day[0] + (times.frame[0] + times.subframe[0]) / tc_base)
        audio = rate = None
        audio_file = item.paths[1] if len(item.paths) > 1 else None
        if audio_file is not None:
            audio, rate = load_audio_16k(base / audio_file)
        elif item.hint("audio_missing"):
            raise FormatError(base / item.hint("audio_missing"), "audio file missing (the other takes of this tree have their .wav)")
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=np.ascontiguousarray(frames),
            fps=fps,
            source_file=item.paths[0],
            source_sha256=sha256_file(path),
            sentence=item.name,
            audio=audio,
            audio_source_rate=rate,
            audio_file=audio_file,
            labels={"take": item.name},
            timestamps=relative,
            notes=notes,
            valid=None if valid.all() else valid,
        )

    @staticmethod
    def _place_on_grid(frames: np.ndarray, seconds: np.ndarray, lost: np.ndarray, fit: GridFit,
                       notes: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Put each row at its fitted frame; frames no row holds (dropped rows, tracking-loss rows)
        are interpolated and marked invalid, so later frames never shift."""
        position = fit.positions
        notes["fps_from_timecode"] = round(fit.measured_rate, 4)
        notes["timecode_base"] = fit.base
        notes["drop_frame"] = fit.drop_frame
        notes["clock_drift_ppm"] = round(1e6 * fit.drift, 1)
        notes["timecode_max_deviation_frames"] = round(fit.max_offgrid, 4)
        notes["timecode_max_deviation_s"] = fit.max_offgrid / fit.measured_rate
        keep = ~lost
        length = fit.n_frames
        placed, valid = place_frames(frames[keep], position[keep], length)
        n_lost, n_dropped = int(lost.sum()), int(length - len(position))
        if n_lost:
            notes["tracking_loss_rows"] = n_lost
        if n_dropped:
            notes["dropped_rows"] = n_dropped  # frames the timecodes skip: no row at all
        if n_lost or n_dropped:
            notes["fill"] = "linear interpolation between the nearest tracked frames (held at the ends)"
        stamps = fit.offset_s + np.arange(length, dtype=np.float64) / fit.measured_rate  # the fitted grid for fills
        stamps[position] = seconds
        return placed, valid, stamps


# ARKit's eyeLook* weights pass 1 at extreme gaze: public takes reach 1.076 (csv/apfel.csv of
# alexdjulin/LiveLinkFace-CSV-Retarget-For-Motionbuilder); every other weight stays in [0, 1].
EYE_LOOK_MAX = 1.2


def _weight_range(name: str) -> tuple[float, float]:
    return (0.0, EYE_LOOK_MAX) if name.startswith("eyeLook") else (0.0, 1.0)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _first_timecode(path: Path) -> str | None:
    with open(path, encoding="utf-8-sig", newline="") as fh:
        reader = csv.reader(fh)
        next(reader, None)
        row = next(reader, None)
    return row[0].strip() if row else None
