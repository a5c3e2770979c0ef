"""``fdtools split`` against real stores written with the store writer; windows read from whole takes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import fdtools
from fdtools.cli import app
from fdtools.formats.base import DatasetDescription, SourceSequence
from fdtools.splits import member_frame_range, member_sample_range
from fdtools.splits import protocols as P
from tests import published_lists as L
from fdtools.store import DatasetWriter

runner = CliRunner()
V = 4  # vertices per toy mesh


def _biwi(store: Path, subjects=L.BIWI_ALL_SUBJECTS) -> None:
    desc = DatasetDescription(
        kind="vertex", fps=25.0, units="unknown", source_format="biwi", n_vertices=V, faces=np.array([[0, 1, 2], [1, 2, 3]]),
        topology_id="toy_4", templates={s: np.zeros((V, 3), np.float32) for s in subjects},
    )
    with DatasetWriter(store, "biwi", desc, provenance={"command": "test"}) as writer:
        for s in subjects:
            for i in range(1, 41):
                token = f"e{i:02d}"
                writer.add(SourceSequence(
                    name=f"{s}_{token}", subject=s, sentence=token, frames=np.full((5, 3 * V), i, np.float32), fps=25.0,
                    source_file=f"faces/{s}/{token}", source_sha256=f"{i:064x}", audio=np.zeros(3200, np.float32), audio_source_rate=44100,
                    labels={"emotional": True, "sentence_token": token, "sentence_index": i},
                ))


BEAT_TAKES = [(0, i) for i in (1, 2, 5, 6, 9, 10, 17, 65, 66)] + [(1, 1), (1, 2)]


def _beat(store: Path, speaker: int = 5) -> None:
    names = ["jawOpen", "mouthClose", "eyeBlinkLeft", "browInnerUp"]
    desc = DatasetDescription(kind="rig", fps=60.0, units="unitless", source_format="beat", channel_names=names, channel_groups={"mouth": names[:2]})
    with DatasetWriter(store, "beat", desc, provenance={"command": "test"}) as writer:
        for take_type, i in BEAT_TAKES:
            seconds = 40 if take_type == 0 else 310
            n = seconds * 60
            frames = np.repeat(np.arange(n, dtype=np.float32)[:, None], len(names), axis=1)  # value = frame index
            audio = (np.arange(n * 16000 // 60) % 997).astype(np.float32) / 997.0
            writer.add(SourceSequence(
                name=f"{speaker}_kieks_{take_type}_{i}_{i}", subject=str(speaker), frames=frames, fps=60.0, source_file=f"{speaker}/{i}.json",
                source_sha256=f"{i:064x}", audio=audio, audio_source_rate=16000, timestamps=np.arange(n) / 60.0,
                labels={"speaker_id": speaker, "speaker_name": "kieks", "type_token": take_type, "take_start": i, "take_end": i,
                        "type": "speech" if take_type == 0 else "conversation", "emotion": P.beat_emotion_for_id(take_type, i)},
            ))


@pytest.fixture(scope="module")
def biwi_store(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("biwi") / "store.zarr"
    _biwi(path)
    return path


def _run(*args: str):
    return runner.invoke(app, [str(a) for a in args])


def _json(result) -> dict:
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_list_shows_every_scheme_with_a_description():
    result = _run("split", "--list")
    assert result.exit_code == 0, result.output
    for name in ("biwi", "biwi-facexhubert", "vocaset", "multiface", "beat-official", "beat-take", "random", "file"):
        assert name in result.stdout
    schemes = _json(_run("split", "--list", "--json"))
    assert {s["name"]: s["seeded"] for s in schemes}["random"] is True
    assert [p["name"] for p in next(s for s in schemes if s["name"] == "multiface")["parameters"]] == ["entity_order"]


def test_biwi_protocol_written_into_a_real_store(biwi_store, tmp_path):
    out = _json(_run("split", biwi_store, "--scheme", "biwi", "--json"))  # one dataset: --dataset may be left out
    assert out["counts"] == {"train": 192, "val": 24, "test_a": 24, "test_b": 32}
    assert out["written"] is True and out["stored_as"] == "biwi" and out["seed"] is None and out["missing"] == {}
    assert out["summary"]["test_b"]["subjects"] == 8 and out["summary"]["train"]["subjects"] == 6
    ds = fdtools.open_store(biwi_store)["biwi"]
    assert ds.splits["biwi"]["test_a"] == sorted(f"{s}_e{i}" for s in L.BIWI_TRAIN_SUBJECTS for i in (37, 38, 39, 40))
    info = ds.split_info("biwi")
    assert info["params"]["scheme"] == "biwi" and info["params"]["parameters"]["seen_subjects"] == list(L.BIWI_TRAIN_SUBJECTS)
    first_hash = info["hash"]
    _json(_run("split", biwi_store, "--scheme", "biwi", "--dataset", "biwi", "--json"))
    assert fdtools.open_store(biwi_store)["biwi"].split_info("biwi")["hash"] == first_hash  # deterministic
    summary = _json(_run("info", biwi_store, "--json"))
    assert summary["datasets"][0]["splits"]["biwi"] == {"train": 192, "val": 24, "test_a": 24, "test_b": 32}


def test_random_seeded_split_by_subject(biwi_store):
    args = ("split", biwi_store, "--scheme", "random", "--by", "subject", "--ratios", "0.5,0.25,0.25", "--name", "rand-subj", "--json")
    a = _json(_run(*args, "--seed", "5"))
    hash_a = fdtools.open_store(biwi_store)["biwi"].split_info("rand-subj")["hash"]
    assert a["counts"] == {"train": 280, "val": 160, "test": 120} and a["seed"] == 5  # 7 / 4 / 3 subjects x 40
    splits = fdtools.open_store(biwi_store)["biwi"].splits["rand-subj"]
    subjects = {k: {n.split("_")[0] for n in v} for k, v in splits.items()}
    assert not (subjects["train"] & subjects["val"] or subjects["train"] & subjects["test"] or subjects["val"] & subjects["test"])
    _json(_run(*args, "--seed", "5"))
    assert fdtools.open_store(biwi_store)["biwi"].split_info("rand-subj")["hash"] == hash_a
    _json(_run(*args, "--seed", "6"))
    assert fdtools.open_store(biwi_store)["biwi"].split_info("rand-subj")["hash"] != hash_a


def test_dry_run_writes_nothing(biwi_store):
    out = _json(_run("split", biwi_store, "--scheme", "biwi-facexhubert", "--dry-run", "--json"))
    assert out["written"] is False
    assert "biwi-facexhubert" not in fdtools.open_store(biwi_store)["biwi"].splits


def test_missing_members_warn_and_strict_fails(tmp_path):
    store = tmp_path / "store.zarr"
    _biwi(store, subjects=[s for s in L.BIWI_ALL_SUBJECTS if s != "F1"])
    strict = _run("split", store, "--scheme", "biwi", "--strict")
    assert strict.exit_code == 1
    assert "subjects absent from the dataset: F1; 4 of 32 test_b members missing" in strict.stderr and "--strict" in strict.stderr
    assert "biwi" not in fdtools.open_store(store)["biwi"].splits
    loose = _run("split", store, "--scheme", "biwi", "--json")
    assert loose.exit_code == 0 and "warning:" in loose.stderr and "4 of 32 test_b members missing" in loose.stderr
    assert json.loads(loose.stdout)["missing"] == {"test_b": ["F1_e37", "F1_e38", "F1_e39", "F1_e40"]}
    stored = fdtools.open_store(store)["biwi"]
    assert stored.split_info("biwi")["params"]["missing"] == {"test_b": 4}
    assert len(stored.splits["biwi"]["test_b"]) == 28


def test_beat_official_windows_read_from_whole_takes(tmp_path):
    store = tmp_path / "store.zarr"
    _beat(store)
    _biwi(store, subjects=["F2"])
    multi = _run("split", store, "--scheme", "beat-official")
    assert multi.exit_code == 1 and "choose one with --dataset" in multi.stderr and "beat, biwi" in multi.stderr
    result = _run("split", store, "--scheme", "beat-official", "--dataset", "beat", "--param", "speakers=5", "--json")
    out = _json(result)
    assert "warning:" in result.stderr  # a toy dataset lacks most of speaker 5's takes
    splits = out["splits"]
    assert splits["test"] == ["5_kieks_0_1_1", "5_kieks_0_2_2", "5_kieks_0_65_65@:30", "5_kieks_1_1_1@:300"]
    assert splits["val"] == ["5_kieks_0_5_5", "5_kieks_0_6_6", "5_kieks_0_65_65@30:", "5_kieks_1_1_1@300:"]
    assert splits["train"] == ["5_kieks_0_9_9", "5_kieks_0_10_10", "5_kieks_0_66_66", "5_kieks_1_2_2"]  # natural order
    assert out["summary"]["test"]["windows"] == 2 and abs(out["summary"]["val"]["hours"] - (80 + 10 + 10) / 3600) < 1e-9
    assert "speaker 5 S 3" in out["missing"]["test"]

    ds = fdtools.open_store(store)["beat"]
    assert ds.splits["beat-official"] == splits
    for member, (first, last) in (("5_kieks_0_65_65@:30", (0, 1799)), ("5_kieks_0_65_65@30:", (1800, 2399))):
        name = member.split("@")[0]
        seq = ds.sequence(name)
        f0, f1 = member_frame_range(member, seq.fps, seq.n_frames)
        frames = seq.read_frames(f0, f1)
        assert frames[0, 0] == first and frames[-1, 0] == last and len(frames) == last - first + 1
        s0, s1 = member_sample_range(member, seq.fps, seq.n_frames, seq.n_samples)
        assert (s0, s1) == (f0 * 16000 // 60, f1 * 16000 // 60)
        np.testing.assert_array_equal(seq.read_audio(s0, s1), seq.audio[s0:s1])


def test_split_file_through_the_cli(biwi_store, tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("version: 1\nname: custom\ndataset: biwi\nsplits:\n  train:\n    subjects: [F2, F3]\n  test: [M1_e01, 'M1_e02@0.1:']\n")
    out = _json(_run("split", biwi_store, "--file", path, "--json"))
    assert out["scheme"] == "file" and out["stored_as"] == "custom" and out["counts"] == {"train": 80, "test": 2}
    info = fdtools.open_store(biwi_store)["biwi"].split_info("custom")
    assert info["params"]["notes"]["file_sha256"] and info["params"]["parameters"]["path"] == str(path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\nsplits:\n  train: nope\n")
    result = _run("split", biwi_store, "--scheme", "file", "--file", bad)
    assert result.exit_code == 1 and "invalid split file" in result.stderr and "splits/train" in result.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (("--scheme", "biwi", "--seed", "3"), "fixed protocol and takes no --seed"),
        (("--scheme", "biwi", "--ratios", "0.5,0.5"), "takes no --ratios"),
        (("--scheme", "nope"), "unknown split scheme 'nope'; known: biwi"),
        (("--scheme", "file"), "needs --file"),
        (("--scheme", "random", "--param", "oops"), "KEY=VALUE"),
        (("--scheme", "random", "--ratios", "0.7,0.7"), "sum to 1"),
        (("--scheme", "biwi", "--dataset", "vocaset"), "no dataset 'vocaset'"),
        ((), "choose a split scheme"),
    ],
)
def test_cli_errors_are_one_line(biwi_store, args, message):
    result = _run("split", biwi_store, *args)
    assert result.exit_code == 1
    assert message in " ".join(result.stderr.split())


def test_missing_store_argument_and_store(tmp_path):
    result = _run("split", "--scheme", "biwi")
    assert result.exit_code == 1 and "missing STORE" in result.stderr
    result = _run("split", tmp_path / "absent.zarr", "--scheme", "biwi")
    assert result.exit_code == 1 and "absent.zarr" in result.stderr


def test_synth_ingest_then_split_beat(tmp_path):
    """The whole path on the real BEAT reader's labels: synth -> ingest -> split."""
    source, store = tmp_path / "beat_src", tmp_path / "store.zarr"
    synth = _run("synth", "beat", source, "--subjects", "2", "--sentences", "6", "--seconds", "2")
    assert synth.exit_code == 0, synth.output[-300:]  # a failing synth is a failure, not a skip
    assert _run("ingest", "beat", source, "--out", store).exit_code == 0
    ds = fdtools.open_store(store)["beat"]
    out = _json(_run("split", store, "--scheme", "beat-take", "--seed", "1", "--json"))
    assert sum(out["counts"].values()) == len(ds.sequences) == 12 and min(out["counts"].values()) >= 1
    members = [m for v in out["splits"].values() for m in v]
    assert sorted(members) == sorted(ds.sequences)  # every take once, whole
    assert fdtools.open_store(store)["beat"].split_info("beat-take")["seed"] == 1
    # synth takes 1, 64, 65, 72, 73, 118 of 4-hour speakers 1 and 2: the official lists put none in train
    official = _run("split", store, "--scheme", "beat-official", "--param", "speakers=1,2")
    assert official.exit_code == 1 and "split 'train' is empty: none of its" in " ".join(official.stderr.split())
