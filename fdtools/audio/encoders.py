"""Speech encoders: a registry of audio -> 50 Hz feature extractors, split into a frozen and a trainable part.

Every encoder turns 16 kHz mono audio into frames at 50 Hz (stride 320 samples, receptive field 400).
It has two parts:

* the *frozen front end* (``frozen_features``): deterministic, no trainable weights, so its output can
  be cached in the store once (``fdtools features``) and never recomputed while training or sampling;
* the *trainable head* (``forward_frozen``): runs on those cached features inside the model.

``forward_audio`` runs both on raw audio (used by fine-tuned encoders during training, and by the
sampler, which encodes each utterance once and never per denoising step).

Registered names (``get_encoder(spec)``):

``logmel``
    Offline default, needs no weights: an 80-bin log-mel spectrogram (front end) and a small trainable
    Conv1d stack at 50 Hz (head).
``hubert[:<hub id[@revision] or local directory>]``
    HuBERT via transformers (default ``facebook/hubert-base-ls960``). ``freeze="paper"`` freezes the CNN
    feature encoder, the feature projection and transformer layers 0-1, as the paper does, and
    fine-tunes the rest. The front end is then the CNN alone (its 512-d output is cached); the head is
    the feature projection, positional convolution, layer norm and all transformer layers, because the
    fine-tuned positional convolution and layer norm sit *before* layers 0-1, so the output of layers
    0-1 depends on trained weights and cannot be cached without changing the model. ``freeze="all"``
    freezes everything (the whole backbone is the cached front end, identity head); ``freeze="none"``
    fine-tunes everything (nothing cached).
``wav2vec2[:<hub id or local directory>]``
    wav2vec 2.0 (the paper's ablation, default ``facebook/wav2vec2-base-960h``), same options.

An encoder's *signature* names its weights by hub id (+ revision) or by a content hash of a local
folder, never by the folder's path: features cached and runs trained with weights that were moved
since stay valid once the encoder is pointed at the new folder (see :func:`locate_weights`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from fdtools.audio.align import ENCODER_HOP, ENCODER_RATE_HZ, ENCODER_RECEPTIVE_FIELD, encoder_frame_count
from fdtools.errors import ConfigError

FREEZE_MODES = ("paper", "all", "none")
CNN_CHUNK_FRAMES = 50  # output frames (1 s of audio) per chunk of the convolutional front end at inference
DEFAULT_SOURCES = {"hubert": "facebook/hubert-base-ls960", "wav2vec2": "facebook/wav2vec2-base-960h"}


class AudioEncoder(nn.Module):
    """Base class: frozen front end (cacheable) + trainable head, both at ``rate_hz``."""

    rate_hz: float = ENCODER_RATE_HZ
    #: the front end's output width (what is cached)
    frozen_dim: int
    #: the head's output width (what the model consumes)
    dim: int
    #: True when everything that touches raw audio is frozen, so features can be cached
    cacheable: bool
    #: True when the head mixes information along time (a transformer): it must see the 50 Hz front-end
    #: frames of a whole window, and its output is aligned to motion frames afterwards
    contextual_head: bool = False

    def __init__(self, spec: str) -> None:
        super().__init__()
        self.spec = spec

    def signature(self) -> dict[str, Any]:
        """JSON-able identity of the frozen front end; a cache is valid only for an equal signature."""
        return {"encoder": self.spec, "frozen_dim": self.frozen_dim, "rate_hz": self.rate_hz}

    @torch.no_grad()
    def frozen_features(self, audio: np.ndarray | torch.Tensor) -> np.ndarray:
        """Front-end features ``(A, frozen_dim)`` float32 of one mono 16 kHz utterance."""
        if not self.cacheable:
            raise ConfigError(f"encoder {self.spec!r} is fine-tuned (freeze != 'all'); its features cannot be cached")
        wave = torch.as_tensor(np.asarray(audio, dtype=np.float32)).to(self._device())
        return self.frontend(wave.unsqueeze(0))[0].float().cpu().numpy()

    def frontend(self, audio: torch.Tensor) -> torch.Tensor:
        """Front end on a batch ``(B, S)`` -> ``(B, A, frozen_dim)``."""
        raise NotImplementedError

    def forward_frozen(self, features: torch.Tensor, lengths: list[int] | None = None) -> torch.Tensor:
        """Trainable head on front-end features ``(B, N, frozen_dim)`` -> ``(B, N, dim)``.

        ``lengths`` (real frames per item) matters only for a contextual head, which must keep the
        padding out of its attention; frame-wise heads ignore it.
        """
        raise NotImplementedError

    def forward_audio(self, audio: torch.Tensor) -> torch.Tensor:
        """Both parts on raw audio ``(B, S)`` -> ``(B, A, dim)``."""
        if self.cacheable:
            with torch.no_grad():
                feats = self.frontend(audio)
            return self.forward_frozen(feats)
        return self.forward_frozen(self.frontend(audio))

    def _device(self) -> torch.device:
        for tensor in list(self.parameters()) + list(self.buffers()):
            return tensor.device
        return torch.device("cpu")


MAX_HEAD_SPAN = 4096  # 50 Hz frames one head output may see (82 s): beyond it a typo, not a design


class LogMelEncoder(AudioEncoder):
    """Offline encoder: log-mel front end + trainable Conv1d head (no pretrained weights)."""

    cacheable = True

    def __init__(self, spec: str = "logmel", n_mels: int = 80, dim: int = 128, kernel_size: int = 5, layers: int = 2,
                 dilation: int = 1, gain_db: float = 0.0, freq_masks: int = 0) -> None:
        super().__init__(spec)
        import librosa

        for option, value, low, high in (("n_mels", n_mels, 8, 256), ("dim", dim, 1, 8192), ("kernel_size", kernel_size, 1, 63), ("layers", layers, 1, 32),
                                         ("dilation", dilation, 1, 8), ("freq_masks", freq_masks, 0, 16)):
            _check_whole_number(f"audio encoder {spec} option {option}", value, low, high)
        if isinstance(gain_db, bool) or not isinstance(gain_db, (int, float)) or not 0.0 <= gain_db <= 40.0:
            raise ConfigError(f"audio encoder {spec} option gain_db must be a number from 0 to 40, got {gain_db!r}")
        # training-only augmentation of the cached front end (off in eval mode, so sampling never sees it)
        self.gain_db, self.freq_masks = float(gain_db), int(freq_masks)
        span = (int(kernel_size) - 1) * sum(int(dilation) ** i for i in range(int(layers)))
        if span > MAX_HEAD_SPAN:
            raise ConfigError(f"audio encoder {spec}: kernel_size {kernel_size}, {layers} layers and dilation {dilation} "
                              f"span {span} frames, over {MAX_HEAD_SPAN} ({MAX_HEAD_SPAN / 50:.0f} s)")
        self.n_mels, self.frozen_dim, self.dim = int(n_mels), int(n_mels), int(dim)
        self.n_fft = 512
        mel = librosa.filters.mel(sr=16000, n_fft=self.n_fft, n_mels=self.n_mels, fmin=0.0, fmax=8000.0)
        self.register_buffer("mel_filters", torch.from_numpy(mel.astype(np.float32)), persistent=False)
        window = torch.hann_window(ENCODER_RECEPTIVE_FIELD)
        self.register_buffer("window", window, persistent=False)
        blocks: list[nn.Module] = []
        width = self.n_mels
        # layer i is dilated by dilation**i: the head sees (kernel_size - 1) * (1 + d + ... + d**(layers-1))
        # frames around each one, wide context at the cost of a narrow one
        for i in range(layers):
            step = int(dilation) ** i
            blocks += [nn.Conv1d(width, self.dim, kernel_size, padding=(kernel_size // 2) * step, dilation=step), nn.GELU()]
            width = self.dim
        self.head = nn.Sequential(*blocks)

    def signature(self) -> dict[str, Any]:
        return {**super().signature(), "n_mels": self.n_mels, "n_fft": self.n_fft, "hop": ENCODER_HOP, "win": ENCODER_RECEPTIVE_FIELD, "version": 1}

    def frontend(self, audio: torch.Tensor) -> torch.Tensor:
        audio = audio.float()
        if audio.shape[-1] < ENCODER_RECEPTIVE_FIELD:
            return audio.new_zeros(audio.shape[0], 0, self.frozen_dim)
        spec = torch.stft(
            audio, n_fft=self.n_fft, hop_length=ENCODER_HOP, win_length=ENCODER_RECEPTIVE_FIELD,
            window=self.window, center=False, return_complex=True,
        )
        power = spec.abs() ** 2  # (B, F, A)
        mel = torch.matmul(self.mel_filters, power)
        # fixed log compression and scaling (no per-utterance statistics, so windows match whole clips)
        feats = (torch.log10(mel + 1e-8) + 4.0) / 4.0
        n = encoder_frame_count(audio.shape[-1])
        return feats[..., :n].transpose(1, 2).contiguous()

    def forward_frozen(self, features: torch.Tensor, lengths: list[int] | None = None) -> torch.Tensor:
        if self.training and (self.gain_db > 0 or self.freq_masks > 0):
            features = self.augment(features)
        return self.head(features.transpose(1, 2)).transpose(1, 2)

    def augment(self, features: torch.Tensor) -> torch.Tensor:
        """A random gain per item (uniform within +-gain_db) and ``freq_masks`` bands of up to n_mels / 8
        mels each set to the item's mean level (SpecAugment's frequency masking), from torch's global RNG."""
        b, _, n_mels = features.shape
        # the front end is log10(power) / 4 (+ a constant): a gain of g dB adds g / 40
        offset = (torch.rand(b, 1, 1) * 2 - 1) * (self.gain_db / 40.0)
        out = features + offset.to(features)
        if self.freq_masks:
            bands = torch.arange(n_mels)
            level = out.mean(dim=(1, 2), keepdim=True)
            for _ in range(self.freq_masks):
                width = torch.randint(0, n_mels // 8 + 1, (b, 1))
                start = (torch.rand(b, 1) * (n_mels - width + 1)).floor().long()
                masked = ((bands >= start) & (bands < start + width)).to(features.device)[:, None, :]
                out = torch.where(masked, level, out)
        return out


class HFSpeechEncoder(AudioEncoder):
    """HuBERT or wav2vec 2.0 from transformers, loaded from a hub id or a local directory."""

    def __init__(self, spec: str, family: str, source: str, freeze: str = "paper", spec_augment: bool = False, normalize_audio: bool = True,
                 pretrained: bool = True) -> None:
        super().__init__(spec)
        if freeze not in FREEZE_MODES:
            raise ConfigError(f"audio.freeze must be one of {', '.join(FREEZE_MODES)}, got {freeze!r}")
        self.family, self.source, self.freeze = family, source, freeze
        self.normalize_audio = bool(normalize_audio)
        self.backbone = _load_backbone(family, source, pretrained)
        # SpecAugment time masking is active in train() mode in the reference; off by default here.
        self.backbone.config.apply_spec_augment = bool(spec_augment)
        self.spec_augment = bool(spec_augment)
        self.dim = int(self.backbone.config.hidden_size)
        # freeze="paper": the CNN is the front end (cached); the head starts at the feature projection
        self.frozen_dim = int(self.backbone.config.conv_dim[-1]) if freeze == "paper" else self.dim
        self.cacheable = freeze in ("all", "paper")
        self.contextual_head = freeze == "paper"
        self._weights_digest = weights_digest(source)
        if freeze in ("all", "paper"):
            # _freeze_parameters() (what the reference calls) also stops the CNN from marking its input
            # as requiring grad in train mode; requires_grad_(False) alone leaves autograd recording it
            self.backbone.feature_extractor._freeze_parameters()
        if freeze == "all":
            self.backbone.requires_grad_(False)
        elif freeze == "paper":
            self.backbone.feature_projection.requires_grad_(False)
            for layer in self.backbone.encoder.layers[:2]:
                layer.requires_grad_(False)

    def signature(self) -> dict[str, Any]:
        # the weights' identity, not where they sit: a moved folder keeps its signature
        return {**super().signature(), "encoder": f"{self.family}:{self._weights_digest}", "family": self.family,
                "freeze": self.freeze, "weights": self._weights_digest}

    def train(self, mode: bool = True) -> "HFSpeechEncoder":
        super().train(mode)
        if self.freeze == "all":
            self.backbone.eval()  # a frozen encoder never applies dropout / masking
        return self

    def frontend(self, audio: torch.Tensor) -> torch.Tensor:
        if self.freeze == "all":
            return self._run_backbone(audio)
        if self.freeze == "paper":
            return self._run_cnn(audio)
        return audio  # freeze="none": the whole backbone is the trainable head

    def forward_frozen(self, features: torch.Tensor, lengths: list[int] | None = None) -> torch.Tensor:
        if self.freeze == "all":
            return features
        if self.freeze == "paper":
            return self._run_transformer(features, lengths)
        return self._run_backbone(features)

    def _normalized(self, audio: torch.Tensor) -> torch.Tensor:
        audio = audio.float()
        if self.normalize_audio:  # what the Wav2Vec2FeatureExtractor does with do_normalize=True
            audio = (audio - audio.mean(dim=-1, keepdim=True)) / torch.sqrt(audio.var(dim=-1, keepdim=True) + 1e-7)
        return audio

    def _run_cnn(self, audio: torch.Tensor) -> torch.Tensor:
        """The convolutional feature encoder: ``(B, S)`` -> ``(B, A, conv_dim)``, HubertModel.forward's first step."""
        return self._cnn(self._normalized(audio))

    def _cnn(self, audio: torch.Tensor) -> torch.Tensor:
        if audio.shape[-1] < ENCODER_RECEPTIVE_FIELD:
            return audio.new_zeros(audio.shape[0], 0, int(self.backbone.config.conv_dim[-1]))
        if torch.is_grad_enabled() or encoder_frame_count(audio.shape[-1]) <= CNN_CHUNK_FRAMES:
            return self.backbone.feature_extractor(audio).transpose(1, 2)
        return self._cnn_in_chunks(audio)

    def _cnn_in_chunks(self, audio: torch.Tensor) -> torch.Tensor:
        """The same features, :data:`CNN_CHUNK_FRAMES` output frames at a time (inference only).

        Its first layer's full-rate activations (512 channels at 3.2 kHz: 6.5 MB per second of audio,
        several copies) would otherwise be held for the whole window at once. The convolutions have no
        padding, so a chunk of audio yields exactly its own frames; only a GroupNorm first layer (HuBERT,
        wav2vec2-base) normalises over the whole window, so its statistics are gathered in a first pass.
        """
        layers = self.backbone.feature_extractor.conv_layers
        first = layers[0]
        conv0 = first.conv
        hop, field = 1, 1
        for layer in layers:
            field += (layer.conv.kernel_size[0] - 1) * hop
            hop *= layer.conv.stride[0]
        norm = getattr(first, "layer_norm", None)
        stats = None
        if isinstance(norm, nn.GroupNorm):
            stats = self._group_norm_stats(conv0, norm, audio)
        n_frames = 1 + (audio.shape[-1] - field) // hop
        out = []
        for start in range(0, n_frames, CNN_CHUNK_FRAMES):
            stop = min(n_frames, start + CNN_CHUNK_FRAMES)
            hidden = conv0(audio[:, None, start * hop:(stop - 1) * hop + field])
            if stats is not None:
                mean, inv_std = stats
                b, c, t = hidden.shape
                grouped = hidden.view(b, norm.num_groups, -1, t)  # normalised in place: no copies of the chunk
                grouped.sub_(mean[:, :, None, None]).mul_(inv_std[:, :, None, None])
                if norm.affine:
                    hidden.mul_(norm.weight[None, :, None]).add_(norm.bias[None, :, None])
            elif norm is not None:
                hidden = norm(hidden.transpose(-2, -1)).transpose(-2, -1)  # a LayerNorm over channels: per frame
            hidden = first.activation(hidden)
            for layer in layers[1:]:
                hidden = layer(hidden)
            out.append(hidden.transpose(1, 2))
        return torch.cat(out, dim=1)

    @staticmethod
    def _group_norm_stats(conv0: nn.Conv1d, norm: nn.GroupNorm, audio: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(mean, 1 / std) per item and group of the first convolution's output over the whole of ``audio``."""
        k0, s0 = conv0.kernel_size[0], conv0.stride[0]
        total = 1 + (audio.shape[-1] - k0) // s0
        step = CNN_CHUNK_FRAMES * 64  # first-layer frames per pass (HuBERT has 64 per output frame)
        sums = sq = None
        for start in range(0, total, step):
            stop = min(total, start + step)
            hidden = conv0(audio[:, None, start * s0:(stop - 1) * s0 + k0])
            grouped = hidden.reshape(hidden.shape[0], norm.num_groups, -1)
            part, part_sq = grouped.sum(dim=-1, dtype=torch.float64), grouped.square().sum(dim=-1, dtype=torch.float64)
            sums, sq = (part, part_sq) if sums is None else (sums + part, sq + part_sq)
        count = total * (conv0.out_channels // norm.num_groups)
        mean = sums / count
        var = (sq / count - mean * mean).clamp_min(0.0)
        return mean.float(), torch.rsqrt(var + norm.eps).float()

    def _run_transformer(self, extract_features: torch.Tensor, lengths: list[int] | None = None) -> torch.Tensor:
        """The rest of HubertModel / Wav2Vec2Model.forward on CNN features ``(B, A, conv_dim)``.

        With ``lengths``, frames past each item's length are padding: the encoder zeroes them (as the
        positional convolution's own zero padding would) and masks them out of the attention, so every
        item's real frames come out as if it had run alone.
        """
        b, n = extract_features.shape[:2]
        if n == 0:
            return extract_features.new_zeros(b, 0, self.dim)
        mask = None
        if lengths is not None and min(lengths) < n:
            mask = torch.arange(n, device=extract_features.device)[None, :] < torch.as_tensor(lengths, device=extract_features.device)[:, None]
        hidden = self.backbone.feature_projection(extract_features.float())
        if isinstance(hidden, tuple):  # wav2vec2 also returns the normalised, unprojected features
            hidden = hidden[0]
        hidden = self.backbone._mask_hidden_states(hidden, attention_mask=mask)
        return self.backbone.encoder(hidden, attention_mask=mask).last_hidden_state

    def _run_backbone(self, audio: torch.Tensor) -> torch.Tensor:
        audio = self._normalized(audio)
        if audio.shape[-1] < ENCODER_RECEPTIVE_FIELD:
            return audio.new_zeros(audio.shape[0], 0, self.frozen_dim)
        if torch.is_grad_enabled() or getattr(self.backbone, "adapter", None) is not None:
            return self.backbone(audio).last_hidden_state
        return self._run_transformer(self._cnn(audio))  # HubertModel.forward's steps, the CNN in chunks


def split_revision(source: str) -> tuple[str, str | None]:
    """``"facebook/hubert-base-ls960@<revision>"`` -> (hub id, revision); local folders have none."""
    if Path(source).expanduser().is_dir() or "@" not in source:
        return source, None
    hub_id, _, revision = source.rpartition("@")
    return hub_id, revision or None


def _load_backbone(family: str, source: str, pretrained: bool = True) -> nn.Module:
    """The pretrained backbone; ``pretrained=False``: its architecture only, on the meta device (for a
    checkpoint that carries every backbone weight itself)."""
    try:
        import transformers
    except ImportError:
        raise ConfigError(f"the {family} encoder needs transformers: pip install 'fdtools[hf]'") from None

    cls = {"hubert": transformers.HubertModel, "wav2vec2": transformers.Wav2Vec2Model}[family]
    local = Path(source).expanduser().is_dir()
    hub_id, revision = split_revision(source)
    try:
        where_from = str(Path(source).expanduser()) if local else hub_id
        options = {"local_files_only": True} if local else {"revision": revision}
        # scaled-dot-product attention (fused kernels) instead of the eager softmax(QK^T)V
        if not pretrained:
            config = cls.config_class.from_pretrained(where_from, **options)
            config._attn_implementation = "sdpa"
            with torch.device("meta"):
                return cls(config)
        model = cls.from_pretrained(where_from, attn_implementation="sdpa", **options)
    except Exception as err:  # OSError, ValueError from the hub client
        where = "directory" if local else "hub id"
        raise ConfigError(f"cannot load {family} weights from {where} {source!r} ({type(err).__name__}: {err}); "
                          "pass a local directory written by save_pretrained, or use the offline 'logmel' encoder") from err
    return model


WEIGHT_SUFFIXES = (".json", ".bin", ".safetensors")
SHA256_PREFIX = "sha256-"


def weights_digest(source: str) -> str:
    """The weights' identity: ``sha256-<hex>`` of a local folder's files (names and bytes, not its
    path), or the hub id with its revision (``id@revision``; hub downloads are pinned by revision)."""
    path = Path(source).expanduser()
    if not path.is_dir():
        return source
    import hashlib

    digest = hashlib.sha256()
    for file in sorted(p for p in path.iterdir() if p.is_file() and p.suffix in WEIGHT_SUFFIXES):
        digest.update(file.name.encode() + b"\0")
        with open(file, "rb") as fh:
            while block := fh.read(1 << 20):
                digest.update(block)
    return SHA256_PREFIX + digest.hexdigest()


def locate_weights(digest: str, candidates: list[str | Path]) -> Path | None:
    """The first folder among ``candidates`` (each a weights folder, or a folder of them) whose
    content hash is ``digest``; None when no candidate holds those weights."""
    for candidate in candidates:
        root = Path(candidate).expanduser()
        if not root.is_dir():
            continue
        for folder in (root, *sorted(p for p in root.iterdir() if p.is_dir())):
            if any(p.suffix in WEIGHT_SUFFIXES for p in folder.iterdir() if p.is_file()) and weights_digest(str(folder)) == digest:
                return folder
    return None


ENCODERS = ("logmel", "hubert", "wav2vec2")


def parse_encoder_spec(spec: str) -> tuple[str, str | None]:
    """Split ``"hubert:facebook/hubert-base-ls960"`` into (family, source)."""
    family, _, source = spec.partition(":")
    family = family.strip().lower()
    if family not in ENCODERS:
        raise ConfigError(f"unknown audio encoder {spec!r}; known: {', '.join(ENCODERS)} (e.g. 'hubert:<hub id or dir>')")
    if family == "logmel" and source:
        raise ConfigError(f"the logmel encoder takes no source, got {spec!r}")
    return family, (source or None)


def _check_whole_number(what: str, value: Any, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value or int(value) != value or not low <= value <= high:
        raise ConfigError(f"{what} must be a whole number from {low} to {high}, got {value!r}")


def get_encoder(spec: str, **options: Any) -> AudioEncoder:
    """Build the encoder named by ``spec`` with its options (see the module docstring).

    Options: ``logmel``: n_mels, dim, kernel_size, layers, dilation (layer i dilated by dilation**i), and for
    training only gain_db and freq_masks (:meth:`LogMelEncoder.augment`). ``hubert``/``wav2vec2``: freeze,
    spec_augment, normalize_audio. Unknown options raise ConfigError.
    """
    family, source = parse_encoder_spec(spec)
    try:
        if family == "logmel":
            return LogMelEncoder(spec="logmel", **options)
        source = source or DEFAULT_SOURCES[family]
        return HFSpeechEncoder(spec=f"{family}:{source}", family=family, source=source, **options)
    except TypeError as err:
        raise ConfigError(f"bad options for audio encoder {spec!r}: {err}") from err
