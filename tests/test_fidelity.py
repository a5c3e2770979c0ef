"""docs/fidelity.md is the record of every reference behaviour; the paper pipelines must agree with it."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from fdtools.formats import get_reader
from fdtools.pipeline import Pipeline, load_pipeline, resolve_pipeline_path
from fdtools.splits import get_scheme

TABLE = Path(__file__).resolve().parents[1] / "docs" / "fidelity.md"
PAPER_PIPELINES = ("biwi", "vocaset", "multiface", "beat", "uudamm")
COLUMNS = ["area", "reference behaviour", "option", "reference", "fdtools default", "paper pipelines", "pipeline value", "reproduced"]
# pipeline keys that are run plumbing with no reference counterpart
NOT_REFERENCE_BEHAVIOURS = {"sample.seed", "sample.eta", "train.unseen_subject", "train.val_max_frames", "train.num_workers", "train.device",
                            "train.max_steps_per_epoch"}
_LITERAL = re.compile(r"^`([^`]*)`$")


def table_rows() -> list[dict[str, str]]:
    lines = [ln for ln in TABLE.read_text(encoding="utf-8").splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == COLUMNS, header
    rows = []
    for line in lines[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split(" | ")]
        assert len(cells) == len(COLUMNS), line
        rows.append(dict(zip(COLUMNS, cells)))
    return rows


def literal(cell: str) -> str | None:
    """The text of a backticked cell, or None for prose."""
    match = _LITERAL.match(cell)
    return match[1] if match else None


def render(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return repr(value)


_MISSING = object()


def resolve(pipe: Pipeline, option: str) -> Any:
    """The value ``option`` (``section.key`` or ``section.options.key``) takes in a resolved pipeline."""
    doc = pipe.to_dict()
    parts = option.split(".")
    if parts[:2] == ["ingest", "options"]:
        options = doc["ingest"].get("options") or {}
        if parts[2] in options:
            return options[parts[2]]
        reader = get_reader(doc["ingest"]["format"])
        return {o.name: o.default for o in reader.options}.get(parts[2], _MISSING)
    if parts[:2] == ["split", "params"]:
        return get_scheme(pipe.split.scheme).resolve_params(pipe.split.params).get(parts[2], _MISSING)
    node: Any = doc
    for part in parts:
        if not isinstance(node, dict) or part not in node:
            return _MISSING
        node = node[part]
    return node


def default_value(option: str, pipe: Pipeline) -> Any:
    """fdtools' default for ``option``: the dataclass default, or the reader's / scheme's for ``pipe``."""
    section = option.split(".")[0]
    if section in ("ingest", "split") and option.split(".")[1] in ("options", "params"):
        bare = Pipeline.from_dict({"name": "d", "ingest": {"format": pipe.ingest["format"]}, "split": {"scheme": pipe.split.scheme}})
        return resolve(bare, option)
    return resolve(Pipeline.from_dict({"name": "d", "split": {"scheme": "random"}}), option)


def fidelity_problems(pipelines: dict[str, Pipeline]) -> list[str]:
    """Every disagreement between the table and ``pipelines`` (name -> resolved pipeline)."""
    problems = []
    for row in table_rows():
        option = row["option"]
        if option == "—":
            continue
        option = literal(option) or option
        expected = literal(row["pipeline value"])
        for name in [n.strip() for n in row["paper pipelines"].split(",")]:
            value = resolve(pipelines[name], option)
            if value is _MISSING:
                problems.append(f"{name}: no option {option}")
            elif render(value) != expected:
                problems.append(f"{name}: {option} is {render(value)!r}, the table says {expected!r} ({row['reference behaviour']})")
    return problems


@pytest.fixture(scope="module")
def paper() -> dict[str, Pipeline]:
    return {name: load_pipeline(name) for name in PAPER_PIPELINES}


def test_paper_pipelines_resolve_to_the_table(paper):
    assert fidelity_problems(paper) == []


def test_a_pipeline_that_drifts_from_the_table_fails(paper):
    drifted = dict(paper, biwi=load_pipeline("biwi", ["train.batch_size=8"]), beat=load_pipeline("beat", ["model.audio_path=project"]))
    problems = fidelity_problems(drifted)
    assert len(problems) == 2
    assert any("biwi: train.batch_size is '8'" in p for p in problems) and any("beat: model.audio_path" in p for p in problems)


