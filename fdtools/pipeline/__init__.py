"""Pipelines: declarative training recipes (``pipelines/*.yaml``) resolved to dataclasses.

A pipeline names the dataset and how it is ingested and split, the audio encoder, the model,
the diffusion schedule, training and sampling. Files are read with a bounded ``yaml`` SafeLoader (:mod:`fdtools.untrusted.documents`), validated
against ``schemas/pipeline-v1.schema.json``, then command-line overrides such as
``model.gru_dim=128 train.epochs=3 audio.encoder=hubert:/models/hubert`` are applied (values are
parsed as YAML scalars, so ``null``, ``true``, ``1e-4`` and ``[1, 2]`` work) and the result is checked
again. ``load_pipeline`` returns a :class:`Pipeline`; ``Pipeline.to_dict()`` is what checkpoints keep.
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any


from fdtools._resources import PIPELINE_DIR, validate_against
from fdtools.errors import ConfigError, FormatError, SourceNotFoundError
from fdtools.pipeline.choices import require_choice
from fdtools.untrusted.documents import parse_yaml
from fdtools.metrics.rig import DEFAULT_RIG_FDD, RIG_FDD_FORMULAS
from fdtools.model.config import ModelConfig
from fdtools.pipeline.train_config import TrainConfig

SCHEMA = "pipeline-v1"
_FLOAT_RE = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+")
SAMPLERS = ("ddpm", "ddim", "dpmpp")
SAMPLE_CHECKPOINTS = ("best", "last")
FRAME_COUNTS = ("duration", "reference")
CONDITION_NOISE = ("shared", "per_condition")


@dataclass
class SplitSpec:
    """Which stored split scheme to use and which of its splits train / validate / test."""

    scheme: str
    train: str = "train"
    val: str | None = "val"
    test: str | None = "test"
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class AudioSpec:
    """The speech encoder: ``logmel`` | ``hubert[:src]`` | ``wav2vec2[:src]`` and its options."""

    encoder: str = "logmel"
    options: dict[str, Any] = field(default_factory=dict)
    # use (and create when missing) a feature cache in the store for frozen front ends
    cache: bool = True


@dataclass
class SampleConfig:
    """Sampling defaults (the sampler and ``fdtools sample`` may override them)."""

    # DDIM 20 steps by measurement (benchmarks/bench_sampler_quality.py); the paper pipelines set the
    # reference's ancestral DDPM over every step (steps: null)
    scheduler: str = "ddim"
    steps: int | None = 20  # None = every training step
    eta: float = 0.0  # DDIM only
    seed: int = 0
    # the run checkpoint sampling reads: "best" (lowest validation loss; fdtools default) or "last"
    # (reference: the last epoch's weights)
    checkpoint: str = "best"
    # motion frames generated for N audio samples: "duration" = int(N / 16000 * fps) (fdtools default);
    # "reference" = that minus 1, as the reference predict.py
    frame_count: str = "duration"
    # "fp32", "bf16" (autocast of the model's matrix products while sampling) or "auto" (bf16 only where
    # a cached micro-benchmark of this machine measures it faster: fdtools.sample.precision)
    precision: str = "fp32"
    window_seconds: float = 30.0  # audio per denoising window of long clips (results do not depend on it)
    context_seconds: float = 2.0  # audio context encoded either side of a window
    # noise of sample k when a clip is sampled under several conditions: "shared" = seed + k for every
    # condition, so conditions differ only by their conditioning (fdtools default); "per_condition" =
    # fresh noise for every condition, as the reference's test loop (Test-B Diversity then includes noise)
    condition_noise: str = "shared"

    def __post_init__(self) -> None:
        if self.precision not in ("fp32", "bf16", "auto"):
            raise ConfigError(f"sample.precision must be fp32, bf16 or auto, got {self.precision!r}")
        require_choice("sample.checkpoint", self.checkpoint, SAMPLE_CHECKPOINTS)
        require_choice("sample.frame_count", self.frame_count, FRAME_COUNTS)
        require_choice("sample.scheduler", self.scheduler, SAMPLERS)
        if self.steps is not None and self.steps < 1:
            raise ConfigError(f"sample.steps must be >= 1 or null, got {self.steps}")
        require_choice("sample.condition_noise", self.condition_noise, CONDITION_NOISE)


@dataclass
class EvaluateConfig:
    """Evaluation choices that change a metric's value."""

    # rig FDD's upper-face activity (fdtools.metrics.rig): "channel_mean" (fdtools default) or "summed"
    # (the reference's compute_objective_metrics_blendshape.py)
    rig_fdd: str = DEFAULT_RIG_FDD

    def __post_init__(self) -> None:
        require_choice("evaluate.rig_fdd", self.rig_fdd, RIG_FDD_FORMULAS)


