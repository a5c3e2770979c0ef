"""Every command's options are checked at the command line: numbers against a declared range, text
for emptiness and control characters, devices against the machine; pipeline values at config loading."""

from __future__ import annotations

import json
import math

import pytest
import typer
import typer.main
import typer.testing
from typer.models import OptionInfo
from typer.testing import CliRunner

from fdtools._resources import load_schema
from fdtools.cli import app
from fdtools.cli._checks import iter_command_values, unranged_options
from fdtools.errors import ConfigError
from fdtools.pipeline import load_pipeline

runner = CliRunner()
VALUES = list(iter_command_values(app))
NUMERIC = [v for v in VALUES if v.kind in (int, float) and not v.is_count and isinstance(v.info, OptionInfo)]
TEXT = [v for v in VALUES if v.kind is str and isinstance(v.info, OptionInfo) and v.flag != "--device"]


@pytest.fixture(scope="module")
def invoke():
    """``runner.invoke(app, args)`` with the click command built once (building it takes most of a call)."""
    command = typer.main.get_command(app)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(typer.testing, "_get_command", lambda _app: command)
        yield lambda args: runner.invoke(app, args)


def _one_line_refusal(invoke, args: list[str], *fragments: str) -> str:
    result = invoke(args)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, (args, result.output)
    assert len(lines) == 1 and lines[0].startswith("error: "), (args, result.output)
    for fragment in fragments:
        assert fragment in lines[0], (args, lines[0])
    return lines[0]


def _parser_refusal(capsys, value, text: str, *fragments: str) -> str:
    """What the option's installed parser (the one click runs) says about ``text``."""
    with pytest.raises(typer.Exit) as info:
        value.info.parser(text)
    line = capsys.readouterr().err.strip()
    assert info.value.exit_code == 2 and "\n" not in line and line.startswith("error: "), (value, line)
    for fragment in fragments:
        assert fragment in line, (value.command, value.flag, line)
    return line


def test_every_numeric_option_declares_a_finite_range():
    assert len(NUMERIC) > 60  # the walk sees every command, the generated ingest and synth ones included
    assert unranged_options(app) == []


def test_every_numeric_option_refuses_nan_inf_and_out_of_range_values(capsys):
    for value in NUMERIC:
        low, high = getattr(value.info, "_fdtools_checked")
        assert math.isfinite(low) and math.isfinite(high) and low <= high
        for bad in ("nan", "inf", "-inf", "1e300", "-1e300", "abc") + (("-1",) if low > -1 else ()):
            _parser_refusal(capsys, value, bad, f"error: {value.flag}: ", " from ", " to ")


def test_every_option_is_checked_on_the_command_line_before_anything_else(invoke):
    for value in NUMERIC:
        _one_line_refusal(invoke, [*value.command.split(), value.flag, "nan"], f"{value.flag}: 'nan' is not a finite number")
    for value in TEXT:
        _one_line_refusal(invoke, [*value.command.split(), value.flag, "a\nb"], f"{value.flag}: the value contains the control character")


def test_the_reported_values_are_refused_with_the_option_and_its_range(invoke):
    cases = {
        ("sample", "run", "-k", "100000"): "--num-samples: 100000 is out of range; give a whole number from 1 to 64",
        ("ingest", "livelink", "src", "--out", "s.zarr", "--max-mismatch", "nan"): "--max-mismatch: 'nan' is not a finite number",
        ("ingest", "livelink", "src", "--out", "s.zarr", "--fps", "inf"): "--fps: 'inf' is not a finite number; give a number from 1 to 1000",
        ("synth", "biwi", "out", "--seconds", "inf"): "--seconds: 'inf' is not a finite number",
        ("sample", "run", "--window-seconds", "nan"): "--window-seconds: 'nan' is not a finite number",
        ("view", "store", "--port", "-1"): "--port: -1 is out of range; give a whole number from 0 to 65535",
        ("view", "store", "--port", "70000"): "--port: 70000 is out of range",
        ("export", "store", "--format", "maya", "--out", "x", "--timecode-fps", "1e9"): "--timecode-fps: 1e9 is out of range",
        ("render", "store", "--size", "abc"): "--size: 'abc' is not a whole number",
        ("sample", "run", "--device", "tpu9"): "--device: 'tpu9' is not a device; give cpu, cuda, cuda:N or mps",
        ("sample", "run", "--device", "cuda:99"): "--device: cuda:99 is not available on this machine",
        ("export", "store", "--format", "maya", "--out", "x", "--maya-node", ""): "--maya-node: the value is empty",
        ("export", "store", "--format", "maya", "--out", "x", "--maya-node", "face\nsetAttr x"): "--maya-node: the value contains the control character '\\n'",
    }
    for args, fragment in cases.items():
        _one_line_refusal(invoke, list(args), fragment)


