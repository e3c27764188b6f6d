"""Maps between the plane and the unit sphere: stereographic charts, the two-hemisphere lift, Möbius boosts.

A hemisphere map puts each half of a surface in the unit disk; :func:`lift_halves` lifts
half 0 to the north and half 1 to the south hemisphere by inverse stereographic projection,
so that the shared seam lands on the equator. :func:`stereo_project` is the inverse chart,
:func:`mobius_boost` the sphere automorphisms that the area normalisation searches, and
:func:`seam_arc_angles` the equator angles of a seam loop, :func:`normal_alignment` the rotation that
turns a finished map so its sphere points follow the surface normals (Praun & Hoppe's orientation).
:func:`mobius_area_normalize` applies the boost that minimises the area distortion, and
:func:`puncture_map` is the harmonic map of a surface with one face removed, lifted to the
sphere (the start of ``choi_conformal`` and ``saba_embedding``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.sparse.linalg import splu

from toolkit.operators import cotan_laplacian
from toolkit.triangles import flipped_faces, triangle_areas, unit

__all__ = [
    "stereo_lift",
    "stereo_project",
    "lift_halves",
    "mobius_boost",
    "seam_arc_angles",
    "normal_alignment",
    "mobius_area_normalize",
    "most_regular_face",
    "dirichlet_complex",
    "south_lift",
    "puncture_map",
]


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
    r2 = (uv**2).sum(axis=1)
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


def normal_alignment(
    sphere: NDArray[np.float64], normals: NDArray[np.float64], weights: NDArray[np.float64]
) -> tuple[NDArray[np.float64], float, float]:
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


def mobius_area_normalize(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    sphere: NDArray[np.float64],
    *,
    max_evaluations: int = 30,
    sample_faces: int = 5000,
) -> tuple[NDArray, dict]:
    """Apply the Möbius boost of the sphere that minimises the area distortion.

    Nelder-Mead over the boost vector ``a`` (``|a| < 0.9``) of
    :func:`toolkit.spheremaps.mobius_boost`. The energy is evaluated on a fixed
    strided sample of at most about ``sample_faces`` faces (deterministic; the boost is a
    smooth 3-parameter map, so the sample's optimum is the full mesh's to within the
    measuring noise). Chord triangles are not exactly preserved by a Möbius map, so if
    the best boost flips a face it is halved until none does.

    Returns
    -------
    sphere : (n_vertices, 3) float64
    info : dict
        ``boost`` (3,) list, ``area_before``, ``area_after`` (on all faces).
    """
    step = max(1, int(np.ceil(len(faces) / max(sample_faces, 1))))
    Fs = faces[::step]
    used, Fl = np.unique(Fs, return_inverse=True)
    Fl = Fl.reshape(Fs.shape)
    Ss = sphere[used]

    a3 = triangle_areas(vertices, faces)

    def full_energy(S):
        s = triangle_areas(S, faces)
        return float(np.abs(a3 / a3.sum() - s / s.sum()).sum())

    A = triangle_areas(vertices, Fs)
    A = A / A.sum()

    def energy(a):
        a = np.asarray(a)
        if a @ a >= 0.81:
            return 10.0 + float(a @ a)
        s = triangle_areas(mobius_boost(Ss, a), Fl)
        return float(np.abs(A - s / s.sum()).sum())

    e0 = energy(np.zeros(3))
    res = minimize(
        energy,
        np.zeros(3),
        method="Nelder-Mead",
        options={
            "maxfev": max_evaluations,
            "xatol": 1e-4,
            "fatol": 1e-6,
            "initial_simplex": np.vstack([np.zeros(3), 0.05 * np.eye(3)]),
        },
    )
    a = np.asarray(res.x) if res.fun < e0 else np.zeros(3)
    out = sphere
    for _ in range(30):
        if not a.any():
            break
        out = mobius_boost(sphere, a)
        if not flipped_faces(out, faces).any():
            break
        a = 0.5 * a
        out = sphere
    else:
        a, out = np.zeros(3), sphere
    before = full_energy(sphere)
    after = full_energy(out) if a.any() else before
    return out, {"boost": [float(x) for x in a], "area_before": before, "area_after": after}


def most_regular_face(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> int:
    """Index of the face whose edge lengths are closest to equal (Choi's "big triangle")."""
    p = vertices[faces]
    e = np.stack(
        [
            np.linalg.norm(p[:, 1] - p[:, 2], axis=1),
            np.linalg.norm(p[:, 0] - p[:, 2], axis=1),
            np.linalg.norm(p[:, 0] - p[:, 1], axis=1),
        ],
        axis=1,
    )
    s = e.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        reg = np.abs(e / s - 1.0 / 3.0).sum(axis=1)
    reg = np.where(np.isfinite(reg), reg, np.inf)
    return int(np.argmin(reg))


def dirichlet_complex(L: sp.csr_matrix, fixed: NDArray[np.int64], values: NDArray[np.complex128]) -> NDArray:
    """Solve ``L z = 0`` on the free vertices for a complex ``z`` fixed to ``values`` at ``fixed``."""
    n = L.shape[0]
    free = np.ones(n, bool)
    free[fixed] = False
    fr = np.flatnonzero(free)
    A = L[fr][:, fr].tocsc()
    rhs = -(L[fr][:, fixed] @ values)
    lu = splu(A)
    z = np.zeros(n, np.complex128)
    z[fixed] = values
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite solve is caught by the callers
        z[fr] = lu.solve(rhs.real) + 1j * lu.solve(rhs.imag)
    return z


def south_lift(z: NDArray[np.complex128]) -> NDArray[np.float64]:
    """Inverse stereographic projection with the origin at the south pole (Choi's convention)."""
    r2 = np.abs(z) ** 2
    return np.column_stack([2 * z.real, 2 * z.imag, r2 - 1.0]) / (1.0 + r2)[:, None]


def puncture_map(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], *, weights: str = "cotan", face: int | None = None
) -> tuple[NDArray[np.float64], int]:
    """Steps 1-2: the punctured-disk harmonic map lifted to the sphere (removed face at the north).

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    weights : {'cotan', 'uniform'}
        Cotangent (conformal, Choi) or uniform spring weights (Tutte: every face keeps its
        orientation in the plane, the start of ``saba_embedding``).
    face : int, optional
        The removed face; default :func:`most_regular_face`.

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Unit vectors (not checked for flips).
    face : int
        The removed face.
    """
    V, F = vertices, faces
    n = len(V)
    big = most_regular_face(V, F) if face is None else int(face)
    p1, p2, p3 = (int(x) for x in F[big])
    if weights == "cotan":
        L = cotan_laplacian(V, F)
    else:
        i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
        j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
        W = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
        W = ((W + W.T) > 0).astype(np.float64)
        L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
    a, b = V[p2] - V[p1], V[p3] - V[p1]
    la, lb = np.linalg.norm(a), np.linalg.norm(b)
    sin1 = np.linalg.norm(np.cross(a, b)) / (la * lb)
    ratio = 1.0 / la
    y3 = lb * sin1 * ratio
    x3 = np.sqrt(max((lb * ratio) ** 2 - y3**2, 0.0)) * (1.0 if a @ b >= 0 else -1.0)
    fixed = np.array([p1, p2, p3])
    z = dirichlet_complex(L, fixed, np.array([0.0, 1.0, x3 + 1j * y3]))
    z = z - z.mean()
    S = south_lift(z)
    # the code's "optimal big triangle size": balance the removed (north) face and the southernmost one
    w = (S[:, 0] + 1j * S[:, 1]) / (1.0 + S[:, 2])
    order = np.argsort(np.abs(z[F]).sum(axis=1))
    inner = int(order[0] if order[0] != big else order[1])
    north = np.abs(z[F[big]] - z[np.roll(F[big], -1)]).mean()
    south = np.abs(w[F[inner]] - w[np.roll(F[inner], -1)]).mean()
    if north > 0 and np.isfinite(south) and south > 0:
        z = z * np.sqrt(north * south) / north
    return south_lift(z), big