@dataclass
class Pipeline:
    """A resolved pipeline."""

    name: str
    dataset: str | None
    split: SplitSpec
    audio: AudioSpec
    model: ModelConfig
    diffusion: dict[str, Any]
    train: TrainConfig
    sample: SampleConfig
    description: str = ""
    ingest: dict[str, Any] = field(default_factory=dict)
    synth: dict[str, Any] | None = None
    source: str | None = None  # the file it was loaded from
    # joint training: head name -> {dataset, weight, split, synth, ingest, model, train, sample}
    heads: dict[str, dict[str, Any]] | None = None
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)

    def to_dict(self) -> dict[str, Any]:
        doc = asdict(self)
        doc["version"] = 1
        if doc.get("heads") is None:  # single-dataset documents keep their shape (and config hash)
            doc.pop("heads", None)
        return doc

    @property
    def is_joint(self) -> bool:
        return bool(self.heads)

    def head_pipeline(self, name: str) -> "Pipeline":
        """Head ``name`` of a joint pipeline as an ordinary single-dataset pipeline (see :mod:`fdtools.train.joint`)."""
        from fdtools.pipeline.heads import head_document

        if not self.heads or name not in self.heads:
            raise ConfigError(f"pipeline {self.name}: no head {name!r} (heads: {', '.join(self.heads or {}) or 'none'})")
        return Pipeline.from_dict(head_document(self.to_dict(), name))

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> "Pipeline":
        doc = {k: v for k, v in doc.items() if k != "version"}
        try:
            return cls(
                name=doc["name"],
                dataset=doc.get("dataset"),
                description=doc.get("description", ""),
                ingest=dict(doc.get("ingest") or {}),
                synth=doc.get("synth"),
                split=SplitSpec(**doc["split"]),
                audio=AudioSpec(**(doc.get("audio") or {})),
                model=ModelConfig.from_dict(dict(doc.get("model") or {})),
                diffusion=_diffusion_config(doc.get("diffusion") or {}),
                train=TrainConfig.from_dict(dict(doc.get("train") or {})),
                sample=SampleConfig(**(doc.get("sample") or {})),
                evaluate=EvaluateConfig(**(doc.get("evaluate") or {})),
                source=doc.get("source"),
                heads={str(k): dict(v or {}) for k, v in doc["heads"].items()} if doc.get("heads") else None,
            )
        except TypeError as err:
            raise ConfigError(f"pipeline {doc.get('name', '?')}: {err}") from err


def _diffusion_config(doc: dict[str, Any]) -> dict[str, Any]:
    defaults = {"num_train_timesteps": 1000, "beta_schedule": "cosine", "prediction_type": "sample", "variance_type": "fixed_small",
                "beta_start": None, "beta_end": None, "clip_sample": None}
    unknown = sorted(set(doc) - set(defaults))
    if unknown:
        raise ConfigError(f"unknown diffusion option(s): {', '.join(unknown)}")
    return {**defaults, **doc}


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"model.gru_dim=128"`` -> (["model", "gru_dim"], 128)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"override {text!r}: expected section.key=value")
    try:
        value = parse_yaml(raw, f"override {text!r}") if raw.strip() else None
    except FormatError as err:
        raise ConfigError(f"override {text!r}: value is not valid ({err.problem})") from None
    # "hubert: /dir" reads as a mapping in YAML; only an explicit {...} is meant as one
    if isinstance(value, dict) and not raw.strip().startswith("{"):
        value = raw
    # YAML 1.1 reads off/on/yes/no as booleans; on the command line they are words (train.amp=off)
    if isinstance(value, bool) and raw.strip().lower() not in ("true", "false"):
        value = raw.strip()
    # YAML 1.1 reads "1e-4" as a string; numbers written that way are meant as numbers
    if isinstance(value, str) and _FLOAT_RE.fullmatch(value.strip()):
        value = float(value)
    return key.strip().split("."), value


