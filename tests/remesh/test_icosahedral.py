"""remesh.icosahedral: uniform icospheres and adaptive red-green refinement."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import squeezed_cap_mesh
from scipy.spatial import cKDTree

from remesh.icosahedral import (
    adaptive_icosahedral,
    sample_pattern,
    uniform_counts,
    uniform_sphere,
)
from remesh.locate import transfer
from remesh.output import remesh_validation
from toolkit import shapes
from toolkit.distance import hausdorff
from toolkit.mesh import Mesh
from toolkit.triangles import flipped_faces
from toolkit.validate import topology

HS = 20_000  # area samples per side of the built-in Hausdorff measurement (plus vertices, midpoints)


def spike_mesh(level=4, height=3.0, cap=0.15):
    """Icosphere with the vertices near the north pole pushed out radially into a long spike.

    ``sphere`` = the icosphere positions: still a valid parameterization.
    """
    s = shapes.icosphere(level)
    w = np.clip((s.vertices[:, 2] - (1 - cap)) / cap, 0, 1)
    return Mesh(s.vertices * (1 + height * w**2)[:, None], s.faces, vertex_attrs={"sphere": s.vertices})


def _no_t_junctions(sphere, faces):
    """No vertex sits at the (projected) midpoint of an edge: the only way refinement can leave one."""
    m = Mesh(sphere, faces)
    e = m.edges
    mid = sphere[e[:, 0]] + sphere[e[:, 1]]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    d, _ = cKDTree(sphere).query(mid)
    return bool((d > 1e-9).all())


@pytest.mark.parametrize("k", range(5))
def test_uniform_counts_and_topology(k):
    s, f = uniform_sphere(k)
    assert (len(s), len(f)) == uniform_counts(k) == (10 * 4**k + 2, 20 * 4**k)
    np.testing.assert_allclose(np.linalg.norm(s, axis=1), 1.0)
    t = topology(Mesh(s, f))
    assert t.is_closed_genus0 and t.outward and t.genus == 0
    assert not flipped_faces(s, f).any()


def test_uniform_rejects_bad_level():
    with pytest.raises(ValueError, match="level"):
        uniform_sphere(-1)


def test_sample_pattern():
    for n in (1, 2, 4, 6):
        b = sample_pattern(n)
        assert len(b) == (n + 1) * (n + 2) // 2 - 3
        np.testing.assert_allclose(b.sum(axis=1), 1.0)
        assert (b.max(axis=1) < 1).all()


def test_adaptive_stays_coarse_on_a_sphere():
    m = shapes.ellipsoid((1.0, 1.0, 1.0), 4)
    eps = 0.005 * m.bbox_diagonal
    r = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=eps, max_level=8, hausdorff_samples=HS)
    # Isotropic surface: one uniform level, the first whose chord error is below eps.
    assert len(np.unique(r.face_level)) == 1
    k = int(r.face_level[0])
    assert len(r.faces) == 20 * 4**k <= 1280
    s, f = uniform_sphere(k - 1)
    coarser = hausdorff(m.vertices, m.faces, s, f, samples=20_000)["hausdorff"]
    assert coarser > eps  # one level less would not do
    assert r.hausdorff["hausdorff"] <= eps


def test_adaptive_refines_deeply_on_a_thin_protrusion():
    m = spike_mesh()
    eps = 0.005 * m.bbox_diagonal
    r = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=eps, max_level=7, hausdorff_samples=HS)
    north = r.sphere[r.faces].mean(axis=1)[:, 2]
    assert r.face_level[north > 0.95].min() >= 4  # the spike is resolved finely
    assert r.face_level[north < 0.0].max() <= 3  # the plain unit half stays coarse
    assert len(r.faces) < 0.25 * 20 * 4 ** int(r.face_level.max())
    h = r.hausdorff
    assert h["hausdorff"] <= eps
    # Independent re-measurement (other seed, denser) agrees within sampling noise.
    h2 = hausdorff(m.vertices, m.faces, r.positions, r.faces, samples=100_000, seed=7)
    assert h2["hausdorff"] <= 1.1 * eps


@pytest.mark.parametrize("axes,pct", [((2.0, 1.0, 0.5), 0.5), ((2.0, 1.0, 0.5), 2.0), ((1.0, 1.0, 3.0), 0.25)])
def test_adaptive_hausdorff_within_bound_and_closed(axes, pct):
    m = shapes.ellipsoid(axes, 4)
    eps = pct / 100 * m.bbox_diagonal
    r = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=eps, max_level=8, hausdorff_samples=HS)
    assert r.hausdorff["hausdorff"] <= eps
    val = remesh_validation(r.positions, r.faces)
    assert val["ok"], val
    assert not flipped_faces(r.sphere, r.faces).any()
    assert _no_t_junctions(r.sphere, r.faces)
    assert r.stats["n_green"] > 0 or len(np.unique(r.face_level)) == 1
    # The fitted vertices straddle the surface: some leave the input's chord triangles (which lie
    # inside the analytic ellipsoid), none goes far from it.
    q = np.sqrt(((r.positions / np.asarray(axes)) ** 2).sum(axis=1))
    assert (q > 1 + 1e-6).any() and (q > 0.95).all() and (q < 1.05).all()


def test_adaptive_fitted_positions_are_closer_than_the_surface_points_on_the_same_faces():
    axes = np.array([2.0, 1.0, 0.5])
    m = shapes.ellipsoid(tuple(axes), 4)
    eps = 0.01 * m.bbox_diagonal
    r = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=eps, max_level=8, hausdorff_samples=HS)
    assert r.stats["fitted"]
    on_surface = transfer(m.vertices, m.faces, r.source_face, r.source_bary)
    q = np.sqrt(((on_surface / axes) ** 2).sum(axis=1))
    assert (q <= 1 + 1e-9).all()  # the surface points lie on the chord triangles, inside the ellipsoid
    # Independent recomputation of both distances, on the same faces.
    fitted = hausdorff(m.vertices, m.faces, r.positions, r.faces, samples=HS, seed=3)["hausdorff"]
    plain = hausdorff(m.vertices, m.faces, on_surface, r.faces, samples=HS, seed=3)["hausdorff"]
    assert fitted <= eps
    assert fitted < 0.8 * plain


def test_adaptive_goes_deeper_than_any_uniform_level_where_the_parameterization_squeezes():
    m = squeezed_cap_mesh()
    S = m.vertex_attrs["sphere"]
    assert not flipped_faces(S, m.faces).any()  # a valid parameterization
    eps = 0.005 * m.bbox_diagonal
    r = adaptive_icosahedral(m.vertices, m.faces, S, error=eps, hausdorff_samples=HS)  # default max_level
    assert r.hausdorff["hausdorff"] <= eps
    theta = np.arccos(np.clip(r.positions[r.faces].mean(axis=1)[:, 2], -1, 1))  # unit sphere: ~polar angle
    # log2(1024) = 10 levels more where squeezed; the untouched far side stays coarse.
    assert r.face_level.max() > 10  # beyond the largest uniform level
    assert r.face_level[theta < 0.3].min() >= 11
    assert theta[r.face_level > 10].max() < 0.6  # deep leaves only at the squeezed cap
    assert r.face_level[theta > 1.5].max() <= 4
    assert len(r.faces) < 60_000  # a uniform level 11 has 84M faces
    assert remesh_validation(r.positions, r.faces)["ok"]
    assert not flipped_faces(r.sphere, r.faces).any()
    capped = adaptive_icosahedral(m.vertices, m.faces, S, error=eps, max_level=10, hausdorff_samples=HS)
    assert capped.hausdorff["hausdorff"] > eps  # out of reach with leaves capped at level 10


def test_adaptive_is_deterministic():
    m = spike_mesh(level=3)
    a = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=0.02, max_level=6, hausdorff_samples=HS)
    b = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=0.02, max_level=6, hausdorff_samples=HS)
    assert np.array_equal(a.faces, b.faces) and np.array_equal(a.positions, b.positions)
    assert a.hausdorff == b.hausdorff


def test_adaptive_max_level_caps_refinement_and_reports_the_miss():
    m = spike_mesh()
    eps = 0.0005 * m.bbox_diagonal
    r = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=eps, max_level=2, hausdorff_samples=HS)
    assert r.face_level.max() <= 2
    assert r.hausdorff["hausdorff"] > eps  # measured, not claimed
    assert remesh_validation(r.positions, r.faces)["ok"]


def test_adaptive_bad_arguments():
    m = shapes.ellipsoid((1, 1, 1), 2)
    with pytest.raises(ValueError, match="error"):
        adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=0.0)
    with pytest.raises(ValueError, match="max_level"):
        adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=0.1, max_level=21)


@pytest.fixture(scope="module")
def spot_param():
    from conftest import REPO

    from filters.spherical_parameterize import spherical_parameterize
    from toolkit.io import read_mesh

    m = read_mesh(str(REPO / "examples" / "spot.obj"))
    S, _ = spherical_parameterize(m.vertices, m.faces)
    return Mesh(m.vertices, m.faces, vertex_attrs={"sphere": S})


@pytest.mark.parametrize("pct,rounds", [(1.0, 3), (0.5, 0)])
def test_adaptive_on_spot_is_closed_conforming_flip_free_and_claims_only_what_it_measured(spot_param, pct, rounds):
    from filters.remesh_adaptive import FILTER

    m = spot_param
    eps = pct / 100 * m.bbox_diagonal
    out, rep = FILTER.run(m, error=eps, verify_rounds=rounds)
    t = topology(out)
    assert t.is_closed_genus0 and t.outward
    assert _no_t_junctions(out.vertex_attrs["sphere"], out.faces)
    assert not flipped_faces(out.vertex_attrs["sphere"], out.faces).any()
    # The report is a real bound: the same measurement recomputed agrees, and when it says the
    # bound is met a second bound with other samples agrees too.
    same = hausdorff(m.vertices, m.faces, out.vertices, out.faces, samples=100_000, seed=0)["hausdorff"]
    assert same == pytest.approx(rep["hausdorff"], rel=1e-12)
    assert rep["error_met"] == (rep["hausdorff"] <= eps)
    if rep["error_met"]:
        assert hausdorff(m.vertices, m.faces, out.vertices, out.faces, samples=200_000, seed=5)["hausdorff"] <= eps
    if rounds:
        assert rep["error_met"]


def test_adaptive_keeps_the_surface_points_when_the_budget_cannot_hold_the_placement(monkeypatch):
    import remesh.icosahedral as ic

    m = shapes.ellipsoid((2.0, 1.0, 0.5), 4)
    eps = 0.01 * m.bbox_diagonal
    monkeypatch.setattr(ic, "FIT_BYTES", 1 << 60)
    r = adaptive_icosahedral(m.vertices, m.faces, m.vertex_attrs["sphere"], error=eps, max_level=8, hausdorff_samples=HS)
    assert not r.stats["fitted"]
    assert np.allclose(r.positions, transfer(m.vertices, m.faces, r.source_face, r.source_bary), atol=1e-12)
    assert r.hausdorff["hausdorff"] <= eps
    assert hausdorff(m.vertices, m.faces, r.positions, r.faces, samples=HS, seed=2)["hausdorff"] <= eps
