import numpy as np
import pytest

from filters.mesh_repair import FILTER, mesh_repair
from toolkit import shapes
from toolkit.errors import MeshValidationError
from toolkit.validate import topology


def _soup(mesh):
    return mesh.vertices[mesh.faces.ravel()], np.arange(3 * mesh.n_faces).reshape(-1, 3)


def test_stl_soup_is_welded_back():
    s = shapes.icosphere(2)
    V, F = _soup(s)
    V2, F2, old_to_new, changes = mesh_repair(V, F)
    assert len(V2) == s.n_vertices and changes["merged_vertices"] == len(V) - s.n_vertices
    assert topology(type(s)(V2, F2)).is_closed_genus0
    np.testing.assert_array_equal(V2[old_to_new], V)  # every soup corner maps to its welded vertex


def test_closed_mesh_with_coincident_vertices_is_left_alone():
    s = shapes.icosphere(2)
    V = s.vertices.copy()
    # two distinct vertices at one position on a closed surface must not be merged
    V[5] = V[7]
    V2, F2, _, changes = mesh_repair(V, s.faces, drop_degenerate=False)
    assert changes["merged_vertices"] == 0 and len(V2) == len(V)


def test_reorients_inward_and_incoherent():
    s = shapes.icosphere(2)
    F = s.faces[:, ::-1].copy()
    _, F2, _, changes = mesh_repair(s.vertices, F)
    assert changes["flipped_inward_faces"] == s.n_faces
    F3 = s.faces.copy()
    F3[:10] = F3[:10, ::-1]
    _, F4, _, changes = mesh_repair(s.vertices, F3)
    t = topology(type(s)(s.vertices, F4))
    assert t.is_closed_genus0 and changes["reoriented_coherently"]


def test_drops_degenerate_and_duplicates_and_closes_holes():
    s = shapes.icosphere(2)
    F = np.vstack([s.faces, s.faces[:2], [[0, 0, 1]]])
    V2, F2, _, changes = mesh_repair(s.vertices, F)
    assert changes["dropped_duplicate_faces"] == 2 and changes["dropped_degenerate_faces"] == 1
    assert len(F2) == s.n_faces
    holed = s.faces[3:]
    out, report = FILTER.run(type(s)(s.vertices, holed), max_hole_edges=10)
    assert topology(out).is_closed_genus0 and report["changes"]["added_hole_faces"] >= 3


def test_unrepairable_fails_clearly():
    with pytest.raises(MeshValidationError, match="cannot repair into a closed genus-0 mesh: not genus 0"):
        FILTER.run(shapes.torus())
    _, report = FILTER.run(shapes.torus(), strict=False)
    assert report["problems"]


def test_scale_invariance():
    for scale in (1e-3, 1e3):
        s = shapes.icosphere(2)
        V, F = _soup(s)
        V2, _, _, _ = mesh_repair(V * scale, F)
        assert len(V2) == s.n_vertices
