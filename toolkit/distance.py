"""Two-sided surface distances between triangle meshes: a Hausdorff distance that can only over-estimate.

:func:`hausdorff` samples each mesh (all vertices, all edge midpoints and
area-uniform random points from a seeded generator) and measures the distance of
every sample to the *other* mesh with Open3D's ``RaycastingScene``
(``compute_closest_points``: exact point-triangle distance over a BVH). A sampled maximum is
below the true one wherever the worst point lies between samples, so the distances it reports
are bounds instead: each face is a cell whose largest distance is bounded from its corners
(the distance to a surface is 1-Lipschitz, and the distance to one triangle is convex), and
cells whose bound exceeds the largest measured distance by more than ``BOUND_RTOL`` are split
and measured again (:func:`_upper_bound`).

Why Open3D and not pymeshlab's ``get_hausdorff_distance``: both compute exact
point-to-triangle distances and their maxima agree to float32 precision, but pymeshlab needs
one call per direction, each copying both meshes into a MeshSet, and is the slower of the
two (README.md, "Measured"). Open3D works in float32, so the points and the target mesh
are moved to the target's bounding-box centre and scaled to a unit diagonal first (the
answer is then the same at any scale), and the distance to the triangle Open3D returns is
re-measured in float64 in mesh units: a distance to one triangle of the surface, so never
below the distance to the surface, which is what the bound needs. Sampling is ours (numpy,
seeded), so the result is deterministic and independent of pymeshlab's sampler.
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.triangles import triangle_areas

# Samples per query when a measurement may stop early (:func:`measure`).
_STOP_CHUNK = 32_768

__all__ = [
    "hausdorff",
    "measure",
    "sample_surface",
    "point_mesh_distance",
    "ClosestPoints",
    "SampledSurface",
    "covering_radius",
    "BOUND_RTOL",
]


def sample_surface(
    vertices: Any,
    faces: Any,
    n_samples: int,
    *,
    seed: int = 0,
    include_vertices: bool = True,
    include_edges: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """Sample a triangle mesh: vertices, edge midpoints and area-uniform random points.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Positions.
    faces : (n_faces, 3) int64
        Triangles.
    n_samples : int
        Number of area-uniform random samples (on top of vertices / midpoints).
    seed : int, optional
        Seed of the random generator (deterministic output). Default 0.
    include_vertices, include_edges : bool, optional
        Also return every referenced vertex / every edge midpoint. Default True.

    Returns
    -------
    points : (k, 3) float64
        Sample positions.
    face_index : (k,) int64
        A face containing each sample.
    bary : (k, 3) float64
        Barycentric coordinates of each sample in that face.
    """
    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    m = len(f)
    fid, bar, pts = [], [], []
    if include_vertices and m:
        # One face per referenced vertex: the first corner that names it.
        corner_vertex = f.ravel()
        _, first = np.unique(corner_vertex, return_index=True)
        b = np.zeros((len(first), 3))
        b[np.arange(len(first)), first % 3] = 1.0
        fid.append(first // 3)
        bar.append(b)
        pts.append(v[corner_vertex[first]] + 0.0)  # = the weighted sum's bits (+0.0: no negative zeros)
    if include_edges and m:
        a, b_end = f.ravel(), np.roll(f, -1, axis=1).ravel()
        key = np.minimum(a, b_end) * (int(f.max()) + 1) + np.maximum(a, b_end)  # 1-D keys: fast unique
        _, first = np.unique(key, return_index=True)
        k = first % 3
        b = np.zeros((len(first), 3))
        b[np.arange(len(first)), k] = 0.5
        b[np.arange(len(first)), (k + 1) % 3] = 0.5
        fid.append(first // 3)
        bar.append(b)
        pts.append((0.5 * v[a[first]] + 0.5 * v[b_end[first]]) + 0.0)  # halves are exact: the sum's bits
    if n_samples > 0 and m:
        area = triangle_areas(v, f)
        total = area.sum()
        rng = np.random.default_rng(seed)
        p = area / total if total > 0 else None
        chosen = rng.choice(m, size=int(n_samples), p=p)
        r1 = np.sqrt(rng.random(int(n_samples)))
        r2 = rng.random(int(n_samples))
        fid.append(chosen)
        bar.append(np.stack([1 - r1, r1 * (1 - r2), r1 * r2], axis=1))
        pts.append(np.einsum("kc,kcd->kd", bar[-1], v[f[chosen]]))
    if not fid:
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3))
    face_index = np.concatenate(fid).astype(np.int64)
    bary = np.concatenate(bar)
    return np.concatenate(pts), face_index, bary


def _closest_on_triangles(p: NDArray, a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """Closest points on triangles (a, b, c) to points p, float64, vectorised (Ericson 5.1.5).

    Every point is written as ``a + ab v + ac w`` with the region's ``(v, w)`` (interior, edges
    ab and ac, vertex a: the same bits as the region's own formula); the rows in the regions
    whose formula starts elsewhere (edge bc, vertices b and c) are overwritten with it.
    """
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("ij,ij->i", ab, ap)
    d2 = np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3 = np.einsum("ij,ij->i", ab, bp)
    d4 = np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5 = np.einsum("ij,ij->i", ab, cp)
    d6 = np.einsum("ij,ij->i", ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        ok = denom != 0
        v = np.where(ok, vb / denom, 0.0)  # interior
        w = np.where(ok, vc / denom, 0.0)
        # Edge regions, later ones taking precedence.
        m_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        if m_ab.any():
            e = d1[m_ab] - d3[m_ab]
            v[m_ab] = np.where(e != 0, d1[m_ab] / e, 0.0)
            w[m_ab] = 0.0
        m_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        if m_ac.any():
            e = d2[m_ac] - d6[m_ac]
            v[m_ac] = 0.0
            w[m_ac] = np.where(e != 0, d2[m_ac] / e, 0.0)
        m_a = (d1 <= 0) & (d2 <= 0)
        v[m_a] = 0.0
        w[m_a] = 0.0
        out = a + ab * v[:, None] + ac * w[:, None]
        # Regions whose own formula is not based at a (each overrides the earlier ones).
        m_b = (d3 >= 0) & (d4 <= d3)
        m_c = (d6 >= 0) & (d5 <= d6)
        m_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0) & ~m_a & ~m_b & ~m_c
        if m_bc.any():
            i = np.flatnonzero(m_bc)
            e4, e5 = d4[i] - d3[i], d5[i] - d6[i]
            den = e4 + e5
            t = np.where(den != 0, e4 / den, 0.0)
            out[i] = b[i] + (c[i] - b[i]) * t[:, None]
    m_b &= ~m_c
    out[m_b] = b[m_b]
    out[m_c] = c[m_c]
    return out


class ClosestPoints:
    """A triangle mesh prepared for many point-distance queries: Open3D's BVH, built once.

    Open3D works in float32 with its own tolerances, so the mesh (and every query) is moved to
    the mesh's bounding-box centre and scaled to a unit diagonal (the answer does not depend
    on scale); the distance to the triangle Open3D returns is re-measured in float64.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Mesh positions.
    faces : (n_faces, 3) int64
        Mesh triangles (at least one).
    """

    def __init__(self, vertices: Any, faces: Any) -> None:
        from toolkit.open3d_support import o3d

        self.vertices = v = np.asarray(vertices, np.float64)
        self.faces = f = np.asarray(faces, np.int64)
        if len(f) == 0:
            raise ValueError("`faces` is empty: no surface to measure distances to")
        lo, hi = v.min(axis=0), v.max(axis=0)
        self._centre = 0.5 * (lo + hi)
        self._scale = float(np.linalg.norm(hi - lo)) or 1.0
        self._core = o3d().core
        self._scene = o3d().t.geometry.RaycastingScene()
        self._scene.add_triangles(
            self._core.Tensor(((v - self._centre) / self._scale).astype(np.float32)), self._core.Tensor(f.astype(np.uint32))
        )

    def query(self, points: Any) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Distance of each of ``points`` (k, 3) to the mesh, (k,) float64, and the closest face, (k,) int64."""
        p = np.asarray(points, np.float64).reshape(-1, 3)
        ans = self._scene.compute_closest_points(self._core.Tensor(((p - self._centre) / self._scale).astype(np.float32)))
        prim = ans["primitive_ids"].numpy().astype(np.int64)
        prim = np.clip(prim, 0, len(self.faces) - 1)
        corners = self.faces[prim]
        a, b, c = (self.vertices[corners[:, k]] for k in range(3))  # contiguous rows: faster below
        q = _closest_on_triangles(p, a, b, c)
        return np.linalg.norm(p - q, axis=1), prim


