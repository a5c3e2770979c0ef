"""FaceDiffuser on real speech: FACEGOOD-Audio2Face, train on all takes but one, score the held-out take.

Steps, each the library call the CLI makes: ``ingest facegood`` -> ``split --scheme take-holdout``
(test: ``--test-take``, default the last take by name; validation: the last 10 s of each training
take; ``--exclude`` keeps takes out of every split) -> ``train`` with ``pipelines/facegood.yaml``
(plus overrides) -> ``evaluate`` of the test take with the pipeline's default sampler (its ``sample``
section) and full ancestral DDPM. Reported for each sampler, on the held-out take:

* per-frame L2 over all 116 controls (``fdtools evaluate``'s MBE) and the Pearson correlation of the
  jaw control ``mouth_stretch_c`` with the ground truth, and the five channels holding most of the
  squared error, with each take's mean of them;
* controls: the audio loudness envelope (log RMS per frame; its correlation with the jaw, at the
  best lag within +-3 frames, favouring the control), the training mean pose (L2), and the same
  model driven by another take's audio (the first training take's, cut to length; L2 and jaw r),
  and a linear map from the same offline features: ridge regression from the log-mel front end the
  model's encoder caches (80 mels at 50 Hz, standardised, stacked over +-0.72 s around each frame)
  to the 116 controls, fitted on the training takes' frames (:func:`linear_control`). When the model
  does no better than it, the features are what limit the model, not the diffusion or the decoder.
  Two bounds go with it: the same map fitted within the test take (on its other fifths, and on the
  whole take, scored on the frames it was fitted to), and the channels that hold its error, with
  each take's mean of them (an animator's choice of control that differs between takes shows there),
  and the map's L2 with its worst channel replaced by the truth.
  Targets: jaw r >= 0.80, L2 <= 0.6x both the mean pose and the mismatched audio.
* English speech (``../shared/data/audio``): the jaw opening during speech vs during silence
  (frames whose log RMS is within 30 dB of the clip's loudest frame count as speech).

Settings of ``pipelines/facegood.yaml`` were chosen with ``--test-take 1114_2_04 --exclude 1114_2_05``
(choose on take 04, never look at 05); the figures reported are the default run (test take 05).
Training time is measured as wall and process CPU seconds with the 1-minute load average.

``--controls-only`` trains nothing and reports only the controls, the linear map included, which
takes seconds (the ridge penalty was chosen on take 04 with takes 01-03 for training, like the recipe).

``--starter`` reproduces the bundled ``facegood-starter`` instead (the pipeline on every take,
``test_takes=none``) and scores the reproduction and the bundled model side by side on every take
(the pipeline's default sampler, seed 0; the takes were training data for both) and on the English
speech: the two must agree within sampling noise. ``--bundled-only`` scores the bundled model alone
that way, training nothing.
Usage: ``python benchmarks/bench_real.py [--root DIR] [--work DIR] [--test-take T] [--exclude T]
[--threads 2] [--reuse] [--ddim-only] [--starter] [--bundled-only] [section.key=value ...]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from fdtools.rigs.facegood import JAW_CONTROL

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("FDTOOLS_SHARED_DATA", REPO.parent / "shared" / "data"))
SPEECH_DB = 30.0  # frames within this many dB of the loudest frame are speech
HOP = 16_000 // 30
LINEAR_CONTEXT = range(-36, 37, 3)  # 50 Hz feature frames around each motion frame: +-0.72 s
LINEAR_PENALTY = 10000.0  # ridge penalty on standardised features, chosen on take 04 (train 01-03)


def frame_loudness(audio: np.ndarray, n_frames: int) -> np.ndarray:
    """log RMS of the audio under each 30 fps frame (frame i covers samples [i * hop, (i + 1) * hop))."""
    audio = np.asarray(audio, dtype=np.float64)
    padded = np.zeros(n_frames * HOP)
    padded[: min(len(audio), len(padded))] = audio[: len(padded)]
    return np.log(np.sqrt((padded.reshape(n_frames, HOP) ** 2).mean(axis=1)) + 1e-4)


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    a, b = np.asarray(a[:n], np.float64), np.asarray(b[:n], np.float64)
    if a.std() == 0 or b.std() == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def best_lag_correlation(signal: np.ndarray, target: np.ndarray, max_lag: int = 3) -> tuple[float, int]:
    best = (-2.0, 0)
    for lag in range(-max_lag, max_lag + 1):
        a, b = (signal[: len(signal) - lag], target[lag:]) if lag >= 0 else (signal[-lag:], target[: len(target) + lag])
        best = max(best, (correlation(a, b), lag))
    return best


def frame_l2(pred: np.ndarray, gt: np.ndarray) -> float:
    n = min(len(pred), len(gt))
    return float(np.linalg.norm(pred[:n].astype(np.float64) - gt[:n], axis=1).mean())


def context_features(audio: np.ndarray, n_frames: int, fps: float) -> np.ndarray:
    """(n_frames, 80 * len(LINEAR_CONTEXT)): the log-mel front end around each motion frame's centre."""
    import torch

    from fdtools.audio.align import ENCODER_RATE_HZ
    from fdtools.audio.encoders import get_encoder

    with torch.no_grad():
        mel = get_encoder("logmel").frontend(torch.as_tensor(audio, dtype=torch.float32)[None])[0].numpy()
    centre = np.round((np.arange(n_frames) + 0.5) / fps * ENCODER_RATE_HZ).astype(np.int64)
    return np.concatenate([mel[np.clip(centre + k, 0, len(mel) - 1)] for k in LINEAR_CONTEXT], axis=1)


