"""toolkit.distance: sampled two-sided Hausdorff distance against analytic truths."""

from __future__ import annotations

import numpy as np
import pytest

from toolkit import shapes
from toolkit.distance import _closest_on_triangles, hausdorff, point_mesh_distance, sample_surface


def test_nested_cubes_match_the_analytic_distances():
    a = shapes.cube()  # [0, 1]^3
    b_v = (a.vertices - 0.5) * 2.0 + 0.5  # [-0.5, 1.5]^3
    h = hausdorff(a.vertices, a.faces, b_v, a.faces, samples=20_000)
    # Every point of a's surface has a coordinate at 0 or 1: exactly 0.5 from b's nearest face.
    assert h["max_ab"] == pytest.approx(0.5, abs=1e-6)
    # b's corners are the farthest from a: |(0.5, 0.5, 0.5)| away from a's corners.
    assert h["max_ba"] == pytest.approx(0.5 * np.sqrt(3.0), abs=1e-6)
    assert h["hausdorff"] == max(h["max_ab"], h["max_ba"])
    assert 0.5 - 1e-6 <= h["mean"] <= h["rms"] <= h["hausdorff"]


def test_identical_meshes_have_zero_distance_and_is_deterministic():
    m = shapes.ellipsoid((2, 1, 0.5), 2)
    h = hausdorff(m.vertices, m.faces, m.vertices, m.faces, samples=5000)
    assert h["hausdorff"] < 1e-6
    h1 = hausdorff(m.vertices, m.faces, shapes.icosphere(2).vertices, m.faces, samples=5000, seed=4)
    h2 = hausdorff(m.vertices, m.faces, shapes.icosphere(2).vertices, m.faces, samples=5000, seed=4)
    assert h1 == h2


def test_one_sided_bump_is_seen_from_one_side_only():
    base = shapes.icosphere(3)
    v = base.vertices.copy()
    top = int(np.argmax(v[:, 2]))
    v[top] *= 1.5  # a spike of height 0.5 at the north pole
    h = hausdorff(v, base.faces, base.vertices, base.faces, samples=20_000)
    assert h["max_ab"] == pytest.approx(0.5, rel=0.05)  # the spike tip is 0.5 above the sphere mesh
    assert h["max_ba"] < 0.5 * h["max_ab"]


def test_sample_surface_counts_and_barycentrics():
    m = shapes.icosphere(2)
    p, fi, b = sample_surface(m.vertices, m.faces, 1000, seed=1)
    assert len(p) == m.n_vertices + len(m.edges) + 1000
    assert (b >= -1e-12).all()
    np.testing.assert_allclose(b.sum(axis=1), 1.0)
    np.testing.assert_allclose(p, np.einsum("kc,kcd->kd", b, m.vertices[m.faces[fi]]))
    np.testing.assert_allclose(p[: m.n_vertices], m.vertices, atol=1e-15)  # every vertex, in order
    mids = 0.5 * (m.vertices[m.edges[:, 0]] + m.vertices[m.edges[:, 1]])
    got = p[m.n_vertices: m.n_vertices + len(m.edges)]
    np.testing.assert_allclose(got[np.lexsort(got.T)], mids[np.lexsort(mids.T)], atol=1e-15)


def test_closest_point_matches_a_dense_brute_force():
    rng = np.random.default_rng(2)
    tri = rng.normal(size=(3, 3))
    pts = rng.normal(size=(400, 3)) * 2
    q = _closest_on_triangles(pts, *(np.broadcast_to(t, pts.shape) for t in tri))
    # Dense barycentric grid on the triangle: nothing closer than the computed point.
    n = 200
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    g = np.stack([i[keep], j[keep], n - i[keep] - j[keep]], 1) / n @ tri
    dense = np.sqrt(((pts[:, None, :] - g[None]) ** 2).sum(-1)).min(axis=1)
    d = np.linalg.norm(pts - q, axis=1)
    assert (d <= dense + 1e-12).all()
    assert np.abs(d - dense).max() < 0.02  # grid spacing bound


def test_point_mesh_distance_to_a_cube():
    c = shapes.cube()
    pts = np.array([[0.5, 0.5, 2.0], [2.0, 2.0, 2.0], [0.5, 0.5, 0.5], [0.5, 0.5, 0.9]])
    d, _ = point_mesh_distance(pts, c.vertices, c.faces)
    np.testing.assert_allclose(d, [1.0, np.sqrt(3.0), 0.5, 0.1], atol=1e-7)
