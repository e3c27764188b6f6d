"""toolkit.triangles: determinants, areas, normals and unit vectors against analytic truths."""

import numpy as np
import pytest

from toolkit.shapes import icosphere
from toolkit.triangles import (
    area3,
    det3,
    disk_dets,
    face_cross,
    face_normals,
    flipped_faces,
    log_area_min,
    sphere_dets,
    triangle_areas,
    unit,
    vertex_normals,
)


def test_det3_is_the_triple_product_and_exact_on_tiny_triangles():
    rng = np.random.default_rng(0)
    a, b, c = (unit(rng.normal(size=(500, 3))) for _ in range(3))
    np.testing.assert_allclose(det3(a, b, c), np.einsum("ij,ij->i", a, np.cross(b, c)), atol=1e-14)
    # a tiny positively oriented triangle around the north pole: the translated form keeps
    # its sign and size (a · (b × c) would be rounding noise of |a| = 1)
    eps = 1e-9
    p = unit(np.array([[0, 0, 1.0], [eps, 0, 1.0], [0, eps, 1.0]]))
    d = det3(p[:1], p[1:2], p[2:])
    assert d[0] == pytest.approx(eps * eps, rel=1e-6)


def test_sphere_dets_and_flipped_faces_see_orientation():
    s = icosphere(2)
    assert (sphere_dets(s.vertices, s.faces) > 0).all()
    assert not flipped_faces(s.vertices, s.faces).any()
    assert flipped_faces(s.vertices, s.faces[:, ::-1]).all()
    collapsed = s.vertices.copy()
    collapsed[s.faces[0, 2]] = collapsed[s.faces[0, 0]]
    assert flipped_faces(collapsed, s.faces)[0]  # det = 0 counts as flipped
    # array-likes are accepted
    assert not flipped_faces(s.vertices.tolist(), s.faces.tolist()).any()


def test_disk_dets_are_twice_the_signed_area():
    uv = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 1.0]])
    assert disk_dets(uv, np.array([[0, 1, 2]]))[0] == 2.0
    assert disk_dets(uv, np.array([[0, 2, 1]]))[0] == -2.0


def test_areas_sum_to_the_sphere_and_both_forms_agree_bit_for_bit():
    s = icosphere(4)
    A = triangle_areas(s.vertices, s.faces)
    assert A.sum() == pytest.approx(4 * np.pi, rel=2e-3)  # chord triangles, slightly less
    assert A.sum() < 4 * np.pi
    p = s.vertices[s.faces]
    assert np.array_equal(A, area3(p[:, 0], p[:, 1], p[:, 2]))
    assert np.array_equal(A, 0.5 * np.linalg.norm(face_cross(s.vertices, s.faces), axis=1))


def test_normals_of_a_sphere_point_outward():
    s = icosphere(3)
    n = vertex_normals(s.vertices, s.faces)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, s.vertices), 1.0, atol=2e-3)
    fn = face_normals(s.vertices, s.faces)
    centroids = s.vertices[s.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", fn, centroids) > 0).all()
    np.testing.assert_allclose(np.linalg.norm(fn, axis=1), 1.0)


def test_unit_keeps_zero_vectors_zero():
    x = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(unit(x), [[0.6, 0.8, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(unit(np.array([[1.0, 1.0]]), axis=1), [[2**-0.5, 2**-0.5]])


def test_log_area_min_is_zero_for_a_similar_map():
    s = icosphere(2)
    assert log_area_min(2.0 * s.vertices, s.faces, s.vertices) == pytest.approx(0.0, abs=1e-12)
    squeezed = s.vertices.copy()
    f = s.faces[0]
    squeezed[f[1]] = squeezed[f[0]] + 1e-3 * (squeezed[f[1]] - squeezed[f[0]])
    assert log_area_min(s.vertices, s.faces, squeezed) < -5
