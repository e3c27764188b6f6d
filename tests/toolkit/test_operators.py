"""toolkit.operators: mean value weights and the cotangent Laplacian against their defining properties."""

import numpy as np

from toolkit.operators import (
    TAN_HALF_CEIL,
    TAN_HALF_FLOOR,
    cotan_laplacian,
    edge_lengths,
    mean_value_matrix,
    mean_value_pair_weights,
    mean_value_pairs,
    tan_half_angles,
)
from toolkit.shapes import icosphere, open_disc


def test_tan_half_angles_of_a_right_isosceles_triangle():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    th = tan_half_angles(p, np.array([[0, 1, 2]]))
    np.testing.assert_allclose(th[0], [1.0, np.tan(np.pi / 8), np.tan(np.pi / 8)])
    L = edge_lengths(p, np.array([[0, 1, 2]]))
    np.testing.assert_allclose(L[0], [1.0, np.sqrt(2), 1.0])
    flat = tan_half_angles(np.array([[0.0, 0], [1, 0], [2, 0]]), np.array([[0, 1, 2]]))
    assert (flat >= TAN_HALF_FLOOR).all() and (flat <= TAN_HALF_CEIL).all()


def test_mean_value_weights_have_linear_precision():
    # Floater: mean value coordinates reproduce linear functions, so every interior row of
    # Σ_j w_ij (x_j - x_i) vanishes on a flat mesh
    d = open_disc(rings=4, sectors=10)
    W = mean_value_matrix(d.vertices, d.faces)
    assert (W.data > 0).all()
    interior = np.ones(d.n_vertices, bool)
    interior[np.unique(d.half_edges[d.edge_face_count[d.half_edge_to_edge] == 1])] = False
    deg = np.asarray(W.sum(axis=1)).ravel()
    resid = W @ d.vertices - deg[:, None] * d.vertices
    assert np.abs(resid[interior]).max() < 1e-12


def test_pairs_and_weights_assemble_the_matrix():
    s = icosphere(2)
    rows, cols = mean_value_pairs(s.faces)
    w = mean_value_pair_weights(s.vertices, s.faces)
    assert len(rows) == len(cols) == len(w) == 6 * s.n_faces
    W = mean_value_matrix(s.vertices, s.faces)
    dense = np.zeros((s.n_vertices, s.n_vertices))
    np.add.at(dense, (rows, cols), w)
    np.testing.assert_allclose(W.toarray(), dense, rtol=1e-15)
    scaled = mean_value_matrix(s.vertices, s.faces, face_scale=np.full(s.n_faces, 2.0))
    np.testing.assert_allclose(scaled.toarray(), 2 * dense, rtol=1e-15)


def test_cotan_laplacian_is_symmetric_with_zero_row_sums():
    s = icosphere(3)
    L = cotan_laplacian(s.vertices, s.faces)
    assert abs(L - L.T).max() < 1e-12
    assert np.abs(np.asarray(L.sum(axis=1)).ravel()).max() < 1e-12
    # the Laplacian of a linear function on a sphere points along the normals: x is an eigenfunction
    Lx = L @ s.vertices[:, 0]
    ratio = Lx[np.abs(s.vertices[:, 0]) > 0.5] / s.vertices[np.abs(s.vertices[:, 0]) > 0.5, 0]
    assert ratio.std() < 0.1 * abs(ratio.mean())
