"""Distortion measures against analytic truths."""

import numpy as np
import pytest

from toolkit.measures import corner_angles, distortion, face_area_ratio, sampling_estimate, solid_angle_ratio
from toolkit.shapes import ellipsoid, icosphere
from toolkit.triangles import flipped_faces


def _rotation(seed=3):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def test_identity_map_of_a_sphere_is_ideal():
    s = icosphere(3)
    d = distortion(s.vertices, s.faces, s.vertices)
    assert d["angle"] == pytest.approx(0.0, abs=1e-12)
    assert d["area"] == pytest.approx(0.0, abs=1e-12)
    assert d["flips"] == 0
    assert d["solid_angle_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert d["stretch_l2"] == pytest.approx(1.0, abs=1e-9)
    assert d["stretch_linf"] == pytest.approx(1.0, abs=1e-9)
    assert d["dilatation_max"] == pytest.approx(1.0, abs=1e-9)
    assert d["log_area_std"] == pytest.approx(0.0, abs=1e-9)


def test_similarity_of_the_surface_changes_nothing():
    s = icosphere(2)
    R = _rotation()
    d = distortion(3.7 * s.vertices @ R.T + 1.0, s.faces, s.vertices)
    assert d["angle"] < 1e-10 and d["area"] < 1e-10
    assert d["stretch_l2"] == pytest.approx(1.0, abs=1e-9)


def test_angle_distortion_matches_an_independent_arccos_recomputation():
    e = ellipsoid((2.0, 1.0, 0.5), level=2)
    V, F, S = e.vertices, e.faces, e.vertex_attrs["sphere"]

    def angles(P):
        out = []
        for k in range(3):
            a = P[F[:, (k + 1) % 3]] - P[F[:, k]]
            b = P[F[:, (k + 2) % 3]] - P[F[:, k]]
            c = (a * b).sum(1) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
            out.append(np.arccos(np.clip(c, -1, 1)))
        return np.stack(out, 1)

    d = distortion(V, F, S)
    assert d["angle"] == pytest.approx(np.abs(angles(V) - angles(S)).mean(), rel=1e-9)
    assert np.allclose(corner_angles(V, F).sum(1), np.pi)
    area_v = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    area_s = np.linalg.norm(np.cross(S[F[:, 1]] - S[F[:, 0]], S[F[:, 2]] - S[F[:, 0]]), axis=1)
    assert d["area"] == pytest.approx(np.abs(area_v / area_v.sum() - area_s / area_s.sum()).sum(), rel=1e-9)
    assert 0 < d["area"] <= 2


def test_stretch_of_a_linear_map_with_known_singular_values():
    # parameter triangle -> surface triangle scaled by 2 along x: singular values 2 and 1
    param = np.array([[0.0, 0, 1], [1, 0, 1], [0, 1, 1]])
    surf = (param - [0, 0, 1]) * np.array([2.0, 1.0, 1.0])
    F = np.array([[0, 1, 2]])
    d = distortion(surf, F, param)
    # L2 = sqrt((4 + 1)/2), normalised by sqrt(A_param / A_surface) = sqrt(1/2)
    assert d["stretch_l2"] == pytest.approx(np.sqrt(5.0) / 2.0, rel=1e-12)
    assert d["stretch_linf"] == pytest.approx(2.0 * np.sqrt(0.5), rel=1e-12)
    assert d["dilatation_mean"] == pytest.approx(2.0, rel=1e-12)


def test_flips_and_solid_angle_see_a_reflected_face():
    s = icosphere(2)
    F = s.faces.copy()
    assert not flipped_faces(s.vertices, F).any()
    S = s.vertices.copy()
    S[:, 0] *= -1  # a reflection: every face flips, total solid angle -4π
    assert flipped_faces(S, F).all()
    assert solid_angle_ratio(S, F) == pytest.approx(-1.0, abs=1e-9)
    d = distortion(s.vertices, F, S)
    assert d["flips"] == len(F)
    # one collapsed face counts as a flip (det <= 0)
    S2 = s.vertices.copy()
    a, b, c = F[0]
    S2[c] = S2[a]
    assert flipped_faces(S2, F)[0]


def test_face_area_ratio_is_one_for_a_similarity_and_averages_to_one():
    s = icosphere(2)
    assert np.allclose(face_area_ratio(2.5 * s.vertices @ _rotation().T - 1.0, s.faces, s.vertices), 1.0)
    e = ellipsoid((2.0, 1.0, 0.5), level=2)
    r = face_area_ratio(e.vertices, e.faces, e.vertex_attrs["sphere"])
    a = e.face_areas / e.face_areas.sum()
    assert r.shape == (len(e.faces),) and np.isclose((a * r).sum(), 1.0) and r.std() > 0.05
    d = distortion(e.vertices, e.faces, e.vertex_attrs["sphere"])
    assert d["log_area_max"] == np.log(r).max()  # the same per-face values as distortion()


def test_sampling_estimate_is_one_for_the_round_sphere_and_similarity_free():
    s = icosphere(4)
    assert sampling_estimate(s.vertices, s.faces, s.vertices) == pytest.approx(1.0, abs=0.01)
    R = _rotation()
    moved = 3.7 * s.vertices @ R.T + 1.0
    assert sampling_estimate(moved, s.faces, s.vertices) == pytest.approx(
        sampling_estimate(s.vertices, s.faces, s.vertices), rel=1e-9
    )


def test_sampling_estimate_grows_when_a_boost_crowds_the_samples():
    # on the sphere the estimate is the area mean of λ⁻⁴ (λ the conformal factor of the map) with
    # the mean of λ² fixed at 1: by Jensen any non-rotation raises it
    from toolkit.spheremaps import mobius_boost

    s = icosphere(4)
    base = sampling_estimate(s.vertices, s.faces, s.vertices)
    boosted = [sampling_estimate(s.vertices, s.faces, mobius_boost(s.vertices, np.array([0.0, 0.0, a]))) for a in (0.2, 0.4)]
    assert base < boosted[0] < boosted[1]


def test_sampling_estimate_matches_an_independent_recomputation():
    e = ellipsoid((2.0, 1.0, 0.5), level=2)
    V, F, S = e.vertices, e.faces, e.vertex_attrs["sphere"]
    from toolkit.triangles import vertex_normals

    N = vertex_normals(V, F)
    sq_x, sq_n, area, chord = [], [], [], []
    for f in F:
        p = S[f]
        e1 = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
        nrm = np.cross(p[1] - p[0], p[2] - p[0])
        e2 = np.cross(nrm / np.linalg.norm(nrm), e1)
        D = np.array([[(p[1] - p[0]) @ e1, (p[2] - p[0]) @ e1], [(p[1] - p[0]) @ e2, (p[2] - p[0]) @ e2]])
        Jx = np.column_stack([V[f[1]] - V[f[0]], V[f[2]] - V[f[0]]]) @ np.linalg.inv(D)
        Jn = np.column_stack([N[f[1]] - N[f[0]], N[f[2]] - N[f[0]]]) @ np.linalg.inv(D)
        sq_x.append((Jx**2).sum() / 2)
        sq_n.append((Jn**2).sum() / 2)
        area.append(np.linalg.norm(np.cross(V[f[1]] - V[f[0]], V[f[2]] - V[f[0]])) / 2)
        chord.append(np.linalg.norm(nrm) / 2)
    sq_x, sq_n, area, chord = map(np.array, (sq_x, sq_n, area, chord))
    want = np.sqrt((area * sq_x * chord.sum() / area.sum() * sq_n * chord.sum() / (4 * np.pi)).sum() / area.sum())
    assert sampling_estimate(V, F, S) == pytest.approx(want, rel=1e-9)