def point_mesh_distance(points: Any, vertices: Any, faces: Any) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Unsigned distance from points to a triangle mesh, and the closest face.

    Parameters
    ----------
    points : (k, 3) float64
        Query points.
    vertices : (n_vertices, 3) float64
        Mesh positions.
    faces : (n_faces, 3) int64
        Mesh triangles.

    Returns
    -------
    distance : (k,) float64
        Distance of each point to the closest point of the mesh, re-measured in float64
        on the triangle Open3D's BVH returns.
    face_index : (k,) int64
        That triangle.

    See Also
    --------
    ClosestPoints : the same with the BVH kept for more queries.
    """
    return ClosestPoints(vertices, faces).query(points)


def covering_radius(a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """Largest distance from a point of triangle (a, b, c) to its nearest corner, row-wise.

    The circumradius when the circumcentre lies in the triangle (no obtuse angle); else the
    larger of the two points of the longest edge equidistant from one of its ends and the
    obtuse corner. A degenerate row gets its longest edge, which still bounds it.
    """
    la2 = np.einsum("ij,ij->i", b - c, b - c)  # opposite a
    lb2 = np.einsum("ij,ij->i", c - a, c - a)
    lc2 = np.einsum("ij,ij->i", a - b, a - b)
    sq = np.stack([la2, lb2, lc2], axis=1)
    longest = np.sqrt(sq.max(axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        cross2 = np.einsum("ij,ij->i", *(2 * [np.cross(b - a, c - a)]))  # (2 area)^2
        circum = np.sqrt(la2 * lb2 * lc2 / (4.0 * cross2))
        # obtuse at corner k: the longest edge is opposite k, of squared length L2
        k = np.argmax(sq, axis=1)
        rows = np.arange(len(sq))
        L2 = sq[rows, k]
        e1 = sq[rows, (k + 1) % 3]  # the two shorter sides
        e2 = sq[rows, (k + 2) % 3]
        obtuse = L2 > e1 + e2
        L = np.sqrt(L2)
        far = np.maximum(e1 * L / (e1 + L2 - e2), e2 * L / (e2 + L2 - e1))
        r = np.where(obtuse, far, circum)
    return np.where(np.isfinite(r) & (r <= longest), r, longest)


def _corner_bound(P: NDArray, D: NDArray, C: NDArray, target: ClosestPoints) -> NDArray:
    """Upper bound of the distance to ``target`` over each cell (triangle) with corners ``P`` (n, 3, 3).

    ``D`` (n, 3) are the corners' distances to ``target`` and ``C`` (n, k) faces of ``target``
    (candidates). The distance to a surface is 1-Lipschitz, so over a cell it is at most the
    largest corner distance plus the cell's covering radius; and it is at most the distance to
    any one triangle of the surface, which is convex, so over a cell it is at most the largest
    of the corners' distances to that triangle. The smaller bound is kept.
    """
    if len(P) > BOUND_CHUNK:  # bounded temporaries
        return np.concatenate(
            [
                _corner_bound(P[i : i + BOUND_CHUNK], D[i : i + BOUND_CHUNK], C[i : i + BOUND_CHUNK], target)
                for i in range(0, len(P), BOUND_CHUNK)
            ]
        )
    lip = D.max(axis=1) + covering_radius(P[:, 0], P[:, 1], P[:, 2])
    n, k = C.shape
    if n == 0:
        return lip
    Cs = np.sort(C, axis=1)
    first = np.ones((n, k), bool)  # each distinct candidate of a cell once
    first[:, 1:] = Cs[:, 1:] != Cs[:, :-1]
    cell, col = np.nonzero(first)
    tri = target.vertices[target.faces[Cs[cell, col]]]  # (pairs, 3, 3)
    worst = np.zeros(len(cell))
    for j in range(3):
        p = P[cell, j]
        q = _closest_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
        worst = np.maximum(worst, np.linalg.norm(p - q, axis=1))
    best = np.full((n, k), np.inf)
    best[cell, col] = worst
    return np.minimum(lip, best.min(axis=1))


# Subdivision levels and cells of one bound (beyond them the bound stays valid, only looser).
BOUND_LEVELS = 12
BOUND_CELLS = 1_000_000
# Faces of one mesh refined together.
BOUND_CHUNK = 100_000
# A cell is settled when its bound is within this fraction of the largest measured distance,
# or below BOUND_ATOL times the larger bounding-box diagonal.
BOUND_RTOL = 0.005
BOUND_ATOL = 1e-9


def _query_distinct(closest: ClosestPoints, points: NDArray) -> tuple[NDArray, NDArray]:
    """``closest.query(points)`` with each distinct point measured once (neighbouring cells share
    their edge midpoints, computed to the same bits from either side)."""
    order = np.lexsort(points.T)
    sorted_pts = points[order]
    new = np.ones(len(points), bool)
    new[1:] = (sorted_pts[1:] != sorted_pts[:-1]).any(axis=1)
    d, f = closest.query(sorted_pts[new])
    slot = np.empty(len(points), np.int64)
    slot[order] = np.cumsum(new) - 1
    return d[slot], f[slot]


def _worst_corner(face: NDArray, B: NDArray, D: NDArray, bound: NDArray, rows: NDArray) -> tuple:
    """``(face, barycentrics of the farthest corner, bound)`` of the cells ``rows``."""
    idx = np.flatnonzero(rows)
    k = np.argmax(D[idx], axis=1)
    return face[idx], B[idx, k], bound[idx]


def _upper_bound(
    source: SampledSurface,
    target: SampledSurface,
    corner_d: NDArray,
    corner_f: NDArray,
    lower: float,
    *,
    rtol: float,
    atol: float,
    stop_above: float | None,
    keep_above: float | None,
) -> dict[str, Any]:
    """An upper bound of ``max over source of distance to target`` by subdividing source's faces.

    Every face of ``source`` is a cell; a cell whose :func:`_corner_bound` exceeds
    ``max(lower (1 + rtol), atol)`` is split into four at its edge midpoints, which are
    measured (raising ``lower``, the largest measured distance) along with each face's
    centroid (its descendants inherit the centroid's closest face as a candidate). The bound
    is the largest bound over the final cells: every point of ``source`` lies in one, so it
    can only over-estimate. Faces are refined ``BOUND_CHUNK`` at a time (bounded memory).
    ``corner_d`` / ``corner_f`` are the distances and closest faces of ``source``'s vertices.
    Stops early (``stopped``) once a measured distance exceeds ``stop_above``. With
    ``keep_above``, a cell bounded above it is also split until it is bounded below it or a
    corner is measured above it, and the final cells bounded above it are returned as
    ``kept`` (face, barycentrics of the farthest corner, bound).
    """
    state = {"lower": lower, "settled": 0.0, "cells": 0, "converged": True}
    kept: list[tuple[NDArray, NDArray, NDArray]] = []
    for first in range(0, len(source.faces), BOUND_CHUNK):
        faces = np.arange(first, min(first + BOUND_CHUNK, len(source.faces)))
        if _refine_cells(
            source,
            target,
            faces,
            corner_d,
            corner_f,
            state,
            kept,
            rtol=rtol,
            atol=atol,
            stop_above=stop_above,
            keep_above=keep_above,
        ):
            return {"stopped": True, "lower": state["lower"]}
    out: dict[str, Any] = {
        "upper": max(state["settled"], state["lower"]),
        "lower": state["lower"],
        "cells": state["cells"],
        "converged": state["converged"],
    }
    if keep_above is not None:
        out["kept"] = tuple(np.concatenate([k[i] for k in kept]) if kept else np.zeros((0, 3) if i == 1 else 0) for i in range(3))
    return out


def _refine_cells(source, target, face, corner_d, corner_f, state, kept, *, rtol, atol, stop_above, keep_above) -> bool:
    """:func:`_upper_bound` on the faces ``face`` of ``source``, updating ``state`` and ``kept``; True if stopped."""
    F = source.faces[face]
    P = source.vertices[F]  # (m, 3, 3) corner positions
    B = np.broadcast_to(np.eye(3), (len(F), 3, 3)).copy() if keep_above is not None else None
    D = corner_d[F]
    C = corner_f[F[:, [0, 1, 2, 0]]]  # candidates: the corners' closest faces, then the centre's
    kids = np.array([[0, 3, 5], [3, 1, 4], [5, 4, 2], [3, 4, 5]])
    for level in range(BOUND_LEVELS + 1):
        state["cells"] += len(P)
        goal = max(state["lower"] * (1.0 + rtol), atol)
        bound = D.max(axis=1) + covering_radius(P[:, 0], P[:, 1], P[:, 2])
        # a cell with a corner beyond the goal cannot settle: split it without the convex bound
        open_ = (bound > goal) & (D.max(axis=1) <= goal)
        if open_.any():
            idx = np.flatnonzero(open_)
            if level == 0:
                # a candidate near each face's middle: its centroid's closest face, which the
                # middle child of every split (same centroid) and so all descendants inherit
                dc, fc = target.closest.query(P[idx].mean(axis=1))
                state["lower"] = max(state["lower"], float(dc.max(initial=0.0)))
                C[idx, 3] = fc
            bound[idx] = _corner_bound(P[idx], D[idx], C[idx], target.closest)
            goal = max(state["lower"] * (1.0 + rtol), atol)
        if stop_above is not None and state["lower"] > stop_above:
            return True
        done = bound <= goal
        if keep_above is not None:
            # a cell bounded above keep_above is kept once one of its corners is measured above it
            done &= ~((bound > keep_above) & (D.max(axis=1) <= keep_above))
        last = level == BOUND_LEVELS or 4 * int((~done).sum()) > BOUND_CELLS
        if last and not done.all():
            state["converged"] = False
            done[:] = True  # what is left keeps the bound it has: valid, only looser
        if done.any():
            state["settled"] = max(state["settled"], float(bound[done].max()))
            if keep_above is not None:
                kept.append(_worst_corner(face, B, D, bound, done & (bound > keep_above)))
        keep = ~done
        P, face, D, C = P[keep], face[keep], D[keep], C[keep]
        if len(P) == 0:
            return False
        # split every open cell at its edge midpoints and measure them
        mid_p = np.stack([P[:, [0, 1]].mean(axis=1), P[:, [1, 2]].mean(axis=1), P[:, [2, 0]].mean(axis=1)], axis=1)
        dm, fm = _query_distinct(target.closest, mid_p.reshape(-1, 3))
        dm, fm = dm.reshape(-1, 3), fm.reshape(-1, 3)
        state["lower"] = max(state["lower"], float(dm.max(initial=0.0)))
        # children: (0, 01, 20), (01, 1, 12), (20, 12, 2), (01, 12, 20); 3..5 index the midpoints
        P = np.concatenate([P, mid_p], axis=1)[:, kids].reshape(-1, 3, 3)
        if B is not None:
            B = B[keep]
            mid_b = np.stack([B[:, [0, 1]].mean(axis=1), B[:, [1, 2]].mean(axis=1), B[:, [2, 0]].mean(axis=1)], axis=1)
            B = np.concatenate([B, mid_b], axis=1)[:, kids].reshape(-1, 3, 3)
        D = np.concatenate([D, dm], axis=1)[:, kids].reshape(-1, 3)
        C = np.concatenate(
            [np.concatenate([C[:, :3], fm], axis=1)[:, kids], np.repeat(C[:, 3:], 4, axis=1)[:, :, None]], axis=2
        ).reshape(-1, 4)
        face = np.repeat(face, 4)
    return False


class SampledSurface:
    """One mesh prepared for repeated :func:`measure` calls: its samples and its BVH, each made once.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    samples : int, optional
        Area-uniform random samples (:func:`sample_surface`). Default 100 000.
    seed : int, optional
        Seed of the sampling. Default 0.

    Attributes
    ----------
    points, face_index, bary : arrays
        :func:`sample_surface`'s samples (vertices first, then edge midpoints, then random),
        drawn on first use.
    n_vertex_samples : int
        How many of the samples are the mesh's vertices.
    """

    def __init__(self, vertices: Any, faces: Any, *, samples: int = 100_000, seed: int = 0) -> None:
        self.vertices = np.asarray(vertices, np.float64)
        self.faces = np.asarray(faces, np.int64)
        self.vertex_ids = np.unique(self.faces) if len(self.faces) else np.zeros(0, np.int64)  # sample order
        self.n_vertex_samples = int(len(self.vertex_ids))
        self._samples, self._seed = samples, seed
        self._closest: ClosestPoints | None = None

    @cached_property
    def _sampled(self) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
        # On first use: a measurement stopped by the other mesh's vertices never samples this one.
        return sample_surface(self.vertices, self.faces, self._samples, seed=self._seed)

    @property
    def points(self) -> NDArray[np.float64]:
        return self._sampled[0]

    @property
    def face_index(self) -> NDArray[np.int64]:
        return self._sampled[1]

    @property
    def bary(self) -> NDArray[np.float64]:
        return self._sampled[2]

    @property
    def closest(self) -> ClosestPoints:
        """The mesh's :class:`ClosestPoints` (built on first use)."""
        if self._closest is None:
            self._closest = ClosestPoints(self.vertices, self.faces)
        return self._closest


def measure(
    a: SampledSurface,
    b: SampledSurface,
    *,
    stop_above: float | None = None,
    return_samples: bool = False,
    cells_above: float | None = None,
    rtol: float = BOUND_RTOL,
) -> dict[str, Any] | tuple[dict[str, Any], dict[str, tuple]]:
    """:func:`hausdorff` of two prepared meshes, optionally stopping as soon as it exceeds a bound.

    The samples are measured in four blocks: A's vertices (to B), B's samples other than its
    vertices (to A), A's other samples (to B), B's vertices (to A). With ``stop_above`` set, the
    first block whose largest distance exceeds it ends the measurement: the Hausdorff distance
    is then certainly larger. The order puts the blocks that most often hold the largest
    distance first when B is rebuilt from samples of A (B's vertices, on A, come last). Then
    each direction's upper bound is computed (:func:`_upper_bound`, which may stop the same
    way). A complete measurement gives exactly :func:`hausdorff`'s numbers.

    Parameters
    ----------
    a, b : SampledSurface
    stop_above : float, optional
        Stop once a distance above this is found. Default: measure everything.
    return_samples : bool, optional
        As in :func:`hausdorff` (complete measurements only).
    cells_above, rtol : float, optional
        As in :func:`hausdorff`.

    Returns
    -------
    dict
        :func:`hausdorff`'s dict; a stopped measurement gives ``{"stopped": True,
        "lower_bound": ..., "vertex_bound": ...}`` instead (``lower_bound``: the largest distance
        found, ``vertex_bound``: the largest distance of A's vertices to B; both are lower bounds
        of the Hausdorff distance up to Open3D's choice of the closest triangle).
    """
    a.closest, b.closest  # noqa: B018 (an empty mesh is refused before any work)
    na, nb = a.n_vertex_samples, b.n_vertex_samples
    # (block, source, samples, target) in the order measured; the result is assembled in block order
    blocks = ((0, a, slice(0, na), b), (3, b, slice(nb, None), a), (1, a, slice(na, None), b), (2, b, slice(0, nb), a))
    dist: dict[int, list[NDArray[np.float64]]] = {}
    prim: dict[int, list[NDArray[np.int64]]] = {}
    worst = 0.0
    for block, source, part, target in blocks:
        points = source.points[part]
        # in chunks when a stop is possible: the first chunk past the bound ends it
        step = _STOP_CHUNK if stop_above is not None else max(len(points), 1)
        dist[block], prim[block] = [], []
        for i in range(0, len(points), step):
            d, f = target.closest.query(points[i : i + step])
            dist[block].append(d)
            prim[block].append(f)
            worst = max(worst, float(d.max(initial=0.0)))
            if stop_above is not None and worst > stop_above:
                vertex = float(max((x.max(initial=0.0) for x in dist[0]), default=0.0))
                return {"stopped": True, "lower_bound": worst, "vertex_bound": vertex}
    dab = np.concatenate(dist[0] + dist[1] or [np.zeros(0)])
    dba = np.concatenate(dist[2] + dist[3] or [np.zeros(0)])
    both = np.concatenate([dab, dba])
    scale = max(a.closest._scale, b.closest._scale)
    atol = BOUND_ATOL * scale
    bounds = {}
    for name, source, target, block, sampled in (("ab", a, b, 0, dab), ("ba", b, a, 2, dba)):
        d_vertex = np.zeros(len(source.vertices))
        f_vertex = np.zeros(len(source.vertices), np.int64)
        ids = source.vertex_ids
        d_vertex[ids] = np.concatenate(dist[block] or [np.zeros(0)])
        f_vertex[ids] = np.concatenate(prim[block] or [np.zeros(0, np.int64)])
        keep = (np.inf if cells_above is None else cells_above) if return_samples else None
        r = _upper_bound(
            source,
            target,
            d_vertex,
            f_vertex,
            float(sampled.max(initial=0.0)),
            rtol=rtol,
            atol=atol,
            stop_above=stop_above,
            keep_above=keep,
        )
        if r.get("stopped"):
            vertex = float(max((x.max(initial=0.0) for x in dist[0]), default=0.0))
            return {"stopped": True, "lower_bound": r["lower"], "vertex_bound": vertex}
        bounds[name] = r
    # the bounds are float64 arithmetic on coordinates of size ~scale: a few ulps of it cover the rounding
    slack = 16 * np.finfo(np.float64).eps * scale
    upper_ab, upper_ba = float(bounds["ab"]["upper"] + slack), float(bounds["ba"]["upper"] + slack)
    out = {
        "max_ab": upper_ab,
        "max_ba": upper_ba,
        "hausdorff": max(upper_ab, upper_ba),
        "sampled_ab": float(dab.max(initial=0.0)),
        "sampled_ba": float(dba.max(initial=0.0)),
        "measured": float(max(bounds["ab"]["lower"], bounds["ba"]["lower"])),
        "mean": float(both.mean()) if len(both) else 0.0,
        "rms": float(np.sqrt(np.mean(both**2))) if len(both) else 0.0,
        "n_samples_a": int(len(a.points)),
        "n_samples_b": int(len(b.points)),
        "bound_cells": int(bounds["ab"]["cells"] + bounds["ba"]["cells"]),
        "bound_converged": bool(bounds["ab"]["converged"] and bounds["ba"]["converged"]),
    }
    if return_samples:
        ka, kb = bounds["ab"]["kept"], bounds["ba"]["kept"]
        return out, {"a": (a.face_index, a.bary, dab), "b": (b.face_index, b.bary, dba), "cells_a": ka, "cells_b": kb}
    return out


def hausdorff(
    vertices_a: Any,
    faces_a: Any,
    vertices_b: Any,
    faces_b: Any,
    *,
    samples: int = 100_000,
    seed: int = 0,
    return_samples: bool = False,
    cells_above: float | None = None,
    rtol: float = BOUND_RTOL,
) -> dict[str, float] | tuple[dict[str, float], dict[str, tuple]]:
    """Two-sided Hausdorff distance between two triangle meshes, in mesh units, as an upper bound.

    Each mesh is sampled (all vertices, all edge midpoints, ``samples`` area-uniform random
    points) and the samples' exact point-to-triangle distances to the other mesh measured.
    The reported distances are upper bounds, not samples: every face is a cell whose largest
    distance to the other surface is bounded from its corners (:func:`_corner_bound`), and
    cells whose bound exceeds ``(1 + rtol)`` times the largest distance measured are split
    and measured again (:func:`_upper_bound`). So the reported Hausdorff distance can only
    over-estimate the true one, and it exceeds the largest distance measured by at most the
    factor ``1 + rtol`` (``bound_converged``; when the subdivision budget runs out first it is
    still an upper bound, only a looser one).

    Parameters
    ----------
    vertices_a, vertices_b : (n_a, 3), (n_b, 3) float64
        Positions of the two meshes.
    faces_a, faces_b : (m_a, 3), (m_b, 3) int64
        Their triangles.
    samples : int, optional
        Area-uniform random samples per mesh, on top of all vertices and edge
        midpoints. Default 100 000.
    seed : int, optional
        Seed of the sampling (the result is deterministic). Default 0.
    return_samples : bool, optional
        Also return the samples: ``{"a": (face_index, bary, distance), "b": (...)}``
        with the sample locations on their own mesh and their distances to the other, and
        ``"cells_a"`` / ``"cells_b"``: ``(face_index, bary, bound)`` of the final cells whose
        bound exceeds ``cells_above`` (at their farthest corner; empty when ``cells_above`` is
        None). Such a cell is split until a corner is measured above ``cells_above`` or the
        cell is bounded below it, so each one returned holds a point measured above it.
    cells_above : float, optional
        Which cells ``return_samples`` returns.
    rtol : float, optional
        How far above the largest measured distance the bound may stay. Default ``BOUND_RTOL``.

    Returns
    -------
    dict
        ``max_ab`` (upper bound of the distance of a point of A to B), ``max_ba``,
        ``hausdorff = max(max_ab, max_ba)``; ``sampled_ab``, ``sampled_ba`` (largest
        distance of a sample) and ``measured`` (largest distance measured, refinement points
        included: a lower bound of the true distance up to Open3D's choice of the closest
        triangle); ``mean`` and ``rms`` over the samples of both sides; ``n_samples_a``,
        ``n_samples_b``; ``bound_cells`` (cells evaluated), ``bound_converged``.

    See Also
    --------
    measure : the same on meshes prepared once (:class:`SampledSurface`), with an early stop.
    """
    return measure(
        SampledSurface(vertices_a, faces_a, samples=samples, seed=seed),
        SampledSurface(vertices_b, faces_b, samples=samples, seed=seed + 1),
        return_samples=return_samples,
        cells_above=cells_above,
        rtol=rtol,
    )
