"""Triangle primitives: orientation determinants, areas, normals and unit vectors.

Every function is row-wise over a batch of triangles, given either as ``points[faces]``
(``points`` (n_vertices, 2 or 3) float64, ``faces`` (n_faces, 3) int64) or as three corner
arrays ``a, b, c`` (n, 3) float64. The determinants and areas are written out per
component on coordinate rows: this is the one place that arithmetic lives, and every
caller gets the same bits.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "det3",
    "sphere_dets",
    "flipped_faces",
    "disk_dets",
    "area3",
    "triangle_areas",
    "log_area_min",
    "face_cross",
    "face_normals",
    "vertex_normals",
    "unit",
]


def _corner_rows(points: NDArray[np.float64], faces: NDArray[np.int64]):
    """The three corners of every face as (3, n_faces) coordinate rows (one gather per corner).

    ``np.take`` along the rows of the transposed points: the same values as ``P[:, idx]``,
    which numpy gathers a few times slower.
    """
    P = np.ascontiguousarray(points.T)
    return tuple(np.take(P, faces[:, k], axis=1) for k in range(3))


def _det_rows(a, b, c):
    """:func:`det3` on coordinate rows: ``a``, ``b``, ``c`` are (3, n)."""
    u0, u1, u2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    v0, v1, v2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    return a[0] * (u1 * v2 - u2 * v1) + a[1] * (u2 * v0 - u0 * v2) + a[2] * (u0 * v1 - u1 * v0)


def _area_rows(a, b, c):
    """:func:`area3` on coordinate rows: ``a``, ``b``, ``c`` are (3, n)."""
    u0, u1, u2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    v0, v1, v2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    return 0.5 * np.sqrt((u1 * v2 - u2 * v1) ** 2 + (u2 * v0 - u0 * v2) ** 2 + (u0 * v1 - u1 * v0) ** 2)


def det3(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise ``det(a, b, c)``, computed as ``a · ((b - a) × (c - a))``.

    Identical in exact arithmetic to ``a · (b × c)`` but accurate for tiny triangles on the
    unit sphere: the rounding error scales with the edge lengths, not with ``|a| = 1``.

    Parameters
    ----------
    a, b, c : (n, 3) float64
        The corners of ``n`` triangles.

    Returns
    -------
    (n,) float64
        Positive when ``(a, b, c)`` turns counter-clockwise seen from outside the origin.
    """
    return _det_rows(a.T, b.T, c.T)


def sphere_dets(sphere: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """:func:`det3` of every face's corners on the sphere (> 0: positively oriented).

    Parameters
    ----------
    sphere : (n_vertices, 3) float64
        Sphere positions (unit vectors).
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces,) float64
    """
    return _det_rows(*_corner_rows(sphere, faces))


def flipped_faces(sphere: ArrayLike, faces: ArrayLike) -> NDArray[np.bool_]:
    """Mask of faces with ``det(s_a, s_b, s_c) <= 0`` (flipped or degenerate on the sphere).

    The one flip test of the toolkit: :func:`sphere_dets` ``<= 0`` (NaN counts as flipped).
    Zero faces flagged means a valid, outward oriented spherical parameterization.

    Parameters
    ----------
    sphere : (n_vertices, 3) float64
        Sphere positions (unit vectors).
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces,) bool
    """
    return ~(sphere_dets(np.asarray(sphere, np.float64), np.asarray(faces, np.int64)) > 0)


def disk_dets(uv: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Twice the signed area of every planar triangle (> 0: counter-clockwise).

    Parameters
    ----------
    uv : (n_vertices, 2) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces,) float64
    """
    a, b, c = (np.take(uv, faces[:, k], axis=0) for k in range(3))
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def area3(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise area ``½ |(b - a) × (c - a)|`` of the triangles ``(a, b, c)``.

    Parameters
    ----------
    a, b, c : (n, 3) float64
        The corners of ``n`` triangles.

    Returns
    -------
    (n,) float64
        Unsigned areas, in squared units of the input.
    """
    return _area_rows(a.T, b.T, c.T)


def triangle_areas(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Area of every flat triangle of ``points[faces]`` (chord triangles for sphere points).

    Parameters
    ----------
    points : (n_vertices, 3) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces,) float64
        Unsigned areas, in squared units of ``points``; bit-identical to :func:`area3` of
        the gathered corners.
    """
    return _area_rows(*_corner_rows(points, faces))


def log_area_min(vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere: NDArray[np.float64]) -> float:
    """Smallest ``log((A*/ΣA*) / (A/ΣA))`` over the faces: the most squeezed face's area share.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions (areas ``A``).
    faces : (n_faces, 3) int64
    sphere : (n_vertices, 3) float64
        Sphere positions (chord areas ``A*``).

    Returns
    -------
    float
        Natural log; 0 for an area-preserving map, very negative where a part collapses.
    """
    a3, s = triangle_areas(vertices, faces), triangle_areas(sphere, faces)
    with np.errstate(divide="ignore"):
        return float(np.min(np.log(np.maximum(s / s.sum(), 1e-300) / np.maximum(a3 / a3.sum(), 1e-300))))


def face_cross(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Unnormalised face normals ``(b - a) × (c - a)``: direction by orientation, length = 2 × area.

    Parameters
    ----------
    points : (n_vertices, 3) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces, 3) float64
    """
    a, b, c = (np.take(points, faces[:, k], axis=0) for k in range(3))
    return np.cross(b - a, c - a)


def face_normals(
    points: NDArray[np.float64], faces: NDArray[np.int64], cross: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Unit face normals (zero for degenerate faces).

    Parameters
    ----------
    points : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    cross : (n_faces, 3) float64, optional
        :func:`face_cross` of the same triangles, when already computed.

    Returns
    -------
    (n_faces, 3) float64
    """
    return unit(face_cross(points, faces) if cross is None else cross)


def vertex_normals(
    points: NDArray[np.float64], faces: NDArray[np.int64], cross: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """Area-weighted unit vertex normals: the normalised sum of the incident :func:`face_cross`.

    Parameters
    ----------
    points : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    cross : (n_faces, 3) float64, optional
        :func:`face_cross` of the same triangles, when already computed.

    Returns
    -------
    (n_vertices, 3) float64
        Zero for isolated vertices (and where the incident normals cancel).
    """
    c = face_cross(points, faces) if cross is None else cross
    acc = np.zeros((len(points), 3))
    for k in range(3):
        np.add.at(acc, faces[:, k], c)
    return unit(acc)


def unit(x: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    """``x / |x|`` along ``axis``; zero vectors stay zero (no NaN).

    Parameters
    ----------
    x : (..., d) float64
    axis : int, optional
        The vector axis. Default the last.

    Returns
    -------
    float64 array of the shape of ``x``
    """
    x = np.asarray(x, np.float64)
    length = np.linalg.norm(x, axis=axis, keepdims=True)
    return np.divide(x, length, out=np.zeros_like(x), where=length > 0)
