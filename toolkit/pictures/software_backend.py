"""Drawing a scene with a numpy z-buffer rasterizer, for machines where Open3D cannot render.

Triangles are rasterized in chunks of candidate pixels (bounding boxes expanded with numpy),
depth-tested with perspective-correct view depth and coloured by barycentric interpolation;
lines are sampled along their length and drawn as discs that pass a tolerant depth test.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from toolkit.pictures.camera import Camera
from toolkit.pictures.colormaps import BACKGROUND
from toolkit.pictures.scenes import Scene

__all__ = ["SoftwareBackend"]


class SoftwareBackend:
    """Numpy z-buffer rasterizer: Gouraud-interpolated vertex colours, depth-tested lines."""

    name = "software"
    chunk = 3_000_000

    def draw(
        self,
        scene: Scene,
        colors: NDArray[np.float64],
        camera: Camera,
        width: int,
        height: int,
        ss: int,
        lines: NDArray[np.float64] | None,
    ) -> NDArray[np.float64]:
        img = np.empty((height, width, 3), np.float64)
        img[:] = BACKGROUND
        zbuf = np.full(height * width, np.inf)
        x, y, z = camera.project(scene.points, width, height)
        tri = np.asarray(scene.triangles, np.int64)
        tri = tri[(z[tri] > 1e-9).all(axis=1)]
        tx, ty = x[tri], y[tri]
        x0 = np.clip(np.ceil(tx.min(axis=1) - 0.5), 0, width).astype(np.int64)
        x1 = np.clip(np.floor(tx.max(axis=1) - 0.5), -1, width - 1).astype(np.int64)
        y0 = np.clip(np.ceil(ty.min(axis=1) - 0.5), 0, height).astype(np.int64)
        y1 = np.clip(np.floor(ty.max(axis=1) - 0.5), -1, height - 1).astype(np.int64)
        bw, bh = x1 - x0 + 1, y1 - y0 + 1
        area2 = (tx[:, 1] - tx[:, 0]) * (ty[:, 2] - ty[:, 0]) - (tx[:, 2] - tx[:, 0]) * (ty[:, 1] - ty[:, 0])
        keep = (bw > 0) & (bh > 0) & (np.abs(area2) > 1e-12)
        idx = np.nonzero(keep)[0]
        counts = (bw * bh)[idx]
        flat = img.reshape(-1, 3)
        start = 0
        while start < len(idx):
            csum = np.cumsum(counts[start:])
            stop = start + max(1, int(np.searchsorted(csum, self.chunk)))
            sel, cnt = idx[start:stop], counts[start:stop]
            t = np.repeat(sel, cnt)
            local = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            px = x0[t] + local % bw[t]
            py = y0[t] + local // bw[t]
            cx, cy = px + 0.5, py + 0.5
            X, Y = tx[t], ty[t]
            w0 = (X[:, 1] - cx) * (Y[:, 2] - cy) - (X[:, 2] - cx) * (Y[:, 1] - cy)
            w1 = (X[:, 2] - cx) * (Y[:, 0] - cy) - (X[:, 0] - cx) * (Y[:, 2] - cy)
            w2 = (X[:, 0] - cx) * (Y[:, 1] - cy) - (X[:, 1] - cx) * (Y[:, 0] - cy)
            a = area2[t]
            w = np.stack([w0, w1, w2], axis=1) / a[:, None]
            inside = (w >= -1e-9).all(axis=1)
            t, px, py, w = t[inside], px[inside], py[inside], w[inside]
            zc = z[tri[t]]
            depth = 1.0 / (w / zc).sum(axis=1)  # perspective-correct view depth
            pix = py * width + px
            order = np.lexsort((depth, pix))
            pix, depth, t, w = pix[order], depth[order], t[order], w[order]
            first = np.ones(len(pix), bool)
            first[1:] = pix[1:] != pix[:-1]
            pix, depth, t, w = pix[first], depth[first], t[first], w[first]
            win = depth < zbuf[pix]
            pix, depth, t, w = pix[win], depth[win], t[win], w[win]
            zbuf[pix] = depth
            flat[pix] = np.einsum("kc,kcd->kd", w, colors[tri[t]])
            start = stop
        if lines is not None and len(lines):
            self._lines(flat, zbuf, lines, scene, camera, width, height, ss)
        return img

    @staticmethod
    def _lines(flat, zbuf, lines, scene, camera, width, height, ss):
        a, b = lines[:, 0], lines[:, 1]
        ax, ay, _ = camera.project(a, width, height)
        bx, by, _ = camera.project(b, width, height)
        n = np.clip(np.ceil(np.hypot(bx - ax, by - ay)).astype(np.int64) + 1, 2, 4 * max(width, height))
        seg = np.repeat(np.arange(len(lines)), n)
        s = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n - 1, n)
        p = a[seg] + (b[seg] - a[seg]) * s[:, None]
        x, y, z = camera.project(p, width, height)
        radius = 0.5 * scene.line_width * ss
        r = int(math.ceil(radius))
        tol = 0.01 * float(np.linalg.norm(np.asarray(camera.eye) - np.asarray(camera.center)))
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                if dx * dx + dy * dy > max(radius, 0.5) ** 2 + 1e-9:
                    continue
                px = np.floor(x).astype(np.int64) + dx
                py = np.floor(y).astype(np.int64) + dy
                ok = (px >= 0) & (px < width) & (py >= 0) & (py < height) & (z > 0)
                pix = py[ok] * width + px[ok]
                vis = z[ok] <= zbuf[pix] + tol
                flat[pix[vis]] = scene.line_color
