"""The synthetic face shared by the vertex-dataset writers.

A :class:`FaceModel` is a base mesh plus one displacement field per control of
:mod:`fdtools.synth.signals`. Frames are ``template + sum_c control_c(t) * field_c``, so the lip
region moves with the mouth controls (which follow the audio) and the eyelids and brows move with
the independent upper-face controls.

Every field is laid out relative to the mouth: its centre and width come from the lip region (the
published ``lve.txt`` on real topologies, a geometric mouth on the procedural face), and the eyes
and brows sit at typical human proportions from it (inter-ocular distance about 1.25 mouth widths,
eyes about 1.35 mouth widths above the mouth). This works on any face mesh whose lip region is known,
in any unit, with y up.

Base meshes:

* a real topology file (BIWI.ply, FLAME_sample.ply) with its real region files, when available;
* BIWI.ply decimated for the demo (:mod:`fdtools.synth.demo_face`), in correspondence with it;
* :func:`procedural_face`: a face-like open surface of any vertex count, y up, z towards the viewer,
  in metres (about 0.15 m wide, 0.2 m tall), with real triangles.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fdtools.synth.signals import MOUTH_CONTROLS, UPPER_CONTROLS


def shared_data_dir() -> Path | None:
    """The shared real-data folder (``$FDTOOLS_SHARED_DATA`` or ``<repo>/../shared/data``), if present."""
    env = os.environ.get("FDTOOLS_SHARED_DATA")
    candidate = Path(env) if env else Path(__file__).resolve().parents[3] / "shared" / "data"
    return candidate if candidate.is_dir() else None


def procedural_face(n_vertices: int, *, width: float = 0.15, height: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """A smooth face-like height field with exactly ``n_vertices`` vertices and real triangles.

    The vertices form a row-major grid (row 0 at the chin); the last row may be partial, and its
    vertices are still covered by triangles. Returns ``(vertices (V, 3) float32, faces (F, 3) int64)``.
    """
    if n_vertices < 12:
        raise ValueError(f"a procedural face needs at least 12 vertices, got {n_vertices}")
    cols = max(3, int(round(np.sqrt(n_vertices * width / height))))
    rows = int(np.ceil(n_vertices / cols))
    index = np.arange(n_vertices)
    r, c = index // cols, index % cols
    u = 2.0 * c / (cols - 1) - 1.0
    v = 2.0 * r / max(1, rows - 1) - 1.0
    x = 0.5 * width * u
    y = 0.5 * height * v
    # An ellipsoidal shell with a nose ridge and slight eye sockets, facing +z.
    z = 0.4 * height * np.sqrt(np.clip(1.0 - 0.85 * u**2 - 0.3 * v**2, 0.02, 1.0))
    z += 0.1 * height * np.exp(-((u / 0.14) ** 2) - ((v - 0.05) / 0.28) ** 2)
    z -= 0.02 * height * (np.exp(-(((np.abs(u) - 0.42) / 0.15) ** 2) - ((v - 0.25) / 0.1) ** 2))
    vertices = np.stack([x, y, z], axis=1).astype(np.float32)
    faces = []
    for row in range(rows - 1):
        for col in range(cols - 1):
            a, b, c2, d = row * cols + col, (row + 1) * cols + col, row * cols + col + 1, (row + 1) * cols + col + 1
            if b < n_vertices:
                faces.append((a, c2, b))
            if d < n_vertices:
                faces.append((c2, d, b))
    return vertices, np.asarray(faces, dtype=np.int64)


@dataclass
class FaceModel:
    """A base mesh, its lip and upper-face regions and one displacement field per control."""

    vertices: np.ndarray  # (V, 3) float32, y up
    faces: np.ndarray  # (F, 3) int64
    lips: np.ndarray  # int64 indices
    upper_face: np.ndarray  # int64 indices
    mouth_center: np.ndarray  # (3,)
    mouth_width: float
    front_sign: float  # +1 when the face looks towards +z
    fields: dict[str, np.ndarray] = field(default_factory=dict)  # control -> (V, 3) float32
    neck: np.ndarray | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    def subject_template(self, rng: np.random.Generator) -> np.ndarray:
        """The base shape with a smooth subject-specific deformation (scales and broad bumps)."""
        base = self.vertices.astype(np.float64)
        center = base.mean(axis=0)
        scale = 1.0 + rng.normal(0.0, 0.04, 3)
        out = center + (base - center) * scale
        w = self.mouth_width
        for _ in range(4):
            anchor = base[int(rng.integers(len(base)))]
            weight = np.exp(-np.sum(((base - anchor) / (0.9 * w)) ** 2, axis=1))
            out += weight[:, None] * rng.normal(0.0, 0.05 * w, 3)
        return out.astype(np.float32)

    def animate(self, template: np.ndarray, controls: dict[str, np.ndarray], gain: float = 1.0) -> np.ndarray:
        """Frames ``(T, V, 3)`` float32: the template displaced by every control's field."""
        names = [n for n in (*MOUTH_CONTROLS, *UPPER_CONTROLS) if n in controls and n in self.fields]
        # The frame count is the mouth curves' length (signals' slow-noise smoothing can overrun it on
        # clips shorter than its kernel, so longer curves are cut to it).
        n_frames = min(len(controls[n]) for n in names)
        curves = np.stack([np.asarray(controls[n][:n_frames], dtype=np.float32) for n in names], axis=1)  # (T, K)
        basis = np.stack([self.fields[n] for n in names], axis=0).reshape(len(names), -1)  # (K, 3V)
        motion = (gain * curves) @ basis
        return (template.reshape(1, -1) + motion).reshape(len(curves), -1, 3).astype(np.float32)

    def mask_weights(self) -> dict[str, np.ndarray]:
        """Soft per-vertex weights in [0, 1] shaped like MeshTalk's masks (mouth, forehead, neck, eyes)."""
        dx, dy, front = self._local()
        mouth = front * np.exp(-((dx / 0.6) ** 2) - ((dy / 0.32) ** 2))
        forehead = front * _sigmoid((dy - 1.75) / 0.12)
        eyes = front * np.maximum(_bump(dx - 0.63, dy - 1.35, 0.35, 0.25), _bump(dx + 0.63, dy - 1.35, 0.35, 0.25))
        neck = _sigmoid((-dy - 1.6) / 0.1) * np.ones_like(dx)
        return {name: np.clip(w / max(float(w.max()), 1e-12), 0.0, 1.0) for name, w in (("mouth", mouth), ("forehead", forehead), ("neck", neck), ("eyes", eyes))}

    def _local(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rel = (self.vertices.astype(np.float64) - self.mouth_center) / self.mouth_width
        front = _sigmoid((rel[:, 2] * self.front_sign + 0.8) / 0.15)
        return rel[:, 0], rel[:, 1], front


def build_face_model(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    lips: np.ndarray | None = None,
    upper_face: np.ndarray | None = None,
    neck: np.ndarray | None = None,
    mouth_center: np.ndarray | None = None,
    mouth_width: float | None = None,
    front_sign: float | None = None,
) -> FaceModel:
    """Lay the control fields out on a mesh (y up) from its lip region or an explicit mouth.

    Give either ``lips`` (vertex ids of the lip region; the mouth centre and width are measured on
    it) or ``mouth_center`` and ``mouth_width``; missing regions are derived geometrically.
    """
    verts = np.asarray(vertices, dtype=np.float64)
    if lips is not None and len(lips):
        lip_points = verts[np.asarray(lips)]
        mouth_center = np.median(lip_points, axis=0)
        lo, hi = np.percentile(lip_points[:, 0], [5, 95])
        mouth_width = float(hi - lo)
        if front_sign is None:
            front_sign = 1.0 if mouth_center[2] >= verts[:, 2].mean() else -1.0
    if mouth_center is None or mouth_width is None:
        raise ValueError("build_face_model needs the lip region or an explicit mouth centre and width")
    model = FaceModel(
        vertices=verts.astype(np.float32),
        faces=np.asarray(faces, dtype=np.int64),
        lips=np.zeros(0, dtype=np.int64),
        upper_face=np.zeros(0, dtype=np.int64),
        mouth_center=np.asarray(mouth_center, dtype=np.float64),
        mouth_width=float(mouth_width),
        front_sign=float(front_sign if front_sign is not None else 1.0),
    )
    dx, dy, front = model._local()
    if lips is None or not len(lips):
        lips = np.flatnonzero(front * np.exp(-((dx / 0.6) ** 2) - ((dy / 0.32) ** 2)) > 0.3)
    if upper_face is None or not len(upper_face):
        upper_face = np.flatnonzero((dy > 1.0) & (front > 0.5))
    if neck is None:
        neck = np.flatnonzero(dy < -1.6)
    model.lips = np.unique(np.asarray(lips, dtype=np.int64))
    model.upper_face = np.unique(np.asarray(upper_face, dtype=np.int64))
    model.neck = np.unique(np.asarray(neck, dtype=np.int64))
    model.fields = _control_fields(dx, dy, front, model.mouth_width, model.front_sign)
    return model


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -60, 60)))


