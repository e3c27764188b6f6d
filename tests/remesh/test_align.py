"""remesh.align: the rotation between two spheres is recovered, checked against known rotations."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from remesh.align import align_spheres, rotation_grid, spherical_signal
from remesh.morph import blend, frame_times, matched_scale
from toolkit import shapes


def star_shape(level=3):
    """A star-shaped asymmetric surface over the icosphere: its exact parameterization is the icosphere."""
    s = shapes.icosphere(level)
    S = s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True)
    x, y, z = S.T
    r = 1.0 + 0.35 * x + 0.2 * y**2 - 0.15 * z**3 + 0.1 * x * y
    return S * r[:, None], s.faces, S


def angle_errors(aligned, truth):
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", aligned, truth), -1.0, 1.0)))


def test_rotation_grid_is_unit_and_covers_so3():
    q = rotation_grid(2048)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    # Every random rotation lies close to a grid rotation (angle metric: 2 acos |<q, g>|).
    probe = Rotation.random(300, random_state=0).as_quat()
    nearest = np.degrees(2 * np.arccos(np.clip(np.abs(probe @ q.T).max(axis=1), 0, 1)))
    assert nearest.max() < 25.0
    assert np.median(nearest) < 15.0


def test_signal_is_normalised():
    V, _, _ = star_shape()
    f = spherical_signal(V * 7.0 + 3.0)
    assert np.allclose(f.mean(axis=0), 0.0, atol=1e-12)
    assert np.isclose(np.mean(np.einsum("ij,ij->i", f, f)), 1.0)
    assert np.allclose(spherical_signal(V, "radius")[:, 0], np.linalg.norm(f, axis=1))
    with pytest.raises(ValueError, match="signal"):
        spherical_signal(V, "curvature")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_rotation_of_an_asymmetric_shape_is_recovered(seed):
    V, F, S = star_shape()
    R0 = Rotation.random(random_state=seed).as_matrix()
    a = align_spheres(V, F, S, V, F, S @ R0.T, rotations=1024)
    aligned = (S @ R0.T) @ a.rotation.T
    err = angle_errors(aligned, S)
    assert np.median(err) < 0.1
    assert a.score < 1e-3 and a.score <= a.coarse_score
    assert np.isclose(np.linalg.det(a.rotation), 1.0)


def test_a_scaled_moved_copy_aligns_like_the_shape():
    """The signal is normalised, so a scaled and translated surface gives the same rotation."""
    V, F, S = star_shape()
    R0 = Rotation.from_euler("xyz", [40, -70, 120], degrees=True).as_matrix()
    a = align_spheres(V, F, S, 3.0 * V + [5.0, -2.0, 1.0], F, S @ R0.T, rotations=1024)
    assert np.median(angle_errors((S @ R0.T) @ a.rotation.T, S)) < 0.1


def test_different_triangulations_align():
    """B sampled on a finer icosphere than A: matched through the surface, not the vertex order."""
    Va, Fa, Sa = star_shape(3)
    Vb, Fb, Sb = star_shape(4)
    R0 = Rotation.random(random_state=5).as_matrix()
    a = align_spheres(Va, Fa, Sa, Vb, Fb, Sb @ R0.T, rotations=1024)
    assert np.degrees(Rotation.from_matrix(a.rotation @ R0).magnitude()) < 1.0


def test_blend_endpoints_and_midpoint():
    A = np.random.default_rng(0).normal(size=(10, 3))
    B = A + 1.0
    f = blend(A, B, 5)
    assert f.shape == (5, 10, 3)
    assert np.array_equal(f[0], A) and np.allclose(f[-1], B) and np.allclose(f[2], A + 0.5)
    assert np.allclose(frame_times(3), [0, 0.5, 1])
    with pytest.raises(ValueError):
        blend(A, B[:5], 3)
    with pytest.raises(ValueError):
        frame_times(1)


def test_matched_scale_gives_the_reference_centroid_and_rms_radius():
    rng = np.random.default_rng(1)
    R = rng.normal(size=(50, 3))
    V = rng.normal(size=(80, 3)) * 5.0 + 2.0
    M = matched_scale(V, R)
    assert np.allclose(M.mean(axis=0), R.mean(axis=0))
    rms = lambda X: np.sqrt(np.mean(np.sum((X - X.mean(axis=0)) ** 2, axis=1)))  # noqa: E731
    assert np.isclose(rms(M), rms(R))
    # Only moved and uniformly scaled: the shape (ratios of distances) is kept.
    d = lambda X: np.linalg.norm(X[1:] - X[:-1], axis=1)  # noqa: E731
    assert np.allclose(d(M) / d(V), d(M)[0] / d(V)[0])
