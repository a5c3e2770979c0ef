"""The bundled starter model ``facegood-starter``: found by name wherever a RUN is, a local folder of the
same name wins, and on real speech its jaw opens with the speech and rests in silence."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from fdtools.cli import app
from fdtools.models import BUNDLED_DIR, bundled_model_names, resolve_run
from fdtools.rigs.facegood import FACEGOOD_1015, JAW_CONTROL

STARTER = "facegood-starter"
runner = CliRunner()


def test_the_starter_is_bundled_small_and_listed():
    assert STARTER in bundled_model_names()
    folder = BUNDLED_DIR / STARTER
    assert sorted(p.name for p in folder.iterdir()) == ["LICENSE", "README.md", "config.json", "model.safetensors"]
    assert sum(p.stat().st_size for p in folder.iterdir()) <= 20 * 2**20
    card = (folder / "README.md").read_text(encoding="utf-8")
    for needed in ("FACEGOOD", "MIT", "fdtools train", "seed", "jaw", "Mandarin", "cannot"):
        assert needed in card, needed
    listed = json.loads(runner.invoke(app, ["models", "--json"]).stdout)["models"]
    row = next(r for r in listed if r["name"] == STARTER)
    assert row["dataset"] == "facegood" and row["kind"] == "rig" and row["channels"] == 116


def test_load_run_by_name_and_a_local_folder_of_that_name_wins(tmp_path, monkeypatch):
    from fdtools.sample import load_run

    run = load_run(STARTER)
    assert run.meta["channel_names"] == list(FACEGOOD_1015) and run.path.parent == BUNDLED_DIR / STARTER
    monkeypatch.chdir(tmp_path)
    assert resolve_run(STARTER) == BUNDLED_DIR / STARTER
    (tmp_path / STARTER).mkdir()
    assert resolve_run(STARTER) == Path(STARTER)  # the local folder, even when it holds no run
    from fdtools.audio.io import write_wav

    write_wav(tmp_path / "x.wav", np.zeros(16_000, np.float32), 16_000)
    result = runner.invoke(app, ["sample", STARTER, "--audio", "x.wav", "--out", "o.zarr"])
    assert result.exit_code != 0 and "no checkpoint" in str(result.exception)


def _speech_between_silences(shared_data: Path) -> tuple[np.ndarray, slice]:
    from fdtools.audio.io import load_audio_16k

    speech, _ = load_audio_16k(shared_data / "audio" / "test_sentence.wav")
    speech = speech[16_000: 16_000 * 4]  # 3 s from inside the sentence
    silence = np.zeros(16_000, np.float32)
    return np.concatenate([silence, speech, silence]), slice(30, 120)


def test_on_real_speech_the_jaw_moves_with_the_speech_and_rests_in_silence(shared_data):
    from fdtools.sample import load_run
    from fdtools.sample.engine import generate

    audio, speaking = _speech_between_silences(shared_data)
    frames = generate(load_run(STARTER), audio, seed=0)
    assert frames.shape == (150, 116)
    jaw = frames[:, list(FACEGOOD_1015).index(JAW_CONTROL)]
    silent = np.r_[jaw[3:25], jaw[125:147]]  # a few frames of margin at each change
    assert jaw[speaking].max() > 0.2 and jaw[speaking].std() > 0.03  # it opens and closes while speaking
    assert silent.max() < 0.05 and jaw[speaking].mean() > 5 * silent.mean()


def test_animate_defaults_to_the_starter_and_writes_a_live_link_csv(shared_data, tmp_path):
    from fdtools.audio.io import write_wav

    audio, speaking = _speech_between_silences(shared_data)
    write_wav(tmp_path / "speech.wav", audio, 16_000)
    result = runner.invoke(app, ["animate", str(tmp_path / "speech.wav"), "--out", str(tmp_path / "take"), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    csv = next(f for f in report["files"] if f.endswith(".csv"))
    header = (tmp_path / "take" / csv).read_text().splitlines()[0].split(",")
    rows = np.array([[float(v) for v in line.split(",")[2:]] for line in (tmp_path / "take" / csv).read_text().splitlines()[1:]])
    jaw = rows[:, header[2:].index("JawOpen")]
    assert len(rows) == 150 and jaw[speaking].mean() > 3 * np.r_[jaw[3:25], jaw[125:147]].mean()
