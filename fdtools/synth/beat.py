"""Synthetic BEAT tree: per-speaker folders of facial json + 16 kHz wav (+ optional annotations).

Layout and formats follow the release (formats.md section 4)::

    <out>/<id>/<id>_<name>_<type>_<start>_<end>.json   {"names": [51 camelCase], "frames": [{"weights", "time"}]}
    <out>/<id>/<id>_<name>_<type>_<start>_<end>.wav    16 kHz mono int16
    <out>/<id>/<stem>.csv       emotion segments: name,start,end,duration,score (no header)
    <out>/<id>/<stem>.txt       semantic segments, tab-separated, 6 columns (no header)
    <out>/<id>/<stem>.TextGrid  Praat long text format, a "words" tier

English speech takes use the v0.2 single-id naming (``2_scott_0_65_65``). Take ids are picked so the
emotion-block boundaries (64/65, 72/73, ..., 118) appear first. The json ``names`` are written in the
presumed BEAT order (alphabetical, :data:`fdtools.rigs.arkit.F51_ORDER`); with ``shuffled_take`` the
first take of the first speaker lists them in a shuffled order (weights permuted to match).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import write_wav
from fdtools.formats.beat import FPS as BEAT_FPS
from fdtools.formats.beat import CONVERSATION_TAKES, SPEAKER_NAMES, SPEECH_TAKES, emotion_of_take
from fdtools.rigs.arkit import F51_ORDER
from fdtools.synth.rig_model import RigStyle, arkit_weights
from fdtools.synth.signals import SpeakerStyle, perform

FPS = BEAT_FPS
SAMPLE_RATE = 16_000
# Emotion-block boundaries first, so even a few takes per speaker cover several labels.
_TAKE_PREFERENCE = (64, 65, 72, 73, 118, 1, 80, 81, 86, 87, 94, 95, 102, 103, 110, 111, 9, 57)

# a quick sample by default; the release's size (30 speakers x 118 one-minute takes) with `--full`
DEFAULTS = dict(subjects=2, sentences=3, seconds=5.0, vertices=None, seed=0)
FULL = dict(subjects=len(SPEAKER_NAMES), sentences=SPEECH_TAKES, seconds=60.0, vertices=None, seed=0)


def take_ids(count: int) -> list[int]:
    """``count`` distinct speech ids in 1..118, boundary ids first, returned sorted."""
    if not 1 <= count <= SPEECH_TAKES:
        raise ValueError(f"BEAT has 1..{SPEECH_TAKES} speech takes per speaker, got {count}")
    order = list(_TAKE_PREFERENCE) + [i for i in range(1, SPEECH_TAKES + 1) if i not in _TAKE_PREFERENCE]
    return sorted(order[:count])


def emotion_of_speech_id(take: int) -> str:
    """Emotion of an English speech take id by the README's inclusive ranges."""
    emotion = emotion_of_take(take)
    if emotion is None:
        raise ValueError(f"speech id {take} is outside 1..{SPEECH_TAKES}")
    return emotion


def _textgrid(duration: float, words: list[tuple[float, float, str]]) -> str:
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0 ", f"xmax = {duration} ",
             "tiers? <exists> ", "size = 1 ", "item []: ", "    item [1]:", '        class = "IntervalTier" ',
             '        name = "words" ', "        xmin = 0 ", f"        xmax = {duration} ",
             f"        intervals: size = {len(words)} "]  # fmt: skip
    for i, (start, end, text) in enumerate(words, start=1):
        lines += [f"        intervals [{i}]:", f"            xmin = {start} ", f"            xmax = {end} ",
                  f'            text = "{text}" ']  # fmt: skip
    return "\n".join(lines) + "\n"


