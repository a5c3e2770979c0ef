"""Lip error of a trained run on a held-out split, against neutral baselines (the "does it learn" check).

* vertex data: LVE (:func:`fdtools.metrics.vertex.lve`) of the predictions vs the subject template
  repeated over time;
* rig data: LBE (:func:`fdtools.metrics.rig.lbe`) vs the training-set mean pose and vs zeros.

Used by ``fdtools demo`` and ``benchmarks/bench_learns.py``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.splits import member_name

DEFAULT_SAMPLERS = (("ddim", 20),)


def _baselines(ds: Any, pipe: Any, gts: list, templates: list, stride: int) -> dict:
    """Neutral predictions to beat: the template (vertex) or the training mean pose and zeros (rig)."""
    if ds.kind == "vertex":
        return {"template": [np.repeat(t.reshape(1, -1), len(g), axis=0) for t, g in zip(templates, gts)]}
    total, count = 0.0, 0  # the training-set mean pose, streamed sequence by sequence
    for name in dict.fromkeys(member_name(m) for m in ds.splits[pipe.split.scheme][pipe.split.train]):
        frames = ds.sequence(name).frames[::stride].astype(np.float64)
        total, count = total + frames.sum(axis=0), count + len(frames)
    mean_pose = total / count
    return {"mean_pose": [np.repeat(mean_pose[None], len(g), axis=0) for g in gts], "zeros": [np.zeros_like(g) for g in gts]}


def evaluate_lip_error(store: str | Path, run_dir: str | Path, pipe: Any, *, samplers=DEFAULT_SAMPLERS, checkpoint: str = "best",
                       head: str | None = None) -> dict:
    """Sample every sequence of the pipeline's test split with each (scheduler, steps) and score it.

    For a joint run, ``head`` names the head and ``pipe`` is that head's pipeline (``Pipeline.head_pipeline``).
    """
    import fdtools as fdt
    from fdtools.metrics import rig as rig_metrics
    from fdtools.metrics import vertex as vertex_metrics
    from fdtools.sample import generate, load_run

    run = load_run(run_dir, checkpoint, head=head)
    ds = fdt.open_store(store)[pipe.dataset]
    test = list(dict.fromkeys(member_name(m) for m in ds.splits[pipe.split.scheme][pipe.split.test]))  # whole takes
    stride = int(run.meta["frame_stride"])
    seqs = [ds.sequence(name) for name in test]
    gts = [s.frames[::stride] for s in seqs]
    templates = [s.template for s in seqs]
    if ds.kind == "vertex":
        lips = ds.regions["lips"]
        metric, name = (lambda p: vertex_metrics.lve(p, gts, lips)), "LVE"
    else:
        mouth = ds.region_channels("mouth")
        metric, name = (lambda p: rig_metrics.lbe(p, gts, mouth)), "LBE"
    result: dict = {"test_sequences": len(test), "metric": name, "units": ds.units}
    for base, frames in _baselines(ds, pipe, gts, templates, stride).items():
        result[f"{name}_{base}_baseline"] = metric(frames)
    for scheduler, steps in samplers:
        started = time.perf_counter()
        preds = [generate(run, s.audio, n_frames=len(g), subject=s.subject if s.subject in run.train_subjects else None,
                          template=s.template, scheduler=scheduler, steps=steps, seed=0) for s, g in zip(seqs, gts)]
        label = f"{scheduler}{steps or run.checkpoint['scheduler']['num_train_timesteps']}"
        value = metric(preds)
        result[f"{name}_{label}"] = value
        result[f"sampling_seconds_{label}"] = round(time.perf_counter() - started, 1)
        for key in [k for k in result if k.endswith("_baseline")]:
            result[f"improvement_{label}_vs_{key[len(name) + 1:-len('_baseline')]}"] = 1 - value / result[key]
    return result