def apply_overrides(doc: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """A copy of ``doc`` with each ``a.b.c=value`` override set (sections are created as needed)."""
    doc = copy.deepcopy(doc)
    for text in overrides:
        path, value = parse_override(text)
        node = doc
        for part in path[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            if not isinstance(child, dict):
                raise ConfigError(f"override {text!r}: {part!r} is not a section")
            node = child
        node[path[-1]] = value
    return doc


def resolve_pipeline_path(name_or_path: str | Path) -> Path:
    """A file path, or the name of a bundled pipeline (``biwi``, ``beat-demo``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    bundled = PIPELINE_DIR / f"{name_or_path}.yaml"
    if bundled.is_file():
        return bundled
    known = ", ".join(sorted(p.stem for p in PIPELINE_DIR.glob("*.yaml")))
    raise SourceNotFoundError(f"{name_or_path}: pipeline file not found (bundled pipelines: {known})")


def load_pipeline_document(path: str | Path) -> dict[str, Any]:
    path = resolve_pipeline_path(path)
    try:
        doc = parse_yaml(path.read_text(), path)
    except FormatError as err:
        raise ConfigError(str(err)) from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: unreadable ({err})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: a pipeline must be a mapping, got {type(doc).__name__}")
    return doc


def validate_document(doc: dict[str, Any], where: str) -> None:
    """Schema check of a pipeline document; every number must also be finite (the schema's ranges
    cannot catch NaN: it compares false with every bound)."""
    problems = [f"{key}: {value!r} is not a finite number" for key, value in _non_finite(doc)]
    problems += validate_against(SCHEMA, doc)
    if problems:
        raise ConfigError(f"{where}: " + "; ".join(problems))


def _non_finite(node: Any, path: str = "") -> list[tuple[str, float]]:
    if isinstance(node, float) and not math.isfinite(node):
        return [(path or "<root>", node)]
    if isinstance(node, dict):
        return [hit for key, value in node.items() for hit in _non_finite(value, f"{path}.{key}" if path else str(key))]
    if isinstance(node, list):
        return [hit for i, value in enumerate(node) for hit in _non_finite(value, f"{path}[{i}]")]
    return []


def load_pipeline(path: str | Path, overrides: list[str] | None = None) -> Pipeline:
    """Read, validate, override and resolve a pipeline file (or a bundled pipeline name)."""
    resolved = resolve_pipeline_path(path)
    doc = load_pipeline_document(resolved)
    validate_document(doc, str(resolved))
    if overrides:
        doc = apply_overrides(doc, overrides)
        validate_document(doc, f"{resolved} (after overrides)")
    doc["source"] = str(resolved)
    return Pipeline.from_dict(doc)


def pipeline_from_dict(doc: dict[str, Any]) -> Pipeline:
    """Rebuild a pipeline saved in a checkpoint (validated again)."""
    doc = dict(doc)
    validate_document({k: v for k, v in doc.items() if k != "source"}, doc.get("name", "pipeline"))
    return Pipeline.from_dict(doc)


def bundled_pipelines() -> list[str]:
    return sorted(p.stem for p in PIPELINE_DIR.glob("*.yaml"))


__all__ = ["AudioSpec", "EvaluateConfig", "Pipeline", "SampleConfig", "SplitSpec", "apply_overrides", "bundled_pipelines", "load_pipeline", "parse_override", "pipeline_from_dict"]
