"""Built-in channel name sets: the orders and spellings other tools use for ARKit-style blendshapes.

Each set is an ordered tuple of names exactly as that tool spells them (formats.md section 6):

* ``arkit52`` - Apple ``ARFaceAnchor.BlendShapeLocation`` documentation order, camelCase.
* ``arkit61`` - ``arkit52`` followed by the nine head/eye rotations (camelCase): the channels of a
  Live Link Face take as ``fdtools ingest livelink`` stores it.
* ``livelink`` - the 61 value columns of a Live Link Face CSV, PascalCase, in its order (``JawRight``
  before ``JawLeft``, ``MouthRight`` before ``MouthLeft``, then the rotations).
* ``beat51`` - BEAT's 51 names (ARKit without ``tongueOut``) in the presumed, alphabetical order
  FaceDiffuser uses; fdtools' BEAT reader remaps by name, so the order only matters for raw arrays.
* ``mediapipe`` - MediaPipe FaceLandmarker's 52: ``_neutral`` then the 51 in ASCII order.
* ``vrm1`` - the VRM 1.0 expression presets (a different basis, reached through a retarget map).
"""

from __future__ import annotations

from dataclasses import dataclass

from fdtools.errors import ConfigError
from fdtools.rigs.arkit import ARKIT_52, F51_ORDER, HEAD_EYE_ROTATIONS, LLF_VALUE_COLUMNS, MEDIAPIPE_ORDER

VRM1_PRESETS: tuple[str, ...] = (
    "happy", "angry", "sad", "relaxed", "surprised",
    "aa", "ih", "ou", "ee", "oh",
    "blink", "blinkLeft", "blinkRight",
    "lookUp", "lookDown", "lookLeft", "lookRight",
    "neutral",
)  # fmt: skip


@dataclass(frozen=True)
class NameSet:
    """An ordered list of channel names as one tool spells them."""

    name: str
    title: str
    names: tuple[str, ...]
    description: str

    def __len__(self) -> int:
        return len(self.names)


NAME_SETS: dict[str, NameSet] = {
    s.name: s
    for s in (
        NameSet("arkit52", "ARKit-52", ARKIT_52, "Apple ARFaceAnchor.BlendShapeLocation order, camelCase"),
        NameSet("arkit61", "ARKit-52 + rotations", ARKIT_52 + HEAD_EYE_ROTATIONS,
                "ARKit-52 then the nine head/eye rotations, camelCase (an ingested Live Link Face take)"),
        NameSet("livelink", "Live Link Face 61", LLF_VALUE_COLUMNS,
                "Live Link Face CSV value columns: 52 PascalCase blendshapes in LLF order, then 9 rotations"),
        NameSet("beat51", "BEAT-51", F51_ORDER, "BEAT / FaceDiffuser: ARKit without tongueOut, alphabetical camelCase"),
        NameSet("mediapipe", "MediaPipe-52", MEDIAPIPE_ORDER, "MediaPipe FaceLandmarker: _neutral then the 51 in ASCII order"),
        NameSet("vrm1", "VRM 1.0 expression presets", VRM1_PRESETS, "VRM 1.0 expression preset names (three-vrm ExpressionPresetName)"),
    )
}  # fmt: skip


def get_name_set(name: str) -> NameSet:
    """The built-in name set ``name`` (case-insensitive; ``-`` and ``_`` ignored)."""
    key = name.lower().replace("-", "").replace("_", "")
    for set_name, name_set in NAME_SETS.items():
        if set_name == key:
            return name_set
    raise ConfigError(f"unknown name set {name!r} (built in: {', '.join(NAME_SETS)})")


def is_name_set(name: str) -> bool:
    return name.lower().replace("-", "").replace("_", "") in NAME_SETS
