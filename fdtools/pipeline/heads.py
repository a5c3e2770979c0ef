"""Joint pipelines (torch-free): a top-level pipeline plus ``heads``, each resolving to an ordinary one.

A joint pipeline's top level sets what the heads share (audio encoder, trunk of the model, diffusion,
optimisation, sampling defaults, and a default split); each entry of ``heads`` names a dataset and
overrides only what is per dataset::

    heads:
      biwi: {weight: 1.0, model: {noise_encoder: conv_pool, target: displacement}, train: {window_frames: 75}}
      beat: {dataset: beat, weight: 1.0, model: {noise_encoder: linear}, train: {motion_fps: 30}}

``head_document(doc, name)`` is head ``name`` as a single-dataset pipeline document: the checkpoint
stores it per head, so a head loaded for sampling or evaluation looks like a single-dataset run.
"""

from __future__ import annotations

import copy
from typing import Any

from fdtools.errors import ConfigError

# model options a head may set: its input and output layers and its normalisation
HEAD_MODEL_KEYS = frozenset({"noise_encoder", "noise_kernel_size", "target", "normalize", "std_floor", "output_init"})
# training options a head may set: how its data is windowed and conditioned
HEAD_TRAIN_KEYS = frozenset({"window_frames", "motion_fps", "windows_per_take", "val_max_frames", "unseen_subject", "subject_order"})


def head_names(doc: dict[str, Any]) -> list[str]:
    return list((doc.get("heads") or {}).keys())


def head_weights(doc: dict[str, Any]) -> dict[str, float]:
    """Each head's share of batch items (weights normalised to sum 1; default: equal)."""
    heads = doc.get("heads") or {}
    raw = {name: float((spec or {}).get("weight", 1.0)) for name, spec in heads.items()}
    total = sum(raw.values())
    if not raw or total <= 0:
        raise ConfigError(f"pipeline {doc.get('name', '?')}: heads need positive weights")
    return {name: w / total for name, w in raw.items()}


def head_document(doc: dict[str, Any], name: str) -> dict[str, Any]:
    """Head ``name`` of joint pipeline document ``doc`` as a single-dataset pipeline document."""
    heads = doc.get("heads") or {}
    if name not in heads:
        raise ConfigError(f"pipeline {doc.get('name', '?')}: no head {name!r} (heads: {', '.join(heads) or 'none'})")
    head = heads[name] or {}
    where = f"pipeline {doc.get('name', '?')}, head {name}"
    for section, allowed in (("model", HEAD_MODEL_KEYS), ("train", HEAD_TRAIN_KEYS)):
        shared = sorted(set(head.get(section) or {}) - allowed)
        if shared:
            raise ConfigError(f"{where}: {section}.{', '.join(shared)} is shared by every head; set it at the top level "
                              f"(per head: {', '.join(sorted(allowed))})")
    out = copy.deepcopy({k: v for k, v in doc.items() if k != "heads"})
    out["name"] = f"{doc.get('name', 'joint')}/{name}"
    out["dataset"] = head.get("dataset", name)
    for section in ("split", "synth", "ingest"):
        if head.get(section) is not None:
            out[section] = copy.deepcopy(head[section])
    for section in ("model", "train", "sample"):
        out[section] = {**(doc.get(section) or {}), **copy.deepcopy(head.get(section) or {})}
    if "split" not in out:
        raise ConfigError(f"{where}: no split (set `split` at the top level or in the head)")
    return out
