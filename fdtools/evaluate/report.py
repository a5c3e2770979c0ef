"""The evaluation report: ``metrics.json`` (every value with its definition and units),
``metrics.md`` (the paper's table layout and scale) and ``per_sequence.csv``."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from fdtools.evaluate.score import METRICS, ScoreResult
from fdtools.train.checkpoint import atomic_write_text

DEFINITIONS = {
    "vertex": {
        "MVE": "mean over all frames (all sequences concatenated) and all vertices of ||gt - pred||_2; frame-weighted "
               "(FaceDiffuser evaluation/compute_objective_metrics.py, after CodeTalker)",
        "LVE": "mean over all frames of the max over lip vertices of ||gt - pred||_2^2 (the squared L2 error of the worst lip "
               "vertex per frame); frame-weighted (FaceFormer / CodeTalker)",
        "FDD": "mean over sequences of s_gt - s_pred, s = mean over upper-face vertices of the std over time of "
               "||x_t - template||_2^2 (CodeTalker upper-face dynamics deviation)",
        "ABS_FDD": "mean over sequences of |s_gt - s_pred| (s as for FDD)",
        "Diversity": "the paper's Diversity: mean over test sequences of the mean over pairs of training-subject conditions "
                     "i < j of the mean over frames and vertices of ||P_i - P_j||_2 (across conditions, not samples; it includes sampling "
                     "noise only under sample.condition_noise: per_condition, the reference's fresh noise per condition)",
    },
    "rig": {
        "MBE": "mean over sequences of the mean over frames of ||gt_t - pred_t||_2 over all channels; sequence-weighted "
               "(FaceDiffuser evaluation/compute_objective_metrics_blendshape.py, printed there as MVE)",
        "LBE": "MBE restricted to the mouth channels: a mean per-frame L2 norm, not a max of squares (printed there as LVE)",
        "FDD": "mean over sequences of s_gt - s_pred, s the upper-face activity of the formula named in rig_fdd",
        "ABS_FDD": "mean over sequences of |s_gt - s_pred| (s as for FDD)",
        "Diversity": "mean over test sequences of the mean over pairs of conditions i < j of the mean over frames of "
                     "||P_i - P_j||_2 over the channels",
    },
}
# rig FDD's two upper-face activities (fdtools.metrics.rig.RIG_FDD_FORMULAS)
RIG_FDD_DEFINITIONS = {
    "summed": "s = std over time of the sum over upper-face channels of the squared raw channel value (the reference's "
              "compute_objective_metrics_blendshape.py; the vertex formula with the channels as one point's coordinates)",
    "channel_mean": "s = mean over upper-face channels of the std over time of the squared raw channel value (fdtools; "
                    "each channel taken as its own point)",
}
SAMPLE_DIVERSITY = {
    "pairwise": "mean over (sequence, condition) of the mean over sample pairs i < j of the mean over frames (and vertices) "
                "of the L2 distance between samples i and j within the region (fdtools' sample diversity across seeds)",
    "spread": "mean over (sequence, condition) of the mean over frames and coordinates of the standard deviation across the K samples",
}
PAPER_SCALE = {"vertex": {"MVE": 1e-3, "LVE": 1e-4, "FDD": 1e-5, "Diversity": 1e-3}, "rig": {"MBE": 1.0, "LBE": 1.0, "FDD": 1.0}}
SQUARED = {"LVE", "FDD", "ABS_FDD"}


def units_of(metric: str, kind: str, base: str) -> str:
    if metric in SQUARED:
        return f"({base})^2"
    return base


def describe(metric: str, value: float | None, kind: str, base_units: str) -> dict[str, Any]:
    return {"value": value, "definition": DEFINITIONS[kind][metric], "units": units_of(metric, kind, base_units)}


def result_document(result: ScoreResult, kind: str, base_units: str) -> dict[str, Any]:
    doc: dict[str, Any] = {"metrics": {m: describe(m, result.metrics.get(m), kind, base_units) for m in METRICS[kind] if m in result.metrics}}
    if result.condition_diversity is not None:
        doc["metrics"]["Diversity"] = describe("Diversity", result.condition_diversity, kind, base_units)
    if result.sample_diversity:
        doc["sample_diversity"] = {
            key: {"value": value, "definition": SAMPLE_DIVERSITY[key.split(":")[1]], "units": base_units}
            for key, value in sorted(result.sample_diversity.items())}
        doc["num_samples"] = result.num_samples
    if len(result.per_condition) > 1:
        doc["per_condition"] = result.per_condition
    doc["per_replicate"] = result.per_replicate
    return doc


def _fmt(value: float | None, scale: float) -> str:
    return "–" if value is None else f"{value / scale:.4f}"


def markdown_table(rows: list[tuple[str, ScoreResult]], kind: str, *, show_diversity: bool) -> str:
    scale = PAPER_SCALE[kind]
    names = [m for m in scale if m != "Diversity"] + (["Diversity"] if show_diversity and "Diversity" in scale else [])
    arrows = {"Diversity": "↑"}

    def header(m: str) -> str:
        exp = f" ×10^{int(round(math.log10(scale[m])))}" if scale[m] != 1.0 else ""
        return f"{m} {arrows.get(m, '↓')}{exp}"

    lines = ["| method | " + " | ".join(header(m) for m in names) + " |", "|---|" + "---|" * len(names)]
    for label, result in rows:
        values = [result.condition_diversity if m == "Diversity" else result.metrics.get(m) for m in names]
        lines.append(f"| {label} | " + " | ".join(_fmt(v, scale[m]) for v, m in zip(values, names)) + " |")
    return "\n".join(lines)


def _recipe(normalization: Any) -> str:
    return str(normalization.get("recipe", "none")) if isinstance(normalization, dict) else str(normalization)


def write_markdown(path: Path, document: dict[str, Any], rows: list[tuple[str, ScoreResult]], main: ScoreResult, kind: str) -> str:
    show_div = any(r.condition_diversity is not None for _, r in rows)
    regions = document["regions"]
    lines = [f"# Evaluation of {document['run']}", "",
             f"Protocol **{document['protocol']}** on {document['dataset']} split `{document['split']['scheme']}/{document['split']['name']}`: "
             f"{document['split']['scored']} members"
             + (f" × {len(document['split']['conditions'])} training-subject conditions (metrics averaged over conditions)" if document["protocol"] == "test-b" else "")
             + f", {main.num_samples} sample(s) each; sampler {document['sampling']['sampler']} with {document['sampling']['steps']} steps.",
             f"Regions: `{regions['region_set']}` ({regions['source']}): lips `{regions['lips']['name']}` ({regions['lips']['count']})"
             + (f", upper face `{regions['upper_face']['name']}` ({regions['upper_face']['count']})" if regions.get("upper_face") else ", no upper-face region (no FDD)")
             + ".",
             f"Units: {document['units']} (normalisation recipe: {_recipe(document['normalization'])}; see metrics.json); squared metrics in those units squared. "
             + ("The table uses the paper's scale (MVE ×10⁻³, LVE ×10⁻⁴, FDD ×10⁻⁵, Diversity ×10⁻³); the paper labels these mm "
                "although its data are normalised." if kind == "vertex" else "The paper gives no units for rig metrics."),
             "", markdown_table(rows, kind, show_diversity=show_div), ""]
    if document.get("controls_note"):
        lines += [f"Note: {document['controls_note']}.", ""]
    if main.sample_diversity:
        lines += [f"Sample diversity across {main.num_samples} seeds (units {document['units']}):", "",
                  "| region | pairwise distance | spread (std) |", "|---|---|---|"]
        regions_seen = sorted({k.split(':')[0] for k in main.sample_diversity})
        for region in regions_seen:
            lines.append(f"| {region} | {main.sample_diversity.get(region + ':pairwise', float('nan')):.6g} | "
                         f"{main.sample_diversity.get(region + ':spread', float('nan')):.6g} |")
        lines.append("")
    if len(main.per_condition) > 1:
        metric_names = [m for m in METRICS[kind] if m in main.metrics]
        lines += ["Per condition (this run):", "", "| condition | " + " | ".join(metric_names) + " |", "|---|" + "---|" * len(metric_names)]
        for cond, values in main.per_condition.items():
            lines.append(f"| {cond} | " + " | ".join(f"{values[m]:.6g}" for m in metric_names) + " |")
        lines.append("")
    if document.get("plots"):
        lines += ["Plots: " + ", ".join(f"[{k}]({Path(v).name})" for k, v in document["plots"].items()), ""]
    text = "\n".join(lines)
    atomic_write_text(path, text)
    return text


def write_per_sequence(path: Path, rows: list[tuple[str, ScoreResult]], kind: str) -> None:
    metric_names = [m for m in METRICS[kind] if m != "ABS_FDD"]
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["method", "member", "sequence", "subject", "condition", "sample", "frames", *metric_names])
    for label, result in rows:
        for row in result.rows:
            values = row["values"]
            writer.writerow([label, row["member"], row["sequence"], row["subject"], row["condition"], row["sample"],
                             int(row["terms"]["frames"]), *("" if values.get(m) is None else f"{values[m]:.9g}" for m in metric_names)])
    atomic_write_text(path, buffer.getvalue())


def definitions(kind: str, base_units: str) -> dict[str, dict[str, str]]:
    """Definition and units of every metric name the report uses (per_condition / per_replicate values too)."""
    return {m: {"definition": d, "units": units_of(m, kind, base_units)} for m, d in DEFINITIONS[kind].items()}


def write_json(path: Path, document: dict[str, Any]) -> None:
    atomic_write_text(path, json.dumps(document, indent=2, default=str) + "\n")
