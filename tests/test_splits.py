"""Split schemes: published protocol counts, determinism, leakage, missing members, split files."""

from __future__ import annotations

import json
import warnings

import pandas as pd
import pytest

from fdtools.errors import FdtoolsDataWarning, SplitError
from fdtools.splits import (
    allocate_counts,
    available_schemes,
    format_member,
    get_scheme,
    load_split_file,
    make_split,
    member_frame_range,
    member_sample_range,
    parse_member,
)
from fdtools.splits import protocols as P
from tests import published_lists as L


# ---------------------------------------------------------------------------------------------- tables


def _table(rows: list[dict]) -> pd.DataFrame:
    for row in rows:
        row.setdefault("sentence", None)
        row.setdefault("labels", {})
        row.setdefault("frame_count", 100)
        row.setdefault("fps", 25.0)
    return pd.DataFrame(rows)


def biwi_table(subjects=L.BIWI_ALL_SUBJECTS, neutral=True, with_labels=True, facexhubert_numbers=False) -> pd.DataFrame:
    rows = []
    for s in subjects:
        for emotional in (False, True) if neutral else (True,):
            for i in range(1, 41):
                token = f"{i + 40:02d}" if facexhubert_numbers and emotional else f"{'e' if emotional else ''}{i:02d}"
                labels = {"emotional": emotional, "sentence_index": i, "sentence_token": token} if with_labels else {}
                rows.append({"name": f"{s}_{token}", "subject": s, "sentence": token if with_labels else None, "labels": labels})
    return _table(rows)


VOCASET_SUBJECTS = (*L.VOCASET_TRAIN_SUBJECTS, *L.VOCASET_VAL_SUBJECTS, *L.VOCASET_TEST_SUBJECTS)


def vocaset_table(subjects=VOCASET_SUBJECTS) -> pd.DataFrame:
    return _table([
        {"name": f"{s}_sentence{i:02d}", "subject": s, "sentence": f"sentence{i:02d}", "fps": 60.0} for s in subjects for i in range(1, 41)
    ])


def multiface_table(entities=L.MULTIFACE_ENTITIES, folder_subjects=False) -> pd.DataFrame:
    rows = []
    for e in entities:
        subject = f"m--20180227--0000--{e}--GHS" if folder_subjects else e
        for sentence in L.MULTIFACE_SENTENCES:
            rows.append({"name": f"{e}_{sentence}", "subject": subject, "sentence": sentence, "fps": 30.0})
        rows.append({"name": f"{e}_E001_Neutral_Eyes_Open", "subject": subject, "sentence": "E001_Neutral_Eyes_Open", "fps": 30.0})
    return _table(rows)


def beat_table(speakers=(2, 5), seconds=60.0, names=None, skip=(), conversation_seconds=600.0) -> pd.DataFrame:
    """v0.2-style English takes: speech ids 1..118 (1 min) and conversation ids 1..12 (10 min) per speaker."""
    rows = []
    for spk in speakers:
        who = (names or {}).get(spk, f"spk{spk}")
        for take_type, ids in ((0, range(1, 119)), (1, range(1, 13))):
            for i in ids:
                name = f"{spk}_{who}_{take_type}_{i}_{i}"
                if name in skip:
                    continue
                emotion = P.beat_emotion_for_id(take_type, i)
                labels = {"speaker_id": spk, "speaker_name": who, "type_token": take_type, "type": "speech" if take_type == 0 else "conversation",
                          "take_start": i, "take_end": i, "emotion": emotion}
                rows.append({"name": name, "subject": str(spk), "labels": labels, "fps": 60.0,
                             "frame_count": int((seconds if take_type == 0 else conversation_seconds) * 60)})
    return _table(rows)


