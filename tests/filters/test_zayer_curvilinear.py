"""zayer_curvilinear: a date line, conformal (θ, φ) solves and scalar quasi-harmonic latitude correction."""

import numpy as np
import pytest
from conftest import shared_mesh

from filters.zayer_curvilinear import FILTER, _left_shift, choose_poles, zayer_curvilinear
from toolkit.errors import MeshValidationError, ParamError, PreconditionError
from toolkit.io import read_mesh
from toolkit.measures import distortion
from toolkit.shapes import ellipsoid, icosphere, torus


def test_a_round_sphere_with_opposite_poles_maps_nearly_conformally():
    s = icosphere(3)
    top, bottom = int(np.argmax(s.vertices[:, 2])), int(np.argmin(s.vertices[:, 2]))
    S, rep = zayer_curvilinear(s.vertices, s.faces, poles="vertices", north=top, south=bottom, iterations=0)
    d = distortion(s.vertices, s.faces, S)
    assert d["flips"] == 0 and rep["north"] == top and rep["south"] == bottom
    assert d["angle"] < 0.03  # a Möbius image of the identity, up to discretisation at the poles
    assert S[top, 2] == pytest.approx(1.0) and S[bottom, 2] == pytest.approx(-1.0)


@pytest.mark.parametrize("poles", ["symmetry", "principal_axis"])
def test_ellipsoid_no_flips_and_area_lowered(poles):
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    S, rep = zayer_curvilinear(e.vertices, e.faces, poles=poles)
    d = distortion(e.vertices, e.faces, S)
    assert d["flips"] == 0 and rep["flips"] == 0
    assert d["area"] <= rep["conformal"]["area"] + 1e-12


def test_date_line_runs_between_the_poles_and_left_shift_is_one_fan_per_vertex():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    path, info = choose_poles(e.vertices, e.faces, poles="principal_axis")
    assert path[0] == info["north"] and path[-1] == info["south"] and len(set(path.tolist())) == len(path)
    shift = _left_shift(e.faces, path, len(e.vertices))
    inner = path[1:-1]
    for p in inner:
        around = e.faces == p
        n_faces = int(around.any(axis=1).sum())
        n_left = int(shift[around].sum())
        assert 0 < n_left < n_faces  # the left fan only
    assert shift[~np.isin(e.faces, inner)].sum() == 0


def test_symmetry_poles_lie_near_the_plane():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    plane = {"point": [0.0, 0.0, 0.0], "normal": [0.0, 1.0, 0.0]}
    path, info = choose_poles(e.vertices, e.faces, poles="symmetry", plane=plane)
    edge = np.linalg.norm(e.vertices[e.faces[:, 0]] - e.vertices[e.faces[:, 1]], axis=1).max()
    assert np.abs(e.vertices[path, 1]).max() <= edge
    # the in-plane principal axis of this ellipsoid is x: the poles are its ends
    assert abs(e.vertices[info["north"], 0]) > 1.8 and abs(e.vertices[info["south"], 0]) > 1.8


def test_wrapper_matches_core_and_uses_the_plane_metadata():
    e = ellipsoid((1.5, 1.0, 0.8), level=2)
    plane = {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}
    m = e.with_attrs(meta={"symmetry_plane": plane})
    out, rep = FILTER.run(m)
    out2, _ = FILTER.run(m)
    S, core = zayer_curvilinear(e.vertices, e.faces, plane=plane)
    np.testing.assert_array_equal(out.vertex_attrs["sphere"], S)
    assert out.fingerprint == out2.fingerprint and rep["north"] == core["north"]


def test_scale_invariance():
    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    S1, _ = zayer_curvilinear(e.vertices * 1e-3, e.faces, poles="principal_axis")
    S2, _ = zayer_curvilinear(e.vertices * 1e3, e.faces, poles="principal_axis")
    np.testing.assert_allclose(S1, S2, atol=1e-6)


def test_bad_input():
    s = icosphere(1)
    with pytest.raises((PreconditionError, MeshValidationError)):
        FILTER.run(torus())
    with pytest.raises(ValueError, match="north"):
        zayer_curvilinear(s.vertices, s.faces, poles="vertices", north=-1, south=3)
    with pytest.raises(ValueError, match="differ"):
        zayer_curvilinear(s.vertices, s.faces, poles="vertices", north=3, south=3)
    with pytest.raises(ParamError, match="poles"):
        FILTER.run(s, poles="date_line")


@pytest.mark.slow
def test_bunny_zayer_row():
    m = read_mesh(shared_mesh("matthew__bunny.off"))
    S, rep = zayer_curvilinear(m.vertices, m.faces)
    d = distortion(m.vertices, m.faces, S)
    assert d["flips"] == 0
    # the paper's Table 1 Bunny row for Zayer et al.: 0.27 / 0.41
    assert abs(d["angle"] - 0.27) < 0.05 and abs(d["area"] - 0.41) < 0.08


def test_folded_faces_that_remain_fail_unless_allowed(monkeypatch):
    import filters.zayer_curvilinear as mod

    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    monkeypatch.setattr(mod, "flipped_faces", lambda S, F: np.r_[True, np.zeros(len(F) - 1, bool)])
    monkeypatch.setattr(mod, "repair_flips", lambda S, F, **kw: (S, 1))
    with pytest.raises(mod.FilterRuntimeError, match="1 faces stay folded"):
        zayer_curvilinear(e.vertices, e.faces, poles="principal_axis", iterations=1)
    S, rep = zayer_curvilinear(e.vertices, e.faces, poles="principal_axis", iterations=1, allow_flips=True)
    assert rep["flips"] == 1
