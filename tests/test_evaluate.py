"""``fdtools evaluate``: protocols, scoring of prediction stores written here by hand (the
``fdtools sample`` store contract), reference region sets, plots, and the command end to end."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.metrics import rig as rig_metrics
from fdtools.metrics import vertex as vertex_metrics
from fdtools.pipeline import load_pipeline
from fdtools.store import open_store

TINY = ["model.feature_dim=16", "model.gru_dim=16", "model.gru_layers=1", "audio.options.dim=8", "diffusion.num_train_timesteps=10",
        "train.batch_size=2", "train.window_frames=20", "train.val_max_frames=20", "train.epochs=1"]


def _ingest(root: Path, fmt: str, **sizes) -> Path:
    from fdtools.ingest import ingest
    from fdtools.synth import get_synth

    write, _ = get_synth(fmt)
    write(root / "src", seed=0, **sizes)
    regions = root / "src" / "regions"
    ingest(fmt, root / "src", root / "store.zarr", options={"vertices": sizes["vertices"]} if sizes.get("vertices") else {},
           regions=regions if regions.is_dir() else None)
    return root / "store.zarr"


@pytest.fixture(scope="module")
def vertex_run(tmp_path_factory) -> tuple[Path, Path]:
    """Three BIWI-like subjects: F1 and F2 train, F3 unseen (Test-B); a one-epoch run."""
    from fdtools.train.loop import train

    root = tmp_path_factory.mktemp("biwi-eval")
    store = _ingest(root, "biwi", subjects=3, sentences=2, seconds=1.0, vertices=60)
    ds = open_store(store, mode="r+")["biwi"]
    ds.write_split("ab", {"train": ["F1_e01", "F2_e01"], "val": ["F1_e02"], "test": ["F1_e02", "F2_e02", "F3_e01", "F3_e02"],
                          "test_a": ["F1_e02", "F2_e02"], "test_b": ["F3_e01", "F3_e02"]})
    train(load_pipeline("biwi-demo", TINY + ["split.scheme=ab"]), store, root / "run")
    return store, root / "run"


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory) -> tuple[Path, Path]:
    from fdtools.train.loop import train

    root = tmp_path_factory.mktemp("beat-eval")
    store = _ingest(root, "beat", subjects=2, sentences=3, seconds=1.5)
    ds = open_store(store, mode="r+")["beat"]
    names = ds.sequences
    ds.write_split("tiny", {"train": names[1:4], "val": names[:1], "test": [names[0], names[4], names[5]]})
    train(load_pipeline("beat-demo", TINY + ["split.scheme=tiny"]), store, root / "run")
    return store, root / "run"


def write_predictions(path: Path, gt_store: Path, dataset: str, entries: list[tuple[str, str, int, np.ndarray]], fps: float) -> Path:
    """A prediction store as `fdtools sample` writes it: one sequence per (source, condition, sample)."""
    from fdtools.formats.base import DatasetDescription, SourceSequence
    from fdtools.store import DatasetWriter

    gt = open_store(gt_store)[dataset]
    if gt.kind == "vertex":
        desc = DatasetDescription(kind="vertex", fps=fps, units=gt.units, source_format="test", n_vertices=gt.n_vertices,
                                  templates=dict(gt.templates), faces=gt.faces)
    else:
        desc = DatasetDescription(kind="rig", fps=fps, units=gt.units, source_format="test", channel_names=gt.channel_names,
                                  channel_groups=gt.channel_groups)
    with DatasetWriter(path, dataset, desc, provenance={}) as writer:
        for source, cond, k, frames in entries:
            subject = gt.sequence(source).subject
            writer.add(SourceSequence(name=f"{source}@{cond}#{k}", subject=subject, frames=frames, fps=fps, source_file="", source_sha256="",
                                      sentence=source, labels={"condition": cond, "sample": k, "source": source}),
                       notes={"sampling": {"sampler": "test", "steps": 0, "seed": k, "condition": cond, "sample_index": k}})
    return path


def _offset(frames: np.ndarray, dx: float) -> np.ndarray:
    out = np.array(frames, np.float32).reshape(len(frames), -1, 3)
    out[:, :, 0] += dx
    return out.reshape(len(frames), -1)


def test_test_a_scores_a_prediction_store_exactly(vertex_run, tmp_path):
    from fdtools.evaluate import evaluate_run

    store, run = vertex_run
    gt = open_store(store)["biwi"]
    members = ["F1_e02", "F2_e02"]
    entries = [(m, gt.sequence(m).subject, 0, _offset(gt.sequence(m).frames, 0.5)) for m in members]
    pred = write_predictions(tmp_path / "pred.zarr", store, "biwi", entries, gt.fps)
    doc = evaluate_run(run, store, out=tmp_path / "report", pred=pred, controls=False)
    # every vertex is 0.5 off: MVE 0.5, LVE 0.5^2
    assert doc["metrics"]["MVE"]["value"] == pytest.approx(0.5, rel=1e-5)
    assert doc["metrics"]["LVE"]["value"] == pytest.approx(0.25, rel=1e-5)
    assert doc["metrics"]["LVE"]["units"].endswith("^2") and "max over lip vertices" in doc["metrics"]["LVE"]["definition"]
    seqs = [gt.sequence(m) for m in members]
    assert doc["metrics"]["FDD"]["value"] == pytest.approx(vertex_metrics.fdd([e[3] for e in entries], [s.frames for s in seqs],
                                                                              [s.template for s in seqs], gt.regions["upper_face"]), rel=1e-5)
    template = [np.repeat(s.template.reshape(1, -1), s.n_frames, axis=0) for s in seqs]
    assert doc["baselines"]["neutral_template"]["metrics"]["MVE"]["value"] == pytest.approx(vertex_metrics.mve(template, [s.frames for s in seqs]), rel=1e-5)
    assert "Diversity" not in doc["metrics"]  # one condition per member in Test-A
    assert doc["split"]["name"] == "test_a" and doc["split"]["scored"] == 2
    report = tmp_path / "report"
    table = (report / "metrics.md").read_text()
    assert "MVE ↓ ×10^-3" in table and "| neutral template (baseline) | " in table and "500.0000" in table  # 0.5 at the paper's scale
    rows = list(csv.DictReader((report / "per_sequence.csv").open()))
    assert {r["method"] for r in rows} == {"run (this run)", "neutral template (baseline)", "training mean displacement (baseline)"}
    assert {r["member"] for r in rows} == set(members) and float(rows[0]["MVE"]) == pytest.approx(0.5, rel=1e-5)
    assert json.loads((report / "metrics.json").read_text())["metrics"]["MVE"]["value"] == doc["metrics"]["MVE"]["value"]


def _activity_by_hand(frames: np.ndarray, template: np.ndarray, upper) -> float:
    """FDD's s written out: for each upper vertex the population std over frames of its squared distance to the template."""
    per_vertex = []
    for v in upper:
        squared = [float(np.sum((frames[t, v] - template[v]) ** 2)) for t in range(len(frames))]
        mean = sum(squared) / len(squared)
        per_vertex.append((sum((x - mean) ** 2 for x in squared) / len(squared)) ** 0.5)
    return sum(per_vertex) / len(per_vertex)


