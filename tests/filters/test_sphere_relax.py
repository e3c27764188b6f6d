"""sphere_relax: flip-free projected Newton lowers its energy and keeps every face's orientation."""

import numpy as np
import pytest

import toolkit.newton as newton_module
from filters.sphere_relax import (
    FILTER,
    RelaxWorkspace,
    _hot_repair,
    _local_newton,
    multilevel_relax,
    relax_energy,
    sphere_relax,
)
from toolkit.errors import FilterRuntimeError, ParamError, PreconditionError
from toolkit.measures import distortion
from toolkit.mesh import Mesh
from toolkit.shapes import ellipsoid, icosphere
from toolkit.triangles import flipped_faces, unit


def _radial_ellipsoid(level=3, axes=(1.8, 1.0, 0.6)):
    """An ellipsoid and its radial projection onto the sphere (bijective: star-shaped), far from optimal."""
    e = ellipsoid(axes, level=level)
    return e.vertices, e.faces, unit(e.vertices)


def test_the_energy_decreases_and_no_face_flips_on_an_ellipsoid():
    V, F, S0 = _radial_ellipsoid()
    for energy in ("conformal", "stretch"):
        S, rep = sphere_relax(V, F, S0, energy=energy, area_weight=1.0)
        assert rep["iterations_done"] >= 2
        assert rep["energy_after"] < rep["energy_before"]
        assert relax_energy(V, F, S, energy=energy, area_weight=1.0) < relax_energy(V, F, S0, energy=energy, area_weight=1.0)
        energies = [h[0] for h in rep["history"]]
        assert all(b < a for a, b in zip([rep["energy_before"]] + energies, energies))
        assert not flipped_faces(S, F).any()
        assert np.allclose(np.linalg.norm(S, axis=1), 1.0)


def test_the_area_weight_moves_along_the_angle_area_trade_off():
    V, F, S0 = _radial_ellipsoid()
    d0 = distortion(V, F, S0)
    lo = distortion(V, F, sphere_relax(V, F, S0, area_weight=0.0)[0])
    hi = distortion(V, F, sphere_relax(V, F, S0, area_weight=20.0)[0])
    mid = distortion(V, F, sphere_relax(V, F, S0, area_weight=2.0)[0])
    assert lo["angle"] < mid["angle"] < hi["angle"]
    assert hi["area"] < mid["area"] < lo["area"]
    # the radial map is far from area-preserving; the conformal end keeps angles better than it
    assert mid["area"] < d0["area"] and lo["angle"] < d0["angle"]


def test_an_optimal_map_is_kept_and_said_so():
    s = icosphere(2)  # the sphere mapped to itself: every face an exact similarity, area shares exact
    S, rep = sphere_relax(s.vertices, s.faces, s.vertices)
    assert rep["iterations_done"] == 0
    assert np.array_equal(S, s.vertices / np.linalg.norm(s.vertices, axis=1, keepdims=True))
    assert any("input map is kept" in n for n in rep["notes"])


def test_bad_inputs_are_rejected_with_the_count():
    V, F, S0 = _radial_ellipsoid(level=2)
    mirrored = S0 * np.array([-1.0, 1.0, 1.0])  # a reflection flips every face
    with pytest.raises(PreconditionError, match=f"{len(F)} of {len(F)} faces are flipped"):
        sphere_relax(V, F, mirrored)
    off = S0.copy()
    off[:7] *= 1.01
    with pytest.raises(PreconditionError, match="7 of .* sphere points are off the unit sphere"):
        sphere_relax(V, F, off)
    with pytest.raises(PreconditionError, match="finite"):
        sphere_relax(V, F, S0[:-1])
    with pytest.raises(ParamError, match="area_weight"):
        sphere_relax(V, F, S0, area_weight=-1.0)
    with pytest.raises(ParamError, match="energy"):
        sphere_relax(V, F, S0, energy="dirichlet")
    with pytest.raises(PreconditionError, match="sphere"):
        FILTER.run(Mesh(V, F))


