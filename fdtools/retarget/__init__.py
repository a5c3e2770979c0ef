"""Retargeting: built-in name sets, name matching, the retarget map file, and applying a map to a store.

* :mod:`.namesets` - ARKit-52, ARKit-52 + rotations, Live Link Face 61, BEAT-51, MediaPipe-52, VRM 1.0.
* :mod:`.matching` - spelling-independent canonical keys and exact / canonical / fuzzy matching.
* :mod:`.mapfile` - the map format (``schemas/retarget-map-v2.schema.json``; v1 maps read as they are), checking, bundled maps.
* :mod:`.facegood_table` - the bundled ``facegood116-to-arkit52`` map, generated from FACEGOOD's xlsx table.
* :mod:`.rigfiles` - target channel names from glTF/GLB, USD, text lists and Maya control lists.
* :mod:`.init` - a starter map by name matching.
* :mod:`.apply` - write a new store dataset of the target rig's channels.
"""

from fdtools.retarget.mapfile import (
    ChannelMapping,
    RetargetMap,
    RetargetMapError,
    bundled_maps,
    check_map_document,
    load_map,
    save_map,
)
from fdtools.retarget.matching import NameMatch, canonical_key, match_names
from fdtools.retarget.namesets import NAME_SETS, NameSet, get_name_set

__all__ = [
    "NAME_SETS",
    "ChannelMapping",
    "NameMatch",
    "NameSet",
    "RetargetMap",
    "RetargetMapError",
    "bundled_maps",
    "canonical_key",
    "check_map_document",
    "get_name_set",
    "load_map",
    "match_names",
    "save_map",
]
