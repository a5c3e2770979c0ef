"""Member lists of the published split protocols, as constants.

Every list here is copied from the repository or paper cited next to it (see the fdtools reference
``formats.md`` §1.7, §2.2, §3.4–3.5, §4.1 and §4.5 for the revisions read). The scheme functions in
:mod:`fdtools.splits.published` turn these constants into sequence lists; nothing here reads data.
Sentence ranges are inclusive ``(first, last)`` pairs. What describes a dataset itself (its subjects,
sentences, emotion ranges) lives in its reader module under :mod:`fdtools.formats` and is re-exported here.
"""

from __future__ import annotations

# Dataset facts, defined once by their readers and re-exported here for the split protocols.
from fdtools.formats.beat import SPEECH_EMOTION_RANGES, emotion_of_take
from fdtools.formats.biwi import BIWI_SENTENCES_PER_MODE, BIWI_SUBJECTS
from fdtools.formats.multiface import ENTITIES as MULTIFACE_ENTITIES
from fdtools.formats.multiface import SENTENCES as MULTIFACE_SENTENCES
from fdtools.formats.vocaset import VOCASET_SUBJECTS

# --- BIWI ------------------------------------------------------------------------------------------

# FaceFormer / CodeTalker / FaceDiffuser protocol over the emotional sentences only.
# Subjects: FaceFormer README + main.py, CodeTalker config/BIWI/stage2.yaml; ranges: FaceFormer
# data_loader.py (identical in CodeTalker dataset/data_loader.py and FaceDiffuser data_loader.py);
# Test-A / Test-B naming and the 192/24/24/32 counts: the FaceDiffuser paper (Stan et al. 2023).
BIWI_SEEN_SUBJECTS: tuple[str, ...] = ("F2", "F3", "F4", "M3", "M4", "M5")
BIWI_UNSEEN_SUBJECTS: tuple[str, ...] = ("F1", "F5", "F6", "F7", "F8", "M1", "M2", "M6")
BIWI_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 32),
    "val": (33, 36),
    "test_a": (37, 40),
    "test_b": (37, 40),
}

# FaceXHuBERT split: every subject in every split, neutral and emotional sentences. In FaceXHuBERT's
# own numbering train = 1-36 and 41-76, val = 37-38 and 77-78, test = 39-40 and 79-80 (galib360/
# FaceXHuBERT data_loader.py and README), i.e. the same per-mode ranges for 01..40 and e01..e40.
FACEXHUBERT_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 36),
    "val": (37, 38),
    "test": (39, 40),
}

# --- VOCASET ---------------------------------------------------------------------------------------
# TimoBolkart/voca config_parser.py (same lists in FaceFormer main.py defaults and CodeTalker
# config/vocaset/stage2.yaml): VOCASET_SUBJECTS is in that split order, 8 train, 2 val, 2 test.
# Sentence ranges from FaceFormer data_loader.py.
VOCASET_TRAIN_SUBJECTS: tuple[str, ...] = VOCASET_SUBJECTS[:8]
VOCASET_VAL_SUBJECTS: tuple[str, ...] = VOCASET_SUBJECTS[8:10]
VOCASET_TEST_SUBJECTS: tuple[str, ...] = VOCASET_SUBJECTS[10:12]
VOCASET_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 40),
    "val": (21, 40),
    "test": (21, 40),
}

# --- Multiface -------------------------------------------------------------------------------------
# MULTIFACE_ENTITIES: the 13 entities in download_config.json order (fdtools.formats.multiface).
# FaceDiffuser calls its subjects "1".."13"; which entity is which id is UNVERIFIED (its
# preprocess.py numbers subjects with a running counter, probably in directory-listing order).
# fdtools maps id i to the i-th entity of that list by default; the ``entity_order`` parameter of
# the ``multiface`` scheme overrides it. MULTIFACE_SENTENCES: the 50 sentences in FaceDiffuser's id
# order, id = position + 1.

# FaceDiffuser split (README predict example for the subject lists, data_loader.py for the ranges).
MULTIFACE_SEEN_IDS: tuple[int, ...] = (2, 3, 6, 7, 9, 10, 11, 12, 13)
MULTIFACE_UNSEEN_IDS: tuple[int, ...] = (1, 4, 5, 8)
MULTIFACE_SENTENCE_RANGES: dict[str, tuple[int, int]] = {
    "train": (1, 40),
    "val": (41, 45),
    "test_a": (46, 50),
    "test_b": (46, 50),
}

