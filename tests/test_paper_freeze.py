"""HuBERT with the paper's freeze (CNN, feature projection, layers 0-1 frozen): the CNN is really
frozen (autograd does not record it), its cached output gives the same loss and gradients as running
the encoder on raw audio, and training from the store cache updates exactly the trainable part."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from fdtools.audio.align import encoder_frame_count
from fdtools.audio.encoders import get_encoder
from fdtools.model.config import ModelConfig
from fdtools.model.facediffuser import FaceDiffuser

transformers = pytest.importorskip("transformers")

TINY = dict(hidden_size=32, num_hidden_layers=4, num_attention_heads=2, intermediate_size=64, conv_dim=(16,) * 7,
            num_conv_pos_embeddings=16, num_conv_pos_embedding_groups=2)


@pytest.fixture(scope="module")
def hubert_dir(tmp_path_factory) -> Path:
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("hubert-paper")
    transformers.HubertModel(transformers.HubertConfig(**TINY)).save_pretrained(path)
    return path


def test_paper_freeze_does_not_record_the_cnn_in_train_mode(hubert_dir):
    enc = get_encoder(f"hubert:{hubert_dir}", freeze="paper").train()
    cnn_out = enc.backbone.feature_extractor(torch.randn(1, 3200))
    # HF's feature encoder marks its input as requiring grad in train mode unless _freeze_parameters() ran
    assert not cnn_out.requires_grad
    assert enc.cacheable and enc.contextual_head and enc.frozen_dim == TINY["conv_dim"][-1] and enc.dim == TINY["hidden_size"]
    assert enc.backbone.config._attn_implementation == "sdpa"


def test_split_encoder_equals_the_whole_hubert_forward(hubert_dir):
    enc = get_encoder(f"hubert:{hubert_dir}", freeze="paper").eval()
    audio = torch.from_numpy(np.random.default_rng(0).normal(0, 0.1, (2, 6400)).astype(np.float32))
    whole = enc.backbone(enc._normalized(audio)).last_hidden_state  # HubertModel.forward end to end
    split = enc.forward_frozen(enc.frontend(audio))
    assert split.shape == (2, encoder_frame_count(6400), TINY["hidden_size"])
    torch.testing.assert_close(split, whole)


def _model(encoder, fps: float) -> FaceDiffuser:
    torch.manual_seed(1)
    cfg = ModelConfig(feature_dim=16, gru_dim=16, gru_layers=1, dropout=0.0, kind="vertex", n_channels=12, n_subjects=2,
                      audio_dim=encoder.dim, audio_frames_per_frame=2, diffusion_steps=20)
    return FaceDiffuser(cfg, encoder)


@pytest.mark.parametrize("fps", [25.0, 30.0])
def test_cached_cnn_features_give_the_same_loss_and_gradients(hubert_dir, fps):
    """Train mode (dropout and LayerDrop on, same seed): cached CNN output vs raw audio."""
    enc = get_encoder(f"hubert:{hubert_dir}", freeze="paper")
    model = _model(enc, fps).train()
    rng = np.random.default_rng(2)
    n_frames = [int(fps * 0.8), int(fps * 0.8)]
    audio = torch.from_numpy(rng.normal(0, 0.1, (2, int(16000 * 0.8) + 80)).astype(np.float32))
    x_t = torch.from_numpy(rng.normal(size=(2, n_frames[0], 12)).astype(np.float32))
    t, subject = torch.tensor([3, 7]), torch.tensor([0, 1])

    def loss_and_grads(encode):
        model.zero_grad(set_to_none=True)
        torch.manual_seed(5)
        loss = model(x_t, t, encode(), subject, None).square().mean()
        loss.backward()
        return float(loss.detach()), {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}

    raw_loss, raw_grads = loss_and_grads(lambda: model.encode_audio(audio, n_frames, fps))
    cached = torch.from_numpy(np.stack([enc.frozen_features(a) for a in audio.numpy()]))  # what `fdtools features` stores
    enc.train()
    cached_loss, cached_grads = loss_and_grads(lambda: model.encode_frozen(cached, n_frames, fps, [cached.shape[1]] * 2))
    assert cached_loss == pytest.approx(raw_loss, rel=1e-6)
    assert raw_grads.keys() == cached_grads.keys()
    for name, grad in raw_grads.items():
        torch.testing.assert_close(cached_grads[name], grad, msg=name)
    # the trained part of the encoder gets gradients, the frozen part none
    assert any(n.startswith("audio_encoder.backbone.encoder.layers.2.") for n in cached_grads)
    assert any(n.startswith("audio_encoder.backbone.encoder.pos_conv_embed.") for n in cached_grads)
    assert not any(n.startswith(("audio_encoder.backbone.feature_extractor.", "audio_encoder.backbone.feature_projection.",
                                 "audio_encoder.backbone.encoder.layers.0.", "audio_encoder.backbone.encoder.layers.1."))
                   for n in cached_grads)


def test_unequal_windows_in_a_batch_are_encoded_at_their_own_length(hubert_dir):
    enc = get_encoder(f"hubert:{hubert_dir}", freeze="paper").eval()
    model = _model(enc, 25.0).eval()
    feats = torch.from_numpy(np.random.default_rng(3).normal(size=(2, 40, 16)).astype(np.float32))
    together = model.encode_frozen(feats, [20, 15], 25.0, [40, 30])
    alone = model.encode_frozen(feats[1:, :30], [15], 25.0, [30])
    torch.testing.assert_close(together[1, :15], alone[0])
    assert together.shape == (2, 20, 2 * TINY["hidden_size"]) and not together[1, 15:].any()


def test_training_from_the_cnn_cache_updates_only_the_trainable_part(hubert_dir, tmp_path):
    from fdtools.ingest import ingest
    from fdtools.pipeline import load_pipeline
    from fdtools.store import open_store
    from fdtools.synth import get_synth
    from fdtools.train.data import collate
    from fdtools.train.loop import Trainer

    write, _ = get_synth("biwi")
    write(tmp_path / "src", subjects=2, sentences=2, seconds=1.5, vertices=60, seed=0)
    ingest("biwi", tmp_path / "src", tmp_path / "s.zarr", options={"vertices": 60}, regions=tmp_path / "src" / "regions")
    ds = open_store(tmp_path / "s.zarr", mode="r+")["biwi"]
    ds.write_split("tiny", {"train": ds.sequences[1:], "val": ds.sequences[:1]}, params={}, seed=None)
    common = ["model.feature_dim=16", "model.gru_dim=16", "model.gru_layers=1", "diffusion.num_train_timesteps=20",
              "train.batch_size=2", "train.window_frames=20", "split.scheme=tiny", f"audio.encoder=hubert:{hubert_dir}",
              "audio.options={freeze: paper}", "train.device=cpu"]
    cached = Trainer(load_pipeline("biwi-demo", common + ["audio.cache=true"]), tmp_path / "s.zarr", tmp_path / "a")
    raw = Trainer(load_pipeline("biwi-demo", common + ["audio.cache=false"]), tmp_path / "s.zarr", tmp_path / "b")
    assert cached.feature_key is not None and raw.feature_key is None
    item = cached.train_data[0]
    assert item["audio_features"].shape[-1] == TINY["conv_dim"][-1]  # 50 Hz CNN frames of the window, not aligned
    assert item["audio_features"].shape[0] == encoder_frame_count(item["length"] * 640 + 80)
    # whole sequences (validation, no window cap): the cached and raw paths differ only by the CNN's
    # GroupNorm seeing 80 zero samples of padding past the end of the take in the raw path
    cached.cfg.val_max_frames = raw.cfg.val_max_frames = None
    assert cached.validate() == pytest.approx(raw.validate(), rel=0.02)
    before = {n: p.detach().clone() for n, p in cached.model.named_parameters()}
    for batch in torch.utils.data.DataLoader(cached.train_data, batch_size=2, collate_fn=collate):
        assert np.isfinite(cached.train_step(batch))
    changed = {n for n, p in cached.model.named_parameters() if not torch.equal(p.detach(), before[n])}
    assert any(n.startswith("audio_encoder.backbone.encoder.layers.2.") for n in changed)
    assert not any(n.startswith(("audio_encoder.backbone.feature_extractor.", "audio_encoder.backbone.feature_projection.",
                                 "audio_encoder.backbone.encoder.layers.0.", "audio_encoder.backbone.encoder.layers.1.")) for n in changed)
