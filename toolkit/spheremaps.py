"""Maps between the plane and the unit sphere: stereographic charts, the two-hemisphere lift, Möbius boosts.

A hemisphere map puts each half of a surface in the unit disk; :func:`lift_halves` lifts
half 0 to the north and half 1 to the south hemisphere by inverse stereographic projection,
so that the shared seam lands on the equator. :func:`stereo_project` is the inverse chart,
:func:`mobius_boost` the sphere automorphisms that the area normalisation searches, and
:func:`seam_arc_angles` the equator angles of a seam loop, :func:`normal_alignment` the rotation that
turns a finished map so its sphere points follow the surface normals (Praun & Hoppe's orientation).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from toolkit.triangles import unit

__all__ = ["stereo_lift", "stereo_project", "lift_halves", "mobius_boost", "seam_arc_angles", "normal_alignment"]


def stereo_lift(uv: NDArray[np.float64], south: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Inverse stereographic projection from the equatorial plane.

    north: ``(u, v) ↦ (2u, 2v, 1 - r²)/(1 + r²)``; south: ``(2u, 2v, r² - 1)/(1 + r²)``.

    Parameters
    ----------
    uv : (n, 2) float64
        Plane positions (the unit disk maps onto a hemisphere).
    south : (n,) bool
        Rows lifted to the southern hemisphere.

    Returns
    -------
    (n, 3) float64
        Unit vectors.
    """
    r2 = (uv ** 2).sum(axis=1)
    z = np.where(south, r2 - 1.0, 1.0 - r2)
    out = np.column_stack([2 * uv[:, 0], 2 * uv[:, 1], z]) / (1.0 + r2)[:, None]
    return out


def stereo_project(points: NDArray[np.float64], south: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Inverse of :func:`stereo_lift` (the north chart projects from the south pole and vice versa).

    Parameters
    ----------
    points : (n, 3) float64
        Unit vectors.
    south : (n,) bool
        Rows in the southern chart.

    Returns
    -------
    (n, 2) float64
    """
    z = np.where(south, -points[:, 2], points[:, 2])
    return points[:, :2] / (1.0 + z)[:, None]


def lift_halves(uv: NDArray[np.float64], south: NDArray[np.bool_], seam: NDArray[np.bool_]) -> NDArray[np.float64]:
    """:func:`stereo_lift` with the seam vertices snapped exactly onto the equator.

    Parameters
    ----------
    uv : (n, 2) float64
        Disk positions of both halves.
    south : (n,) bool
        Vertices of half 1 off the seam.
    seam : (n,) bool

    Returns
    -------
    (n, 3) float64
        Unit vectors; seam rows have ``z = 0``.
    """
    S = stereo_lift(uv, south)
    S[seam, :2] = unit(uv[seam])
    S[seam, 2] = 0.0
    return S


def mobius_boost(points: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    """The sphere automorphism of the ball Möbius map sending ``a`` (|a| < 1) to the origin.

    ``T_a(x) = ((1 - |a|²)(x - a) - |x - a|² a) / (1 - 2 a·x + |a|²)`` for unit ``x``;
    conformal and orientation preserving (with rotations, these are all Möbius maps of
    the sphere; rotations do not change any distortion measure).

    Parameters
    ----------
    points : (n, 3) float64
        Unit vectors.
    a : (3,) float64
        The boost vector, ``|a| < 1``.

    Returns
    -------
    (n, 3) float64
        Unit vectors.
    """
    a = np.asarray(a, np.float64)
    a2 = float(a @ a)
    xa = points @ a
    diff = points - a
    num = (1.0 - a2) * diff - (diff * diff).sum(axis=1, keepdims=True) * a
    out = num / (1.0 - 2.0 * xa + a2)[:, None]
    return unit(out)


def seam_arc_angles(vertices: NDArray[np.float64], loop: NDArray[np.int64]) -> NDArray[np.float64]:
    """Equator angles of a seam loop proportional to its 3D arc length.

    ``θ_k = 2π · (arc length up to loop vertex k) / (loop length)``, ``θ_0 = 0``.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    loop : (L,) int64
        The seam vertices in loop order.

    Returns
    -------
    (L,) float64
        Strictly increasing angles in [0, 2π), radians.
    """
    p = vertices[loop]
    seg = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    seg = np.maximum(seg, 1e-12 * max(seg.max(), 1e-300))
    cum = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    return 2.0 * np.pi * cum / seg.sum()


def normal_alignment(sphere: NDArray[np.float64], normals: NDArray[np.float64],
                     weights: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, float]:
    """The rotation ``R`` maximising the weighted mean of ``normals[i] · (R sphere[i])``.

    A weighted Kabsch fit (orthogonal Procrustes with ``det R = +1``) of the sphere points
    to the unit vertex normals. Praun & Hoppe turn their finished spherical map this way:
    the sampling domains (octahedron, icosahedron) then meet the surface with their faces
    roughly facing where the surface faces. A rotation changes no distortion measure and
    flips no face.

    Parameters
    ----------
    sphere : (n, 3) float64
        Unit sphere points.
    normals : (n, 3) float64
        Unit vertex normals.
    weights : (n,) float64
        Non-negative weights (vertex areas).

    Returns
    -------
    rotation : (3, 3) float64
        Proper rotation; apply as ``sphere @ rotation.T``.
    score_before, score_after : float
        Weighted mean of ``normals · sphere`` before and after the rotation (1 ideal).
    """
    S = np.asarray(sphere, np.float64)
    N = np.asarray(normals, np.float64)
    w = np.asarray(weights, np.float64)
    total = float(w.sum())
    if not total > 0:
        return np.eye(3), 0.0, 0.0
    H = (S * w[:, None]).T @ N  # Σ w s nᵀ
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    before = float(np.einsum("ij,ij,i->", S, N, w) / total)
    after = float(np.einsum("ij,ij,i->", S @ R.T, N, w) / total)
    return R, before, after