def _quiet_split(table, scheme, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error", FdtoolsDataWarning)  # a complete table must produce no warning
        return make_split(table, scheme, **kwargs)


def _assert_disjoint(splits: dict[str, list[str]]) -> None:
    seen: dict[str, str] = {}
    for split, members in splits.items():
        for m in members:
            assert m not in seen, f"{m} in {seen.get(m)} and {split}"
            seen[m] = split


# ---------------------------------------------------------------------------------------------- BIWI


def test_biwi_protocol_counts_and_membership():
    result = _quiet_split(biwi_table(), "biwi")
    assert result.counts() == {"train": 192, "val": 24, "test_a": 24, "test_b": 32}
    assert result.seed is None and result.missing == {}
    _assert_disjoint(result.splits)
    # every member, against the literal published lists (not the package's constants)
    for split, subjects in (("train", L.BIWI_TRAIN_SUBJECTS), ("val", L.BIWI_TRAIN_SUBJECTS), ("test_a", L.BIWI_TRAIN_SUBJECTS),
                            ("test_b", L.BIWI_TEST_B_SUBJECTS)):
        assert sorted(result.splits[split]) == sorted(f"{s}_e{i:02d}" for s in subjects for i in L.BIWI_SENTENCES[split]), split
    assert not any("_e" not in n for members in result.splits.values() for n in members)  # neutral never used
    assert len(result.unassigned) == 1120 - 272


def test_biwi_parses_names_without_labels():
    result = _quiet_split(biwi_table(with_labels=False), "biwi")
    assert result.counts() == {"train": 192, "val": 24, "test_a": 24, "test_b": 32}


def test_biwi_facexhubert_counts_both_numberings():
    for table in (biwi_table(), biwi_table(with_labels=False, facexhubert_numbers=True)):
        result = _quiet_split(table, "biwi-facexhubert")
        assert result.counts() == {"train": 1008, "val": 56, "test": 56}
        _assert_disjoint(result.splits)
        # every subject appears in every split (FaceXHuBERT's protocol)
        for members in result.splits.values():
            assert {n.split("_")[0] for n in members} == set(L.BIWI_ALL_SUBJECTS)
    numbered = _quiet_split(biwi_table(with_labels=False, facexhubert_numbers=True), "biwi-facexhubert")
    assert set(numbered.splits["test"]) == {f"{s}_{i}" for s in L.BIWI_ALL_SUBJECTS for i in ("39", "40", "79", "80")}


def test_biwi_custom_subject_lists_and_conflict():
    result = _quiet_split(biwi_table(subjects=("F1", "F2")), "biwi", params={"seen_subjects": "F2", "unseen_subjects": ["F1"]})
    assert result.counts() == {"train": 32, "val": 4, "test_a": 4, "test_b": 4}
    with pytest.raises(SplitError, match="both seen and unseen"):
        make_split(biwi_table(), "biwi", params={"seen_subjects": "F1,F2", "unseen_subjects": "F2"})


# ---------------------------------------------------------------------------------------------- VOCASET / Multiface


def test_vocaset_protocol_counts_and_subject_disjointness():
    result = _quiet_split(vocaset_table(), "vocaset")
    assert result.counts() == {"train": 320, "val": 40, "test": 40}
    for split, subjects in (("train", L.VOCASET_TRAIN_SUBJECTS), ("val", L.VOCASET_VAL_SUBJECTS), ("test", L.VOCASET_TEST_SUBJECTS)):
        assert sorted(result.splits[split]) == sorted(f"{s}_sentence{i:02d}" for s in subjects for i in L.VOCASET_SENTENCES[split]), split
    assert "FaceTalk_170811_03275_TA_sentence20" not in result.splits["val"] and "FaceTalk_170811_03275_TA_sentence21" in result.splits["val"]


def test_vocaset_reports_known_missing_sequences():
    table = vocaset_table()
    gone = ["FaceTalk_170811_03274_TA_sentence24", "FaceTalk_170809_00138_TA_sentence32"]  # voca#120
    with pytest.warns(FdtoolsDataWarning, match="FaceTalk_170811_03274_TA_sentence24"):
        result = make_split(table[~table["name"].isin(gone)], "vocaset")
    assert result.missing == {"train": [gone[0]], "test": [gone[1]]}
    assert result.counts() == {"train": 319, "val": 40, "test": 39}
    assert result.record()["missing"] == {"train": 1, "test": 1}


@pytest.mark.parametrize("folder_subjects", [False, True])
def test_multiface_protocol_counts(folder_subjects):
    result = _quiet_split(multiface_table(folder_subjects=folder_subjects), "multiface")
    assert result.counts() == {"train": 360, "val": 45, "test_a": 45, "test_b": 20}
    _assert_disjoint(result.splits)
    # id i is the i-th entity of download_config.json; sentence id j is the j-th FaceDiffuser sentence
    for split, ids in (("train", L.MULTIFACE_TRAIN_IDS), ("val", L.MULTIFACE_TRAIN_IDS), ("test_a", L.MULTIFACE_TRAIN_IDS),
                       ("test_b", L.MULTIFACE_TEST_B_IDS)):
        expected = [f"{L.MULTIFACE_ENTITIES[i - 1]}_{L.MULTIFACE_SENTENCES[j - 1]}" for i in ids for j in L.MULTIFACE_SENTENCE_IDS[split]]
        assert sorted(result.splits[split]) == sorted(expected), split
    assert "002643814_SEN_alfalfa_is_healthy_for_you" in result.splits["train"]  # entity id 2, sentence id 1
    assert "002645310_SEN_youre_boiling_milk_aint_you" in result.splits["test_b"]  # entity id 1, sentence id 50
    assert all("E001" not in n for members in result.splits.values() for n in members)
    assert result.notes["subject_ids_verified"] is False


def test_multiface_entity_order_is_a_parameter():
    order = list(reversed(L.MULTIFACE_ENTITIES))
    result = _quiet_split(multiface_table(), "multiface", params={"entity_order": ",".join(order)})
    assert {n.split("_SEN_")[0] for n in result.splits["test_b"]} == {order[i - 1] for i in (1, 4, 5, 8)}
    assert result.counts() == {"train": 360, "val": 45, "test_a": 45, "test_b": 20}
    with pytest.raises(SplitError, match="13 distinct entities"):
        make_split(multiface_table(), "multiface", params={"entity_order": "1,2,3"})


def test_multiface_sentence_ids_follow_facediffuser_order():
    # the package's id order (used by the reader's sentence_index labels) is FaceDiffuser's, literally
    assert P.MULTIFACE_SENTENCES == L.MULTIFACE_SENTENCES
    # FaceDiffuser sorts by upper-case name, so "_" sorts after letters: "allow" < "all_your"
    assert sorted(L.MULTIFACE_SENTENCES, key=str.upper) == list(L.MULTIFACE_SENTENCES)
    assert P.MULTIFACE_ENTITIES == L.MULTIFACE_ENTITIES


# ---------------------------------------------------------------------------------------------- BEAT


def test_beat_official_four_and_one_hour_speakers():
    result = _quiet_split(beat_table(speakers=(2, 5)), "beat-official", params={"speakers": "2,5"})
    by = {k: [parse_member(m) for m in v] for k, v in result.splits.items()}
    four = {k: [m for m in v if m.name.startswith("2_")] for k, v in by.items()}
    one = {k: [m for m in v if m.name.startswith("5_")] for k, v in by.items()}
    # 4-hour speaker: every English take is in exactly one split (118 speech + 12 conversation)
    assert {k: len(v) for k, v in four.items()} == {"train": 98, "val": 16, "test": 16}
    assert not any(m.is_window for v in four.values() for m in v)
    assert parse_member("2_spk2_0_72_72") in four["val"] and parse_member("2_spk2_0_65_65") in four["test"]
    assert parse_member("2_spk2_1_12_12") in four["val"] and parse_member("2_spk2_1_1_1") in four["test"]
    # 1-hour speaker: halves of the emotional first takes and of conversation 1 as windows
    assert {k: len(v) for k, v in one.items()} == {"train": 18, "val": 12, "test": 12}
    assert sum(m.is_window for m in one["test"]) == 8 and sum(m.is_window for m in one["val"]) == 8
    assert "5_spk5_0_65_65@:30" in result.splits["test"] and "5_spk5_0_65_65@30:" in result.splits["val"]
    assert "5_spk5_1_1_1@:300" in result.splits["test"] and "5_spk5_1_1_1@300:" in result.splits["val"]
    assert "5_spk5_0_118_118" in result.splits["train"] and "5_spk5_0_17_17" in result.unassigned


def test_beat_official_reports_absent_speakers_and_takes():
    table = beat_table(speakers=(2,), skip={"2_spk2_0_30_30"})
    with pytest.warns(FdtoolsDataWarning) as caught:
        result = make_split(table, "beat-official")
    message = str(caught[0].message)
    assert "speaker 2 S 30" in result.missing["train"]
    assert "speaker 1 S 1" in result.missing["test"] and "speaker 5 S 65 (first half)" in result.missing["test"]
    assert "speaker 29 C 0" in result.missing["train"]
    assert message.startswith("scheme 'beat-official': subjects absent from the dataset: speaker 1, speaker 3,")
    with pytest.raises(SplitError, match="--strict"):
        make_split(table, "beat-official", strict=True)


def test_beat_official_short_halved_take_has_no_second_half():
    table = beat_table(speakers=(5,), seconds=20.0)
    with pytest.warns(FdtoolsDataWarning, match="20.0 s long"):
        result = make_split(table, "beat-official", params={"speakers": [5]})
    assert "5_spk5_0_65_65@:30" in result.splits["test"]
    assert not any(m.startswith("5_spk5_0_65_65") for m in result.splits["val"])
    assert "speaker 5 S 65 (second half)" in result.missing["val"]


def test_beat_official_rejects_unknown_speaker():
    with pytest.raises(SplitError, match="no speaker"):
        make_split(beat_table(), "beat-official", params={"speakers": "31"})


def test_beat_labels_from_the_real_reader_parse():
    beat = pytest.importorskip("fdtools.formats.beat")
    stem = "5_kieks_0_65_65"
    labels = beat.parse_take_name(stem)  # the labels the BEAT reader stores ("type" is a word there)
    real = _table([{"name": stem, "subject": "5", "labels": labels, "fps": 60.0, "frame_count": 3600}])
    table = pd.concat([real, beat_table(speakers=(5,))[lambda t: t["name"] != "5_spk5_0_65_65"]], ignore_index=True)
    result = _quiet_split(table, "beat-official", params={"speakers": "5"})
    assert f"{stem}@:30" in result.splits["test"] and f"{stem}@30:" in result.splits["val"]


def test_beat_take_is_stratified_deterministic_and_take_level():
    table = beat_table(speakers=(2, 4, 6, 8))
    result = _quiet_split(table, "beat-take", seed=42, params={"types": "0"})
    assert result.seed == 42
    counts = result.counts()
    assert counts == {"train": 378, "val": 47, "test": 47}  # 4 x 118 speech takes, 80/10/10
    _assert_disjoint(result.splits)
    emotions = {r["name"]: (r["subject"], r["labels"]["emotion"]) for _, r in table.iterrows()}
    for speaker in ("2", "4", "6", "8"):  # every speaker's neutral takes are spread over all splits
        for split in ("train", "val", "test"):
            assert any(emotions[n] == (speaker, "neutral") for n in result.splits[split])
    # each (speaker, emotion) stratum is split close to 80/10/10 (within one take of its share)
    used = [n for members in result.splits.values() for n in members]
    assert len(used) == 472 and all(n.split("_")[2] == "0" for n in used)
    for stratum in {emotions[n] for n in used}:
        size = sum(1 for n in used if emotions[n] == stratum)
        in_test = sum(1 for n in result.splits["test"] if emotions[n] == stratum)
        assert abs(in_test - 0.1 * size) <= 1
    again = _quiet_split(table.sample(frac=1.0, random_state=1), "beat-take", seed=42, params={"types": [0]})
    assert again.splits == result.splits  # independent of table order
    other = _quiet_split(table, "beat-take", seed=7, params={"types": "0"})
    assert other.splits != result.splits and other.counts() == counts


# ---------------------------------------------------------------------------------------------- random


def test_random_by_subject_keeps_subjects_whole():
    table = vocaset_table()
    result = _quiet_split(table, "random", params={"by": "subject", "ratios": "0.5,0.25,0.25"}, seed=3)
    subjects = {k: {n.rsplit("_", 1)[0] for n in v} for k, v in result.splits.items()}
    assert [len(subjects[k]) for k in ("train", "val", "test")] == [6, 3, 3]
    assert not (subjects["train"] & subjects["val"] or subjects["train"] & subjects["test"] or subjects["val"] & subjects["test"])
    assert result.counts() == {"train": 240, "val": 120, "test": 120}


def test_random_is_deterministic_and_seed_dependent():
    table = biwi_table(neutral=False)
    a = _quiet_split(table, "random", params={"by": "sequence"}, seed=1)
    b = _quiet_split(table.iloc[::-1].reset_index(drop=True), "random", params={"by": "sequence"}, seed=1)
    c = _quiet_split(table, "random", params={"by": "sequence"}, seed=2)
    assert a.splits == b.splits and a.splits != c.splits
    assert a.counts() == {"train": 448, "val": 56, "test": 56}
    _assert_disjoint(a.splits)
    take = _quiet_split(table, "random", params={"by": "take", "ratios": [0.9, 0.1]}, seed=1)
    assert take.counts() == {"train": 504, "test": 56}


def test_random_default_seed_is_recorded():
    result = _quiet_split(biwi_table(neutral=False), "random")
    assert result.seed == 0 and result.params["by"] == "subject" and result.params["ratios"] == [0.8, 0.1, 0.1]


@pytest.mark.parametrize(
    "params, message",
    [
        ({"ratios": "0.5,0.4"}, "sum to 1"),
        ({"ratios": "1"}, "2 \\(train,test\\) or 3"),
        ({"ratios": "0.9,0.2,-0.1"}, "non-negative"),
        ({"ratios": "a,b"}, "cannot read"),
        ({"by": "speaker"}, "must be one of"),
        ({"shuffle": "yes"}, "no parameter shuffle"),
    ],
)
def test_random_bad_parameters(params, message):
    with pytest.raises(SplitError, match=message):
        make_split(biwi_table(neutral=False), "random", params=params)


def test_too_few_units_for_the_splits():
    with pytest.raises(SplitError, match="2 unit\\(s\\) cannot fill 3 splits"):
        make_split(biwi_table(subjects=("F1", "F2")), "random", params={"by": "subject"})


def test_fixed_protocol_takes_no_seed():
    with pytest.raises(SplitError, match="takes no seed"):
        make_split(biwi_table(), "biwi", seed=1)


def test_allocate_counts():
    assert allocate_counts(10, {"train": 0.8, "val": 0.1, "test": 0.1}) == {"train": 8, "val": 1, "test": 1}
    assert allocate_counts(14, {"train": 0.8, "val": 0.1, "test": 0.1}) == {"train": 11, "val": 2, "test": 1}
    assert allocate_counts(4, {"train": 0.8, "val": 0.1, "test": 0.1}) == {"train": 2, "val": 1, "test": 1}
    assert sum(allocate_counts(37, {"a": 0.33, "b": 0.33, "c": 0.34}).values()) == 37


# ---------------------------------------------------------------------------------------------- missing / empty


def test_missing_members_warn_by_default_and_fail_with_strict():
    table = biwi_table()
    table = table[~table["name"].isin(["F2_e05", "M5_e40"]) & (table["subject"] != "F1")]
    with pytest.warns(FdtoolsDataWarning) as caught:
        result = make_split(table, "biwi")
    assert result.missing == {"train": ["F2_e05"], "test_a": ["M5_e40"], "test_b": ["F1_e37", "F1_e38", "F1_e39", "F1_e40"]}
    text = str(caught[0].message)
    assert "1 of 192 train members missing: F2_e05" in text and "subjects absent from the dataset: F1" in text
    with pytest.raises(SplitError, match="F2_e05"):
        make_split(table, "biwi", strict=True)


def test_empty_split_is_an_error_even_without_strict():
    table = biwi_table(subjects=L.BIWI_TRAIN_SUBJECTS)  # no unseen subject: test_b would be empty
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FdtoolsDataWarning)
        with pytest.raises(SplitError, match="split 'test_b' is empty: none of its 32 members is in the dataset"):
            make_split(table, "biwi")
    with pytest.warns(FdtoolsDataWarning, match="subjects absent from the dataset: FaceTalk_170811_03275_TA"):
        with pytest.raises(SplitError, match="split 'val' is empty: none of its 40 members is in the dataset; 'test' is empty"):
            make_split(vocaset_table(subjects=L.VOCASET_TRAIN_SUBJECTS), "vocaset", strict=False)


