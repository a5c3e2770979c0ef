"""Aligning speech-encoder frames (50 Hz) to motion frames (the dataset fps).

FaceDiffuser (after FaceXHuBERT) gives every motion frame ``k = ceil(audio_rate / fps)`` encoder
frames, concatenated, i.e. 2 x 768 = 1536 values per frame at 25 and 30 fps:

* integer ratio (50 Hz -> 25 fps): no interpolation. Extra encoder frames are cut. When the encoder
  yields fewer than k*T frames, ``short="pad"`` (default) repeats the last encoder frame for a shortfall
  of less than one motion frame (the stride-320 conv stack produces 2T - 1 frames for T*640 samples)
  and otherwise cuts the motion; ``short="trim"`` always cuts the motion, as the reference does.
* otherwise (50 Hz -> 30 fps): linear interpolation along time to exactly k*T frames
  (``align_corners=True``, as the reference).
* fps above the audio rate: interpolation to T frames, k = 1.

Functions take and return torch tensors (time-major, ``(A, D)``) so that cached features and features
computed inside a model share one code path.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

ENCODER_RATE_HZ = 50.0
ENCODER_HOP = 320  # samples at 16 kHz
ENCODER_RECEPTIVE_FIELD = 400  # samples at 16 kHz


def frames_per_motion_frame(fps: float, audio_rate: float = ENCODER_RATE_HZ) -> int:
    """k: how many encoder frames are concatenated into each motion frame."""
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    return max(1, math.ceil(audio_rate / fps - 1e-9))


def is_integer_ratio(fps: float, audio_rate: float = ENCODER_RATE_HZ) -> bool:
    ratio = audio_rate / fps
    return ratio >= 1 and abs(ratio - round(ratio)) < 1e-6


def encoder_frame_count(n_samples: int) -> int:
    """Frames a stride-320, receptive-field-400 encoder (HuBERT, wav2vec2, ``logmel``) yields."""
    return 0 if n_samples < ENCODER_RECEPTIVE_FIELD else 1 + (n_samples - ENCODER_RECEPTIVE_FIELD) // ENCODER_HOP


def aligned_frame_count(n_motion: int, n_audio: int, fps: float, audio_rate: float = ENCODER_RATE_HZ, short: str = "pad") -> int:
    """Motion frames that keep audio after alignment (integer-ratio case may cut the motion)."""
    if not is_integer_ratio(fps, audio_rate):
        return n_motion if n_audio > 0 else 0
    k = frames_per_motion_frame(fps, audio_rate)
    covered = -(-n_audio // k) if short == "pad" else n_audio // k
    return min(n_motion, covered)


def align_features(features: torch.Tensor, n_frames: int, fps: float, audio_rate: float = ENCODER_RATE_HZ, short: str = "pad") -> torch.Tensor:
    """Map encoder frames ``(A, D)`` to ``(T', k * D)`` per motion frame, T' = aligned_frame_count(...).

    Raises ValueError when there are no encoder frames at all.
    """
    if short not in ("pad", "trim"):
        raise ValueError(f"short must be 'pad' or 'trim', got {short!r}")
    n_audio, dim = features.shape
    if n_audio == 0 or n_frames <= 0:
        raise ValueError(f"cannot align {n_audio} encoder frames to {n_frames} motion frames")
    k = frames_per_motion_frame(fps, audio_rate)
    if is_integer_ratio(fps, audio_rate):
        t_out = aligned_frame_count(n_frames, n_audio, fps, audio_rate, short)
        need = k * t_out
        if n_audio >= need:
            feats = features[:need]
        else:  # less than one motion frame short: repeat the last encoder frame
            feats = torch.cat([features, features[-1:].expand(need - n_audio, dim)], dim=0)
        return feats.reshape(t_out, k * dim)
    target = k * n_frames
    if n_audio == 1:
        feats = features.expand(target, dim)
    else:
        feats = F.interpolate(features.t().unsqueeze(0).float(), size=target, mode="linear", align_corners=True)[0].t()
        feats = feats.to(features.dtype)
    return feats.reshape(n_frames, k * dim)