def test_test_a_metrics_by_hand_on_non_uniform_motion_and_uneven_lengths(vertex_run, tmp_path):
    """Every vertex and frame moves differently and one prediction is shorter than its truth, so frame-
    and sequence-weighting, max and mean, and each FDD term give different numbers."""
    from fdtools.evaluate import evaluate_run

    store, run = vertex_run
    gt = open_store(store)["biwi"]
    members = ["F1_e02", "F2_e02"]
    lips, upper = gt.regions["lips"], gt.regions["upper_face"]
    truths, preds, templates = [], [], []
    for i, m in enumerate(members):
        seq = gt.sequence(m)
        g = np.asarray(seq.frames, np.float64).reshape(seq.n_frames, -1, 3)
        n = seq.n_frames if i else seq.n_frames // 2  # the first prediction covers half its truth
        t, v = np.arange(n)[:, None], np.arange(g.shape[1])[None, :]
        d = np.stack([0.01 * (t + 1) * (v % 7 + 1), 0.004 * (i + 1) * np.sin(t + v), 0.002 * (v % 3) * np.ones_like(t)], axis=-1)
        truths.append(g[:n])
        preds.append((g[:n] + d).astype(np.float32).astype(np.float64))
        templates.append(np.asarray(seq.template, np.float64).reshape(-1, 3))
    entries = [(m, gt.sequence(m).subject, 0, p.reshape(len(p), -1).astype(np.float32)) for m, p in zip(members, preds)]
    doc = evaluate_run(run, store, out=tmp_path / "report", pred=write_predictions(tmp_path / "pred.zarr", store, "biwi", entries, gt.fps),
                       controls=False)
    errors = [np.sqrt(((p - g) ** 2).sum(axis=-1)) for p, g in zip(preds, truths)]  # (T, V) per sequence
    frames = sum(len(e) for e in errors)
    mve = sum(e.sum() for e in errors) / (frames * errors[0].shape[1])
    lve = sum((e[:, lips] ** 2).max(axis=1).sum() for e in errors) / frames
    fdd_terms = [_activity_by_hand(g, tm, upper) - _activity_by_hand(p, tm, upper) for p, g, tm in zip(preds, truths, templates)]
    assert doc["metrics"]["MVE"]["value"] == pytest.approx(mve, rel=1e-6)
    assert doc["metrics"]["LVE"]["value"] == pytest.approx(lve, rel=1e-6)
    assert doc["metrics"]["FDD"]["value"] == pytest.approx(sum(fdd_terms) / 2, rel=1e-6)
    assert doc["metrics"]["ABS_FDD"]["value"] == pytest.approx(sum(abs(x) for x in fdd_terms) / 2, rel=1e-6)
    # the case discriminates: another weighting or reduction would be a different number
    assert abs(np.mean([e.mean() for e in errors]) - mve) > 1e-3 * mve
    assert abs(sum((e[:, lips] ** 2).mean(axis=1).sum() for e in errors) / frames - lve) > 1e-2 * lve
    assert abs(fdd_terms[0] - fdd_terms[1]) > 1e-3 * abs(fdd_terms[1])


