"""BEAT (PantoMatrix) facial blendshapes: ``<root>/<speaker_id>/<take>.json`` + ``<take>.wav``.

A take is named ``<speaker_id>_<name>_<type>_<start>_<end>`` (``2_scott_0_65_65``). The json holds
``names`` (ARKit camelCase) and ``frames[i].weights`` (+ ``time`` in seconds) at 60 fps. Channels are
remapped by name onto :data:`fdtools.rigs.arkit.ARKIT_51` (Apple order without tongueOut; option
``channels=arkit51``) or :data:`~fdtools.rigs.arkit.ARKIT_52` (``arkit52``). Frames are kept at the
native 60 fps; ``time`` becomes the timestamps and is checked against ``index / 60``.

Labels, all parsed from the file name (no lookup tables): speaker id and name, language and type from
the type token (0/1 English speech/conversation, 2/3 Chinese, 4/5 Spanish, 6/7 Japanese), and for
speech the emotion of the take id by the README's *inclusive* ranges (1-64 neutral, 65-72 happiness,
73-80 anger, 81-86 sadness, 87-94 contempt, 95-102 surprise, 103-110 fear, 111-118 disgust).
Conversations are neutral. Annotation files beside the take, or in a sibling
``beat_annotations_english/<speaker_id>/`` tree, are attached: ``.csv`` emotion segments, ``.txt``
semantic segments and the ``words`` tier of a ``.TextGrid``.

The subject of a sequence is the speaker id (``"2"``), which the official split lists use.
"""

from __future__ import annotations

import csv
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import load_audio_16k
from fdtools.errors import FdtoolsDataWarning, FormatError, SourceNotFoundError
from fdtools.untrusted.documents import parse_json
from fdtools.formats.base import (
    DatasetDescription,
    FormatOption,
    FormatReader,
    SourceItem,
    SourceSequence,
    check_finite,
    sha256_file,
)
from fdtools.rigs import name_permutation
from fdtools.rigs.arkit import ARKIT_51, ARKIT_52, arkit_channel_groups, canonicalize_names

FPS = 60.0
TAKE_PATTERN = re.compile(r"^(?P<id>\d+)_(?P<name>[A-Za-z]+)_(?P<type>[0-7])_(?P<start>\d+)_(?P<end>\d+)$")
LANGUAGES = ("en", "zh", "es", "ja")  # type // 2
EMOTIONS = ("neutral", "happiness", "anger", "sadness", "contempt", "surprise", "fear", "disgust")
# Speech take ids of each emotion, inclusive ``(first, last, emotion)`` (BEAT README). FaceDiffuser
# beat_split.py tests ``a <= id < b`` and so labels the last id of each block neutral; this table does not.
SPEECH_EMOTION_RANGES: tuple[tuple[int, int, str], ...] = (
    (1, 64, "neutral"),
    (65, 72, "happiness"),
    (73, 80, "anger"),
    (81, 86, "sadness"),
    (87, 94, "contempt"),
    (95, 102, "surprise"),
    (103, 110, "fear"),
    (111, 118, "disgust"),
)
SPEECH_TAKES = SPEECH_EMOTION_RANGES[-1][1]  # speech ids are 1..118 per speaker
CONVERSATION_TAKES = 12  # conversation ids are 1..12
# Speaker names by 1-based speaker id (PantoMatrix BEAT_2022 preprocessing notebook).
SPEAKER_NAMES: tuple[str, ...] = (
    "wayne", "scott", "solomon", "lawrence", "stewart", "carla", "sophie", "catherine", "miranda", "kieks",
    "nidal", "zhao", "lu", "zhang", "carlos", "jorge", "itoi", "daiki", "jaime", "li",
    "ayana", "luqi", "hailing", "kexin", "goto", "reamey", "yingqing", "tiffnay", "hanieh", "katya",
)  # fmt: skip
ANNOTATION_TREE = "beat_annotations_english"
# More than half a frame between `time` and index / fps is flagged.
TIME_TOLERANCE_S = 0.5 / FPS


def emotion_of_take(take_id: int) -> str | None:
    """Emotion of a speech take id (inclusive README ranges); None outside 1..118."""
    for first, last, label in SPEECH_EMOTION_RANGES:
        if first <= take_id <= last:
            return label
    return None


