"""fdtools: speech-driven 3D facial animation — datasets into one zarr store, splits, FaceDiffuser training.

Stable entry points::

    import fdtools
    store = fdtools.open_store("demo/store.zarr")
    ds = store["biwi"]
    seq = ds.sequence("F2_e01")
    seq.frames, seq.audio, seq.template
"""

from fdtools._version import __version__
from fdtools.store import Dataset, Sequence, Store, open_store

__all__ = ["Dataset", "Sequence", "Store", "__version__", "open_store"]