def fit_ridge(x: np.ndarray, y: np.ndarray, penalty: float = LINEAR_PENALTY):
    """Closed-form ridge regression on standardised features; returns a predictor clipped to y's range."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    mu, sd = x.mean(axis=0), x.std(axis=0) + 1e-6
    xs = (x - mu) / sd
    y_mean, y_min, y_max = y.mean(axis=0), y.min(axis=0), y.max(axis=0)
    weights = np.linalg.solve(xs.T @ xs + penalty * np.eye(xs.shape[1]), xs.T @ (y - y_mean))
    return lambda features: np.clip((features - mu) / sd @ weights + y_mean, y_min, y_max)


def take_features(ds, name: str) -> tuple[np.ndarray, np.ndarray]:
    seq = ds.sequence(name)
    return context_features(seq.audio, len(seq.frames), ds.fps), np.asarray(seq.frames, np.float64)


def linear_control(ds, train_takes: list[str], test_features: np.ndarray) -> np.ndarray:
    """Ridge regression from :func:`context_features` to the controls, fitted on ``train_takes``;
    the prediction for the test take's ``test_features``, clipped to the training range."""
    pairs = [take_features(ds, name) for name in train_takes]
    predict = fit_ridge(np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs]))
    return predict(test_features)


def linear_bounds(x: np.ndarray, y: np.ndarray, folds: int = 5) -> dict:
    """What a linear map of the same features reaches when it may see the test take itself (features
    ``x``, frames ``y``): fitted on the other contiguous fifths of the take (cross-validated), and fitted
    on the whole take and scored on the frames it was fitted to (optimistic: it has seen the answers).
    Per-frame L2 of each."""
    cross_validated = np.zeros_like(y)
    for block in np.array_split(np.arange(len(y)), folds):
        keep = np.ones(len(y), bool)
        keep[block] = False
        cross_validated[block] = fit_ridge(x[keep], y[keep])(x[block])
    return {"within_take_5fold": frame_l2(cross_validated, y), "fitted_on_the_take": frame_l2(fit_ridge(x, y)(x), y)}


