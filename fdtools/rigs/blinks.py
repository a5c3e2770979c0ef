"""A living upper face: procedural blinks and small eye darts for ARKit channels the model leaves still.

Speech-driven models (FACEGOOD's included: its own ARKit table marks every eye and brow output
Invalid) leave the eyes open and fixed. :class:`UpperFace` writes blinks into ``eyeBlinkLeft`` /
``eyeBlinkRight`` and gaze darts into ``eyeLook{Up,Down,In,Out}{Left,Right}``, only into channels
the model holds still in that sequence (peak-to-peak below :data:`STILL_RANGE`), so a model that
does move the eyes is never overridden. A blink channel becomes ``max(model, blink)``, a gaze
channel ``clip(model + dart, 0, 1)``.

Statistics (:class:`UpperFaceStatistics`; figures from the literature are cited, the rest are
settings, named as such):

* rate: 26 blinks/min, the mean during conversation in Bentivoglio et al., "Analysis of blink rate
  patterns in normal subjects", Movement Disorders 12(6):1028-1034, 1997 (17/min at rest, 4.5/min
  while reading; conversation *raises* the rate). Inter-blink intervals are a refractory minimum
  plus a gamma variate (shape 2, a setting), so the mean is the cited rate and blinks are irregular
  but rarely back to back.
* duration: 100-400 ms per blink, the range in the BioNumbers database (Harvard's database of
  useful biological numbers; Milo et al., Nucleic Acids Research 38:D750-D753, 2010): log-normal
  around 200 ms (a setting), limited to that range.
* closing faster than opening: "in all subjects, closing was performed 40-47 % faster than opening"
  (Sforza et al., "Spontaneous blinking in healthy persons: an optoelectronic study of eyelid
  motion", Ophthalmic and Physiological Optics 28(4):345-353, 2008). The same lid travel at 1.435
  times the speed takes 1 / 1.435 of the time, so closing is 41 % of a blink.
* double blinks: 8 % of blinks are followed by a second one 50-200 ms after it ends (a setting).
* eye darts: small saccades between fixations while talking, as in the statistical eye model of Lee,
  Badler & Badler, "Eyes Alive", ACM Transactions on Graphics 21(3):637-644, 2002. A dart lasts as
  the saccadic main sequence has it, growing linearly with amplitude (Bahill, Clark & Stark, "The
  main sequence, a tool for studying human eye movements", Mathematical Biosciences 24:191-204,
  1975): 25 ms + 2.4 ms per degree here, with 1.0 of an ``eyeLook`` weight taken as 30 degrees;
  fixations last 0.3 s plus an exponential variate of mean 1.2 s and land around the centre
  (standard deviation 0.08 weight per axis). These numbers are settings.

Everything is seeded: the same seed and sequence name give the same blinks, whatever else runs.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from fdtools.errors import ConfigError
from fdtools.rigs.arkit import canonicalize_names

BLINK_CHANNELS = ("eyeBlinkLeft", "eyeBlinkRight")
GAZE_CHANNELS = tuple(f"eyeLook{d}{s}" for s in ("Left", "Right") for d in ("Up", "Down", "In", "Out"))
STILL_RANGE = 0.05  # a channel whose values span less than this in a sequence is one the model leaves still


@dataclass(frozen=True)
class UpperFaceStatistics:
    """The blink and dart statistics (see the module docstring for sources and settings)."""

    blinks_per_minute: float = 26.0
    min_interval_s: float = 0.6
    interval_shape: float = 2.0
    duration_median_s: float = 0.2
    duration_sigma: float = 0.3
    duration_range_s: tuple[float, float] = (0.1, 0.4)
    closing_fraction: float = 1 / (1 + 1.435)  # Sforza et al. 2008: closing 40-47 % faster than opening
    double_blink_probability: float = 0.08
    double_gap_s: tuple[float, float] = (0.05, 0.2)
    fixation_min_s: float = 0.3
    fixation_mean_s: float = 1.2
    gaze_sd: float = 0.08
    gaze_max: float = 0.3
    degrees_per_weight: float = 30.0

    def __post_init__(self) -> None:
        checks = {"blinks_per_minute": 0 < self.blinks_per_minute <= 120, "min_interval_s": 0 <= self.min_interval_s < 60 / self.blinks_per_minute,
                  "closing_fraction": 0 < self.closing_fraction < 1, "double_blink_probability": 0 <= self.double_blink_probability < 1,
                  "duration_range_s": 0 < self.duration_range_s[0] <= self.duration_range_s[1] <= 2}
        bad = [k for k, ok in checks.items() if not (ok and np.isfinite(np.asarray(getattr(self, k), float)).all())]
        if bad:
            raise ConfigError(f"upper-face statistics out of range: {', '.join(bad)}")


@dataclass(frozen=True)
class Blink:
    start_s: float
    closing_s: float
    opening_s: float
    second_of_double: bool = False

    @property
    def duration_s(self) -> float:
        return self.closing_s + self.opening_s


@dataclass
class UpperFaceTrack:
    """Blink and gaze curves for one sequence, frame by frame (values in [0, 1])."""

    blinks: list[Blink]
    blink: np.ndarray  # (T,)
    gaze: dict[str, np.ndarray]  # GAZE_CHANNELS -> (T,)
    darts: int


def blink_events(duration_s: float, rng: np.random.Generator, stats: UpperFaceStatistics) -> list[Blink]:
    """Blinks over ``duration_s`` seconds: start times, closing and opening times, double blinks marked."""
    episode_rate = stats.blinks_per_minute / 60.0 / (1.0 + stats.double_blink_probability)  # a double is two blinks
    mean_gap = 1.0 / episode_rate
    scale = (mean_gap - stats.min_interval_s) / stats.interval_shape
    lo, hi = stats.duration_range_s
    events: list[Blink] = []
    t = stats.min_interval_s + rng.gamma(stats.interval_shape, scale) * rng.uniform()  # the clip starts mid-interval
    while t < duration_s:
        burst = 2 if rng.uniform() < stats.double_blink_probability else 1
        start = t
        for k in range(burst):
            length = float(np.clip(stats.duration_median_s * np.exp(stats.duration_sigma * rng.standard_normal()), lo, hi))
            closing = length * stats.closing_fraction
            events.append(Blink(start, closing, length - closing, second_of_double=k == 1))
            end = start + length
            start = end + rng.uniform(*stats.double_gap_s)
        # the next blink never starts before this one (a double: its second) has opened again
        t = max(t + stats.min_interval_s + rng.gamma(stats.interval_shape, scale), end + stats.double_gap_s[1])
    return [e for e in events if e.start_s < duration_s]


def blink_curve(events: list[Blink], n_frames: int, fps: float) -> np.ndarray:
    """Lid closure per frame: a cosine ease down and up per blink, each blink reaching 1 on a frame."""
    times = np.arange(n_frames) / fps
    curve = np.zeros(n_frames)
    for e in events:
        first, last = int(np.floor(e.start_s * fps)), int(np.ceil((e.start_s + e.duration_s) * fps)) + 1
        t = times[max(first, 0):min(last, n_frames)]
        if not t.size:
            continue
        u = t - e.start_s
        closing = 0.5 - 0.5 * np.cos(np.pi * np.clip(u / e.closing_s, 0, 1))
        opening = 0.5 + 0.5 * np.cos(np.pi * np.clip((u - e.closing_s) / e.opening_s, 0, 1))
        shape = np.where(u <= e.closing_s, closing, opening) * ((u >= 0) & (u <= e.duration_s))
        if shape.max() > 0:  # frames sample the blink coarsely: the frame nearest full closure is closed
            shape = shape / shape.max()
        window = curve[max(first, 0):min(last, n_frames)]
        np.maximum(window, shape, out=window)
    return curve


def gaze_curves(n_frames: int, fps: float, rng: np.random.Generator, stats: UpperFaceStatistics) -> tuple[dict[str, np.ndarray], int]:
    """Fixations joined by quick darts: per-frame ``eyeLook*`` weights for both eyes (they move together)."""
    duration = n_frames / fps
    times = np.arange(n_frames) / fps
    horizontal, vertical = np.zeros(n_frames), np.zeros(n_frames)  # + = the character's right / up
    position = np.zeros(2)
    t = stats.fixation_min_s + rng.exponential(stats.fixation_mean_s) * rng.uniform()
    moves = []  # (start s, move s, from, to)
    while t < duration:
        target = np.clip(rng.normal(0.0, stats.gaze_sd, 2), -stats.gaze_max, stats.gaze_max)
        amplitude_deg = float(np.hypot(*(target - position))) * stats.degrees_per_weight
        move = 0.025 + 0.0024 * amplitude_deg
        moves.append((t, move, position, target))
        position = target
        t += move + stats.fixation_min_s + rng.exponential(stats.fixation_mean_s)
    starts = np.searchsorted(times, [m[0] for m in moves] + [duration + 1.0])
    for (t0, move, a, b), first, end in zip(moves, starts[:-1], starts[1:]):
        u = np.clip((times[first:end] - t0) / move, 0.0, 1.0)
        horizontal[first:end] = a[0] + (b[0] - a[0]) * u
        vertical[first:end] = a[1] + (b[1] - a[1]) * u
    darts = len(moves)
    right, left = np.maximum(horizontal, 0), np.maximum(-horizontal, 0)
    up, down = np.maximum(vertical, 0), np.maximum(-vertical, 0)
    gaze = {"eyeLookUpLeft": up, "eyeLookUpRight": up, "eyeLookDownLeft": down, "eyeLookDownRight": down,
            # looking to the character's right: the right eye turns out, the left eye in (toward the nose)
            "eyeLookOutRight": right, "eyeLookInLeft": right, "eyeLookOutLeft": left, "eyeLookInRight": left}
    return gaze, darts


def upper_face_track(n_frames: int, fps: float, seed: int | np.random.SeedSequence, stats: UpperFaceStatistics | None = None,
                     *, darts: bool = True) -> UpperFaceTrack:
    """Blinks and (with ``darts``) gaze darts for ``n_frames`` frames at ``fps``, from ``seed``."""
    stats = stats or UpperFaceStatistics()
    if not (np.isfinite(fps) and fps > 0):
        raise ConfigError(f"blinks: fps must be a positive number, got {fps}")
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    blink_rng, gaze_rng = (np.random.default_rng(s) for s in root.spawn(2))
    events = blink_events(n_frames / fps, blink_rng, stats)
    gaze, n_darts = gaze_curves(n_frames, fps, gaze_rng, stats) if darts else ({}, 0)
    return UpperFaceTrack(events, blink_curve(events, n_frames, fps), gaze, n_darts)


def sequence_seed(seed: int, name: str) -> np.random.SeedSequence:
    """One stream per (seed, sequence name): clips differ, a rerun repeats."""
    return np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(name.encode("utf-8"))])


@dataclass
class UpperFace:
    """Adds blinks and darts to the ARKit eye channels of ``channel_names`` a model leaves still.

    ``apply(name, frames, start, total)`` takes rows ``start .. start + len(frames)`` of a sequence of
    ``total`` frames (whole sequences by default; streamed windows judge stillness on the first one).
    ``report`` collects, per sequence, the blinks and darts written and the channels left to the model.
    """

    channel_names: list[str]
    fps: float
    seed: int = 0
    stats: UpperFaceStatistics = field(default_factory=UpperFaceStatistics)
    report: dict[str, dict[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        canonical, _ = canonicalize_names(list(self.channel_names), rotations=True)
        self.columns = {c: i for i, c in enumerate(canonical) if c in BLINK_CHANNELS + GAZE_CHANNELS}
        self._tracks: dict[str, tuple[UpperFaceTrack, list[str]]] = {}

    @classmethod
    def for_channels(cls, channel_names: list[str] | None, fps: float, seed: int, where: str) -> "UpperFace":
        """An UpperFace for ARKit-named channels; ConfigError naming ``where`` otherwise."""
        names = list(channel_names or [])
        _, unknown = canonicalize_names(names, rotations=True)
        if not names or unknown:
            raise ConfigError(f"{where}: --blinks needs ARKit channel names; these are not: {', '.join(unknown[:6]) or 'no channels'}")
        face = cls(names, fps, seed)
        if not any(c in face.columns for c in BLINK_CHANNELS):
            raise ConfigError(f"{where}: --blinks needs eyeBlinkLeft/eyeBlinkRight channels; there are none")
        return face

    def settings(self) -> dict[str, Any]:
        return {"seed": self.seed, "still_range": STILL_RANGE, **asdict(self.stats)}

    def apply(self, name: str, frames: np.ndarray, start: int = 0, total: int | None = None) -> np.ndarray:
        total = start + len(frames) if total is None else total
        if name not in self._tracks:
            still = [c for c, i in self.columns.items() if np.ptp(frames[:, i]) < STILL_RANGE] if len(frames) else list(self.columns)
            track = upper_face_track(total, self.fps, sequence_seed(self.seed, name), self.stats,
                                     darts=any(c in still for c in GAZE_CHANNELS))
            self._tracks[name] = (track, still)
            self.report[name] = {"blinks": len(track.blinks) if any(c in still for c in BLINK_CHANNELS) else 0,
                                 "double_blinks": sum(b.second_of_double for b in track.blinks), "darts": track.darts,
                                 "written": still, "left_to_model": [c for c in self.columns if c not in still]}
        track, still = self._tracks[name]
        out = np.array(frames, np.float32, copy=True)
        rows = slice(start, start + len(frames))
        for channel in still:
            i = self.columns[channel]
            if channel in BLINK_CHANNELS:
                out[:, i] = np.maximum(out[:, i], track.blink[rows])
            else:
                out[:, i] = np.clip(out[:, i] + track.gaze[channel][rows], 0.0, 1.0)
        return out
