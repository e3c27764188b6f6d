"""Drawing a scene with Open3D's offscreen (Filament, EGL surfaceless) renderer.

Open3D is imported when the backend is created, not with this module: the import is slow
and most callers never draw with it. Open3D allows one offscreen renderer per process, so
the backend keeps one and re-creates it only when the frame size changes.
"""

from __future__ import annotations

import gc

import numpy as np
from numpy.typing import NDArray

from toolkit.pictures.camera import Camera
from toolkit.pictures.colormaps import BACKGROUND
from toolkit.pictures.scenes import Scene

__all__ = ["Open3DBackend"]


class Open3DBackend:
    """Unlit Filament drawing of the surface (vertex colours as given) and its lines."""

    name = "open3d"

    def __init__(self) -> None:
        from toolkit.open3d_support import o3d

        self.o3d = o3d()
        self.rendering = self.o3d.visualization.rendering
        self._renderer = None
        self._size: tuple[int, int] | None = None

    def _get(self, width: int, height: int):
        if self._size != (width, height):
            if self._renderer is not None:  # Open3D allows one renderer: release before making another
                self._renderer = None
                gc.collect()
            from toolkit.native import captured_fds

            with captured_fds((1, 2)):  # Filament prints its start-up banner natively
                r = self.rendering.OffscreenRenderer(width, height)
            r.scene.view.set_post_processing(False)  # no tone mapping: colours come out as given
            r.scene.set_background([*BACKGROUND, 1.0])
            self._renderer, self._size = r, (width, height)
        return self._renderer

    def draw(
        self,
        scene: Scene,
        colors: NDArray[np.float64],
        camera: Camera,
        width: int,
        height: int,
        ss: int,
        lines: NDArray[np.float64] | None,
    ) -> NDArray[np.uint8]:
        o3d = self.o3d
        r = self._get(width, height)
        r.scene.clear_geometry()
        tm = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(np.array(scene.points, np.float64)),
            o3d.utility.Vector3iVector(np.array(scene.triangles, np.int32)),
        )
        tm.vertex_colors = o3d.utility.Vector3dVector(np.array(colors, np.float64))
        mat = self.rendering.MaterialRecord()
        mat.shader = "defaultUnlit"
        r.scene.add_geometry("surface", tm, mat)
        if lines is not None and len(lines):
            ls = o3d.geometry.LineSet(
                o3d.utility.Vector3dVector(np.array(lines.reshape(-1, 3), np.float64)),
                o3d.utility.Vector2iVector(np.arange(2 * len(lines), dtype=np.int32).reshape(-1, 2)),
            )
            ls.paint_uniform_color(list(scene.line_color))
            lm = self.rendering.MaterialRecord()
            lm.shader = "unlitLine"
            lm.line_width = float(scene.line_width * ss)
            r.scene.add_geometry("lines", ls, lm)
        r.setup_camera(
            float(camera.fov),
            np.asarray(camera.center, np.float32),
            np.asarray(camera.eye, np.float32),
            np.asarray(camera.up, np.float32),
        )
        return np.asarray(r.render_to_image())[..., :3]  # uint8: the renderer box-filters it in integers
