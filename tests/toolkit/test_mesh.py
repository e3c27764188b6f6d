import numpy as np
import pytest

from toolkit import shapes
from toolkit.mesh import Mesh


def test_arrays_are_read_only_copies():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    m = Mesh(v, [[0, 1, 2]])
    v[0, 0] = 5.0
    assert m.vertices[0, 0] == 0.0
    with pytest.raises(ValueError):
        m.vertices[0, 0] = 1.0
    assert m.faces.dtype == np.int64


def test_constructor_never_merges_or_reorders():
    v = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    m = Mesh(v, [[0, 2, 3], [1, 3, 2]])
    assert m.n_vertices == 4
    np.testing.assert_array_equal(m.vertices, v)


def test_attribute_lengths_are_checked():
    with pytest.raises(ValueError, match="expected 3"):
        Mesh(np.eye(3), [[0, 1, 2]], vertex_attrs={"w": np.zeros(2)})
    with pytest.raises(ValueError, match="out of range"):
        Mesh(np.eye(3), [[0, 1, 3]])


def test_derived_quantities_on_icosphere():
    m = shapes.icosphere(3)
    assert m.euler_characteristic == 2
    assert len(m.edges) == 3 * m.n_faces // 2
    assert (m.edge_face_count == 2).all()
    # area and volume converge to the sphere's from below
    assert 0.98 * 4 * np.pi < m.face_areas.sum() < 4 * np.pi
    assert 0.95 * 4 / 3 * np.pi < m.signed_volume < 4 / 3 * np.pi
    # outward normals: n · centroid > 0
    c = m.vertices[m.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", m.face_normals, c) > 0).all()


def test_fingerprint_is_deterministic_and_sensitive():
    a = shapes.icosphere(2)
    b = shapes.icosphere(2)
    assert a.fingerprint == b.fingerprint
    v = a.vertices.copy()
    v[5, 1] += 1e-12
    assert Mesh(v, a.faces).fingerprint != a.fingerprint
    assert a.with_attrs(vertex={"w": np.ones(a.n_vertices)}).fingerprint != a.fingerprint


def test_with_attrs_and_replace():
    m = shapes.icosphere(1)
    m2 = m.with_attrs(vertex={"w": np.arange(m.n_vertices)}, face={"h": np.zeros(m.n_faces, np.int8)}, meta={"k": 1})
    assert "w" in m2.vertex_attrs and m2.has("h") and m2.has("k")
    assert not m.has("w")
    m3 = m2.replace(vertices=m2.vertices * 2)
    assert "w" in m3.vertex_attrs  # same vertex count keeps attributes
    m4 = m2.replace(vertices=m2.vertices[:-1], faces=m2.faces[:0])
    assert "w" not in m4.vertex_attrs
    with pytest.raises(KeyError, match="present: w"):
        m2.vertex_attrs["nope"]
