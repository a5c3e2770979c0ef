"""glTF 2.0 (``.gltf`` + ``.bin``, or one ``.glb``): morph-target weight animation (pygltflib).

Rig data: one node whose mesh carries one morph target per channel, the names in
``mesh.extras.targetNames`` (the de facto place engines and three.js/VRM loaders read), and one
animation whose ``weights`` channel samples every frame (input: T times ``i / fps``; output:
T x channels floats, LINEAR). The placeholder geometry is a single triangle with zero-offset
targets: the file carries the animation, to be bound to a rig with the same target names.

With option ``basis`` (a :class:`fdtools.basis.BlendshapeBasis`, ``--basis``), the output is the
basis's neutral mesh with one morph target per shape, animated the same way (``browInnerUp`` drives
``browInnerUp_L`` and ``_R``).

With option ``model`` (a glTF/GLB file of the rig itself, e.g. a VRM or Ready Player Me avatar), the
output is that model plus our animation, first in ``animations`` (three.js, engines and Blender's
importer play or make active the first one): every node whose mesh has named morph targets gets a
``weights`` channel, each target driven by the dataset channel of the same name (exact, else the same
canonical spelling) and held at 0 when no channel has its name. The model's own animations follow
ours, or are dropped with option ``replace_animations``.

Vertex data: the subject's template mesh (or the first frame when the store has no template) with
a compact motion basis of the clip (:mod:`fdtools.export.motion_basis`): K morph targets (position
and normal offsets) and a LINEAR weights animation with one key per frame at ``k / fps``, so size
grows linearly with frames and every vertex is within the stated tolerance of the store at every key.
``asset.extras`` and ``animations[0].extras`` record fps, frame count, store, dataset and sequence
(and, for vertex data, the number of targets, the tolerance and the largest error).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from fdtools.errors import ConfigError, FormatError
from fdtools.export.common import ExportInfo, atomic_file, file_stem, frame_times, option_or, vertex_frames, write_audio_beside
from fdtools.formats.gltf_file import pygltflib_module, read_gltf

FLOAT, UINT32 = 5126, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


class _Builder:
    """Packs arrays into one binary buffer and describes them as accessors."""

    def __init__(self, g: Any) -> None:
        self.g = g
        self.blob = bytearray()
        self.views: list[Any] = []
        self.accessors: list[Any] = []

    def add(self, array: np.ndarray, kind: str, component: int, *, target: int | None = None, bounds: bool = False) -> int:
        data = np.ascontiguousarray(array, dtype=np.float32 if component == FLOAT else np.uint32)
        while len(self.blob) % 4:
            self.blob.append(0)
        self.views.append(self.g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=data.nbytes, target=target))
        self.blob += data.tobytes()
        width = {"SCALAR": 1, "VEC3": 3}[kind]
        flat = data.reshape(-1, width)
        accessor = self.g.Accessor(bufferView=len(self.views) - 1, componentType=component, count=len(flat), type=kind)
        if bounds:
            accessor.min = [float(v) for v in flat.min(axis=0)]
            accessor.max = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def build_gltf(seq: Any, info: ExportInfo, options: dict[str, Any] | None = None) -> tuple[Any, bytes]:
    """The glTF document and its binary buffer for one sequence."""
    g = pygltflib_module()
    b = _Builder(g)
    options = options or {}
    times = frame_times(seq.n_frames, seq.fps)
    record = {"fps": float(seq.fps), "frames": int(seq.n_frames), "store": info.store, "dataset": info.dataset, "sequence": seq.name,
              "kind": info.kind}
    normal = None
    if info.kind == "rig":
        names = list(info.channel_names or [])
        base = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
        position = b.add(base, "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True)
        indices = b.add(np.arange(3), "SCALAR", UINT32, target=ELEMENT_ARRAY_BUFFER)
        zero = b.add(np.zeros_like(base), "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True)
        targets = [g.Attributes(POSITION=zero) for _ in names]
        weights = seq.frames
    else:
        from fdtools.export.motion_basis import DEFAULT_MAX_TARGETS, DEFAULT_TOLERANCE, motion_basis

        frames = vertex_frames(seq)
        template = np.asarray(seq.template if seq.template is not None else frames[0], np.float32)
        faces = info.faces if info.faces is not None else np.zeros((0, 3), np.int64)
        motion = motion_basis(frames, template, faces, tolerance=float(option_or(options, "vertex_tolerance", DEFAULT_TOLERANCE)),
                              max_targets=int(option_or(options, "max_morph_targets", DEFAULT_MAX_TARGETS)),
                              where=f"{info.store}/{info.dataset}/{seq.name}")
        position = b.add(template, "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True)
        if motion.template_normals is not None:
            normal = b.add(motion.template_normals, "VEC3", FLOAT, target=ARRAY_BUFFER)
        indices = b.add(faces.reshape(-1), "SCALAR", UINT32, target=ELEMENT_ARRAY_BUFFER) if len(faces) else None
        names = [f"motion_{k:03d}" for k in range(len(motion.targets))]
        targets = []
        for k, offset in enumerate(motion.targets):
            target = g.Attributes(POSITION=b.add(offset, "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True))
            if motion.normal_targets is not None:
                target.NORMAL = b.add(motion.normal_targets[k], "VEC3", FLOAT, target=ARRAY_BUFFER)
            targets.append(target)
        weights = motion.weights
        record.update({"vertex_encoding": "motion basis", "morph_targets": len(names), "max_error": motion.max_error,
                       "tolerance": motion.tolerance})
    t_in = b.add(times, "SCALAR", FLOAT, bounds=True)
    t_out = b.add(np.asarray(weights, np.float32).reshape(-1), "SCALAR", FLOAT)
    attributes = g.Attributes(POSITION=position)
    if normal is not None:
        attributes.NORMAL = normal
    primitive = g.Primitive(attributes=attributes, indices=indices, targets=targets or None, mode=4)
    mesh = g.Mesh(name=file_stem(seq.name), primitives=[primitive], weights=[0.0] * len(names) or None,
                  extras={"targetNames": names} if names else None)
    # LINEAR: between frames the weights, and so every vertex, move in a straight line (the store's frames at every key)
    animation = g.Animation(
        name=seq.name,
        samplers=[g.AnimationSampler(input=t_in, output=t_out, interpolation="LINEAR")],
        channels=[g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=0, path="weights"))],
        extras=record,
    )
    doc = g.GLTF2(
        asset=g.Asset(version="2.0", generator="fdtools export", extras=record),
        scene=0, scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0, name=file_stem(seq.name))], meshes=[mesh],
        accessors=b.accessors, bufferViews=b.views, buffers=[g.Buffer(byteLength=len(b.blob))],
        animations=[animation] if names else [],
    )
    return doc, bytes(b.blob)


def model_target_columns(info: ExportInfo, target_names: list[str]) -> np.ndarray:
    """For each morph target of a model mesh, the dataset column driving it (exact, else canonical name; -1: none)."""
    from fdtools.retarget.matching import columns_by_name

    return columns_by_name(list(info.channel_names or []), target_names)


def model_morph_nodes(doc: Any) -> list[tuple[int, list[str]]]:
    """(node index, morph target names) of every node whose mesh has named morph targets."""
    found = []
    for index, node in enumerate(doc.nodes):
        if node.mesh is None:
            continue
        mesh = doc.meshes[node.mesh]
        extras = mesh.extras if isinstance(mesh.extras, dict) else {}
        names = extras.get("targetNames") or next(
            (p.extras["targetNames"] for p in mesh.primitives if isinstance(p.extras, dict) and p.extras.get("targetNames")), None)
        if names:
            found.append((index, [str(n) for n in names]))
    return found


def load_model(path: Path) -> tuple[Any, bytearray]:
    """A glTF/GLB model with its buffers joined into one binary blob (read only from inside its folder)."""
    doc = read_gltf(path, buffers=True)  # raises the missing-pygltflib error itself
    if not model_morph_nodes(doc):
        raise FormatError(path, "no mesh with named morph targets (mesh.extras.targetNames)")
    return doc, bytearray(doc.binary_blob() or b"")


def build_on_model(seq: Any, info: ExportInfo, model: Path, *, replace_animations: bool = False) -> tuple[Any, bytes]:
    """The model with our animation first, driving its morph targets by name from the sequence's channels.

    The model's own animations follow ours, or are dropped with ``replace_animations`` (their keyframe
    data then stays in the buffer, unreferenced: the model's accessors keep their indices).
    """
    doc, blob = load_model(model)
    return _animate(doc, blob, seq, info, str(model), replace_animations=replace_animations)


def model_animation_names(model: Path) -> list[str]:
    """Names of a model's own animations (``animation_<i>`` where unnamed), in file order."""
    doc, _ = load_model(model)
    return [a.name or f"animation_{i}" for i, a in enumerate(doc.animations or [])]


