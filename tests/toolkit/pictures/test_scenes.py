"""toolkit.pictures.scenes: sphere angles and the checker, face subdivision, per-face distortion, kind errors."""

import numpy as np
import pytest

from toolkit.errors import PreconditionError
from toolkit.pictures import scenes as S
from toolkit.shapes import ellipsoid, icosphere


@pytest.fixture(scope="module")
def ell():
    return ellipsoid((1.0, 0.7, 0.5), 3)


def perfect(level=3):
    m = icosphere(level)
    return m.with_attrs(vertex={"sphere": np.array(m.vertices)})


def test_checker_parity_and_angles():
    pts = np.array([[0, 1, 0], [0, -1, 0], [0, 0, 1], [1, 0, 0]], float)
    theta, phi = S.sphere_angles(pts)
    assert np.allclose(theta, [0, np.pi, np.pi / 2, np.pi / 2])
    assert np.allclose(phi[2:], [0, np.pi / 2])
    rng = np.random.default_rng(0)
    p = rng.normal(size=(5000, 3))
    par = S.checker_parity(p, 4)
    assert set(np.unique(par)) == {0, 1}
    assert 0.4 < par.mean() < 0.6  # equal-angle cells: half the directions each colour (by symmetry)
    # crossing one cell boundary in φ flips the colour
    a = np.array([[np.sin(0.3), 0.2, np.cos(0.3)]])
    b = np.array([[np.sin(0.3 + np.pi / 4), 0.2, np.cos(0.3 + np.pi / 4)]])
    assert S.checker_parity(a, 4)[0] != S.checker_parity(b, 4)[0]


@pytest.mark.parametrize("n", [1, 2, 5])
def test_subdivision_template_tiles_the_triangle(n):
    t = S.subdivision_template(n)
    assert t.shape == (n * n, 3, 3)
    assert np.allclose(t.sum(axis=2), 1.0) and (t >= -1e-12).all()
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    sub = np.einsum("scw,wd->scd", t, tri)
    cross = np.cross(sub[:, 1] - sub[:, 0], sub[:, 2] - sub[:, 0])[:, 2]
    assert (cross > 0).all()  # orientation kept
    assert np.isclose(0.5 * cross.sum(), 0.5)  # areas sum to the parent's


def test_face_measures_of_identity_and_ellipsoid(ell):
    m = perfect(2)
    assert np.allclose(S.face_log_area_ratio(m.vertices, m.faces, m.vertex_attrs["sphere"]), 0.0, atol=1e-12)
    assert np.allclose(S.face_angle_distortion(m.vertices, m.faces, m.vertex_attrs["sphere"]), 0.0, atol=1e-9)
    x = S.face_log_area_ratio(ell.vertices, ell.faces, ell.vertex_attrs["sphere"])
    # normalised ratios: the area-weighted mean of 2^x over the model is exactly 1
    a = ell.face_areas / ell.face_areas.sum()
    assert np.isclose((a * 2.0**x).sum(), 1.0)
    assert x.std() > 0.05


def test_kind_errors(ell):
    m = icosphere(1)
    with pytest.raises(PreconditionError, match="sphere"):
        S.scene_for("chessboard", m.vertices, m.faces)
    with pytest.raises(PreconditionError, match="seam"):
        S.scene_for("seam", m.vertices, m.faces)
    with pytest.raises(PreconditionError, match="kind"):
        S.scene_for("zebra", m.vertices, m.faces)