def test_test_b_samples_every_condition_and_averages_over_them(vertex_run, tmp_path):
    from fdtools.evaluate import evaluate_run

    store, run = vertex_run
    gt = open_store(store)["biwi"]
    entries = []
    for m in ("F3_e01", "F3_e02"):
        frames = gt.sequence(m).frames
        entries += [(m, "F1", 0, _offset(frames, 1.0)), (m, "F2", 0, _offset(frames, 3.0))]
    pred = write_predictions(tmp_path / "pred.zarr", store, "biwi", entries, gt.fps)
    doc = evaluate_run(run, store, out=tmp_path / "report", pred=pred, protocol="test-b", controls=False)
    assert doc["split"]["conditions"] == ["F1", "F2"] and doc["split"]["name"] == "test_b"
    assert doc["per_condition"]["F1"]["MVE"] == pytest.approx(1.0, rel=1e-5)
    assert doc["per_condition"]["F2"]["MVE"] == pytest.approx(3.0, rel=1e-5)
    assert doc["metrics"]["MVE"]["value"] == pytest.approx(2.0, rel=1e-5)
    assert doc["metrics"]["LVE"]["value"] == pytest.approx((1.0 + 9.0) / 2, rel=1e-5)
    # the paper's Diversity: the two conditions are 2 apart at every vertex and frame
    assert doc["metrics"]["Diversity"]["value"] == pytest.approx(2.0, rel=1e-5)
    assert "Diversity ↑ ×10^-3" in (tmp_path / "report" / "metrics.md").read_text()
    # a missing condition is an error naming the source, not a silently smaller average
    partial = write_predictions(tmp_path / "partial.zarr", store, "biwi", entries[:3], gt.fps)
    result = CliRunner().invoke(app, ["evaluate", str(run), "--store", str(store), "--pred", str(partial), "--protocol", "test-b",
                                      "--out", str(tmp_path / "r2"), "--no-controls"])
    assert result.exit_code != 0 and "F3_e02" in result.output and "'F2'" in result.output
    assert not (tmp_path / "r2" / "metrics.json").exists()


