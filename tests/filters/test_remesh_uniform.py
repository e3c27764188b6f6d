"""filters.remesh_uniform: counts, topology, analytic positions, attribute transfer, errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_mesh

from filters.remesh_uniform import FILTER, remesh_uniform
from toolkit import shapes
from toolkit.errors import ParamError, PreconditionError
from toolkit.mesh import Mesh
from toolkit.validate import topology

AXES = np.array([2.0, 1.0, 0.5])


@pytest.fixture(scope="module")
def ell():
    m = shapes.ellipsoid(tuple(AXES), 3)
    s = m.vertex_attrs["sphere"]
    return m.with_attrs(vertex={"normal": m.vertex_normals, "color": 0.5 * (s + 1)})


@pytest.mark.parametrize("k", range(5))
def test_counts_and_closed_genus0_outward(ell, k):
    out, rep = FILTER.run(ell, level=k)
    assert (out.n_faces, out.n_vertices) == (20 * 4**k, 10 * 4**k + 2)
    assert (rep["faces"], rep["vertices"]) == (out.n_faces, out.n_vertices)
    t = topology(out)
    assert t.is_closed_genus0 and t.outward
    v = rep["validation"]
    assert v["ok"] and v["open3d"]["edge_manifold"] and v["open3d"]["euler_characteristic"] == 2


def test_vertices_lie_on_the_ellipsoid_within_the_chord_error(ell):
    out, _ = FILTER.run(ell, level=5)
    q = np.linalg.norm(out.vertices / AXES, axis=1)
    # x -> x / AXES maps the input's chord triangles onto those of the unit level-3 icosphere:
    # remesh points lie between the closest face plane of that icosphere and the unit sphere.
    s = ell.vertex_attrs["sphere"][ell.faces]
    n = np.cross(s[:, 1] - s[:, 0], s[:, 2] - s[:, 0])
    plane = np.einsum("ij,ij->i", n / np.linalg.norm(n, axis=1, keepdims=True), s[:, 0])
    assert (q <= 1 + 1e-9).all() and (q >= plane.min() - 1e-9).all()
    # The 12 icosahedron vertices are input vertices too: exactly on the ellipsoid.
    np.testing.assert_allclose(q[:12], 1.0, atol=1e-9)
    np.testing.assert_allclose(out.vertex_attrs["sphere"], shapes.icosphere(5).vertices)


def test_attributes_are_transferred(ell):
    out, _ = FILTER.run(ell, level=3)
    assert set(out.vertex_attrs) == {"sphere", "normal", "color"}
    np.testing.assert_allclose(np.linalg.norm(out.vertex_attrs["normal"], axis=1), 1.0)
    # The input colour is an affine function of the sphere position, so the interpolated
    # colour is the same affine function of the interpolated chord point's direction... up to
    # the chord projection; compare with the exact evaluation at the located point.
    r = remesh_uniform(ell.vertices, ell.faces, sphere=ell.vertex_attrs["sphere"], level=3)
    chord = np.einsum("kc,kcd->kd", r["source_bary"], ell.vertex_attrs["sphere"][ell.faces[r["source_face"]]])
    np.testing.assert_allclose(out.vertex_attrs["color"], 0.5 * (chord + 1), atol=1e-12)
    assert (np.einsum("ij,ij->i", out.vertex_attrs["normal"], out.vertices) > 0).all()  # outward on a convex shape


def test_deterministic(ell):
    a, _ = FILTER.run(ell, level=4)
    b, _ = FILTER.run(ell, level=4)
    assert a.fingerprint == b.fingerprint


def test_uv_atlas_and_measure(ell):
    out, rep = FILTER.run(ell, level=2, uv_atlas=True, measure=True)
    w = out.face_attrs["wedge_uv"]
    assert w.shape == (out.n_faces, 3, 2) and (w >= 0).all() and (w <= 1).all()
    assert rep["uv_atlas"]["charts"] >= 1 and rep["uv_atlas"]["atlas_vertices"] >= out.n_vertices
    assert 0 < rep["hausdorff"] == pytest.approx(rep["hausdorff_pct"] / 100 * ell.bbox_diagonal)


def test_missing_sphere_is_a_precondition_error():
    with pytest.raises(PreconditionError, match="sphere"):
        FILTER.run(shapes.icosphere(2), level=2)


def test_flipped_parameterization_is_a_precondition_error(ell):
    s = ell.vertex_attrs["sphere"].copy()
    s[0] *= -1.0  # send one vertex to the antipode: its faces flip
    with pytest.raises(PreconditionError, match="flipped"):
        FILTER.run(ell.with_attrs(vertex={"sphere": s}), level=2)


@pytest.mark.parametrize("level", [-1, 9, 2.5, "3"])
def test_bad_level_is_a_param_error(ell, level):
    with pytest.raises(ParamError):
        FILTER.run(ell, level=level)


@pytest.mark.slow
def test_shared_ball_with_radial_parameterization():
    from toolkit.io import read_mesh

    m = read_mesh(shared_mesh("trimesh__ballA"))
    s = m.vertices - m.vertices.mean(axis=0)
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    m = Mesh(m.vertices, m.faces, vertex_attrs={"sphere": s})
    out, rep = FILTER.run(m, level=5, measure=True)
    assert rep["validation"]["ok"]
    assert rep["hausdorff_pct"] < 1.0