def test_reproduced_column_agrees_with_the_values():
    for row in table_rows():
        reference, value = literal(row["reference"]), literal(row["pipeline value"])
        reproduced = row["reproduced"]
        assert reproduced.startswith(("yes", "no")), row
        if row["option"] == "—" or reference is None or value is None:
            continue
        assert reproduced.startswith("yes") == (reference == value), row


def test_defaults_column_is_fdtools_default(paper):
    for row in table_rows():
        default = literal(row["fdtools default"])
        if row["option"] == "—" or default is None:
            continue
        option = literal(row["option"])
        first = paper[row["paper pipelines"].split(",")[0].strip()]
        assert render(default_value(option, first)) == default, row


def test_every_reference_setting_of_a_paper_pipeline_is_in_the_table():
    rows = table_rows()
    covered = {(literal(r["option"]), n.strip()) for r in rows if r["option"] != "—" for n in r["paper pipelines"].split(",")}
    for name in PAPER_PIPELINES:
        doc = yaml.safe_load(resolve_pipeline_path(name).read_text())
        options = [f"{section}.{key}" for section in ("model", "diffusion", "train", "sample", "evaluate") for key in doc.get(section) or {}]
        options += [f"ingest.options.{key}" for key in (doc.get("ingest") or {}).get("options") or {}]
        options += [f"split.params.{key}" for key in (doc.get("split") or {}).get("params") or {}]
        for option in options:
            if option not in NOT_REFERENCE_BEHAVIOURS:
                assert (option, name) in covered, f"{name}: {option} is set but docs/fidelity.md has no row for it"


def test_the_issue_named_options_have_rows():
    options = {literal(r["option"]) for r in table_rows()}
    for option in ("model.audio_path", "train.amp", "sample.checkpoint", "sample.frame_count", "train.subject_order",
                   "train.val_unseen_conditions", "train.batch_size", "train.window_frames", "train.windows_per_take",
                   "split.scheme", "ingest.options.normalize"):
        assert option in options
    areas = {r["area"] for r in table_rows()}
    assert {"model", "diffusion", "training", "data", "metrics", "splits", "sampling"} <= areas


def test_fast_variants_carry_fdtools_choices():
    for name in PAPER_PIPELINES:
        fast = load_pipeline(f"{name}-fast")
        assert fast.train.amp == "auto" and fast.train.batch_size == 8 and fast.sample.checkpoint == "best"
        assert fast.sample.frame_count == "duration" and fast.model.audio_path == "project"
        assert fast.model.normalize == "standardize" and fast.model.timestep_embedding == "sinusoidal"


# --- reference constants, written here as the reference's code has them (never the package's constant) ---

def test_multiface_minmax_bounds_are_the_reference_digits():
    from fdtools.formats.multiface import FACEDIFFUSER_MINMAX, facediffuser_minmax

    # FaceDiffuser data/multiface/preprocess.py: maxs = [125.922, 185.79601, 75.365097], mins = [-117.798, -213.735, -177.091]
    assert FACEDIFFUSER_MINMAX["max"] == [125.922, 185.79601, 75.365097]
    assert FACEDIFFUSER_MINMAX["min"] == [-117.798, -213.735, -177.091]
    coords = np.array([[0.0, 0.0, 0.0], [10.5, -20.25, 30.125]])
    maxs, mins = [125.922, 185.79601, 75.365097], [-117.798, -213.735, -177.091]
    expected = [[(c[i] - mins[i]) / (maxs[i] - mins[i]) * 2 - 1 for i in range(3)] for c in coords]  # the reference's arithmetic
    np.testing.assert_array_equal(facediffuser_minmax(coords), np.asarray(expected, np.float32))


