"""Channel names of a target rig, read from the files rigs come as.

* glTF 2.0 (``.gltf`` / ``.glb``): morph target names, from ``mesh.extras.targetNames`` (the de facto
  place; also accepted on a primitive). Names repeated across meshes (head, teeth, tongue) are one
  channel, since one weight drives them together.
* USD (``.usd`` / ``.usda`` / ``.usdc`` / ``.usdz``): ``skel:blendShapes`` of every prim bound with
  ``SkelBindingAPI``, then ``blendShapes`` of every ``SkelAnimation``, then ``BlendShape`` prim names.
* A Maya control list: ``RayControls.txt``-style control names plus the line-aligned attribute file
  (``--attributes``, or ``<stem>2<suffix>`` beside it), giving ``<control>.<attribute>``; or one
  ``[namespace:]control.attribute`` per line. Namespaces are dropped.
* A text list: one name per line; blank lines and ``#`` comments (``#EOF`` too) are ignored.
* A built-in name set's name (``vrm1``, ``livelink``, ...).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fdtools.errors import FormatError, MissingDependencyError, SourceNotFoundError
from fdtools.formats.gltf_file import read_gltf
from fdtools.rigs.ray import parse_ray_controls, split_namespace

GLTF_SUFFIXES = (".gltf", ".glb")
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


@dataclass(frozen=True)
class RigChannels:
    """Channel names of a rig file and what kind of file gave them."""

    names: tuple[str, ...]
    kind: str  # "gltf", "usd", "maya-controls", "maya-attributes", "text", "name-set"
    path: str


def _unique(path: Path, names: list[str]) -> tuple[str, ...]:
    if not names:
        raise FormatError(path, "no channel names found")
    return tuple(dict.fromkeys(names))


def gltf_target_names(path: str | Path) -> list[str]:
    """Morph target names of every mesh of a glTF/GLB file, in mesh order."""
    path = Path(path)
    gltf = read_gltf(path)
    names: list[str] = []
    unnamed = 0
    for mesh in gltf.meshes:
        extras = mesh.extras if isinstance(mesh.extras, dict) else {}
        mesh_names = extras.get("targetNames")
        n_targets = max((len(p.targets or []) for p in mesh.primitives), default=0)
        if not mesh_names:
            for prim in mesh.primitives:
                pextras = prim.extras if isinstance(prim.extras, dict) else {}
                if pextras.get("targetNames"):
                    mesh_names = pextras["targetNames"]
                    break
        if mesh_names:
            if n_targets and len(mesh_names) != n_targets:
                raise FormatError(path, f"mesh {mesh.name!r}: {len(mesh_names)} targetNames for {n_targets} morph targets")
            names += [str(n) for n in mesh_names]
        else:
            unnamed += n_targets
    if not names:
        problem = f"{unnamed} morph targets but no names (mesh.extras.targetNames)" if unnamed else "no morph targets"
        raise FormatError(path, problem)
    return names


def open_usd_stage(path: str | Path) -> Any:
    """The USD stage of a file; MissingDependencyError without usd-core, FormatError when unreadable."""
    try:
        from pxr import Usd
    except ImportError as err:
        raise MissingDependencyError("reading USD needs usd-core (pip install 'fdtools[export]')") from err
    path = Path(path)
    if not path.is_file():
        raise FormatError(path, "not a readable USD stage")
    check_usd_layers(path)
    try:
        stage = Usd.Stage.Open(str(path))
    except Exception as err:  # pxr raises Tf.ErrorException for a malformed layer
        raise FormatError(path, f"not a readable USD stage ({str(err).splitlines()[0] if str(err) else type(err).__name__})") from None
    if stage is None:
        raise FormatError(path, "not a readable USD stage")
    return stage


MAX_USD_LAYERS = 1000


def check_usd_layers(path: Path) -> None:
    """FormatError unless every sublayer, reference and payload the file composes (followed through the
    layers it names) lies inside the file's folder: a stage must not read files from elsewhere."""
    from pxr import Sdf

    from fdtools.untrusted.references import is_inside

    folder = path.resolve().parent
    seen: set[str] = set()
    pending = [str(path.resolve())]
    while pending:
        layer_path = pending.pop()
        if layer_path in seen:
            continue
        seen.add(layer_path)
        if len(seen) > MAX_USD_LAYERS:
            raise FormatError(path, f"composes over {MAX_USD_LAYERS} layers")
        try:
            layer = Sdf.Layer.FindOrOpen(layer_path)
        except Exception as err:  # Tf.ErrorException for a malformed layer
            raise FormatError(layer_path, f"not a readable USD layer ({str(err).splitlines()[0] if str(err) else type(err).__name__})") from None
        if layer is None:
            raise FormatError(path, f"names the layer {layer_path}, which cannot be read")
        for asset in layer.GetCompositionAssetDependencies():
            target = layer.ComputeAbsolutePath(asset)
            if Path(asset).is_absolute() or ":" in asset.split("/")[0] or not is_inside(Path(target.split("[")[0]), folder):
                raise FormatError(path, f"{Path(layer_path).name} composes {asset!r}, which is outside the file's folder")
            if "[" not in target:  # a file inside a .usdz package is checked with its package
                pending.append(target)