def test_deterministic_and_the_wrapper_matches_the_core():
    V, F, S0 = _radial_ellipsoid(level=2)
    a, ra = sphere_relax(V, F, S0, iterations=5)
    b, _ = sphere_relax(V, F, S0, iterations=5)
    assert np.array_equal(a, b)
    out, rep = FILTER.run(Mesh(V, F, vertex_attrs={"sphere": S0}), iterations=5)
    assert np.array_equal(out.vertex_attrs["sphere"], a)
    assert rep["iterations_done"] == ra["iterations_done"] and rep["energy_after"] == ra["energy_after"]


def test_the_time_budget_stops_early():
    V, F, S0 = _radial_ellipsoid(level=2)
    S, rep = sphere_relax(V, F, S0, time_budget=1e-9)
    assert rep["iterations_done"] == 0 and any("time budget" in n for n in rep["notes"])
    assert not flipped_faces(S, F).any()


def test_a_reweighting_round_minimises_the_reweighted_energy_from_the_first_minimiser():
    V, F, S0 = _radial_ellipsoid()
    S1, r1 = sphere_relax(V, F, S0, area_weight=3.0)
    S2, r2 = sphere_relax(V, F, S0, area_weight=3.0, reweight=1)
    assert len(r2["rounds"]) == 2 and r2["rounds"][0] == r1["rounds"][0]
    second = r2["rounds"][1]
    assert second["iterations_done"] >= 1 and second["energy_after"] < second["energy_before"]
    energies = [h[0] for h in r2["history"][r1["iterations_done"] :]]
    assert all(b < a for a, b in zip([second["energy_before"]] + energies, energies))
    assert not flipped_faces(S2, F).any() and np.abs(S2 - S1).max() > 1e-3
    # the report's energies stay those of the given weights; the first round is the plain minimiser
    assert r2["energy_after"] == r1["energy_after"]
    out, rep = FILTER.run(Mesh(V, F, vertex_attrs={"sphere": S0}), area_weight=3.0, reweight=1)
    assert np.array_equal(out.vertex_attrs["sphere"], S2) and len(rep["rounds"]) == 2


