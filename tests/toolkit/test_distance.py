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
    got = p[m.n_vertices : m.n_vertices + len(m.edges)]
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


# ------------------------------------------------------------- the upper bound
def _grid(g):
    """Barycentric coordinates of the regular grid with ``g`` intervals per edge."""
    i, j = np.meshgrid(np.arange(g + 1), np.arange(g + 1))
    keep = i + j <= g
    return np.stack([i[keep], j[keep], g - i[keep] - j[keep]], axis=1) / g


def _brute_distance(points, vertices, faces):
    """Exact distance of every point to the mesh: every triangle tried (small meshes only)."""
    tri = vertices[faces]
    best = np.full(len(points), np.inf)
    for t in tri:  # one triangle at a time against all points: exhaustive, no BVH
        n = len(points)
        q = _closest_on_triangles(points, *(np.broadcast_to(t[k], (n, 3)) for k in range(3)))
        best = np.minimum(best, np.linalg.norm(points - q, axis=1))
    return best


def _dense_directed(va, fa, vb, fb, g):
    """(max over a dense grid on A of the exact distance to B, the grid's covering radius)."""
    from toolkit.distance import covering_radius

    bary = _grid(g)
    pts = np.einsum("kc,mcd->mkd", bary, va[fa]).reshape(-1, 3)
    tri = va[fa]
    return float(_brute_distance(pts, vb, fb).max()), float(covering_radius(tri[:, 0], tri[:, 1], tri[:, 2]).max() / g)


def test_covering_radius_matches_a_brute_force_on_acute_obtuse_and_thin_triangles():
    from toolkit.distance import covering_radius

    rng = np.random.default_rng(3)
    tri = rng.normal(size=(60, 3, 3))
    tri[0] = [[0, 0, 0], [1, 0, 0], [0.5, 1e-4, 0]]  # a sliver
    tri[1] = [[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0]]  # equilateral: circumradius 1/sqrt(3)
    r = covering_radius(tri[:, 0], tri[:, 1], tri[:, 2])
    assert r[1] == pytest.approx(1 / np.sqrt(3), rel=1e-12)
    bary = _grid(120)
    for t, rt in zip(tri, r):
        p = bary @ t
        brute = np.linalg.norm(p[:, None] - t[None], axis=2).min(axis=1).max()
        spacing = np.linalg.norm(t[1] - t[0]) + np.linalg.norm(t[2] - t[0])
        assert brute <= rt * (1 + 1e-12)
        assert rt <= brute + spacing / 120


def test_the_bound_finds_the_circumcentre_that_samples_miss():
    # A is one acute triangle; B is three small triangles at its corners, each in A's normal cone
    # there, so every point of A is nearest to a corner: the distance A -> B peaks at the
    # circumcentre, at the circumradius, a point no sample lands on.
    A = np.array([[0, 0, 0], [2.0, 0, 0], [0.8, 1.7, 0]])
    eps = 1e-3
    vb = []
    for v in A:
        o = (v - A.mean(axis=0)) / np.linalg.norm(v - A.mean(axis=0))
        vb += [v, v + eps * (o + [0, 0, 1]), v + eps * (o - [0, 0, 1])]
    a, b, c = A
    la, lb, lc = np.linalg.norm(b - c), np.linalg.norm(c - a), np.linalg.norm(a - b)
    circumradius = la * lb * lc / (2 * np.linalg.norm(np.cross(b - a, c - a)))
    from toolkit.distance import BOUND_RTOL

    h = hausdorff(A, [[0, 1, 2]], np.array(vb), np.arange(9).reshape(3, 3), samples=5000)
    assert h["sampled_ab"] < circumradius * (1 - 1e-4)  # the premise: sampling underestimates
    assert circumradius <= h["max_ab"] <= circumradius * (1 + BOUND_RTOL)
    assert h["measured"] <= circumradius * (1 + 1e-12)  # every measured distance is a true one
    assert h["max_ba"] == pytest.approx(eps * np.sqrt(2), rel=1e-6)
    assert h["hausdorff"] == h["max_ab"] and h["bound_converged"]


def test_the_bound_is_above_a_dense_exact_distance_and_close_to_it():
    from toolkit.distance import BOUND_RTOL

    coarse = shapes.icosphere(1)
    rng = np.random.default_rng(5)
    bumpy = shapes.icosphere(2)
    vb = bumpy.vertices * (1 + 0.04 * rng.standard_normal((len(bumpy.vertices), 1)))
    va = coarse.vertices * 0.97
    h = hausdorff(va, coarse.faces, vb, bumpy.faces, samples=2000)
    exact_ab, gap_ab = _dense_directed(va, coarse.faces, vb, bumpy.faces, 24)
    exact_ba, gap_ba = _dense_directed(vb, bumpy.faces, va, coarse.faces, 12)
    # the grids' maxima are below the exact distances and at most their covering radius under
    for reported, dense, gap in ((h["max_ab"], exact_ab, gap_ab), (h["max_ba"], exact_ba, gap_ba)):
        assert reported >= dense
        assert reported <= (dense + gap) * (1 + BOUND_RTOL) + 1e-12
    assert h["hausdorff"] == max(h["max_ab"], h["max_ba"])
    assert h["sampled_ab"] <= h["max_ab"] and h["sampled_ba"] <= h["max_ba"]
