"""Byte-compatible synthetic source trees, one writer module per format.

Each registry entry names a function ``write(out, *, subjects, sentences, seconds, vertices, seed)``
returning a summary dict of what was written; its module holds ``DEFAULTS`` (a dict of the default
sizes for those five arguments: a small tree that writes in seconds) and, for released datasets,
``FULL`` (the release's size, ``fdtools synth --full``). Audio and lip motion are correlated and
the upper face moves independently (see :mod:`fdtools.synth.signals`).
"""

from __future__ import annotations

import importlib
from typing import Any, Callable

_WRITERS = {
    "biwi": "fdtools.synth.biwi:write",
    "biwi-processed": "fdtools.synth.biwi:write_processed",
    "vocaset": "fdtools.synth.vocaset:write",
    "multiface": "fdtools.synth.multiface:write",
    "meshseq": "fdtools.synth.meshseq:write",
    "beat": "fdtools.synth.beat:write",
    "maya": "fdtools.synth.maya:write",
    "livelink": "fdtools.synth.livelink:write",
    "facegood": "fdtools.synth.facegood:write",
}


def available_synth_formats() -> list[str]:
    return [n for n, t in _WRITERS.items() if importlib.util.find_spec(t.split(":")[0]) is not None]


def get_synth(name: str) -> tuple[Callable[..., dict], dict[str, Any]]:
    """Return (writer function, its module's DEFAULTS) for format ``name``."""
    if name not in _WRITERS:
        raise KeyError(f"unknown synth format {name!r}; known: {', '.join(_WRITERS)}")
    module_name, func = _WRITERS[name].split(":")
    module = importlib.import_module(module_name)
    return getattr(module, func), dict(getattr(module, "DEFAULTS", {}))


def full_sizes(name: str) -> dict[str, Any] | None:
    """The release's sizes for format ``name`` (its module's ``FULL``), or None for formats without a release."""
    get_synth(name)  # unknown names fail the same way
    module = importlib.import_module(_WRITERS[name].split(":")[0])
    full = getattr(module, "FULL", None)
    return dict(full) if full is not None else None
