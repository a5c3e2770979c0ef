"""The training half of ``fdtools demo``: train a demo pipeline briefly, then evaluate it (``fdtools evaluate``'s
code path: metrics table, plots, lip error against the controls and baselines)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable


def _epoch_reporter(pipeline_name: str, epochs: int, log: Callable[[str], None]) -> Callable[[str, dict[str, Any]], None]:
    """Log the losses of every 10th and the last epoch (a joint run's per-head validation losses too)."""
    def report(event: str, data: dict[str, Any]) -> None:
        if event == "epoch_end" and (data["epoch"] % 10 == 0 or data["epoch"] == epochs):
            losses = ", ".join(f"{k.replace('val_loss_', 'val_loss ')} {v:.4f}" for k, v in data.items()
                               if (k in ("train_loss", "val_loss") or k.startswith("val_loss_")) and v is not None)
            log(f"train {pipeline_name}: epoch {data['epoch']}/{epochs} {losses}")

    return report


def _headline(result: dict[str, Any]) -> tuple[str, str, float]:
    """(metric, sampler label, value) of an ``evaluate_lip_error`` result."""
    metric = result["metric"]
    label = next(k[len("table_"):] for k in result if k.startswith("table_"))
    return metric, label, result[f"{metric}_{label}"]


def train_and_evaluate(pipeline_name: str, store: Path, run_dir: Path, *, dataset: str, epochs: int | None = None,
                       log: Callable[[str], None] = print) -> dict[str, Any]:
    """Train (or resume) ``pipeline_name`` on ``dataset`` and report LVE/LBE on its test split vs the baselines."""
    from fdtools.evaluate.lip_error import evaluate_lip_error, margin_words
    from fdtools.pipeline import load_pipeline
    from fdtools.train.checkpoint import LAST
    from fdtools.train.loop import train

    overrides = [f"train.epochs={epochs}"] if epochs else []
    pipe = load_pipeline(pipeline_name, overrides)
    resume = (run_dir / LAST).is_file()
    summary = train(pipe, store, run_dir, dataset=dataset, resume=resume, reporter=_epoch_reporter(pipeline_name, pipe.train.epochs, log))
    result = evaluate_lip_error(store, run_dir, pipe, out=run_dir / "evaluation")
    metric, label, value = _headline(result)
    log(f"evaluate {pipeline_name} ({result['test_sequences']} test sequences, {label}):\n{_table_only(result[f'table_{label}'])}")
    margins = {k[len(f"improvement_{label}_vs_"):]: v for k, v in result.items() if k.startswith(f"improvement_{label}_vs_")}
    log(f"evaluate {pipeline_name}: {metric} {value:.4g}; " + ", ".join(f"{margin_words(v)} {k.replace('_', ' ')}" for k, v in margins.items()))
    log(f"evaluate {pipeline_name}: report {result[f'report_{label}']}; plots " + ", ".join(result[f"plots_{label}"].values()))
    return {"run": str(run_dir), "best": summary["best"], **result}


def train_and_evaluate_joint(pipe: Any, store: Path, run_dir: Path, *, singles: dict[str, dict[str, Any]] | None = None,
                             log: Callable[[str], None] = print) -> dict[str, Any]:
    """Train (or resume) the joint pipeline ``pipe`` and score each head on its own test split, next to
    the single-dataset demo run of that dataset when ``singles`` (dataset -> its summary) has one."""
    from fdtools.evaluate.lip_error import evaluate_lip_error
    from fdtools.train.checkpoint import LAST
    from fdtools.train.loop import train

    summary = train(pipe, store, run_dir, resume=(run_dir / LAST).is_file(), reporter=_epoch_reporter(pipe.name, pipe.train.epochs, log))
    heads: dict[str, Any] = {}
    for head in pipe.heads:
        head_pipe = pipe.head_pipeline(head)
        result = evaluate_lip_error(store, run_dir, head_pipe, out=run_dir / "evaluation", head=head)
        metric, label, value = _headline(result)
        single = (singles or {}).get(head_pipe.dataset)
        versus = ""
        if single and single.get(f"{metric}_{label}"):
            result["joint_over_single"] = value / single[f"{metric}_{label}"]
            versus = f" (single-dataset run: {single[f'{metric}_{label}']:.4g}; joint/single {result['joint_over_single']:.2f})"
        log(f"evaluate {pipe.name} head {head}: {metric} {value:.4g}{versus}; report {result[f'report_{label}']}")
        heads[head] = {k: v for k, v in result.items() if not k.startswith("table_")}
    return {"run": str(run_dir), "best": summary["best"], "heads": heads}


def _table_only(markdown: str) -> str:
    """The metrics table of a metrics.md report (its lines starting with '|')."""
    return "\n".join(line for line in markdown.splitlines() if line.startswith("|"))