def test_wrong_dataset_gets_a_short_error():
    with pytest.raises(SplitError, match="no sequence of the dataset belongs to this protocol .* its subjects: F1, F2"):
        make_split(biwi_table(subjects=("F1", "F2")), "vocaset", dataset="biwi")


def test_unknown_scheme_and_bad_table():
    with pytest.raises(SplitError, match="unknown split scheme 'nope'; known: biwi"):
        get_scheme("nope")
    with pytest.raises(SplitError, match="lacks column"):
        make_split(pd.DataFrame({"file": ["a"]}), "random")
    with pytest.raises(SplitError, match="duplicate names"):
        make_split(pd.DataFrame({"name": ["a", "a"], "subject": ["s", "s"]}), "random")


def test_registry_lists_every_scheme_with_a_description():
    names = [s.name for s in available_schemes()]
    assert names == ["biwi", "biwi-facexhubert", "vocaset", "multiface", "beat-official", "beat-take", "beat-clip", "random", "take-holdout", "file"]
    assert all(s.description and "\n" not in s.description for s in available_schemes())


# ---------------------------------------------------------------------------------------------- members / windows


def test_member_syntax_round_trip_and_ranges():
    assert parse_member("a_b") == parse_member("a_b@0:") and not parse_member("a_b").is_window
    m = parse_member("2_scott_0_65_65@30:")
    assert (m.name, m.start, m.stop) == ("2_scott_0_65_65", 30.0, None)
    assert str(parse_member("x@:12.5")) == "x@:12.5" and format_member("x", 1.0, 2.5) == "x@1:2.5"
    assert member_frame_range("x@:30", fps=60.0, n_frames=3600) == (0, 1800)
    assert member_frame_range("x@30:", fps=60.0, n_frames=3600) == (1800, 3600)
    assert member_frame_range("x@30:90", fps=60.0, n_frames=3600) == (1800, 3600)  # clipped
    assert member_frame_range("x", fps=25.0, n_frames=7) == (0, 7)
    assert member_sample_range("x@30:", fps=60.0, n_frames=3600, n_samples=960_010) == (480_000, 960_010)
    assert member_sample_range("x@:30", fps=60.0, n_frames=3600, n_samples=960_010) == (0, 480_000)
    for bad in ("x@5:3", "x@a:b", "@1:2", "x@1"):
        with pytest.raises(SplitError, match="bad split member"):
            parse_member(bad)


