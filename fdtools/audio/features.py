"""Caching frozen speech-encoder features in the store (``fdtools features``).

For an encoder whose raw-audio front end is frozen (``logmel``; ``hubert``/``wav2vec2`` with
``freeze="all"``, whose front end is the whole backbone, or ``freeze="paper"``, whose front end is the
CNN feature encoder), the front-end output of every sequence is computed once and written with
``Dataset.write_features`` under ``features/<key>``. The key is derived from the encoder spec, and the
feature set's attributes carry the encoder *signature* (spec, dimensions, a hash of local weights), so
training and sampling reuse a cache only when it was made by the same encoder.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from fdtools.errors import ConfigError, StoreError


def feature_key(signature: dict[str, Any]) -> str:
    """A readable, collision-safe key: ``<encoder>-<8 hex of the signature>``."""
    spec = str(signature.get("encoder", "encoder"))
    family, _, source = spec.partition(":")
    readable = family + ("-" + source.rstrip("/").split("/")[-1] if source else "")
    readable = re.sub(r"[^A-Za-z0-9_.-]+", "_", readable).strip("_.-")[:48]
    digest = hashlib.sha256(json.dumps(signature, sort_keys=True).encode()).hexdigest()[:8]
    return f"{readable}-{digest}"


def find_cached_features(ds: Any, signature: dict[str, Any]) -> str | None:
    """The key of a cache in ``ds`` made by an encoder with this signature, or None."""
    for key in ds.feature_keys:
        attrs = ds.features(key).attrs
        if attrs.get("signature") == signature and int(attrs.get("n_sequences", -1)) == len(ds.sequences):
            return key
    return None


def compute_features(
    ds: Any,
    encoder: Any,
    *,
    key: str | None = None,
    on_sequence: Callable[[str], None] | None = None,
) -> str:
    """Encode every sequence of ``ds`` (a Dataset opened with mode "r+") and cache the features.

    Streams one sequence at a time (constant memory). Returns the feature key.
    """
    if not getattr(encoder, "cacheable", False):
        raise ConfigError(f"encoder {encoder.spec!r} is fine-tuned end to end (audio.options.freeze = 'none'); there is nothing to cache")
    signature = encoder.signature()
    key = key or feature_key(signature)
    was_training = encoder.training
    encoder.eval()

    def items() -> Iterator[tuple[str, np.ndarray]]:
        for name in ds.sequences:
            seq = ds.sequence(name)
            feats = encoder.frozen_features(seq.audio)
            if feats.shape[0] == 0:
                raise StoreError(f"{ds.name}/{name}: audio too short to encode ({seq.n_samples} samples)")
            if not np.isfinite(feats).all():
                raise StoreError(f"{ds.name}/{name}: encoder {encoder.spec!r} produced NaN/Inf features")
            if on_sequence is not None:
                on_sequence(name)
            yield name, feats

    try:
        ds.write_features(key, items(), attrs={"encoder": encoder.spec, "signature": signature, "rate_hz": encoder.rate_hz,
                                               "dataset_fingerprint": ds.fingerprint})
    finally:
        encoder.train(was_training)
    return key


def ensure_features(store_path: str, dataset: str, encoder: Any, *, compute_missing: bool = True,
                    on_sequence: Callable[[str], None] | None = None) -> str:
    """The key of a valid cache for ``encoder`` in ``store_path/dataset``, computing it when missing."""
    from fdtools.store import open_store

    store = open_store(store_path, mode="r")
    key = find_cached_features(store[dataset], encoder.signature())
    if key is not None:
        return key
    if not compute_missing:
        raise StoreError(f"{store_path}/{dataset}: no cached features for encoder {encoder.spec!r}; run `fdtools features {store_path} --encoder {encoder.spec}`")
    if getattr(store, "is_zip", False) or getattr(store, "is_remote", False):
        raise StoreError(f"{store_path}: a {'zipped' if store.is_zip else 'remote'} store is read-only; "
                         "cache features before packing or publishing (fdtools features), or set audio.cache=false")
    store.close()
    writable = open_store(store_path, mode="r+")
    return compute_features(writable[dataset], encoder, on_sequence=on_sequence)
