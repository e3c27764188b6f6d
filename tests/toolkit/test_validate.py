import numpy as np
import pytest
from conftest import shared_entries, shared_mesh

from toolkit import shapes
from toolkit.errors import MeshValidationError
from toolkit.mesh import Mesh
from toolkit.validate import open3d_topology, problems, require_closed_genus0, topology


def test_icosphere_is_closed_genus0():
    t = topology(shapes.icosphere(2))
    assert t.is_closed_genus0 and t.genus == 0 and t.euler_characteristic == 2 and t.outward
    assert problems(t) == []


def test_torus_has_genus_one():
    t = topology(shapes.torus())
    assert t.genus == 1
    assert problems(t) == ["not genus 0: genus 1 (Euler characteristic 0)"]


def test_open_disc_boundary_counted():
    d = shapes.open_disc(rings=3, sectors=6)
    t = topology(d)
    assert t.n_boundary_loops == 1
    assert t.n_boundary_edges == 18  # outer ring: 6 * 3 vertices
    assert problems(t)[0].startswith("not closed: 1 boundary loop, 18 boundary edges")


def test_two_holes():
    s = shapes.icosphere(2)
    t = topology(Mesh(s.vertices, s.faces[[i for i in range(s.n_faces) if i not in (0, 100)]]))
    assert t.n_boundary_loops == 2 and t.n_boundary_edges == 6


def test_nonmanifold_vertex_and_edge():
    t = topology(shapes.two_tetrahedra())
    assert t.n_nonmanifold_vertices == 1 and t.n_nonmanifold_edges == 0
    s = shapes.icosphere(1)
    extra = np.vstack([s.vertices, [[0, 0, 3.0]]])
    a, b = s.edges[0]
    t2 = topology(Mesh(extra, np.vstack([s.faces, [[a, b, len(s.vertices)]]])))
    assert t2.n_nonmanifold_edges == 1


def test_orientation_problems():
    s = shapes.icosphere(2)
    inward = topology(Mesh(s.vertices, s.faces[:, ::-1]))
    assert inward.genus == 0 and not inward.outward
    assert "point inward" in problems(inward)[0]
    f = s.faces.copy()
    f[0] = f[0, ::-1]
    t = topology(Mesh(s.vertices, f))
    assert t.n_inconsistent_edges == 3


def test_duplicate_degenerate_nonfinite():
    s = shapes.icosphere(1)
    t = topology(Mesh(s.vertices, np.vstack([s.faces, s.faces[:1, [1, 2, 0]]])))
    assert t.n_duplicate_faces == 1
    v = s.vertices.copy()
    a, b, c = s.faces[0]
    v[c] = 0.5 * (v[a] + v[b])  # collinear corner: zero area
    assert topology(Mesh(v, s.faces)).n_degenerate_faces == 1
    v2 = s.vertices.copy()
    v2[3] = np.nan
    assert "non-finite" in problems(topology(Mesh(v2, s.faces)))[0]


def test_two_components():
    a = shapes.icosphere(1)
    b = Mesh(np.vstack([a.vertices, a.vertices + 3]), np.vstack([a.faces, a.faces + a.n_vertices]))
    assert problems(topology(b))[0] == "not one piece: 2 connected components"


def test_require_closed_genus0_raises_one_line():
    with pytest.raises(MeshValidationError, match=r"^n: not genus 0: genus 1"):
        require_closed_genus0(shapes.torus(), "n")


@pytest.mark.parametrize(
    "mesh",
    [shapes.icosphere(2), shapes.torus(), shapes.open_disc(), shapes.two_tetrahedra()],
    ids=["sphere", "torus", "disc", "tetras"],
)
def test_agrees_with_open3d(mesh):
    o = open3d_topology(mesh)
    t = topology(mesh)
    assert o["euler_characteristic"] == t.euler_characteristic
    assert o["vertex_manifold"] == (t.n_nonmanifold_vertices == 0)
    assert o["edge_manifold"] == (t.n_nonmanifold_edges == 0 and t.n_boundary_edges == 0)
    assert o["orientable"] == (t.n_inconsistent_edges == 0)


@pytest.mark.slow
def test_open3d_agrees_on_shared_genus0():
    from toolkit.io import read_mesh

    for entry in shared_entries("genus0")[:6]:
        mesh = read_mesh(shared_mesh(entry["name"]))
        o = open3d_topology(mesh)
        assert o["edge_manifold"] and o["vertex_manifold"] and o["euler_characteristic"] == 2, entry["name"]


@pytest.mark.parametrize("scale", [1e300, 1e-300, 1e60, 1e-60])
def test_overflowing_scale_is_one_error_before_any_arithmetic(scale):
    import warnings

    from toolkit.validate import MAX_DIAGONAL, check_scale

    ball = shapes.icosphere(2)
    mesh = Mesh(ball.vertices * scale, ball.faces)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not one numpy overflow warning on the way
        with pytest.raises(MeshValidationError, match=r"ball: bounding-box diagonal = .*: must be within.*Rescale"):
            require_closed_genus0(mesh, "ball")
    for ok in (MAX_DIAGONAL / 10, 10 / MAX_DIAGONAL, 1e-3, 1e3):  # the ball's diagonal is 2 sqrt(3)
        assert check_scale(ball.vertices * ok) > 0
    assert check_scale(np.zeros((3, 3))) == 0  # coincident points are the degenerate check's business