def test_rig_predictions_at_the_training_fps_are_scored_against_strided_ground_truth(rig_run, tmp_path):
    from fdtools.evaluate import evaluate_run

    store, run = rig_run
    gt = open_store(store)["beat"]
    members = list(open_store(store)["beat"].splits["tiny"]["test"])
    entries = [(m, gt.sequence(m).subject, k, gt.sequence(m).frames[::2] + 0.1 * k) for m in members for k in range(2)]
    pred = write_predictions(tmp_path / "pred.zarr", store, "beat", entries, 30.0)
    doc = evaluate_run(run, store, out=tmp_path / "report", pred=pred, controls=False)
    # sample 0 is exact, sample 1 is 0.1 off on every channel: the mean over the two samples
    n_mouth = len(gt.channel_groups["mouth"])
    assert doc["metrics"]["MBE"]["value"] == pytest.approx(0.1 * np.sqrt(gt.n_channels) / 2, rel=1e-4)
    assert doc["metrics"]["LBE"]["value"] == pytest.approx(0.1 * np.sqrt(n_mouth) / 2, rel=1e-4)
    zeros = rig_metrics.mbe([np.zeros_like(gt.sequence(m).frames[::2]) for m in members], [gt.sequence(m).frames[::2] for m in members])
    assert doc["baselines"]["zeros"]["metrics"]["MBE"]["value"] == pytest.approx(zeros, rel=1e-5)
    # sample diversity: the two samples are 0.1 apart on every channel
    assert doc["sample_diversity"]["all:pairwise"]["value"] == pytest.approx(0.1 * np.sqrt(gt.n_channels), rel=1e-4)
    assert doc["sample_diversity"]["mouth:spread"]["value"] == pytest.approx(0.05, rel=1e-4)


def test_rig_fdd_formulas_by_hand(rig_run, tmp_path):
    """Rig FDD: the reference's ``summed`` (std over time of the summed x^2 of the upper channels) and
    fdtools' ``channel_mean`` (mean over channels of each channel's std of x^2), each by hand."""
    from fdtools.evaluate import evaluate_run

    store, run = rig_run
    gt = open_store(store)["beat"]
    members = list(gt.splits["tiny"]["test"])
    upper = [gt.channel_names.index(n) for n in gt.channel_groups["upper_face"]]
    assert len(upper) > 1  # with one channel the two formulas coincide
    truths = [np.asarray(gt.sequence(m).frames[::2], np.float64) for m in members]
    preds = [(0.5 * g + 0.01 * np.arange(len(g))[:, None] * (np.arange(g.shape[1]) % 5)).astype(np.float32) for g in truths]
    pred = write_predictions(tmp_path / "pred.zarr", store, "beat", [(m, gt.sequence(m).subject, 0, p) for m, p in zip(members, preds)], 30.0)

    def population_std(values):
        mean = sum(values) / len(values)
        return (sum((x - mean) ** 2 for x in values) / len(values)) ** 0.5

    def summed(frames):
        return population_std([sum(float(frames[t, c]) ** 2 for c in upper) for t in range(len(frames))])

    def channel_mean(frames):
        return sum(population_std([float(frames[t, c]) ** 2 for t in range(len(frames))]) for c in upper) / len(upper)

    values = {}
    # None: the run pipeline's evaluate.rig_fdd, fdtools' default in beat-demo
    for option, formula, activity in ((None, "channel_mean", channel_mean), ("summed", "summed", summed)):
        doc = evaluate_run(run, store, out=tmp_path / formula, pred=pred, controls=False, rig_fdd=option)
        expected = [activity(g) - activity(np.asarray(p, np.float64)) for p, g in zip(preds, truths)]
        assert doc["rig_fdd"]["formula"] == formula
        assert doc["metrics"]["FDD"]["value"] == pytest.approx(sum(expected) / len(expected), rel=1e-5)
        assert doc["metrics"]["ABS_FDD"]["value"] == pytest.approx(sum(abs(x) for x in expected) / len(expected), rel=1e-5)
        values[formula] = doc["metrics"]["FDD"]["value"]
    assert abs(values["summed"] - values["channel_mean"]) > 0.1 * abs(values["channel_mean"])


