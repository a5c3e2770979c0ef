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
    encode_all: Callable[[list[str]], Iterator[np.ndarray]] | None = None,
) -> str:
    """Encode every sequence of ``ds`` (a Dataset opened with mode "r+") and cache the features.

    Streams one sequence at a time (constant memory). Returns the feature key. ``encode_all``: the
    features of the named sequences, in order, computed elsewhere (worker processes, a Dask cluster;
    see :func:`parallel_encoder`); this process checks and writes them.
    """
    if not getattr(encoder, "cacheable", False):
        raise ConfigError(f"encoder {encoder.spec!r} is fine-tuned end to end (audio.options.freeze = 'none'); there is nothing to cache")
    signature = encoder.signature()
    key = key or feature_key(signature)
    was_training = encoder.training
    encoder.eval()

    names = list(ds.sequences)
    encoded = encode_all(names) if encode_all is not None else (encoder.frozen_features(ds.sequence(name).audio) for name in names)

    def items() -> Iterator[tuple[str, np.ndarray]]:
        for name, feats in zip(names, encoded):
            if feats.shape[0] == 0:
                raise StoreError(f"{ds.name}/{name}: audio too short to encode ({ds.sequence(name).n_samples} samples)")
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


_WORKER_ENCODERS: dict[str, Any] = {}  # one encoder per spec and options in each worker process


def encode_stored_sequence(store_path: str, dataset: str, name: str, spec: str, options: dict[str, Any]) -> np.ndarray:
    """Worker side of ``fdtools features --executor processes|dask``: the frozen features of one stored sequence (CPU)."""
    import torch

    from fdtools.audio.encoders import get_encoder
    from fdtools.store import open_store

    cache_key = json.dumps([spec, options], sort_keys=True, default=str)
    encoder = _WORKER_ENCODERS.get(cache_key)
    if encoder is None:
        torch.set_num_threads(1)  # one process per core
        encoder = _WORKER_ENCODERS[cache_key] = get_encoder(spec, **options).eval()
    audio = open_store(store_path, mode="r")[dataset].sequence(name).audio
    with torch.no_grad():
        return np.asarray(encoder.frozen_features(audio), dtype=np.float32)


def parallel_encoder(store_path: str, dataset: str, spec: str, options: dict[str, Any], *, executor: str, workers: int,
                     scheduler: str | None = None) -> Callable[[list[str]], Iterator[np.ndarray]]:
    """An ``encode_all`` for :func:`compute_features` running on ``workers`` processes or on Dask (results in order)."""
    def arguments(names: list[str]) -> list[tuple]:
        return [(store_path, dataset, name, spec, options) for name in names]

    if executor == "dask":
        from fdtools._dask import dask_map_ordered

        return lambda names: dask_map_ordered(encode_stored_sequence, arguments(names), workers=workers, scheduler=scheduler)

    def in_processes(names: list[str]) -> Iterator[np.ndarray]:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("forkserver")) as pool:
            yield from pool.map(encode_stored_sequence, *zip(*arguments(names)))

    return in_processes
