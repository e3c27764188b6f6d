"""Area-equalizing warp of the octahedral sample grid (the geometry image's own stretch control).

A geometry image samples the surface where the parameterization puts the grid's nodes. Where
the spherical parameterization squeezes part of the surface (a limb on a conformal-like map
can hold a large share of the surface in a tiny share of the sphere), a uniform grid
undersamples it and no affordable size meets the error bound. The fix is Praun & Hoppe's: move
the samples, not the surface. The nodes of a *coarse* welded grid (``size``, default 129²) are
moved on the sphere so that the surface area covered by each coarse triangle evens out; a node
of the image grid goes to its coarse triangle's barycentric combination of the moved coarse
nodes.

Why this cannot fold: the coarse grid is a triangulation of the sphere, and every move keeps
each of its triangles positively oriented (:class:`toolkit.mover.KernelMover`: a node
only moves inside the kernel of its one-ring). The image grid refines the coarse triangles
exactly (same diagonal pattern in every quadrant), and a point with barycentric coordinates
``λ >= 0`` in a positively oriented chord triangle projects inside its spherical triangle.
So the warp is a homeomorphism of the sphere, the image's nodes stay a flip-free
parameterization of the rebuilt mesh, and the fold symmetry of the border is untouched (the
sampler still samples canonical nodes only).

Relaxation (a density-weighted Lloyd step): each coarse node moves toward the centroid of its
incident triangles weighted by their surface area ``A_f`` (midpoint-subdivided, located
through the parameterization), i.e. toward the triangles that cover too much surface, which
shrinks them on the sphere. It runs coarse to fine (9², 17², ..., ``size``²), each level
starting from the previous one's result, ``iterations`` sweeps per level over independent sets
of nodes (no two neighbours move at once).

``benchmarks/corpus.py`` measures what the warp does to the sizes an error bound chooses;
README.md ("Measured") has the numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from geometryimage.octahedral import _require_size, grid_sphere
from geometryimage.reconstruct import grid_topology
from remesh.locate import transfer
from toolkit.mover import KernelMover
from toolkit.topology import independent_sets, vertex_adjacency
from toolkit.triangles import area3, unit

__all__ = ["GridWarp", "equalize_grid", "identity_warp", "coarse_area_cv", "AUTO_CV"]

# 'auto' warps the sample grid when the unwarped coarse triangles' surface areas have a
# coefficient of variation above this: below it the warp costs time without shrinking the
# image the error bound chooses.
AUTO_CV = 0.33


@dataclass
class GridWarp:
    """Sphere positions of the welded vertices of a ``size × size`` octahedral grid.

    Attributes
    ----------
    size : int
        ``2^k + 1``.
    sphere : ((size - 1)² + 2, 3) float64
        Unit vectors, one per welded vertex (:func:`geometryimage.reconstruct.grid_topology`),
        forming a flip-free triangulation of the sphere with the grid's faces.
    history : list of dict
        Per level: ``size``, ``sweeps``, ``cv_before`` / ``cv_after`` (coefficient of variation of
        the coarse triangles' surface areas).
    """

    size: int
    sphere: NDArray[np.float64]
    history: list

    def points(self, n: int) -> NDArray[np.float64]:
        """Warped sphere points of the canonical nodes of an ``n × n`` image (``vertex_node`` order).

        ``n <= size``: the coarse vertices at those nodes (the grids nest); ``n > size``: the
        barycentric combination, in the coarse triangle holding the node, of its moved corners.
        """
        n = _require_size(n)
        nc = self.size
        _, n2v_c, _ = grid_topology(nc)
        _, _, vertex_node = grid_topology(n)
        i, j = np.divmod(vertex_node, n)
        if n <= nc:
            step = (nc - 1) // (n - 1)
            return self.sphere[n2v_c[(i * step) * nc + j * step]]
        r = (n - 1) // (nc - 1)
        h = (nc - 1) // 2
        ci = np.minimum(i // r, nc - 2)
        cj = np.minimum(j // r, nc - 2)
        a = (i - ci * r) / r  # down the cell, 0..1
        b = (j - cj * r) / r  # right along the cell, 0..1
        d = ci * nc + cj  # cell corners as in grid_topology: D C / A B
        c, A = d + 1, d + nc
        B = A + 1
        anti = (cj >= h) == (ci < h)  # the cell's diagonal is B-D (else A-C)
        # Barycentric coordinates in the triangle of the cell holding (a, b).
        lam = np.empty((len(vertex_node), 3))
        cor = np.empty((len(vertex_node), 3), np.int64)
        cases = (
            (~anti & (a + b >= 1), (A, B, c), (1 - b, a + b - 1, 1 - a)),  # A B C
            (~anti & (a + b < 1), (A, c, d), (a, b, 1 - a - b)),  # A C D
            (anti & (b >= a), (B, c, d), (a, b - a, 1 - b)),  # B C D
            (anti & (b < a), (A, B, d), (a - b, b, 1 - a)),  # A B D
        )
        for mask, corners, weights in cases:
            lam[mask] = np.stack(weights, axis=1)[mask]
            cor[mask] = np.stack(corners, axis=1)[mask]
        p = np.einsum("kc,kcd->kd", lam, self.sphere[n2v_c[cor]])
        return unit(p)


def identity_warp(size: int) -> GridWarp:
    """The unwarped grid: every welded vertex at its octahedral-map sphere point."""
    size = _require_size(size)
    _, _, vertex_node = grid_topology(size)
    return GridWarp(size, grid_sphere(size).reshape(-1, 3)[vertex_node].copy(), [])


@lru_cache(maxsize=8)
def _level(size: int) -> _Level:
    """The (cached) :class:`_Level` of a grid size: topology only, shared by every warp of that size."""
    return _Level(size)


class _Level:
    """Topology of one coarse grid: faces, edges, vertex-face incidence, independent sets."""

    def __init__(self, size: int):
        faces, _, vertex_node = grid_topology(size)
        self.faces = np.asarray(faces)
        self.n_vertices = nv = len(vertex_node)
        e = np.sort(np.concatenate([self.faces[:, [0, 1]], self.faces[:, [1, 2]], self.faces[:, [2, 0]]]), axis=1)
        # 1-D keys: the same sorted order as a row-wise unique, several times faster
        keys, inv = np.unique(e[:, 0] * nv + e[:, 1], return_inverse=True)
        self.edges = np.stack(np.divmod(keys, nv), axis=1)
        self.face_edges = inv.reshape(3, -1).T  # edges 01, 12, 20 of each face
        m = len(self.faces)
        self.incidence = sp.csr_matrix((np.ones(3 * m), (self.faces.ravel(), np.repeat(np.arange(m), 3))), shape=(nv, m))
        self._sets = self._mover = None  # for sweeps only; the 'auto' area check does not need them

    def surface_areas(self, X: NDArray[np.float64], locate) -> NDArray[np.float64]:
        """Surface area covered by each coarse triangle: its 1 -> 4 midpoint split, mapped to 3D."""
        mid = unit(X[self.edges[:, 0]] + X[self.edges[:, 1]])
        Q = locate(np.concatenate([X, mid]))
        QV, QE = Q[: len(X)], Q[len(X) :]
        f, fe = self.faces, self.face_edges
        a0, a1, a2 = QV[f[:, 0]], QV[f[:, 1]], QV[f[:, 2]]
        m01, m12, m20 = QE[fe[:, 0]], QE[fe[:, 1]], QE[fe[:, 2]]
        return area3(a0, m01, m20) + area3(m01, a1, m12) + area3(m20, m12, a2) + area3(m01, m12, m20)

    def sweep(self, X: NDArray[np.float64], areas: NDArray[np.float64]) -> None:
        """One density-weighted Lloyd step of every vertex, in place, never flipping a triangle."""
        if self._mover is None:
            nv = self.n_vertices
            self._sets = independent_sets(vertex_adjacency(self.faces, nv), np.ones(nv, bool))
            self._mover = KernelMover(self.faces, nv)
        f = self.faces
        centroid = (X[f[:, 0]] + X[f[:, 1]] + X[f[:, 2]]) / 3.0  # the bits of X[f].mean(axis=1)
        target = unit(self.incidence @ (areas[:, None] * centroid))
        for s in self._sets:
            self._mover.move(X, s, target[s])


def _cv(a: NDArray[np.float64]) -> float:
    return float(a.std() / a.mean()) if a.mean() > 0 else 0.0


def _surface_locator(vertices, faces, locator):
    """Sphere points -> surface points; a batch the size of the last one starts from its faces."""
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    last: dict[int, NDArray[np.int64]] = {}  # the sweeps of a level locate the same, slightly moved points

    def locate(points):
        fi, bary = locator.locate(points, hint=last.get(len(points)))
        last.clear()
        last[len(points)] = fi
        return transfer(V, F, fi, bary)

    return locate


def coarse_area_cv(vertices: NDArray[np.float64], faces: NDArray[np.int64], locator, size: int = 129) -> float:
    """Coefficient of variation of the surface areas covered by the unwarped ``size²`` grid's triangles.

    Small for a parameterization close to area-preserving; the measure :func:`equalize_grid`
    lowers.
    """
    size = _require_size(size)
    return _cv(_level(size).surface_areas(identity_warp(size).sphere, _surface_locator(vertices, faces, locator)))


def equalize_grid(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    locator,
    *,
    size: int = 129,
    iterations: int = 15,
) -> GridWarp:
    """Warp a coarse octahedral grid so that its triangles cover nearly equal surface areas.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions.
    faces : (n_faces, 3) int64
        Triangles of the surface.
    locator : remesh.locate.SphereLocator
        Locator of the surface's spherical parameterization ``(sphere, faces)``.
    size : int, optional
        The coarse grid's size ``2^k + 1`` (>= 3). Default 129.
    iterations : int, optional
        Relaxation sweeps per level (levels 9, 17, ..., ``size``). Default 15; 0 = no warp.

    Returns
    -------
    GridWarp
        With ``history`` per level.
    """
    size = _require_size(size)
    if iterations < 0:
        raise ValueError(f"`iterations` must be >= 0, got {iterations}")
    locate = _surface_locator(vertices, faces, locator)

    if iterations == 0:
        return identity_warp(size)
    sizes = [n for n in (2**k + 1 for k in range(1, 31)) if 9 <= n <= size] or [size]
    warp = identity_warp(sizes[0])
    for n in sizes:
        X = warp.points(n).copy() if n != warp.size else warp.sphere.copy()
        level = _level(n)
        areas = level.surface_areas(X, locate)
        before = _cv(areas)
        for _ in range(iterations):
            level.sweep(X, areas)
            areas = level.surface_areas(X, locate)
        warp = GridWarp(n, X, warp.history + [{"size": n, "sweeps": iterations, "cv_before": before, "cv_after": _cv(areas)}])
    return warp
