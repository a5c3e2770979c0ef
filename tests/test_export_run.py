"""`fdtools export-run`: safetensors + JSON + model card; loading the folder gives the same run;
local encoder weights are identified by content, so a moved weights folder is found again."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.errors import ConfigError, FormatError, StoreError
from fdtools.pipeline import load_pipeline
from fdtools.sample import generate, load_run
from fdtools.train.checkpoint import ENCODER_PATH_ENV, find_checkpoint, load_checkpoint, relocate_encoder
from fdtools.train.loop import train

from tests.test_train import TINY, _build_store

runner = CliRunner()


@pytest.fixture(scope="module")
def vertex_run(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("export")
    store = _build_store(root, "biwi", subjects=2, sentences=2, seconds=1.5, vertices=120)
    config = load_pipeline("biwi-demo", TINY + ["split.scheme=tiny", "train.epochs=1", "train.max_steps_per_epoch=2"])
    train(config, store, root / "run")
    return root / "run", store


def test_exported_folder_loads_as_the_same_run(vertex_run, tmp_path):
    run_dir, store = vertex_run
    out = tmp_path / "published"
    result = runner.invoke(app, ["export-run", str(run_dir), "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "config.json", "model.safetensors"]
    config = json.loads((out / "config.json").read_text())
    for key in ("model_config", "scheduler", "encoder", "data", "normalization"):
        assert key in config
    assert config["data"]["topology_id"] == "biwi_120" and "F1" in config["data"]["templates"]
    assert str(run_dir) not in (out / "config.json").read_text()  # nothing tied to the trainer's paths
    assert "FaceDiffuser" in (out / "README.md").read_text()

    original, exported = load_checkpoint(find_checkpoint(run_dir)), load_checkpoint(find_checkpoint(out))
    assert find_checkpoint(out) == out / "model.safetensors" and "optimizer" not in exported
    assert list(exported["model"]) == list(original["model"])
    from fdtools.store import open_store

    np.testing.assert_array_equal(exported["data"]["faces"].numpy(), open_store(store)["biwi"].faces)
    for name, tensor in original["model"].items():
        assert torch.equal(exported["model"][name], tensor), name
    for subject, template in original["data"]["templates"].items():
        assert torch.equal(exported["data"]["templates"][subject], template)
    assert exported["model_config"] == original["model_config"] and exported["encoder"] == original["encoder"]

    from fdtools.store import open_store

    seq = open_store(store)["biwi"].sequence(open_store(store)["biwi"].sequences[0])
    # The weights are bit-identical (checked above); the outputs go through float kernels whose
    # summation order depends on memory layout (mmap'd .pt vs safetensors), so they agree to float32
    # rounding. The tolerance is far below what one wrong weight does (checked below).
    a = generate(load_run(run_dir), seq.audio, scheduler="ddim", steps=3, seed=4)
    b = generate(load_run(out), seq.audio, scheduler="ddim", steps=3, seed=4)
    tolerance = 8 * float(np.spacing(np.abs(a).max()))  # 8 float32 ulps of the largest coordinate
    np.testing.assert_allclose(b, a, rtol=0, atol=tolerance)
    wrong = load_run(out)
    with torch.no_grad():
        output_bias = [p for name, p in wrong.model.named_parameters() if name.endswith("bias")][-1]
        output_bias[0] += 0.1  # a tenth of a standard deviation of one channel
    c = generate(wrong, seq.audio, scheduler="ddim", steps=3, seed=4)
    assert np.abs(c - a).max() > 10 * tolerance  # one weight off by that much is caught

    clip = sorted((store.parent / "src").rglob("*.wav"))[0]
    result = runner.invoke(app, ["sample", str(out), "--audio", str(clip), "--out", str(tmp_path / "anim.zarr"), "--steps", "2", "--json"])
    assert result.exit_code == 0, result.output
    assert open_store(tmp_path / "anim.zarr")["biwi"].faces is not None


def test_export_refuses_a_used_folder_and_a_broken_export_names_the_file(vertex_run, tmp_path):
    run_dir, _ = vertex_run
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "x").write_text("x")
    result = runner.invoke(app, ["export-run", str(run_dir), "--out", str(tmp_path / "busy")])
    assert result.exit_code != 0 and isinstance(result.exception, StoreError) and "not empty" in str(result.exception)
    out = tmp_path / "exp"
    assert runner.invoke(app, ["export-run", str(run_dir), "--out", str(out)]).exit_code == 0
    (out / "model.safetensors").write_bytes(b"\x00" * 64)
    with pytest.raises(FormatError, match="model.safetensors"):
        load_checkpoint(out)
    assert not list(tmp_path.glob(".exp.partial-*"))


def test_a_moved_encoder_folder_is_found_by_its_content(tmp_path, monkeypatch):
    transformers = pytest.importorskip("transformers")
    from fdtools.audio.encoders import get_encoder
    from tests.test_encoders import TINY as TINY_HUBERT

    torch.manual_seed(0)
    first = tmp_path / "weights" / "hubert-tiny"
    transformers.HubertModel(transformers.HubertConfig(**TINY_HUBERT)).save_pretrained(first)
    signature = get_encoder(f"hubert:{first}", freeze="all").signature()
    assert str(first) not in json.dumps(signature)
    ckpt = {"encoder": {"spec": f"hubert:{first}", "options": {"freeze": "all"}, "signature": signature}}
    relocate_encoder(ckpt, tmp_path / "run")
    assert ckpt["encoder"]["spec"] == f"hubert:{first}"  # still where it was

    moved = tmp_path / "elsewhere" / "renamed"
    moved.parent.mkdir()
    shutil.move(str(first), moved)
    monkeypatch.delenv(ENCODER_PATH_ENV, raising=False)
    with pytest.raises(ConfigError, match=ENCODER_PATH_ENV):
        relocate_encoder(ckpt, tmp_path / "run")
    monkeypatch.setenv(ENCODER_PATH_ENV, str(moved.parent))
    relocate_encoder(ckpt, tmp_path / "run")
    assert ckpt["encoder"]["spec"] == f"hubert:{moved}"
    assert get_encoder(ckpt["encoder"]["spec"], freeze="all").signature() == signature

    other = tmp_path / "other"
    torch.manual_seed(1)
    transformers.HubertModel(transformers.HubertConfig(**TINY_HUBERT)).save_pretrained(other)
    assert get_encoder(f"hubert:{other}", freeze="all").signature() != signature  # different weights, different identity
