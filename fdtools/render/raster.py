"""A z-buffer triangle rasteriser on the CPU (numba), shading like the OpenGL renderer's shader.

Needs no OpenGL, EGL or display at all; two passes per frame: rasterise (nearest face id and
barycentrics per pixel), then shade each covered pixel once (Blinn-style headlight + fill + specular,
two-sided, flat or smooth normals, per-vertex colours). Optional supersampling smooths the edges.

Every pass runs on numba's threads: the rasteriser splits the image into horizontal bands, and each
band walks the whole face list in order but writes only its own rows, so the picture is the same
for any thread count (no two threads touch a pixel; ties resolve in face order as in one thread).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

KEY_LIGHT = np.array([0.35, 0.45, 1.0]) / np.linalg.norm([0.35, 0.45, 1.0])
FILL_LIGHT = np.array([-0.6, -0.2, 0.6]) / np.linalg.norm([-0.6, -0.2, 0.6])


BANDS_PER_THREAD = 4  # the face sits mid-image: several bands per thread keep the threads evenly loaded


@njit(cache=True, nogil=True, parallel=True)
def rasterize(screen, faces, face_id, bary, depth, n_bands):  # pragma: no cover - compiled
    """Fill ``face_id`` (H, W) and ``bary`` (H, W, 2) with the nearest face per pixel; ``screen`` (V, 3) = x, y pixels,
    depth; ``n_bands`` bands of rows run in parallel."""
    height = face_id.shape[0]
    n_bands = min(height, max(1, n_bands))
    for band in prange(n_bands):
        _rasterize_rows(screen, faces, face_id, bary, depth, band * height // n_bands, (band + 1) * height // n_bands - 1)


@njit(cache=True, nogil=True)
def _rasterize_rows(screen, faces, face_id, bary, depth, row0, row1):  # pragma: no cover - compiled
    """The faces' pixels in rows ``row0`` to ``row1`` (inclusive), in face order."""
    width = face_id.shape[1]
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ay, by, cy = screen[a, 1], screen[b, 1], screen[c, 1]
        y0 = max(int(np.floor(min(ay, by, cy))), row0)
        y1 = min(int(np.ceil(max(ay, by, cy))), row1)
        if y0 > y1:
            continue
        ax, az = screen[a, 0], screen[a, 2]
        bx, bz = screen[b, 0], screen[b, 2]
        cx, cz = screen[c, 0], screen[c, 2]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-12:
            continue
        x0 = max(int(np.floor(min(ax, bx, cx))), 0)
        x1 = min(int(np.ceil(max(ax, bx, cx))), width - 1)
        inv = 1.0 / area
        for y in range(y0, y1 + 1):
            py = y + 0.5
            for x in range(x0, x1 + 1):
                px = x + 0.5
                w1 = ((px - ax) * (cy - ay) - (py - ay) * (cx - ax)) * inv
                w2 = ((bx - ax) * (py - ay) - (by - ay) * (px - ax)) * inv
                w0 = 1.0 - w1 - w2
                if w0 < 0.0 or w1 < 0.0 or w2 < 0.0:
                    continue
                z = w0 * az + w1 * bz + w2 * cz
                if z < depth[y, x]:
                    depth[y, x] = z
                    face_id[y, x] = f
                    bary[y, x, 0] = w1
                    bary[y, x, 1] = w2


