"""The "does it learn from the audio" check used by ``fdtools demo`` and ``benchmarks/bench_learns.py``.

For each (sampler, steps) it runs :func:`fdtools.evaluate.evaluate_run` on the pipeline's test split
(Test-A) and reports the lip error (LVE for vertex data, LBE for rigs) of

* the trained model with the right audio,
* the control *mismatched audio*: the same model driven by another test member's audio, cut or
  repeated to the same length (a model that ignores its audio does as well with it),
* the baselines: vertex, the neutral template and the training mean displacement; rig, the training
  mean pose and zeros,

with ``improvement_<sampler>_vs_<other>`` = 1 - model / other for each control and baseline.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

DEFAULT_SAMPLERS = (("ddim", 20),)


def evaluate_lip_error(store: str | Path, run_dir: str | Path, pipe: Any, *, samplers=DEFAULT_SAMPLERS, checkpoint: str = "best",
                       out: str | Path | None = None, head: str | None = None) -> dict[str, Any]:
    """Score the pipeline's test split with each (scheduler, steps); reports land in ``out`` (default RUN/evaluation).

    For a joint run, ``head`` names the head and ``pipe`` is that head's pipeline (``Pipeline.head_pipeline``).
    """
    from fdtools.evaluate.run import evaluate_run, lip_error_summary

    out = Path(out) if out is not None else Path(run_dir) / "evaluation"
    result: dict[str, Any] = {}
    for scheduler, steps in samplers:
        started = time.perf_counter()
        label = f"{scheduler}{steps if steps is not None else 'all'}"
        document = evaluate_run(run_dir, store, out=out / (f"{head}-{label}" if head else label), protocol="test-a", sampler=scheduler,
                                steps=steps, checkpoint=checkpoint, dataset=pipe.dataset, head=head)
        summary = lip_error_summary(document)
        label = f"{scheduler}{document['sampling']['steps']}"
        name = summary["metric"]
        result.update(test_sequences=document["split"]["scored"], metric=name, units=summary["units"])
        result[f"{name}_{label}"] = summary["value"]
        for key, value in summary.items():
            if key.endswith("_baseline"):
                result[f"{name}_{key}"] = value
            elif key.endswith("_control"):
                result[f"{name}_{key[:-len('_control')]}_{label}"] = value
        for key, margin in summary["margins"].items():
            result[f"improvement_{label}_vs_{key.rsplit('_', 1)[0]}"] = margin
        result[f"sampling_seconds_{label}"] = round(time.perf_counter() - started, 1)
        result[f"report_{label}"] = document["files"]["metrics.md"]
        result[f"plots_{label}"] = document["plots"]
        result[f"table_{label}"] = document["table"]
    return result


def margin_words(margin: float | None) -> str:
    """1 - model / other in words: '35% below' or '4% above'."""
    if margin is None:
        return "n/a vs"
    return f"{100 * margin:.0f}% below" if margin >= 0 else f"{-100 * margin:.0f}% above"