def test_region_thresholds_and_rig_masks_are_the_reference_literals():
    from fdtools.evaluate.regions import reference_rig_masks
    from fdtools.formats.regions import SOFT_MASK_FILES
    from fdtools.rigs import F51_ORDER

    # compute_objective_metrics.py: weighted_mouth_mask > 0.1, forehead_mask > 0.4
    assert ("lips_soft", 0.1) in SOFT_MASK_FILES["weighted_mouth_mask.txt"]
    assert ("upper_face_soft", 0.4) in SOFT_MASK_FILES["forehead_mask.txt"]
    # compute_objective_metrics_blendshape.py main_beat
    mouth, upper, _ = reference_rig_masks(list(F51_ORDER))
    assert mouth.tolist() == [23, 25, 27, 28, 31, 37, 39, 40, 41, 42, 47, 48]
    assert upper.tolist() == [8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 49, 50]
    # ... and main (UUDaMM): mouth = range(94, 114) + range(146, 178) + range(183, 192), upper = the rest of 192
    mouth, upper, _ = reference_rig_masks([f"c{i}" for i in range(192)])
    assert mouth.tolist() == list(range(94, 114)) + list(range(146, 178)) + list(range(183, 192)) and len(mouth) == 61
    assert upper.tolist() == [c for c in range(192) if c not in mouth.tolist()] and len(upper) == 131


def test_region_sizes_are_the_reference_counts(shared_data):
    from fdtools.formats.regions import load_regions

    biwi = load_regions(shared_data / "regions" / "biwi", 23370)
    assert (len(biwi["lips"].indices), len(biwi["upper_face"].indices)) == (4996, 7784)
    masks = load_regions(shared_data / "masks", 6172)
    assert (len(masks["lips_soft"].indices), len(masks["upper_face_soft"].indices)) == (1438, 656)


def test_step_counts_seeds_and_schedule_are_the_reference_literals(paper):
    from fdtools.diffusion.schedules import make_betas
    from fdtools.splits.seeded import BEAT_CLIP_SEED

    # README / pretrained BIWI: --diff_steps 500; main.py's --diff_steps default 1000 for the others
    assert {n: p.diffusion["num_train_timesteps"] for n, p in paper.items()} == {"biwi": 500, "vocaset": 1000, "multiface": 1000,
                                                                                "beat": 1000, "uudamm": 1000}
    assert {n: p.train.epochs for n, p in paper.items() if n in ("biwi", "vocaset", "multiface")} == {"biwi": 51, "vocaset": 51, "multiface": 51}
    assert all(p.train.batch_size == 1 and p.train.lr == 0.0001 and p.model.dropout == 0.3 for p in paper.values())
    assert {n: p.model.gru_layers for n, p in paper.items()} == {"biwi": 2, "vocaset": 2, "multiface": 2, "beat": 2, "uudamm": 4}
    assert BEAT_CLIP_SEED == 42  # train_test_split(..., random_state=42)
    params = get_scheme("beat-clip").resolve_params(paper["beat"].split.params)
    assert params["clip_seconds"] == 10 and list(params["speakers"]) == [2, 4, 6, 8]
    # guided-diffusion's cosine schedule: s = 0.008, betas clipped at 0.999
    T = 500
    alpha_bar = [math.cos((t / T + 0.008) / 1.008 * math.pi / 2) ** 2 for t in range(T + 1)]
    expected = [min(1 - alpha_bar[i + 1] / alpha_bar[i], 0.999) for i in range(T)]
    np.testing.assert_array_equal(make_betas("cosine", T), expected)


def test_rig_fdd_of_the_paper_pipelines_is_the_reference_sum(paper):
    from fdtools.metrics import rig

    assert {n: p.evaluate.rig_fdd for n, p in paper.items() if n in ("beat", "uudamm")} == {"beat": "summed", "uudamm": "summed"}
    frames = np.array([[0.0, 1.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    # x^2 summed over channels per frame: 1, 1, 2, 0 -> population std 0.70710...; per channel: std of (0,1,1,0) = 0.5 each
    assert rig.upper_activity(frames, np.array([0, 1]), "summed") == pytest.approx(math.sqrt(0.5))
    assert rig.upper_activity(frames, np.array([0, 1]), "channel_mean") == pytest.approx(0.5)


def test_condition_noise_of_the_vertex_paper_pipelines_is_fresh_per_condition(paper):
    assert {n: p.sample.condition_noise for n, p in paper.items()} == {"biwi": "per_condition", "vocaset": "per_condition",
                                                                       "multiface": "per_condition", "beat": "shared", "uudamm": "shared"}
