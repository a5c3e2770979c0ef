"""Source-format readers, one module per released dataset layout, merged into one registry."""

from __future__ import annotations

import importlib

from fdtools.formats.base import DatasetDescription, FormatOption, FormatReader, RegionSet, SourceItem, SourceSequence

# registry name -> "module:Class"; modules are imported only when a format is used.
_READERS = {
    "biwi": "fdtools.formats.biwi:BiwiReader",
    "vocaset": "fdtools.formats.vocaset:VocasetReader",
    "multiface": "fdtools.formats.multiface:MultifaceReader",
    "meshseq": "fdtools.formats.meshseq:MeshSequenceReader",
    "beat": "fdtools.formats.beat:BeatReader",
    "maya": "fdtools.formats.maya:MayaRigReader",
    "livelink": "fdtools.formats.livelink:LiveLinkReader",
    "facegood": "fdtools.formats.facegood:FacegoodReader",
}


def available_formats() -> list[str]:
    """Names of the formats whose reader module is present."""
    names = []
    for name, target in _READERS.items():
        module = target.split(":")[0]
        if importlib.util.find_spec(module) is not None:
            names.append(name)
    return names


def get_reader(name: str) -> type[FormatReader]:
    """Return the reader class registered as ``name``."""
    if name not in _READERS:
        raise KeyError(f"unknown format {name!r}; known: {', '.join(_READERS)}")
    module, cls = _READERS[name].split(":")
    return getattr(importlib.import_module(module), cls)


__all__ = [
    "DatasetDescription",
    "FormatOption",
    "FormatReader",
    "RegionSet",
    "SourceItem",
    "SourceSequence",
    "available_formats",
    "get_reader",
]
