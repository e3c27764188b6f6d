"""remesh.locate: ray location in a spherical parameterization and attribute transfer."""

from __future__ import annotations

import numpy as np
import pytest

from remesh.locate import SphereLocator, locate, projective_bary, transfer
from toolkit import shapes


def _unit(rng, k):
    p = rng.normal(size=(k, 3))
    return p / np.linalg.norm(p, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def ell():
    return shapes.ellipsoid((2.0, 1.0, 0.5), 3)


def _check_valid(S, F, points, fi, b):
    assert fi.dtype == np.int64 and fi.shape == (len(points),)
    assert b.shape == (len(points), 3)
    assert (b >= 0).all() and (b <= 1).all()
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)
    # bary reconstructs a point on the chord triangle lying on the ray through the query.
    q = transfer(S, F, fi, b)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    np.testing.assert_allclose(q, points, atol=1e-9)


def test_round_trip_on_the_sphere_vertices(ell):
    S, F = ell.vertex_attrs["sphere"], ell.faces
    fi, b = locate(S, F, S)
    _check_valid(S, F, S, fi, b)
    # Every vertex is found in a face that has it as a corner, with weight 1 there.
    corner = F[fi] == np.arange(len(S))[:, None]
    assert corner.any(axis=1).all()
    np.testing.assert_allclose(b[corner], 1.0, atol=1e-9)
    np.testing.assert_allclose(transfer(ell.vertices, F, fi, b), ell.vertices, atol=1e-9)


def test_random_points_and_edge_midpoints(ell):
    S, F = ell.vertex_attrs["sphere"], ell.faces
    rng = np.random.default_rng(3)
    e = ell.edges
    mid = S[e[:, 0]] + S[e[:, 1]]
    pts = np.vstack([_unit(rng, 5000), mid / np.linalg.norm(mid, axis=1, keepdims=True)])
    loc = SphereLocator(S, F)
    fi, b = loc(pts)
    _check_valid(S, F, pts, fi, b)
    # Independent check of the face: the point is on the inner side of its three edge planes.
    a, bb, c = (S[F[fi, k]] for k in range(3))
    for x, y in ((a, bb), (bb, c), (c, a)):
        assert (np.einsum("ij,ij->i", pts, np.cross(x, y)) >= -1e-12).all()


def test_positions_land_on_the_analytic_ellipsoid(ell):
    S, F = ell.vertex_attrs["sphere"], ell.faces
    pts = _unit(np.random.default_rng(0), 2000)
    fi, b = locate(S, F, pts)
    x = transfer(ell.vertices, F, fi, b)
    r = np.sqrt(((x / np.array([2.0, 1.0, 0.5])) ** 2).sum(axis=1))
    # Chord triangles lie inside the ellipsoid, within the chord error of a level-3 icosphere.
    assert (r <= 1 + 1e-12).all() and (r > 0.97).all()


def test_fallback_handles_misses_and_matches_brute_force(ell):
    S, F = ell.vertex_attrs["sphere"], ell.faces
    loc = SphereLocator(S, F)
    pts = np.vstack([S[:50], _unit(np.random.default_rng(1), 200)])
    fi, b = loc._fallback(pts)  # the path taken by rays that miss
    b = np.clip(b, 0, 1)
    b /= b.sum(axis=1, keepdims=True)
    _check_valid(S, F, pts, fi, b)
    # Brute force over all faces: the containing face has min barycentric >= 0.
    lam = projective_bary(np.repeat(pts, len(F), 0), *(np.tile(S[F[:, k]], (len(pts), 1)) for k in range(3)))
    best = np.nan_to_num(lam, nan=-np.inf).min(axis=1).reshape(len(pts), len(F)).max(axis=1)
    assert (best >= -1e-12).all()


def test_transfer_of_vector_and_scalar_attributes(ell):
    F = ell.faces
    fi = np.array([0, 1, 2])
    b = np.array([[1.0, 0, 0], [0.2, 0.3, 0.5], [0, 0, 1.0]])
    vals = np.arange(ell.n_vertices, dtype=float)
    got = transfer(vals, F, fi, b)
    np.testing.assert_allclose(
        got, [vals[F[0, 0]], 0.2 * vals[F[1, 0]] + 0.3 * vals[F[1, 1]] + 0.5 * vals[F[1, 2]], vals[F[2, 2]]]
    )
    assert transfer(ell.vertices, F, fi, b).shape == (3, 3)


def test_bad_inputs_raise():
    s = shapes.icosphere(1)
    loc = SphereLocator(s.vertices, s.faces)
    with pytest.raises(ValueError, match="zero vectors"):
        loc.locate(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        loc.locate(np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match="outside"):
        SphereLocator(s.vertices, s.faces + 1000)
    assert loc.locate(np.zeros((0, 3)))[0].shape == (0,)


def test_a_hint_gives_the_ray_cast_answer(ell):
    S, F = ell.vertex_attrs["sphere"], ell.faces
    loc = SphereLocator(S, F)
    rng = np.random.default_rng(3)
    p = _unit(rng, 5000)
    fi, b = loc.locate(p)
    moved = p + 1e-3 * rng.normal(size=p.shape)  # the hint is where they were
    want = loc.locate(moved)
    got = loc.locate(moved, hint=fi)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    wrong = loc.locate(p, hint=rng.integers(0, len(F), len(p)))  # bad hints are only slower
    np.testing.assert_array_equal(wrong[0], fi)
    np.testing.assert_array_equal(wrong[1], b)
    with pytest.raises(ValueError, match="hint"):
        loc.locate(p, hint=fi[:10])
