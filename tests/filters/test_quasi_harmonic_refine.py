"""quasi_harmonic_refine: the tensor form C = B⁻¹A against its closed form, invariants."""

import numpy as np
import pytest

from filters.hemisphere_map import FILTER as HMP
from filters.hemisphere_map import hemisphere_map
from filters.quasi_harmonic_refine import FILTER, quasi_harmonic_refine
from filters.symmetry_split import FILTER as SPLIT
from filters.symmetry_split import symmetry_split
from toolkit.measures import distortion
from toolkit.mesh import Mesh
from toolkit.operators import mean_value_matrix, quasi_harmonic_tensors, tensor_mean_value_matrix
from toolkit.shapes import ellipsoid
from toolkit.sparse import DirichletSolver, MeanValueSystem
from toolkit.spheremaps import stereo_lift
from toolkit.triangles import disk_dets, triangle_areas


def _setup(level=3):
    m = ellipsoid((2.0, 1.0, 0.6), level=level)
    sp = symmetry_split(m.vertices, m.faces, point=np.zeros(3), normal=np.array([1.0, 0, 0]), mode="plane")
    hm = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    return m, sp, hm


def test_mean_value_system_matches_assembled_dirichlet_solve():
    # the precomputed, block-wise factored system against the plain assembly + one LU,
    # and the solution satisfies the harmonic equations row by row
    m, sp, hm = _setup(2)
    V, F, seam = m.vertices, m.faces, sp["seam"]
    rng = np.random.default_rng(3)
    scale = rng.uniform(0.3, 3.0, len(F))
    values = rng.normal(size=(len(V), 2))
    system = MeanValueSystem(V, F, seam)
    fast = system.solve_scaled(values, scale)
    W = mean_value_matrix(V, F, face_scale=scale)
    plain = DirichletSolver(seam).solve(W, values)
    assert np.allclose(fast, plain, atol=1e-10)
    assert np.array_equal(fast[seam], values[seam])
    deg = np.asarray(W.sum(axis=1)).ravel()
    resid = (W @ fast - deg[:, None] * fast)[~seam]
    assert np.abs(resid).max() < 1e-9 * np.abs(W.data).max()
    assert len(system._blocks) == 3  # two halves -> two independent blocks
    assert system.factorizations == 1
    # later solves reuse the first ordering: still the same solution as a fresh assembly
    scale2 = scale[::-1].copy()
    again = system.solve_scaled(values, scale2)
    assert np.allclose(again, DirichletSolver(seam).solve(mean_value_matrix(V, F, face_scale=scale2), values), atol=1e-10)
    assert system.factorizations == 2


def test_tensor_weights_equal_the_closed_form():
    m, sp, hm = _setup(2)
    uv = hm["disk_uv"]
    F = m.faces
    south = hm["south"]
    tau = triangle_areas(stereo_lift(uv, south), F) / (0.5 * np.abs(disk_dets(uv, F)))
    C = quasi_harmonic_tensors(uv, m.vertices, F, tau, exponent=0.5)
    general = tensor_mean_value_matrix(uv, m.vertices, F, C).toarray()
    closed = mean_value_matrix(m.vertices, F, face_scale=np.sqrt(tau)).toarray()
    assert np.allclose(general, closed, rtol=1e-8, atol=1e-12 * np.abs(closed).max())
    # and A alone maps each disk triangle onto a congruent copy of its 3D triangle
    A = quasi_harmonic_tensors(uv, m.vertices, F, np.ones(len(F)), exponent=0.5)
    q = np.einsum("fab,fkb->fka", A, uv[F])
    L2 = np.linalg.norm(q - np.roll(q, -1, axis=1), axis=2)
    L3 = np.linalg.norm(m.vertices[F] - np.roll(m.vertices[F], -1, axis=1), axis=2)
    assert np.allclose(L2, L3, rtol=1e-8)


@pytest.mark.parametrize("mode", ["recompute", "cumulative", "isotropic"])
def test_refinement_keeps_seam_and_bijectivity(mode):
    m, sp, hm = _setup()
    r = quasi_harmonic_refine(
        m.vertices, m.faces, disk_uv=hm["disk_uv"], face_half=sp["face_half"], seam=sp["seam"], iterations=4, mode=mode
    )
    assert r["iterations_done"] == 4 and not r["stopped_early"]
    assert np.array_equal(r["disk_uv"][sp["seam"]], hm["disk_uv"][sp["seam"]])
    d = distortion(m.vertices, m.faces, r["sphere"])
    assert d["flips"] == 0
    assert d["solid_angle_ratio"] == pytest.approx(1.0, abs=1e-9)


