"""``fdtools animate``: audio to a rig file through sample, retarget apply and export; the rig plan;
blinks; every bad input as one line with nothing written; and the end-to-end path from real speech to
a Live Link Face CSV that ingest reads back, and to a .glb the Khronos glTF validator accepts."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.rigs.arkit import ARKIT_52, LLF_VALUE_COLUMNS
from tests.consumers import gltf_validator
from tests.test_retarget import write_glb_rig
from tests.test_sample import _audio, _write_wav
from tests.test_train import TINY

REPO_ROOT = Path(__file__).resolve().parents[1]


def _train_tiny_rig_run(root: Path, names: list[str], dataset: str) -> Path:
    """A tiny run on 2 s clips whose only motion is a jaw-like channel following the audio loudness."""
    from fdtools.formats.base import DatasetDescription, SourceSequence
    from fdtools.pipeline import load_pipeline
    from fdtools.store import DatasetWriter, open_store
    from fdtools.train.loop import train

    rng = np.random.default_rng(0)
    desc = DatasetDescription(kind="rig", fps=30.0, units="unitless", source_format="toy", channel_names=list(names))
    jaw = next(i for i, n in enumerate(names) if n in ("mouth_stretch_c", "jawOpen"))
    with DatasetWriter(root / "store.zarr", dataset, desc, provenance={"command": "test"}) as writer:
        for i in range(6):
            gain = np.repeat(rng.uniform(0, 1, 20), 1600).astype(np.float32)  # 20 steps of 0.1 s: 60 frames
            audio = rng.uniform(-0.3, 0.3, gain.size).astype(np.float32) * gain
            frames = np.zeros((60, len(names)), np.float32)
            frames[:, jaw] = np.repeat(gain[::1600], 3)
            subject = f"S{i % 2}"
            writer.add(SourceSequence(name=f"{subject}_{i:02d}", subject=subject, sentence=f"e{i}", frames=frames, fps=30.0,
                                      source_file=f"src/{i}", source_sha256=f"{i:064x}", audio=audio, audio_source_rate=16000))
    ds = open_store(root / "store.zarr", mode="r+")[dataset]
    seqs = ds.sequences
    ds.write_split("tiny", {"train": seqs[1:-1], "val": seqs[:1], "test": seqs[-1:]}, params={"note": "test"}, seed=None)
    train(load_pipeline("beat-demo", TINY + [f"dataset={dataset}", "split.scheme=tiny", "train.epochs=1", "sample.steps=4"]),
          root / "store.zarr", root / "run")
    return root / "run"


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    from fdtools.retarget import load_map

    root = tmp_path_factory.mktemp("animate")
    facegood = load_map("facegood116-to-arkit52").source_channels
    clips = root / "clips"
    clips.mkdir()
    _write_wav(clips / "hello.wav", _audio(1.2, seed=1), rate=22050)
    _write_wav(clips / "world.wav", _audio(0.8, seed=2), rate=16000)
    return {"facegood": _train_tiny_rig_run(root / "fg", facegood, "facegood"),
            "arkit": _train_tiny_rig_run(root / "ak", list(ARKIT_52), "arkit"), "clips": clips}


def _animate(*args: str):
    return CliRunner().invoke(app, ["animate", *args])


def _report(result) -> dict:
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_facegood_model_to_live_link_csv_by_default(runs, tmp_path):
    from fdtools.store import open_store

    out = tmp_path / "out"
    report = _report(_animate(str(runs["clips"]), "--model", str(runs["facegood"]), "--out", str(out), "--keep-store", "--seed", "5", "--json"))
    assert report["rig"]["maps"] == ["facegood116-to-arkit52"] and report["format"] == "livelink"
    assert sorted(report["files"]) == ["hello@S0_0.csv", "hello@S0_0.wav", "world@S0_0.csv", "world@S0_0.wav"]
    assert sorted(p.name for p in out.iterdir()) == sorted(report["files"] + ["fdtools-export.json", "stores"])
    sampled = open_store(out / "stores" / "sampled.zarr")["facegood"]
    final = open_store(out / "stores" / "1-facegood116-to-arkit52.zarr")["facegood"]
    manifest = json.loads((out / "fdtools-export.json").read_text())["exports"]["livelink"]
    assert manifest["out"] == str(out) and manifest["store"] == str(out / "stores" / "1-facegood116-to-arkit52.zarr")
    raw, arkit = sampled.sequence("hello@S0#0").frames, final.sequence("hello@S0#0").frames
    col = sampled.channel_names.index("mouth_stretch_c")
    np.testing.assert_array_equal(arkit[:, ARKIT_52.index("jawOpen")], np.clip(raw[:, col], 0, 1))
    # the map holds FACEGOOD's invalid rows at 0; blinks then go into the still eye channels
    blinks = report["blinks"]["sequences"]["hello@S0#0"]
    assert report["blinks"]["stage"] == 1 and "eyeBlinkLeft" in blinks["written"]
    eyes = arkit[:, ARKIT_52.index("eyeBlinkLeft")]
    assert (eyes.max() == 1.0) == (blinks["blinks"] > 0)
    assert not arkit[:, ARKIT_52.index("browInnerUp")].any()
    header = (out / "hello@S0_0.csv").read_text().splitlines()[0].split(",")
    assert header[2:] == list(LLF_VALUE_COLUMNS)
    # the same seed gives the same files; no stores are kept without --keep-store
    again = tmp_path / "again"
    _report(_animate(str(runs["clips"] / "hello.wav"), "--model", str(runs["facegood"]), "--out", str(again), "--seed", "5", "--json"))
    assert sorted(p.name for p in again.iterdir()) == ["fdtools-export.json", "hello@S0_0.csv", "hello@S0_0.wav"]
    assert (again / "hello@S0_0.csv").read_bytes() == (out / "hello@S0_0.csv").read_bytes()
    off = tmp_path / "off"
    _report(_animate(str(runs["clips"] / "hello.wav"), "--model", str(runs["facegood"]), "--out", str(off), "--seed", "5", "--no-blinks", "--json"))
    rows = [line.split(",") for line in (off / "hello@S0_0.csv").read_text().splitlines()[1:]]
    assert all(float(r[2]) == 0.0 for r in rows)  # EyeBlinkLeft: held at 0 without blinks


def test_rig_file_by_name_matching_reports_misses_and_animates_the_rig_itself(runs, tmp_path):
    pytest.importorskip("pygltflib")
    from tests.test_export import gltf_arrays

    rig = write_glb_rig(tmp_path / "avatar.glb", ["JawOpen", "EyeBlink_L", "MouthFunnel", "Tongue_Curl"])
    out = tmp_path / "out"
    report = _report(_animate(str(runs["clips"] / "world.wav"), "--model", str(runs["facegood"]), "--rig", str(rig), "--format", "glb",
                              "--out", str(out), "--json"))
    assert report["rig"]["maps"] == ["facegood116-to-arkit52", "arkit52-to-avatar"]
    assert report["rig"]["unmatched_targets"] == ["Tongue_Curl"] and report["channels"] == ["JawOpen", "EyeBlink_L", "MouthFunnel", "Tongue_Curl"]
    doc, read = gltf_arrays(out / "world@S0_0.glb")
    assert doc.meshes[0].extras["targetNames"] == ["JawOpen", "EyeBlink_L", "MouthFunnel", "Tongue_Curl"]  # the rig file itself
    weights = read(doc.animations[-1].samplers[0].output).reshape(-1, 4)
    assert weights[:, 1].max() == 1.0 or report["blinks"]["sequences"]["world@S0#0"]["blinks"] == 0
    assert not weights[:, 3].any()
    text = _animate(str(runs["clips"] / "world.wav"), "--model", str(runs["facegood"]), "--rig", str(rig), "--format", "npy",
                    "--out", str(tmp_path / "text"))
    assert text.exit_code == 0 and "held at 0: Tongue_Curl" in text.output


def test_usd_rig_to_a_usd_skel_animation_of_its_blend_shapes(runs, tmp_path):
    pytest.importorskip("pxr")
    from pxr import Usd, UsdSkel

    from tests.test_retarget import write_usd_rig

    names = ["Jaw_Open", "EyeBlink_L", "EyeBlink_R", "MouthSmile_L"]
    rig = write_usd_rig(tmp_path / "rig.usda", names)
    report = _report(_animate(str(runs["clips"] / "world.wav"), "--model", str(runs["facegood"]), "--rig", str(rig), "--format", "usd",
                              "--out", str(tmp_path / "out"), "--json"))
    assert report["rig"]["unmatched_targets"] == [] and report["rig"]["matching"]["counts"] == {"canonical": 4}
    stage = Usd.Stage.Open(str(tmp_path / "out" / "world@S0_0.usda"))
    animation = next(UsdSkel.Animation(p) for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    assert list(animation.GetBlendShapesAttr().Get()) == names


def test_name_sets_are_reached_through_bundled_maps(runs, tmp_path):
    report = _report(_animate(str(runs["clips"] / "world.wav"), "--model", str(runs["facegood"]), "--rig", "vrm1", "--format", "npy",
                              "--out", str(tmp_path / "vrm"), "--json"))
    assert report["rig"]["maps"] == ["facegood116-to-arkit52", "arkit52-to-vrm1"] and report["blinks"]["stage"] == 1
    frames = np.load(tmp_path / "vrm" / "world@S0_0.npy")
    assert frames.shape[1] == 18 and "blink" in report["channels"]
    # an ARKit model needs no map for ARKit output, and its blinks come in at the model's output
    report = _report(_animate(str(runs["clips"] / "world.wav"), "--model", str(runs["arkit"]), "--out", str(tmp_path / "ak"), "--json"))
    assert report["rig"]["maps"] == [] and report["blinks"]["stage"] == 0


@pytest.mark.parametrize("source, rig, maps, blink_stage", [
    ("facegood", "arkit52", ["facegood116-to-arkit52"], 1),
    ("facegood", "vrm1", ["facegood116-to-arkit52", "arkit52-to-vrm1"], 1),
    ("beat51", "arkit52", ["beat51-to-arkit52"], 1),
    ("arkit61", "arkit52", [], 0),  # not beat51-to-arkit52: that map would hold the model's tongueOut at 0
    ("arkit52", "vrm1", ["arkit52-to-vrm1"], 0),
    ("livelink", "arkit52", [], 0),
])
def test_rig_plans_from_name_sets(source, rig, maps, blink_stage):
    from fdtools.animate import plan_rig
    from fdtools.retarget import get_name_set, load_map

    channels = load_map("facegood116-to-arkit52").source_channels if source == "facegood" else list(get_name_set(source).names)
    plan = plan_rig(channels, rig)
    assert [m.name for m in plan.maps] == maps and plan.blink_stage() == blink_stage
    assert plan.channels == (list(get_name_set(rig).names) if maps else channels)


def test_sample_blinks_touch_only_the_eye_channels_the_model_leaves_still(runs, tmp_path):
    from fdtools.store import open_store

    clip = str(runs["clips"] / "hello.wav")
    plain = CliRunner().invoke(app, ["sample", str(runs["arkit"]), "--audio", clip, "--out", str(tmp_path / "a.zarr"), "--seed", "2"])
    blinked = CliRunner().invoke(app, ["sample", str(runs["arkit"]), "--audio", clip, "--out", str(tmp_path / "b.zarr"), "--seed", "2",
                                       "--blinks", "--json"])
    assert plain.exit_code == 0 and blinked.exit_code == 0, blinked.output
    written = json.loads(blinked.stdout)["upper_face"]["hello@S0#0"]["written"]
    a = open_store(tmp_path / "a.zarr")["arkit"].sequence("hello@S0#0").frames
    b = open_store(tmp_path / "b.zarr")["arkit"].sequence("hello@S0#0").frames
    for i, name in enumerate(ARKIT_52):
        if name not in written:
            assert np.array_equal(a[:, i], b[:, i]), name
        else:
            assert np.ptp(a[:, i]) < 0.05
    assert "eyeBlinkLeft" in written
    # a clip streamed into the store window by window gets the same blinks as one held whole
    from fdtools.rigs.blinks import UpperFace
    from fdtools.sample import ClipSource, load_run, sample_to_store

    run = load_run(runs["arkit"])
    streamed = sample_to_store(run, [ClipSource.from_file(clip)], tmp_path / "s.zarr", seed=2, memory_budget=1, window_seconds=0.4,
                               upper_face=UpperFace(list(ARKIT_52), run.fps, 2))
    assert streamed.settings["blinks"]["seed"] == 2
    np.testing.assert_allclose(open_store(tmp_path / "s.zarr")["arkit"].sequence("hello@S0#0").frames, b, atol=1e-5)
    refused = CliRunner().invoke(app, ["sample", str(runs["facegood"]), "--audio", clip, "--out", str(tmp_path / "c.zarr"), "--blinks"])
    assert refused.exit_code != 0 and "ARKit channel names" in str(refused.exception) and not (tmp_path / "c.zarr").exists()


def _bad_cases(runs, tmp_path):
    clip = str(runs["clips"] / "hello.wav")
    fg = str(runs["facegood"])
    no_targets = write_glb_rig(tmp_path / "empty.glb", [])
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("mine")
    return {
        "unknown model": ([clip, "--model", str(tmp_path / "no-such-run")], "no such run folder, nor a bundled model"),
        "rig without morph targets": ([clip, "--model", fg, "--rig", str(no_targets)], "no morph targets"),
        "format for the data kind": ([clip, "--model", fg, "--format", "obj"], "exports vertex data"),
        "livelink for a non-ARKit rig": ([clip, "--model", fg, "--rig", "vrm1"], "writes ARKit blendshapes"),
        "unknown format": ([clip, "--model", fg, "--format", "fbx"], "unknown format"),
        "existing output": ([clip, "--model", fg, "--out", str(tmp_path / "full")], "exists and is not empty"),
        "unknown rig": ([clip, "--model", fg, "--rig", "nonsense"], "not a rig file"),
        "samples": ([clip, "--model", fg, "--num-samples", "0"], "--num-samples"),
        "absurd samples": ([clip, "--model", fg, "--num-samples", "100000"], "--num-samples"),
        "negative seed": ([clip, "--model", fg, "--seed", "-1"], "--seed"),
        "unknown subject": ([clip, "--model", fg, "--subject", "Nobody"], "not a training subject"),
        "missing audio": ([str(tmp_path / "none.wav"), "--model", fg], "no such audio"),
        "map for other channels": ([clip, "--model", str(runs["arkit"]), "--rig", "facegood116-to-arkit52"], "reads channels the model"),
    }


def test_bad_input_is_one_line_and_writes_nothing(runs, tmp_path, monkeypatch):
    import sys

    for label, (args, expect) in _bad_cases(runs, tmp_path).items():
        out = tmp_path / "out"
        if "--out" not in args:
            args = [*args, "--out", str(out)]
        outcome = _animate(*args)
        assert outcome.exit_code != 0, label
        message = str(outcome.exception) if outcome.exception and not isinstance(outcome.exception, SystemExit) else outcome.output
        assert expect in message and "\n" not in message.strip(), (label, message)
        assert not out.exists(), label
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], label  # no staging debris
    assert [p.name for p in (tmp_path / "full").iterdir()] == ["keep.txt"]
    replaced = _animate(str(runs["clips"] / "world.wav"), "--model", str(runs["facegood"]), "--out", str(tmp_path / "full"), "--overwrite")
    assert replaced.exit_code == 0 and sorted(p.name for p in (tmp_path / "full").iterdir()) == [
        "fdtools-export.json", "world@S0_0.csv", "world@S0_0.wav"]
    # a failure after sampling (here: the export) leaves no OUT and no staging folder either
    import fdtools.export

    def broken_export(*_args, **_kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(fdtools.export, "run_export", broken_export)
    failed = _animate(str(runs["clips"]), "--model", str(runs["facegood"]), "--out", str(tmp_path / "out"))
    assert isinstance(failed.exception, OSError) and not (tmp_path / "out").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    monkeypatch.undo()
    # through the real entry point: exit 1 and one "error: ..." line on stderr
    result = subprocess.run([sys.executable, "-c", "from fdtools.cli import main; main()", "animate", str(runs["clips"]),
                             "--model", str(tmp_path / "no-such-run"), "--out", str(tmp_path / "out")],
                            cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 1 and result.stderr.startswith("error: ") and result.stderr.count("\n") == 1, result.stderr


# ---- end to end: real speech -> Live Link Face CSV -> ingest; -> .glb -> Khronos validator ----------

_gltf_validator = gltf_validator  # tests.consumers: the Khronos validator under .node/ or NODE_PATH


def test_real_speech_to_live_link_csv_that_ingest_reads_back_and_a_valid_glb(runs, tmp_path, shared_data):
    from fdtools.store import open_store

    speech = shared_data / "audio" / "test_sentence.wav"
    out = tmp_path / "take"
    report = _report(_animate(str(speech), "--model", str(runs["facegood"]), "--out", str(out), "--keep-store", "--json"))
    csv = out / "test_sentence@S0_0.csv"
    assert report["files"] == [csv.name, "test_sentence@S0_0.wav"]
    ingested = CliRunner().invoke(app, ["ingest", "livelink", str(out), "--out", str(tmp_path / "back.zarr"), "--name", "llf"])
    assert ingested.exit_code == 0, ingested.output
    back = open_store(tmp_path / "back.zarr")["llf"].sequence("test_sentence@S0_0")
    written = open_store(out / "stores" / "1-facegood116-to-arkit52.zarr")["facegood"].sequence("test_sentence@S0#0")
    assert back.n_frames == written.n_frames and back.fps == written.fps == 30.0
    assert abs(written.n_frames / 30.0 - report["audio_seconds"]) < 1 / 30.0
    channels = open_store(tmp_path / "back.zarr")["llf"].channel_names
    assert channels[:52] == list(ARKIT_52)
    np.testing.assert_allclose(back.frames[:, :52], written.frames, rtol=0, atol=1e-9)  # the CSV's 10 decimals
    assert not back.frames[:, 52:].any()  # head and eye rotations: written as 0
    assert np.ptp(back.frames[:, ARKIT_52.index("jawOpen")]) > 0  # the mouth moves with the speech
    n = back.n_samples  # ingest keeps the audio the frames cover, from the 16-bit wav written beside the CSV
    assert abs(n - written.n_frames * 16000 / 30) <= 1 and np.abs(back.audio - written.audio[:n]).max() <= 2 / 32768

    glb = tmp_path / "glb"
    _report(_animate(str(speech), "--model", str(runs["facegood"]), "--format", "glb", "--out", str(glb), "--json"))
    validator = _gltf_validator()
    if validator is None:
        pytest.skip("the Khronos glTF validator (node + npm gltf-validator, `make system-deps`) is not installed")
    result = subprocess.run([*validator, str(glb / "test_sentence@S0_0.glb")], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    issues = json.loads(result.stdout)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]