# --- BEAT ------------------------------------------------------------------------------------------
# Official English split, PantoMatrix/BEAT README "Train/val/test split" (ratio 2880:500:500 min).
# Type 0 = English speech ("S" ids 1-118), type 1 = English conversation ("C" ids 1-12).
BEAT_SPEECH_TYPE = 0
BEAT_CONVERSATION_TYPE = 1
BEAT_FOUR_HOUR_SPEAKERS: tuple[int, ...] = (1, 2, 3, 4, 6, 7, 8, 9, 11, 21)
BEAT_ONE_HOUR_SPEAKERS: tuple[int, ...] = (
    5, 10, 12, 13, 14, 15, 16, 17, 18, 19, 20, 22, 23, 24, 25, 26, 27, 28, 29, 30,
)  # fmt: skip

# The first id of each emotional block: 65, 73, 81, 87, 95, 103, 111.
_EMOTION_FIRST_IDS = tuple(first for first, _, emotion in SPEECH_EMOTION_RANGES if emotion != "neutral")


def _ids(*ranges: tuple[int, int] | int) -> tuple[int, ...]:
    out: list[int] = []
    for r in ranges:
        out.extend(range(r[0], r[1] + 1) if isinstance(r, tuple) else [r])
    return tuple(out)


# Whole takes per split: {split: {type: ids}}.
BEAT_FOUR_HOUR_SPLIT: dict[str, dict[int, tuple[int, ...]]] = {
    "train": {
        0: _ids((9, 56), (66, 71), (74, 79), (82, 85), (88, 93), (96, 101), (104, 109), (112, 117)),
        1: _ids((2, 11)),
    },
    "val": {0: _ids((57, 64), 72, 80, 86, 94, 102, 110, 118), 1: _ids(12)},
    "test": {0: _ids((1, 8), *_EMOTION_FIRST_IDS), 1: _ids(1)},
}
BEAT_ONE_HOUR_SPLIT: dict[str, dict[int, tuple[int, ...]]] = {
    "train": {0: _ids((9, 16), 66, 74, 82, 88, 96, 104, 112, 118), 1: _ids(2, 3)},
    "val": {0: _ids((5, 8)), 1: ()},
    "test": {0: _ids((1, 4)), 1: ()},
}
# Speaker 29 also has conversations 0 and 4 in train.
BEAT_EXTRA_TRAIN: dict[int, dict[int, tuple[int, ...]]] = {29: {1: (0, 4)}}
# 1-hour speakers: the first half ("_a") of these takes is test, the second half ("_b") val.
BEAT_ONE_HOUR_HALVED: dict[int, tuple[int, ...]] = {0: _EMOTION_FIRST_IDS, 1: (1,)}
# Where the halves are cut, seconds (PantoMatrix scripts/BEAT_2022 preprocessing.ipynb cut_sequence).
BEAT_HALF_CUT_SECONDS: dict[int, float] = {0: 30.0, 1: 300.0}
BEAT_HALF_SPLITS = {"a": "test", "b": "val"}

# Speech emotion by take id, inclusive ranges (BEAT README; defined in fdtools.formats.beat).
BEAT_EMOTION_RANGES: tuple[tuple[int, int, str], ...] = SPEECH_EMOTION_RANGES


def beat_emotion_for_id(take_type: int, take_id: int) -> str | None:
    """Emotion of a BEAT take id per the README (conversations are neutral); None when out of range."""
    if take_type % 2 == 1:
        return "neutral"
    return emotion_of_take(take_id)


__all__ = [
    "BEAT_CONVERSATION_TYPE",
    "BEAT_EMOTION_RANGES",
    "BEAT_EXTRA_TRAIN",
    "BEAT_FOUR_HOUR_SPEAKERS",
    "BEAT_FOUR_HOUR_SPLIT",
    "BEAT_HALF_CUT_SECONDS",
    "BEAT_HALF_SPLITS",
    "BEAT_ONE_HOUR_HALVED",
    "BEAT_ONE_HOUR_SPEAKERS",
    "BEAT_ONE_HOUR_SPLIT",
    "BEAT_SPEECH_TYPE",
    "BIWI_SEEN_SUBJECTS",
    "BIWI_SENTENCES_PER_MODE",
    "BIWI_SENTENCE_RANGES",
    "BIWI_SUBJECTS",
    "BIWI_UNSEEN_SUBJECTS",
    "FACEXHUBERT_SENTENCE_RANGES",
    "MULTIFACE_ENTITIES",
    "MULTIFACE_SEEN_IDS",
    "MULTIFACE_SENTENCES",
    "MULTIFACE_SENTENCE_RANGES",
    "MULTIFACE_UNSEEN_IDS",
    "VOCASET_SENTENCE_RANGES",
    "VOCASET_SUBJECTS",
    "VOCASET_TEST_SUBJECTS",
    "VOCASET_TRAIN_SUBJECTS",
    "VOCASET_VAL_SUBJECTS",
    "beat_emotion_for_id",
]
