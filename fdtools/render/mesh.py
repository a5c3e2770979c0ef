"""Offscreen shaded-mesh rendering: a numba z-buffer rasteriser (:class:`CPUMeshRenderer`, the default)
or OpenGL through moderngl on EGL (:class:`GLMeshRenderer`; Mesa's llvmpipe on a CPU-only machine).

A renderer holds the triangle indices and a fixed camera that frames a reference mesh (the template),
so every frame and every side-by-side panel is seen from the same place; both shade the same way.
"""

from __future__ import annotations

import math

import numpy as np

from fdtools.errors import MissingDependencyError

BASE_COLOR = (0.78, 0.76, 0.74)
BACKGROUND = (1.0, 1.0, 1.0)

_VERTEX_SHADER = """
#version 330
uniform mat4 mvp;
uniform mat4 view;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
out vec3 v_view_pos;
out vec3 v_normal;
out vec3 v_color;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    v_view_pos = (view * vec4(in_position, 1.0)).xyz;
    v_normal = mat3(view) * in_normal;
    v_color = in_color;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform bool flat_shading;
in vec3 v_view_pos;
in vec3 v_normal;
in vec3 v_color;
out vec4 f_color;
void main() {
    vec3 n = flat_shading ? normalize(cross(dFdx(v_view_pos), dFdy(v_view_pos))) : normalize(v_normal);
    vec3 to_eye = normalize(-v_view_pos);
    if (dot(n, to_eye) < 0.0) n = -n;               // two-sided: scans have open borders
    vec3 key = normalize(vec3(0.35, 0.45, 1.0));    // a headlight slightly above and to the right
    float diffuse = max(dot(n, key), 0.0);
    float fill = 0.25 * max(dot(n, normalize(vec3(-0.6, -0.2, 0.6))), 0.0);
    float spec = pow(max(dot(reflect(-key, n), to_eye), 0.0), 32.0);
    f_color = vec4(v_color * (0.22 + 0.7 * diffuse + fill) + 0.12 * spec, 1.0);
}
"""


def create_gl_context():
    """A headless OpenGL 3.3 context: EGL first (no display needed), then whatever moderngl finds."""
    try:
        import moderngl
    except ImportError as err:  # pragma: no cover - a core dependency
        raise MissingDependencyError("rendering meshes needs the moderngl package (pip install moderngl)") from err
    errors = []
    for kwargs in ({"backend": "egl"}, {}):
        try:
            return moderngl.create_context(standalone=True, require=330, **kwargs)
        except Exception as err:  # each backend fails with its own exception type
            errors.append(f"{kwargs.get('backend', 'default')}: {err}")
    raise MissingDependencyError("no offscreen OpenGL context could be created (" + "; ".join(errors)
                                 + "); on Debian/Ubuntu install libegl1 and libgl1-mesa-dri")


def vertex_normals(vertices: np.ndarray, faces: np.ndarray, incidence=None) -> np.ndarray:
    """Area-weighted per-vertex normals (V, 3), unit length; ``incidence`` from :func:`face_incidence` saves rebuilding it."""
    v0, v1, v2 = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    face_normals = np.cross(v1 - v0, v2 - v0)
    normals = (incidence if incidence is not None else face_incidence(faces, len(vertices))) @ face_normals
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    return (normals / np.maximum(norm, 1e-12)).astype(np.float32)


def face_incidence(faces: np.ndarray, n_vertices: int):
    """Sparse (V, F) matrix with a 1 where a vertex is a corner of a face: summing face normals is one product."""
    from scipy.sparse import csr_matrix

    rows = np.asarray(faces, np.int64).reshape(-1)
    cols = np.repeat(np.arange(len(faces)), 3)
    return csr_matrix((np.ones(len(rows), np.float32), (rows, cols)), shape=(n_vertices, len(faces)))


