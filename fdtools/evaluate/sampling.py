"""Sampling predictions into an animation store through ``fdtools sample``'s code path.

Evaluation always scores a prediction store (the same store format as the ground truth) against the
ground-truth store; the store comes from :func:`fdtools.sample.sample_to_store` (one sequence per
(source, condition, sample k) named ``f"{source}@{condition}#{k}"``, labels {condition, sample,
source}, sampling provenance in ``notes["sampling"]``), or is given with ``--pred``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np


def make_source(name: str, audio: np.ndarray, *, n_frames: int, subject: str, template: np.ndarray | None,
                sentence: str | None, provenance: dict[str, Any]) -> Any:
    """A ClipSource for one ground-truth member (its frame count at the run's fps, its own face)."""
    from fdtools.sample import ClipSource

    return ClipSource(name=name, audio=np.asarray(audio, np.float32), n_frames=int(n_frames), subject=subject, template=template,
                      sentence=sentence, provenance=provenance)


def sample_predictions(run: Any, sources: Iterable[Any], out: Path, *, conditions: Any, num_samples: int, sampler: str | None,
                       steps: int | None, seed: int | None, on_clip: Callable[[], None] | None = None) -> dict[str, Any]:
    """Sample ``sources`` under ``conditions`` into prediction store ``out`` (replacing it); returns the sample report."""
    from fdtools.sample import sample_to_store

    report = sample_to_store(run, sources, Path(out), conditions=conditions, num_samples=num_samples, sampler=sampler, steps=steps,
                             seed=seed, overwrite=True, on_clip=(lambda _source: on_clip()) if on_clip is not None else None)
    return report.as_dict()