def error_by_channel(ds, pred: np.ndarray, test_take: str, train_takes: list[str], top: int = 10) -> list[dict]:
    """The channels holding most of ``pred``'s squared error on the test take, with each take's mean."""
    gt = np.asarray(ds.sequence(test_take).frames, np.float64)
    squared = ((pred[: len(gt)] - gt) ** 2).sum(axis=0)
    names = ds.channel_names
    means = {name: np.asarray(ds.sequence(name).frames, np.float64).mean(axis=0) for name in [*train_takes, test_take]}
    return [{"channel": names[i], "share": round(float(squared[i] / squared.sum()), 3),
             "mean_by_take": {name: round(float(m[i]), 3) for name, m in means.items()}}
            for i in np.argsort(-squared)[:top]]


def controls(ds, split: dict) -> dict:
    """The model-free controls on the test take: loudness envelope, training mean pose, the linear map
    (with its bounds when fitted on the test take itself, and where its error lies)."""
    jaw = ds.channel_names.index(JAW_CONTROL)
    test = split["test"][0]
    gt_seq = ds.sequence(test)
    gt = gt_seq.frames
    envelope_r, envelope_lag = best_lag_correlation(frame_loudness(gt_seq.audio, len(gt)), gt[:, jaw])
    train_takes = sorted({member.split("@")[0] for member in split["train"]})
    train_frames = np.concatenate([ds.sequence(name).frames for name in train_takes])
    mean_pose = frame_l2(np.repeat(train_frames.mean(axis=0)[None], len(gt), axis=0), gt)
    test_features = context_features(gt_seq.audio, len(gt), ds.fps)
    linear = linear_control(ds, train_takes, test_features)
    linear_l2 = frame_l2(linear, gt)
    bounds = linear_bounds(test_features, np.asarray(gt, np.float64))
    by_channel = error_by_channel(ds, linear, test, train_takes)
    # how much of the gap one channel is: the linear map with its worst channel taken from the truth
    worst = ds.channel_names.index(by_channel[0]["channel"])
    worst_from_truth = linear.copy()
    worst_from_truth[:, worst] = gt[: len(linear), worst]
    return {"test_take": test, "train_takes": train_takes,
            "loudness_envelope_jaw_r": round(envelope_r, 3), "loudness_envelope_lag_frames": envelope_lag,
            "mean_pose_l2_whole_takes": round(mean_pose, 4),
            "linear_l2": round(linear_l2, 4), "linear_jaw_r": round(correlation(linear[:, jaw], gt[:, jaw]), 3),
            "linear_l2_over_mean_pose": round(linear_l2 / mean_pose, 3),
            "linear_within_test_take_5fold_l2_over_mean_pose": round(bounds["within_take_5fold"] / mean_pose, 3),
            "linear_fitted_on_test_take_l2_over_mean_pose": round(bounds["fitted_on_the_take"] / mean_pose, 3),
            "linear_l2_over_mean_pose_worst_channel_from_truth": round(frame_l2(worst_from_truth, gt) / mean_pose, 3),
            "linear_error_by_channel": by_channel}


def prepare(root: Path, work: Path, test_take: str, exclude: list[str]) -> Path:
    """Ingest the tree into WORK/facegood.zarr and write the take-holdout split (``test_take``: a name, last or none)."""
    from fdtools.ingest import ingest
    from fdtools.splits import split_dataset
    from fdtools.store import open_store

    store = work / "facegood.zarr"
    if not store.exists():
        ingest("facegood", root, store)
    params = {"test_takes": [test_take], "val_seconds": 10, "exclude": exclude}
    split_dataset(open_store(store, mode="r+")["facegood"], "take-holdout", params=params)
    return store