@njit(cache=True, nogil=True, parallel=True)
def shade(face_id, bary, faces, view_pos, normals, face_normals, colors, flat, key, fill, background, out):  # pragma: no cover
    """Shade every covered pixel once into ``out`` (H, W, 3) float32 in [0, 1]."""
    height, width = face_id.shape
    for y in prange(height):
        for x in range(width):
            f = face_id[y, x]
            if f < 0:
                out[y, x, 0], out[y, x, 1], out[y, x, 2] = background[0], background[1], background[2]
                continue
            w1, w2 = bary[y, x, 0], bary[y, x, 1]
            w0 = 1.0 - w1 - w2
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            px = w0 * view_pos[a, 0] + w1 * view_pos[b, 0] + w2 * view_pos[c, 0]
            py = w0 * view_pos[a, 1] + w1 * view_pos[b, 1] + w2 * view_pos[c, 1]
            pz = w0 * view_pos[a, 2] + w1 * view_pos[b, 2] + w2 * view_pos[c, 2]
            if flat:
                nx, ny, nz = face_normals[f, 0], face_normals[f, 1], face_normals[f, 2]
            else:
                nx = w0 * normals[a, 0] + w1 * normals[b, 0] + w2 * normals[c, 0]
                ny = w0 * normals[a, 1] + w1 * normals[b, 1] + w2 * normals[c, 1]
                nz = w0 * normals[a, 2] + w1 * normals[b, 2] + w2 * normals[c, 2]
            norm = np.sqrt(nx * nx + ny * ny + nz * nz) + 1e-12
            nx, ny, nz = nx / norm, ny / norm, nz / norm
            dist = np.sqrt(px * px + py * py + pz * pz) + 1e-12
            ex, ey, ez = -px / dist, -py / dist, -pz / dist
            if nx * ex + ny * ey + nz * ez < 0.0:  # two-sided
                nx, ny, nz = -nx, -ny, -nz
            nk = nx * key[0] + ny * key[1] + nz * key[2]
            diffuse = max(nk, 0.0)
            fl = 0.25 * max(nx * fill[0] + ny * fill[1] + nz * fill[2], 0.0)
            rx, ry, rz = 2 * nk * nx - key[0], 2 * nk * ny - key[1], 2 * nk * nz - key[2]
            spec = max(rx * ex + ry * ey + rz * ez, 0.0) ** 32
            light = 0.22 + 0.7 * diffuse + fl
            for k in range(3):
                col = w0 * colors[a, k] + w1 * colors[b, k] + w2 * colors[c, k]
                out[y, x, k] = min(col * light + 0.12 * spec, 1.0)


@njit(cache=True, nogil=True, parallel=True)
def resolve(shaded, factor, out):  # pragma: no cover - compiled
    """Average ``factor`` x ``factor`` blocks of ``shaded`` (float, [0, 1]) into the uint8 image ``out``."""
    height, width = out.shape[0], out.shape[1]
    scale = 255.0 / (factor * factor)
    for y in prange(height):
        for x in range(width):
            for k in range(3):
                total = 0.0
                for dy in range(factor):
                    for dx in range(factor):
                        total += shaded[y * factor + dy, x * factor + dx, k]
                out[y, x, k] = np.uint8(min(total * scale + 0.5, 255.0))


@njit(cache=True, nogil=True, parallel=True)
def face_normals_into(vertices, faces, out):  # pragma: no cover - compiled
    """Unnormalised face normals (F, 3): the cross product of two edges, so larger faces weigh more."""
    for f in prange(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ux, uy, uz = vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1], vertices[b, 2] - vertices[a, 2]
        vx, vy, vz = vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1], vertices[c, 2] - vertices[a, 2]
        out[f, 0] = uy * vz - uz * vy
        out[f, 1] = uz * vx - ux * vz
        out[f, 2] = ux * vy - uy * vx


@njit(cache=True, nogil=True, parallel=True)
def vertex_normals_into(face_normals, indptr, indices, rotation, out):  # pragma: no cover - compiled
    """Unit vertex normals (V, 3) turned by ``rotation`` (3, 3): the sum of each vertex's faces' normals
    (``indptr``/``indices``: the CSR vertex-to-face incidence), gathered per vertex so no two threads write alike."""
    for v in prange(out.shape[0]):
        nx = ny = nz = 0.0
        for k in range(indptr[v], indptr[v + 1]):
            f = indices[k]
            nx += face_normals[f, 0]
            ny += face_normals[f, 1]
            nz += face_normals[f, 2]
        norm = max(np.sqrt(nx * nx + ny * ny + nz * nz), 1e-12)
        nx, ny, nz = nx / norm, ny / norm, nz / norm
        for k in range(3):
            out[v, k] = rotation[k, 0] * nx + rotation[k, 1] * ny + rotation[k, 2] * nz