def test_every_text_option_refuses_empty_and_multi_line_values(capsys):
    assert len(TEXT) > 40
    for value in TEXT:
        _parser_refusal(capsys, value, "a\nb", value.flag, "control character")
        if not getattr(value.info, "_fdtools_allow_empty", False):
            _parser_refusal(capsys, value, " ", value.flag, "empty")
        assert value.info.parser("face_rig:blendShape1") == "face_rig:blendShape1"


def test_good_values_still_pass_the_checks(invoke):
    result = invoke(["synth", "livelink", "--help"])
    assert result.exit_code == 0 and "Range: 0.5 to 3600" in " ".join(result.output.split())
    from fdtools.cli._checks import device_parser, number_parser

    assert number_parser("--k", int, 1, 64)("3") == 3 and number_parser("--k", int, 1, 64)("1e1") == 10
    assert number_parser("--x", float, -360.0, 360.0)("-90.5") == -90.5
    assert device_parser("--device")("cpu") == "cpu"


@pytest.mark.parametrize("override, fragment", [
    ("train.lr=.nan", "train.lr: nan is not a finite number"),
    ("train.lr=.inf", "train.lr: inf is not a finite number"),
    ("model.gru_dim=1e11", "model/gru_dim: 100000000000.0 is greater than the maximum of 8192"),
    ("sample.eta=-1", "sample/eta: -1 is less than the minimum of 0"),
    ("train.seed=99999999999", "train/seed: 99999999999 is greater than the maximum"),
])
def test_pipeline_overrides_are_range_checked_at_config_loading(override, fragment):
    with pytest.raises(ConfigError) as info:
        load_pipeline("biwi-demo", [override])
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_every_numeric_pipeline_value_has_a_range_in_the_schema():
    missing = []

    def walk(node, path):
        if isinstance(node, dict):
            types = node.get("type") if isinstance(node.get("type"), list) else [node.get("type")]
            if {"number", "integer"} & set(types):
                low = node.get("minimum", node.get("exclusiveMinimum"))
                high = node.get("maximum", node.get("exclusiveMaximum"))
                if low is None or high is None:
                    missing.append(path)
            for key, child in node.items():
                walk(child, f"{path}/{key}")
        elif isinstance(node, list):
            for i, child in enumerate(node):
                walk(child, f"{path}[{i}]")

    walk(json.loads(json.dumps(load_schema("pipeline-v1"))), "")
    assert missing == []


def test_audio_encoder_options_are_checked():
    from fdtools.audio.encoders import get_encoder

    for bad in ("abc", 1e11, float("nan"), 0, 2.5):
        with pytest.raises(ConfigError, match="option dim must be a whole number from 1 to 8192"):
            get_encoder("logmel", dim=bad)


def test_the_library_ingest_refuses_a_nan_tolerance_too(tmp_path):
    from fdtools.ingest import ingest

    (tmp_path / "src").mkdir()
    for bad in (float("nan"), -1.0, float("inf")):
        with pytest.raises(ConfigError, match="max_mismatch must be a number of seconds from 0 to 3600"):
            ingest("livelink", tmp_path / "src", tmp_path / "s.zarr", max_mismatch=bad)
    assert not (tmp_path / "s.zarr").exists()
