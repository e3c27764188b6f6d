import numpy as np
import pytest

from toolkit import shapes
from toolkit.errors import MeshValidationError
from toolkit.mesh import Mesh
from toolkit.validate import attach_sphere


def test_positions_or_attribute_are_accepted():
    e = shapes.ellipsoid(level=2)
    sphere = e.vertex_attrs["sphere"]
    bare = e.replace(vertex_attrs={})
    a = attach_sphere(bare, Mesh(sphere, e.faces))
    b = attach_sphere(bare, Mesh(e.vertices, e.faces, vertex_attrs={"sphere": sphere}))
    np.testing.assert_allclose(a.vertex_attrs["sphere"], sphere)
    np.testing.assert_allclose(b.vertex_attrs["sphere"], sphere)


def test_mismatches_are_one_line_errors():
    e = shapes.ellipsoid(level=2)
    sphere = e.vertex_attrs["sphere"]
    with pytest.raises(MeshValidationError, match="162 vertices and 320 faces, but the mesh has 642"):
        attach_sphere(shapes.icosphere(3), Mesh(sphere, e.faces))
    with pytest.raises(MeshValidationError, match="not on the unit sphere"):
        attach_sphere(e, Mesh(sphere * 2, e.faces))
    with pytest.raises(MeshValidationError, match="faces differ"):
        attach_sphere(e, Mesh(sphere, e.faces[:, [1, 2, 0]][::-1]))
    flipped = sphere.copy()
    flipped[0] = -flipped[0]
    with pytest.raises(MeshValidationError, match="flipped or degenerate"):
        attach_sphere(e, Mesh(flipped, e.faces))
