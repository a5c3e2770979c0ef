"""Scheme functions of the published split protocols: BIWI, VOCASET, Multiface and the BEAT README split.

Each function maps the protocol's members (:mod:`fdtools.splits.protocols`) onto the sequences of a
table, row by row (:mod:`fdtools.splits.rows`), and reports exactly which members are missing.
"""

from __future__ import annotations

import re
from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import pandas as pd

from fdtools.errors import SplitError
from fdtools.splits import protocols as P
from fdtools.splits.members import format_member
from fdtools.splits.registry import SchemeOutcome
from fdtools.splits.rows import clean_text, iter_rows, natural_sorted, row_duration, row_labels, row_subject


def _assign(
    keys: Mapping[str, Any],
    expected: Mapping[str, Sequence[tuple[Any, str]]],
) -> tuple[dict[str, list[str]], dict[str, list[str]]]:
    """Map protocol keys to sequence names: splits (sorted names) and missing member labels."""
    by_key: dict[Any, list[str]] = defaultdict(list)
    for name, key in keys.items():
        if key is not None:
            by_key[key].append(name)
    splits: dict[str, list[str]] = {}
    missing: dict[str, list[str]] = {}
    for split, members in expected.items():
        found: list[str] = []
        absent: list[str] = []
        for key, label in members:
            names = by_key.get(key)
            if names:
                found.extend(names)
            else:
                absent.append(label)
        splits[split] = natural_sorted(found)
        missing[split] = absent
    return splits, missing


def _absent(expected_subjects: Iterable[str], present: Iterable[str]) -> list[str]:
    have = set(present)
    return [s for s in dict.fromkeys(expected_subjects) if s not in have]


# --- BIWI -----------------------------------------------------------------------------------------

_BIWI_TOKEN = re.compile(r"(?P<e>[eE]?)(?P<n>\d{1,2})")


def biwi_sentence(row: Any) -> tuple[bool, int] | None:
    """(emotional, index 1..40) of a BIWI row: labels, else the sentence token or the name's last token.

    ``e01``..``e40`` are emotional and ``01``..``40`` neutral; a bare 41..80 is FaceXHuBERT's numbering
    of the emotional sentences (index + 40).
    """
    labels = row_labels(row)
    if isinstance(labels.get("emotional"), bool) and labels.get("sentence_index") is not None:
        try:
            return labels["emotional"], int(labels["sentence_index"])
        except (TypeError, ValueError):
            pass
    per_mode = P.BIWI_SENTENCES_PER_MODE
    for token in (clean_text(labels.get("sentence_token")), clean_text(row.get("sentence")), str(row["name"]).rsplit("_", 1)[-1]):
        match = _BIWI_TOKEN.fullmatch(token or "")
        if match is None:
            continue
        n = int(match["n"])
        if match["e"]:
            return (True, n) if 1 <= n <= per_mode else None
        if 1 <= n <= per_mode:
            return False, n
        if per_mode < n <= 2 * per_mode:
            return True, n - per_mode
    return None


def _biwi_label(subject: str, emotional: bool, index: int) -> str:
    return f"{subject}_{'e' if emotional else ''}{index:02d}"


def _biwi_keys(table: pd.DataFrame) -> dict[str, tuple[str, bool, int] | None]:
    keys: dict[str, tuple[str, bool, int] | None] = {}
    for row in iter_rows(table):
        sentence = biwi_sentence(row)
        keys[str(row["name"])] = (row_subject(row), *sentence) if sentence else None
    return keys


def _listed_subjects(table: pd.DataFrame, listed: list[str], key: Any = None) -> list[str]:
    """The store's subject names of the protocol's training subjects, in the order the protocol lists
    them (the reference builds its one-hot style vectors in this order). ``key`` maps a row to the
    listed token (default: the row's subject)."""
    by_token: dict[str, str] = {}
    for row in iter_rows(table):
        by_token.setdefault(str(key(row) if key else row_subject(row)), row_subject(row))
    return [by_token[t] for t in listed if t in by_token]