def basis_document(basis: Any) -> tuple[Any, bytearray]:
    """A glTF document of a blendshape basis: its neutral mesh with one named morph target per shape."""
    g = pygltflib_module()
    b = _Builder(g)
    position = b.add(basis.neutral, "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True)
    faces = basis.faces if basis.faces is not None else np.zeros((0, 3), np.int64)
    indices = b.add(faces.reshape(-1), "SCALAR", UINT32, target=ELEMENT_ARRAY_BUFFER) if len(faces) else None
    targets = [g.Attributes(POSITION=b.add(d, "VEC3", FLOAT, target=ARRAY_BUFFER, bounds=True)) for d in basis.deltas]
    name = file_stem(Path(basis.source).parent.name or "basis") if basis.source else "basis"
    mesh = g.Mesh(name=name, primitives=[g.Primitive(attributes=g.Attributes(POSITION=position), indices=indices, targets=targets, mode=4)],
                  weights=[0.0] * basis.n_shapes, extras={"targetNames": list(basis.names)})
    doc = g.GLTF2(asset=g.Asset(version="2.0", generator="fdtools export", extras={"basis": basis.source}), scene=0,
                  scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0, name=name)], meshes=[mesh],
                  accessors=b.accessors, bufferViews=b.views, buffers=[g.Buffer(byteLength=len(b.blob))])
    return doc, b.blob


