"""ARKit blendshape names: the canonical tables, the orders other tools use, and name canonicalisation.

fdtools stores blendshape channels under Apple's camelCase names (``eyeBlinkLeft`` ... ``tongueOut``).
Every source is remapped *by name*, never by position, because each tool writes its own order:

* :data:`ARKIT_52` - Apple ``ARFaceAnchor.BlendShapeLocation`` documentation order (also Ready Player
  Me and Unreal's ``EARFaceBlendShape``).
* :data:`ARKIT_51` - fdtools' fixed 51-channel order: :data:`ARKIT_52` without ``tongueOut`` (which is
  last), so the 51 channels are a prefix of the 52.
* :data:`LLF_52` - Live Link Face CSV columns (PascalCase; Apple order except that ``JawRight`` comes
  before ``JawLeft`` and ``MouthRight`` before ``MouthLeft``).
* :data:`F51_ORDER` - FaceDiffuser's 51 names (plain ASCII sort, no ``tongueOut``); the presumed, but
  unverified, order of BEAT json ``names``.
* :data:`MEDIAPIPE_ORDER` - MediaPipe FaceLandmarker: ``_neutral`` followed by :data:`F51_ORDER`.

:func:`canonical_arkit_name` maps PascalCase, UPPER_SNAKE, ``_L``/``_R`` suffixes, case variants and a
few known typos onto the camelCase name and raises :class:`UnknownChannelNameError` otherwise.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

from fdtools.errors import FdtoolsError

ARKIT_52: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft", "eyeWideLeft",
    "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight", "eyeSquintRight", "eyeWideRight",
    "jawForward", "jawLeft", "jawRight", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft", "noseSneerRight",
    "tongueOut",
)  # fmt: skip

ARKIT_51: tuple[str, ...] = ARKIT_52[:-1]

F51_ORDER: tuple[str, ...] = tuple(sorted(ARKIT_51))

MEDIAPIPE_NEUTRAL = "_neutral"
MEDIAPIPE_ORDER: tuple[str, ...] = (MEDIAPIPE_NEUTRAL, *F51_ORDER)


def _pascal(name: str) -> str:
    return name[0].upper() + name[1:]


def _llf_order() -> tuple[str, ...]:
    order = [_pascal(n) for n in ARKIT_52]
    for left, right in (("JawLeft", "JawRight"), ("MouthLeft", "MouthRight")):
        i, j = order.index(left), order.index(right)
        order[i], order[j] = order[j], order[i]
    return tuple(order)


LLF_52: tuple[str, ...] = _llf_order()

# Head and eye rotations (Live Link Face value columns 52-60), camelCase like the blendshapes.
HEAD_EYE_ROTATIONS: tuple[str, ...] = (
    "headYaw", "headPitch", "headRoll",
    "leftEyeYaw", "leftEyePitch", "leftEyeRoll",
    "rightEyeYaw", "rightEyePitch", "rightEyeRoll",
)  # fmt: skip
LLF_ROTATIONS: tuple[str, ...] = tuple(_pascal(n) for n in HEAD_EYE_ROTATIONS)
LLF_VALUE_COLUMNS: tuple[str, ...] = LLF_52 + LLF_ROTATIONS

# Misspellings seen in exported rigs (lower-cased key -> canonical name).
_TYPOS = {
    "mouseright": "mouthRight",
    "mouseleft": "mouthLeft",
    "mouthsmile_l": "mouthSmileLeft",
    "mouthsmile_r": "mouthSmileRight",
    "browinnerup_l": "browInnerUp",
    "browinnerup_r": "browInnerUp",
    "cheekpuff_l": "cheekPuff",
    "cheekpuff_r": "cheekPuff",
}

_SIDE_SUFFIX = re.compile(r"^(?P<stem>.+?)[_.\- ]?(?P<side>L|R|Left|Right|left|right)$")


class UnknownChannelNameError(FdtoolsError, ValueError):
    """A blendshape or rotation name is not one of the ARKit names (or a known variant of one)."""

    def __init__(self, name: str, known: str = "ARKit blendshape") -> None:
        self.name = name
        super().__init__(f"unknown {known} name {name!r}")


def _lookup_table(names: Iterable[str]) -> dict[str, str]:
    return {n.lower(): n for n in names}


_BLENDSHAPES = _lookup_table(ARKIT_52)
_ROTATIONS = _lookup_table(HEAD_EYE_ROTATIONS)


def _resolve(name: str, table: dict[str, str]) -> str | None:
    key = name.strip()
    if not key:
        return None
    lowered = key.lower()
    if lowered in table:
        return table[lowered]
    if lowered in _TYPOS and _TYPOS[lowered].lower() in table:
        return table[_TYPOS[lowered].lower()]
    # UPPER_SNAKE (Unreal ARFaceBlendShape) and snake_case: EYE_BLINK_LEFT -> eyeblinkleft
    despaced = lowered.replace("_", "").replace("-", "").replace(" ", "")
    if despaced in table:
        return table[despaced]
    # _L/_R suffixes (eyeBlink_L, browDown_R, mouthUpperUp_L) -> ...Left/...Right
    match = _SIDE_SUFFIX.match(key)
    if match:
        side = "left" if match.group("side")[0] in "Ll" else "right"
        candidate = match.group("stem").lower().replace("_", "") + side
        if candidate in table:
            return table[candidate]
    return None


def canonical_arkit_name(name: str) -> str:
    """Return the ARKit camelCase name for ``name`` (``EyeBlinkLeft``, ``eyeBlink_L``, ``EYE_BLINK_LEFT``).

    Raises:
        UnknownChannelNameError: the name is not an ARKit blendshape or a known variant of one.
    """
    found = _resolve(name, _BLENDSHAPES)
    if found is None:
        raise UnknownChannelNameError(name)
    return found


def canonical_rotation_name(name: str) -> str:
    """Return the camelCase head/eye rotation name for ``name`` (``HeadYaw`` -> ``headYaw``).

    Raises:
        UnknownChannelNameError: the name is not one of the nine Live Link Face rotations.
    """
    found = _resolve(name, _ROTATIONS)
    if found is None:
        raise UnknownChannelNameError(name, known="head/eye rotation")
    return found


def canonicalize_names(names: Sequence[str], *, rotations: bool = False) -> tuple[list[str], list[str]]:
    """Canonicalise every name; return (canonical names in input order, names that are unknown).

    Unknown names keep their position as ``""`` in the first list so indices stay aligned. With
    ``rotations`` the nine head/eye rotation names are accepted as well.
    """
    canonical: list[str] = []
    unknown: list[str] = []
    for name in names:
        found = _resolve(name, _BLENDSHAPES)
        if found is None and rotations:
            found = _resolve(name, _ROTATIONS)
        if found is None:
            unknown.append(name)
            canonical.append("")
        else:
            canonical.append(found)
    return canonical, unknown


def is_rotation(name: str) -> bool:
    """True for the nine canonical head/eye rotation names."""
    return name in _ROTATIONS.values()


def _group_of(name: str) -> list[str]:
    """Groups a canonical ARKit name belongs to (mouth/upper_face plus one sub-group)."""
    if name in HEAD_EYE_ROTATIONS:
        return ["head_eye_rotation"]
    if name.startswith("jaw"):
        return ["mouth", "jaw"]
    if name.startswith("mouth"):
        return ["mouth", "lips"]
    if name in ("cheekPuff", "tongueOut"):
        return ["mouth"]
    if name.startswith("eye"):
        return ["upper_face", "eyes"]
    if name.startswith("brow"):
        return ["upper_face", "brows"]
    if name.startswith(("cheekSquint", "noseSneer")):
        return ["upper_face"]
    raise UnknownChannelNameError(name)


def arkit_channel_groups(names: Sequence[str]) -> dict[str, list[str]]:
    """Channel groups over canonical ``names``, each list in the order of ``names``.

    ``mouth`` = jaw*, mouth*, cheekPuff, tongueOut (sub-groups ``jaw``, ``lips``); ``upper_face`` =
    eye*, brow*, cheekSquint*, noseSneer* (sub-groups ``eyes``, ``brows``); rotations go to
    ``head_eye_rotation``. Groups with no member are left out.
    """
    groups: dict[str, list[str]] = {}
    for name in names:
        for group in _group_of(name):
            groups.setdefault(group, []).append(name)
    order = ("mouth", "upper_face", "jaw", "lips", "eyes", "brows", "head_eye_rotation")
    return {g: groups[g] for g in order if g in groups}