# ---------------------------------------------------------------------------------------------- split files


def _write(path, text):
    path.write_text(text)
    return path


def test_split_file_yaml_with_subjects_sequences_and_windows(tmp_path):
    table = beat_table(speakers=(2, 4))
    path = _write(tmp_path / "split.yaml", """
version: 1
name: my-split
dataset: beat
splits:
  train:
    subjects: ["2"]
  val: [4_spk4_0_1_1, 4_spk4_0_2_2]
  test:
    sequences: [4_spk4_0_3_3@0:30, "4_spk4_0_3_3@30:"]
""")
    result = _quiet_split(table, "file", params={"path": str(path)}, dataset="beat")
    assert result.counts() == {"train": 130, "val": 2, "test": 2}
    assert result.notes["name"] == "my-split" and len(result.notes["file_sha256"]) == 64
    assert result.splits["test"] == ["4_spk4_0_3_3@0:30", "4_spk4_0_3_3@30:"]
    with pytest.raises(SplitError, match="for dataset 'beat'"):
        make_split(table, "file", params={"path": str(path)}, dataset="biwi")


def test_split_file_keeps_numeric_looking_names_as_strings(tmp_path):
    table = _table([{"name": n, "subject": "1"} for n in ("1_01", "1_02", "01", "yes")])
    path = _write(tmp_path / "split.yml", "version: 1\nsplits:\n  train: [1_01, 01]\n  test: [1_02, yes]\n")
    result = _quiet_split(table, "file", params={"path": str(path)})
    assert result.splits == {"train": ["01", "1_01"], "test": ["1_02", "yes"]}


