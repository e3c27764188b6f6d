"""toolkit.sparse: Dirichlet solves reproduce harmonic data; MeanValueSystem equals the assembled solve;
single-precision factorizations refine to the double-precision solve or fall back to it;
SymmetricFactor solves every matrix of its pattern."""

import numpy as np
import pytest
import scipy.sparse as sp

import toolkit.sparse as tsparse
from toolkit.operators import mean_value_matrix
from toolkit.shapes import open_disc
from toolkit.sparse import (
    DirichletSolver,
    MeanValueSystem,
    SymmetricFactor,
    fill_reducing_order,
    lu_solve,
    ordered_lu,
    solve_dirichlet,
)


def _disc():
    d = open_disc(rings=5, sectors=12)
    boundary = np.zeros(d.n_vertices, bool)
    boundary[np.unique(d.half_edges[d.edge_face_count[d.half_edge_to_edge] == 1])] = True
    return d, boundary


def test_dirichlet_solve_reproduces_linear_data_on_a_flat_disc():
    d, boundary = _disc()
    values = np.where(boundary[:, None], d.vertices[:, :2], 0.0)
    W = mean_value_matrix(d.vertices, d.faces)
    out = solve_dirichlet(W, boundary, values)
    np.testing.assert_allclose(out, d.vertices[:, :2], atol=1e-12)  # linear precision
    solver = DirichletSolver(boundary)
    np.testing.assert_array_equal(solver.solve(W, values), out)
    assert solver.factorizations == 1


def test_mean_value_system_equals_the_assembled_solve():
    d, boundary = _disc()
    rng = np.random.default_rng(2)
    values = rng.normal(size=(d.n_vertices, 2))
    scale = rng.uniform(0.5, 2.0, d.n_faces)
    system = MeanValueSystem(d.vertices, d.faces, boundary)
    plain = DirichletSolver(boundary).solve(mean_value_matrix(d.vertices, d.faces, face_scale=scale), values)
    np.testing.assert_allclose(system.solve_scaled(values, scale), plain, atol=1e-12)
    once = MeanValueSystem(d.vertices, d.faces, boundary, ordered=False)  # SuperLU's own ordering
    np.testing.assert_allclose(once.solve_scaled(values, scale), plain, atol=1e-12)
    np.testing.assert_allclose(system.solve_scaled(values, metric=d.vertices), system.solve_scaled(values), atol=0)


def test_fill_reducing_order_is_a_permutation_that_factors():
    d, boundary = _disc()
    W = mean_value_matrix(d.vertices, d.faces)
    free = np.flatnonzero(~boundary)
    A = (np.diag(np.asarray(W.sum(axis=1)).ravel()) - W.toarray())[np.ix_(free, free)]
    A = sp.csc_matrix(A)
    q = fill_reducing_order(A)
    assert np.array_equal(np.sort(q), np.arange(len(free)))
    b = np.arange(len(free), dtype=float)
    x = np.empty_like(b)
    x[q] = ordered_lu(A[q][:, q].tocsc(), "NATURAL").solve(b[q])
    np.testing.assert_allclose(A @ x, b, atol=1e-9)
    np.testing.assert_allclose(ordered_lu(A).solve(b), x, atol=1e-9)


def _spy_factor_dtypes(monkeypatch):
    """Record the dtype of every matrix :func:`toolkit.sparse.ordered_lu` factors."""
    seen = []

    def spy(A, permc_spec=None):
        seen.append(A.dtype)
        return ordered_lu(A, permc_spec)

    monkeypatch.setattr(tsparse, "ordered_lu", spy)
    return seen


def test_single_precision_solve_is_refined_to_the_double_precision_one(monkeypatch):
    d, boundary = _disc()
    rng = np.random.default_rng(5)
    values = rng.normal(size=(d.n_vertices, 2))
    scale = np.exp(rng.normal(size=d.n_faces))  # face factors over an order of magnitude
    W = mean_value_matrix(d.vertices, d.faces, face_scale=scale)
    double = DirichletSolver(boundary).solve(W, values)
    monkeypatch.setattr(tsparse, "SINGLE_MIN_UNKNOWNS", 1)
    seen = _spy_factor_dtypes(monkeypatch)
    single = DirichletSolver(boundary).solve(W, values)
    assert seen == [np.float32]  # refined, no double-precision fall-back
    np.testing.assert_allclose(single, double, rtol=0, atol=1e-11 * np.abs(double).max())
    assert np.abs(single - double).max() > 0  # it did run in single precision
    system = MeanValueSystem(d.vertices, d.faces, boundary)
    np.testing.assert_allclose(system.solve_scaled(values, scale), double, rtol=0, atol=1e-11 * np.abs(double).max())