def english_speech(run, sampler: str, steps: int | None) -> list[dict]:
    from fdtools.audio.io import load_audio_16k
    from fdtools.sample.engine import generate

    jaw = run.meta["channel_names"].index(JAW_CONTROL)
    rows = []
    for wav in sorted((SHARED / "audio").glob("*.wav")):
        audio, _ = load_audio_16k(wav)
        pred = generate(run, audio, scheduler=sampler, steps=steps, seed=0)
        loud = frame_loudness(audio, len(pred))
        speech = loud > loud.max() - SPEECH_DB / 20 * np.log(10)
        rows.append({"file": wav.name, "seconds": round(len(audio) / 16_000, 2), "speech_frames": int(speech.sum()),
                     "silence_frames": int((~speech).sum()),
                     "jaw_mean_speech": round(float(pred[speech, jaw].mean()), 4) if speech.any() else None,
                     "jaw_mean_silence": round(float(pred[~speech, jaw].mean()), 4) if (~speech).any() else None,
                     "jaw_r_loudness": round(correlation(loud, pred[:, jaw]), 3)})
    return rows


def score(run_dir: Path, store: Path, work: Path, samplers: list[tuple[str, int | None]]) -> dict:
    from fdtools.evaluate.run import evaluate_run
    from fdtools.sample import load_run
    from fdtools.sample.engine import generate
    from fdtools.store import open_store

    ds = open_store(store)["facegood"]
    run = load_run(run_dir)
    jaw = ds.channel_names.index(JAW_CONTROL)
    split = ds.splits["take-holdout"]
    test = split["test"][0]
    donor = split["train"][0].split("@")[0]
    gt_seq = ds.sequence(test)
    gt = gt_seq.frames
    results: dict = {"test_take": test, "mismatched_audio_from": donor, "controls": controls(ds, split)}
    for sampler, steps in samplers:
        label = f"{sampler}{steps or ''}"
        document = evaluate_run(run_dir, store, out=work / f"evaluation-{label}", sampler=sampler, steps=steps)
        pred = open_store(work / f"evaluation-{label}" / "predictions.zarr")["facegood"]
        prediction = pred.sequence(pred.sequences[0]).frames
        donor_audio = ds.sequence(donor).audio
        audio = np.resize(donor_audio, len(gt_seq.audio)) if len(donor_audio) < len(gt_seq.audio) else donor_audio[: len(gt_seq.audio)]
        mismatched = generate(run, audio, n_frames=len(gt), scheduler=sampler, steps=steps, seed=0)
        l2 = frame_l2(prediction, gt)
        mean_pose = document["baselines"]["training_mean_pose"]["metrics"]["MBE"]["value"]
        mismatched_l2 = frame_l2(mismatched, gt)
        results[label] = {
            "l2": round(l2, 4), "evaluate_mbe": round(document["metrics"]["MBE"]["value"], 4),
            "jaw_r": round(correlation(prediction[:, jaw], gt[:, jaw]), 3),
            "mean_pose_l2": round(mean_pose, 4), "zeros_l2": round(document["baselines"]["zeros"]["metrics"]["MBE"]["value"], 4),
            "mismatched_l2": round(mismatched_l2, 4), "mismatched_jaw_r": round(correlation(mismatched[:, jaw], gt[:, jaw]), 3),
            "l2_over_mean_pose": round(l2 / mean_pose, 3), "l2_over_mismatched": round(l2 / mismatched_l2, 3),
            "error_by_channel": error_by_channel(ds, prediction, test, results["controls"]["train_takes"], top=5),
            "english_speech": english_speech(run, sampler, steps),
        }
    return results