def usd_blendshape_names(path: str | Path) -> list[str]:
    """Blend shape names of a USD stage (binding order first, see the module docstring)."""
    stage = open_usd_stage(path)
    from pxr import UsdSkel
    bound: list[str] = []
    animated: list[str] = []
    prims: list[str] = []
    for prim in stage.Traverse():
        if prim.HasAPI(UsdSkel.BindingAPI):
            tokens = UsdSkel.BindingAPI(prim).GetBlendShapesAttr().Get()
            bound += [str(t) for t in tokens or []]
        if prim.IsA(UsdSkel.Animation):
            tokens = UsdSkel.Animation(prim).GetBlendShapesAttr().Get()
            animated += [str(t) for t in tokens or []]
        if prim.IsA(UsdSkel.BlendShape):
            prims.append(prim.GetName())
    return bound or animated or prims


def _text_lines(path: Path) -> list[tuple[int, str]]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise FormatError(path, f"unreadable channel list ({err})") from err
    lines = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line and not line.startswith("#"):
            lines.append((number, line))
    return lines


def text_channel_names(path: str | Path) -> tuple[list[str], str]:
    """Names of a text list, or of a ``[ns:]control.attribute`` list; returns (names, kind)."""
    path = Path(path)
    lines = _text_lines(path)
    seen: dict[str, int] = {}
    names = []
    maya = bool(lines) and all("." in line and " " not in line for _, line in lines)
    for number, line in lines:
        name = split_namespace(line)[1] if maya else line
        if name in seen:
            raise FormatError(path, f"line {number}: {name!r} repeats line {seen[name]}")
        seen[name] = number
        names.append(name)
    return names, "maya-attributes" if maya else "text"


def read_rig_channels(path: str | Path, *, attributes: str | Path | None = None) -> RigChannels:
    """Channel names of the rig file ``path`` (glTF/GLB, USD, Maya control list, or a text list),
    or of a built-in name set (``vrm1``, ``livelink`` ...) when no such file exists."""
    from fdtools.retarget.namesets import get_name_set, is_name_set

    path = Path(path)
    if not path.exists() and is_name_set(str(path)):
        name_set = get_name_set(str(path))
        return RigChannels(name_set.names, "name-set", name_set.name)
    if not path.is_file():
        raise SourceNotFoundError(f"{path}: rig file not found")
    suffix = path.suffix.lower()
    if suffix in GLTF_SUFFIXES:
        return RigChannels(_unique(path, gltf_target_names(path)), "gltf", str(path))
    if suffix in USD_SUFFIXES:
        return RigChannels(_unique(path, usd_blendshape_names(path)), "usd", str(path))
    sibling = path.with_name(f"{path.stem}2{path.suffix}")
    if attributes is not None or sibling.is_file():
        rig = parse_ray_controls(path, attributes if attributes is not None else sibling)
        return RigChannels(_unique(path, rig.channel_names), "maya-controls", str(path))
    names, kind = text_channel_names(path)
    return RigChannels(_unique(path, names), kind, str(path))