def build_on_basis(seq: Any, info: ExportInfo, basis: Any) -> tuple[Any, bytes]:
    """The basis mesh with its shapes as morph targets, animated by the sequence's channels (matched by name)."""
    doc, blob = basis_document(basis)
    return _animate(doc, blob, seq, info, basis.source)


def _animate(doc: Any, blob: bytearray, seq: Any, info: ExportInfo, model: str, *, replace_animations: bool = False) -> tuple[Any, bytes]:
    g = pygltflib_module()
    b = _Builder(g)
    b.blob, b.views, b.accessors = blob, list(doc.bufferViews), list(doc.accessors)
    frames = seq.frames
    t_in = b.add(frame_times(seq.n_frames, seq.fps), "SCALAR", FLOAT, bounds=True)
    samplers, channels = [], []
    for node, names in model_morph_nodes(doc):
        columns = model_target_columns(info, names)
        weights = np.where(columns[None, :] >= 0, frames[:, np.maximum(columns, 0)], 0.0).astype(np.float32)
        samplers.append(g.AnimationSampler(input=t_in, output=b.add(weights.reshape(-1), "SCALAR", FLOAT), interpolation="LINEAR"))
        channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=g.AnimationChannelTarget(node=node, path="weights")))
    doc.bufferViews, doc.accessors = b.views, b.accessors
    doc.buffers[0].byteLength = len(b.blob)
    doc.buffers[0].uri = None
    record = {"fps": float(seq.fps), "frames": int(seq.n_frames), "store": info.store, "dataset": info.dataset, "sequence": seq.name,
              "model": model}
    ours = g.Animation(name=seq.name, samplers=samplers, channels=channels, extras=record)
    # ours first: three.js, engines and Blender's importer play (or make active) the first animation
    doc.animations = [ours] + ([] if replace_animations else list(doc.animations or []))
    # the frame rate where every reader of the file finds it (glTF itself has none)
    doc.asset.extras = {**(doc.asset.extras if isinstance(doc.asset.extras, dict) else {}), **record}
    return doc, bytes(b.blob)


def model_coverage(info: ExportInfo, model: Path) -> list[str]:
    """Notes on how a model's morph targets match the dataset's channels (for the export report)."""
    doc, _ = load_model(model)
    notes = []
    used: set[int] = set()
    for node, names in model_morph_nodes(doc):
        columns = model_target_columns(info, names)
        used |= {int(c) for c in columns if c >= 0}
        idle = [n for n, c in zip(names, columns) if c < 0]
        label = doc.nodes[node].name or f"node {node}"
        notes.append(f"{model.name} {label}: {int((columns >= 0).sum())}/{len(names)} morph targets driven"
                     + (f"; held at 0: {', '.join(idle[:12])}{' ...' if len(idle) > 12 else ''}" if idle else ""))
    unused = [c for i, c in enumerate(info.channel_names or []) if i not in used]
    if unused:
        notes.append(f"channels no morph target of {model.name} takes: {', '.join(unused[:12])}{' ...' if len(unused) > 12 else ''}")
    return notes


def _export(seq: Any, info: ExportInfo, out_dir: Path, binary: bool, options: dict[str, Any]) -> list[Path]:
    model, basis = _model(options), options.get("basis")
    if basis is not None:
        doc, blob = build_on_basis(seq, info, basis)
    elif model is not None:
        if info.kind != "rig":
            raise ConfigError(f"{info.store}/{info.dataset}: --model animates a model's morph targets; this dataset is {info.kind}")
        doc, blob = build_on_model(seq, info, model, replace_animations=bool(options.get("replace_animations")))
    else:
        doc, blob = build_gltf(seq, info, options)
    stem = file_stem(seq.name)
    files = []
    if binary:
        path = out_dir / f"{stem}.glb"
        doc.set_binary_blob(blob)
        with atomic_file(path) as tmp:
            doc.save_binary(str(tmp))
        files.append(path)
    else:
        bin_path, path = out_dir / f"{stem}.bin", out_dir / f"{stem}.gltf"
        doc.buffers[0].uri = bin_path.name
        with atomic_file(bin_path) as tmp:
            tmp.write_bytes(blob)
        with atomic_file(path) as tmp:
            tmp.write_text(doc.to_json(), encoding="utf-8")
        files += [path, bin_path]
    audio = write_audio_beside(seq, out_dir / f"{stem}.wav")
    return files + ([audio] if audio else [])


def export_gltf(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    return _export(seq, info, out_dir, binary=False, options=options)


def export_glb(seq: Any, info: ExportInfo, out_dir: Path, options: dict[str, Any]) -> list[Path]:
    return _export(seq, info, out_dir, binary=True, options=options)


def _model(options: dict[str, Any]) -> Path | None:
    return Path(options["model"]) if options.get("model") else None