def _bump(dx: np.ndarray, dy: np.ndarray, sx: float, sy: float) -> np.ndarray:
    return np.exp(-((dx / sx) ** 2) - ((dy / sy) ** 2))


def _control_fields(dx: np.ndarray, dy: np.ndarray, front: np.ndarray, width: float, front_sign: float) -> dict[str, np.ndarray]:
    """One (V, 3) displacement per control, in mesh units (amplitudes are fractions of the mouth width)."""
    n = len(dx)
    lip = front * np.exp(-((dx / 0.6) ** 2) - ((dy / 0.32) ** 2))
    upper_lip = _sigmoid(dy / 0.04)
    jaw = front * _sigmoid(-(dy + 0.04) / 0.08) * np.exp(-((dx / 1.3) ** 2)) * np.exp(-(np.maximum(0.0, -dy - 1.3) ** 2) / 0.3)

    def vec(x: np.ndarray | float = 0.0, y: np.ndarray | float = 0.0, z: np.ndarray | float = 0.0) -> np.ndarray:
        out = np.zeros((n, 3))
        out[:, 0], out[:, 1], out[:, 2] = x, y, z
        return (width * out).astype(np.float32)

    eye_l = _bump(dx - 0.63, dy - 1.42, 0.3, 0.14) * front
    eye_r = _bump(dx + 0.63, dy - 1.42, 0.3, 0.14) * front
    eyes = _bump(dx - 0.63, dy - 1.35, 0.35, 0.25) * front + _bump(dx + 0.63, dy - 1.35, 0.35, 0.25) * front
    brows = (_bump(dx - 0.6, dy - 1.72, 0.45, 0.2) + _bump(dx + 0.6, dy - 1.72, 0.45, 0.2)) * front
    inner_brows = (_bump(dx - 0.3, dy - 1.68, 0.25, 0.18) + _bump(dx + 0.3, dy - 1.68, 0.25, 0.18)) * front
    return {
        "jaw_open": vec(y=-0.32 * jaw + 0.04 * lip * upper_lip, z=-0.08 * jaw * front_sign),
        "lip_round": vec(x=-0.22 * lip * dx, z=0.12 * lip * front_sign),
        "lip_spread": vec(x=0.2 * lip * dx, z=-0.03 * lip * front_sign),
        "lip_press": vec(y=-0.07 * lip * (2.0 * upper_lip - 1.0)),
        "blink_left": vec(y=-0.12 * eye_l),
        "blink_right": vec(y=-0.12 * eye_r),
        "brow_raise": vec(y=0.09 * brows),
        "brow_frown": vec(x=-0.05 * inner_brows * np.sign(dx), y=-0.03 * inner_brows),
        "gaze_x": vec(x=0.025 * eyes),
        "gaze_y": vec(y=0.02 * eyes),
    }


