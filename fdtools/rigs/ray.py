"""The Maya "Ray" rig of UUDaMM: control lists, the 192 channel names and their face-region groups.

FaceDiffuser ships two line-aligned text files: ``RayControls.txt`` (one namespaced control per line,
``CGTarian_Ray_2018_10_02:ray_ac_lf_eyeball``) and ``RayControls2.txt`` (the animated attributes of
that control, space-separated, e.g. ``rotateX rotateY``); both end with a ``#EOF`` line. The take
CSVs hold, per frame, for each control in file order, its attributes in file order. fdtools names a
channel ``<control>.<attribute>`` with the Maya namespace stripped (it is kept as metadata).

Groups come from control-name patterns (FaceDiffuser's index masks for this rig contradict each other
and are not used): the lower face (``mouth``: lips, mouth, jaw, chin, cheeks, nose) and the upper face
(``upper_face``: eyes, lids, brows, forehead), plus the sub-groups ``lips``, ``jaw``, ``cheeks``,
``nose``, ``eyes`` and ``brows``.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from fdtools.errors import FormatError
from fdtools.rigs.groups import region_groups

EOF_MARKER = "#EOF"
_ATTRIBUTE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_CONTROL = re.compile(r"^[A-Za-z_][A-Za-z0-9_|]*$")

# (sub-group, region, name fragments); the first rule whose fragment occurs in the control name wins,
# so "eyebrow" is a brow before it is an eye and "cheekbone" stays a cheek.
_GROUP_RULES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("brows", "upper_face", ("brow", "forehead")),
    ("eyes", "upper_face", ("eye", "lid", "socket", "lash", "pupil", "iris")),
    ("lips", "mouth", ("lip", "mouth", "corner")),
    ("jaw", "mouth", ("jaw", "chin", "teeth", "tongue")),
    ("cheeks", "mouth", ("cheek", "dimple", "puff")),
    ("nose", "mouth", ("nose", "nostril", "septon", "septum", "sneer")),
)


@dataclass(frozen=True)
class RayRig:
    """A parsed control list: controls (namespace stripped) and the attributes of each."""

    controls: tuple[str, ...]
    attributes: tuple[tuple[str, ...], ...]
    namespace: str | None = None  # e.g. "CGTarian_Ray_2018_10_02"; None when the names had none

    @property
    def channel_names(self) -> list[str]:
        """``<control>.<attribute>`` for every control, attributes in file order."""
        return [f"{c}.{a}" for c, attrs in zip(self.controls, self.attributes) for a in attrs]

    @property
    def n_channels(self) -> int:
        return sum(len(a) for a in self.attributes)

    def attribute_counts(self) -> dict[str, int]:
        """How many channels use each attribute (``{"translateY": 83, ...}`` for the real rig)."""
        return dict(Counter(a for attrs in self.attributes for a in attrs))

    def channel_groups(self) -> dict[str, list[str]]:
        return ray_channel_groups(self.channel_names)


def _content_lines(path: Path) -> tuple[list[tuple[int, str]], bool]:
    """Non-empty lines (1-based line number, stripped text) before ``#EOF``; and whether it was found."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError as err:
        raise FormatError(path, "file not found") from err
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(path, f"unreadable control list ({err})") from err
    lines: list[tuple[int, str]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line == EOF_MARKER:
            trailing = [n for n, rest in enumerate(text.splitlines()[number:], start=number + 1) if rest.strip()]
            if trailing:
                raise FormatError(path, f"line {trailing[0]}: content after {EOF_MARKER}")
            return lines, True
        if line:
            lines.append((number, line))
    return lines, False


def split_namespace(name: str) -> tuple[str | None, str]:
    """``"ns:ctrl"`` -> ``("ns", "ctrl")``; nested namespaces keep all but the last part."""
    if ":" in name:
        namespace, _, control = name.rpartition(":")
        return namespace, control
    return None, name


def parse_ray_controls(controls_path: str | Path, attributes_path: str | Path) -> RayRig:
    """Read ``RayControls.txt`` and ``RayControls2.txt`` into a :class:`RayRig`.

    Raises:
        FormatError: a file is missing or unreadable, the line counts differ, a control repeats, a
            line holds no attribute or an invalid name, or the namespaces are mixed.
    """
    controls_path, attributes_path = Path(controls_path), Path(attributes_path)
    control_lines, _ = _content_lines(controls_path)
    attribute_lines, _ = _content_lines(attributes_path)
    if not control_lines:
        raise FormatError(controls_path, "no control names")
    if len(control_lines) != len(attribute_lines):
        raise FormatError(
            attributes_path,
            f"{len(attribute_lines)} attribute lines but {controls_path.name} lists {len(control_lines)} controls",
        )
    namespaces: set[str | None] = set()
    controls: list[str] = []
    attributes: list[tuple[str, ...]] = []
    seen: set[str] = set()
    for (c_line, control_text), (a_line, attribute_text) in zip(control_lines, attribute_lines):
        namespace, control = split_namespace(control_text)
        if not _CONTROL.match(control):
            raise FormatError(controls_path, f"line {c_line}: invalid control name {control_text!r}")
        if control in seen:
            raise FormatError(controls_path, f"line {c_line}: control {control!r} listed twice")
        attrs = tuple(attribute_text.split())
        bad = [a for a in attrs if not _ATTRIBUTE.match(a)]
        if bad:
            raise FormatError(attributes_path, f"line {a_line}: invalid attribute name(s) {bad}")
        if len(set(attrs)) != len(attrs):
            raise FormatError(attributes_path, f"line {a_line}: repeated attribute in {attribute_text!r}")
        seen.add(control)
        namespaces.add(namespace)
        controls.append(control)
        attributes.append(attrs)
    if len(namespaces) > 1:
        shown = sorted(str(n) for n in namespaces)
        raise FormatError(controls_path, f"controls use several namespaces: {shown}")
    return RayRig(controls=tuple(controls), attributes=tuple(attributes), namespace=namespaces.pop())


def format_ray_controls(rig: RayRig) -> tuple[str, str]:
    """The two files' text for ``rig``, in FaceDiffuser's layout (``#EOF`` last, no trailing newline)."""
    prefix = f"{rig.namespace}:" if rig.namespace else ""
    controls = "\n".join([f"{prefix}{c}" for c in rig.controls] + [EOF_MARKER])
    attributes = "\n".join([" ".join(a) for a in rig.attributes] + [EOF_MARKER])
    return controls, attributes


def generic_channel_names(n_channels: int) -> list[str]:
    """``ch000``, ``ch001``, ... for CSVs whose control lists are not available."""
    width = max(3, len(str(n_channels - 1)))
    return [f"ch{i:0{width}d}" for i in range(n_channels)]


def control_group(control: str) -> tuple[str, str] | None:
    """(region, sub-group) of a control by its name, or None when no rule matches."""
    lowered = control.lower()
    for sub_group, region, fragments in _GROUP_RULES:
        if any(f in lowered for f in fragments):
            return region, sub_group
    return None


def ray_channel_groups(channel_names: list[str]) -> dict[str, list[str]]:
    """Groups over ``<control>.<attribute>`` names; channels no rule matches go to ``other``."""
    order = ("mouth", "upper_face", "lips", "jaw", "cheeks", "nose", "eyes", "brows", "other")
    return region_groups(channel_names, lambda name: control_group(name.rsplit(".", 1)[0]), order)


# A synthetic control list with the structure of the released one: 88 controls in the same
# left / right / centre blocks, 192 channels, the same attribute counts (translateY 83, translateX 71,
# translateZ 30, rotateX 5, rotateY 3). The names are fdtools' own, in the rig's naming pattern.
SYNTHETIC_NAMESPACE = "Synthetic_Ray_2000_01_01"
_XY, _XYZ = ("translateX", "translateY"), ("translateX", "translateY", "translateZ")
_Y = ("translateY",)
_SIDE_UPPER: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("eyesocket_inner", ("translateX",)),
    ("eyeball", ("rotateX", "rotateY")),
    ("eyesocket_upper1", _XY), ("eyesocket_upper2", _XY), ("eyesocket_upper3", _XY), ("eyesocket_upper", _XY),
    ("eyesocket_outer", _XY),
    ("eyesocket_lower1", _XY), ("eyesocket_lower2", _XY), ("eyesocket_lower3", _XY), ("eyesocket_lower", _Y),
    ("eyelid_upper", _Y), ("eyelid_lower", _Y),
    ("brow", _Y), ("brow1", _XY), ("brow2", _XY), ("brow3", _XY), ("brow4", _XY),
)  # fmt: skip
_SIDE_LOWER: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("eyelid_upper3", _XY), ("eyelid_upper2", _XY), ("eyelid_upper1", _XY),
    ("eyelid_lower1", _XY), ("eyelid_lower2", _XY), ("eyelid_lower3", _XY),
    ("eyelid_inner", _Y), ("eyelid_outer", _Y),
    ("nose_sneer", _XYZ), ("cheek", _XYZ), ("cheek1", _XYZ), ("cheek2", _XYZ),
    ("cheekbone1", _XYZ), ("cheekbone2", _XYZ), ("chin", _XYZ),
    ("lip_lower1", _XYZ), ("lip_lower2", _XYZ), ("lip_upper1", _XYZ), ("lip_upper2", _XY),
    ("lip_corner", _XYZ), ("mouth_corner", _XYZ),
)  # fmt: skip
_CENTRE: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("jaw", ("rotateX", "rotateY")),
    ("lip_upper", ("translateY", "translateZ", "rotateX")),
    ("mouth", _XYZ),
    ("lip_lower", ("translateX", "translateY", "translateZ", "rotateX")),
    ("nose_base", _XY), ("nose_septum", _XY), ("nose_tip", _Y),
    ("chin", _XYZ), ("lip_upper_mid", _XYZ), ("lip_lower_mid", _XYZ),
)  # fmt: skip


def synthetic_ray_rig() -> RayRig:
    """The synthetic 88-control / 192-channel rig used by ``fdtools synth maya``."""
    entries: list[tuple[str, tuple[str, ...]]] = []
    for block in (_SIDE_UPPER, _SIDE_LOWER):
        for side in ("lf", "rt"):
            entries += [(f"ray_ac_{side}_{part}", attrs) for part, attrs in block]
    entries += [(f"ray_ac_cn_{part}", attrs) for part, attrs in _CENTRE]
    return RayRig(
        controls=tuple(c for c, _ in entries),
        attributes=tuple(a for _, a in entries),
        namespace=SYNTHETIC_NAMESPACE,
    )


def write_ray_controls(rig: RayRig, folder: str | Path) -> tuple[Path, Path]:
    """Write ``RayControls.txt`` and ``RayControls2.txt`` for ``rig`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    controls, attributes = format_ray_controls(rig)
    controls_path, attributes_path = folder / "RayControls.txt", folder / "RayControls2.txt"
    controls_path.write_text(controls, encoding="utf-8")
    attributes_path.write_text(attributes, encoding="utf-8")
    return controls_path, attributes_path
