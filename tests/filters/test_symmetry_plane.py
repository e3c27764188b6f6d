"""symmetry_plane: analytic shapes with known mirror planes."""

import numpy as np
import pytest

from filters.symmetry_plane import FILTER, symmetry_plane
from toolkit.mesh import Mesh
from toolkit.shapes import ellipsoid, icosphere


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _angle_deg(n, m):
    return np.degrees(np.arccos(min(1.0, abs(float(np.dot(n, m))))))


@pytest.mark.parametrize("seed", [0, 1])
def test_ellipsoid_planes_are_its_coordinate_planes(seed):
    R = _rotation(seed)
    e = ellipsoid((2.0, 1.3, 0.7), level=3)
    V = e.vertices @ R.T + np.array([0.3, -1.0, 2.0])
    r = symmetry_plane(V, e.faces)
    axes = R.T  # rows: the rotated coordinate axes
    # the winner and every refined candidate are (close to) a coordinate plane
    for n in [r["normal"]] + [c["normal"] for c in r["candidates"]]:
        assert min(_angle_deg(n, a) for a in axes) < 3.0
    assert np.allclose(r["point"], [0.3, -1.0, 2.0], atol=1e-6)
    assert r["asymmetry"] < 0.15  # voxel aliasing of a rotated shape; see the comparison test
    assert abs(np.linalg.norm(r["normal"]) - 1) < 1e-12


def test_asymmetric_shape_scores_worse_than_a_symmetric_one():
    s = icosphere(3)
    V = s.vertices.copy()
    # a bump on one side breaks every mirror symmetry except the planes through its axis
    bump = np.exp(-((V - np.array([0.6, 0.64, 0.48])) ** 2).sum(1) / 0.05)
    twisted = V * (1 + 0.6 * bump)[:, None] + 0.3 * np.column_stack([V[:, 1] * V[:, 2], 0 * V[:, 0], V[:, 0] ** 2])
    sym = symmetry_plane(ellipsoid((2.0, 1.3, 0.7), 3).vertices, s.faces)
    asym = symmetry_plane(twisted, s.faces)
    assert asym["asymmetry"] > 2 * sym["asymmetry"]


def test_deterministic_and_wrapper_matches_core():
    e = ellipsoid((2.0, 1.3, 0.7), level=2)
    a = symmetry_plane(e.vertices, e.faces)
    b = symmetry_plane(e.vertices, e.faces)
    assert a == b
    out, rep = FILTER.run(Mesh(e.vertices, e.faces))
    plane = out.meta["symmetry_plane"]
    assert plane["normal"] == a["normal"] and plane["point"] == a["point"]
    assert rep["asymmetry"] == a["asymmetry"]


def test_bad_resolution_raises():
    e = ellipsoid((2.0, 1.3, 0.7), level=1)
    with pytest.raises(ValueError, match="resolution"):
        symmetry_plane(e.vertices, e.faces, resolution=4)