def test_a_workspace_is_reused_across_calls_without_changing_the_map():
    V, F, S0 = _radial_ellipsoid(level=2)
    ws = RelaxWorkspace(F, len(V))
    a, _ = sphere_relax(V, F, S0, area_weight=1.0, iterations=5, workspace=ws)
    factor = ws.factor
    b, _ = sphere_relax(V, F, a, area_weight=3.0, iterations=5, workspace=ws)
    assert ws.factor is factor  # the symbolic factorization was built once
    # same maps up to rounding (CHOLMOD refactoring into a used factor may round differently)
    np.testing.assert_allclose(a, sphere_relax(V, F, S0, area_weight=1.0, iterations=5)[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b, sphere_relax(V, F, a, area_weight=3.0, iterations=5)[0], rtol=0, atol=1e-12)
    with pytest.raises(ParamError, match="another triangulation"):
        sphere_relax(V, F[:, [0, 2, 1]], S0 * np.array([-1.0, 1.0, 1.0]), workspace=ws)


def _newton(V, F, S, energy, area_weight, compiled):
    import filters.sphere_relax as sr

    Dinv, Ws, Wa, p = sr._weights(V, F, S, energy=energy, area_weight=area_weight, rest_floor=sr.REST_FLOOR)
    newton = newton_module.ProjectedNewton(F, len(V), Dinv, p, 0.5, RelaxWorkspace(F, len(V)))
    if not compiled:
        newton.kernels = None
    else:
        assert newton.kernels is not None, "numba is a dependency: the compiled kernels must load"
    return newton, Ws, Wa


@pytest.mark.parametrize("energy", ["conformal", "stretch"])
def test_the_compiled_kernels_recompute_the_numpy_reference(monkeypatch, energy):
    # independent recomputation: the compiled per-face kernels (one loop, its own frames,
    # eigensystem, chain rule and scatter) against the stacked numpy arrays, on a map far from optimal

    monkeypatch.setattr(newton_module, "COMPILED_MIN_FACES", 0)
    V, F, S0 = _radial_ellipsoid(level=2)
    rng = np.random.default_rng(11)
    S = unit(S0 + 0.01 * rng.standard_normal(S0.shape))
    assert not flipped_faces(S, F).any()
    ref, Ws, Wa = _newton(V, F, S, energy, 2.0, compiled=False)
    fast, _, _ = _newton(V, F, S, energy, 2.0, compiled=True)
    Ws, Wa = Ws * rng.uniform(0.5, 1.5, len(F)), Wa * rng.uniform(0.5, 1.5, len(F))  # per-face weights
    T = newton_module.vertex_frames(S)
    g0, H0, b0 = ref.system(S, T, Ws, Wa)
    g1, H1, b1 = fast.system(S, T, Ws, Wa)
    np.testing.assert_allclose(g1, g0, rtol=0, atol=1e-12 * np.abs(g0).max())
    np.testing.assert_allclose(H1, H0, rtol=0, atol=1e-12 * np.abs(H0).max())
    assert b1 == pytest.approx(b0, rel=1e-12)
    assert fast.total(S, Ws, Wa) == pytest.approx(ref.total(S, Ws, Wa), rel=1e-13)
    assert fast.total(S[:, [1, 0, 2]], Ws, Wa) == np.inf == ref.total(S[:, [1, 0, 2]], Ws, Wa)  # mirrored: flipped
    collapsed = S.copy()
    collapsed[F[0, 1]] = collapsed[F[0, 0]]  # a face of zero area: inf, not an exception
    assert fast.total(collapsed, Ws, Wa) == np.inf == ref.total(collapsed, Ws, Wa)
    with np.errstate(all="ignore"):
        for newton in (ref, fast):  # non-finite entries (which the solve refuses), as in numpy
            assert not np.isfinite(newton.system(collapsed, T, Ws, Wa)[1]).all()


def test_the_compiled_path_relaxes_to_the_same_map(monkeypatch):

    V, F, S0 = _radial_ellipsoid(level=3)
    monkeypatch.setattr(newton_module, "COMPILED_MIN_FACES", len(F) + 1)
    ref, r0 = sphere_relax(V, F, S0, reweight=1)
    monkeypatch.setattr(newton_module, "COMPILED_MIN_FACES", len(F))
    got, r1 = sphere_relax(V, F, S0, reweight=1)
    assert r1["iterations_done"] == r0["iterations_done"] > 0
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    assert not flipped_faces(got, F).any()


@pytest.mark.parametrize("error", [ImportError, RuntimeError])
def test_without_loadable_kernels_the_numpy_path_runs(monkeypatch, error):
    # numba missing, or (RuntimeError) no writable directory for its cache: the same map, slower
    import importlib

    V, F, S0 = _radial_ellipsoid(level=2)
    monkeypatch.setattr(newton_module, "COMPILED_MIN_FACES", 0)
    fast, _ = sphere_relax(V, F, S0, iterations=5)
    real = importlib.import_module

    def failing(name, *args, **kwargs):
        if name == "toolkit.newton_kernels":
            raise error("no kernels here")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib, "import_module", failing)
    assert newton_module.compiled_kernels() is None
    slow, _ = sphere_relax(V, F, S0, iterations=5)
    np.testing.assert_allclose(slow, fast, rtol=0, atol=1e-9)


def _spot_start():
    """Spot and the paper stages' map of it (the relaxation's start in the default pipeline)."""
    from filters.spherical_parameterize import spherical_parameterize
    from toolkit.io import read_mesh

    m = read_mesh("examples/spot.obj")
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    S0, _ = spherical_parameterize(V, F, relax_iterations=0)
    return V, F, S0


def _coarse_default(Vc, Fc):
    from filters.spherical_parameterize import spherical_parameterize

    return spherical_parameterize(Vc, Fc, measure_stages=False)[0]


