"""What a sampling job will cost, said before it starts: work, output size, memory and time.

The work is counted exactly: for every clip, its motion frames x (conditions x samples) x denoising
steps ("frame-steps"). The output size is the frames and the 16 kHz audio each sequence stores. The
working memory is the model's parameters plus the results one batch holds (capped by the sampler's
memory budget; longer clips stream window by window). The time is *measured* when the job is large
enough to matter (:data:`CALIBRATE_ABOVE` frame-steps): one second of the first clip is denoised
with one and with two steps, and the difference gives the seconds per frame-step, taken as linear in
the batch (an upper bound where a GPU batches for free). A job over :data:`CONFIRM_SECONDS` or
:data:`CONFIRM_BYTES` runs only when confirmed (``fdtools sample --yes``).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fdtools.errors import ConfigError

if TYPE_CHECKING:
    from fdtools.sample.run import Run

CALIBRATE_ABOVE = 2_000_000  # frame-steps: below this a job takes seconds on any machine the model fits
CONFIRM_SECONDS = 30 * 60
CONFIRM_BYTES = 8 << 30
SAMPLE_RATE = 16_000


@dataclass
class SamplingEstimate:
    clips: int
    audio_seconds: float
    sequences: int
    frames: int  # motion frames written, all sequences
    steps: int  # denoising steps per sample
    frame_steps: int  # the work: frames x steps summed over every sample
    output_bytes: int
    memory_bytes: int
    seconds: float | None = None  # measured estimate; None when the job is too small to time
    seconds_per_frame_step: float | None = None

    def describe(self) -> str:
        parts = [f"{self.clips} clip(s), {self.audio_seconds:.1f} s of audio -> {self.sequences} sequence(s), "
                 f"{self.frames} frames x {self.steps} steps", f"output about {_size(self.output_bytes)}",
                 f"working memory about {_size(self.memory_bytes)}"]
        parts.append(f"about {_duration(self.seconds)} (measured on this machine)" if self.seconds is not None else "a few seconds")
        return "sampling " + "; ".join(parts)

    def needs_confirmation(self) -> str | None:
        """Why this job should not start unconfirmed, or None."""
        if self.seconds is not None and self.seconds > CONFIRM_SECONDS:
            return f"it would take about {_duration(self.seconds)}"
        if self.output_bytes > CONFIRM_BYTES:
            return f"it would write about {_size(self.output_bytes)}"
        return None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def audio_seconds_of(path: Path) -> float:
    """A file's duration from its header (soundfile), else by decoding it."""
    try:
        import soundfile

        info = soundfile.info(str(path))
        return info.frames / info.samplerate
    except Exception:  # formats libsndfile lacks: decode (the sampler decodes them anyway)
        from fdtools.sample.sources import read_audio_file

        audio, _ = read_audio_file(path)
        return audio.size / SAMPLE_RATE


def estimate_sampling(runs: list["Run"], files: list[Path], *, conditions: str | list[str] | None, num_samples: int,
                      sampler: str | None = None, steps: int | None = None, eta: float | None = None, seed: int | None = None,
                      window_seconds: float | None = None, memory_budget: int | None = None, calibrate: bool = True) -> SamplingEstimate:
    """The cost of sampling every file with every run (see the module docstring)."""
    from fdtools.sample.engine import SamplerSettings, frames_for_audio
    from fdtools.sample.to_store import MEMORY_BUDGET_BYTES

    budget = memory_budget or MEMORY_BUDGET_BYTES
    durations = [audio_seconds_of(f) for f in files]
    sequences = frames = frame_steps = output = 0
    memory = 0
    step_counts = []
    for run in runs:
        settings = SamplerSettings.resolve(run, sampler, steps, eta, seed)
        n_steps = settings.steps or int(run.checkpoint["scheduler"]["num_train_timesteps"])
        step_counts.append(n_steps)
        n_conditions = len(run.train_subjects) if conditions == "all" else (len(conditions) if isinstance(conditions, list) else 1)
        batch = n_conditions * num_samples
        params = sum(p.numel() * p.element_size() for p in run.model.parameters())
        for seconds in durations:
            n = frames_for_audio(max(1, int(seconds * SAMPLE_RATE)), run.fps, run.sample_defaults.get("frame_count", "duration"))
            sequences += batch
            frames += batch * n
            frame_steps += batch * n * n_steps
            output += batch * (n * run.n_channels * 4 + int(seconds * SAMPLE_RATE) * 4)
            memory = max(memory, params + min(batch * n * run.n_channels * 4, budget))  # longer clips stream
    estimate = SamplingEstimate(clips=len(files), audio_seconds=float(sum(durations)), sequences=sequences, frames=frames,
                                steps=max(step_counts) if step_counts else 0, frame_steps=frame_steps, output_bytes=output, memory_bytes=memory)
    if calibrate and frame_steps > CALIBRATE_ABOVE and files:
        rate = _seconds_per_frame_step(runs[0], files[0], sampler, eta, seed)
        estimate.seconds_per_frame_step = rate
        estimate.seconds = rate * frame_steps
    return estimate


def _seconds_per_frame_step(run: "Run", path: Path, sampler: str | None, eta: float | None, seed: int | None) -> float:
    """One second of the clip denoised with one and with two steps: the difference is one step's cost."""
    from fdtools.sample.engine import sample_clip
    from fdtools.sample.sources import read_audio_file

    audio, _ = read_audio_file(path)
    audio = audio[: 2 * SAMPLE_RATE]
    n_frames = max(1, int(audio.size / SAMPLE_RATE * run.fps))
    timings = []
    for n_steps in (1, 2, 1, 2):  # twice each: the first call also warms up the model
        started = time.perf_counter()
        sample_clip(run, audio, subjects=[None], n_frames=n_frames, sampler=sampler, steps=n_steps, eta=eta, seed=seed)
        timings.append(time.perf_counter() - started)
    one, two = min(timings[0], timings[2]), min(timings[1], timings[3])
    per_step = two - one if two > one else two / 2  # timer noise on a tiny model: half of a two-step run
    return per_step / n_frames


def confirm_or_refuse(estimate: SamplingEstimate, yes: bool) -> None:
    """Refuse a job that needs confirmation when ``--yes`` was not given."""
    reason = estimate.needs_confirmation()
    if reason and not yes:
        raise ConfigError(f"{reason} ({estimate.describe()}); pass --yes to start it, or sample fewer clips, samples or steps")


def _size(n: int) -> str:
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} B"


def _duration(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "unknown"
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = seconds / 60
    if minutes < 90:
        return f"{minutes:.0f} min"
    return f"{int(minutes // 60)} h {int(minutes % 60):02d} min"
