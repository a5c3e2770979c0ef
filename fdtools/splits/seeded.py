"""Seeded schemes: ``random`` (by subject, sequence or take) and the stratified ``beat-take``.

Units are ordered by ``sha256(seed, salt, unit name)``, so a result depends only on the seed and the
set of names, not on table order, platform or library versions.
"""

from __future__ import annotations

import hashlib
import math
from collections import defaultdict
from typing import Any, Iterable, Mapping, Sequence

import pandas as pd

from fdtools.errors import SplitError
from fdtools.splits.published import beat_emotion, beat_take
from fdtools.splits.registry import DEFAULT_SEED, SchemeOutcome
from fdtools.splits.rows import iter_rows, natural_sorted, row_subject

DEFAULT_RATIOS = (0.8, 0.1, 0.1)



def split_names(ratios: Sequence[float]) -> list[str]:
    """Split names for 2 ratios (train, test) or 3 (train, val, test)."""
    if len(ratios) == 3:
        return ["train", "val", "test"]
    if len(ratios) == 2:
        return ["train", "test"]
    raise SplitError(f"--ratios takes 2 (train,test) or 3 (train,val,test) values, got {len(ratios)}")


def _check_ratios(ratios: Sequence[float]) -> dict[str, float]:
    names = split_names(ratios)
    if any(not math.isfinite(r) or r < 0 for r in ratios):
        raise SplitError(f"ratios must be non-negative numbers, got {list(ratios)}")
    if abs(sum(ratios) - 1.0) > 1e-6:
        raise SplitError(f"ratios must sum to 1, got {list(ratios)} (sum {sum(ratios):g})")
    return {n: float(r) for n, r in zip(names, ratios) if r > 0}


def allocate_counts(n: int, ratios: Mapping[str, float]) -> dict[str, int]:
    """Split ``n`` units by ``ratios`` (largest remainder), giving every split at least one unit.

    Raises:
        SplitError: fewer units than splits.
    """
    names = list(ratios)
    if n < len(names):
        raise SplitError(f"{n} unit(s) cannot fill {len(names)} splits ({', '.join(names)})")
    exact = {k: n * ratios[k] for k in names}
    counts = {k: math.floor(v) for k, v in exact.items()}
    for k in sorted(names, key=lambda k: (-(exact[k] - counts[k]), names.index(k)))[: n - sum(counts.values())]:
        counts[k] += 1
    for k in names:
        if counts[k] == 0:  # take one unit from the largest split
            donor = max(names, key=lambda d: (counts[d], -names.index(d)))
            counts[donor] -= 1
            counts[k] += 1
    return counts


def _seeded_order(items: Iterable[str], seed: int, salt: str = "") -> list[str]:
    """A seeded permutation that depends only on the seed and the names (stable across versions)."""
    def key(item: str) -> str:
        return hashlib.sha256(f"{seed}\x00{salt}\x00{item}".encode()).hexdigest()

    return sorted(dict.fromkeys(items), key=lambda item: (key(item), item))


def _units(table: pd.DataFrame, by: str) -> dict[str, list[str]]:
    """Unit -> sequence names. The store keeps each take whole as one sequence, so a take unit is
    its sequence (readers' ``take`` labels are ids within a speaker or session, not unique keys)."""
    units: dict[str, list[str]] = defaultdict(list)
    for row in iter_rows(table):
        name = str(row["name"])
        units[row_subject(row) if by == "subject" else name].append(name)
    return dict(units)