def _scheme_biwi(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    seen, unseen = params["seen_subjects"], params["unseen_subjects"]
    if set(seen) & set(unseen):
        raise SplitError(f"scheme 'biwi': subjects {sorted(set(seen) & set(unseen))} are both seen and unseen")
    expected: dict[str, list[tuple[Any, str]]] = {}
    for split, (first, last) in P.BIWI_SENTENCE_RANGES.items():
        subjects = unseen if split == "test_b" else seen
        expected[split] = [((s, True, i), _biwi_label(s, True, i)) for s in subjects for i in range(first, last + 1)]
    keys = _biwi_keys(table)
    splits, missing = _assign(keys, expected)
    present = {k[0] for k in keys.values() if k}
    notes: dict[str, Any] = {"absent_subjects": _absent([*seen, *unseen], present)} if _absent([*seen, *unseen], present) else {}
    notes["train_subjects"] = _listed_subjects(table, list(seen))
    return SchemeOutcome(splits, missing, notes=notes)


def _scheme_biwi_facexhubert(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    subjects = params["subjects"]
    expected = {
        split: [((s, e, i), _biwi_label(s, e, i)) for s in subjects for e in (False, True) for i in range(first, last + 1)]
        for split, (first, last) in P.FACEXHUBERT_SENTENCE_RANGES.items()
    }
    keys = _biwi_keys(table)
    splits, missing = _assign(keys, expected)
    absent = _absent(subjects, {k[0] for k in keys.values() if k})
    return SchemeOutcome(splits, missing, notes={"absent_subjects": absent} if absent else {})


# --- VOCASET --------------------------------------------------------------------------------------

_TRAILING_INT = re.compile(r"(\d+)$")


def vocaset_sentence(row: Any) -> int | None:
    """Sentence number of a VOCASET row (``sentence01`` -> 1): labels, sentence column, then name."""
    labels = row_labels(row)
    if labels.get("sentence_index") is not None:
        try:
            return int(labels["sentence_index"])
        except (TypeError, ValueError):
            pass
    for token in (clean_text(row.get("sentence")), str(row["name"]).rsplit("_", 1)[-1]):
        match = _TRAILING_INT.search(token or "")
        if match:
            return int(match[1])
    return None


def _scheme_vocaset(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    groups = {"train": params["train_subjects"], "val": params["val_subjects"], "test": params["test_subjects"]}
    flat = [s for g in groups.values() for s in g]
    if len(set(flat)) != len(flat):
        raise SplitError("scheme 'vocaset': a subject is listed in two splits")
    expected = {
        split: [((s, i), f"{s}_sentence{i:02d}") for s in groups[split] for i in range(first, last + 1)]
        for split, (first, last) in P.VOCASET_SENTENCE_RANGES.items()
    }
    keys: dict[str, Any] = {}
    for row in iter_rows(table):
        index = vocaset_sentence(row)
        keys[str(row["name"])] = (row_subject(row), index) if index is not None else None
    splits, missing = _assign(keys, expected)
    absent = _absent(flat, {k[0] for k in keys.values() if k})
    notes: dict[str, Any] = {"absent_subjects": absent} if absent else {}
    notes["train_subjects"] = _listed_subjects(table, list(groups["train"]))
    return SchemeOutcome(splits, missing, notes=notes)


# --- Multiface ------------------------------------------------------------------------------------

_MULTIFACE_FOLDER = re.compile(r"m--\d+--\d+--(?P<entity>[^-]+)--")
_MULTIFACE_SENTENCE_ID = {s.lower(): i + 1 for i, s in enumerate(P.MULTIFACE_SENTENCES)}


def _entity_key(entity: str) -> str:
    return entity.lstrip("0") or "0"  # "002645310" and "2645310" name the same entity


def multiface_entity(row: Any) -> str:
    """Entity id of a Multiface row: labels ``entity``, the subject (bare or capture folder), the name."""
    labels = row_labels(row)
    for text in (clean_text(labels.get("entity")), clean_text(row.get("subject"))):
        if text:
            match = _MULTIFACE_FOLDER.search(text)
            return match["entity"] if match else text
    name = str(row["name"])
    return name.split("_SEN_", 1)[0] if "_SEN_" in name else name.split("_", 1)[0]


def multiface_sentence_id(row: Any) -> int | None:
    """FaceDiffuser sentence id (1..50) of a Multiface row; None for segments that are not sentences."""
    labels = row_labels(row)
    for text in (clean_text(labels.get("sentence")), clean_text(row.get("sentence")), str(row["name"])):
        if not text:
            continue
        at = text.find("SEN_")
        if at >= 0 and (sid := _MULTIFACE_SENTENCE_ID.get(text[at:].lower())) is not None:
            return sid
    return None


def _scheme_multiface(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    order = params["entity_order"]
    if len(order) != len(P.MULTIFACE_ENTITIES) or len({_entity_key(e) for e in order}) != len(order):
        raise SplitError(
            f"scheme 'multiface': entity_order must list {len(P.MULTIFACE_ENTITIES)} distinct entities (FaceDiffuser ids 1..13), got {len(order)}",
        )
    by_id = {i + 1: e for i, e in enumerate(order)}
    groups = {"train": P.MULTIFACE_SEEN_IDS, "val": P.MULTIFACE_SEEN_IDS, "test_a": P.MULTIFACE_SEEN_IDS, "test_b": P.MULTIFACE_UNSEEN_IDS}
    expected = {
        split: [
            ((_entity_key(by_id[i]), sid), f"{by_id[i]}_{P.MULTIFACE_SENTENCES[sid - 1]}")
            for i in groups[split]
            for sid in range(first, last + 1)
        ]
        for split, (first, last) in P.MULTIFACE_SENTENCE_RANGES.items()
    }
    keys: dict[str, Any] = {}
    for row in iter_rows(table):
        sid = multiface_sentence_id(row)
        keys[str(row["name"])] = (_entity_key(multiface_entity(row)), sid) if sid is not None else None
    splits, missing = _assign(keys, expected)
    present = {k[0] for k in keys.values() if k}
    absent = [f"{e} (id {i})" for i, e in by_id.items() if _entity_key(e) not in present]
    notes: dict[str, Any] = {"subject_ids": {str(i): e for i, e in by_id.items()}, "subject_ids_verified": False}
    # the reference's listed training order is by FaceDiffuser id (2 3 6 7 9 10 11 12 13), not by name
    notes["train_subjects"] = _listed_subjects(table, [_entity_key(by_id[i]) for i in P.MULTIFACE_SEEN_IDS],
                                               key=lambda row: _entity_key(multiface_entity(row)))
    if absent:
        notes["absent_subjects"] = absent
    return SchemeOutcome(splits, missing, notes=notes)


# --- BEAT -----------------------------------------------------------------------------------------

_BEAT_STEM = re.compile(r"(?P<spk>\d+)_(?P<who>[^_]+)_(?P<type>\d+)_(?P<start>\d+)_(?P<end>\d+)")


@dataclass(frozen=True)
class BeatTake:
    """What a BEAT take name ``<speaker>_<name>_<type>_<start>_<end>`` says."""

    speaker: int
    type: int
    start: int
    end: int


def beat_take(row: Any) -> BeatTake | None:
    """Speaker id, type and id range of a BEAT row: labels first, then the take stem in the name."""
    labels = row_labels(row)
    # the fdtools BEAT reader stores the numeric type as "type_token" ("type" is "speech"/"conversation")
    type_value = labels.get("type_token", labels.get("type"))
    try:
        take = BeatTake(int(labels["speaker_id"]), int(type_value), int(labels["take_start"]), int(labels["take_end"]))
    except (KeyError, TypeError, ValueError):
        match = _BEAT_STEM.search(str(row["name"]))
        if match is None:
            return None
        take = BeatTake(int(match["spk"]), int(match["type"]), int(match["start"]), int(match["end"]))
    return take if take.start <= take.end else None


def beat_emotion(row: Any) -> str:
    """Emotion of a take: labels ``emotion``, else the README id ranges; "mixed" if a take spans two."""
    labels = row_labels(row)
    if clean_text(labels.get("emotion")):
        return str(labels["emotion"])
    take = beat_take(row)
    if take is None:
        return "unknown"
    first, last = P.beat_emotion_for_id(take.type, take.start), P.beat_emotion_for_id(take.type, take.end)
    if first is None or last is None:
        return "unknown"
    return first if first == last else "mixed"


def _beat_plan(speaker: int) -> dict[tuple[int, int], str]:
    """(type, id) -> split, or "half" for the 1-hour speakers' halved takes."""
    four_hour = speaker in P.BEAT_FOUR_HOUR_SPEAKERS
    table = P.BEAT_FOUR_HOUR_SPLIT if four_hour else P.BEAT_ONE_HOUR_SPLIT
    plan = {(t, i): split for split, per_type in table.items() for t, ids in per_type.items() for i in ids}
    for t, ids in P.BEAT_EXTRA_TRAIN.get(speaker, {}).items():
        plan.update({(t, i): "train" for i in ids})
    if not four_hour:
        plan.update({(t, i): "half" for t, ids in P.BEAT_ONE_HOUR_HALVED.items() for i in ids})
    return plan


def _scheme_beat_official(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    speakers = params["speakers"] or [*P.BEAT_FOUR_HOUR_SPEAKERS, *P.BEAT_ONE_HOUR_SPEAKERS]
    unknown = sorted(set(speakers) - set(P.BEAT_FOUR_HOUR_SPEAKERS) - set(P.BEAT_ONE_HOUR_SPEAKERS))
    if unknown:
        raise SplitError(f"scheme 'beat-official': the official split has no speaker {unknown} (speakers are 1..30)")
    splits: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    problems: list[str] = []
    covered: set[tuple[int, int, int]] = set()
    halves_placed: set[tuple[int, int, int, str]] = set()
    plans = {s: _beat_plan(s) for s in speakers}
    for row in iter_rows(table):
        take = beat_take(row)
        if take is None or take.speaker not in plans:
            continue
        name, plan = str(row["name"]), plans[take.speaker]
        ids = range(take.start, take.end + 1)
        places = {plan.get((take.type, i)) for i in ids}
        if places == {None}:
            continue  # a type or id the English split does not use
        covered.update((take.speaker, take.type, i) for i in ids)
        if len(places) > 1:
            problems.append(f"take {name!r} spans ids that the split puts in {' and '.join(sorted(map(str, places - {None})))}; left out")
            continue
        place = places.pop()
        if place != "half":
            splits[place].append(name)
            continue
        if take.start != take.end:
            problems.append(f"take {name!r} covers several ids but is one of the halved takes; left out")
            continue
        cut = P.BEAT_HALF_CUT_SECONDS[take.type % 2]
        duration = row_duration(row)
        splits[P.BEAT_HALF_SPLITS["a"]].append(format_member(name, None, cut))
        halves_placed.add((take.speaker, take.type, take.start, "a"))
        if duration is not None and duration <= cut:
            problems.append(f"take {name!r} is {duration:.1f} s long, so its second half (after {cut:g} s) is empty")
            continue
        splits[P.BEAT_HALF_SPLITS["b"]].append(format_member(name, cut, None))
        halves_placed.add((take.speaker, take.type, take.start, "b"))

    missing: dict[str, list[str]] = {"train": [], "val": [], "test": []}
    for speaker, plan in plans.items():
        for (t, i), place in sorted(plan.items()):
            label = f"speaker {speaker} {'S' if t % 2 == 0 else 'C'} {i}"
            if place != "half":
                if (speaker, t, i) not in covered:
                    missing[place].append(label)
                continue
            for half, split in P.BEAT_HALF_SPLITS.items():
                if (speaker, t, i, half) not in halves_placed:
                    missing[split].append(f"{label} ({'first' if half == 'a' else 'second'} half)")
    present = {take.speaker for take in map(beat_take, iter_rows(table)) if take is not None}
    absent = [s for s in speakers if s not in present]
    notes = {"absent_subjects": [f"speaker {s}" for s in absent]} if absent else {}
    return SchemeOutcome({k: natural_sorted(v) for k, v in splits.items()}, missing, problems, notes)
