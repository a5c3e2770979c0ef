"""The one sampling code path: audio -> animation frames, window by window, in constant memory.

How a clip is generated:

* The audio encoder runs once per window of audio (plus ``context`` seconds either side), never per
  denoising step. A clip shorter than one window is encoded in one pass, exactly as in training.
* The denoiser is frame-wise except for its GRU, so a window starts from the GRU state the previous
  window ended with *at the same denoising step*. Window-by-window sampling therefore equals one pass
  over the whole clip: no crossfade, no seam, and memory that does not grow with the clip's length.
* Noise is drawn in fixed blocks of :data:`NOISE_BLOCK` frames from generators seeded by (seed, step,
  block), so a result does not depend on the window size, the batch layout or the device.
* Every item of a batch (conditions x samples of one clip) goes through the denoiser together; the
  audio features are shared. Sample k of every condition uses seed ``seed + k``, so conditions differ
  only by their conditioning; with ``sample.condition_noise: per_condition`` (the reference's test
  loop, which draws fresh noise for every condition) sample k of the c-th condition uses
  ``seed + c * K + k`` instead (:meth:`SamplerSettings.item_seed`).

Samplers: ``ddpm`` (ancestral; all training steps = the reference, fewer = respaced), ``ddim``
(any step count, ``eta`` 0 = deterministic) and ``dpmpp`` (DPM-Solver++ 2M from diffusers), all on
the run's own schedule without retraining.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from fdtools.diffusion import SCHEDULERS, make_scheduler
from fdtools.errors import ConfigError
from fdtools.model.layers import noise_after_input_linear, noise_input_linear
from fdtools.sample.heap import release_free_memory

if TYPE_CHECKING:
    from fdtools.sample.run import Run

SAMPLE_RATE = 16_000
NOISE_BLOCK = 16  # frames per noise block; windows start on block boundaries
AUDIO_PAD = 80  # samples appended after the last frame so it gets its full encoder receptive field
MIN_AUDIO_SECONDS = 0.1
SILENCE_PEAK = 1e-4
DEFAULT_WINDOW_SECONDS = 30.0
DEFAULT_CONTEXT_SECONDS = 2.0
FRAME_COUNT_RULES = ("duration", "reference")
PRECISIONS = ("fp32", "bf16", "auto")  # auto: bf16 where this machine measures it faster (fdtools.sample.precision)


@dataclass(frozen=True)
class SamplerSettings:
    """The sampler, its step count (None = every training step), DDIM eta and the base seed."""

    sampler: str
    steps: int | None
    eta: float
    seed: int
    condition_noise: str = "shared"

    @classmethod
    def resolve(cls, run: "Run", sampler: str | None = None, steps: int | None = None, eta: float | None = None,
                seed: int | None = None) -> "SamplerSettings":
        """Explicit values, else the pipeline's ``sample`` section, else ancestral DDPM over all steps."""
        defaults = run.sample_defaults
        name = sampler or defaults.get("scheduler", "ddpm")
        if name not in SCHEDULERS:
            raise ConfigError(f"unknown sampler {name!r}; known: {', '.join(SCHEDULERS)}")
        n_train = int(run.checkpoint["scheduler"]["num_train_timesteps"])
        steps = steps if steps is not None else (defaults.get("steps") if sampler is None else None)
        if steps is not None and not 1 <= int(steps) <= n_train:
            raise ConfigError(f"--steps must be between 1 and the run's {n_train} training steps, got {steps}")
        if name == "dpmpp" and steps is None:  # a solver over every training step makes no sense
            from fdtools.diffusion.solvers import DEFAULT_STEPS

            steps = DEFAULT_STEPS
        eta = float(eta if eta is not None else defaults.get("eta", 0.0))
        if not math.isfinite(eta) or eta < 0:  # inf/NaN noise scales make every frame NaN
            raise ConfigError(f"--eta must be a finite number >= 0 (DDIM's noise scale: 0 deterministic, 1 as DDPM), got {eta}")
        return cls(sampler=name, steps=None if steps is None or int(steps) == n_train else int(steps), eta=eta,
                   seed=int(seed if seed is not None else defaults.get("seed", 0)), condition_noise=defaults.get("condition_noise", "shared"))

    def item_seed(self, condition_index: int, k: int, num_samples: int) -> int:
        """The seed of sample ``k`` (of ``num_samples``) under the ``condition_index``-th condition of a clip."""
        if self.condition_noise == "per_condition":
            return self.seed + condition_index * num_samples + k
        return self.seed + k

    def label(self, run: "Run") -> str:
        return f"{self.sampler}{self.steps or run.checkpoint['scheduler']['num_train_timesteps']}"

    def as_dict(self, run: "Run") -> dict[str, Any]:
        return {"sampler": self.sampler, "steps": self.steps or int(run.checkpoint["scheduler"]["num_train_timesteps"]),
                "eta": self.eta if self.sampler == "ddim" else None, "seed": self.seed, "condition_noise": self.condition_noise}


