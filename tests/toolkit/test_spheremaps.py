"""toolkit.spheremaps: stereographic charts, the lift of two halves, Möbius boosts, seam angles."""

import numpy as np
import pytest

from toolkit.shapes import icosphere
from toolkit.spheremaps import (
    dirichlet_complex,
    lift_halves,
    mobius_boost,
    most_regular_face,
    normal_alignment,
    seam_arc_angles,
    south_lift,
    stereo_lift,
    stereo_project,
)
from toolkit.triangles import flipped_faces


def test_stereographic_lift_round_trip():
    uv = np.random.default_rng(0).uniform(-0.7, 0.7, size=(50, 2))
    for south in (np.zeros(50, bool), np.ones(50, bool)):
        S = stereo_lift(uv, south)
        assert np.allclose(np.linalg.norm(S, axis=1), 1)
        assert np.allclose(stereo_project(S, south), uv)
        assert ((S[:, 2] < 0) == south).all()  # the unit disk lands on its hemisphere


def test_lift_halves_puts_the_seam_exactly_on_the_equator():
    t = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    uv = np.vstack([np.column_stack([np.cos(t), np.sin(t)]) * (1 + 1e-9), [[0.1, 0.2], [0.3, -0.1]]])
    seam = np.arange(len(uv)) < 7
    S = lift_halves(uv, np.array([False] * 8 + [True]), seam)
    assert (S[seam, 2] == 0).all()
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0, rtol=0, atol=1e-15)
    assert S[7, 2] > 0 and S[8, 2] < 0


def test_mobius_boost_is_an_orientation_preserving_sphere_map():
    s = icosphere(3)
    a = np.array([0.3, -0.2, 0.4])
    T = mobius_boost(s.vertices, a)
    np.testing.assert_allclose(np.linalg.norm(T, axis=1), 1.0, atol=1e-15)
    assert not flipped_faces(T, s.faces).any()
    np.testing.assert_allclose(mobius_boost(s.vertices, np.zeros(3)), s.vertices, atol=1e-15)
    # the boost pushes area away from a: the cap around a shrinks
    assert (T @ (a / np.linalg.norm(a)) > 0).sum() < (s.vertices @ a > 0).sum()


def test_seam_arc_angles_follow_the_arc_length():
    t = np.array([0.0, 1.0, 1.5, 4.0])
    pts = np.column_stack([np.cos(t), np.sin(t), np.zeros(4)])
    th = seam_arc_angles(pts, np.arange(4))
    seg = np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1)
    assert th[0] == 0 and (np.diff(th) > 0).all() and th[-1] < 2 * np.pi
    assert th[1] == pytest.approx(2 * np.pi * seg[0] / seg.sum())


def test_normal_alignment_recovers_a_known_rotation():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    normals = rng.normal(size=(200, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    R0 = Rotation.from_rotvec([0.4, -1.1, 2.0]).as_matrix()
    sphere = normals @ R0  # sphere = R0ᵀ n: the best rotation turns it back by R0
    w = rng.uniform(0.5, 2.0, size=200)
    R, before, after = normal_alignment(sphere, normals, w)
    np.testing.assert_allclose(R, R0, atol=1e-12)
    assert after == pytest.approx(1.0) and before < 0.9
    # noisy normals: still a proper rotation, and no other rotation scores higher
    noisy = normals + 0.3 * rng.normal(size=normals.shape)
    R, _, after = normal_alignment(sphere, noisy, w)
    assert np.linalg.det(R) == pytest.approx(1.0) and np.allclose(R @ R.T, np.eye(3))
    for Q in Rotation.random(50, random_state=2).as_matrix():
        assert np.einsum("ij,ij,i->", sphere @ (Q @ R).T, noisy, w) / w.sum() <= after + 1e-12
    # a reflection would score higher on mirrored data, but only rotations are returned
    R, _, _ = normal_alignment(sphere, -normals, w)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_most_regular_face_picks_the_equilateral_one():
    h = np.sqrt(3) / 2
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [4, 0, 0], [3.5, h, 0], [6, 0, 0], [9, 0, 0], [7, 0.05, 0]], float)
    F = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
    assert most_regular_face(V, F) == 1
    assert 0 <= most_regular_face(icosphere(0).vertices, icosphere(0).faces) < 20


def test_south_lift_puts_the_origin_at_the_south_pole_on_the_unit_sphere():
    z = np.array([0.0, 1.0, 1j, 3.0 - 2.0j])
    S = south_lift(z)
    assert np.allclose(np.linalg.norm(S, axis=1), 1.0)
    assert np.allclose(S[0], [0, 0, -1]) and np.allclose(S[1], [1, 0, 0]) and np.allclose(S[2], [0, 1, 0])


def test_dirichlet_complex_interpolates_linearly_on_a_path():
    import scipy.sparse as sp

    n = 6
    L = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tocsr()
    z = dirichlet_complex(L, np.array([0, n - 1]), np.array([0.0, 5.0 + 5.0j]))
    assert np.allclose(z, np.arange(n) * (1 + 1j))
