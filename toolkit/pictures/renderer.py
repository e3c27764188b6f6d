"""Frames from scenes: the backend choice, shading, supersampling, and the tiled and colour-barred views.

:class:`Renderer` draws one :class:`~toolkit.pictures.scenes.Scene` through one camera with
the Open3D backend or, where Open3D cannot render, the software rasterizer; both draw unlit
colours with the head light baked in, so they give the same picture. :func:`render_scene`
fits the camera to a named view and adds the colour bar.
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import MissingDependencyError, PreconditionError
from toolkit.pictures.camera import ALL_VIEWS, Camera, bounding_sphere, fit_camera, shade
from toolkit.pictures.colorbar import draw_colorbar
from toolkit.pictures.colormaps import BACKGROUND
from toolkit.pictures.open3d_backend import Open3DBackend
from toolkit.pictures.scenes import Scene
from toolkit.pictures.software_backend import SoftwareBackend
from toolkit.pictures.vectors import unit

__all__ = ["Renderer", "get_renderer", "render_scene", "render_views", "check_frame", "MAX_SIDE"]

# Largest framebuffer side (pixels, after supersampling) a frame is drawn at: the texture and
# renderbuffer limit of common OpenGL / EGL drivers; past it the native renderers abort.
MAX_SIDE = 16384
# Peak bytes per framebuffer pixel of each backend (colour, depth, the float copy that is
# box-filtered), with a margin: the model behind the memory check.
PIXEL_BYTES = {"open3d": 32, "software": 96, "polyscope": 96}


def check_frame(width: int, height: int, *, supersample: int = 2, backend: str = "software", what: str = "render") -> None:
    """Refuse a frame the renderer cannot draw (a side past :data:`MAX_SIDE`) or whose memory passes the
    budget, before any native call: one line naming the size (exit 1)."""
    from toolkit.budget import check_memory

    ss = max(1, int(supersample))
    w, h = int(width) * ss, int(height) * ss
    size = f"{what}: image {width}x{height}" + (f" (drawn at {w}x{h})" if ss > 1 else "")
    if w > MAX_SIDE or h > MAX_SIDE:
        raise PreconditionError(f"{size}: the renderer draws at most {MAX_SIDE} pixels a side; choose a smaller width or height")
    check_memory(size, w * h * PIXEL_BYTES.get(backend, max(PIXEL_BYTES.values())), "choose a smaller width or height")


def _downsample(img: NDArray[np.float64], ss: int) -> NDArray[np.float64]:
    if ss == 1:
        return img
    h, w = img.shape[0] // ss, img.shape[1] // ss
    return img[: h * ss, : w * ss].reshape(h, ss, w, ss, -1).mean(axis=(1, 3))


def _to_uint8(img: NDArray, ss: int) -> NDArray[np.uint8]:
    """Box-filter a frame by ``ss`` and quantize: (H, W, 3) float in [0, 1] or uint8 -> (H / ss, W / ss, 3) uint8.

    A uint8 frame with ``ss = 2`` is summed in integers: every pixel whose block sum is not a
    tie (sum = 2 mod 4) rounds exactly as the float64 mean did; the ties are recomputed in float64
    in the order ``numpy.mean`` adds the block (row by row), so the result is the float path's,
    pixel for pixel, at a fraction of its cost.
    """
    if img.dtype != np.uint8:
        return np.clip(np.rint(_downsample(img, ss) * 255.0), 0, 255).astype(np.uint8)
    if ss == 1:
        return np.ascontiguousarray(img[..., :3])
    if ss != 2:
        return _to_uint8(img[..., :3].astype(np.float64) / 255.0, ss)
    h, w = img.shape[0] // 2, img.shape[1] // 2
    blocks = [np.ascontiguousarray(img[r : 2 * h : 2, c : 2 * w : 2, :3]).reshape(-1) for r in (0, 1) for c in (0, 1)]
    total = blocks[0].astype(np.uint16) + blocks[1] + blocks[2] + blocks[3]
    out = ((total + 2) >> 2).astype(np.uint8)  # round half up; the ties are redone below
    tie = np.flatnonzero((total & 3) == 2)
    if len(tie):
        a, b, c, d = (np.take(blk, tie).astype(np.float64) / 255.0 for blk in blocks)
        out[tie] = np.clip(np.rint((((a + b) + c) + d) / 4 * 255.0), 0, 255).astype(np.uint8)
    return out.reshape(h, w, 3)


class Renderer:
    """Draws :class:`Scene` objects into RGB arrays with one backend, reused across frames.

    ``backend``: ``"open3d"`` (offscreen Filament, EGL surfaceless), ``"software"`` (numpy) or
    ``"auto"`` (Open3D if it can create a renderer, else software with a warning). The
    environment variable ``SYMSPHERE_RENDER_BACKEND`` overrides ``"auto"``.
    """

    def __init__(self, backend: str = "auto"):
        if backend == "auto":
            backend = os.environ.get("SYMSPHERE_RENDER_BACKEND", "auto")
        if backend not in ("auto", "open3d", "software"):
            raise PreconditionError(f"render: backend = {backend!r}: must be auto, open3d or software")
        self._backend: Any = None
        if backend in ("auto", "open3d"):
            try:
                b = Open3DBackend()
                b._get(64, 48)
                self._backend = b
            except Exception as exc:  # MissingDependencyError, or EGL/Filament failing to start
                if backend == "open3d":
                    raise MissingDependencyError(
                        f"render: Open3D offscreen rendering is unavailable ({type(exc).__name__}: {exc})"
                    ) from None
                warnings.warn(
                    f"Open3D offscreen rendering unavailable ({type(exc).__name__}: {exc}); using the numpy software rasterizer",
                    RuntimeWarning,
                    stacklevel=2,
                )
        if self._backend is None:
            self._backend = SoftwareBackend()
        self.frames = 0
        self.seconds = 0.0

    @property
    def name(self) -> str:
        return self._backend.name

    def draw(
        self, scene: Scene, camera: Camera, width: int, height: int, *, supersample: int = 2, shading: bool = True
    ) -> NDArray[np.uint8]:
        """One frame: (height, width, 3) uint8, supersampled ``supersample``² times and box-filtered."""
        t0 = time.perf_counter()
        ss = max(1, int(supersample))
        check_frame(width, height, supersample=ss, backend=self.name)
        colors = np.asarray(scene.colors, np.float64)
        if shading and scene.normals is not None:
            colors = shade(colors, scene.normals, camera)
        lines = None
        if scene.lines is not None and len(scene.lines):
            # lift the lines a little toward the eye so the surface does not hide them
            eye = np.asarray(camera.eye)
            radius = float(np.linalg.norm(eye - np.asarray(camera.center)))
            lines = scene.lines + 0.003 * radius * unit(eye - scene.lines)
        img = self._backend.draw(scene, colors, camera, width * ss, height * ss, ss, lines)
        out = _to_uint8(img, ss)
        self.frames += 1
        self.seconds += time.perf_counter() - t0
        return out


_RENDERERS: dict[str, Renderer] = {}


def get_renderer(backend: str = "auto") -> Renderer:
    """The process-wide :class:`Renderer` for ``backend`` (created on first use)."""
    if backend not in _RENDERERS:
        _RENDERERS[backend] = Renderer(backend)
    return _RENDERERS[backend]


def render_scene(
    scene: Scene,
    *,
    view: str = "front",
    width: int = 800,
    height: int = 600,
    renderer: Renderer | None = None,
    shading: bool = True,
    supersample: int = 2,
    colorbar: bool = True,
) -> NDArray[np.uint8]:
    """Render one view (or ``"all"``: :data:`ALL_VIEWS` tiled 2 × 2) into (height, width, 3) uint8.

    With a colour bar the object is fitted into the middle ``width - 2·bar`` columns and the bar
    drawn into the free right margin, so every frame keeps the renderer's size (no re-creation).
    """
    if width < 16 or height < 16:
        raise PreconditionError(f"render: image size {width}x{height}: must be at least 16x16")
    renderer = renderer or get_renderer()
    check_frame(width, height, supersample=supersample, backend=renderer.name)  # before any frame is drawn
    bar_w = max(40, width // 7)
    # the bar and its margin take two bar widths per tile row (four for the 2 x 2 views); a picture
    # too narrow to keep a quarter of its width for the object is drawn without one
    has_bar = colorbar and scene.colorbar is not None and width - (4 if view == "all" else 2) * bar_w >= width / 4
    bar_w = bar_w if has_bar else 0
    if view == "all":
        tw, th = width // 2, height // 2
        out = np.empty((height, width, 3), np.uint8)
        out[:] = np.rint(np.asarray(BACKGROUND) * 255).astype(np.uint8)
        aspect = (width - 4 * bar_w) / height  # after the 2x reduction the right tile keeps bar_w free
        bounds = bounding_sphere(scene.points)  # once for the four views
        for k, v in enumerate(ALL_VIEWS):
            cam = fit_camera(scene.points, v, aspect=aspect, bounds=bounds)
            frame = renderer.draw(scene, cam, width, height, supersample=supersample, shading=shading)
            tile = frame[: th * 2, : tw * 2].reshape(th, 2, tw, 2, 3).mean(axis=(1, 3))
            r, c = divmod(k, 2)
            out[r * th : (r + 1) * th, c * tw : (c + 1) * tw] = np.rint(tile).astype(np.uint8)
    else:
        cam = fit_camera(scene.points, view, aspect=(width - 2 * bar_w) / height)
        out = renderer.draw(scene, cam, width, height, supersample=supersample, shading=shading)
    if has_bar:
        draw_colorbar(out, scene.colorbar, width - bar_w, bar_w)
    return out


def render_views(scene: Scene, views: tuple[str, ...], **kw: Any) -> dict[str, NDArray[np.uint8]]:
    """:func:`render_scene` for several views."""
    return {v: render_scene(scene, view=v, **kw) for v in views}
