"""saba_embedding: flip-free projected Gauss-Seidel on the spring energy, within its budget."""

import time

import numpy as np
import pytest

from filters.saba_embedding import FILTER, saba_embedding
from toolkit.errors import MeshValidationError, ParamError, PreconditionError
from toolkit.measures import distortion
from toolkit.shapes import ellipsoid, icosphere, torus


def test_a_round_sphere_relaxes_towards_the_harmonic_map_without_flips():
    s = icosphere(3)
    S, rep = saba_embedding(s.vertices, s.faces, max_seconds=20)
    d = distortion(s.vertices, s.faces, S)
    assert d["flips"] == 0 and rep["flips"] == 0
    assert rep["energy"] < rep["energy_start"]
    # the Dirichlet energy of a round sphere is minimised by the identity (up to Möbius maps)
    assert d["angle"] < 0.05


@pytest.mark.parametrize("weights", ["cotan", "uniform"])
def test_ellipsoid_no_flips(weights):
    e = ellipsoid((2.0, 1.0, 0.6), level=2)
    S, rep = saba_embedding(e.vertices, e.faces, weights=weights, iterations=50)
    assert distortion(e.vertices, e.faces, S)["flips"] == 0
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-12)


def test_budget_is_respected_and_reported():
    e = ellipsoid((2.0, 1.0, 0.6), level=3)
    t = time.perf_counter()
    _, rep = saba_embedding(e.vertices, e.faces, max_seconds=0.0, iterations=10_000)
    assert rep["stopped"] == "time" and rep["sweeps"] == 0 and time.perf_counter() - t < 10
    _, rep = saba_embedding(e.vertices, e.faces, iterations=5, tol=0.0)
    assert rep["sweeps"] == 5 and rep["stopped"] == "iterations"


def test_wrapper_matches_core_and_is_deterministic():
    e = ellipsoid((1.5, 1.0, 0.8), level=2)
    out, rep = FILTER.run(e, iterations=20, max_seconds=100)
    out2, _ = FILTER.run(e, iterations=20, max_seconds=100)
    S, _ = saba_embedding(e.vertices, e.faces, iterations=20, max_seconds=100)
    np.testing.assert_array_equal(out.vertex_attrs["sphere"], S)
    assert out.fingerprint == out2.fingerprint and rep["flips"] == 0


def test_bad_input():
    with pytest.raises((PreconditionError, MeshValidationError)):
        FILTER.run(torus())
    with pytest.raises(ParamError, match="weights"):
        FILTER.run(icosphere(1), weights="springs")
    with pytest.raises(ValueError, match="weights"):
        saba_embedding(icosphere(1).vertices, icosphere(1).faces, weights="springs")
