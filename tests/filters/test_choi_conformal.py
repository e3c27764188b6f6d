"""choi_conformal: Choi-Lam-Lui's linear conformal map; a round sphere maps to a Möbius image of itself."""

import numpy as np
import pytest
from conftest import shared_mesh

from filters.choi_conformal import FILTER, choi_conformal
from toolkit.errors import FilterRuntimeError, MeshValidationError, ParamError, PreconditionError
from toolkit.io import read_mesh
from toolkit.measures import distortion
from toolkit.shapes import ellipsoid, icosphere, torus


def test_a_round_sphere_maps_conformally_onto_itself():
    s = icosphere(3)
    S, rep = choi_conformal(s.vertices, s.faces)
    d = distortion(s.vertices, s.faces, S)
    # the conformal self-maps of the sphere are Möbius maps: chord angles kept up to discretisation
    assert d["angle"] < 0.01 and rep["before_mobius"]["angle"] < 0.01
    assert d["flips"] == 0 and rep["flips"] == 0
    # the Möbius step takes it back to (nearly) the identity up to a rotation: uniform areas
    assert d["area"] < 0.05
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-12)


def test_an_ellipsoid_has_no_flips_and_the_mobius_step_lowers_the_area_distortion():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    S, rep = choi_conformal(e.vertices, e.faces)
    assert rep["flips"] == 0 and distortion(e.vertices, e.faces, S)["flips"] == 0
    assert rep["mobius"]["area_after"] <= rep["mobius"]["area_before"]
    S0, rep0 = choi_conformal(e.vertices, e.faces, mobius=False)
    assert rep0["mobius"] is None
    assert distortion(e.vertices, e.faces, S0)["angle"] < 0.05


def test_scale_invariance():
    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    S1, _ = choi_conformal(e.vertices * 1e-3, e.faces)
    S2, _ = choi_conformal(e.vertices * 1e3, e.faces)
    np.testing.assert_allclose(S1, S2, atol=1e-6)


def test_wrapper_matches_core_and_is_deterministic():
    e = ellipsoid((1.5, 1.0, 0.8), level=2)
    out, rep = FILTER.run(e)
    out2, _ = FILTER.run(e)
    S, core = choi_conformal(e.vertices, e.faces)
    np.testing.assert_array_equal(out.vertex_attrs["sphere"], S)
    assert out.fingerprint == out2.fingerprint and rep["flips"] == core["flips"] == 0


def test_bad_input():
    with pytest.raises((PreconditionError, MeshValidationError), match="genus|boundary|closed"):
        FILTER.run(torus())
    with pytest.raises(ParamError, match="mobius_evaluations"):
        FILTER.run(icosphere(1), mobius_evaluations=0)


@pytest.mark.slow
def test_bunny_matches_the_published_code():
    m = read_mesh(shared_mesh("matthew__bunny.off"))
    S, rep = choi_conformal(m.vertices, m.faces)
    before = rep["before_mobius"]
    # the published code's numbers on this mesh: angle 0.018, area 1.18 (±10 %), 3 folded faces
    assert abs(before["angle"] - 0.018) < 0.0018 and abs(before["area"] - 1.18) < 0.118
    assert rep["flips"] == 0


def test_folded_faces_that_remain_fail_unless_allowed(monkeypatch):
    import filters.choi_conformal as mod

    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    # pretend the lift folded one face and the repair is off
    monkeypatch.setattr(mod, "flipped_faces", lambda S, F: np.r_[True, np.zeros(len(F) - 1, bool)])
    with pytest.raises(FilterRuntimeError, match="1 faces stay folded"):
        choi_conformal(e.vertices, e.faces, repair=False, mobius=False)
    _, rep = choi_conformal(e.vertices, e.faces, repair=False, mobius=False, allow_flips=True)
    assert rep["flips"] == 1 and rep["flips_unrepaired"] == 1