def test_split_file_json_and_missing_members(tmp_path):
    table = biwi_table(subjects=("F1", "F2"), neutral=False)
    path = _write(tmp_path / "split.json", json.dumps({"version": 1, "splits": {"train": {"subjects": ["F2", "M9"]}, "test": ["F1_e01", "F1_e99"]}}))
    with pytest.warns(FdtoolsDataWarning, match="subject M9"):
        result = make_split(table, "file", params={"path": str(path)})
    assert result.missing == {"train": ["subject M9"], "test": ["F1_e99"]}
    assert result.counts() == {"train": 40, "test": 1}
    with pytest.raises(SplitError, match="F1_e99"):
        make_split(table, "file", params={"path": str(path)}, strict=True)


@pytest.mark.parametrize(
    "text, message",
    [
        ("splits:\n  train: [a]\n", "'version' is a required property"),
        ("version: 2\nsplits:\n  train: [a]\n", "version: 1 was expected"),
        ("version: 1\nsplits:\n  train: a\n", "splits/train"),
        ("version: 1\nsplits:\n  train: []\n", "splits/train"),
        ("version: 1\nsplits: {}\n", "should be non-empty|does not have enough properties"),
        ("version: 1\nsplits:\n  train: [a@x:y]\n", "splits/train/0"),
        ("version: 1\nsplit:\n  train: [a]\n", "Additional properties"),
        ("version: 1\nsplits:\n  train: [a, a]\n", "non-unique"),
        ("version: 1\nsplits:\n  train: {people: [a]}\n", "splits/train"),
        ("version: 1\nsplits:\n  train: [a]\n  train: [b]\n", "duplicate key 'train'"),
        ("version: 1\nsplits: [\n", "not valid YAML"),
        ("version: 1\nsplits:\n  test:\n    - x@30:\n", "quote the window 'x@30:'"),
        ("- just a list\n", "is not of type 'object'"),
    ],
)
def test_split_file_schema_errors(tmp_path, text, message):
    path = _write(tmp_path / "bad.yaml", text)
    with pytest.raises(SplitError, match=message) as info:
        load_split_file(path)
    assert str(path) in str(info.value)