def test_reference_region_sets_have_the_reference_sizes(shared_data):
    from fdtools.evaluate.regions import resolve_regions
    from fdtools.formats.regions import load_regions
    from fdtools.rigs import ARKIT_51, ARKIT_52, parse_ray_controls

    # BEAT: the reference's index masks in its alphabetical order, mapped by name (any store order)
    shuffled = list(reversed(ARKIT_52))
    beat = resolve_regions("rig", "reference", channel_names=shuffled)
    mouth = {shuffled[i] for i in beat.lips}
    upper = {shuffled[i] for i in beat.upper}
    assert mouth == {"jawLeft", "jawRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthFunnel", "mouthPucker", "mouthRollLower",
                     "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthUpperUpLeft", "mouthUpperUpRight"}
    assert len(upper) == 16 and {"noseSneerLeft", "noseSneerRight", "eyeBlinkLeft", "eyeWideRight"} <= upper
    assert not any(n.startswith("brow") for n in upper)
    default = resolve_regions("rig", "default", channel_names=list(ARKIT_51),
                              channel_groups={"mouth": ["jawOpen", "mouthClose"], "upper_face": ["browInnerUp"]})
    assert len(default.lips) == 2 and default.region_set == "default"
    # UUDaMM: 192 Ray-rig channels in RayControls order
    rig = parse_ray_controls(shared_data / "rig" / "RayControls.txt", shared_data / "rig" / "RayControls2.txt")
    ray = resolve_regions("rig", "reference", channel_names=rig.channel_names)
    assert (len(ray.lips), len(ray.upper)) == (61, 131) and not set(ray.lips) & set(ray.upper)
    assert list(ray.lips[:3]) == [94, 95, 96] and ray.lips[-1] == 191
    # Multiface: the reference thresholds of the MeshTalk soft masks
    multiface = resolve_regions("vertex", "reference", regions={k: r.indices for k, r in load_regions(shared_data / "masks", 6172).items()})
    assert (multiface.lips_name, len(multiface.lips), len(multiface.upper)) == ("lips_soft", 1438, 656)
    # BIWI: lve.txt / fdd.txt, the same for both sets
    biwi = {k: r.indices for k, r in load_regions(shared_data / "regions" / "biwi", 23370).items()}
    for region_set in ("default", "reference"):
        choice = resolve_regions("vertex", region_set, regions=biwi)
        assert (len(choice.lips), len(choice.upper)) == (4996, 7784)
    with pytest.raises(Exception, match="only for BEAT"):
        resolve_regions("rig", "reference", channel_names=["a", "b"])