def test_the_multilevel_relaxation_is_flip_free_and_reaches_the_single_level_minimiser():
    V, F, S0 = _spot_start()
    S1, r1 = sphere_relax(V, F, S0, area_weight=3.0)
    levels_seen = []

    def coarse(Vc, Fc):
        levels_seen.append(len(Fc))
        return _coarse_default(Vc, Fc)

    S2, r2 = multilevel_relax(V, F, coarse, start=S0, area_weight=3.0, coarse_faces=300, full_faces=2000)
    assert r2["multilevel"] and levels_seen and levels_seen[0] <= 300
    assert len(r2["levels"]) > 3 and r2["levels"][-1]["faces"] == len(F)
    assert not flipped_faces(S2, F).any() and np.allclose(np.linalg.norm(S2, axis=1), 1.0)
    assert r2["energy_before"] == pytest.approx(relax_energy(V, F, S0, area_weight=3.0))
    e1, e2 = relax_energy(V, F, S1, area_weight=3.0), relax_energy(V, F, S2, area_weight=3.0)
    assert e2 < r2["energy_before"] and abs(e2 - e1) < 2e-3 * e1
    d1, d2 = distortion(V, F, S1), distortion(V, F, S2)
    assert abs(d1["angle"] - d2["angle"]) < 0.01 and abs(d1["area"] - d2["area"]) < 0.01


def test_the_multilevel_relaxation_falls_back_to_single_level_when_the_coarse_map_fails():
    V, F, S0 = _spot_start()

    def failing(Vc, Fc):
        raise FilterRuntimeError("no map")

    S, rep = multilevel_relax(V, F, failing, start=S0, area_weight=3.0, iterations=3, coarse_faces=300)
    S1, _ = sphere_relax(V, F, S0, area_weight=3.0, iterations=3)
    assert not rep["multilevel"] and np.array_equal(S, S1)
    assert any("coarsest level was not mapped" in n for n in rep["notes"])
    with pytest.raises(FilterRuntimeError):
        multilevel_relax(V, F, failing, area_weight=3.0, coarse_faces=300)


def test_local_newton_steps_lower_each_star_and_flip_nothing():
    V, F, S0 = _radial_ellipsoid(level=4)
    from toolkit.topology import independent_sets, vertex_adjacency

    movers = independent_sets(vertex_adjacency(F, len(V)), np.ones(len(V), bool))[0]
    e0 = relax_energy(V, F, S0, area_weight=1.0)
    S = _local_newton(V, F, S0.copy(), movers, sweeps=2, area_weight=1.0)
    others = np.setdiff1d(np.arange(len(V)), movers)
    assert np.array_equal(S[others], S0[others]) and not np.array_equal(S[movers], S0[movers])
    assert relax_energy(V, F, S, area_weight=1.0) < e0 and not flipped_faces(S, F).any()


def test_the_hot_spot_repair_opens_a_squashed_star_and_moves_only_its_neighbourhood():
    """A vertex pushed next to a neighbour (its star's faces needles) is moved back out locally.

    Only the vertices of the hot faces and one ring around them move; a map with no hot face is
    left exactly as it is."""
    from toolkit.topology import vertex_adjacency

    V, F, S0 = _radial_ellipsoid(level=4)
    base = S0.copy()
    assert _hot_repair(V, F, base, area_weight=1.0) == 0 and np.array_equal(base, S0)
    A = vertex_adjacency(F, len(V))
    u = 7
    v = int(A[u].indices[0])
    S = S0.copy()
    S[u] = unit(S0[v] + 1e-4 * (S0[u] - S0[v]))  # inside the kernel of u's ring, next to v
    assert not flipped_faces(S, F).any()
    e0, e_squashed = relax_energy(V, F, S0, area_weight=1.0), relax_energy(V, F, S, area_weight=1.0)
    assert e_squashed > e0 + 1.0  # the needles hold more energy than the whole map's excess
    squashed = S.copy()
    assert _hot_repair(V, F, S, area_weight=1.0) > 0
    assert not flipped_faces(S, F).any()
    assert relax_energy(V, F, S, area_weight=1.0) < e0 + 0.05 * (e_squashed - e0)
    hot_faces = np.flatnonzero((F == u).any(axis=1))
    near = np.zeros(len(V), bool)
    near[F[hot_faces]] = True
    for _ in range(3):  # the hot faces' vertices, one ring, and the passes' growth of the hot set
        near[F[near[F].any(axis=1)]] = True
    assert np.array_equal(S[~near], squashed[~near])


