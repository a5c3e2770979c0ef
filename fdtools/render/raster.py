"""A z-buffer triangle rasteriser on the CPU (numba), shading like the OpenGL renderer's shader.

Needs no OpenGL, EGL or display at all; two passes per frame: rasterise (nearest face id and
barycentrics per pixel), then shade each covered pixel once (Blinn-style headlight + fill + specular,
two-sided, flat or smooth normals, per-vertex colours). Optional supersampling smooths the edges.
"""

from __future__ import annotations

import numpy as np
from numba import njit

KEY_LIGHT = np.array([0.35, 0.45, 1.0]) / np.linalg.norm([0.35, 0.45, 1.0])
FILL_LIGHT = np.array([-0.6, -0.2, 0.6]) / np.linalg.norm([-0.6, -0.2, 0.6])


@njit(cache=True, nogil=True)
def rasterize(screen, faces, face_id, bary, depth):  # pragma: no cover - compiled
    """Fill ``face_id`` (H, W) and ``bary`` (H, W, 2) with the nearest face per pixel; ``screen`` (V, 3) = x, y pixels, depth."""
    height, width = face_id.shape
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ax, ay, az = screen[a, 0], screen[a, 1], screen[a, 2]
        bx, by, bz = screen[b, 0], screen[b, 1], screen[b, 2]
        cx, cy, cz = screen[c, 0], screen[c, 1], screen[c, 2]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if abs(area) < 1e-12:
            continue
        x0 = max(int(np.floor(min(ax, bx, cx))), 0)
        x1 = min(int(np.ceil(max(ax, bx, cx))), width - 1)
        y0 = max(int(np.floor(min(ay, by, cy))), 0)
        y1 = min(int(np.ceil(max(ay, by, cy))), height - 1)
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


@njit(cache=True, nogil=True)
def shade(face_id, bary, faces, view_pos, normals, face_normals, colors, flat, key, fill, background, out):  # pragma: no cover
    """Shade every covered pixel once into ``out`` (H, W, 3) float32 in [0, 1]."""
    height, width = face_id.shape
    for y in range(height):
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


@njit(cache=True, nogil=True)
def resolve(shaded, factor, out):  # pragma: no cover - compiled
    """Average ``factor`` x ``factor`` blocks of ``shaded`` (float, [0, 1]) into the uint8 image ``out``."""
    height, width = out.shape[0], out.shape[1]
    scale = 255.0 / (factor * factor)
    for y in range(height):
        for x in range(width):
            for k in range(3):
                total = 0.0
                for dy in range(factor):
                    for dx in range(factor):
                        total += shaded[y * factor + dy, x * factor + dx, k]
                out[y, x, k] = np.uint8(min(total * scale + 0.5, 255.0))
