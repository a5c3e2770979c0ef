"""Speech-like audio and the facial control curves that follow it.

A synthetic *performance* is a syllable sequence rendered as a formant-filtered glottal pulse train
(with noise bursts for consonants). The mouth controls are derived from the same syllable plan —
jaw opening follows the loudness envelope and the first formant, lip rounding follows a low second
formant, lip spread a high one — so audio and lip motion are correlated and a model can learn the
mapping. Upper-face controls (blinks, brows, gaze) are drawn from an independent random stream and
carry no information about the audio.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# (F1, F2) in Hz of a few vowels, roughly following Peterson & Barney averages.
VOWELS = {
    "a": (730.0, 1090.0),
    "e": (530.0, 1840.0),
    "i": (270.0, 2290.0),
    "o": (570.0, 840.0),
    "u": (300.0, 870.0),
}

MOUTH_CONTROLS = ("jaw_open", "lip_round", "lip_spread", "lip_press")
UPPER_CONTROLS = ("blink_left", "blink_right", "brow_raise", "brow_frown", "gaze_x", "gaze_y")


@dataclass(frozen=True)
class SpeakerStyle:
    """Per-subject speaking style: voice pitch, articulation strength, upper-face habits."""

    f0: float = 140.0
    articulation: float = 1.0
    rate: float = 1.0
    blink_interval: float = 3.5
    brow_activity: float = 0.5

    @classmethod
    def random(cls, rng: np.random.Generator) -> "SpeakerStyle":
        return cls(
            f0=float(rng.uniform(95.0, 230.0)),
            articulation=float(rng.uniform(0.7, 1.3)),
            rate=float(rng.uniform(0.85, 1.2)),
            blink_interval=float(rng.uniform(2.5, 5.0)),
            brow_activity=float(rng.uniform(0.3, 0.9)),
        )


@dataclass
class Performance:
    """Audio at ``sample_rate`` and control curves sampled at ``fps`` (each of shape (n_frames,))."""

    audio: np.ndarray
    sample_rate: int
    fps: float
    controls: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(next(iter(self.controls.values())))


def _syllable_plan(seconds: float, style: SpeakerStyle, rng: np.random.Generator) -> list[tuple[float, float, str, bool]]:
    """Return (start, duration, vowel, voiced-consonant-onset) per syllable, with pauses between phrases."""
    plan, t = [], float(rng.uniform(0.15, 0.35))
    names = list(VOWELS)
    while t < seconds - 0.2:
        dur = float(rng.uniform(0.12, 0.30)) / style.rate
        plan.append((t, dur, names[int(rng.integers(len(names)))], bool(rng.random() < 0.6)))
        t += dur + float(rng.uniform(0.0, 0.05))
        if rng.random() < 0.12:  # phrase break: a silent gap, mouth closes
            t += float(rng.uniform(0.2, 0.5))
    return plan


def _resonator(x: np.ndarray, freq: float, bandwidth: float, rate: int) -> np.ndarray:
    r = np.exp(-np.pi * bandwidth / rate)
    theta = 2 * np.pi * freq / rate
    from scipy import signal  # imported on use: scipy.signal costs ~0.6 s at CLI start-up

    return signal.lfilter([1 - r], [1, -2 * r * np.cos(theta), r * r], x)


def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    width = min(width, len(x))  # a kernel longer than the signal would lengthen the output
    if width <= 1:
        return x
    kernel = np.hanning(width + 2)[1:-1]
    return np.convolve(x, kernel / kernel.sum(), mode="same")


def upper_face_controls(n_frames: int, fps: float, style: SpeakerStyle, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Blinks, brow movement and gaze drawn independently of any audio."""
    t = np.arange(n_frames) / fps
    blink = np.zeros(n_frames)
    next_blink = float(rng.exponential(style.blink_interval))
    while next_blink < t[-1] + 1 if n_frames else False:
        blink += np.exp(-0.5 * ((t - next_blink) / 0.05) ** 2)
        next_blink += float(rng.exponential(style.blink_interval)) + 0.3
    blink = np.clip(blink, 0.0, 1.0)
    asym = float(rng.uniform(0.9, 1.0))

    def slow_noise(scale: float, seconds: float) -> np.ndarray:
        steps = rng.normal(0.0, 1.0, n_frames)
        return scale * _smooth(steps, max(3, int(seconds * fps))) * np.sqrt(seconds * fps)

    brow = np.clip(style.brow_activity * slow_noise(0.35, 1.2) + 0.1, 0.0, 1.0)
    frown = np.clip(style.brow_activity * slow_noise(0.25, 1.5), 0.0, 1.0)
    gaze_x = np.clip(slow_noise(0.3, 0.8), -1.0, 1.0)
    gaze_y = np.clip(slow_noise(0.2, 0.8), -1.0, 1.0)
    return {"blink_left": blink, "blink_right": blink * asym, "brow_raise": brow, "brow_frown": frown, "gaze_x": gaze_x, "gaze_y": gaze_y}


