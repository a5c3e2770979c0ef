"""Speech encoders (offline log-mel, tiny random HuBERT / wav2vec2 from a local directory),
alignment to motion frames, and the store feature cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from fdtools.audio.align import align_features, aligned_frame_count, encoder_frame_count, frames_per_motion_frame
from fdtools.audio.encoders import get_encoder, parse_encoder_spec
from fdtools.errors import ConfigError

TINY = dict(hidden_size=32, num_hidden_layers=3, num_attention_heads=2, intermediate_size=64, conv_dim=(16,) * 7,
            num_conv_pos_embeddings=16, num_conv_pos_embedding_groups=2)


@pytest.fixture(scope="module")
def tiny_hubert_dir(tmp_path_factory) -> Path:
    transformers = pytest.importorskip("transformers")
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("hubert")
    transformers.HubertModel(transformers.HubertConfig(**TINY)).save_pretrained(path)
    return path


def test_alignment_pairs_frames_at_25_fps_and_interpolates_at_30():
    assert frames_per_motion_frame(25) == 2 and frames_per_motion_frame(30) == 2 and frames_per_motion_frame(60) == 1
    feats = torch.arange(10, dtype=torch.float32).reshape(10, 1)
    out = align_features(feats, 5, 25.0)
    assert out.tolist() == [[0, 1], [2, 3], [4, 5], [6, 7], [8, 9]]
    # one encoder frame short (T*640 samples give 2T - 1 frames): the last frame is repeated
    assert align_features(feats[:9], 5, 25.0)[-1].tolist() == [8, 8]
    assert aligned_frame_count(5, 9, 25.0, short="trim") == 4
    # 30 fps: linear interpolation to exactly 2T frames, end points kept (align_corners=True)
    out30 = align_features(feats, 4, 30.0)
    assert out30.shape == (4, 2)
    assert out30[0, 0] == 0 and out30[-1, -1] == pytest.approx(9.0)
    assert encoder_frame_count(640 * 5) == 9 and encoder_frame_count(399) == 0


def test_logmel_encoder_frame_rate_and_trainable_head():
    enc = get_encoder("logmel", dim=16)
    audio = np.random.default_rng(0).normal(0, 0.1, 16000).astype(np.float32)
    feats = enc.frozen_features(audio)
    assert feats.shape == (encoder_frame_count(16000), 80) and np.isfinite(feats).all()
    head = enc.forward_frozen(torch.from_numpy(feats)[None])
    assert head.shape == (1, feats.shape[0], 16)
    assert enc.cacheable and all(p.requires_grad for p in enc.parameters())
    # the cached front end equals the in-model front end
    torch.testing.assert_close(enc.frontend(torch.from_numpy(audio)[None])[0], torch.from_numpy(feats))


@pytest.mark.parametrize("kernel_size, layers, dilation", [(9, 3, 1), (9, 3, 2), (5, 4, 3)])
def test_logmel_head_sees_exactly_its_dilated_context(kernel_size, layers, dilation):
    torch.manual_seed(0)
    enc = get_encoder("logmel", dim=8, kernel_size=kernel_size, layers=layers, dilation=dilation)
    reach = (kernel_size // 2) * sum(dilation ** i for i in range(layers))  # frames either side
    n, at = 4 * reach + 20, 2 * reach + 10
    feats = torch.randn(1, n, 80)
    bumped = feats.clone()
    bumped[0, at] += 1.0
    with torch.no_grad():
        base, moved = enc.forward_frozen(feats), enc.forward_frozen(bumped)
    assert base.shape == (1, n, 8)  # one output per input frame, whatever the dilation
    changed = torch.nonzero((moved - base).abs().amax(dim=2)[0] > 0).flatten()
    assert changed.min().item() == at - reach and changed.max().item() == at + reach


def test_logmel_head_span_is_bounded():
    with pytest.raises(ConfigError, match="dilation"):
        get_encoder("logmel", dilation=0)
    with pytest.raises(ConfigError, match="span"):
        get_encoder("logmel", kernel_size=63, layers=8, dilation=8)


def test_logmel_augmentation_applies_in_training_only_and_is_seeded():
    torch.manual_seed(0)
    enc = get_encoder("logmel", dim=8, gain_db=6, freq_masks=2)
    plain = get_encoder("logmel", dim=8)
    plain.load_state_dict(enc.state_dict())
    feats = torch.randn(4, 30, 80)
    enc.eval()
    with torch.no_grad():
        torch.testing.assert_close(enc.forward_frozen(feats), plain.forward_frozen(feats), rtol=0, atol=0)
    enc.train()
    torch.manual_seed(1)
    first = enc.augment(feats)
    torch.manual_seed(1)
    torch.testing.assert_close(enc.augment(feats), first, rtol=0, atol=0)
    shift = first - feats
    unmasked = (shift - shift[:, :1, :]).abs().amax(dim=1) < 1e-5  # (item, mel): one gain over all frames
    for item in range(4):
        gain = shift[item, 0, unmasked[item]]
        assert torch.allclose(gain, gain[0], atol=1e-5) and gain[0].abs() <= 6 / 40
        assert (~unmasked[item]).sum() <= 2 * (80 // 8)  # at most two bands of up to 10 mels
    assert (~unmasked).any() and len({round(float(shift[i, 0, unmasked[i]][0]), 6) for i in range(4)}) == 4  # a gain per item
    for bad in ({"gain_db": -1}, {"gain_db": float("nan")}, {"freq_masks": 17}, {"freq_masks": 1.5}):
        with pytest.raises(ConfigError):
            get_encoder("logmel", **bad)


def test_hubert_from_a_local_directory_freezes_what_the_paper_freezes(tiny_hubert_dir):
    enc = get_encoder(f"hubert:{tiny_hubert_dir}", freeze="paper")
    assert enc.cacheable and enc.dim == 32 and enc.frozen_dim == 16  # the CNN output is what gets cached
    frozen = {n for n, p in enc.backbone.named_parameters() if not p.requires_grad}
    trainable = {n for n, p in enc.backbone.named_parameters() if p.requires_grad}
    assert any(n.startswith("feature_extractor.") for n in frozen)
    assert any(n.startswith("feature_projection.") for n in frozen)
    assert any(n.startswith("encoder.layers.0.") for n in frozen) and any(n.startswith("encoder.layers.1.") for n in frozen)
    assert not any(n.startswith("encoder.layers.2.") for n in frozen)
    assert any(n.startswith("encoder.layers.2.") for n in trainable) and any(n.startswith("encoder.pos_conv_embed") for n in trainable)
    out = enc.forward_audio(torch.randn(2, 3200))
    assert out.shape == (2, encoder_frame_count(3200), 32)
    assert enc.frozen_features(np.zeros(3200, np.float32)).shape == (encoder_frame_count(3200), 16)
    with pytest.raises(ConfigError):
        get_encoder(f"hubert:{tiny_hubert_dir}", freeze="none").frozen_features(np.zeros(3200, np.float32))


def test_frozen_hubert_is_cacheable_and_deterministic(tiny_hubert_dir):
    enc = get_encoder(f"hubert:{tiny_hubert_dir}", freeze="all")
    enc.train()  # a frozen encoder stays in eval mode (no dropout)
    assert enc.cacheable and not any(p.requires_grad for p in enc.parameters())
    audio = np.random.default_rng(1).normal(0, 0.1, 4000).astype(np.float32)
    a, b = enc.frozen_features(audio), enc.frozen_features(audio)
    assert a.shape == (encoder_frame_count(4000), 32)
    np.testing.assert_array_equal(a, b)
    sig = enc.signature()
    assert sig["freeze"] == "all" and len(sig["weights"]) >= 16  # a hash of the local weights


def test_wav2vec2_tiny_loads_locally(tmp_path):
    transformers = pytest.importorskip("transformers")
    transformers.Wav2Vec2Model(transformers.Wav2Vec2Config(**TINY)).save_pretrained(tmp_path)
    enc = get_encoder(f"wav2vec2:{tmp_path}", freeze="all")
    assert enc.frozen_features(np.zeros(1600, np.float32)).shape == (encoder_frame_count(1600), 32)


def test_bad_specs_and_missing_weights_give_clear_errors(tmp_path):
    assert parse_encoder_spec("hubert") == ("hubert", None)
    with pytest.raises(ConfigError, match="unknown audio encoder"):
        get_encoder("whisper")
    with pytest.raises(ConfigError, match="cannot load hubert"):
        get_encoder(f"hubert:{tmp_path}")  # an empty directory
    with pytest.raises(ConfigError, match="bad options"):
        get_encoder("logmel", nonsense=1)


def test_feature_cache_round_trip_in_a_store(tmp_path):
    from fdtools.audio.features import compute_features, ensure_features, find_cached_features
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.synth import get_synth

    write, _ = get_synth("beat")
    write(tmp_path / "src", subjects=1, sentences=2, seconds=1.5, vertices=None, seed=0)
    ingest("beat", tmp_path / "src", tmp_path / "s.zarr")
    enc = get_encoder("logmel")
    store = open_store(tmp_path / "s.zarr", mode="r+")
    ds = store["beat"]
    assert find_cached_features(ds, enc.signature()) is None
    key = compute_features(ds, enc)
    ds = open_store(tmp_path / "s.zarr")["beat"]
    assert find_cached_features(ds, enc.signature()) == key
    name = ds.sequences[0]
    np.testing.assert_allclose(ds.features(key).get(name), enc.frozen_features(ds.sequence(name).audio), rtol=1e-5, atol=1e-6)
    assert ensure_features(str(tmp_path / "s.zarr"), "beat", enc) == key  # found, not recomputed


def test_features_command_caches_once(tmp_path):
    import json

    from typer.testing import CliRunner

    from fdtools.cli import app
    from fdtools.ingest import ingest
    from fdtools.store import open_store
    from fdtools.synth import get_synth

    write, _ = get_synth("beat")
    write(tmp_path / "src", subjects=1, sentences=1, seconds=1.0, vertices=None, seed=1)
    ingest("beat", tmp_path / "src", tmp_path / "s.zarr")
    runner = CliRunner()
    first = runner.invoke(app, ["features", str(tmp_path / "s.zarr"), "--encoder", "logmel", "--json"])
    assert first.exit_code == 0, first.output
    doc = json.loads(first.stdout[first.stdout.index("{"):])
    assert doc["results"][0]["cached"] is False and doc["results"][0]["key"] in open_store(tmp_path / "s.zarr")["beat"].feature_keys
    second = runner.invoke(app, ["features", str(tmp_path / "s.zarr"), "--encoder", "logmel", "--json"])
    assert json.loads(second.stdout[second.stdout.index("{"):])["results"][0]["cached"] is True
    bad = runner.invoke(app, ["features", str(tmp_path / "s.zarr"), "--encoder", "whisper"])
    assert bad.exit_code != 0


def _shared_data() -> Path:
    import os

    return Path(os.environ.get("FDTOOLS_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


def test_real_speech_through_the_encoders(tiny_hubert_dir):
    wav = _shared_data() / "audio" / "test_sentence.wav"
    if not wav.is_file():
        pytest.skip(f"shared test data not found at {wav}")
    from fdtools.audio.io import load_audio_16k

    audio, rate = load_audio_16k(wav)
    assert rate == 22000
    feats = get_encoder("logmel").frozen_features(audio)
    assert feats.shape == (encoder_frame_count(len(audio)), 80)
    loudness = feats.mean(axis=1)
    # real speech alternates between voiced frames and pauses: a wide dynamic range across frames
    assert loudness.max() - loudness.min() > 0.5
    hub = get_encoder(f"hubert:{tiny_hubert_dir}", freeze="all").frozen_features(audio)
    assert hub.shape == (feats.shape[0], 32) and np.isfinite(hub).all()
    aligned = align_features(torch.from_numpy(feats), int(len(audio) / 16000 * 30), 30.0)
    assert aligned.shape == (int(len(audio) / 16000 * 30), 160)


@pytest.mark.parametrize("freeze", ["paper", "all"])
def test_inference_runs_the_cnn_in_chunks_with_the_whole_window_statistics(tiny_hubert_dir, freeze, monkeypatch):
    """Chunked (no grad) and whole-window CNN features agree; the GroupNorm first layer sees the whole window."""
    import fdtools.audio.encoders as encoders

    enc = get_encoder(f"hubert:{tiny_hubert_dir}", freeze=freeze).eval()
    rng = np.random.default_rng(0)
    audio = torch.from_numpy((0.1 * rng.standard_normal((2, 16000 * 3 + 777))).astype(np.float32))
    audio[:, :8000] *= 10  # loud start: chunk-local statistics would differ from the window's
    with torch.enable_grad():
        whole = enc.frontend(audio).detach()
    monkeypatch.setattr(encoders, "CNN_CHUNK_FRAMES", 7)  # many chunks, the last one partial
    calls = []
    chunked_cnn = enc._cnn_in_chunks
    monkeypatch.setattr(enc, "_cnn_in_chunks", lambda a: calls.append(a.shape) or chunked_cnn(a))
    with torch.no_grad():
        chunked = enc.frontend(audio)
    assert calls and chunked.shape == whole.shape == (2, encoder_frame_count(audio.shape[-1]), enc.frozen_dim)
    assert torch.allclose(chunked, whole, rtol=1e-4, atol=1e-5 * float(whole.abs().max()))
