"""Distortion measures of a spherical parameterization (vectorised numpy).

A spherical parameterization gives each vertex ``i`` of a closed genus-0 surface
``(vertices, faces)`` a unit vector ``sphere[i]``. Every measure compares a surface
triangle with its *chord* triangle on the sphere mesh (the flat triangle spanned by
the three sphere points), as in the paper:

* angle distortion: mean over all ``3 F`` corners of ``|θ - θ*|`` (radians);
* area distortion: ``Σ_i |A_i / ΣA - A*_i / ΣA*|`` (0 ideal, at most 2);
* flips: faces with ``det(s_a, s_b, s_c) <= 0``;
* solid-angle ratio: total signed solid angle of the spherical triangles over 4π
  (1 for a bijective map);
* L2 / L∞ stretch of the map sphere → surface (Sander et al. 2001), surface-area
  weighted and normalised by the total areas as in Praun & Hoppe 2003 so 1 is ideal;
* conformal dilatation ``σ1 / σ2`` of the same map (1 ideal) and statistics of the
  per-face log area ratio ``log((A*/ΣA*) / (A/ΣA))``;
* :func:`sampling_estimate`: an estimate of what a uniform sampling of the sphere pays when the
  surface is rebuilt piecewise linearly (stretch weighted by the variation of the normals,
  after Sander et al. 2002's signal-specialized stretch).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.triangles import flipped_faces, vertex_normals

__all__ = ["distortion", "corner_angles", "face_area_ratio", "solid_angle_ratio", "sampling_estimate"]


def corner_angles(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Interior angles (radians) at the three corners of every triangle.

    Parameters
    ----------
    points : (n_vertices, 3) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces, 3) float64
        Column k is the angle at corner k; computed with ``atan2(|a×b|, a·b)`` (stable
        near 0 and π).
    """
    return _angles_and_double_areas(points, faces)[0]