def parse_take_name(stem: str) -> dict[str, Any] | None:
    """Labels from a take stem, or None when it does not follow ``<id>_<name>_<type>_<start>_<end>``."""
    match = TAKE_PATTERN.match(stem)
    if not match:
        return None
    type_token = int(match["type"])
    start, end = int(match["start"]), int(match["end"])
    kind = "speech" if type_token % 2 == 0 else "conversation"
    labels: dict[str, Any] = {
        "speaker_id": int(match["id"]),
        "speaker_name": match["name"],
        "type_token": type_token,
        "language": LANGUAGES[type_token // 2],
        "type": kind,
        "take": f"{start}_{end}",
        "take_start": start,
        "take_end": end,
    }
    if kind == "conversation":
        emotion: str | None = "neutral"
    else:
        first, last = emotion_of_take(start), emotion_of_take(end)
        emotion = first if first == last else None  # a multi-id take spanning two blocks has no one label
    labels["emotion"] = emotion
    labels["emotion_id"] = EMOTIONS.index(emotion) if emotion else None
    labels["emotional"] = bool(emotion and emotion != "neutral")
    return labels


def _read_rows(path: Path, delimiter: str, min_columns: int) -> list[list[str]]:
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:
            rows = [r for r in csv.reader(fh, delimiter=delimiter)]
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise FormatError(path, f"unreadable annotation file ({err})") from err
    out = []
    for number, row in enumerate(rows, start=1):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) < min_columns:
            raise FormatError(path, f"line {number}: {len(row)} column(s), expected {min_columns}")
        out.append([cell.strip() for cell in row])
    return out


