"""Sampling animation from a trained run: ``load_run``, ``Run.sample``, ``sample_to_store``, streaming.

* :mod:`fdtools.sample.run`: a run directory loaded for inference (:func:`load_run`, :class:`Run`).
* :mod:`fdtools.sample.engine`: the one sampling code path (windowed, batched, encoder once per window).
* :mod:`fdtools.sample.sources`: clips to animate (audio files, folders, store sequences).
* :mod:`fdtools.sample.to_store`: predictions written as an fdtools store (what ``fdtools sample`` does).
* :mod:`fdtools.sample.stream`: live use: feed audio chunks, receive frames.
"""

_EXPORTS = {
    "Run": "run", "load_run": "run", "run_heads": "run",
    "SamplerSettings": "engine", "sample_clip": "engine", "generate": "engine", "frames_for_audio": "engine",
    "ClipSource": "sources", "find_audio_files": "sources", "load_template": "sources",
    "SampleReport": "to_store", "sample_to_store": "to_store", "sample_heads_to_store": "to_store",
    "StreamingSampler": "stream",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):  # torch loads only when sampling is used
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(f"fdtools.sample.{_EXPORTS[name]}"), name)
    raise AttributeError(name)
