"""spherical_parameterize: the composed pipeline (analytic shapes; the corpus run is slow)."""

import numpy as np
import pytest
from conftest import shared_entries, shared_mesh

from filters.spherical_parameterize import FILTER, balance_settings, relax_weight, spherical_parameterize
from toolkit.errors import MeshValidationError, ParamError
from toolkit.io import read_mesh
from toolkit.measures import distortion
from toolkit.mesh import Mesh
from toolkit.shapes import ellipsoid, icosphere, open_disc, torus
from toolkit.spheremaps import mobius_boost
from toolkit.triangles import flipped_faces, log_area_min


def test_sphere_maps_to_itself_up_to_rotation():
    s = icosphere(3)
    S, rep = spherical_parameterize(s.vertices, s.faces)
    d = rep["final"]
    assert d["flips"] == 0
    assert d["angle"] < 0.08 and d["area"] < 0.08
    # up to a rotation: the best orthogonal fit (Procrustes) of S onto the input is close
    u, _, vt = np.linalg.svd(S.T @ s.vertices)
    R = u @ vt
    assert np.linalg.det(R) > 0
    assert np.abs(S @ R - s.vertices).max() < 0.15


def test_ellipsoid_is_bijective_and_report_is_complete():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    S, rep = spherical_parameterize(e.vertices, e.faces, balance=0.5)
    d = distortion(e.vertices, e.faces, S)
    assert d["flips"] == 0 and d["solid_angle_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert d == rep["final"]
    assert set(rep["stages"]) == {"hemisphere_map", "quasi_harmonic_refine", "seam_stitch", "mobius", "sphere_relax"}
    # balance 0.5 is past the default: the relaxation continues from the default weight's minimiser
    rounds = rep["relax"]["rounds"]
    assert [r["area_weight"] for r in rounds] == [relax_weight(0.3), relax_weight(0.5)]
    assert all(r["energy_after"] < r["energy_before"] for r in rounds) and rep["params"]["method"] == "symsphere"
    assert rep["seconds"]["total"] >= sum(v for k, v in rep["seconds"].items() if k != "total") * 0.99
    assert rep["params"]["balance"] == 0.5


def test_balance_moves_along_the_trade_off():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    angle_end = spherical_parameterize(e.vertices, e.faces, balance=0.0)[1]["final"]
    area_end = spherical_parameterize(e.vertices, e.faces, balance=1.0)[1]["final"]
    assert area_end["area"] < angle_end["area"]
    assert angle_end["angle"] < area_end["angle"]
    with pytest.raises(ValueError, match="balance"):
        balance_settings(1.5)


def test_balances_past_the_waypoint_relax_through_its_map():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    _, mid = spherical_parameterize(e.vertices, e.faces, balance=0.6, measure_stages=False)
    _, end = spherical_parameterize(e.vertices, e.faces, balance=1.0, measure_stages=False)
    assert [r["area_weight"] for r in mid["relax"]["rounds"]] == [relax_weight(0.3), relax_weight(0.6)]
    assert [r["area_weight"] for r in end["relax"]["rounds"]] == [relax_weight(0.3), relax_weight(0.6), relax_weight(1.0)]
    # the chain to balance 1 starts its last step from the balance-0.6 map: same rounds up to there
    assert end["relax"]["rounds"][:2] == mid["relax"]["rounds"]
    assert end["final"]["area"] <= mid["final"]["area"] and end["final"]["angle"] >= mid["final"]["angle"]
    assert end["final"]["flips"] == 0


def test_balance_zero_is_the_conformal_map():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    S0, rep0 = spherical_parameterize(e.vertices, e.faces, balance=0.0)
    S1, rep1 = spherical_parameterize(e.vertices, e.faces, balance=0.3)
    assert rep0["conformal"]["rounds"] >= 1 and rep0["refine"] is None
    assert set(rep0["stages"]) == {"hemisphere_map", "conformal_refine", "mobius"}
    assert rep0["final"]["flips"] == 0
    assert rep0["final"]["angle"] < 0.5 * rep1["final"]["angle"]


def test_balance_zero_falls_back_where_the_conformal_map_folds():
    m = read_mesh(shared_mesh("vhacd__camel"))
    S, rep = spherical_parameterize(m.vertices, m.faces, balance=0.0, measure_stages=False)
    assert rep["conformal"] is None and rep["refine"]["iterations_done"] >= 1
    assert any("fell back to quasi_harmonic_refine, then sphere_relax with area weight 0" in n for n in rep["notes"])
    assert rep["final"]["flips"] == 0 and not flipped_faces(S, m.faces).any()
    # the relaxation reaches the conformal end from the default weight's minimiser: its angle
    # distortion is below the default map's
    assert [r["area_weight"] for r in rep["relax"]["rounds"]] == [relax_weight(0.3), 0.0]
    default = spherical_parameterize(m.vertices, m.faces, measure_stages=False)[1]["final"]
    assert rep["final"]["angle"] < default["angle"] and rep["final"]["area"] > default["area"]


def test_balance_one_does_not_collapse_limbs():
    # the area end used to squeeze the camel's legs to e^-30 of their area share (the
    # stretch-limiting pass was skipped after an early stop)
    m = read_mesh(shared_mesh("vhacd__camel"))
    S, rep = spherical_parameterize(m.vertices, m.faces, balance=1.0, measure_stages=False)
    assert rep["final"]["flips"] == 0
    assert rep["final"]["log_area_min"] > -10 and rep["final"]["stretch_l2"] < 20
    assert rep["refine"]["expand_done"] >= 1


@pytest.mark.slow
def test_a_seam_that_squeezes_a_limb_to_nothing_is_redone_fixed():
    m = read_mesh(shared_mesh("odedstein__scorpion"))
    # the moving seam is the refinement's own balance path: without the relaxation
    S, rep = spherical_parameterize(m.vertices, m.faces, balance=0.7, relax_iterations=0, measure_stages=False)
    assert any("refined again with the arc-length seam" in n for n in rep["notes"])
    assert rep["final"]["flips"] == 0 and rep["final"]["log_area_min"] > -15
    assert log_area_min(m.vertices, m.faces, S) == pytest.approx(rep["final"]["log_area_min"], abs=1e-6)


def test_mobius_boost_is_an_orientation_preserving_sphere_map():
    s = icosphere(2)
    T = mobius_boost(s.vertices, np.array([0.3, -0.2, 0.1]))
    assert np.allclose(np.linalg.norm(T, axis=1), 1)
    assert not flipped_faces(T, s.faces).any()
    # conformal: chord-triangle angle errors vanish as the triangles shrink (first order)
    fine = icosphere(4)
    coarse_err = distortion(s.vertices, s.faces, T)["angle"]
    fine_err = distortion(fine.vertices, fine.faces, mobius_boost(fine.vertices, np.array([0.3, -0.2, 0.1])))["angle"]
    assert fine_err < 0.35 * coarse_err


def test_deterministic_and_wrapper_matches_core():
    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    S1, _ = spherical_parameterize(e.vertices, e.faces)
    S2, _ = spherical_parameterize(e.vertices, e.faces)
    assert np.array_equal(S1, S2)
    out, rep = FILTER.run(Mesh(e.vertices, e.faces))
    assert np.array_equal(out.vertex_attrs["sphere"], S1)
    assert rep["final"]["flips"] == 0
    assert out.vertex_attrs["seam"].sum() == len(out.meta["seam_loop"])


@pytest.mark.parametrize("bad", [torus, open_disc])
def test_non_genus0_input_is_rejected(bad):
    with pytest.raises(MeshValidationError):
        FILTER.run(bad())


def test_balance_out_of_range_is_a_param_error():
    with pytest.raises(ParamError, match="balance"):
        FILTER.run(icosphere(1), balance=2.0)


@pytest.mark.slow
@pytest.mark.parametrize("balance", [0.0, 0.3, 1.0])
def test_every_shared_genus0_mesh_maps_without_flips(balance):
    entries = [e for e in shared_entries("genus0") if e["file"].startswith("genus0/")]
    if not entries:
        pytest.skip("shared mesh corpus not available")
    assert len(entries) == 18
    for entry in entries:
        mesh = read_mesh(shared_mesh(entry["name"]))
        S, rep = spherical_parameterize(mesh.vertices, mesh.faces, balance=balance, measure_stages=False)
        d = distortion(mesh.vertices, mesh.faces, S)
        assert d["flips"] == 0, entry["name"]
        assert d["solid_angle_ratio"] == pytest.approx(1.0, abs=1e-6), entry["name"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["common3d__spot", "libigl__bunny", "choi_scm__david"])
def test_balance_is_monotone_on_shared_meshes(name):
    # as balance grows, the angle distortion never decreases and the area distortion never increases
    mesh = read_mesh(shared_mesh(name))
    ends = [
        distortion(
            mesh.vertices, mesh.faces, spherical_parameterize(mesh.vertices, mesh.faces, balance=b, measure_stages=False)[0]
        )
        for b in (0.0, 0.3, 0.6, 1.0)
    ]
    angles, areas = [d["angle"] for d in ends], [d["area"] for d in ends]
    assert angles == sorted(angles) and areas == sorted(areas, reverse=True), (angles, areas)
    assert all(d["flips"] == 0 for d in ends)


def test_the_paper_method_runs_the_paper_pipeline():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    S, rep = spherical_parameterize(e.vertices, e.faces, method="paper", balance=0.8)
    assert set(rep["stages"]) == {"hemisphere_map", "quasi_harmonic_refine", "seam_stitch"}
    assert rep["params"]["refine"]["mode"] == "isotropic" and rep["params"]["refine"]["iterations"] == 3
    assert rep["relax"] is None and rep["mobius"] is None and rep["final"]["flips"] == 0
    S2, rep2 = spherical_parameterize(e.vertices, e.faces, method="paper", balance=0.1)
    assert np.array_equal(S, S2)  # balance is ignored
    with pytest.raises(ValueError, match="method"):
        spherical_parameterize(e.vertices, e.faces, method="praun")


def test_the_relaxation_is_skipped_above_the_face_limit_and_said_so():
    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    S, rep = spherical_parameterize(e.vertices, e.faces, relax_max_faces=10)
    assert "sphere_relax" not in rep["stages"] and rep["relax"] is None
    assert any("sphere_relax: skipped" in n for n in rep["notes"]) and rep["final"]["flips"] == 0


def test_the_final_rotation_changes_no_measure_and_is_recorded():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    S0, rep0 = spherical_parameterize(e.vertices, e.faces, orient="none", measure_stages=False)
    assert rep0["orientation"] is None
    for rule in ("normals", "sampling"):
        S, rep = spherical_parameterize(e.vertices, e.faces, orient=rule, measure_stages=False)
        o = rep["orientation"]
        R = np.array(o["rotation"])
        assert o["rule"] == rule
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(S, S0 @ R.T, atol=1e-12)  # the map as made, turned once
        d0, d = rep0["final"], rep["final"]
        assert d["flips"] == 0 and d == distortion(e.vertices, e.faces, S)
        assert rep["estimate"] == pytest.approx(rep0["estimate"], rel=1e-9) and rep["estimate"] > 1
        for k in ("angle", "area", "stretch_l2", "stretch_linf"):
            assert d[k] == pytest.approx(d0[k], rel=1e-9), k
    # the normal alignment's score is the vertex-area weighted mean of normal · sphere point, recomputed here
    _, rep = spherical_parameterize(e.vertices, e.faces, orient="normals", measure_stages=False)
    mesh = Mesh(e.vertices, e.faces)
    w = np.zeros(len(e.vertices))
    np.add.at(w, e.faces.ravel(), np.repeat(mesh.face_areas / 3, 3))
    score = lambda X: float((np.einsum("ij,ij->i", X, mesh.vertex_normals) * w).sum() / w.sum())  # noqa: E731
    assert rep["orientation"]["score_before"] == pytest.approx(score(S0))
    assert rep["orientation"]["score_after"] == pytest.approx(score(S0 @ np.array(rep["orientation"]["rotation"]).T))
    from scipy.spatial.transform import Rotation

    turned = S0 @ np.array(rep["orientation"]["rotation"]).T
    assert all(
        score(turned @ Q.T) <= rep["orientation"]["score_after"] + 1e-12 for Q in Rotation.random(30, random_state=5).as_matrix()
    )  # no other rotation scores higher
    # the sampling rule keeps the candidate with the lowest coarse-output error, the map as made scoring 2
    _, rep = spherical_parameterize(e.vertices, e.faces, measure_stages=False)
    o = rep["orientation"]
    assert o["rule"] == "sampling" and o["candidates"] == 12 and o["score"] <= 2.0
    err = o["errors"]
    assert o["score"] == pytest.approx(err["remesh"] / err["remesh_as_made"] + err["image"] / err["image_as_made"])


def test_the_paper_method_and_bad_orient_values():
    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    assert spherical_parameterize(e.vertices, e.faces, method="paper")[1]["orientation"] is None
    with pytest.raises(ValueError, match="orient"):
        spherical_parameterize(e.vertices, e.faces, orient="up")


def test_the_multilevel_relaxation_keeps_the_single_level_map_quality():
    m = read_mesh("examples/spot.obj")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    _, one = spherical_parameterize(V, F, relax_multilevel=0, measure_stages=False)
    _, multi = spherical_parameterize(V, F, relax_multilevel=1, measure_stages=False)
    assert multi["final"]["flips"] == 0
    assert abs(multi["final"]["angle"] - one["final"]["angle"]) <= 0.005
    assert abs(multi["final"]["area"] - one["final"]["area"]) <= 0.005
    assert multi["final"] != one["final"]  # the coarse-to-fine path really ran
    paper = [spherical_parameterize(V, F, method="paper", relax_multilevel=k, measure_stages=False)[0] for k in (0, 1)]
    assert np.array_equal(*paper)


def test_a_relaxation_that_does_not_converge_is_retried_coarse_to_fine(monkeypatch):
    import filters.spherical_parameterize as spz

    m = read_mesh("examples/spot.obj")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    _, one = spherical_parameterize(V, F, relax_iterations=3, measure_stages=False)
    assert not one["relax"]["rounds"][0]["converged"]
    monkeypatch.setattr(spz, "MULTILEVEL_RETRY_FACES", len(F))
    _, retried = spherical_parameterize(V, F, relax_iterations=3, measure_stages=False)
    kept = [n for n in retried["notes"] if "coarse-to-fine one reached" in n]
    assert len(kept) == 1 and retried["final"]["flips"] == 0
    assert retried["relax"]["rounds"][0]["energy_after"] < one["relax"]["rounds"][0]["energy_after"]
    _, zero = spherical_parameterize(V, F, balance=0.0, relax_iterations=3, measure_stages=False)
    assert not any("coarse-to-fine" in n for n in zero["notes"])


def _two_sided_rms(V, F, R, G, n=20_000):
    """RMS distance of area samples of each mesh to the other, the larger side."""
    from toolkit.distance import point_mesh_distance, sample_surface

    out = []
    for (A, FA), (B, FB) in (((V, F), (R, G)), ((R, G), (V, F))):
        face, bary = sample_surface(A, FA, n, seed=1, include_vertices=False, include_edges=False)[1:]
        points = np.einsum("fk,fkj->fj", bary, A[FA[face]])
        out.append(float(np.sqrt(np.mean(point_mesh_distance(points, B, FB)[0] ** 2))))
    return max(out)


def test_the_sampling_map_samples_the_surface_more_closely():
    # the same map as the default up to its last stage, then relaxed in the signal metric: its
    # geometry image and remesh, at the same sample count, are closer to the surface
    from filters.geometry_image import geometry_image
    from filters.remesh_uniform import remesh_uniform

    m = read_mesh("examples/spot.obj")
    V, F = m.vertices, m.faces
    S_d, rep_d = spherical_parameterize(V, F, orient="none")
    S_s, rep_s = spherical_parameterize(V, F, orient="none", purpose="sampling")
    assert rep_d["sampling"] is None and rep_d["params"]["purpose"] == "distortion"
    info = rep_s["sampling"]
    assert info["iterations_done"] >= 1 and rep_s["params"]["purpose"] == "sampling"
    assert info["distortion_map"] == {k: rep_d["final"][k] for k in info["distortion_map"]}
    assert rep_s["final"] == distortion(V, F, S_s) and rep_s["final"]["flips"] == 0
    assert rep_s["estimate"] < info["estimate_before"] == pytest.approx(rep_d["estimate"])
    assert not flipped_faces(S_s, F).any()
    errors = {}
    for key, S_map in (("distortion", S_d), ("sampling", S_s)):
        image = geometry_image(V, F, S_map, size=65, samples=1000)
        mesh = remesh_uniform(V, F, sphere=S_map, level=4)
        errors[key] = (
            _two_sided_rms(V, F, image.vertices, image.faces),
            _two_sided_rms(V, F, mesh["vertices"], mesh["faces"]),
        )
    assert errors["sampling"][0] < 0.95 * errors["distortion"][0]
    assert errors["sampling"][1] < 0.95 * errors["distortion"][1]


def test_the_sampling_purpose_leaves_the_paper_method_and_bad_values_alone():
    e = ellipsoid((1.6, 1.0, 0.7), level=3)
    S0, r0 = spherical_parameterize(e.vertices, e.faces, method="paper")
    S1, r1 = spherical_parameterize(e.vertices, e.faces, method="paper", purpose="sampling")
    assert np.array_equal(S0, S1) and r1["sampling"] is None
    assert any("purpose 'sampling': method 'paper'" in n for n in r1["notes"])
    with pytest.raises(ValueError, match="purpose"):
        spherical_parameterize(e.vertices, e.faces, purpose="pretty")


def test_balance_keeps_its_meaning_for_the_sampling_map():
    # the sampling stage relaxes at the balance's own area weight: more balance, less area
    # distortion and more angle distortion, as for the default map
    e = ellipsoid((2.0, 1.0, 0.5), level=3)
    d = [
        spherical_parameterize(e.vertices, e.faces, balance=b, purpose="sampling", orient="none")[1]["final"]
        for b in (0.1, 0.3, 0.8)
    ]
    assert all(x["flips"] == 0 for x in d)
    assert d[0]["angle"] < d[1]["angle"] < d[2]["angle"]
    assert d[0]["area"] > d[1]["area"] > d[2]["area"]