def _write_annotations(folder: Path, stem: str, emotion: str, seconds: float, rng: np.random.Generator) -> None:
    half = round(seconds / 2, 3)
    emotion_rows = [f"{emotion},0.0,{half},{half},1", f"{emotion},{half},{seconds},{round(seconds - half, 3)},1"]
    (folder / f"{stem}.csv").write_text("\n".join(emotion_rows) + "\n", encoding="utf-8")
    semantic = []
    t = 0.5
    while t + 1.0 < seconds:
        start, end = round(t, 3), round(t + 0.8, 3)
        kind = ("deictic", "iconic", "metaphoric", "beat")[int(rng.integers(4))]
        semantic.append(f"{kind}\t{start}\t{end}\t{round(end - start, 3)}\t{int(rng.integers(1, 4))}\tword{len(semantic)}")
        t += float(rng.uniform(2.0, 5.0))
    (folder / f"{stem}.txt").write_text("\n".join(semantic) + ("\n" if semantic else ""), encoding="utf-8")
    words, t = [], 0.0
    vocabulary = ("so", "the", "thing", "is", "we", "really", "like", "talking")
    while t < seconds:
        end = min(seconds, round(t + float(rng.uniform(0.2, 0.6)), 3))
        words.append((round(t, 3), end, vocabulary[int(rng.integers(len(vocabulary)))] if rng.random() < 0.8 else ""))
        t = end
    (folder / f"{stem}.TextGrid").write_text(_textgrid(seconds, words), encoding="utf-8")


def write(
    out: Path,
    *,
    subjects: int = 30,
    sentences: int = 118,
    seconds: float = 60.0,
    vertices: int | None = None,
    seed: int = 0,
    conversation_takes: int = 0,
    shuffled_take: bool = True,
    annotations: bool = True,
) -> dict[str, Any]:
    """Write a synthetic BEAT tree under ``out``; ``sentences`` = English speech takes per speaker.

    ``vertices`` is ignored (rig format). ``conversation_takes`` adds that many English conversation
    takes (type 1, ids 1..12) per speaker. Returns a summary of what was written.
    """
    if not 1 <= subjects <= len(SPEAKER_NAMES):
        raise ValueError(f"BEAT has 1..{len(SPEAKER_NAMES)} speakers, got {subjects}")
    if not 0 <= conversation_takes <= CONVERSATION_TAKES:
        raise ValueError(f"BEAT has 0..{CONVERSATION_TAKES} conversation takes per speaker, got {conversation_takes}")
    out = Path(out)
    rng = np.random.default_rng(seed)
    written: list[str] = []
    shuffled_stem = None
    for index in range(subjects):
        speaker_id, speaker = index + 1, SPEAKER_NAMES[index]
        voice, rig_style = SpeakerStyle.random(rng), RigStyle.random(rng)
        folder = out / str(speaker_id)
        folder.mkdir(parents=True, exist_ok=True)
        takes = [(0, t) for t in take_ids(sentences)] + [(1, t) for t in range(1, conversation_takes + 1)]
        for type_token, take in takes:
            stem = f"{speaker_id}_{speaker}_{type_token}_{take}_{take}"
            perf = perform(seconds, FPS, rng, voice, sample_rate=SAMPLE_RATE)
            names = list(F51_ORDER)
            if shuffled_take and shuffled_stem is None:
                names = [names[i] for i in rng.permutation(len(names))]
                shuffled_stem = stem
            weights = np.round(arkit_weights(perf, rig_style, names).astype(np.float64), 6)
            frames = [{"weights": row.tolist(), "time": round(k / FPS, 6)} for k, row in enumerate(weights)]
            with open(folder / f"{stem}.json", "w", encoding="utf-8") as fh:
                json.dump({"names": names, "frames": frames}, fh, separators=(",", ":"))
            write_wav(folder / f"{stem}.wav", perf.audio, SAMPLE_RATE)
            if annotations:
                emotion = emotion_of_speech_id(take) if type_token == 0 else "neutral"
                _write_annotations(folder, stem, emotion, seconds, rng)
            written.append(f"{speaker_id}/{stem}")
    return {
        "format": "beat",
        "root": str(out),
        "speakers": subjects,
        "takes": len(written),
        "fps": FPS,
        "sample_rate": SAMPLE_RATE,
        "channels": len(F51_ORDER),
        "shuffled_names_take": shuffled_stem,
        "files": written,
    }