def _float(path: Path, number: int, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise FormatError(path, f"line {number}: {text!r} is not a number") from None


def read_emotion_csv(path: Path) -> list[dict[str, Any]]:
    """Rows ``name,start,end,duration,score`` (no header) as dicts with seconds."""
    segments = []
    for number, row in enumerate(_read_rows(path, ",", 5), start=1):
        start, end, duration = (_float(path, number, v) for v in row[1:4])
        segments.append({"label": row[0], "start": start, "end": end, "duration": duration, "score": _float(path, number, row[4])})
    return segments


def read_semantic_txt(path: Path) -> list[dict[str, Any]]:
    """Tab rows ``name,start,end,duration,score,keywords`` (no header; keywords may be empty)."""
    segments = []
    for number, row in enumerate(_read_rows(path, "\t", 5), start=1):
        start, end, duration = (_float(path, number, v) for v in row[1:4])
        segments.append({
            "label": row[0], "start": start, "end": end, "duration": duration,
            "score": _float(path, number, row[4]), "keywords": row[5] if len(row) > 5 else "",
        })  # fmt: skip
    return segments


_TG_TOKEN = re.compile(r'"((?:[^"]|"")*)"|(<exists>|<absent>)|([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)')


def read_textgrid_tiers(path: Path) -> dict[str, list[list[Any]]]:
    """Interval tiers of a Praat TextGrid (long or short text format): name -> [[xmin, xmax, text], ...].

    Raises FormatError when the file is not a text TextGrid.
    """
    raw = path.read_bytes()
    encoding = "utf-16" if raw[:2] in (b"\xff\xfe", b"\xfe\xff") else "utf-8-sig"
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError as err:
        raise FormatError(path, f"TextGrid is not {encoding} text ({err})") from err
    text = re.sub(r"\[\s*\d*\s*\]", " ", text)  # "item [1]:" / "intervals [3]:" carry no data
    tokens: list[Any] = []
    for match in _TG_TOKEN.finditer(text):
        string, flag, number = match.groups()
        tokens.append(string.replace('""', '"') if string is not None else flag if flag else float(number))
    try:
        if tokens[:2] != ["ooTextFile", "TextGrid"]:
            raise ValueError("missing 'ooTextFile' / 'TextGrid' header")
        pos = 4  # header, xmin, xmax
        if tokens[pos] != "<exists>":
            return {}
        n_tiers, pos = int(tokens[pos + 1]), pos + 2
        tiers: dict[str, list[list[Any]]] = {}
        for _ in range(n_tiers):
            kind, name = tokens[pos], tokens[pos + 1]
            count, pos = int(tokens[pos + 4]), pos + 5
            width = 3 if kind == "IntervalTier" else 2
            entries = [tokens[pos + k * width : pos + (k + 1) * width] for k in range(count)]
            pos += count * width
            if kind == "IntervalTier":
                tiers[str(name)] = [[float(a), float(b), str(t)] for a, b, t in entries]
    except (IndexError, ValueError, TypeError) as err:
        raise FormatError(path, f"malformed TextGrid ({err})") from err
    return tiers


class BeatReader(FormatReader):
    """BEAT facial json + wav takes, remapped by name onto the canonical ARKit channels."""

    name = "beat"
    kind = "rig"
    description = "BEAT facial blendshape takes (<speaker>/<take>.json + .wav), 60 fps ARKit weights"
    options = (
        FormatOption("channels", str, "arkit51", "channel set: 51 ARKit shapes without tongueOut, or all 52",
                     choices=("arkit51", "arkit52")),
        FormatOption("languages", str, "all", "comma list of languages to keep (en,zh,es,ja) or 'all'"),
        FormatOption("types", str, "all", "take types to keep", choices=("speech", "conversation", "all")),
        FormatOption("speakers", str, "all", "comma list of speaker ids to keep, or 'all'"),
    )  # fmt: skip

    def __init__(self, root: str | Path, **options: Any) -> None:
        super().__init__(root, **options)
        if self.opts["channels"] not in ("arkit51", "arkit52"):
            raise ValueError(f"beat: channels must be arkit51 or arkit52, got {self.opts['channels']!r}")
        if self.opts["types"] not in ("speech", "conversation", "all"):
            raise ValueError(f"beat: types must be speech, conversation or all, got {self.opts['types']!r}")
        self._languages = self._parse_list("languages", set(LANGUAGES))
        self._speakers = self._parse_list("speakers", None)

    def _parse_list(self, option: str, allowed: set[str] | None) -> set[str] | None:
        value = str(self.opts[option]).strip()
        if value.lower() in ("", "all"):
            return None
        chosen = {v.strip() for v in value.split(",") if v.strip()}
        if allowed is not None and chosen - allowed:
            raise ValueError(f"beat: unknown {option} {sorted(chosen - allowed)}; choose from {sorted(allowed)}")
        if allowed is None and not all(v.isdigit() for v in chosen):
            raise ValueError(f"beat: {option} must be comma-separated integers, got {value!r}")
        return {str(int(v)) for v in chosen} if allowed is None else chosen

    @property
    def channel_names(self) -> list[str]:
        return list(ARKIT_52 if self.opts["channels"] == "arkit52" else ARKIT_51)

    @classmethod
    def detect(cls, root: Path) -> bool:
        return any(TAKE_PATTERN.match(p.stem) for p in Path(root).glob("*/*.json"))

    def _scan(self) -> tuple[list[tuple[Path, dict[str, Any]]], list[str]]:
        if not self.root.is_dir():
            raise SourceNotFoundError(f"{self.root}: BEAT root folder not found")
        takes, ignored = [], []
        for path in sorted(self.root.glob("*/*.json")):
            labels = parse_take_name(path.stem)
            if labels is None:
                ignored.append(path.relative_to(self.root).as_posix())
                continue
            takes.append((path, labels))
        return takes, ignored

    def describe(self) -> DatasetDescription:
        takes, ignored = self._scan()
        names = self.channel_names
        return DatasetDescription(
            kind="rig",
            fps=FPS,
            units="unitless",
            coordinates="ARKit blendshape weights: 0 = neutral, 1 = full activation",
            source_format=self.name,
            channel_names=names,
            channel_groups=arkit_channel_groups(names),
            channel_ranges={n: (0.0, 1.0) for n in names},
            extra={
                "annotation_type": "arkit_blendshape_weight",
                "channel_order": "ARKit Apple order" + ("" if len(names) == 52 else " without tongueOut"),
                "takes_found": len(takes),
                "ignored_files": ignored[:50],
                "ignored_file_count": len(ignored),
            },
        )

    def _annotation_paths(self, json_path: Path, speaker: str) -> dict[str, Path]:
        stem = json_path.stem
        folders = [json_path.parent, self.root.parent / ANNOTATION_TREE / speaker, self.root / ANNOTATION_TREE / speaker]
        found: dict[str, Path] = {}
        for suffix in (".csv", ".txt", ".TextGrid"):
            for folder in folders:
                candidate = folder / f"{stem}{suffix}"
                if candidate.is_file():
                    found[suffix] = candidate
                    break
        return found

    def _relative(self, path: Path) -> str:
        try:
            return path.relative_to(self.root).as_posix()
        except ValueError:  # the sibling annotation tree lies beside the root
            return Path("..", path.relative_to(self.root.parent)).as_posix()

    def items(self) -> list[SourceItem]:
        takes, _ = self._scan()
        items = []
        for path, labels in takes:
            if self._languages is not None and labels["language"] not in self._languages:
                continue
            if self.opts["types"] != "all" and labels["type"] != self.opts["types"]:
                continue
            if self._speakers is not None and str(labels["speaker_id"]) not in self._speakers:
                continue
            annotations = self._annotation_paths(path, str(labels["speaker_id"]))
            paths = [self._relative(path), self._relative(path.with_suffix(".wav"))]
            info = tuple((f"annotation{suffix}", self._relative(p)) for suffix, p in sorted(annotations.items()))
            items.append(SourceItem(name=path.stem, subject=str(labels["speaker_id"]), paths=tuple(paths), info=info))
        return sorted(items, key=lambda it: it.name)

    def _load_json(self, path: Path) -> tuple[list[str], np.ndarray, np.ndarray | None]:
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError) as err:
            raise FormatError(path, f"unreadable json ({err})") from err
        data = parse_json(text, path)
        if not isinstance(data, dict) or "names" not in data or "frames" not in data:
            raise FormatError(path, "expected an object with 'names' and 'frames'")
        names, frames = data["names"], data["frames"]
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names) or not names:
            raise FormatError(path, "'names' must be a non-empty list of strings")
        if not isinstance(frames, list) or not frames:
            raise FormatError(path, "'frames' is empty")
        weights = np.zeros((len(frames), len(names)), dtype=np.float32)
        times = np.zeros(len(frames), dtype=np.float64)
        has_time = True
        for i, frame in enumerate(frames):
            row = frame.get("weights") if isinstance(frame, dict) else None
            if not isinstance(row, list) or len(row) != len(names):
                got = len(row) if isinstance(row, list) else "no"
                raise FormatError(path, f"frame {i}: {got} weights, expected {len(names)} (one per name)")
            try:
                weights[i] = row
            except (TypeError, ValueError):
                raise FormatError(path, f"frame {i}: weights are not all numbers") from None
            t = frame.get("time")
            if has_time and isinstance(t, (int, float)) and not isinstance(t, bool):
                times[i] = t
            else:
                has_time = False
        check_finite(path, weights, "blendshape weights")
        return names, weights, (times if has_time else None)

    def load(self, item: SourceItem) -> SourceSequence:
        json_path, wav_path = self.root / item.paths[0], self.root / item.paths[1]
        source_names, weights, times = self._load_json(json_path)
        canonical, unknown = canonicalize_names(source_names)
        if unknown:
            raise FormatError(json_path, f"unknown blendshape name(s) {unknown}")
        try:
            index, missing, extra = name_permutation(canonical, self.channel_names)
        except ValueError as err:
            raise FormatError(json_path, f"duplicate blendshape name: {err}") from None
        if missing:
            raise FormatError(json_path, f"missing blendshape(s) {missing} for channels={self.opts['channels']}")
        frames = np.ascontiguousarray(weights[:, index])

        labels = parse_take_name(json_path.stem) or {}
        notes: dict[str, Any] = {}
        if extra:
            notes["dropped_channels"] = extra
        if source_names != list(self.channel_names):
            notes["source_channel_order"] = source_names
        out_of_range = int(((frames < 0.0) | (frames > 1.0)).sum())
        if out_of_range:
            notes["weights_outside_0_1"] = out_of_range
        timestamps = None
        if times is not None:
            timestamps = times
            steps = np.diff(times)
            if steps.size and (steps <= 0).any():
                notes["time_not_increasing_at"] = np.flatnonzero(steps <= 0)[:20].tolist()
            deviation = float(np.abs((times - times[0]) - np.arange(len(times)) / FPS).max())
            notes["time_max_deviation_s"] = deviation
            notes["time_first"] = float(times[0])
            if steps.size:
                notes["fps_from_time"] = float(1.0 / np.median(steps)) if np.median(steps) > 0 else None
            if deviation > TIME_TOLERANCE_S or "time_not_increasing_at" in notes:
                notes["time_irregular"] = True
                warnings.warn(f"{json_path}: 'time' deviates from index/{FPS:g} by up to {deviation:.3f} s",
                              FdtoolsDataWarning, stacklevel=2)  # fmt: skip
        else:
            notes["time_missing"] = True

        if not wav_path.is_file():
            raise FormatError(wav_path, "audio file not found (BEAT takes pair each .json with a .wav)")
        audio, rate = load_audio_16k(wav_path)

        for key, rel in item.info:
            path = Path(os.path.normpath(self.root / rel))  # sibling-tree paths start with ".."
            if key == "annotation.csv":
                labels["emotion_segments"] = read_emotion_csv(path)
            elif key == "annotation.txt":
                labels["semantic_segments"] = read_semantic_txt(path)
            elif key == "annotation.TextGrid":
                labels["textgrid"] = rel
                tiers = read_textgrid_tiers(path)
                words = next((v for k, v in tiers.items() if k.lower() in ("words", "word")), None)
                if words is not None:
                    labels["words"] = [w for w in words if w[2].strip()]
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=frames,
            fps=FPS,
            source_file=item.paths[0],
            source_sha256=sha256_file(json_path),
            sentence=labels.get("take"),
            audio=audio,
            audio_source_rate=rate,
            audio_file=item.paths[1],
            labels=labels,
            timestamps=timestamps,
            notes=notes,
        )
