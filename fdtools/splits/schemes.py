"""Split schemes: the registry behind ``fdtools split --scheme NAME``.

A scheme is a name, a one-line description, typed parameters and a pure function from a dataset's
sequence table (:attr:`fdtools.store.Dataset.table`: one row per sequence with ``name``,
``subject``, ``sentence``, ``labels``, ``frame_count``, ``fps``) to ``{split: [member, ...]}``, plus
a report of the protocol members the table lacks. :func:`make_split` runs a scheme and enforces
the rules every split obeys; :func:`fdtools.splits.split_dataset` also writes it into the store.

Members and windows
-------------------
A member is a sequence name, or a time window of one sequence::

    NAME@START:STOP     seconds from the start of the sequence, e.g. ``2_scott_0_65_65@0:30``
    NAME@START:         from START to the end, e.g. ``2_scott_0_65_65@30:``
    NAME@:STOP          from the start to STOP

The store keeps whole takes, never cut into files; a window selects frames
``[round(START * fps), round(STOP * fps))`` of its sequence and the audio aligned to them (frame i
sits at sample ``i * 16000 / fps``; :func:`member_frame_range`, :func:`member_sample_range`). Only ``beat-official`` (the BEAT README's first/second halves of the
1-hour speakers' emotional takes) and split files produce windows.

Rules (enforced by :func:`make_split`, whatever the scheme)
------------------------------------------------------------
* Members the protocol names but the table lacks are reported exactly (``SplitResult.missing``):
  a :class:`~fdtools.errors.FdtoolsDataWarning` by default, a :class:`~fdtools.errors.SplitError`
  with ``strict=True``.
* An empty split is always a :class:`~fdtools.errors.SplitError`.
* No sequence is in two splits, unless every occurrence is a window and the windows do not overlap.
* Seeded schemes order units by ``sha256(seed, unit name)``: the result depends only on the seed
  and the set of names, not on table order, platform or library versions.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from fdtools.errors import SplitError
from fdtools.splits import protocols as P
from fdtools.splits.holdout import _scheme_take_holdout
from fdtools.splits.members import AUDIO_RATE, Member, format_member, member_frame_range, member_sample_range, parse_member
from fdtools.splits.published import (
    BeatTake,
    _scheme_beat_official,
    _scheme_biwi,
    _scheme_biwi_facexhubert,
    _scheme_multiface,
    _scheme_vocaset,
    beat_emotion,
    beat_take,
    biwi_sentence,
    multiface_entity,
    multiface_sentence_id,
    vocaset_sentence,
)
from fdtools.splits.registry import (
    DEFAULT_SEED,
    SchemeOutcome,
    SchemeParameter,
    SplitResult,
    SplitScheme,
    available_schemes,
    get_scheme,
    make_split,
    register_scheme,
)
from fdtools.splits.rows import natural_key
from fdtools.splits.seeded import BEAT_CLIP_SEED, DEFAULT_RATIOS, _scheme_beat_clip, _scheme_beat_take, _scheme_random, allocate_counts, split_names


def _scheme_file(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    from fdtools.splits.split_file import load_split_file, resolve_split_file

    if not params["path"]:
        raise SplitError("scheme 'file' needs a split file (--file F)")
    return resolve_split_file(load_split_file(params["path"]), table)


# --------------------------------------------------------------------------------------------------
# The built-in schemes

_RATIOS = SchemeParameter("ratios", "float_list", list(DEFAULT_RATIOS), "train,val,test fractions (or train,test), summing to 1")

register_scheme(SplitScheme(
    "biwi",
    "BIWI FaceFormer/CodeTalker/FaceDiffuser protocol, emotional sentences: train/val/test_a (6 seen subjects), test_b (8 unseen) = 192/24/24/32",
    _scheme_biwi,
    (
        SchemeParameter("seen_subjects", "str_list", list(P.BIWI_SEEN_SUBJECTS), "training subjects (train, val, test_a)"),
        SchemeParameter("unseen_subjects", "str_list", list(P.BIWI_UNSEEN_SUBJECTS), "unseen subjects (test_b)"),
    ),
))  # fmt: skip
register_scheme(SplitScheme(
    "biwi-facexhubert",
    "BIWI FaceXHuBERT split: all 14 subjects, neutral + emotional; sentences 1-36 / 37-38 / 39-40 of each = 1008/56/56",
    _scheme_biwi_facexhubert,
    (SchemeParameter("subjects", "str_list", list(P.BIWI_SUBJECTS), "subjects (each appears in every split)"),),
))  # fmt: skip
register_scheme(SplitScheme(
    "vocaset",
    "VOCASET voca/FaceFormer split: 8/2/2 subjects with sentences 1-40 / 21-40 / 21-40 = 320/40/40",
    _scheme_vocaset,
    (
        SchemeParameter("train_subjects", "str_list", list(P.VOCASET_TRAIN_SUBJECTS), "train subjects"),
        SchemeParameter("val_subjects", "str_list", list(P.VOCASET_VAL_SUBJECTS), "val subjects"),
        SchemeParameter("test_subjects", "str_list", list(P.VOCASET_TEST_SUBJECTS), "test subjects"),
    ),
))  # fmt: skip
register_scheme(SplitScheme(
    "multiface",
    "Multiface FaceDiffuser split: 9 seen subjects x sentences 1-40 / 41-45 / 46-50, 4 unseen x 46-50 = 360/45/45/20",
    _scheme_multiface,
    (
        SchemeParameter(
            "entity_order", "str_list", list(P.MULTIFACE_ENTITIES),
            "entities for FaceDiffuser subject ids 1..13, in order (default: multiface download_config.json order; the real mapping is UNVERIFIED)",
        ),
    ),
))  # fmt: skip
register_scheme(SplitScheme(
    "beat-official",
    "BEAT README English train/val/test lists by speaker and take id; 1-hour speakers' halved takes as windows (NAME@0:30, NAME@30:)",
    _scheme_beat_official,
    (SchemeParameter("speakers", "int_list", [], "speaker ids to include (default: all 30; e.g. 2,4,6,8 for BEAT-16h)"),),
))  # fmt: skip
register_scheme(SplitScheme(
    "beat-take",
    "BEAT seeded split at take level, stratified by speaker and emotion (no clip leakage)",
    _scheme_beat_take,
    (
        _RATIOS,
        SchemeParameter("speakers", "int_list", [], "speaker ids to include (default: all; FaceDiffuser used 2,4,6,8)"),
        SchemeParameter("types", "int_list", [], "take types to include (default: all; 0 = English speech)"),
    ),
    seeded=True,
))  # fmt: skip
register_scheme(SplitScheme(
    "beat-clip",
    f"BEAT as FaceDiffuser trains it: 10 s clips of speakers 2,4,6,8 English speech, clip-level 80/10/10 stratified on (emotion, speaker), seed {BEAT_CLIP_SEED} (leaky)",
    _scheme_beat_clip,
    (
        SchemeParameter("speakers", "int_list", [2, 4, 6, 8], "speaker ids to include (the paper: 2,4,6,8)"),
        SchemeParameter("types", "int_list", [0], "take types to include (0 = English speech, the paper)"),
        SchemeParameter("clip_seconds", "int", 10, "clip length in seconds; each take's tail under one clip is dropped"),
        SchemeParameter("emotions", "choice", "reference", "stratification emotions: 'reference' (beat_split.py's a <= id < b, "
                        "the last id of each block neutral) or 'readme' (inclusive ranges)", ("reference", "readme")),
    ),
    seeded=True,
    default_seed=BEAT_CLIP_SEED,
))  # fmt: skip
register_scheme(SplitScheme(
    "random",
    "Seeded random split by subject, sequence or take (--by), with --ratios",
    _scheme_random,
    (_RATIOS, SchemeParameter("by", "choice", "subject", "unit kept whole in one split", ("subject", "sequence", "take"))),
    seeded=True,
))  # fmt: skip
register_scheme(SplitScheme(
    "take-holdout",
    "Whole takes held out for test (default: the last take by name), the last --val-seconds of every other take for validation",
    _scheme_take_holdout,
    (
        SchemeParameter("test_takes", "str_list", ["last"], "takes kept whole for test: names, 'last' (the last take by name) or 'none'"),
        SchemeParameter("val_seconds", "int", 10, "seconds at the end of each training take used for validation (0: none)"),
        SchemeParameter("exclude", "str_list", [], "takes left out of every split"),
    ),
))  # fmt: skip
register_scheme(SplitScheme(
    "file",
    "Custom split from a YAML/JSON file (schemas/split-file-v1.schema.json), given with --file",
    _scheme_file,
    (SchemeParameter("path", "str", "", "the split file"),),
))  # fmt: skip


__all__ = [
    "AUDIO_RATE",
    "BeatTake",
    "DEFAULT_RATIOS",
    "DEFAULT_SEED",
    "Member",
    "SchemeOutcome",
    "SchemeParameter",
    "SplitResult",
    "SplitScheme",
    "allocate_counts",
    "available_schemes",
    "beat_emotion",
    "beat_take",
    "biwi_sentence",
    "format_member",
    "get_scheme",
    "make_split",
    "member_frame_range",
    "member_sample_range",
    "multiface_entity",
    "multiface_sentence_id",
    "natural_key",
    "parse_member",
    "register_scheme",
    "split_names",
    "vocaset_sentence",
]
