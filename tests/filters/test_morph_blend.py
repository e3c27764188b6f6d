"""morph_blend: the blend of two meshes with shared faces, checked against the formula and invariants."""

import numpy as np
import pytest

from toolkit import registry
from toolkit.errors import PreconditionError
from toolkit.mesh import Mesh
from toolkit.shapes import ellipsoid, icosphere
from toolkit.validate import problems, topology


def test_blend_is_linear_and_keeps_faces_and_sphere():
    a = icosphere(3)
    a = a.with_attrs(vertex={"sphere": a.vertices / np.linalg.norm(a.vertices, axis=1, keepdims=True)})
    b = Mesh(a.vertices * [2.0, 1.0, 0.5], a.faces)
    spec = registry.get("morph_blend")
    out, report = spec.run(a, b, t=0.25, match_scale=False)
    assert np.allclose(out.vertices, 0.75 * a.vertices + 0.25 * b.vertices)
    assert np.array_equal(out.faces, a.faces) and problems(topology(out)) == []
    assert np.array_equal(out.vertex_attrs["sphere"], a.vertex_attrs["sphere"])
    assert report["t"] == 0.25
    end, _ = spec.run(a, b, t=1.0, match_scale=False)
    assert np.allclose(end.vertices, b.vertices)


def test_matched_scale_makes_a_moved_scaled_copy_a_fixed_point():
    a = icosphere(2)
    moved = Mesh(a.vertices * 3.0 + 7.0, a.faces)
    out, _ = registry.get("morph_blend").run(a, moved, t=0.6)
    assert np.allclose(out.vertices, a.vertices, atol=1e-12)


def test_different_faces_are_refused():
    a, b = icosphere(2), ellipsoid((1.0, 2.0, 3.0), level=3)
    with pytest.raises(PreconditionError, match="share their faces"):
        registry.get("morph_blend").run(a, b)
    c = Mesh(a.vertices, a.faces[:, [0, 2, 1]])
    with pytest.raises(PreconditionError, match="faces differ"):
        registry.get("morph_blend").run(a, c)
