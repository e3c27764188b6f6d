"""Two-sided surface distances between triangle meshes (sampled Hausdorff).

:func:`hausdorff` samples each mesh (all vertices, all edge midpoints and
area-uniform random points from a seeded generator) and measures the distance of
every sample to the *other* mesh with Open3D's ``RaycastingScene``
(``compute_closest_points``: exact point-triangle distance over a BVH).

Why Open3D and not pymeshlab's ``get_hausdorff_distance``: both compute exact
point-to-triangle distances and their maxima agree to float32 precision, but pymeshlab needs
one call per direction, each copying both meshes into a MeshSet, and is the slower of the
two (README.md, "Measured"). Open3D works in float32, so the points and the target mesh
are moved to the target's bounding-box centre and scaled to a unit diagonal first (the
answer is then the same at any scale), and the distance to the triangle Open3D returns is
re-measured in float64 in mesh units. Sampling is ours (numpy, seeded), so the result is
deterministic and independent of pymeshlab's sampler.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.triangles import triangle_areas

__all__ = ["hausdorff", "sample_surface", "point_mesh_distance"]


def sample_surface(
    vertices: Any, faces: Any, n_samples: int, *, seed: int = 0, include_vertices: bool = True,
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
    fid, bar = [], []
    if include_vertices and m:
        # One face per referenced vertex: the first corner that names it.
        corner_vertex = f.ravel()
        _, first = np.unique(corner_vertex, return_index=True)
        b = np.zeros((len(first), 3))
        b[np.arange(len(first)), first % 3] = 1.0
        fid.append(first // 3)
        bar.append(b)
    if include_edges and m:
        a, b = f.ravel(), np.roll(f, -1, axis=1).ravel()
        key = np.minimum(a, b) * (int(f.max()) + 1) + np.maximum(a, b)  # 1-D keys: fast unique
        _, first = np.unique(key, return_index=True)
        k = first % 3
        b = np.zeros((len(first), 3))
        b[np.arange(len(first)), k] = 0.5
        b[np.arange(len(first)), (k + 1) % 3] = 0.5
        fid.append(first // 3)
        bar.append(b)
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
    if not fid:
        return np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3))
    face_index = np.concatenate(fid).astype(np.int64)
    bary = np.concatenate(bar)
    points = np.einsum("kc,kcd->kd", bary, v[f[face_index]])
    return points, face_index, bary


def _closest_on_triangles(p: NDArray, a: NDArray, b: NDArray, c: NDArray) -> NDArray:
    """Closest points on triangles (a, b, c) to points p, float64, vectorised (Ericson 5.1.5)."""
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
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        out = a + ab * v[:, None] + ac * w[:, None]  # interior
        # Edge regions.
        t_ab = np.where(d1 - d3 != 0, d1 / (d1 - d3), 0.0)
        m_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        out = np.where(m_ab[:, None], a + ab * t_ab[:, None], out)
        t_ac = np.where(d2 - d6 != 0, d2 / (d2 - d6), 0.0)
        m_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        out = np.where(m_ac[:, None], a + ac * t_ac[:, None], out)
        den_bc = (d4 - d3) + (d5 - d6)
        t_bc = np.where(den_bc != 0, (d4 - d3) / den_bc, 0.0)
        m_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        out = np.where(m_bc[:, None], b + (c - b) * t_bc[:, None], out)
    # Vertex regions (checked last: they take precedence).
    out = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, out)
    out = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, out)
    out = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, out)
    return out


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
    """
    from toolkit.open3d_support import o3d

    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    p = np.asarray(points, np.float64).reshape(-1, 3)
    if len(f) == 0:
        raise ValueError("`faces` is empty: no surface to measure distances to")
    # Open3D works in float32 with its own tolerances: query in coordinates normalized by the
    # mesh's bounding box (centre at 0, unit diagonal) so the answer does not depend on scale.
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    scale = float(np.linalg.norm(hi - lo)) or 1.0
    core = o3d().core
    scene = o3d().t.geometry.RaycastingScene()
    scene.add_triangles(core.Tensor(((v - centre) / scale).astype(np.float32)), core.Tensor(f.astype(np.uint32)))
    ans = scene.compute_closest_points(core.Tensor(((p - centre) / scale).astype(np.float32)))
    prim = ans["primitive_ids"].numpy().astype(np.int64)
    prim = np.clip(prim, 0, len(f) - 1)
    tri = v[f[prim]]
    q = _closest_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
    return np.linalg.norm(p - q, axis=1), prim


def hausdorff(
    vertices_a: Any, faces_a: Any, vertices_b: Any, faces_b: Any, *, samples: int = 100_000, seed: int = 0,
    return_samples: bool = False,
) -> dict[str, float] | tuple[dict[str, float], dict[str, tuple]]:
    """Two-sided sampled Hausdorff distance between two triangle meshes, in mesh units.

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
        with the sample locations on their own mesh and their distances to the other.

    Returns
    -------
    dict
        ``max_ab`` (largest distance of a sample of A to B), ``max_ba``,
        ``hausdorff = max(max_ab, max_ba)``, ``mean`` and ``rms`` over the samples of
        both sides, ``n_samples_a``, ``n_samples_b``. A sampled Hausdorff distance is a
        lower bound of the true one; with vertices and edge midpoints included it is
        exact for the vertex-to-surface part.
    """
    pa, fa, ba = sample_surface(vertices_a, faces_a, samples, seed=seed)
    pb, fb, bb = sample_surface(vertices_b, faces_b, samples, seed=seed + 1)
    dab, _ = point_mesh_distance(pa, vertices_b, faces_b)
    dba, _ = point_mesh_distance(pb, vertices_a, faces_a)
    both = np.concatenate([dab, dba])
    out = {
        "max_ab": float(dab.max()) if len(dab) else 0.0,
        "max_ba": float(dba.max()) if len(dba) else 0.0,
        "hausdorff": float(max(dab.max(initial=0.0), dba.max(initial=0.0))),
        "mean": float(both.mean()) if len(both) else 0.0,
        "rms": float(np.sqrt(np.mean(both ** 2))) if len(both) else 0.0,
        "n_samples_a": int(len(pa)),
        "n_samples_b": int(len(pb)),
    }
    if return_samples:
        return out, {"a": (fa, ba, dab), "b": (fb, bb, dba)}
    return out