def procedural_face_model(n_vertices: int) -> FaceModel:
    """The procedural face of :func:`procedural_face` with its mouth placed geometrically."""
    vertices, faces = procedural_face(n_vertices)
    height = float(vertices[:, 1].max() - vertices[:, 1].min())
    center = np.array([0.0, -0.225 * height, 0.0])
    # put the mouth centre on the surface: z of the vertex closest to it in x/y
    nearest = int(np.argmin(np.sum((vertices[:, :2] - center[:2]) ** 2, axis=1)))
    center[2] = float(vertices[nearest, 2])
    return build_face_model(vertices, faces, mouth_center=center, mouth_width=0.25 * height, front_sign=1.0)


def real_face_model(
    topology_file: Path,
    region_dir: Path | None,
    *,
    index_separator_files: tuple[str, str] = ("lve.txt", "fdd.txt"),
) -> FaceModel:
    """A face model on a real topology file, using its published lip/upper-face regions when present."""
    from fdtools.formats.meshes import read_mesh
    from fdtools.formats.regions import read_region_file

    vertices, faces = read_mesh(topology_file, need_faces=True)
    assert faces is not None
    lips = upper = neck = None
    if region_dir is not None and (region_dir / index_separator_files[0]).is_file():
        lips = read_region_file(region_dir / index_separator_files[0], len(vertices)).indices
        if (region_dir / index_separator_files[1]).is_file():
            upper = read_region_file(region_dir / index_separator_files[1], len(vertices)).indices
        if (region_dir / "neck.txt").is_file():
            neck = read_region_file(region_dir / "neck.txt", len(vertices)).indices
        return build_face_model(vertices, faces, lips=lips, upper_face=upper, neck=neck)
    # No region files: assume a face looking along +z with the mouth a quarter of the height below centre.
    height = float(np.ptp(vertices[:, 1]))
    center = np.array([float(np.median(vertices[:, 0])), float(vertices[:, 1].min() + 0.3 * height), float(vertices[:, 2].max())])
    return build_face_model(vertices, faces, mouth_center=center, mouth_width=0.25 * height, front_sign=1.0)