def _angles_and_double_areas(
    points: NDArray[np.float64], faces: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Corner angles and twice the triangle areas: ``|a×b|`` is the same at every corner."""
    p = np.take(points, faces, axis=0)
    e = [p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]]  # edge k: corner k -> k+1
    c = np.cross(e[0], e[1])
    cr = np.sqrt(np.einsum("ij,ij->i", c, c))
    out = np.empty(faces.shape, np.float64)
    for k in range(3):
        # corner k: a = e_k, b = -e_{k+2}
        out[:, k] = np.arctan2(cr, -np.einsum("ij,ij->i", e[k], e[(k + 2) % 3]))
    return out, cr


def face_area_ratio(vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-face normalised area ratio ``(A*/ΣA*) / (A/ΣA)`` of chord triangle over surface triangle.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions.
    faces : (n_faces, 3) int64
    sphere : (n_vertices, 3) float64
        Sphere position of every vertex.

    Returns
    -------
    (n_faces,) float64
        1 where the map keeps relative area; 0, inf or NaN for degenerate faces.
    """
    faces = np.asarray(faces, np.int64)
    area_v = 0.5 * _angles_and_double_areas(np.asarray(vertices, np.float64), faces)[1]
    area_s = 0.5 * _angles_and_double_areas(np.asarray(sphere, np.float64), faces)[1]
    return _area_ratio(area_v, area_s)


def _area_ratio(area_v: NDArray[np.float64], area_s: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(area_s / Σarea_s) / (area_v / Σarea_v)`` without warnings for degenerate faces."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return (area_s / area_s.sum()) / (area_v / area_v.sum())


def solid_angle_ratio(sphere: NDArray[np.float64], faces: NDArray[np.int64]) -> float:
    """Total signed solid angle of the spherical triangles divided by 4π (1 for a valid map).

    Uses Van Oosterom & Strackee's formula on the normalised sphere positions.
    """
    s = np.asarray(sphere, np.float64)
    s = s / np.linalg.norm(s, axis=1, keepdims=True)
    a, b, c = (np.take(s, faces[:, k], axis=0) for k in range(3))
    # the determinant of toolkit.triangles.det3 in einsum form: its rounding differs from
    # det3's in the last bit, which would change the reported ratio's last digit
    det = np.einsum("ij,ij->i", a, np.cross(b - a, c - a))
    den = 1.0 + np.einsum("ij,ij->i", a, b) + np.einsum("ij,ij->i", b, c) + np.einsum("ij,ij->i", c, a)
    return float(2.0 * np.arctan2(det, den).sum() / (4.0 * np.pi))


def _singular_values(
    param: NDArray[np.float64], surface: NDArray[np.float64], faces: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Singular values (Γ ≥ γ) of the affine map parameter triangle → surface triangle.

    Returns ``(big, small, param_area)``; parameter triangles are laid out in a local 2D
    frame (so a chord triangle in 3D works), their area is unsigned.
    """
    q = np.take(param, faces, axis=0)
    e1 = q[:, 1] - q[:, 0]
    e2 = q[:, 2] - q[:, 0]
    l1 = np.linalg.norm(e1, axis=1)
    safe_l1 = np.where(l1 > 0, l1, 1.0)
    u = e1 / safe_l1[:, None]
    s2, s3 = l1, np.einsum("ij,ij->i", e2, u)
    t3 = np.linalg.norm(np.cross(u, e2), axis=1)
    # local coordinates: q1 = (0, 0), q2 = (s2, 0), q3 = (s3, t3)
    area2 = s2 * t3  # 2 × area
    safe = np.where(area2 > 0, area2, np.inf)
    p = np.take(surface, faces, axis=0)
    # Sander et al. 2001: S_s, S_t partial derivatives (t1 = t2 = 0, s1 = 0)
    ss = (p[:, 0] * (0.0 - t3)[:, None] + p[:, 1] * t3[:, None]) / safe[:, None]
    st = (p[:, 0] * (s3 - s2)[:, None] + p[:, 1] * (0.0 - s3)[:, None] + p[:, 2] * s2[:, None]) / safe[:, None]
    a = np.einsum("ij,ij->i", ss, ss)
    b = np.einsum("ij,ij->i", ss, st)
    c = np.einsum("ij,ij->i", st, st)
    root = np.sqrt(np.maximum((a - c) ** 2 + 4.0 * b * b, 0.0))
    big = np.sqrt(np.maximum(0.5 * (a + c + root), 0.0))
    small = np.sqrt(np.maximum(0.5 * (a + c - root), 0.0))
    big = np.where(area2 > 0, big, np.inf)
    small = np.where(area2 > 0, small, 0.0)
    return big, small, 0.5 * area2


def distortion(vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere: NDArray[np.float64]) -> dict[str, Any]:
    """All distortion measures of the spherical parameterization ``sphere`` of a surface.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions.
    faces : (n_faces, 3) int64
        Triangles, counter-clockwise seen from outside.
    sphere : (n_vertices, 3) float64
        Unit-sphere position of every vertex.

    Returns
    -------
    dict
        ``angle`` (mean |θ-θ*|, radians), ``area`` (Σ|A/ΣA - A*/ΣA*|), ``flips`` (int),
        ``solid_angle_ratio``, ``stretch_l2``, ``stretch_linf`` (normalised, 1 ideal),
        ``dilatation_mean``, ``dilatation_max`` (σ1/σ2 of the map, 1 ideal),
        ``log_area_mean``, ``log_area_std``, ``log_area_min``, ``log_area_max``.
        All values are plain Python floats / ints.
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    S = np.asarray(sphere, np.float64)
    theta, area_v = _angles_and_double_areas(V, F)
    theta_s, area_s = _angles_and_double_areas(S, F)
    angle = float(np.abs(theta - theta_s).mean())
    area_v, area_s = 0.5 * area_v, 0.5 * area_s
    nv = area_v / area_v.sum()
    ns = area_s / area_s.sum()
    area = float(np.abs(nv - ns).sum())
    flips = int(flipped_faces(S, F).sum())

    big, small, param_area = _singular_values(S, V, F)
    total_param, total_surf = param_area.sum(), area_v.sum()
    norm = np.sqrt(total_param / total_surf)  # Praun-Hoppe: scale so an isometry up to scale gives 1
    with np.errstate(over="ignore", invalid="ignore"):
        l2_t = (big**2 + small**2) / 2.0
        l2 = float(np.sqrt((l2_t * area_v).sum() / total_surf) * norm)
        linf = float(big.max() * norm)
        dil = np.where(small > 0, big / np.where(small > 0, small, 1.0), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        logr = np.log(_area_ratio(area_v, area_s))
    finite = np.isfinite(logr)
    lr = logr[finite] if finite.any() else np.zeros(1)
    return {
        "angle": angle,
        "area": area,
        "flips": flips,
        "solid_angle_ratio": solid_angle_ratio(S, F),
        "stretch_l2": l2,
        "stretch_linf": linf,
        "dilatation_mean": float(np.mean(dil[np.isfinite(dil)])) if np.isfinite(dil).any() else float("inf"),
        "dilatation_max": float(dil.max()),
        "log_area_mean": float(lr.mean()),
        "log_area_std": float(lr.std()),
        "log_area_min": float(lr.min()),
        "log_area_max": float(lr.max()),
    }


def sampling_estimate(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    sphere: NDArray[np.float64],
    normals: NDArray[np.float64] | None = None,
) -> float:
    """Estimate of the reconstruction error of a uniformly sampled map, relative to the round sphere.

    A piecewise-linear rebuild from samples a parameter distance ``δ`` apart deviates from
    the surface by about ``|dN| |dX| δ²``: the sample spacing on the surface (the map's
    stretch ``|dX|``) times how fast the normals turn over it (``|dN|``). Per face, with the
    RMS singular values of the chord triangle → surface map (``ℓ_X``, area-normalised as the
    L2 stretch) and of the chord triangle → linearly interpolated vertex normals (``ℓ_N``,
    normalised to the unit sphere's area), the estimate is ``sqrt(Σ A ℓ_X² ℓ_N² / Σ A)`` over
    surface areas ``A``: 1 for the round sphere's identity map, lower is better. It weighs
    stretch where the surface bends (Sander et al. 2002's signal-specialized stretch with the
    normals as the signal), which mean stretch alone does not.

    Parameters
    ----------
    vertices, faces, sphere : arrays
        As for :func:`distortion`.
    normals : (n_vertices, 3) float64, optional
        Unit vertex normals; default the area-weighted ones.

    Returns
    -------
    float
        ``inf`` when a chord triangle is degenerate.
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    S = np.asarray(sphere, np.float64)
    N = vertex_normals(V, F) if normals is None else np.asarray(normals, np.float64)
    bx, sx, param_area = _singular_values(S, V, F)
    bn, sn, _ = _singular_values(S, N, F)
    area_v = 0.5 * _angles_and_double_areas(V, F)[1]
    total_param, total_surf = param_area.sum(), area_v.sum()
    with np.errstate(over="ignore", invalid="ignore"):
        lx2 = (bx**2 + sx**2) / 2.0 * (total_param / total_surf)
        ln2 = (bn**2 + sn**2) / 2.0 * (total_param / (4.0 * np.pi))
        value = np.sqrt((area_v * lx2 * ln2).sum() / total_surf)
    return float(value) if np.isfinite(value) else float("inf")
