"""The unified fdtools store (zarr v3, format v1): reading, writing, validating, packing."""

from fdtools.store.layout import FORMAT_VERSION
from fdtools.store.reader import Dataset, FeatureSet, Sequence, Store, open_store
from fdtools.store.writer import DatasetWriter

__all__ = ["FORMAT_VERSION", "Dataset", "DatasetWriter", "FeatureSet", "Sequence", "Store", "open_store"]