def face_model_for(dataset: str, n_vertices: int | None, default_vertices: int) -> tuple[FaceModel, str]:
    """The base face for a synthetic dataset and where it came from ("real:<file>" or "procedural").

    With ``n_vertices`` left at the dataset's real count, the real topology file from the shared
    data folder is used when available (``dataset`` is ``"biwi"`` or ``"vocaset"``); BIWI at the demo's
    count is the decimated BIWI face of :mod:`fdtools.synth.demo_face` when that file is there; any
    other count gives a procedural face of that many vertices.
    """
    count = default_vertices if n_vertices is None else int(n_vertices)
    if dataset == "biwi" and count != default_vertices:
        from fdtools.synth.demo_face import DEMO_FACE_VERTICES, demo_face_model

        decimated = demo_face_model() if count == DEMO_FACE_VERTICES else None
        if decimated is not None:
            return decimated, f"real:BIWI.ply decimated to {count} vertices"
    shared = shared_data_dir()
    topology = {"biwi": "BIWI.ply", "vocaset": "FLAME_sample.ply"}.get(dataset)
    if count == default_vertices and shared is not None and topology and (shared / "topology" / topology).is_file():
        region_dir = shared / "regions" / dataset
        model = real_face_model(shared / "topology" / topology, region_dir if region_dir.is_dir() else None)
        if model.n_vertices == count:
            return model, f"real:{topology}"
    return procedural_face_model(count), "procedural"


__all__ = [
    "FaceModel",
    "build_face_model",
    "face_model_for",
    "procedural_face",
    "procedural_face_model",
    "real_face_model",
    "shared_data_dir",
]
