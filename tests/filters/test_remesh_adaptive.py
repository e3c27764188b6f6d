"""filters.remesh_adaptive: measured error bound, coarse/deep refinement, topology, errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_mesh

from filters.remesh_adaptive import FILTER
from toolkit import shapes
from toolkit.distance import hausdorff
from toolkit.errors import ParamError, PreconditionError
from toolkit.mesh import Mesh
from toolkit.validate import topology


def spike_mesh(level=4, height=3.0, cap=0.15):
    """Icosphere with a long radial spike at the north pole; sphere = the icosphere (valid)."""
    s = shapes.icosphere(level)
    w = np.clip((s.vertices[:, 2] - (1 - cap)) / cap, 0, 1)
    return Mesh(s.vertices * (1 + height * w**2)[:, None], s.faces, vertex_attrs={"sphere": s.vertices})


@pytest.fixture(scope="module")
def ell():
    return shapes.ellipsoid((2.0, 1.0, 0.5), 4)


def test_default_error_is_half_a_percent_and_met(ell):
    out, rep = FILTER.run(ell)
    assert rep["error"] == pytest.approx(0.005 * ell.bbox_diagonal)
    assert rep["error_pct"] == pytest.approx(0.5)
    assert rep["error_met"] and rep["hausdorff"] <= rep["error"]
    assert rep["hausdorff_pct"] == pytest.approx(100 * rep["hausdorff"] / ell.bbox_diagonal)
    # The reported Hausdorff is a real measurement: recomputing it gives the same number.
    again = hausdorff(ell.vertices, ell.faces, out.vertices, out.faces, samples=100_000, seed=0)
    assert again["hausdorff"] == pytest.approx(rep["hausdorff"], rel=1e-12)
    assert sum(rep["levels"].values()) == rep["faces"] == out.n_faces
    assert rep["validation"]["ok"]
    t = topology(out)
    assert t.is_closed_genus0 and t.outward
    assert set(out.vertex_attrs) == {"sphere"} and out.face_attrs["level"].dtype == np.int8


def test_thin_protrusion_refines_deeply_and_sphere_stays_coarse():
    sp, rep_s = FILTER.run(shapes.ellipsoid((1.0, 1.0, 1.0), 4), error="1%")
    spike, rep_p = FILTER.run(spike_mesh(), error="1%")
    assert rep_s["faces"] <= 320 and max(int(k) for k in rep_s["levels"]) <= 2  # at most level 2 of the icosphere
    assert max(int(k) for k in rep_p["levels"]) >= 4 > max(int(k) for k in rep_s["levels"])
    assert rep_p["error_met"] and rep_p["validation"]["ok"]


def test_error_in_mesh_units_and_tighter_bound_gives_more_faces(ell):
    _, coarse = FILTER.run(ell, error=0.1)
    _, fine = FILTER.run(ell, error=0.01)
    assert coarse["error"] == 0.1 and fine["error"] == 0.01
    assert fine["faces"] > coarse["faces"]
    assert coarse["hausdorff"] <= 0.1 and fine["hausdorff"] <= 0.01


def test_normals_and_colors_transferred(ell):
    m = ell.with_attrs(vertex={"normal": ell.vertex_normals, "color": np.full((ell.n_vertices, 3), 0.25)})
    out, _ = FILTER.run(m, error="2%")
    np.testing.assert_allclose(out.vertex_attrs["color"], 0.25)
    np.testing.assert_allclose(np.linalg.norm(out.vertex_attrs["normal"], axis=1), 1.0)


def test_deterministic():
    m = spike_mesh(level=3)
    a, ra = FILTER.run(m, error="1%")
    b, rb = FILTER.run(m, error="1%")
    assert a.fingerprint == b.fingerprint and ra["hausdorff"] == rb["hausdorff"]


def test_missing_sphere_is_a_precondition_error():
    with pytest.raises(PreconditionError, match="sphere"):
        FILTER.run(shapes.icosphere(2))


@pytest.mark.parametrize(
    "params", [{"error": "0%"}, {"error": -1.0}, {"error": "abc"}, {"max_level": 21}, {"max_level": -1}, {"error": "60%"}]
)
def test_bad_params_are_param_errors(ell, params):
    with pytest.raises(ParamError):
        FILTER.run(ell, **params)


@pytest.mark.slow
def test_shared_ball_with_radial_parameterization():
    from toolkit.io import read_mesh

    m = read_mesh(shared_mesh("trimesh__ballA"))
    s = m.vertices - m.vertices.mean(axis=0)
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    out, rep = FILTER.run(Mesh(m.vertices, m.faces, vertex_attrs={"sphere": s}))
    assert rep["validation"]["ok"]
    assert rep["error_met"], rep["hausdorff_pct"]
