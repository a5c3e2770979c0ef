"""``fdtools render``: one sequence (and optional predictions beside it) to an H.264 mp4 with its audio.

Vertex datasets become shaded meshes seen from a fixed camera that frames the template, one panel per
source, optionally coloured by per-vertex error against the first source or by per-vertex motion std.
Rig datasets become channel-group curves with a moving cursor, plus the rig posed on a blendshape head
(``basis``, by default the ICT Face Model when it is at hand: :func:`fdtools.basis.readers.default_basis_path`)
or, without one, a schematic face for ARKit names.
Frames are read in blocks, so memory stays constant whatever the sequence length.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from fdtools.errors import StoreError
from fdtools.render.video import Mp4Writer
from fdtools.store import layout as L

BLOCK_FRAMES = 128   # frames read from the store at once, per source
COLOR_MODES = ("none", "error", "motion-std")
RIG_PANEL_WIDTH = 640
RIG_GROUP_HEIGHT = 230
PROXY_SIZE = 200
HEAD_SIZE = 320


@dataclass
class Source:
    """One panel: a sequence of some store's dataset, with the label drawn above it."""

    label: str
    sequence: Any  # fdtools.store.reader.Sequence

    @property
    def dataset(self):
        return self.sequence.dataset


def pick_dataset(store, dataset: str | None, sequence: str):
    """The dataset named, else the only one, else the one holding ``sequence``."""
    if dataset is not None:
        return store[dataset]
    if len(store.datasets) == 1:
        return store[store.datasets[0]]
    holders = [name for name in store.datasets if sequence in store[name]._index]
    if len(holders) == 1:
        return store[holders[0]]
    if not holders:
        raise StoreError(f"{store.path}: no dataset has a sequence {sequence!r} (datasets: {', '.join(store.datasets) or 'none'})")
    raise StoreError(f"{store.path}: sequence {sequence!r} is in several datasets ({', '.join(holders)}); pick one with --dataset")


def _clip_matches(clip: str, name: str) -> bool:
    """A sampled clip named after its audio file matches its sequence: ``F1_e01_cut`` stands for ``F1_e01``."""
    return clip == name or (clip.startswith(name) and not clip[len(name)].isalnum())


def prediction_of(ds, name: str, subject: str | None = None) -> str | None:
    """The sequence of ``ds`` that stands for ground-truth sequence ``name``: the same name, else a
    prediction that ``fdtools sample`` named ``<clip>@<condition>#<k>`` with a matching clip (the own
    subject's condition and sample 0 first)."""
    if name in ds._index:
        return name
    candidates = sorted(n for n in ds.sequences if "@" in n and _clip_matches(n.split("@", 1)[0], name))
    own = [n for n in candidates if subject and n.split("@", 1)[1].startswith(f"{subject}#")]
    return (own or candidates or [None])[0]


def parse_compare(spec: str, main_store, main_dataset, default_sequence: str) -> Source:
    """``STORE[:NAME]`` (``:NAME`` alone means the main store) -> a Source. The dataset is the main one's
    name when the other store has it, else that store's only dataset; without NAME, the sequence that
    matches ``default_sequence`` (the same name, or its prediction ``<name>@<subject>#<k>``)."""
    from fdtools.store.reader import open_store

    path, _, name = spec.rpartition(":") if ":" in spec else (spec, "", "")
    store = main_store if not path else open_store(path)
    if main_dataset.name in store.datasets:
        ds = store[main_dataset.name]
    elif len(store.datasets) == 1:
        ds = store[store.datasets[0]]
    else:
        raise StoreError(f"{store.path}: no dataset {main_dataset.name!r} and several others ({', '.join(store.datasets)}); cannot tell which to compare")
    if ds.kind != main_dataset.kind:
        raise StoreError(f"{store.path}/{ds.name}: a {ds.kind} dataset cannot be compared with the {main_dataset.kind} dataset {main_dataset.name}")
    if not name:
        name = prediction_of(ds, default_sequence, main_dataset.sequence(default_sequence).subject) or default_sequence
    if name not in ds._index:
        near = [n for n in ds.sequences if n.startswith(default_sequence) or default_sequence in n][:5]
        hint = f" (similar: {', '.join(near)})" if near else f" (e.g. {', '.join(ds.sequences[:3])})"
        raise StoreError(f"{store.path}/{ds.name}: no sequence {name!r}{hint}")
    label = name if store is main_store else f"{Path(str(store.path)).stem}:{name}"
    return Source(label, ds.sequence(name))


def _blocks(sources: list[Source], first: int, count: int) -> Iterator[tuple[int, list[np.ndarray]]]:
    for start in range(first, first + count, BLOCK_FRAMES):
        stop = min(start + BLOCK_FRAMES, first + count)
        yield start, [s.sequence.read_frames(start, stop) for s in sources]


