"""toolkit.newton: the projected-Newton pieces against independent recomputations."""

import numpy as np

from toolkit.newton import HessianPattern, face_energy, grad_hess
from toolkit.shapes import icosphere


def test_the_closed_form_derivatives_match_finite_differences():
    rng = np.random.default_rng(3)
    M = rng.standard_normal((6, 2, 2)) * 0.3 + np.eye(2)
    ws, wa = rng.uniform(0.5, 1.5, 6), rng.uniform(0.5, 1.5, 6)
    for p in (1.0, 2.0):
        g, _ = grad_hess(M, ws, wa, p)
        for k in range(4):
            d = np.zeros((6, 4))
            d[:, k] = 1e-6
            fd = (
                face_energy((M.reshape(-1, 4) + d).reshape(-1, 2, 2), ws, wa, p)
                - face_energy((M.reshape(-1, 4) - d).reshape(-1, 2, 2), ws, wa, p)
            ) / 2e-6
            assert np.allclose(fd, g[:, k], rtol=1e-5, atol=1e-7)


def test_the_closed_form_projected_hessian_is_the_clamped_eigendecomposition():
    # independent recomputation: the Hessian by central differences of the closed-form gradient,
    # symmetrised, eigendecomposed numerically and clamped at zero
    rng = np.random.default_rng(5)
    M = rng.standard_normal((40, 2, 2)) * 0.5 + np.eye(2)
    M[M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0] <= 0, 0] *= -1
    M[:3] = 1.3 * np.eye(2)  # equal singular values: the flip and twist modes are still defined
    ws, wa = rng.uniform(0.5, 1.5, 40), rng.uniform(0.0, 1.5, 40)
    for p in (1.0, 2.0):
        _, H = grad_hess(M, ws, wa, p)
        fd = np.empty((40, 4, 4))
        for k in range(4):
            d = np.zeros((40, 4))
            d[:, k] = 1e-6
            fd[:, :, k] = (
                grad_hess((M.reshape(-1, 4) + d).reshape(-1, 2, 2), ws, wa, p)[0]
                - grad_hess((M.reshape(-1, 4) - d).reshape(-1, 2, 2), ws, wa, p)[0]
            ) / 2e-6
        lam, Q = np.linalg.eigh(0.5 * (fd + fd.transpose(0, 2, 1)))
        ref = (Q * np.maximum(lam, 0.0)[:, None, :]) @ Q.transpose(0, 2, 1)
        scale = np.abs(ref).max(axis=(1, 2))[:, None, None]
        assert np.allclose(H / scale, ref / scale, atol=1e-5)
        assert (np.linalg.eigvalsh(H) > -1e-9 * scale[:, :, 0]).all()


def test_the_newton_pattern_assembles_the_face_blocks_like_a_triplet_sum():
    # independent recomputation: every face's 6x6 block summed into the 2n x 2n matrix by scipy
    import scipy.sparse as sps

    m = icosphere(2)
    F, n = m.faces, m.n_vertices
    pattern = HessianPattern(F, n)
    Hf = np.random.default_rng(7).normal(size=(len(F), 6, 6))
    dof = (2 * F[:, :, None] + np.arange(2)).reshape(-1, 6)
    rows, cols = np.repeat(dof, 6, axis=1).ravel(), np.tile(dof, (1, 6)).ravel()
    expected = sps.csc_matrix((Hf.ravel(), (rows, cols)), shape=(2 * n, 2 * n))
    got = pattern.matrix(pattern.assemble(Hf), 0.0)
    assert got.nnz == expected.nnz and np.array_equal(np.diff(got.indptr), np.diff(expected.indptr))
    np.testing.assert_allclose(got.toarray(), expected.toarray(), atol=1e-12)
    assert np.all(got.indices[pattern.diag] == np.repeat(np.arange(2 * n), np.diff(got.indptr))[pattern.diag])
    np.testing.assert_allclose(pattern.matrix(pattern.assemble(Hf), 2.5).diagonal(), expected.diagonal() + 2.5, atol=1e-12)
