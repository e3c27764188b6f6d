"""remesh.registration: the surface lookup's derivative, an exact map left alone, a perturbed map brought back, pins held."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from remesh.locate import SphereLocator
from remesh.registration import register_map, registration_energy, smoothed, surface_lookup
from toolkit.errors import ParamError, PreconditionError
from toolkit.newton import vertex_frames
from toolkit.shapes import ellipsoid
from toolkit.triangles import flipped_faces, triangle_areas, unit

AXES = (1.8, 1.0, 0.6)  # no rotational symmetry: the exact map is the only nearby minimiser


def shape(level=3):
    e = ellipsoid(AXES, level=level)
    return e.vertices, e.faces, unit(e.vertex_attrs["sphere"])


def copy_of(V, deg=40.0, scale=1.3):
    """A rotated and scaled copy of ``V``: vertex i of the copy is vertex i of the original."""
    R = Rotation.from_rotvec(np.radians(deg) * unit(np.array([0.3, -1.0, 0.4]))).as_matrix()
    return scale * V @ R.T + np.array([0.5, -2.0, 1.0])


def twisted(S, amount=0.35):
    """``S`` turned about z by an angle growing with z and about x with y: smooth, flip-free, far from the identity."""
    a = amount * S[:, 2]
    X = S.copy()
    X[:, 0], X[:, 1] = np.cos(a) * S[:, 0] - np.sin(a) * S[:, 1], np.sin(a) * S[:, 0] + np.cos(a) * S[:, 1]
    b = 0.6 * amount * X[:, 1]
    Y = X.copy()
    Y[:, 1], Y[:, 2] = np.cos(b) * X[:, 1] - np.sin(b) * X[:, 2], np.sin(b) * X[:, 1] + np.cos(b) * X[:, 2]
    return unit(Y)


def surface_error(V, F, S_a, S_b):
    """Distance (per vertex of B) between A's surface over B's sphere points and the true partner (same index)."""
    p, _, _, _ = surface_lookup(SphereLocator(S_a, F), V, S_b)
    return np.linalg.norm(p - V, axis=1)


def test_lookup_derivative_matches_finite_differences():
    V, F, S = shape()
    loc = SphereLocator(S, F)
    rng = np.random.default_rng(1)
    P = unit(rng.normal(size=(200, 3)))
    p, D, fi, bary = surface_lookup(loc, V, P)
    assert (bary.min(axis=1) >= 0).all() and np.allclose(bary.sum(axis=1), 1.0)
    assert np.allclose(np.einsum("kij,kj->ki", D, P), 0.0, atol=1e-9)  # no dependence on the radius
    T = vertex_frames(P)
    h = 1e-6
    for a in range(2):
        q, _, fq, _ = surface_lookup(loc, V, unit(P + h * T[:, :, a]))
        same = fq == fi  # a difference across an edge of A's sphere sees the other face's derivative
        assert same.sum() > 150
        fd = (q - p) / h
        exact = np.einsum("kij,kj->ki", D, T[:, :, a])
        assert np.abs(fd - exact)[same].max() < 1e-4 * np.abs(exact).max()


def test_an_exact_map_is_a_minimum_and_stays():
    V, F, S = shape()
    W = copy_of(V)
    assert registration_energy(V, F, S, W, F, S) < 1e-20
    X, rep = register_map(V, F, S, W, F, S)
    assert np.abs(X - S).max() < 1e-9
    assert rep["energy_after"] <= rep["energy_before"] + 1e-15 and rep["flipped"] == 0


def test_a_perturbed_map_is_brought_back_to_the_truth():
    V, F, S = shape()
    W = copy_of(V)
    start = twisted(S)
    assert not flipped_faces(start, F).any()
    before = surface_error(V, F, S, start)
    X, rep = register_map(V, F, S, W, F, start, iterations=60)
    after = surface_error(V, F, S, X)
    assert before.mean() > 0.03 * np.linalg.norm(np.ptp(V, axis=0))  # the start is far off
    assert after.mean() < 0.02 * before.mean() and after.max() < 0.05 * before.max()
    assert rep["energy_after"] < 1e-3 * rep["energy_before"]
    assert rep["flipped"] == 0 and not flipped_faces(X, F).any()
    assert np.allclose(np.linalg.norm(X, axis=1), 1.0)
    # without the registration's own surface term nothing pulls the map back
    assert registration_energy(V, F, S, W, F, start) > 100 * registration_energy(V, F, S, W, F, X)


def test_pinned_vertices_do_not_move_and_the_rest_still_converges():
    V, F, S = shape()
    W = copy_of(V, deg=-25.0, scale=0.7)
    a = 0.4 * S[:, 2]  # a twist about z: the equator stays, so landmarks there start on their partners
    start = np.stack([np.cos(a) * S[:, 0] - np.sin(a) * S[:, 1], np.sin(a) * S[:, 0] + np.cos(a) * S[:, 1], S[:, 2]], axis=1)
    fixed = np.abs(S[:, 2]) < 1e-12
    assert 10 <= fixed.sum() < len(V) // 4 and not flipped_faces(start, F).any()
    X, rep = register_map(V, F, S, W, F, start, fixed=fixed, iterations=60)
    assert np.array_equal(X[fixed], start[fixed]) and rep["fixed_moved"] == 0.0
    assert not flipped_faces(X, F).any()
    assert surface_error(V, F, S, X).mean() < 0.05 * surface_error(V, F, S, start).mean()
    # pins at wrong places hold there, and the map around them stays flip-free
    wrong = np.zeros(len(V), bool)
    wrong[[0, 17, 123, 300, 511]] = True
    off = twisted(S, 0.25)
    Y, _ = register_map(V, F, S, W, F, off, fixed=wrong, iterations=20)
    assert np.array_equal(Y[wrong], off[wrong]) and not flipped_faces(Y, F).any()
    assert registration_energy(V, F, S, W, F, Y) < registration_energy(V, F, S, W, F, off)


def test_a_different_triangulation_and_coarse_to_fine():
    """B a finer triangulation of the same surface: its true sphere points are A's map at B's positions."""
    V, F, S = shape(level=3)
    Vb, Fb, Sb = shape(level=4)  # the level-3 vertices are the first ones, the rest are midpoints on the sphere
    # B's surface: points of A's surface (the exact map of the ellipsoid is the same radial one)
    start = twisted(Sb, 0.3)
    X, rep = register_map(V, F, S, copy_of(Vb), Fb, start, smoothing=(0.01,), iterations=40)
    p, _, _, _ = surface_lookup(SphereLocator(S, F), V, X)
    p0, _, _, _ = surface_lookup(SphereLocator(S, F), V, start)
    err, err0 = np.linalg.norm(p - Vb, axis=1), np.linalg.norm(p0 - Vb, axis=1)
    assert err.mean() < 0.1 * err0.mean()
    assert [lv["smoothing"] for lv in rep["levels"]] == [0.01, 0.0] and not flipped_faces(X, Fb).any()


def test_smoothing_is_the_heat_flow_of_the_surface_not_of_its_triangulation():
    V, F, _ = shape(level=3)
    W = smoothed(V, F, 0.01)
    area = np.bincount(F.ravel(), np.repeat(triangle_areas(V, F) / 3.0, 3), minlength=len(V))
    assert np.allclose(area @ W, area @ V, atol=1e-12)  # the implicit step keeps the mass-weighted sum
    assert np.ptp(W, axis=0)[0] < 0.95 * np.ptp(V, axis=0)[0]  # and shrinks the long axis
    assert np.allclose(smoothed(2.0 * V, F, 0.01), 2.0 * W)  # the time is relative to the area
    Vf, Ff, _ = shape(level=4)  # a finer triangulation of the same ellipsoid
    assert np.allclose(np.ptp(smoothed(Vf, Ff, 0.01), axis=0), np.ptp(W, axis=0), rtol=0.02)
    assert np.array_equal(smoothed(V, F, 0.0), V)


def test_bad_input_is_refused():
    V, F, S = shape(level=2)
    bad = S.copy()
    bad[F[0]] = bad[F[0]][[1, 0, 2]]  # two corners swapped: folded faces
    with pytest.raises(PreconditionError, match="flipped"):
        register_map(V, F, S, V, F, bad)
    with pytest.raises(ParamError, match="fixed"):
        register_map(V, F, S, V, F, S, fixed=np.zeros(3, bool))
    with pytest.raises(ParamError, match="scale_weight"):
        register_map(V, F, S, V, F, S, scale_weight=-1.0)
    with pytest.raises(ParamError, match="B needs"):
        register_map(V, F, S, V[:, :2], F, S)


def test_sphere_align_register_option_on_spot(tmp_path):
    """The filter's ``register``: spot against a moved copy whose map was twisted; vertex i is the truth."""
    from pathlib import Path

    import symsphere
    from toolkit import registry

    spot = symsphere.parameterize(str(Path(__file__).resolve().parents[2] / "examples" / "spot.obj")).mesh
    S = spot.vertex_attrs["sphere"]
    start = twisted(S, 0.2)
    assert not flipped_faces(start, spot.faces).any()
    copy = spot.replace(vertices=copy_of(spot.vertices, deg=0.0, scale=1.1)).with_attrs(vertex={"sphere": start})
    align = registry.get("sphere_align")
    rigid, _ = align.run(spot, copy, rotations=1024)
    out, report = align.run(spot, copy, rotations=1024, register=True)
    err = surface_error(spot.vertices, spot.faces, S, out.vertex_attrs["sphere"])
    err_rigid = surface_error(spot.vertices, spot.faces, S, rigid.vertex_attrs["sphere"])
    assert err.mean() < 0.1 * err_rigid.mean()
    assert report["registration_iterations"] > 0 and report["registration_energy_after"] < report["registration_energy_before"]
    assert not flipped_faces(out.vertex_attrs["sphere"], spot.faces).any()
    assert np.array_equal(out.vertices, copy.vertices)
