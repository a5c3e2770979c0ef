"""docs/fidelity.md is the record of every reference behaviour; the paper pipelines must agree with it."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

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
