"""Geometry image → closed genus-0 mesh."""

import numpy as np
import pytest

from geometryimage.octahedral import MAPS, fold_index, grid_uv, square_to_sphere
from geometryimage.reconstruct import cell_diagonals, grid_topology, mesh_from_image, reconstruct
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
    # With the fixed pattern no face crosses an octahedron edge: on every face each sphere
    # coordinate keeps one sign (the faces of the octahedron are the eight octants).
    v, f, _ = reconstruct(square_to_sphere(grid_uv(n)), diagonal="fixed")
    c = v[f]  # (m, 3 corners, 3 coords)
    tol = 1e-12
    mixed = ((c > tol).any(axis=1) & (c < -tol).any(axis=1)).any(axis=1)
    assert not mixed.any()


def _bumpy_image(n, seed=0):
    """Node positions of a rough star-shaped surface over the sphere grid, glued nodes equal.

    The radius jitters node by node, so the shorter 3D diagonal of a cell is often not the fixed
    pattern's (on the round sphere the fixed diagonal is the shorter one everywhere).
    """
    s = square_to_sphere(grid_uv(n)).reshape(-1, 3)
    canon = fold_index(n).ravel()
    r = 1.0 + 0.6 * np.random.default_rng(seed).uniform(-1.0, 1.0, size=n * n)[canon]
    return (s * r[:, None]).reshape(n, n, 3)


def _faces_as_sets(f):
    return {frozenset(t) for t in map(tuple, f)}


@pytest.mark.parametrize("n", [3, 5, 9, 17, 33])
@pytest.mark.parametrize("diagonal", ["shorter", "fixed"])
@pytest.mark.parametrize("seed", range(4))
def test_both_diagonal_rules_give_a_closed_genus0_outward_mesh(n, diagonal, seed):
    img = _bumpy_image(n, seed)
    v, f, _ = reconstruct(img, diagonal=diagonal)
    t = topology(Mesh(v, f))
    assert problems(t) == [] and t.is_closed_genus0 and t.outward and t.n_unreferenced_vertices == 0
    assert len(_faces_as_sets(f)) == len(f)  # no face twice after welding
    assert (np.sort(f, axis=1)[:, :-1] != np.sort(f, axis=1)[:, 1:]).all()  # no face with a repeated vertex
    # the surface is star-shaped about the origin (radial jitter): every face seen from there is counter-clockwise
    det = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]]))
    assert (det > 0).all()


def test_the_shorter_diagonal_rule_recomputed_from_the_pixels():
    n = 17
    img = _bumpy_image(n, seed=3).astype(np.float32)
    _, f, _ = reconstruct(img)
    weld = grid_topology(n)[1]  # node -> welded vertex (tested on its own below)
    faces = _faces_as_sets(f)
    flat = img.reshape(n * n, 3).astype(np.float64)
    used_bd = 0
    for i in range(n - 1):
        for j in range(n - 1):
            d, c, a, b = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            ac = float(((flat[a] - flat[c]) ** 2).sum())
            bd = float(((flat[b] - flat[d]) ** 2).sum())
            h = (n - 1) // 2
            at_corner = (i in (0, n - 2) and j in (0, n - 2, h - 1, h)) or (j in (0, n - 2) and i in (h - 1, h))
            fixed_bd = (j >= (n - 1) // 2) == (i < (n - 1) // 2)
            want_bd = fixed_bd if (at_corner or ac == bd) else bd < ac
            # the cell's two triangles, in welded vertices, must be the ones along the chosen diagonal
            w = {x: int(weld[x]) for x in (a, b, c, d)}
            tris = (
                {frozenset((w[a], w[b], w[d])), frozenset((w[b], w[c], w[d]))}
                if want_bd
                else {frozenset((w[a], w[b], w[c])), frozenset((w[a], w[c], w[d]))}
            )
            assert tris <= faces, (i, j)
            used_bd += want_bd != fixed_bd
    assert used_bd > 0  # the rule differs from the fixed pattern somewhere
    assert np.array_equal(cell_diagonals(img, "fixed"), cell_diagonals(_bumpy_image(n, seed=4), "fixed"))


@pytest.mark.parametrize("n", [9, 33])
def test_the_shorter_rule_keeps_the_fold_symmetry(n):
    # Rotating the square by 180° about its centre is a symmetry of the octahedral layout and of its
    # border folds ((x, y, z) -> (-x, -y, z)): the image of the turned surface must rebuild the same
    # mesh, cell for cell, so the rule cannot depend on where a cell sits across a fold.
    img = _bumpy_image(n, seed=1)
    turned = img[::-1, ::-1] * np.array([-1.0, -1.0, 1.0])
    v0, f0, _ = reconstruct(img)
    v1, f1, _ = reconstruct(turned)
    back = v1 * np.array([-1.0, -1.0, 1.0])
    order = {tuple(np.round(x, 12)): k for k, x in enumerate(v0)}
    relabel = np.array([order[tuple(np.round(x, 12))] for x in back])
    assert _faces_as_sets(relabel[f1]) == _faces_as_sets(f0)
    assert (cell_diagonals(img) != cell_diagonals(img, "fixed")).sum() > (n - 1) ** 2 // 10  # the rule was used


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
    assert np.abs(implicit - 1).max() < 5e-3  # level-4 chord sag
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
    with pytest.raises(ValueError, match="diagonal"):
        reconstruct(square_to_sphere(grid_uv(5)), diagonal="longer")
