"""Geometry image → closed genus-0 mesh."""

import numpy as np
import pytest

from geometryimage.octahedral import MAPS, fold_index, grid_uv, square_to_sphere
from geometryimage.reconstruct import grid_topology, mesh_from_image, reconstruct
from geometryimage.sample import sample
from toolkit.mesh import Mesh
from toolkit.shapes import ellipsoid
from toolkit.validate import problems, topology


@pytest.mark.parametrize("n", [3, 5, 9, 33])
@pytest.mark.parametrize("mapping", MAPS)
def test_counts_closed_genus0_outward(n, mapping):
    v, f, vertex_node = reconstruct(square_to_sphere(grid_uv(n), mapping=mapping))
    assert len(v) == (n - 1) ** 2 + 2 and len(f) == 2 * (n - 1) ** 2
    t = topology(Mesh(v, f))
    assert problems(t) == [] and t.is_closed_genus0 and t.genus == 0 and t.outward
    assert t.n_unreferenced_vertices == 0
    # on the unit sphere every face is positively oriented seen from outside (a valid parameterization)
    det = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))
    assert (det > 0).all()


def test_three_by_three_is_the_octahedron():
    v, f, _ = reconstruct(square_to_sphere(grid_uv(3)))
    expected = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])
    d = np.abs(v[:, None, :] - expected[None]).max(axis=2)
    assert (d.min(axis=1) < 1e-15).all() and len(f) == 8


@pytest.mark.parametrize("n", [5, 17])
def test_diagonals_follow_the_octahedron_edges(n):
    # With the right diagonal no face crosses an octahedron edge: on every face each sphere
    # coordinate keeps one sign (the faces of the octahedron are the eight octants).
    v, f, _ = reconstruct(square_to_sphere(grid_uv(n)))
    c = v[f]                                                   # (m, 3 corners, 3 coords)
    tol = 1e-12
    mixed = ((c > tol).any(axis=1) & (c < -tol).any(axis=1)).any(axis=1)
    assert not mixed.any()


def test_glued_nodes_weld_to_one_vertex():
    n = 9
    _, node_to_vertex, vertex_node = grid_topology(n)
    nv = node_to_vertex.reshape(n, n)
    assert np.array_equal(nv[0], nv[0, ::-1]) and np.array_equal(nv[:, -1], nv[::-1, -1])
    assert nv[0, 0] == nv[-1, -1] == 0
    assert np.array_equal(node_to_vertex[vertex_node], np.arange(len(vertex_node)))
    assert np.array_equal(fold_index(n).ravel()[vertex_node], vertex_node)


def test_ellipsoid_image_rebuilds_onto_the_ellipsoid():
    axes = np.array([2.0, 1.0, 0.5])
    egg = ellipsoid(tuple(axes), 4)
    img, ch = sample(egg.vertices, egg.faces, egg.vertex_attrs["sphere"], size=33)
    mesh = mesh_from_image(img, ch)
    assert mesh.n_vertices == 32**2 + 2
    t = topology(mesh)
    assert t.is_closed_genus0 and t.outward
    implicit = ((mesh.vertices / axes) ** 2).sum(axis=1)
    assert np.abs(implicit - 1).max() < 5e-3              # level-4 chord sag
    # vertex i sits above its sphere point
    d = mesh.vertices / axes
    np.testing.assert_allclose(d / np.linalg.norm(d, axis=1, keepdims=True), mesh.vertex_attrs["sphere"], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(mesh.vertex_attrs["normal"], axis=1), 1, atol=1e-12)
    # the rebuilt volume approaches the ellipsoid's 4/3 π abc from below
    exact = 4 / 3 * np.pi * axes.prod()
    assert 0.97 * exact < mesh.signed_volume < exact


def test_mesh_from_image_attributes():
    n = 5
    s = square_to_sphere(grid_uv(n))
    img = np.concatenate([2 * s, s, s[:, :, :1] * 0 + 0.25], axis=2)
    mesh = mesh_from_image(img, ["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z", "mask"])
    assert sorted(mesh.vertex_attrs) == ["mask", "normal", "sphere"]
    assert mesh.vertex_attrs["mask"].shape == (mesh.n_vertices,)
    np.testing.assert_allclose(mesh.vertices, 2 * mesh.vertex_attrs["sphere"], atol=1e-15)


def test_bad_input():
    with pytest.raises(ValueError, match="shape"):
        reconstruct(np.zeros((9, 9, 2)))
    with pytest.raises(ValueError, match="2\\^k"):
        reconstruct(np.zeros((10, 10, 3)))
    bad = square_to_sphere(grid_uv(5))
    bad[2, 2, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        reconstruct(bad)
    with pytest.raises(ValueError, match="P.X"):
        mesh_from_image(np.zeros((5, 5, 3)), ["N.X", "N.Y", "N.Z"])