def _even(n: int) -> int:
    return n + (n % 2)


def render_sequence(store_path: str | Path, sequence: str, out: str | Path, *, dataset: str | None = None,
                    compare: list[str] | tuple[str, ...] = (), size: int = 512, shading: str = "smooth", color: str = "none",
                    color_max: float | None = None, azimuth: float = 0.0, start: float = 0.0, seconds: float | None = None,
                    window: float = 8.0, renderer: str = "auto", basis: str | Path | None = None, head: bool = True,
                    on_frame: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Render ``sequence`` of ``store_path`` (and the ``compare`` sources beside it) into the mp4 ``out``.

    Rig data is posed on the blendshape head ``basis`` (default: :func:`fdtools.basis.readers.default_basis_path`)
    unless ``head`` is False or no basis is at hand; the schematic face is the fallback.

    Returns a summary: output path, frame count, fps, size, whether audio was muxed, render time.
    """
    from fdtools.store.reader import open_store

    from fdtools.render.mesh import RENDERER_BACKENDS

    if renderer not in RENDERER_BACKENDS:
        raise StoreError(f"renderer must be one of {', '.join(RENDERER_BACKENDS)}, got {renderer!r}")
    if shading not in ("flat", "smooth"):
        raise StoreError(f"shading must be 'flat' or 'smooth', got {shading!r}")
    if color not in COLOR_MODES:
        raise StoreError(f"color must be one of {', '.join(COLOR_MODES)}, got {color!r}")
    store = open_store(store_path)
    ds = pick_dataset(store, dataset, sequence)
    if sequence not in ds._index:
        raise StoreError(f"{store.path}/{ds.name}: no sequence {sequence!r} ({len(ds)} sequences, e.g. {', '.join(ds.sequences[:3])})")
    main = Source(sequence, ds.sequence(sequence))
    sources = [main] + [parse_compare(spec, store, ds, sequence) for spec in compare]
    for src in sources[1:]:
        if abs(src.sequence.fps - main.sequence.fps) > 1e-6:
            raise StoreError(f"{src.label}: {src.sequence.fps:g} fps differs from {main.label} at {main.sequence.fps:g} fps")
    fps = main.sequence.fps
    first = int(round(max(0.0, start) * fps))
    available = min(s.sequence.n_frames for s in sources) - first
    if available <= 0:
        raise StoreError(f"{main.label}: nothing to render from {start:g} s (sequence has {main.sequence.n_frames / fps:.2f} s)")
    count = available if seconds is None else max(1, min(available, int(round(seconds * fps))))
    rate = L.AUDIO_SAMPLE_RATE
    audio = main.sequence.read_audio(int(round(first * rate / fps)), int(round((first + count) * rate / fps)))
    began = time.perf_counter()
    posed = None
    if ds.kind == "vertex":
        frames_iter, frame_size = _vertex_frames(sources, first, count, size=size, shading=shading, color=color,
                                                 color_max=color_max, azimuth=azimuth, backend=renderer)
    else:
        if color != "none":
            raise StoreError(f"--color {color} applies to vertex datasets; {ds.name} is a rig dataset")
        if head:
            from fdtools.basis.model import preview_binding

            posed = preview_binding(ds.channel_names or [], basis)
        frames_iter, frame_size = _rig_frames(sources, first, count, window=window, posed=posed, shading=shading, backend=renderer)
    out = Path(out)
    with Mp4Writer(out, frame_size, fps, audio=audio if len(audio) else None, audio_rate=rate) as writer:
        for i, image in enumerate(frames_iter):
            writer.write(image)
            if on_frame is not None:
                on_frame(i + 1, count)
    elapsed = time.perf_counter() - began
    return {"out": str(out), "dataset": ds.name, "kind": ds.kind, "sequence": sequence, "sources": [s.label for s in sources],
            "frames": writer.n_frames, "fps": fps, "width": frame_size[0], "height": frame_size[1], "audio": bool(len(audio)),
            "first_frame": first, "head": posed[0].source if posed else None,
            "seconds": round(elapsed, 3), "frames_per_second": round(writer.n_frames / max(elapsed, 1e-9), 2)}


# -- vertex data -----------------------------------------------------------------------------------

def _color_scale(sources: list[Source], first: int, count: int, color: str, n_vertices: int) -> tuple[float, list[np.ndarray] | None]:
    """One streamed pass: the colour range (and for motion-std the static per-vertex values per panel)."""
    if color == "error":
        if len(sources) < 2:
            raise StoreError("--color error needs at least one --compare source (the error is measured against the first panel)")
        peak = 0.0
        for _, blocks in _blocks(sources, first, count):
            gt = blocks[0].reshape(len(blocks[0]), -1, 3)
            for pred in blocks[1:]:
                err = np.linalg.norm(pred.reshape(gt.shape) - gt, axis=2)
                peak = max(peak, float(np.percentile(err, 99, axis=1).max()))
        return peak, None
    sums = [np.zeros((n_vertices, 3)) for _ in sources]
    squares = [np.zeros((n_vertices, 3)) for _ in sources]
    for _, blocks in _blocks(sources, first, count):
        for k, block in enumerate(blocks):
            v = block.reshape(len(block), -1, 3).astype(np.float64)
            sums[k] += v.sum(axis=0)
            squares[k] += (v * v).sum(axis=0)
    stds = []
    for s, q in zip(sums, squares):
        var = np.maximum(q / count - (s / count) ** 2, 0.0)
        stds.append(np.sqrt(var.sum(axis=1)))
    return max(float(np.percentile(v, 99)) for v in stds), stds


def _vertex_frames(sources: list[Source], first: int, count: int, *, size: int, shading: str, color: str,
                   color_max: float | None, azimuth: float, backend: str) -> tuple[Iterator[np.ndarray], tuple[int, int]]:
    from fdtools.render.mesh import mesh_renderer
    from fdtools.render.overlay import apply_colormap, colorbar_image, paste, text_image

    main = sources[0]
    ds = main.dataset
    if ds.faces is None or not len(ds.faces):
        raise StoreError(f"{ds.store.path}/{ds.name}: the dataset has no faces to render")
    n_vertices = int(ds.n_vertices)
    for src in sources[1:]:
        if int(src.dataset.n_vertices or 0) != n_vertices:
            raise StoreError(f"{src.label}: {src.dataset.n_vertices} vertices, but {main.label} has {n_vertices}")
    reference = main.sequence.template
    if reference is None:
        reference = main.sequence.read_frames(first, first + 1).reshape(-1, 3)
    size = _even(int(size))
    vmax, static = (None, None)
    if color != "none":
        auto_max, static = _color_scale(sources, first, count, color, n_vertices)
        vmax = float(color_max) if color_max else max(auto_max, 1e-9)
    labels = [text_image(s.label, height=22, background="#ffffffc0") for s in sources]
    units = str(ds.units or "").split(" (")[0]  # "unitless (CodeTalker ...)" -> "unitless"
    units = units if units and units != "unknown" else "data units"
    bar = colorbar_image(f"{'error' if color == 'error' else 'motion std'} ({units})", vmax) if vmax else None
    renderer = mesh_renderer(ds.faces, reference, backend=backend, width=size, height=size, shading=shading, azimuth=azimuth)

    def frames() -> Iterator[np.ndarray]:
        try:
            for _, blocks in _blocks(sources, first, count):
                for t in range(len(blocks[0])):
                    panels = []
                    gt = blocks[0][t].reshape(-1, 3)
                    for k, block in enumerate(blocks):
                        vertices = block[t].reshape(-1, 3)
                        colors = None
                        if color == "error" and k > 0:
                            colors = apply_colormap(np.linalg.norm(vertices - gt, axis=1), vmax)
                        elif color == "motion-std" and static is not None:
                            colors = apply_colormap(static[k], vmax)
                        panel = renderer.render(vertices, colors)
                        paste(panel, labels[k], 6, 6)
                        if bar is not None and (color == "motion-std" or k > 0):
                            paste(panel, bar, 6, size - bar.shape[0] - 6)
                        panels.append(panel)
                    yield np.concatenate(panels, axis=1)
        finally:
            renderer.release()

    return frames(), (size * len(sources), size)


# -- rig data --------------------------------------------------------------------------------------

def _rig_frames(sources: list[Source], first: int, count: int, *, window: float, posed: tuple[Any, Any] | None = None,
                shading: str = "smooth", backend: str = "auto") -> tuple[Iterator[np.ndarray], tuple[int, int]]:
    from fdtools.render.rig import FaceProxy, RigCurves, has_face_proxy, preview_groups

    main = sources[0]
    names = main.dataset.channel_names or [f"ch{i}" for i in range(main.dataset.n_channels)]
    groups = preview_groups(names, main.dataset.channel_groups)
    # every source's columns, reordered into the main source's channel order by name
    orders = []
    for src in sources:
        theirs = src.dataset.channel_names or names
        position = {c: i for i, c in enumerate(theirs)}
        missing = [c for c in names if c not in position]
        if missing:
            raise StoreError(f"{src.label}: lacks channels {', '.join(missing[:5])} of {main.label}")
        orders.append(np.array([position[c] for c in names], np.int64))
    group_idx = {g: np.array([names.index(c) for c in chans], np.int64) for g, chans in groups.items()}
    lo = {g: np.inf for g in groups}
    hi = {g: -np.inf for g in groups}
    for _, blocks in _blocks(sources, first, count):
        for k, block in enumerate(blocks):
            block = block[:, orders[k]]
            for g, idx in group_idx.items():
                lo[g], hi[g] = min(lo[g], float(block[:, idx].min())), max(hi[g], float(block[:, idx].max()))
    fps = main.sequence.fps
    window_frames = max(2, min(count, int(round(window * fps))))  # a short take fills the page
    width = _even(RIG_PANEL_WIDTH * len(sources))
    curves_height = _even(RIG_GROUP_HEIGHT * len(groups) + 30)
    curves = RigCurves([s.label for s in sources], group_idx, groups, {g: (lo[g], hi[g]) for g in groups}, fps,
                       window_frames=window_frames, width=width, height=curves_height)
    head_renderer = None
    if posed is not None:
        from fdtools.render.mesh import mesh_renderer

        basis, binding = posed
        if basis.faces is None or not len(basis.faces):
            raise StoreError(f"{basis.source}: the basis has no faces to render")
        # the part of the head the shapes move (face, eyes, teeth), so the panel frames the face, not the bust
        from fdtools.basis.model import REGION_THRESHOLD

        moved = np.linalg.norm(basis.deltas, axis=2).max(axis=0)
        moving = moved > REGION_THRESHOLD * moved.max()
        kept_faces = basis.faces[moving[basis.faces].all(axis=1)]
        kept = np.unique(kept_faces) if len(kept_faces) else np.arange(basis.n_vertices)
        if not len(kept_faces):
            kept_faces = basis.faces
        remap = np.full(basis.n_vertices, -1, np.int64)
        remap[kept] = np.arange(len(kept))
        shape_deltas = basis.deltas[:, kept].reshape(basis.n_shapes, -1)
        head_neutral = basis.neutral[kept]
        head_renderer = mesh_renderer(remap[kept_faces], head_neutral, backend=backend, width=HEAD_SIZE, height=HEAD_SIZE, shading=shading)
    proxy = FaceProxy(names, PROXY_SIZE) if head_renderer is None and has_face_proxy(names) else None
    face_height = HEAD_SIZE if head_renderer is not None else (PROXY_SIZE if proxy else 0)
    height = curves_height + face_height

    def frames() -> Iterator[np.ndarray]:
        for page_start in range(first, first + count, window_frames):
            page_stop = min(page_start + window_frames, first + count)
            windows = [s.sequence.read_frames(page_start, page_stop)[:, orders[k]] for k, s in enumerate(sources)]
            page = curves.page(page_start, windows)
            for t in range(page_stop - page_start):
                image = np.full((height, width, 3), 255, np.uint8)
                drawn = curves.with_cursor(page, page_start + t)
                image[:min(curves_height, drawn.shape[0]), :min(width, drawn.shape[1])] = drawn[:curves_height, :width]
                column = width // len(sources)
                for k in range(len(sources)):
                    if head_renderer is not None:
                        vertices = (binding.shape_weights(windows[k][t:t + 1]) @ shape_deltas).reshape(-1, 3) + head_neutral
                        x = k * column + (column - HEAD_SIZE) // 2
                        image[curves_height:curves_height + HEAD_SIZE, x:x + HEAD_SIZE] = head_renderer.render(vertices)
                    elif proxy is not None:
                        x = k * column + (column - PROXY_SIZE) // 2
                        image[curves_height:curves_height + PROXY_SIZE, x:x + PROXY_SIZE] = proxy.draw(windows[k][t])
                yield image

    def released() -> Iterator[np.ndarray]:
        try:
            yield from frames()
        finally:
            if head_renderer is not None:
                head_renderer.release()

    return released(), (width, height)


def write_dataset_previews(store_path: str | Path, out_dir: str | Path, *, seconds: float = 4.0, size: int = 384,
                           log: Callable[[str], None] = print) -> dict[str, str]:
    """One short preview mp4 per dataset of a store (its first sequence), e.g. for the demo; returns dataset -> path.

    An existing preview is kept (re-runs are cheap); a machine without offscreen OpenGL skips vertex datasets with a note.
    """
    from fdtools.errors import MissingDependencyError
    from fdtools.store.reader import open_store

    out_dir = Path(out_dir)
    written: dict[str, str] = {}
    store = open_store(store_path)
    for ds in store:
        if not len(ds):
            continue
        sequence = ds.sequences[0]
        out = out_dir / f"{ds.name}-{sequence}.mp4"
        if not out.exists():
            try:
                summary = render_sequence(store_path, sequence, out, dataset=ds.name, seconds=seconds, size=size)
            except MissingDependencyError as err:
                log(f"preview {ds.name}: skipped ({err})")
                continue
            log(f"preview {ds.name}: {out} ({summary['frames']} frames, {summary['frames_per_second']:.1f} frames/s)")
        written[ds.name] = str(out)
    return written