def check_audio(audio: np.ndarray, where: str = "audio") -> np.ndarray:
    """Mono 16 kHz float32, at least :data:`MIN_AUDIO_SECONDS` long, finite and not silent."""
    values = np.asarray(audio, dtype=np.float32)
    if values.ndim != 1:
        values = values.reshape(-1)
    if values.size == 0:
        raise ConfigError(f"{where}: holds no samples")
    if values.size < MIN_AUDIO_SECONDS * SAMPLE_RATE:
        raise ConfigError(f"{where}: too short to animate ({values.size / SAMPLE_RATE:.3f} s; at least {MIN_AUDIO_SECONDS} s)")
    if not np.isfinite(values).all():
        raise ConfigError(f"{where}: contains NaN or Inf samples")
    if float(np.abs(values).max()) < SILENCE_PEAK:
        raise ConfigError(f"{where}: is silent (peak {float(np.abs(values).max()):.1e}); nothing to animate")
    return values


def frames_for_audio(n_samples: int, fps: float, rule: str = "duration") -> int:
    """Frames for a clip: int(duration * fps) (``duration``), or one fewer as the reference's predict.py."""
    if rule not in FRAME_COUNT_RULES:
        raise ConfigError(f"sample.frame_count must be one of {', '.join(FRAME_COUNT_RULES)}, got {rule!r}")
    n = int(n_samples / SAMPLE_RATE * fps + 1e-9)
    return max(1, n - 1 if rule == "reference" else n)


def frames_for_test_clip(n_samples: int, fps: float, truth_frames: int, rule: str = "duration") -> int:
    """Frames sampled for a test clip with ``truth_frames`` ground-truth frames: the truth's length
    (``duration``), or, as the reference's ``main.test_diff`` (``reference``), int(N / 16000 * fps) - 1
    when int(N / 16000 * fps) is fewer than the truth's frames."""
    if rule not in FRAME_COUNT_RULES:
        raise ConfigError(f"sample.frame_count must be one of {', '.join(FRAME_COUNT_RULES)}, got {rule!r}")
    from_audio = frames_for_audio(n_samples, fps, "duration")
    if rule == "reference" and from_audio < truth_frames:
        return max(1, from_audio - 1)
    return int(truth_frames)


def _block_seed(seed: int, step: int, block: int) -> int:
    return ((int(seed) * 1_000_003 + int(step) + 7) * 1_000_033 + int(block)) % (2**63 - 1)


