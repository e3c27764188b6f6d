"""geometryimage.equalize: the area-equalizing, fold-free warp of the sample grid."""

import numpy as np
import pytest
from conftest import squeezed_cap_mesh

from filters.geometry_image import FILTER, geometry_image
from geometryimage.equalize import coarse_area_cv, equalize_grid, identity_warp
from geometryimage.octahedral import grid_sphere
from geometryimage.reconstruct import grid_topology
from remesh.locate import SphereLocator
from toolkit.errors import ParamError
from toolkit.shapes import icosphere
from toolkit.triangles import flipped_faces
from toolkit.validate import topology

SAMPLES = 20_000


@pytest.fixture(scope="module")
def squeezed():
    """A unit sphere whose parameterization squeezes the cap θ < 0.5 eightfold (64x in area)."""
    m = squeezed_cap_mesh(level=4, squeeze=8.0)
    return m, SphereLocator(m.vertex_attrs["sphere"], m.faces)


@pytest.fixture(scope="module")
def warp(squeezed):
    m, loc = squeezed
    return equalize_grid(m.vertices, m.faces, loc, size=33, iterations=15)


def test_unwarped_grid_reproduces_the_octahedral_nodes():
    w = identity_warp(33)
    for n in (3, 9, 33):  # nested grids: the coarse vertices themselves
        _, _, vertex_node = grid_topology(n)
        assert np.array_equal(w.points(n), grid_sphere(n).reshape(-1, 3)[vertex_node])
    p = w.points(129)  # finer: barycentric in the coarse triangles, on the unit sphere
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 1.0)
    _, _, vertex_node = grid_topology(129)
    i, j = np.divmod(vertex_node, 129)
    on_coarse = (i % 4 == 0) & (j % 4 == 0)
    np.testing.assert_allclose(p[on_coarse], grid_sphere(129).reshape(-1, 3)[vertex_node[on_coarse]], atol=1e-15)
    assert np.abs(p - grid_sphere(129).reshape(-1, 3)[vertex_node]).max() < 0.02


def test_warp_evens_out_surface_areas_without_folding(squeezed, warp):
    m, loc = squeezed
    before = coarse_area_cv(m.vertices, m.faces, loc, 33)
    assert before > 1.0  # 64x squeeze: very uneven
    assert warp.history[-1]["cv_before"] > warp.history[-1]["cv_after"]
    assert warp.history[-1]["cv_after"] < 0.4 * before
    assert [h["size"] for h in warp.history] == [9, 17, 33]
    for n in (9, 33, 65, 257):  # coarse and interpolated grids
        faces, _, _ = grid_topology(n)
        assert flipped_faces(warp.points(n), faces).sum() == 0
    # the squeezed cap (z > cos 0.5 on the surface, within 0.0625 rad on the sphere) gets more nodes
    cap = warp.points(65)[:, 2] > np.cos(0.5 / 8)
    plain = identity_warp(65).sphere[:, 2] > np.cos(0.5 / 8)
    assert cap.sum() > 10 * plain.sum()


def test_deterministic(squeezed, warp):
    m, loc = squeezed
    again = equalize_grid(m.vertices, m.faces, loc, size=33, iterations=15)
    assert np.array_equal(again.sphere, warp.sphere)


def test_warped_image_is_far_more_accurate_and_still_a_valid_geometry_image(squeezed):
    m, _ = squeezed
    S = m.vertex_attrs["sphere"]
    plain = geometry_image(m.vertices, m.faces, S, size=65, equalize="off", samples=SAMPLES)
    warped = geometry_image(m.vertices, m.faces, S, size=65, equalize="on", equalize_size=33, samples=SAMPLES)
    assert warped.equalize["used"] and not plain.equalize["used"]
    assert warped.measured["hausdorff"] < 0.25 * plain.measured["hausdorff"]
    a = warped.image
    assert np.array_equal(a[0], a[0, ::-1]) and np.array_equal(a[-1], a[-1, ::-1])  # border folds
    assert np.array_equal(a[:, 0], a[::-1, 0]) and np.array_equal(a[:, -1], a[::-1, -1])
    out, rep = FILTER.run(m, size=65, equalize="on", equalize_size=33, samples=SAMPLES)
    t = topology(out)
    assert t.is_closed_genus0 and t.outward
    assert flipped_faces(out.vertex_attrs["sphere"], out.faces).sum() == 0  # the warped nodes
    assert rep["equalize"]["used"] and out.meta["geometry_image"]["equalize"]["used"]
    # error-bound mode: the warp reaches 0.5 % at a smaller size
    eps = 0.005 * m.bbox_diagonal
    by_error = [
        geometry_image(m.vertices, m.faces, S, error=eps, equalize=mode, equalize_size=33, samples=SAMPLES, max_size=257)
        for mode in ("off", "on")
    ]
    assert all(g.error_met for g in by_error)
    assert by_error[1].size < by_error[0].size


def test_auto_leaves_an_area_preserving_parameterization_alone():
    s = icosphere(3)
    m = s.with_attrs(vertex={"sphere": s.vertices})
    g = geometry_image(m.vertices, m.faces, s.vertices, size=17, equalize="auto", samples=SAMPLES)
    assert not g.equalize["used"] and g.equalize["area_cv_before"] < 0.1 and g.sphere is None
    off = geometry_image(m.vertices, m.faces, s.vertices, size=17, equalize="off", samples=SAMPLES)
    assert np.array_equal(g.image, off.image)


def test_bad_equalize_arguments(squeezed):
    m, loc = squeezed
    S = m.vertex_attrs["sphere"]
    with pytest.raises(ValueError, match="equalize"):
        geometry_image(m.vertices, m.faces, S, size=9, equalize="maybe")
    with pytest.raises(ValueError, match="equalize_size"):
        geometry_image(m.vertices, m.faces, S, size=9, equalize_size=100)
    with pytest.raises(ValueError, match="equalize_sweeps"):
        geometry_image(m.vertices, m.faces, S, size=9, equalize="on", equalize_sweeps=0)
    with pytest.raises(ValueError, match="iterations"):
        equalize_grid(m.vertices, m.faces, loc, size=9, iterations=-1)
    with pytest.raises(ParamError, match="equalize_size"):
        FILTER.run(m, size=9, equalize_size=100)