def test_evaluate_samples_compares_and_plots(vertex_run, tmp_path):
    store, run = vertex_run
    out = tmp_path / "report"
    result = CliRunner().invoke(app, ["evaluate", str(run), "--store", str(store), "--out", str(out), "--num-samples", "2",
                                      "--sampler", "ddim", "--steps", "2", "--compare", str(run), "--regions", "reference", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout[result.stdout.index("{"):])
    # sampled through the prediction-store path: one sequence per (member, condition, sample)
    pred = open_store(doc["sampling"]["prediction_store"])["biwi"]
    assert sorted(pred.sequences) == ["F1_e02@F1#0", "F1_e02@F1#1", "F2_e02@F2#0", "F2_e02@F2#1"]
    assert pred.row("F2_e02@F2#1")["labels"] == {"condition": "F2", "sample": 1, "source": "F2_e02"}
    assert doc["sampling"]["num_samples"] == 2 and doc["sample_diversity"]["lips:pairwise"]["value"] > 0
    # the control is driven by the other member's audio; the compared run (the same one) scores identically
    control = open_store(out / "controls" / "mismatched_audio.zarr")["biwi"]
    assert control.row("F1_e02@F1#0")["notes"]["sampling"]["source"]["audio_from"] == "F2_e02"
    assert doc["controls"]["mismatched_audio"]["metrics"]["LVE"]["value"] > 0
    (compared,) = doc["compare"].values()
    assert compared["metrics"]["MVE"]["value"] == pytest.approx(doc["metrics"]["MVE"]["value"])
    table = (out / "metrics.md").read_text()
    assert "(compared)" in table and "mismatched audio (control)" in table
    assert set(doc["plots"]) == {"curves", "motion_heatmaps", "losses"}
    for path in doc["plots"].values():
        data = Path(path).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    human = CliRunner().invoke(app, ["evaluate", str(run), "--store", str(store), "--out", str(tmp_path / "r2"), "--steps", "1",
                                     "--protocol", "test-b", "--no-controls"])
    assert human.exit_code == 0, human.output
    assert "Diversity" in human.output and "metrics.md" in human.output


def test_rig_evaluation_with_reference_masks_and_bad_options(rig_run, tmp_path):
    store, run = rig_run
    result = CliRunner().invoke(app, ["evaluate", str(run), "--store", str(store), "--out", str(tmp_path / "r"), "--steps", "1",
                                      "--regions", "reference", "--rig-fdd", "summed", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout[result.stdout.index("{"):])
    assert doc["regions"]["lips"]["count"] == 12 and doc["regions"]["upper_face"]["count"] == 16
    assert doc["rig_fdd"]["formula"] == "summed" and "reference" in doc["rig_fdd"]["definition"]
    assert set(doc["baselines"]) == {"training_mean_pose", "zeros"} and "channel_activity" in doc["plots"]
    assert "sequence-weighted" in doc["metrics"]["MBE"]["definition"]
    for args, message in ((["--protocol", "test-c"], "test-a"), (["--protocol", "test-b"], "unseen"), (["--regions", "paper"], "reference"),
                          (["--rig-fdd", "sum"], "channel_mean")):
        bad = CliRunner().invoke(app, ["evaluate", str(run), "--store", str(store), "--out", str(tmp_path / "bad"), *args])
        assert bad.exit_code != 0 and message in bad.output, bad.output


def test_test_clip_frame_counts_follow_the_pipeline_rule():
    from fdtools.errors import ConfigError
    from fdtools.sample.engine import frames_for_test_clip

    # main.test_diff: num_frames = int(len(wav) / 16000 * fps); num_frames - 1 frames when that is fewer than the truth's
    assert frames_for_test_clip(32000, 25, 60, "reference") == 49
    assert frames_for_test_clip(32000, 25, 51, "reference") == 49
    assert frames_for_test_clip(32000, 25, 50, "reference") == 50  # not fewer: the truth's length
    assert frames_for_test_clip(32000, 25, 40, "reference") == 40
    assert frames_for_test_clip(32000, 25, 60, "duration") == 60  # fdtools: always the truth's length
    with pytest.raises(ConfigError, match="frame_count"):
        frames_for_test_clip(32000, 25, 60, "predict")