class WindowDenoiser:
    """Denoises consecutive windows of one clip for a batch of (condition, seed) items.

    Holds the GRU state of every denoising step between windows (a few KiB), nothing that grows
    with the clip.
    """

    def __init__(self, run: "Run", subjects: list[str | None], templates: list[np.ndarray | None], seeds: list[int],
                 settings: SamplerSettings, precision: str = "fp32", chain: str = "auto") -> None:
        model, device = run.model, run.device
        if chain not in CHAINS:
            raise ConfigError(f"chain must be one of {', '.join(CHAINS)}, got {chain!r}")
        self.chain = chain
        self.autocast = autocast(run, resolve_auto_precision(run, precision))
        self.run, self.model, self.device, self.settings = run, model, device, settings
        self.n_items = len(subjects)
        self.seeds = [int(s) for s in seeds]
        self.n_channels = model.config.n_channels
        if model.config.uses_style:
            self.subject_idx = torch.tensor([run.train_subjects.index(s) for s in subjects], device=device)
        else:
            self.subject_idx = None
        have = [t is not None for t in templates]
        if any(have) and not all(have):
            raise ConfigError("every item of a batch needs a template, or none")
        if model.config.kind == "vertex" and not all(have) and model.config.resolved_target == "displacement":
            raise ConfigError("a vertex run needs the target face's neutral template")
        self.template = torch.as_tensor(np.stack(templates), device=device) if all(have) and templates else None
        self.model_template = model.model_template(self.template, self.n_items, device)
        if model.config.resolved_target == "absolute" and self.template is None:
            self.model_template = None
        self.scheduler = self._make_scheduler()
        self.timesteps = [int(t) for t in self.scheduler.timesteps.tolist()]
        self.states: list[torch.Tensor | None] = [None] * len(self.timesteps)

    def _make_scheduler(self) -> Any:
        options = {"eta": self.settings.eta} if self.settings.sampler == "ddim" else {}
        scheduler = make_scheduler(self.settings.sampler, self.run.checkpoint["scheduler"], **options)
        scheduler.set_timesteps(self.settings.steps)
        return scheduler

    def _noise(self, step: int, start: int, n: int) -> torch.Tensor:
        """Standard normal (B, n, C) for frames [start, start + n) at ``step`` (-1 = the initial x_T)."""
        first, last = start // NOISE_BLOCK, (start + n - 1) // NOISE_BLOCK
        items = []
        for seed in self.seeds:
            blocks = [torch.randn((NOISE_BLOCK, self.n_channels), generator=torch.Generator().manual_seed(_block_seed(seed, step, b)))
                      for b in range(first, last + 1)]
            offset = start - first * NOISE_BLOCK
            items.append(torch.cat(blocks)[offset:offset + n])
        return torch.stack(items).to(self.device)

    def uses_latent_chain(self, n_frames: int) -> bool:
        """Whether :meth:`denoise` runs the chain in the noise encoder's input-layer space (see :meth:`_latent_steps`).

        Possible when the noise encoder starts with a Linear on x_t and every step is linear in
        (x0_hat, x_t) with no fresh noise (DDIM eta 0, DPM-Solver++, no x0 clipping). Under ``auto``
        it is taken when it does fewer multiply-adds than the full-width chain for ``n_frames``.
        """
        if self.chain == "full":
            return False
        linear = noise_input_linear(self.model.noise_encoder)
        possible = (linear is not None and getattr(self.scheduler, "clip_sample", None) is None
                    and not any(self.scheduler.needs_noise(t) for t in self.timesteps))
        if self.chain == "latent":
            if not possible:
                raise ConfigError("the latent chain needs a linear first noise-encoder layer and a sampler without noise or clipping")
            return True
        if not possible:
            return False
        c, width, g = linear.in_features, linear.out_features, self.model.output.in_features
        full = len(self.timesteps) * n_frames * c * (width + g)
        latent = n_frames * c * (width + g) + (0 if _cached_latent_map(self.model) is not None else width * c * g)
        return latent < full

    def _window_items(self, features: torch.Tensor, start: int) -> torch.Tensor:
        """The window's audio features, projected for the GRU once (not per step and item), for every item
        ``(B, n, ·)``; resets a multistep solver's history."""
        if start % NOISE_BLOCK:
            raise ValueError(f"windows start on multiples of {NOISE_BLOCK} frames, got {start}")
        if getattr(self.scheduler, "stateful", False):  # multistep solvers keep a history per chain
            self.scheduler = self._make_scheduler()
        with self.autocast:
            projected = self.model.project_audio(features)
        return projected.expand(self.n_items, -1, -1)

    @torch.no_grad()
    def denoise(self, features: torch.Tensor, start: int, into: np.ndarray | None = None) -> np.ndarray:
        """Frames [start, start + n) ``(B, n, C)`` in data space for per-frame audio ``features (1, n, D)``.

        ``into``: a float32 ``(B, n, C)`` array (e.g. a slice of the whole clip's result) to write them
        into and return, so the window's frames are never held twice.
        """
        n = features.shape[1]
        if into is not None and (into.shape != (self.n_items, n, self.n_channels) or into.dtype != np.float32):
            raise ValueError(f"into must be float32 of shape {(self.n_items, n, self.n_channels)}, got {into.dtype} {into.shape}")
        out = np.empty((self.n_items, n, self.n_channels), np.float32) if into is None else into
        for f0, x in self._pieces(features, start):
            if self.device.type == "cpu" and x.dtype == torch.float32:
                torch.from_numpy(out[:, f0:f0 + x.shape[1]]).copy_(x)
            else:
                out[:, f0:f0 + x.shape[1]] = x.float().cpu().numpy()
        return out

    @torch.no_grad()
    def denoise_pieces(self, features: torch.Tensor, start: int) -> Iterator[tuple[int, np.ndarray]]:
        """:meth:`denoise` as ``(offset in the window, frames (B, m, C))`` pieces in order: the latent chain
        yields :data:`LATENT_NOISE_CHUNK` frames at a time, so a window's full-width output is never held
        whole (a store written window by window); the full chain yields the window at once."""
        for f0, x in self._pieces(features, start):
            yield f0, x.float().cpu().numpy()

    def _pieces(self, features: torch.Tensor, start: int) -> Iterator[tuple[int, torch.Tensor]]:
        """The window's frames in data space as ``(offset, (B, m, C))`` tensors, by either chain."""
        n = features.shape[1]
        feats = self._window_items(features, start)
        if self.uses_latent_chain(n):
            yield from self._latent_pieces(*self._latent_steps(feats, start, n), start)
        else:
            yield 0, self._denoise_full(feats, start, n)

    def _denoise_full(self, feats: torch.Tensor, start: int, n: int) -> torch.Tensor:
        """The chain on x_t itself, every step's input and output full width."""
        x = self._noise(-1, start, n)
        for j, t in enumerate(self.timesteps):
            t_batch = torch.full((self.n_items,), t, device=self.device, dtype=torch.long)
            with self.autocast:
                x0_hat, self.states[j] = self.model(x, t_batch, feats, self.subject_idx, self.model_template, state=self.states[j], return_state=True,
                                                    projected=True)
            x0_hat = x0_hat.float()  # the chain itself runs in float32
            noise = self._noise(j, start, n) if self.scheduler.needs_noise(t) else None
            x = self.scheduler.step(x0_hat, t, x, noise=noise).prev_sample
        return self.model.to_data_space(x, self.template).float()

    def _latent_steps(self, feats: torch.Tensor, start: int, n: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The same chain as :meth:`_denoise_full`, without a full-width product per step: the final
        coordinates ``(B, n, G + 2)`` and the constant ``c`` ``(B, C)`` (see :meth:`_latent_pieces`).

        With W_n the noise encoder's first layer (C -> width) and W_o the output layer (G -> C), every
        x_t of a noise-free linear sampler is x_t = W_o H + s c + e x_T: H a combination of the GRU's
        hidden states (G wide), c = b_o + template, x_T the initial noise. The chain therefore runs on
        the coordinates (H, s, e), which the scheduler's own step updates exactly as it would x_t (it
        is linear and acts on every channel alike), and W_n x_t = (W_n W_o) H + s W_n c + e W_n x_T.
        Full-width products: W_n x_T once, W_o H once at the end. Equal to the full chain up to
        float rounding (tests/test_sample_latent_chain.py).
        """
        model = self.model
        linear = noise_input_linear(model.noise_encoder)
        w_n, b_n = linear.weight, linear.bias
        b_o = model.output.bias
        g = model.output.weight.shape[1]
        latent_map = _latent_map(model)  # W_n W_o (width, G), cached on the model
        const = b_o.expand(self.n_items, -1) if self.model_template is None else b_o + self.model_template.to(b_o.dtype)
        const_n = const @ w_n.t()  # (B, width)
        # W_n x_T over chunks of frames: the window's full-width noise is never held at once, and each
        # chunk is tall enough that reading W_n (memory-bound) is paid a few times per window, not per block
        u_noise = torch.empty(self.n_items, n, w_n.shape[0], device=self.device)
        for f0 in range(0, n, LATENT_NOISE_CHUNK):
            f1 = min(n, f0 + LATENT_NOISE_CHUNK)
            u_noise[:, f0:f1] = self._noise(-1, start + f0, f1 - f0) @ w_n.t()
        coords = torch.zeros(self.n_items, n, g + 2, device=self.device)
        coords[..., g + 1] = 1.0  # x_T = 0 * H + 0 * c + 1 * x_T
        x0_tail = torch.zeros(self.n_items, n, 2, device=self.device)
        x0_tail[..., 0] = 1.0  # x0_hat = W_o h + 1 * c + 0 * x_T
        for j, t in enumerate(self.timesteps):
            t_batch = torch.full((self.n_items,), t, device=self.device, dtype=torch.long)
            u = coords[..., :g] @ latent_map.t() + coords[..., g:g + 1] * const_n[:, None] + coords[..., g + 1:] * u_noise
            with self.autocast:
                noise = noise_after_input_linear(model.noise_encoder, u + b_n)
                hidden, self.states[j] = model.decode(noise, t_batch, feats, self.subject_idx, self.states[j], projected=True)
            coords = self.scheduler.step(torch.cat([hidden.float(), x0_tail], dim=-1), t, coords).prev_sample
        return coords, const

    def _latent_pieces(self, coords: torch.Tensor, const: torch.Tensor, start: int) -> Iterator[tuple[int, torch.Tensor]]:
        """x = W_o H + s c (+ e x_T) in data space, :data:`LATENT_NOISE_CHUNK` frames at a time: ``(offset, (B, m, C))``."""
        model = self.model
        w_o = model.output.weight
        g = w_o.shape[1]
        keeps_noise = bool((coords[..., g + 1] != 0).any())  # a sampler whose last step keeps part of x_T
        release_free_memory()  # the steps' temporaries, before the window's full-width output
        n = coords.shape[1]
        for f0 in range(0, n, LATENT_NOISE_CHUNK):
            f1 = min(n, f0 + LATENT_NOISE_CHUNK)
            part = coords[:, f0:f1]
            x = part[..., :g] @ w_o.t()
            x.addcmul_(part[..., g:g + 1], const[:, None])  # in place: no second full-width chunk
            if keeps_noise:
                x.addcmul_(part[..., g + 1:], self._noise(-1, start + f0, f1 - f0))
            yield f0, model.to_data_space_(x, self.template)


CHAINS = ("auto", "full", "latent")
LATENT_NOISE_CHUNK = 8 * NOISE_BLOCK  # frames of x_T projected at once by the latent chain


def _latent_key(model: torch.nn.Module) -> tuple:
    linear, output = noise_input_linear(model.noise_encoder), model.output
    return tuple((p.data_ptr(), p._version, p.device) for p in (linear.weight, output.weight))


def _cached_latent_map(model: torch.nn.Module) -> torch.Tensor | None:
    cached = getattr(model, "_latent_map_cache", None)
    return cached[1] if cached is not None and cached[0] == _latent_key(model) else None


def _latent_map(model: torch.nn.Module) -> torch.Tensor:
    """W_n W_o of a model (noise encoder's first layer after the output layer), recomputed when either changes."""
    cached = _cached_latent_map(model)
    if cached is None:
        with torch.no_grad():
            cached = noise_input_linear(model.noise_encoder).weight @ model.output.weight
        model._latent_map_cache = (_latent_key(model), cached)
    return cached


def autocast(run: "Run", precision: str) -> Any:
    """bf16 autocast for the model's matrix products (AMX/AVX-512 CPUs, GPUs), or a no-op for fp32."""
    precision = resolve_auto_precision(run, precision)
    return torch.autocast(run.device.type, dtype=torch.bfloat16, enabled=precision == "bf16")


def resolve_auto_precision(run: "Run", precision: str) -> str:
    """``precision`` checked, with ``auto`` replaced by this machine's measured choice."""
    if precision not in PRECISIONS:
        raise ConfigError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision == "auto":
        from fdtools.sample.precision import auto_precision

        return auto_precision(run.device)
    return precision


class FrontCache:
    """The audio encoder's output (:meth:`FaceDiffuser.audio_front`, 50 Hz) of one clip's windows, shared.

    Every head of a joint model (``--all-heads``) and every batch of conditions x samples of one clip
    asks for the same audio; the encoder then runs once per window of audio, not once per head or
    batch. Heads at different frame rates ask for audio ending a fraction of a frame apart, so a
    window that ends the clip is encoded up to ``end`` (the latest end any head needs) and each head
    takes the encoder frames its own span yields. Front ends act frame by frame, so that crop is
    exact for log-mel and frozen CNN front ends; a contextual head (HuBERT ``freeze: paper``) sees
    at most one motion frame more audio at the clip's end. Runs with different encoders never share
    an entry. Holds at most ``budget`` bytes.
    """

    def __init__(self, end: int = 0, budget: int = 64 << 20) -> None:
        self.end, self.budget = int(end), int(budget)
        # (encoder, precision, first sample) -> (end sample computed, front (1, A, D)); a joint model's heads share one encoder
        self.entries: dict[tuple[int, str, int], tuple[int, torch.Tensor]] = {}

    def front(self, run: "Run", read_audio: Callable[[int, int], np.ndarray], a0: int, a1: int, final: bool, precision: str) -> torch.Tensor:
        from fdtools.audio.align import encoder_frame_count

        key = (id(run.model.audio_encoder), precision, a0)
        hit = self.entries.get(key)
        if hit is None or hit[0] < a1:
            stop = max(a1, self.end) if final else a1
            hit = self.entries[key] = (stop, _encode_front(run, read_audio, a0, stop, precision))
            while len(self.entries) > 1 and sum(f.numel() * f.element_size() for _, f in self.entries.values()) > self.budget:
                del self.entries[next(iter(self.entries))]  # oldest first
        stop, front = hit
        return front if stop == a1 else front[:, :encoder_frame_count(a1 - a0)]


def _encode_front(run: "Run", read_audio: Callable[[int, int], np.ndarray], a0: int, a1: int, precision: str) -> torch.Tensor:
    wave = read_audio(a0, a1)
    if wave.size < a1 - a0:
        wave = np.pad(wave, (0, a1 - a0 - wave.size))
    tensor = torch.from_numpy(np.ascontiguousarray(wave, np.float32)).to(run.device)[None]
    encoder = run.model.audio_encoder
    with torch.no_grad(), autocast(run, precision):
        if not (encoder.cacheable and encoder.contextual_head):
            return run.model.audio_front(tensor)
        # audio_front's two halves: the front end's freed temporaries (HuBERT-base's CNN: about 65 MiB on a
        # 34 s window) go back to the system before the contextual head's own burst
        front = encoder.frontend(tensor)
        del tensor
        release_free_memory()
        return encoder.forward_frozen(front)


def audio_span(run: "Run", start: int, stop: int, total: int | None, context: int) -> tuple[int, int, int, int]:
    """(first frame, end frame, first sample, end sample) of the audio encoded for frames [start, stop)."""
    fps = run.fps
    seg_start = max(0, start - context)
    seg_stop = stop + context if total is None else min(total, stop + context)
    return seg_start, seg_stop, int(round(seg_start * SAMPLE_RATE / fps)), int(round(seg_stop * SAMPLE_RATE / fps)) + AUDIO_PAD


def encode_window(run: "Run", read_audio: Callable[[int, int], np.ndarray], start: int, stop: int, total: int | None,
                  context: int, precision: str = "fp32", cache: FrontCache | None = None) -> torch.Tensor:
    """Per-frame audio features ``(1, stop - start, D)`` for frames [start, stop), encoded with ``context``
    frames of audio either side (fewer at the clip's ends). ``total``: the clip's frame count when known.
    ``cache`` shares the encoder's output with other heads and batches sampling the same clip."""
    seg_start, seg_stop, a0, a1 = audio_span(run, start, stop, total, context)
    if cache is not None:
        front = cache.front(run, read_audio, a0, a1, total is not None and seg_stop == total, precision)
    else:
        front = _encode_front(run, read_audio, a0, a1, precision)
    with torch.no_grad(), autocast(run, precision):
        feats = run.model.features_from_front(front, [seg_stop - seg_start], run.fps)
    return feats[:, start - seg_start:stop - seg_start].float()


def clip_audio_end(run: "Run", n_frames: int) -> int:
    """The end sample of the audio a clip of ``n_frames`` frames encodes at its last window."""
    return audio_span(run, n_frames, n_frames, n_frames, 0)[3]


def window_frames(run: "Run", seconds: float | None) -> int:
    """Frames per window, a multiple of :data:`NOISE_BLOCK` (at least one block)."""
    seconds = float(seconds if seconds is not None else run.sample_defaults.get("window_seconds", DEFAULT_WINDOW_SECONDS))
    if seconds <= 0:
        raise ConfigError(f"window length must be positive, got {seconds} s")
    n = int(round(seconds * run.fps))
    return max(NOISE_BLOCK, (n + NOISE_BLOCK - 1) // NOISE_BLOCK * NOISE_BLOCK)


def common_window_seconds(runs: list["Run"], seconds: float | None) -> float | None:
    """A window length near ``seconds`` that is a whole number of noise blocks at every run's frame rate
    (3.2 s steps for 25 and 30 fps), so heads at different rates encode the same spans of audio and
    share them (:class:`FrontCache`); None when a rate is not a whole number of frames per second."""
    import math

    if any(abs(r.fps - round(r.fps)) > 1e-9 for r in runs):
        return None
    unit = NOISE_BLOCK / math.gcd(*[int(round(r.fps)) for r in runs])
    seconds = float(seconds if seconds is not None else runs[0].sample_defaults.get("window_seconds", DEFAULT_WINDOW_SECONDS))
    if seconds <= 0:
        raise ConfigError(f"window length must be positive, got {seconds} s")
    return unit * max(1, round(seconds / unit))


def context_frames(run: "Run", seconds: float | None) -> int:
    seconds = float(seconds if seconds is not None else run.sample_defaults.get("context_seconds", DEFAULT_CONTEXT_SECONDS))
    if seconds < 0:
        raise ConfigError(f"audio context must be >= 0 s, got {seconds}")
    return int(round(seconds * run.fps))


@dataclass
class BatchItems:
    """What one batch denoises: per item its condition subject, template (data space) and seed."""

    subjects: list[str | None]
    templates: list[np.ndarray | None]
    seeds: list[int]


def make_items(run: "Run", subjects: list[str | None], template: np.ndarray | None, num_samples: int,
               settings: SamplerSettings, where: str = "template") -> BatchItems:
    """Items for conditions x samples; a vertex item without an explicit template uses its condition's."""
    if num_samples < 1:
        raise ConfigError(f"--num-samples must be >= 1, got {num_samples}")
    conds = [run.check_subject(s) if s is not None else run.default_subject for s in subjects]
    explicit = run.check_template(template, where) if template is not None else None
    out = BatchItems([], [], [])
    for c, subject in enumerate(conds):
        tmpl = explicit
        if tmpl is None and run.kind == "vertex":
            stored = run.templates.get(subject)
            tmpl = run.check_template(stored, f"template of {subject}") if stored is not None else None
        for k in range(num_samples):
            out.subjects.append(subject)
            out.templates.append(tmpl)
            out.seeds.append(settings.item_seed(c, k, num_samples))
    return out


def resolve_precision(run: "Run", precision: str | None) -> str:
    """The precision sampling uses: explicit, else the pipeline's; ``auto`` resolved to what it picks here."""
    return resolve_auto_precision(run, precision or run.sample_defaults.get("precision", "fp32"))


def iter_clip(run: "Run", audio: np.ndarray, items: BatchItems, settings: SamplerSettings, *, n_frames: int,
              window_seconds: float | None = None, context_seconds: float | None = None,
              precision: str | None = None, cache: FrontCache | None = None, chain: str = "auto",
              into: np.ndarray | None = None, pieces: bool = False) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(start, frames (B, n, C))`` window by window over a clip of ``n_frames`` frames.

    ``cache`` (one per clip) shares the audio encoder's output with other batches and heads of that clip.
    ``chain``: see :meth:`WindowDenoiser.uses_latent_chain` (``full`` forces the full-width chain).
    ``into``: the whole clip's float32 ``(B, n_frames, C)`` result; each window is written into its
    slice and the yielded frames are that slice (no second copy of a window).
    ``pieces``: yield each window in the pieces :meth:`WindowDenoiser.denoise_pieces` makes (a consumer
    that writes frames away, such as a store, then never holds a whole full-width window).
    """
    if pieces and into is not None:
        raise ValueError("pieces and into exclude each other")
    precision = resolve_precision(run, precision)
    denoiser = WindowDenoiser(run, items.subjects, items.templates, items.seeds, settings, precision, chain=chain)
    width, context = window_frames(run, window_seconds), context_frames(run, context_seconds)

    def read(a0: int, a1: int) -> np.ndarray:
        return audio[a0:a1]

    for start in range(0, n_frames, width):
        stop = min(n_frames, start + width)
        features = encode_window(run, read, start, stop, n_frames, context, precision, cache)
        release_free_memory()  # the encoder's activations, before the denoiser's own burst
        if pieces:
            for offset, frames in denoiser.denoise_pieces(features, start):
                yield start + offset, frames
            continue
        frames = denoiser.denoise(features, start, None if into is None else into[:, start:stop])
        del features
        release_free_memory()
        yield start, frames


def sample_items(run: "Run", audio: np.ndarray, items: BatchItems, settings: SamplerSettings, *, n_frames: int,
                 **options: Any) -> np.ndarray:
    """The whole clip ``(B, n_frames, C)`` for every item, each window written into its slice
    (``options``: those of :func:`iter_clip`)."""
    out = np.empty((len(items.seeds), n_frames, run.n_channels), np.float32)
    for _ in iter_clip(run, audio, items, settings, n_frames=n_frames, into=out, **options):
        pass
    return out


def sample_clip(run: "Run", audio: np.ndarray, *, subjects: list[str | None], template: np.ndarray | None = None,
                num_samples: int = 1, n_frames: int | None = None, sampler: str | None = None, steps: int | None = None,
                eta: float | None = None, seed: int | None = None, window_seconds: float | None = None,
                context_seconds: float | None = None, precision: str | None = None, chain: str = "auto") -> np.ndarray:
    """Animation ``(S, K, T, C)`` float32 in data space for mono 16 kHz ``audio``.

    Args:
        subjects: training subjects to condition on (None entries: the run's default subject).
        template: neutral face ``(V, 3)`` to animate (vertex runs; default: each condition's own template).
        num_samples: K samples per condition (seeds ``seed .. seed + K - 1``).
        n_frames: frames to generate (default: from the audio's duration and ``sample.frame_count``).
        sampler, steps, eta, seed: default to the pipeline's ``sample`` section.
        window_seconds, context_seconds: windowing of long clips (results do not depend on the window).
        precision: "fp32", "bf16" (autocast of the model's matrix products) or "auto" (bf16 only where a
            cached micro-benchmark of this machine measures it faster; default: ``sample.precision``).
        chain: "auto" (the latent chain where it is exact and cheaper), "full" or "latent"
            (:meth:`WindowDenoiser.uses_latent_chain`); equal results up to float rounding.
    """
    audio = check_audio(audio)
    settings = SamplerSettings.resolve(run, sampler, steps, eta, seed)
    items = make_items(run, list(subjects), template, num_samples, settings)
    if n_frames is None:
        n_frames = frames_for_audio(audio.size, run.fps, run.sample_defaults.get("frame_count", "duration"))
    out = sample_items(run, audio, items, settings, n_frames=n_frames, window_seconds=window_seconds,
                       context_seconds=context_seconds, precision=precision, chain=chain)
    return out.reshape(len(subjects), num_samples, n_frames, run.n_channels)


def generate(run: "Run", audio: np.ndarray, *, n_frames: int | None = None, subject: str | None = None,
             template: np.ndarray | None = None, scheduler: str | None = None, steps: int | None = None,
             eta: float | None = None, seed: int | None = None) -> np.ndarray:
    """One sample ``(T, C)`` for one condition (a shorthand for :func:`sample_clip`)."""
    return sample_clip(run, audio, subjects=[subject], template=template, n_frames=n_frames, sampler=scheduler,
                       steps=steps, eta=eta, seed=seed)[0, 0]