def test_single_precision_falls_back_where_it_fails_or_does_not_converge(monkeypatch):
    # condition number ~4e9: in single precision the matrix is singular (a zero pivot)
    A = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 1.0 + 1e-9]]))
    b = np.array([1.0, 2.0])
    monkeypatch.setattr(tsparse, "SINGLE_MIN_UNKNOWNS", 1)
    seen = _spy_factor_dtypes(monkeypatch)
    x = lu_solve(A, b)
    assert seen == [np.float32, np.float64]
    np.testing.assert_array_equal(x, ordered_lu(A).solve(b))
    np.testing.assert_allclose(A @ x, b, atol=1e-6)
    # a refinement that has not reached REFINE_TOL when its steps run out
    d, boundary = _disc()
    W = mean_value_matrix(d.vertices, d.faces)
    free = np.flatnonzero(~boundary)
    A = sp.csc_matrix(sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W)[free][:, free].tocsc()
    b = np.linspace(-1.0, 1.0, len(free))
    monkeypatch.setattr(tsparse, "REFINE_STEPS", 1)
    seen.clear()
    np.testing.assert_array_equal(lu_solve(A, b), ordered_lu(A).solve(b))
    assert seen == [np.float32, np.float64]


def _spd_laplacian(shift):
    """The symmetrised mean-value Laplacian of the disc plus ``shift`` I: symmetric positive definite."""
    d, _ = _disc()
    W = mean_value_matrix(d.vertices, d.faces)
    W = 0.5 * (W + W.T)
    A = sp.csc_matrix(sp.diags(np.asarray(W.sum(axis=1)).ravel() + shift) - W)
    A.sort_indices()
    return A


def test_symmetric_factor_refactors_one_pattern(monkeypatch):
    A = _spd_laplacian(0.1)
    b = np.random.default_rng(4).normal(size=(A.shape[0], 2))
    f = SymmetricFactor(A)
    assert np.array_equal(np.sort(f.order), np.arange(A.shape[0]))
    for scale in (1.0, 3.0):  # same pattern, new values: only the numeric factorization is redone
        B = A.copy()
        B.data *= scale
        assert f.factor(B)
        np.testing.assert_allclose(B @ f.solve(b), b, atol=1e-10)
        np.testing.assert_allclose(f.solve(b[:, 0]), f.solve(b)[:, 0], atol=1e-12)
    indefinite = A.copy()
    indefinite.data = -indefinite.data
    assert not f.factor(indefinite)
    with pytest.raises(RuntimeError, match="no successful factorization"):
        f.solve(b)
    other = sp.csc_matrix(sp.identity(A.shape[0]))
    with pytest.raises(ValueError, match="sparsity pattern"):
        f.factor(other)
    # without cvxopt: SuperLU in the same ordering gives the same solution
    monkeypatch.setitem(__import__("sys").modules, "cvxopt", None)
    g = SymmetricFactor(A)
    assert g._cholmod is None and g.factor(A)
    assert f.factor(A)
    np.testing.assert_allclose(g.solve(b), f.solve(b), atol=1e-10)


@pytest.mark.parametrize("cvxopt", [True, False])
def test_symmetric_factor_in_its_own_ordering_solves_once(monkeypatch, cvxopt):
    # 'amd': no METIS order is computed (CHOLMOD orders, or SuperLU's MMD without cvxopt)
    A = _spd_laplacian(0.1)
    b = np.random.default_rng(5).normal(size=(A.shape[0], 2))
    if not cvxopt:
        monkeypatch.setitem(__import__("sys").modules, "cvxopt", None)
    f = SymmetricFactor(A, ordering="amd")
    assert f.order is None and (f._cholmod is None) != cvxopt
    assert f.factor(A)
    np.testing.assert_allclose(A @ f.solve(b), b, atol=1e-10)
    np.testing.assert_allclose(f.solve(b[:, 1]), f.solve(b)[:, 1], atol=1e-12)
    if cvxopt:  # Cholesky refuses a matrix that is not positive definite (unpivoted SuperLU does not)
        indefinite = A.copy()
        indefinite.data = -indefinite.data
        assert not f.factor(indefinite)
    broken = A.copy()
    broken.data[0] = np.nan  # a degenerate triangle's cotangent
    assert not f.factor(broken)
    with pytest.raises(ValueError, match="ordering"):
        SymmetricFactor(A, ordering="rcm")


def test_symmetric_factor_orders_blocks_of_unknowns_together():
    # two coordinates per vertex: the vertex graph is ordered, each vertex's pair stays adjacent
    A1 = _spd_laplacian(0.1)
    A = sp.csc_matrix(sp.kron(A1, np.array([[2.0, 0.5], [0.5, 1.0]])))
    A.sort_indices()
    f = SymmetricFactor(A, block=2)
    q = f.order
    assert np.array_equal(np.sort(q), np.arange(A.shape[0]))
    assert np.array_equal(q[1::2], q[0::2] + 1) and np.all(q[0::2] % 2 == 0)
    b = np.random.default_rng(6).normal(size=(A.shape[0], 2))
    assert f.factor(A)
    np.testing.assert_allclose(A @ f.solve(b), b, atol=1e-9)
    with pytest.raises(ValueError, match="divide"):
        SymmetricFactor(A1 if A1.shape[0] % 2 else A1[1:, 1:], block=2)
