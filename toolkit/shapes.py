"""Analytic meshes for tests, benchmarks and examples (exact, deterministic).

``icosphere(level)`` is the icosahedron subdivided ``level`` times (1 -> 4 triangles,
midpoints projected to the unit sphere): ``20·4^k`` faces, ``10·4^k + 2`` vertices,
counter-clockwise seen from outside.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import Delaunay

from toolkit.mesh import Mesh
from toolkit.topology import half_edges
from toolkit.triangles import unit

__all__ = ["icosahedron", "subdivide_sphere", "icosphere", "ellipsoid", "torus", "open_disc", "cube", "two_tetrahedra"]


def icosahedron() -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The regular icosahedron on the unit sphere: (12, 3) vertices, (20, 3) faces, CCW outward."""
    t = (1.0 + 5.0**0.5) / 2.0
    v = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        dtype=np.float64,
    )
    v = unit(v)
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ],
        dtype=np.int64,
    )
    return v, f


def subdivide_sphere(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], project: bool = True
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """One 1->4 midpoint subdivision; new vertices (one per edge) follow the old ones.

    With ``project`` the midpoints are pushed onto the unit sphere.
    """
    f = np.asarray(faces, np.int64)
    n = len(vertices)
    he = half_edges(f)
    und = np.sort(he, axis=1)
    edges, inverse = np.unique(und, axis=0, return_inverse=True)
    mid = 0.5 * (vertices[edges[:, 0]] + vertices[edges[:, 1]])
    if project:
        mid = unit(mid)
    m = inverse.reshape(-1, 3) + n  # m[:, k] = midpoint of edge (corner k, corner k+1)
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    ab, bc, ca = m[:, 0], m[:, 1], m[:, 2]
    new_f = np.concatenate(
        [
            np.stack([a, ab, ca], 1),
            np.stack([b, bc, ab], 1),
            np.stack([c, ca, bc], 1),
            np.stack([ab, bc, ca], 1),
        ]
    )
    return np.vstack([vertices, mid]), new_f


def icosphere(level: int = 2, radius: float = 1.0) -> Mesh:
    """Unit icosphere subdivided ``level`` times, scaled by ``radius``."""
    v, f = icosahedron()
    for _ in range(int(level)):
        v, f = subdivide_sphere(v, f)
    return Mesh(v * radius, f)


def ellipsoid(axes: tuple[float, float, float] = (2.0, 1.0, 0.5), level: int = 3) -> Mesh:
    """Ellipsoid with semi-axes ``axes``; carries the exact parameterization as ``sphere``."""
    s = icosphere(level)
    return Mesh(s.vertices * np.asarray(axes, float), s.faces, vertex_attrs={"sphere": s.vertices})


def torus(major: float = 1.0, minor: float = 0.3, n_major: int = 24, n_minor: int = 12) -> Mesh:
    """A genus-1 torus around the z axis, outward-facing."""
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    u = 2 * np.pi * i / n_major
    w = 2 * np.pi * j / n_minor
    x = (major + minor * np.cos(w)) * np.cos(u)
    y = (major + minor * np.cos(w)) * np.sin(u)
    z = minor * np.sin(w)
    v = np.stack([x, y, z], -1).reshape(-1, 3)
    idx = lambda a, b: (a % n_major) * n_minor + (b % n_minor)  # noqa: E731
    a = idx(i, j)
    b = idx(i + 1, j)
    c = idx(i + 1, j + 1)
    d = idx(i, j + 1)
    f = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return Mesh(v, f)


def open_disc(rings: int = 4, sectors: int = 12) -> Mesh:
    """A flat triangulated unit disc in the z = 0 plane, normal +z (one boundary loop)."""
    pts = [[0.0, 0.0, 0.0]]
    for r in range(1, rings + 1):
        for s in range(sectors * r):
            t = 2 * np.pi * s / (sectors * r)
            pts.append([r / rings * np.cos(t), r / rings * np.sin(t), 0.0])
    v = np.array(pts)
    f = Delaunay(v[:, :2]).simplices.astype(np.int64)
    e1 = v[f[:, 1]] - v[f[:, 0]]
    e2 = v[f[:, 2]] - v[f[:, 0]]
    flip = np.cross(e1, e2)[:, 2] < 0
    f[flip] = f[flip][:, [0, 2, 1]]
    return Mesh(v, f)


def cube() -> Mesh:
    """Unit cube [0, 1]³, 8 vertices, 12 outward triangles."""
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    f = []
    for a, b, c, d in quads:
        f += [(a, b, c), (a, c, d)]
    return Mesh(v, np.array(f))


def two_tetrahedra() -> Mesh:
    """Two tetrahedra sharing one vertex: closed, but non-manifold at vertex 0."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1]], float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3], [0, 4, 5], [0, 6, 4], [0, 5, 6], [4, 6, 5]])
    return Mesh(v, f)
