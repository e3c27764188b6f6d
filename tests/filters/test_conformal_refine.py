"""conformal_refine: alternating cotangent-harmonic re-solves reach the conformal map, never flip."""

import numpy as np
import pytest
from conftest import shared_mesh

import filters.conformal_refine as cr_mod
from filters.conformal_refine import FILTER, conformal_refine
from filters.hemisphere_map import hemisphere_map
from filters.symmetry_plane import symmetry_plane
from filters.symmetry_split import symmetry_split
from toolkit.io import read_mesh
from toolkit.measures import distortion
from toolkit.mesh import Mesh
from toolkit.operators import cotan_laplacian
from toolkit.shapes import ellipsoid, icosphere
from toolkit.spheremaps import stereo_project


def _warped_sphere(level=3):
    """A round sphere with a bijective but far from conformal map: the polar angle bent."""
    s = icosphere(level)
    v = s.vertices
    theta = np.arccos(np.clip(v[:, 2], -1, 1))
    g = theta + 0.35 * np.sin(theta) * np.sin(2 * theta)  # monotone in θ, fixes both poles
    phi = np.arctan2(v[:, 1], v[:, 0])
    phi = phi + 0.4 * np.sin(theta) ** 2  # a twist: shears the parallels
    S = np.stack([np.sin(g) * np.cos(phi), np.sin(g) * np.sin(phi), np.cos(g)], axis=1)
    return s, S


def test_a_round_sphere_returns_to_a_conformal_map_of_itself():
    s, S0 = _warped_sphere()
    before = distortion(s.vertices, s.faces, S0)["angle"]
    r = conformal_refine(s.vertices, s.faces, sphere=S0, iterations=6)
    after = distortion(s.vertices, s.faces, r["sphere"])
    assert before > 0.1
    # the conformal self-maps of the sphere are the Möbius maps, which keep chord
    # triangles' angles to first order: the warp is gone up to the discretisation error
    assert after["angle"] < 0.1 * before and after["angle"] < 0.02
    assert after["flips"] == 0 and r["flips"] == 0 and r["rounds"] >= 2
    assert np.allclose(np.linalg.norm(r["sphere"], axis=1), 1)


def test_the_result_is_harmonic_in_the_north_chart():
    # independent recomputation: a discrete conformal map is harmonic in the north chart,
    # i.e. the cotangent Laplacian of its chart positions vanishes on the rows whose ring
    # lies in the cap z > -0.6; the refinement must shrink that residual well below the
    # hemisphere map's (measured 0.0035 vs 0.023)
    e = ellipsoid((1.6, 1.0, 0.8), level=3)
    sp = symmetry_split(e.vertices, e.faces, point=np.zeros(3), normal=np.array([0, 0, 1.0]), mode="plane")
    hm = hemisphere_map(e.vertices, e.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    L = cotan_laplacian(e.vertices, e.faces)

    def residual(S):
        north = S[:, 2] > -0.6
        p = np.zeros((len(S), 2))
        p[north] = stereo_project(S[north], np.zeros(int(north.sum()), bool))
        inner = north & ((L[:, ~north] != 0).sum(axis=1).A1 == 0)  # free rows not touching the boundary
        res = (L[inner] @ p) / L.diagonal()[inner][:, None]
        return float(np.abs(res).max() / np.abs(p[inner]).max())

    r = conformal_refine(e.vertices, e.faces, sphere=hm["sphere"], iterations=6, tol=0.0)
    assert residual(r["sphere"]) < 0.2 * residual(hm["sphere"])
    d0 = distortion(e.vertices, e.faces, hm["sphere"])["angle"]
    assert distortion(e.vertices, e.faces, r["sphere"])["angle"] < 0.5 * d0


def test_a_round_that_folds_is_rejected_and_the_input_returned(monkeypatch):
    s, S0 = _warped_sphere(level=2)
    S0n = S0 / np.linalg.norm(S0, axis=1, keepdims=True)
    real = cr_mod.sphere_dets
    # pretend every re-solved map folds all faces (as the camel's legs do): beyond repair
    monkeypatch.setattr(cr_mod, "sphere_dets", lambda S, F: real(S, F) if np.array_equal(S, S0n) else -np.ones(len(F)))
    r = conformal_refine(s.vertices, s.faces, sphere=S0, iterations=3)
    assert r["rounds"] == 0 and r["stopped_early"] and not r["converged"]
    assert np.array_equal(r["sphere"], S0n) and r["flips"] == 0


def test_a_singular_cap_returns_the_input_instead_of_raising(monkeypatch):
    s, S0 = _warped_sphere(level=2)

    # a cap block that is not positive definite (degenerate triangles): its Cholesky fails
    monkeypatch.setattr(cr_mod.SymmetricFactor, "factor", lambda self, A: False)
    r = conformal_refine(s.vertices, s.faces, sphere=S0)
    assert r["rounds"] == 0 and r["stopped_early"]
    assert np.allclose(r["sphere"], S0 / np.linalg.norm(S0, axis=1, keepdims=True))


def test_bunny_slivers_are_repaired_and_angles_beat_choi():
    bunny = read_mesh(shared_mesh("matthew__bunny"))
    V, F = bunny.vertices, bunny.faces
    pl = symmetry_plane(V, F)
    sp = symmetry_split(V, F, point=pl["point"], normal=pl["normal"])
    hm = hemisphere_map(V, F, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    r = conformal_refine(V, F, sphere=hm["sphere"])
    d = distortion(V, F, r["sphere"])
    # Choi's linear conformal map on this mesh: angle 0.018 with 3 flipped faces
    assert d["flips"] == 0 and d["angle"] < 0.018


def test_errors_determinism_and_wrapper():
    s, S0 = _warped_sphere(level=2)
    north_only = np.abs(S0.copy())
    with pytest.raises(ValueError, match="no vertex with z <= -overlap"):
        conformal_refine(s.vertices, s.faces, sphere=north_only)
    with pytest.raises(ValueError, match="overlap"):
        conformal_refine(s.vertices, s.faces, sphere=S0, overlap=1.0)
    a = conformal_refine(s.vertices, s.faces, sphere=S0)
    b = conformal_refine(s.vertices, s.faces, sphere=S0)
    assert np.array_equal(a["sphere"], b["sphere"])
    out, rep = FILTER.run(Mesh(s.vertices, s.faces, vertex_attrs={"sphere": S0}), iterations=2)
    c = conformal_refine(s.vertices, s.faces, sphere=S0, iterations=2)
    assert np.array_equal(out.vertex_attrs["sphere"], c["sphere"])
    assert rep["rounds"] == c["rounds"] and rep["flips"] == 0
