"""Flip-free sphere maps without a seam, for meshes too small to cut into two disks.

A tetrahedron has no seam loop that splits it into two disks without "ear" triangles
(faces with all three corners on the seam, which land flat on the equator), so the
symmetry method cannot map it. Two seamless maps serve such meshes instead:

* :func:`central_projection` from a point every face looks away from
  (:func:`star_center`: the vertex centroid, else the deepest point of the kernel). It is
  a bijection exactly when every tetrahedron (centre, face) is positively oriented,
  which is checked on the projected points, never assumed;
* :func:`convex_realization` for surfaces no point sees whole: a convex polyhedron with
  the input's connectivity (Tutte's embedding lifted by Maxwell-Cremona), which is
  star-shaped about its own centroid. It exists for every closed genus-0 simplicial
  surface (Steinitz), whatever the input's geometry.

Vertex ``i`` of the input is vertex ``i`` of every output.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import linprog
from scipy.sparse.linalg import spsolve

from toolkit.measures import solid_angle_ratio
from toolkit.triangles import flipped_faces

__all__ = ["star_center", "central_projection", "convex_realization"]


def _cone_volumes(vertices: NDArray[np.float64], faces: NDArray[np.int64], center: NDArray[np.float64]) -> NDArray[np.float64]:
    """Six times the signed volume of the tetrahedron (center, face) for every face."""
    a, b, c = (vertices[faces[:, k]] - center for k in range(3))
    return np.einsum("ij,ij->i", a, np.cross(b, c))


def star_center(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> tuple[NDArray[np.float64], str] | None:
    """A point strictly inside every face's plane (the mesh is star-shaped about it), or None.

    The vertex centroid when every tetrahedron (centroid, face) is positively oriented;
    otherwise the Chebyshev centre of the kernel, the point farthest inside all face
    planes (a linear program in four unknowns), if it passes the same test.

    Returns
    -------
    (center, kind) or None
        ``kind`` is ``"vertex centroid"`` or ``"kernel centre"``; None when the kernel is
        empty (no point sees every face from inside).
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    centroid = V[np.unique(F)].mean(axis=0)
    if (_cone_volumes(V, F, centroid) > 0).all():
        return centroid, "vertex centroid"
    a, b, c = (V[F[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)
    length = np.linalg.norm(normal, axis=1)
    if not (length > 0).all():
        return None  # a degenerate face has no inside
    normal /= length[:, None]
    # maximise t subject to n_f · (a_f - p) >= t for every face f (p inside every plane);
    # t is capped at the mesh's extent so the program stays bounded whatever the input
    extent = float(np.ptp(V[np.unique(F)], axis=0).max())
    res = linprog(
        c=[0.0, 0.0, 0.0, -1.0],
        A_ub=np.c_[normal, np.ones(len(F))],
        b_ub=np.einsum("ij,ij->i", normal, a),
        bounds=[(None, None)] * 3 + [(None, extent)],
        method="highs",
    )
    if res.status != 0 or not res.x[3] > 0:
        return None
    center = np.asarray(res.x[:3], np.float64)
    if not (_cone_volumes(V, F, center) > 0).all():
        return None
    return center, "kernel centre"


def central_projection(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], center: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """The vertices projected radially from ``center`` onto the unit sphere, or None if not a bijection.

    The map is returned only if every face passes the orientation test of
    :func:`toolkit.triangles.flipped_faces` and the faces wrap the sphere exactly once
    (total solid angle 4π); together these make it a bijection onto the sphere.
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    d = V - np.asarray(center, np.float64)
    r = np.linalg.norm(d, axis=1)
    if not (np.isfinite(r).all() and (r > 0).all()):
        return None
    S = d / r[:, None]
    # with no face flipped the solid angles add up to 4π times the winding number, an integer
    if flipped_faces(S, F).any() or round(solid_angle_ratio(S, F)) != 1:
        return None
    return S


def _twin_faces(faces: NDArray[np.int64], n_vertices: int) -> NDArray[np.int64]:
    """Face across edge k (corner k to corner k+1) of every face; -1 where there is none."""
    tails = faces.ravel()
    heads = np.roll(faces, -1, axis=1).ravel()
    key = tails * n_vertices + heads
    order = np.argsort(key)
    want = heads * n_vertices + tails
    pos = np.clip(np.searchsorted(key[order], want), 0, len(key) - 1)
    hit = key[order][pos] == want
    return np.where(hit, order[pos] // 3, -1).reshape(faces.shape)


def convex_realization(faces: NDArray[np.int64], n_vertices: int) -> NDArray[np.float64]:
    """Vertex positions of a convex polyhedron whose faces are ``faces`` (same vertex order).

    Face 0 is pinned to a triangle in the plane and every other vertex is placed at the
    mean of its neighbours (Tutte's embedding: every other face is convex and
    counter-clockwise). The uniform weights are an equilibrium stress, so the
    Maxwell-Cremona lifting turns the embedding into a convex cup whose rim is face 0;
    mirrored so that the faces point outward, it is a convex polyhedron.

    Raises
    ------
    ValueError
        If the faces are not a closed genus-0 simplicial surface with at least four
        vertices, every one of them used (the embedding then folds or is singular).
    """
    F = np.asarray(faces, np.int64)
    n = int(n_vertices)
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    if n < 4 or not used.all():
        raise ValueError(f"needs at least 4 vertices, all in faces ({n} vertices, {int((~used).sum())} unused)")
    twins = _twin_faces(F, n)
    if (twins < 0).any():
        raise ValueError("not closed")
    outer = F[0]
    P = np.zeros((n, 2))
    # the outer face runs clockwise in the plane: it is seen from the side it faces away from
    angles = -2.0 * np.pi * np.arange(3) / 3.0
    P[outer] = np.c_[np.cos(angles), np.sin(angles)]
    e = np.unique(np.sort(np.c_[F.ravel(), np.roll(F, -1, axis=1).ravel()], axis=1), axis=0)
    A = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)).tocsr()
    L = (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()
    free = np.ones(n, bool)
    free[outer] = False
    rhs = -(L[free][:, ~free] @ P[~free])
    P[free] = np.asarray(spsolve(L[free][:, free].tocsc(), rhs)).reshape(-1, 2)
    q = P[F]
    det2 = (q[:, 1, 0] - q[:, 0, 0]) * (q[:, 2, 1] - q[:, 0, 1]) - (q[:, 1, 1] - q[:, 0, 1]) * (q[:, 2, 0] - q[:, 0, 0])
    if not (np.isfinite(det2).all() and (det2[1:] > 0).all()):
        raise ValueError("Tutte's embedding folds: the connectivity is not a simplicial sphere")
    # Maxwell-Cremona: the height over face g is the height over its neighbour f plus
    # w·cross(p_j - p_i, p - p_i) with the sign that bends up across every inner edge i->j
    grad = np.full((len(F), 2), np.nan)
    offset = np.full(len(F), np.nan)
    grad[1], offset[1] = 0.0, 0.0
    queue = deque([1])
    while queue:
        f = queue.popleft()
        for k in range(3):
            g = twins[f, k]
            if g == 0 or not np.isnan(offset[g]):
                continue
            pi, pj = P[F[f, k]], P[F[f, (k + 1) % 3]]
            u = pj - pi
            grad[g] = grad[f] + np.array([u[1], -u[0]])
            offset[g] = offset[f] + (u[0] * pi[1] - u[1] * pi[0])
            queue.append(g)
    if np.isnan(offset[1:]).any():
        raise ValueError("the faces other than face 0 are not connected")
    z = np.empty(n)
    inner = F[1:]
    for k in range(3):
        z[inner[:, k]] = np.einsum("ij,ij->i", grad[1:], P[inner[:, k]]) + offset[1:]
    # the cup is convex upwards and its faces run counter-clockwise seen from above, i.e.
    # they face into the solid above it: mirroring the height makes them face outward
    return np.c_[P, -z]