def _scheme_random(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    ratios = _check_ratios(params["ratios"])
    units = _units(table, params["by"])
    counts = allocate_counts(len(units), ratios)
    order = _seeded_order(units, seed if seed is not None else DEFAULT_SEED, "random")
    splits: dict[str, list[str]] = {}
    at = 0
    for split, count in counts.items():
        splits[split] = natural_sorted(n for unit in order[at : at + count] for n in units[unit])
        at += count
    return SchemeOutcome(splits, notes={"units": params["by"], "unit_counts": counts})


def _scheme_beat_take(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    seed = DEFAULT_SEED if seed is None else seed
    ratios = _check_ratios(params["ratios"])
    speakers, types = set(params["speakers"]), set(params["types"])
    strata: dict[tuple[str, str], list[str]] = defaultdict(list)
    for row in iter_rows(table):
        take_name, info = str(row["name"]), beat_take(row)
        if speakers and (info is None or info.speaker not in speakers):
            continue
        if types and (info is None or info.type not in types):
            continue
        subject = str(info.speaker) if info is not None else row_subject(row)
        strata[(subject, beat_emotion(row))].append(take_name)
    total = sum(len(v) for v in strata.values())
    if total == 0:
        raise SplitError(f"scheme 'beat-take': no take matches speakers={sorted(speakers) or 'all'} types={sorted(types) or 'all'}")
    targets = allocate_counts(total, ratios)
    alloc = _stratified_allocation({k: len(v) for k, v in strata.items()}, targets, seed)
    splits: dict[str, list[str]] = {k: [] for k in targets}
    for stratum, members in sorted(strata.items()):
        order = _seeded_order(members, seed, f"beat-take/{stratum[0]}/{stratum[1]}")
        at = 0
        for split in targets:
            chosen = order[at : at + alloc[stratum][split]]
            splits[split].extend(chosen)
            at += alloc[stratum][split]
    strata_report = {f"{s}/{e}": len(v) for (s, e), v in sorted(strata.items())}
    return SchemeOutcome({k: natural_sorted(v) for k, v in splits.items()}, notes={"strata": strata_report})


def _stratified_allocation(sizes: Mapping[Any, int], targets: Mapping[str, int], seed: int) -> dict[Any, dict[str, int]]:
    """Integer counts per (stratum, split): row sums = stratum sizes, column sums = split targets.

    Starts from the floor of the proportional share and hands out the remaining units by largest
    fractional part (ties in a seeded order), so each cell is within one of its exact share when
    possible.
    """
    total = sum(sizes.values())
    keys = sorted(sizes)
    exact = {(k, s): sizes[k] * targets[s] / total for k in keys for s in targets}
    alloc = {cell: math.floor(v) for cell, v in exact.items()}
    row_left = {k: sizes[k] - sum(alloc[(k, s)] for s in targets) for k in keys}
    col_left = {s: targets[s] - sum(alloc[(k, s)] for k in keys) for s in targets}
    tie = {c: i for i, c in enumerate(_seeded_order([f"{k}|{s}" for k, s in exact], seed, "tie"))}
    for k, s in sorted(exact, key=lambda c: (-(exact[c] - alloc[c]), tie[f"{c[0]}|{c[1]}"])):
        if row_left[k] > 0 and col_left[s] > 0:
            alloc[(k, s)] += 1
            row_left[k] -= 1
            col_left[s] -= 1
    for k in keys:  # rare leftovers: any cell with room in both its row and column
        for s in targets:
            while row_left[k] > 0 and col_left[s] > 0:
                alloc[(k, s)] += 1
                row_left[k] -= 1
                col_left[s] -= 1
    return {k: {s: alloc[(k, s)] for s in targets} for k in keys}


# --- beat-clip: the reference's clip-level split ----------------------------------------------------

BEAT_CLIP_SEED = 42  # random_state of the reference's train_test_split calls


def reference_beat_emotion(take_id: int) -> str:
    """Emotion the reference's beat_split.py gives a speech take id: it tests ``first <= id < last``,
    so the last id of each emotional block (72, 80, ... 118) falls through to neutral."""
    from fdtools.splits.protocols import BEAT_EMOTION_RANGES

    for first, last, emotion in BEAT_EMOTION_RANGES:
        if emotion != "neutral" and first <= take_id < last:
            return emotion
    return "neutral"


def _scheme_beat_clip(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    """FaceDiffuser's BEAT protocol: non-overlapping clips of each take (the tail dropped), split 80/10/10
    at clip level with scikit-learn's stratified ``train_test_split`` on (emotion, speaker): test 0.1,
    then val 1/9 of the rest, both with ``random_state`` = seed (default 42). Clips of one take land
    in different splits, as in the reference (leaky; ``beat-take`` is the leak-free scheme)."""
    from sklearn.model_selection import train_test_split

    from fdtools.splits.members import format_member

    seed = BEAT_CLIP_SEED if seed is None else seed
    clip = float(params["clip_seconds"])
    if clip <= 0:
        raise SplitError(f"scheme 'beat-clip': clip_seconds must be positive, got {clip:g}")
    speakers, types = set(params["speakers"]), set(params["types"])
    clips: list[str] = []
    labels: list[str] = []
    for row in sorted(iter_rows(table), key=lambda r: _take_sort_key(r)):
        info = beat_take(row)
        if info is None or (speakers and info.speaker not in speakers) or (types and info.type not in types):
            continue
        emotion = reference_beat_emotion(info.start) if params["emotions"] == "reference" and info.type % 2 == 0 else beat_emotion(row)
        fps = float(row["fps"])
        n_frames_per_clip = int(round(clip * fps))
        for k in range(int(row["frame_count"]) // n_frames_per_clip):  # the tail under one clip is dropped
            clips.append(format_member(str(row["name"]), k * clip, (k + 1) * clip))
            labels.append(f"{emotion}_{info.speaker}")
    if not clips:
        raise SplitError(f"scheme 'beat-clip': no {clip:g} s clip in takes of speakers={sorted(speakers) or 'all'} types={sorted(types) or 'all'}")
    try:
        rest, test, rest_labels, _ = train_test_split(clips, labels, test_size=0.1, stratify=labels, random_state=seed)
        train, val = train_test_split(rest, test_size=1 / 9, stratify=rest_labels, random_state=seed)
    except ValueError as err:  # a stratum too small to split
        raise SplitError(f"scheme 'beat-clip': cannot stratify {len(clips)} clips by (emotion, speaker): {err}") from None
    strata = {label: labels.count(label) for label in sorted(set(labels))}
    return SchemeOutcome({"train": natural_sorted(train), "val": natural_sorted(val), "test": natural_sorted(test)},
                         notes={"clip_seconds": clip, "clips": len(clips), "strata": strata, "leaky": "clips of one take are spread over splits"})


def _take_sort_key(row: Any) -> tuple:
    """Speaker, then take, as the reference enumerates its clips (its NN runs per speaker across takes)."""
    from fdtools.splits.rows import natural_key

    info = beat_take(row)
    return (info.speaker if info else 0, info.type if info else 0, info.start if info else 0, natural_key(str(row["name"])))
