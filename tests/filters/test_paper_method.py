"""The paper preset: its refinement's defining weights, its fixed point, and a flip-free pipeline."""

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from filters.hemisphere_map import hemisphere_map
from filters.quasi_harmonic_refine import quasi_harmonic_refine
from filters.spherical_parameterize import PAPER_SETTINGS, spherical_parameterize
from filters.symmetry_split import symmetry_split
from toolkit.measures import distortion
from toolkit.operators import quasi_harmonic_tensors, tensor_mean_value_matrix
from toolkit.shapes import ellipsoid
from toolkit.sparse import DirichletSolver
from toolkit.spheremaps import lift_halves, stereo_lift, stereo_project
from toolkit.triangles import disk_dets, triangle_areas


def _ellipsoid_halves(level=3):
    m = ellipsoid((2.0, 1.0, 0.6), level=level)
    sp = symmetry_split(m.vertices, m.faces, point=np.zeros(3), normal=np.array([1.0, 0, 0]), mode="plane")
    hm = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    return m, sp, hm


def test_isotropic_step_is_the_mean_value_solve_of_triangles_mapped_by_det_c():
    # one re-solve against an independent assembly: every current disk triangle mapped by
    # (det C)^½ I, C = B⁻¹A with B = √τ I, mean value weights of the mapped triangles
    m, sp, hm = _ellipsoid_halves()
    V, F, uv = m.vertices, m.faces, hm["disk_uv"]
    disk_area = 0.5 * np.abs(disk_dets(uv, F))
    tau = triangle_areas(stereo_lift(uv, hm["south"]), F) / disk_area
    C = quasi_harmonic_tensors(uv, V, F, tau, exponent=0.5)
    det_c = np.linalg.det(C)
    # the closed form of the docstring: (det C)^-½ = (sphere chord area / surface area)^½
    chord = triangle_areas(lift_halves(uv, hm["south"], sp["seam"]), F)
    assert np.allclose(det_c**-0.5, np.sqrt(chord / triangle_areas(V, F)), rtol=1e-6)
    W = tensor_mean_value_matrix(uv, V, F, np.sqrt(det_c)[:, None, None] * np.eye(2))
    expected = DirichletSolver(sp["seam"]).solve(W, uv)
    r = quasi_harmonic_refine(
        V,
        F,
        disk_uv=uv,
        face_half=sp["face_half"],
        seam=sp["seam"],
        iterations=1,
        mode="isotropic",
        tau_exponent=0.5,
        expand_iterations=0,
    )
    assert r["repaired"] == 0 and r["iterations_done"] == 1
    assert np.abs(r["disk_uv"] - expected).max() < 1e-9
    assert np.abs(r["disk_uv"] - uv).max() > 1e-3  # the step does move this map


def _sphere_with_equator(n_ring=24, n_cap=150, seed=5):
    """A unit-sphere mesh (convex hull) whose vertices include a ring on the equator."""
    rng = np.random.default_rng(seed)
    t = 2 * np.pi * np.arange(n_ring) / n_ring
    ring = np.column_stack([np.cos(t), np.sin(t), np.zeros(n_ring)])
    p = rng.normal(size=(4 * n_cap, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    p = p[np.abs(p[:, 2]) > 0.15][:n_cap]
    V = np.vstack([ring, p])
    F = ConvexHull(V).simplices.astype(np.int64)
    flip = np.einsum("ij,ij->i", np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), V[F].sum(axis=1)) < 0
    F[flip] = F[flip][:, ::-1]
    return V, F


def test_an_area_faithful_map_is_the_isotropic_fixed_point():
    # the sphere's own vertices as its map: every sphere/surface area ratio is 1, so the
    # factors are uniform and the disk map's own weights reproduce it (linear precision)
    V, F = _sphere_with_equator()
    seam = np.abs(V[:, 2]) < 1e-12
    face_half = (V[F, 2].sum(axis=1) < 0).astype(np.int8)
    south = (V[:, 2] < 0) & ~seam
    uv = stereo_project(V, south)
    r = quasi_harmonic_refine(
        V, F, disk_uv=uv, face_half=face_half, seam=seam, iterations=3, mode="isotropic", expand_iterations=0
    )
    assert r["iterations_done"] == 3 and r["repaired"] == 0
    assert np.abs(r["sphere"] - V).max() < 1e-9
    # the closed-form reading (3D weights × τ^½) does not keep it: it is another map
    r2 = quasi_harmonic_refine(
        V, F, disk_uv=uv, face_half=face_half, seam=seam, iterations=3, mode="recompute", expand_iterations=0
    )
    assert np.abs(r2["sphere"] - V).max() > 1e-3


def test_the_paper_preset_is_flip_free_and_trades_angle_for_area():
    m = ellipsoid((2.0, 1.0, 0.6), level=3)
    S, rep = spherical_parameterize(m.vertices, m.faces, method="paper")
    assert rep["params"]["refine"] == PAPER_SETTINGS and PAPER_SETTINGS["mode"] == "isotropic"
    d = distortion(m.vertices, m.faces, S)
    assert d["flips"] == 0 and d["solid_angle_ratio"] == pytest.approx(1.0, abs=1e-9)
    start = rep["stages"]["hemisphere_map"]
    assert d["area"] < 0.7 * start["area"]
    assert d["angle"] > start["angle"]


def test_isotropic_free_seam_stays_on_the_equator_in_order():
    m, sp, hm = _ellipsoid_halves()
    seam = sp["seam"]
    r = quasi_harmonic_refine(
        m.vertices,
        m.faces,
        disk_uv=hm["disk_uv"],
        face_half=sp["face_half"],
        seam=seam,
        iterations=3,
        mode="isotropic",
        seam_gamma=0.5,
        expand_iterations=0,
    )
    loop = hm["seam_loop"]
    uv = r["disk_uv"][loop]
    assert np.allclose(np.linalg.norm(uv, axis=1), 1.0)
    assert np.abs(uv - hm["disk_uv"][loop]).max() > 1e-3  # the seam angles did move
    turn = np.mod(np.diff(np.unwrap(np.arctan2(uv[:, 1], uv[:, 0]))), 2 * np.pi)
    assert (turn > 0).all() and (turn < np.pi).all()  # still in loop order: a convex boundary
    assert distortion(m.vertices, m.faces, r["sphere"])["flips"] == 0