def perform(
    seconds: float,
    fps: float,
    rng: np.random.Generator,
    style: SpeakerStyle | None = None,
    sample_rate: int = 16_000,
) -> Performance:
    """Render one synthetic utterance: speech-like audio plus mouth and upper-face control curves."""
    style = style or SpeakerStyle.random(rng)
    n_samples = int(round(seconds * sample_rate))
    n_frames = int(np.floor(seconds * fps))
    plan = _syllable_plan(seconds, style, rng)
    t_audio = np.arange(n_samples) / sample_rate

    # Per-sample articulation targets; the mouth curves are derived from exactly these.
    env = np.zeros(n_samples)
    f1 = np.full(n_samples, 500.0)
    f2 = np.full(n_samples, 1500.0)
    burst = np.zeros(n_samples)
    for start, dur, vowel, onset in plan:
        a, b = int(start * sample_rate), min(n_samples, int((start + dur) * sample_rate))
        if b <= a:
            continue
        shape = np.sin(np.linspace(0, np.pi, b - a)) ** 0.7
        env[a:b] = np.maximum(env[a:b], shape)
        f1[a:b], f2[a:b] = VOWELS[vowel]
        if onset:
            c = min(b, a + int(0.04 * sample_rate))
            burst[a:c] = 1.0

    # Glottal pulse train with slight pitch drift, filtered by two moving formants.
    pitch = style.f0 * (1 + 0.08 * np.sin(2 * np.pi * 0.7 * t_audio + rng.uniform(0, 6)))
    phase = np.cumsum(pitch / sample_rate)
    source = (np.diff(np.floor(phase), prepend=0) > 0).astype(float)
    from scipy import signal

    source = signal.lfilter([1.0], [1.0, -0.97], source)
    voiced = np.zeros(n_samples)
    block = max(1, sample_rate // 100)
    for a in range(0, n_samples, block):  # formants are piecewise constant over 10 ms blocks
        b = min(n_samples, a + block)
        seg = source[max(0, a - 256):b]
        y = _resonator(seg, f1[a], 90.0, sample_rate) + 0.6 * _resonator(seg, f2[a], 120.0, sample_rate)
        voiced[a:b] = y[-(b - a):]
    noise = rng.normal(0.0, 1.0, n_samples) * burst
    audio = voiced * env + 0.3 * noise + 0.002 * rng.normal(0.0, 1.0, n_samples)
    audio = (0.5 * audio / (np.abs(audio).max() + 1e-9)).astype(np.float32)

    # Mouth controls at the motion frame rate (a 20 ms articulatory lead is typical of speech).
    frame_times = np.arange(n_frames) / fps + 0.02
    idx = np.clip((frame_times * sample_rate).astype(int), 0, n_samples - 1)
    k = max(1, int(0.02 * sample_rate))
    env_s, f1_s, f2_s = _smooth(env, k)[idx], f1[idx], f2[idx]
    g = style.articulation
    jaw = np.clip(g * env_s * (0.35 + 0.65 * (f1_s - 250.0) / 500.0), 0.0, 1.0)
    round_ = np.clip(g * env_s * np.clip((1400.0 - f2_s) / 600.0, 0.0, 1.0), 0.0, 1.0)
    spread = np.clip(g * env_s * np.clip((f2_s - 1500.0) / 800.0, 0.0, 1.0), 0.0, 1.0)
    press = np.clip(_smooth(burst, k)[idx] * 0.8 + (1.0 - np.clip(env_s * 4, 0, 1)) * 0.2, 0.0, 1.0)
    controls = {"jaw_open": jaw, "lip_round": round_, "lip_spread": spread, "lip_press": press}
    controls.update(upper_face_controls(n_frames, fps, style, rng))
    return Performance(audio=audio, sample_rate=sample_rate, fps=fps, controls={k: v.astype(np.float32) for k, v in controls.items()})
