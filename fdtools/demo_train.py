"""The training half of ``fdtools demo``: train a demo pipeline briefly, then score its lip error."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable


def train_and_evaluate(pipeline_name: str, store: Path, run_dir: Path, *, dataset: str, epochs: int | None = None,
                       log: Callable[[str], None] = print) -> dict[str, Any]:
    """Train (or resume) ``pipeline_name`` on ``dataset`` and report LVE/LBE on its test split vs the baselines."""
    from fdtools.metrics.lip_error import evaluate_lip_error
    from fdtools.pipeline import load_pipeline
    from fdtools.train.checkpoint import LAST
    from fdtools.train.loop import train

    overrides = [f"train.epochs={epochs}"] if epochs else []
    pipe = load_pipeline(pipeline_name, overrides)
    resume = (run_dir / LAST).is_file()

    def report(event: str, data: dict[str, Any]) -> None:
        if event == "epoch_end" and (data["epoch"] % 10 == 0 or data["epoch"] == pipe.train.epochs):
            losses = ", ".join(f"{k} {data[k]:.4f}" for k in ("train_loss", "val_loss") if data.get(k) is not None)
            log(f"train {pipeline_name}: epoch {data['epoch']}/{pipe.train.epochs} {losses}")

    summary = train(pipe, store, run_dir, dataset=dataset, resume=resume, reporter=report)
    result = evaluate_lip_error(store, run_dir, pipe)
    metric = result["metric"]
    value = next(v for k, v in result.items() if k.startswith(f"{metric}_") and not k.endswith("_baseline"))
    baselines = {k[len(metric) + 1:-len("_baseline")]: v for k, v in result.items() if k.endswith("_baseline")}
    log(f"evaluate {pipeline_name}: {metric} {value:.4g} on {result['test_sequences']} test sequences; baselines "
        + ", ".join(f"{k} {v:.4g} ({100 * (1 - value / v):.0f}% lower)" for k, v in baselines.items()))
    return {"run": str(run_dir), "best": summary["best"], **result}
