"""Views: the named camera directions, a perspective camera fitted to a point set, and the head light."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import PreconditionError
from toolkit.pictures.vectors import unit

__all__ = ["VIEWS", "ALL_VIEWS", "Camera", "bounding_sphere", "fit_camera", "shade"]

#: view name -> (direction from the target to the eye, up vector); +y is up, +z faces the viewer
VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "back": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "left": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "right": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
    "bottom": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    "iso": ((1.0, 0.8, 1.0), (0.0, 1.0, 0.0)),
}
#: the views tiled 2 × 2 by ``view="all"``
ALL_VIEWS = ("front", "right", "back", "top")


@dataclass(frozen=True)
class Camera:
    """A perspective camera: ``eye`` looks at ``center`` with ``up``; ``fov`` vertical, degrees."""

    eye: tuple[float, float, float]
    center: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float

    def basis(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        eye, center = np.asarray(self.eye), np.asarray(self.center)
        f = unit(center - eye)
        r = unit(np.cross(f, np.asarray(self.up)))
        return r, np.cross(r, f), f

    def project(self, points: NDArray[np.float64], width: int, height: int):
        """Pixel coordinates (x right, y down, pixel centres at +0.5) and view depth of ``points``."""
        r, u, f = self.basis()
        d = np.asarray(points, np.float64) - np.asarray(self.eye)
        z = d @ f
        focal = 0.5 * height / math.tan(math.radians(self.fov) / 2.0)
        zs = np.where(z > 1e-12, z, 1e-12)
        return 0.5 * width + focal * (d @ r) / zs, 0.5 * height - focal * (d @ u) / zs, z


def bounding_sphere(points: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Centre (the bounding box's) and radius of a sphere holding ``points`` (n, 3)."""
    p = np.asarray(points, np.float64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    center = 0.5 * (lo + hi)
    return center, float(np.linalg.norm(p - center, axis=1).max()) or 1.0


def fit_camera(
    points: NDArray[np.float64] | None,
    view: str = "front",
    *,
    aspect: float = 4 / 3,
    fov: float = 30.0,
    margin: float = 1.06,
    bounds: tuple[NDArray[np.float64], float] | None = None,
) -> Camera:
    """A camera from ``view`` (see :data:`VIEWS`) whose frustum holds the bounding sphere of ``points``.

    Parameters
    ----------
    points : (n, 3) float64
    view : str
        A key of :data:`VIEWS`.
    aspect : float
        Width / height of the image.
    fov : float
        Vertical field of view in degrees.
    margin : float
        Extra room around the bounding sphere (1 = touching).
    bounds : (center, radius), optional
        :func:`bounding_sphere` of ``points``, when already computed (several views of one scene).
    """
    if view not in VIEWS:
        raise PreconditionError(f"render: view = {view!r}: must be one of {', '.join(VIEWS)}, all")
    center, radius = bounding_sphere(points) if bounds is None else bounds
    half_v = math.radians(fov) / 2.0
    half = min(half_v, math.atan(math.tan(half_v) * aspect))
    dist = radius * margin / math.sin(half)
    direction, up = VIEWS[view]
    eye = center + dist * unit(np.asarray(direction, np.float64))
    return Camera(tuple(eye.tolist()), tuple(center.tolist()), up, fov)


def shade(
    colors: NDArray[np.float64], normals: NDArray[np.float64], camera: Camera, ambient: float = 0.35
) -> NDArray[np.float64]:
    """Bake a two-sided Lambert head light (slightly above-left of the eye) into ``colors``."""
    r, u, f = camera.basis()
    light = unit(-f + 0.35 * u - 0.25 * r)
    lam = np.abs(np.asarray(normals, np.float64) @ light)
    return np.clip(colors * (ambient + (1.0 - ambient) * lam)[:, None], 0.0, 1.0)