def test_the_multilevel_time_budget_counts_across_the_levels():
    V, F, S0 = _spot_start()
    S, rep = multilevel_relax(V, F, _coarse_default, start=S0, area_weight=3.0, coarse_faces=300, time_budget=1e-6)
    assert rep["multilevel"] and not flipped_faces(S, F).any()
    # the budget was spent before any level's first Newton iteration
    assert all(lv["iterations"] in (None, 0) for lv in rep["levels"])
    assert any("time budget" in n for n in rep["notes"])


def _metric_stretch(V, F, S, signal):
    """Per face, the singular values (largest first) of the signal metric relative to the surface's
    own metric, and the surface direction (unit, 3D) of the largest."""
    from filters.sphere_relax import REST_FLOOR, _rest_setup

    D0 = np.linalg.inv(_rest_setup(V, F, S, REST_FLOOR)[0])
    D1 = np.linalg.inv(_rest_setup(V, F, S, REST_FLOOR, signal)[0])
    U, sigma, Wt = np.linalg.svd(D1 @ np.linalg.inv(D0))  # rest vector x -> metric coordinates
    a, b, c = (V[F[:, k]] for k in range(3))
    u1 = unit(b - a)
    u2 = np.cross(unit(np.cross(b - a, c - a)), u1)
    top = Wt[:, 0, 0, None] * u1 + Wt[:, 0, 1, None] * u2
    return sigma, top


def _areas(P, F):
    return 0.5 * np.linalg.norm(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]), axis=1)


def test_the_signal_metric_of_a_round_sphere_is_its_own_metric():
    # every normal turns at the same rate on a round sphere: I + λ S² is a uniform scaling, which
    # the rescaling to the surface's area removes, so the identity map stays the minimiser
    m = icosphere(level=3, radius=2.5)
    V, F = m.vertices, m.faces
    sigma, _ = _metric_stretch(V, F, unit(V), 0.5)
    assert np.allclose(sigma, 1.0, atol=0.05) and np.median(sigma) == pytest.approx(1.0, abs=0.01)
    S, rep = sphere_relax(V, F, unit(V), signal=0.5)
    assert np.abs(S - unit(V)).max() < 0.01  # what the faces' ±4 % discretisation moves


def test_the_signal_metric_stretches_a_cylinder_across_its_axis_only():
    # on a long ellipsoid's middle the normals turn around the axis (curvature 1/b) and not along
    # it: the metric stretches across the axis by sqrt(1 + λ/b²) relative to along it
    a, b = 4.0, 0.5
    e = ellipsoid((a, b, b), level=4)
    V, F = e.vertices, e.faces
    S = unit(V)
    scale = np.sqrt(_areas(S, F).sum() / _areas(V, F).sum())  # the surface is measured at the sphere's area
    lam = 0.5
    mid = np.abs(V[F].mean(axis=1)[:, 0]) < 0.25 * a
    sigma, top = _metric_stretch(V, F, S, lam)
    expected = np.sqrt(1.0 + lam / (b * scale) ** 2)
    assert expected > 1.5
    assert np.median(sigma[mid, 0] / sigma[mid, 1]) == pytest.approx(expected, rel=0.1)
    assert np.median(np.abs(top[mid, 0])) < 0.1  # the stretched direction is across the axis


def test_the_signal_relaxation_gives_the_bends_more_sphere_and_keeps_every_face():
    # a long ellipsoid's tips bend fastest: in the signal metric the map gives them a larger share
    V, F, S0 = _radial_ellipsoid(level=3, axes=(3.0, 1.0, 0.7))
    plain = sphere_relax(V, F, S0)[0]
    signal, rep = sphere_relax(V, F, S0, signal=0.05)
    assert not flipped_faces(signal, F).any() and rep["iterations_done"] >= 1
    tips = np.abs(V[F].mean(axis=1)[:, 0]) > 2.5

    def share(S):
        A = _areas(S, F)
        return A[tips].sum() / A.sum()

    assert share(signal) > 1.2 * share(plain)
    assert relax_energy(V, F, signal, signal=0.05) < relax_energy(V, F, plain, signal=0.05)