def test_cumulative_correction_lowers_area_distortion():
    m, sp, hm = _setup()
    base = distortion(m.vertices, m.faces, hm["sphere"])["area"]
    r = quasi_harmonic_refine(
        m.vertices, m.faces, disk_uv=hm["disk_uv"], face_half=sp["face_half"], seam=sp["seam"], iterations=6, mode="cumulative"
    )
    assert distortion(m.vertices, m.faces, r["sphere"])["area"] < 0.8 * base


def test_zero_iterations_is_the_identity():
    m, sp, hm = _setup(2)
    r = quasi_harmonic_refine(
        m.vertices, m.faces, disk_uv=hm["disk_uv"], face_half=sp["face_half"], seam=sp["seam"], iterations=0, expand_iterations=0
    )
    assert np.allclose(r["sphere"], hm["sphere"])


def test_wrapper_matches_core_and_bad_mode():
    m = ellipsoid((2.0, 1.0, 0.6), level=2)
    mesh = Mesh(m.vertices, m.faces, meta={"symmetry_plane": {"point": [0, 0, 0], "normal": [1, 0, 0]}})
    hemi, _ = HMP.run(SPLIT.run(mesh, mode="plane")[0])
    out, rep = FILTER.run(hemi, iterations=3)
    r = quasi_harmonic_refine(
        m.vertices,
        m.faces,
        disk_uv=hemi.vertex_attrs["disk_uv"],
        face_half=hemi.face_attrs["half"],
        seam=hemi.vertex_attrs["seam"],
        iterations=3,
    )
    assert np.array_equal(out.vertex_attrs["sphere"], r["sphere"])
    assert rep["flips"] == 0
    with pytest.raises(ValueError, match="mode"):
        quasi_harmonic_refine(
            m.vertices,
            m.faces,
            disk_uv=r["disk_uv"],
            face_half=hemi.face_attrs["half"],
            seam=hemi.vertex_attrs["seam"],
            mode="both",
        )


def test_current_map_weights_reproduce_the_map():
    # linear precision of mean value coordinates: the weights of a planar embedding
    # reproduce it, so the stretch-limiting pass has the current map as fixed point
    m, sp, hm = _setup(3)
    system = MeanValueSystem(m.vertices, m.faces, sp["seam"])
    uv = hm["disk_uv"]
    again = system.solve_scaled(uv, None, metric=uv)
    assert np.abs(again - uv).max() < 1e-10
    # the 3D weights do not (the disk map is not their solution after a rescaling)
    scaled = system.solve_scaled(uv, np.linspace(0.5, 2.0, len(m.faces)))
    assert np.abs(scaled - uv).max() > 1e-3


def _spike(height=4.0, cap=0.1):
    s = ellipsoid((1.0, 1.0, 1.0), 4)
    w = np.clip((s.vertices[:, 2] - (1 - cap)) / cap, 0, 1)
    return Mesh(s.vertices * (1 + height * w**2)[:, None], s.faces)


def test_stretch_limiting_opens_a_squeezed_spike_without_flips():
    m = _spike()
    sp = symmetry_split(m.vertices, m.faces, point=np.zeros(3), normal=np.array([0, 0, 1.0]), mode="plane")
    hm = hemisphere_map(m.vertices, m.faces, face_half=sp["face_half"], seam_loop=sp["seam_loop"])
    kw = dict(disk_uv=hm["disk_uv"], face_half=sp["face_half"], seam=sp["seam"], iterations=0)
    plain = quasi_harmonic_refine(m.vertices, m.faces, expand_iterations=0, **kw)
    opened = quasi_harmonic_refine(m.vertices, m.faces, expand_iterations=6, expand_below=-2.0, **kw)
    before = distortion(m.vertices, m.faces, plain["sphere"])
    after = distortion(m.vertices, m.faces, opened["sphere"])
    assert before["log_area_min"] < -5.0  # the spike tip really is squeezed by the disk map
    assert after["log_area_min"] > -2.6  # and is opened up to about the e^-2 floor
    assert after["stretch_l2"] < 0.7 * before["stretch_l2"]
    assert after["flips"] == 0 and opened["flips"] == 0 and opened["expand_done"] >= 1
    assert np.array_equal(opened["disk_uv"][sp["seam"]], hm["disk_uv"][sp["seam"]])  # seam untouched


def test_stretch_limiting_leaves_an_unsqueezed_map_alone():
    m, sp, hm = _setup(3)
    kw = dict(disk_uv=hm["disk_uv"], face_half=sp["face_half"], seam=sp["seam"], iterations=0)
    r = quasi_harmonic_refine(m.vertices, m.faces, expand_iterations=5, expand_below=-6.0, **kw)
    assert r["expand_done"] == 0
    assert np.array_equal(r["disk_uv"], hm["disk_uv"])