def _look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    forward = target - eye
    forward /= np.linalg.norm(forward)
    side = np.cross(forward, up)
    side /= np.linalg.norm(side)
    true_up = np.cross(side, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = side, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def _perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2)
    proj = np.zeros((4, 4))
    proj[0, 0], proj[1, 1] = f / aspect, f
    proj[2, 2], proj[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj


def camera_matrices(reference: np.ndarray, width: int, height: int, azimuth: float = 0.0, elevation: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(view, projection) 4x4 matrices of a camera that frames ``reference`` (V, 3).

    It looks along -z at the centre of the reference (y up, the convention of BIWI, VOCASET and
    Multiface), turned by ``azimuth`` degrees about the vertical axis and raised by ``elevation``, at a
    distance that fits the reference's bounding sphere into the image with a small margin.
    """
    reference = np.asarray(reference, dtype=np.float64)
    lo, hi = reference.min(axis=0), reference.max(axis=0)
    center, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1e-9)
    fov, aspect = 24.0, width / height
    half_fov = math.radians(min(fov, fov * aspect) / 2)
    distance = radius / math.sin(half_fov) * 1.02
    az, el = math.radians(azimuth), math.radians(elevation)
    direction = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
    view = _look_at(center + distance * direction, center, np.array([0.0, 1.0, 0.0]))
    proj = _perspective(fov, aspect, max(distance - 3 * radius, distance * 0.01), distance + 3 * radius)
    return view, proj


RENDERER_BACKENDS = ("auto", "cpu", "gl")


class MeshRendererBase:
    """Render one triangle mesh topology at a fixed camera (:func:`camera_matrices`) into (H, W, 3) uint8 images."""

    def __init__(self, faces: np.ndarray, reference: np.ndarray, *, width: int = 512, height: int = 512,
                 shading: str = "smooth", azimuth: float = 0.0, elevation: float = 0.0) -> None:
        if shading not in ("flat", "smooth"):
            raise ValueError(f"shading must be 'flat' or 'smooth', got {shading!r}")
        faces = np.asarray(faces, dtype=np.int64)
        reference = np.asarray(reference, dtype=np.float64)
        if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and (faces.min() < 0 or faces.max() >= len(reference))):
            raise ValueError(f"faces must be (F, 3) indices into {len(reference)} vertices")
        self.faces = faces
        self._incidence = face_incidence(faces, len(reference)) if shading == "smooth" else None
        self.n_vertices = len(reference)
        self.width, self.height, self.shading = int(width), int(height), shading
        self.view, self.proj = camera_matrices(reference, self.width, self.height, azimuth, elevation)

    def _check(self, vertices: np.ndarray, colors: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        vertices = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
        if len(vertices) != self.n_vertices:
            raise ValueError(f"expected {self.n_vertices} vertices, got {len(vertices)}")
        if colors is None:
            colors = np.broadcast_to(np.asarray(BASE_COLOR, np.float32), vertices.shape)
        return vertices, np.ascontiguousarray(colors, dtype=np.float32)

    def render(self, vertices: np.ndarray, colors: np.ndarray | None = None) -> np.ndarray:
        """One image of the mesh at ``vertices`` (V, 3); ``colors`` (V, 3) in [0, 1], default a neutral grey."""
        raise NotImplementedError

    def release(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


class CPUMeshRenderer(MeshRendererBase):
    """The numba rasteriser (:mod:`fdtools.render.raster`): no OpenGL needed; ``supersample`` x supersample
    samples per pixel smooth the silhouettes."""

    def __init__(self, faces: np.ndarray, reference: np.ndarray, *, supersample: int = 2, **kwargs) -> None:
        super().__init__(faces, reference, **kwargs)
        self.supersample = max(1, int(supersample))
        h, w = self.height * self.supersample, self.width * self.supersample
        self._face_id = np.empty((h, w), np.int32)
        self._bary = np.zeros((h, w, 2), np.float32)
        self._depth = np.empty((h, w), np.float32)
        self._shaded = np.empty((h, w, 3), np.float32)
        self._faces32 = self.faces.astype(np.int32)
        self._face_normals = np.empty((len(self.faces), 3), np.float32)
        self._normals = np.empty((self.n_vertices, 3), np.float32)
        self._rotation = np.ascontiguousarray(self.view[:3, :3], dtype=np.float32)

    def render(self, vertices: np.ndarray, colors: np.ndarray | None = None) -> np.ndarray:
        from numba import get_num_threads

        from fdtools.render.raster import (BANDS_PER_THREAD, FILL_LIGHT, KEY_LIGHT, face_normals_into, rasterize, resolve,
                                           shade, vertex_normals_into)

        vertices, colors = self._check(vertices, colors)
        ss = self.supersample
        homogeneous = np.concatenate([vertices.astype(np.float64), np.ones((len(vertices), 1))], axis=1)
        view_pos = homogeneous @ self.view.T
        clip = view_pos @ self.proj.T
        ndc = clip[:, :3] / clip[:, 3:4]
        screen = np.empty((len(vertices), 3), np.float32)
        screen[:, 0] = (ndc[:, 0] + 1) * 0.5 * self.width * ss
        screen[:, 1] = (1 - ndc[:, 1]) * 0.5 * self.height * ss  # image rows run downwards
        screen[:, 2] = ndc[:, 2]
        view_pos = np.ascontiguousarray(view_pos[:, :3], dtype=np.float32)
        if self.shading == "smooth":
            face_normals_into(vertices, self._faces32, self._face_normals)
            vertex_normals_into(self._face_normals, self._incidence.indptr, self._incidence.indices, self._rotation, self._normals)
            normals, face_normals = self._normals, np.zeros((1, 3), np.float32)
        else:
            normals = np.zeros((1, 3), np.float32)
            face_normals_into(view_pos, self._faces32, self._face_normals)
            face_normals = self._face_normals
        self._face_id.fill(-1)
        self._depth.fill(np.inf)
        rasterize(screen, self._faces32, self._face_id, self._bary, self._depth, get_num_threads() * BANDS_PER_THREAD)
        shade(self._face_id, self._bary, self._faces32, view_pos, normals, face_normals, colors, self.shading == "flat",
              KEY_LIGHT, FILL_LIGHT, np.asarray(BACKGROUND, np.float64), self._shaded)
        image = np.empty((self.height, self.width, 3), np.uint8)
        resolve(self._shaded, ss, image)
        return image


class GLMeshRenderer(MeshRendererBase):
    """OpenGL 3.3 through moderngl on a headless EGL context (Mesa's llvmpipe without a GPU), 4x MSAA."""

    def __init__(self, faces: np.ndarray, reference: np.ndarray, *, samples: int = 4, **kwargs) -> None:
        super().__init__(faces, reference, **kwargs)
        self.ctx = create_gl_context()
        self.ctx.enable(self.ctx.DEPTH_TEST)
        self.program = self.ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
        self.program["flat_shading"].value = self.shading == "flat"
        self.program["mvp"].write((self.proj @ self.view).astype("f4").T.tobytes())
        self.program["view"].write(self.view.astype("f4").T.tobytes())

        n = self.n_vertices
        self._positions = self.ctx.buffer(reserve=n * 12, dynamic=True)
        self._normals = self.ctx.buffer(reserve=n * 12, dynamic=True)
        self._colors = self.ctx.buffer(reserve=n * 12, dynamic=True)
        index = self.ctx.buffer(faces.astype("u4").tobytes())
        self.vao = self.ctx.vertex_array(self.program, [(self._positions, "3f", "in_position"), (self._normals, "3f", "in_normal"),
                                                         (self._colors, "3f", "in_color")], index_buffer=index, index_element_size=4)
        samples = min(samples, self.ctx.max_samples)
        self._msaa = self.ctx.framebuffer(color_attachments=[self.ctx.renderbuffer((self.width, self.height), 4, samples=samples)],
                                          depth_attachment=self.ctx.depth_renderbuffer((self.width, self.height), samples=samples))
        self._resolved = self.ctx.framebuffer(color_attachments=[self.ctx.renderbuffer((self.width, self.height), 4)])

    def render(self, vertices: np.ndarray, colors: np.ndarray | None = None) -> np.ndarray:
        """One image of the mesh at ``vertices`` (V, 3); ``colors`` (V, 3) in [0, 1], default a neutral grey."""
        vertices, colors = self._check(vertices, colors)
        self._positions.write(vertices.tobytes())
        self._colors.write(colors.tobytes())
        if self.shading == "smooth":
            self._normals.write(vertex_normals(vertices, self.faces, self._incidence).tobytes())
        self._msaa.use()
        self.ctx.clear(*BACKGROUND, 1.0)
        self.vao.render()
        self.ctx.copy_framebuffer(self._resolved, self._msaa)
        data = self._resolved.read(components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(self.height, self.width, 3)[::-1].copy()

    def release(self) -> None:
        self.ctx.release()


def mesh_renderer(faces: np.ndarray, reference: np.ndarray, *, backend: str = "auto", **kwargs) -> MeshRendererBase:
    """A renderer of ``backend`` "cpu" (numba rasteriser), "gl" (moderngl/EGL) or "auto" (cpu: the faster
    of the two on CPU-only machines, see benchmarks/bench_render.py, and it needs no system libraries)."""
    if backend not in RENDERER_BACKENDS:
        raise ValueError(f"renderer backend must be one of {', '.join(RENDERER_BACKENDS)}, got {backend!r}")
    if backend == "gl":
        return GLMeshRenderer(faces, reference, **kwargs)
    kwargs.pop("samples", None)
    return CPUMeshRenderer(faces, reference, **kwargs)