def test_split_file_no_code_execution(tmp_path):
    path = _write(tmp_path / "evil.yaml", "version: 1\nsplits:\n  train: !!python/object/apply:os.system ['echo hi']\n")
    with pytest.raises(SplitError, match="not valid YAML"):
        load_split_file(path)


def test_split_file_missing_and_overlapping(tmp_path):
    with pytest.raises(SplitError, match="not found"):
        load_split_file(tmp_path / "absent.yaml")
    table = biwi_table(subjects=("F1",), neutral=False)
    path = _write(tmp_path / "leak.yaml", "version: 1\nsplits:\n  train: [F1_e01, F1_e02]\n  test: [F1_e02]\n")
    with pytest.raises(SplitError, match="'F1_e02' is in test and train \\(leakage\\)"):
        make_split(table, "file", params={"path": str(path)})
    path = _write(tmp_path / "windows.yaml", "version: 1\nsplits:\n  train: [F1_e01@0:2.5]\n  test: ['F1_e01@2:']\n")
    with pytest.raises(SplitError, match="overlap"):
        make_split(table, "file", params={"path": str(path)})
    path = _write(tmp_path / "late.yaml", "version: 1\nsplits:\n  train: [F1_e02]\n  test: ['F1_e01@10:']\n")
    with pytest.warns(FdtoolsDataWarning, match="starts after the end of its 4.00 s sequence"):  # 100 frames at 25 fps
        with pytest.raises(SplitError, match="split 'test' is empty"):
            make_split(table, "file", params={"path": str(path)})


