"""fdtools: speech-driven 3D facial animation — datasets into one zarr store, splits, FaceDiffuser training.

Stable entry points::

    import fdtools
    store = fdtools.open_store("demo/store.zarr")
    ds = store["biwi"]
    seq = ds.sequence("F2_e01")
    seq.frames, seq.audio, seq.template

    run = fdtools.load_run("demo/runs/biwi-demo")       # a training run folder
    frames = run.sample(audio_16k, subject="F2")      # (K, T, C) animation
"""

from fdtools._version import __version__
from fdtools.store import Dataset, Sequence, Store, open_store

__all__ = ["Dataset", "Sequence", "Store", "__version__", "load_run", "open_store"]


def __getattr__(name: str):  # sampling pulls in torch: load it only when asked for
    if name == "load_run":
        from fdtools.sample.run import load_run

        return load_run
    raise AttributeError(name)