def compare_with_bundled(run_dir: Path | None, store: Path, sampler: str, steps: int | None) -> dict:
    """The reproduced starter (``run_dir``; None: none) and the bundled one on every take and on the English
    speech (the given sampler, seed 0)."""
    from fdtools.sample import load_run
    from fdtools.sample.engine import generate
    from fdtools.store import open_store

    ds = open_store(store)["facegood"]
    jaw = ds.channel_names.index(JAW_CONTROL)
    runs = {"bundled": load_run("facegood-starter")}
    if run_dir is not None:
        runs["reproduced"] = load_run(run_dir)
    takes = {}
    for name in ds.sequences:
        seq = ds.sequence(name)
        row = {}
        for label, run in runs.items():
            pred = generate(run, seq.audio, n_frames=len(seq.frames), scheduler=sampler, steps=steps, seed=0)
            row[label] = {"l2": round(frame_l2(pred, seq.frames), 4), "jaw_r": round(correlation(pred[:, jaw], seq.frames[:, jaw]), 3)}
        takes[name] = row
    english = {label: english_speech(run, sampler, steps) for label, run in runs.items()}
    return {"sampler": f"{sampler}{steps or ''}", "takes": takes, "english_speech": english}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=SHARED / "facegood", help="FACEGOOD tree (default: the shared one)")
    parser.add_argument("--work", type=Path, default=None, help="working folder (default: a temporary one)")
    parser.add_argument("--test-take", default="last", help="take held out for scoring (default: the last by name)")
    parser.add_argument("--exclude", default="", help="comma list of takes left out of every split")
    parser.add_argument("--pipeline", default="facegood")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--reuse", action="store_true", help="score an existing run in WORK/run instead of training")
    parser.add_argument("--ddim-only", action="store_true", help="score with the pipeline's default sampler only (quicker, for choosing settings)")
    parser.add_argument("--controls-only", action="store_true", help="train nothing: report the model-free controls only (seconds)")
    parser.add_argument("--starter", action="store_true", help="reproduce the bundled facegood-starter and compare it with the bundled one")
    parser.add_argument("--bundled-only", action="store_true", help="score the bundled facegood-starter on every take and the English speech; train nothing")
    parser.add_argument("overrides", nargs="*", help="pipeline overrides, e.g. train.epochs=10")
    args = parser.parse_args()
    if not args.root.is_dir():
        raise SystemExit(f"bench_real: {args.root} not found (the FACEGOOD tree; give --root)")
    import torch

    from fdtools.pipeline import load_pipeline
    from fdtools.train.loop import train

    torch.set_num_threads(args.threads)
    work = args.work or Path(tempfile.mkdtemp(prefix="bench-real-"))
    work.mkdir(parents=True, exist_ok=True)
    exclude = [t for t in args.exclude.split(",") if t]
    store = prepare(args.root, work, "none" if args.starter or args.bundled_only else args.test_take, exclude)
    if args.controls_only:
        from fdtools.store import open_store

        ds = open_store(store)["facegood"]
        print(json.dumps(controls(ds, ds.splits["take-holdout"]), indent=2))
        return
    pipe = load_pipeline(args.pipeline, args.overrides)
    default_sampler = (pipe.sample.scheduler, pipe.sample.steps)
    run_dir = work / "run"
    result: dict = {"pipeline": pipe.name, "overrides": args.overrides, "threads": args.threads, "exclude": exclude}
    if args.bundled_only:
        result.update(compare_with_bundled(None, store, *default_sampler))
        print(json.dumps(result, indent=2))
        return
    if not args.reuse:
        load_before, wall, cpu = os.getloadavg()[0], time.perf_counter(), time.process_time()
        summary = train(pipe, store, run_dir)
        result["train"] = {"wall_s": round(time.perf_counter() - wall, 1), "cpu_s": round(time.process_time() - cpu, 1),
                           "load_1min_before": round(load_before, 2), "load_1min_after": round(os.getloadavg()[0], 2),
                           "epochs": pipe.train.epochs, "steps": summary["global_step"]}
    if args.starter:
        result.update(compare_with_bundled(run_dir, store, *default_sampler))
    else:
        samplers = [default_sampler] + ([] if args.ddim_only or default_sampler == ("ddpm", None) else [("ddpm", None)])
        result.update(score(run_dir, store, work, samplers))
    (work / "bench_real.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