def test_beat_take_filters_and_no_match():
    table = beat_table(speakers=(2, 4))
    result = _quiet_split(table, "beat-take", params={"speakers": "4", "types": "1", "ratios": "0.5,0.5"})
    assert result.counts() == {"train": 6, "test": 6}
    assert all(n.startswith("4_spk4_1_") for v in result.splits.values() for n in v)
    with pytest.raises(SplitError, match="no take matches speakers=\\[9\\]"):
        make_split(table, "beat-take", params={"speakers": "9"})


# ------------------------------------------------------------------------------------- take-holdout


def facegood_like_table(seconds=(110.0, 112.0, 111.9, 112.6, 112.8)) -> pd.DataFrame:
    return _table([{"name": f"1114_2_{i:02d}", "subject": "shirley", "frame_count": int(s * 30), "fps": 30.0}
                   for i, s in enumerate(seconds, start=1)])


def test_take_holdout_keeps_the_last_take_whole_and_validates_on_the_tails():
    result = make_split(facegood_like_table(), "take-holdout")
    assert result.splits["test"] == ["1114_2_05"]
    assert result.splits["train"] == ["1114_2_01@:100", "1114_2_02@:102", "1114_2_03@:101.9", "1114_2_04@:102.6"]
    assert result.splits["val"] == ["1114_2_01@100:", "1114_2_02@102:", "1114_2_03@101.9:", "1114_2_04@102.6:"]
    for train, val in zip(result.splits["train"], result.splits["val"]):  # train and val of a take meet without overlap
        assert member_frame_range(train, 30.0, 3360)[1] == member_frame_range(val, 30.0, 3360)[0]


def test_take_holdout_named_none_excluded_and_short_takes():
    table = facegood_like_table()
    named = make_split(table, "take-holdout", params={"test_takes": "1114_2_02", "exclude": "1114_2_05"})
    assert named.splits["test"] == ["1114_2_02"] and not any(m.startswith("1114_2_05") for s in named.splits.values() for m in s)
    everything = make_split(table, "take-holdout", params={"test_takes": "none", "val_seconds": 0})
    assert everything.splits == {"train": [f"1114_2_{i:02d}" for i in range(1, 6)]}
    with pytest.warns(FdtoolsDataWarning, match="1114_2_01: 15.0 s is too short to give 10 s to validation"):
        short = make_split(facegood_like_table((15.0, 60.0)), "take-holdout", params={"test_takes": "none"})
    assert short.splits["train"] == ["1114_2_01", "1114_2_02@:50"]
    with pytest.raises(SplitError, match="both held out for test and excluded"):
        make_split(table, "take-holdout", params={"test_takes": "1114_2_02", "exclude": "1114_2_02"})
    with pytest.raises(SplitError, match=r"no test take \['9999'\] in the dataset"):
        make_split(table, "take-holdout", params={"test_takes": "9999"})
