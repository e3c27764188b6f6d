"""Sparse Dirichlet solves of mesh Laplacians: one factorization shared by all coordinates.

:class:`DirichletSolver` solves ``Σ_j W_ij (u_j - u_i) = 0`` with pinned vertices for any
weights; :class:`MeanValueSystem` repeats that solve for rescaled mean value weights on a
fixed sparsity pattern. The free blocks are nonsingular M-matrices (or, for the cotangent
Laplacian, symmetric positive definite), so SuperLU factors them without pivoting
(:func:`ordered_lu`), in SuperLU's own ordering or in a METIS nested-dissection ordering
(:func:`fill_reducing_order`) when one ordering serves many factorizations; large systems
are factored in single precision and refined to double-precision accuracy (:func:`lu_solve`).
:class:`SymmetricFactor` factors symmetric positive definite matrices (cotangent caps once,
Newton systems of one pattern repeatedly) with CHOLMOD's supernodal Cholesky after one
symbolic analysis.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu

from toolkit.operators import mean_value_pair_weights, mean_value_pairs

__all__ = [
    "PARALLEL_MIN_UNKNOWNS",
    "COLAMD_ABOVE",
    "SINGLE_MIN_UNKNOWNS",
    "REFINE_TOL",
    "REFINE_STEPS",
    "solve_dirichlet",
    "DirichletSolver",
    "ordered_lu",
    "lu_solve",
    "fill_reducing_order",
    "MeanValueSystem",
    "SymmetricFactor",
]

# below this many unknowns the blocks (halves) are factored one after the other (threads cost more)
PARALLEL_MIN_UNKNOWNS = 4000
# Ordering of a one-off factorization: SuperLU's minimum degree on A + Aᵀ is faster on
# small and medium blocks, but on large ones its factorization can collapse; blocks
# above this many unknowns use COLAMD.
COLAMD_ABOVE = 150_000
# Systems of at least this many unknowns are factored in single precision (half the memory
# traffic of the factorization) and their solutions refined in double precision until the
# error left is below REFINE_TOL of the solution's size. Smaller ones gain little, and keep
# their double-precision bits: a relaxation that does not converge (the scorpion's) ends
# elsewhere after any change in the last digits of its start.
SINGLE_MIN_UNKNOWNS = 50_000
REFINE_TOL = 1e-12
REFINE_STEPS = 8  # most refinement solves before the double-precision fall-back


def solve_dirichlet(W: sp.csr_matrix, fixed: NDArray[np.bool_], values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Solve ``Σ_j W_ij (u_j - u_i) = 0`` for the free vertices, ``u = values`` on ``fixed``.

    One unpivoted sparse LU (:class:`DirichletSolver`) is shared by all columns of ``values``.

    Parameters
    ----------
    W : (n, n) csr_matrix
        Positive weights, at least one fixed vertex per connected component.
    fixed : (n,) bool
    values : (n, d) float64
        Only the rows of ``fixed`` are read.

    Returns
    -------
    (n, d) float64
    """
    return DirichletSolver(fixed).solve(W, values)


class DirichletSolver:
    """Dirichlet solves ``Σ_j W_ij (u_j - u_i) = 0`` with a fixed set of pinned vertices.

    Each :meth:`solve` builds the free-vertex block and factors it with ``splu``; all
    columns of ``values`` share that factorization. The block is a nonsingular M-matrix
    (positive weights, at least one pinned vertex per component), so it is factored
    without pivoting (:func:`ordered_lu`), which is faster than partial pivoting and
    fills less. A fresh factorization per solve: the weights change too much between
    refinement iterations for a stale LU to be a useful preconditioner.

    Parameters
    ----------
    fixed : (n,) bool
        The pinned vertices.
    """

    def __init__(self, fixed: NDArray[np.bool_]):
        self.fixed = np.asarray(fixed, bool)
        self.free = np.flatnonzero(~self.fixed)
        self.fix = np.flatnonzero(self.fixed)
        self.factorizations = 0

    def solve(self, W: sp.csr_matrix, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """Solve with weights ``W`` (n, n); ``values`` (n, d) gives the pinned rows. Returns (n, d)."""
        out = np.array(values, np.float64, copy=True)
        if self.free.size == 0:
            return out
        deg = np.asarray(W.sum(axis=1)).ravel()
        Wf = W[self.free]
        A = (sp.diags(deg[self.free]) - Wf[:, self.free]).tocsc()
        rhs = np.ascontiguousarray(Wf[:, self.fix] @ out[self.fix])
        out[self.free] = self._factor_solve(A, rhs)
        self.factorizations += 1
        return out

    def _factor_solve(self, A: sp.csc_matrix, rhs: NDArray[np.float64]) -> NDArray[np.float64]:
        return lu_solve(A, rhs)


def ordered_lu(A: sp.csc_matrix, permc_spec: str | None = None):
    """SuperLU of an M-matrix (or a symmetric positive definite matrix) without pivoting.

    Parameters
    ----------
    A : (n, n) csc_matrix
    permc_spec : str, optional
        SuperLU's column ordering; default MMD on A + Aᵀ, COLAMD above ``COLAMD_ABOVE``
        unknowns. ``"NATURAL"`` for a matrix already permuted by :func:`fill_reducing_order`.

    Returns
    -------
    scipy.sparse.linalg.SuperLU
    """
    if permc_spec is None:
        permc_spec = "COLAMD" if A.shape[0] > COLAMD_ABOVE else "MMD_AT_PLUS_A"
    return splu(A, permc_spec=permc_spec, diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def lu_solve(A: sp.csc_matrix, rhs: NDArray[np.float64], permc_spec: str | None = None) -> NDArray[np.float64]:
    """Solve ``A x = rhs`` with one :func:`ordered_lu` factorization.

    From ``SINGLE_MIN_UNKNOWNS`` unknowns on, ``A`` is factored in single precision and the
    solution refined in double precision (residuals of ``A`` itself) until the error left is
    below ``REFINE_TOL`` of the solution's largest entry; a factorization that fails or a
    refinement that does not converge (an ill-conditioned ``A``) falls back to the
    double-precision factorization.

    Parameters
    ----------
    A : (n, n) csc_matrix
        An M-matrix or a symmetric positive definite matrix (see :func:`ordered_lu`).
    rhs : (n,) or (n, d) float64
    permc_spec : str, optional
        As in :func:`ordered_lu`.

    Returns
    -------
    x : float64, the shape of ``rhs``
    """
    if A.shape[0] >= SINGLE_MIN_UNKNOWNS:
        x = _refined_single_solve(A, np.asarray(rhs, np.float64), permc_spec)
        if x is not None:
            return x
    return ordered_lu(A, permc_spec).solve(rhs)


def _refined_single_solve(A: sp.csc_matrix, rhs: NDArray[np.float64], permc_spec: str | None):
    """Single-precision factorization + double-precision refinement, or None if it does not converge."""
    try:
        lu = ordered_lu(sp.csc_matrix(A, dtype=np.float32), permc_spec)
    except RuntimeError:  # a zero pivot in single precision
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        x = lu.solve(rhs.astype(np.float32)).astype(np.float64)
        prev = np.inf
        for _ in range(REFINE_STEPS):
            if not np.isfinite(x).all():
                return None
            d = lu.solve((rhs - A @ x).astype(np.float32))
            x += d
            step, scale = float(np.abs(d).max(initial=0.0)), float(np.abs(x).max(initial=0.0))
            # the iteration converges linearly: the error left is about step * (step / prev)
            if step <= REFINE_TOL * scale or (prev < np.inf and step * step <= REFINE_TOL * scale * prev):
                return x if np.isfinite(x).all() else None
            if not step < 0.5 * prev:
                return None
            prev = step
    return None


def fill_reducing_order(A: sp.spmatrix) -> NDArray[np.int64]:
    """Symmetric fill-reducing ordering of ``A``: METIS nested dissection of the pattern of A + Aᵀ.

    ``A[q][:, q]`` factors with far less fill than SuperLU's own orderings on these
    mesh matrices. Computing it costs about as much as one factorization, so it pays
    from the second solve on; callers that solve once use :func:`ordered_lu`. Falls back
    to SuperLU's MMD ordering when pymetis is not installed.

    Parameters
    ----------
    A : (n, n) sparse matrix

    Returns
    -------
    q : (n,) int64
        A permutation: factor ``A[q][:, q]``.
    """
    n = A.shape[0]
    G = (abs(A) + abs(A.T)).tocsr()
    G.setdiag(0)
    G.eliminate_zeros()
    try:
        import pymetis
    except ImportError:  # pragma: no cover - pymetis is a dependency; keep working without it
        return np.argsort(ordered_lu(A.tocsc(), "MMD_AT_PLUS_A").perm_c)
    if G.nnz == 0:
        return np.arange(n)
    dt = pymetis.zero_copy_dtype()
    perm, _ = pymetis.nested_dissection(pymetis.CSRAdjacency(G.indptr.astype(dt), G.indices.astype(dt)))
    return np.asarray(perm, np.int64)


class MeanValueSystem(DirichletSolver):
    """Repeated Dirichlet solves with mean value weights ``s_T · tan(α_T/2) / |X_j - X_i|``.

    The 3D geometry (half-angle tangents, edge lengths) and the sparsity pattern of the
    free block are computed once; each :meth:`solve_scaled` only rescales the
    per-corner contributions by the face factors ``s_T`` and scatters them into the
    fixed pattern (same matrix as :func:`toolkit.operators.mean_value_matrix` +
    :meth:`DirichletSolver.solve`). The free block is block diagonal when the pinned
    vertices separate the mesh (one block per half). The free vertices are numbered
    block by block, each block in its :func:`fill_reducing_order` (computed here, once),
    so every solve scatters straight into the factored order and factors each block's
    slice of one matrix.

    Parameters
    ----------
    points : (n_vertices, 2 or 3) float64
        Positions whose angles and lengths define the weights.
    faces : (n_faces, 3) int64
    fixed : (n_vertices,) bool
        The pinned vertices.
    ordered : bool, optional
        False for a system solved once: no nested-dissection ordering, each solve factors in
        SuperLU's own ordering (:func:`ordered_lu`), cheaper than ordering first. Default True.
    """

    def __init__(self, points: NDArray[np.float64], faces: NDArray[np.int64], fixed: NDArray[np.bool_], ordered: bool = True):
        super().__init__(fixed)
        self.ordered = bool(ordered)
        n = len(points)
        self._faces = faces
        rows, cols = mean_value_pairs(faces)
        face = np.tile(np.arange(len(faces)), 6)  # the face of every term
        vals = mean_value_pair_weights(points, faces)
        pos = np.full(n, -1, np.int64)
        pos[self.free] = np.arange(len(self.free))
        keep = pos[rows] >= 0  # only rows of free vertices enter the system
        self._keep = keep
        rows, cols, vals, face = rows[keep], cols[keep], vals[keep], face[keep]
        nf = len(self.free)
        inner = pos[cols] >= 0
        self.free = self.free[self._factor_order(pos[rows[inner]], pos[cols[inner]], nf)]
        pos[self.free] = np.arange(nf)
        r, c = pos[rows], pos[cols]
        off_slot, diag_slot = self._pattern(r[inner], c[inner], nf)
        # matrix entries: -w at (r, c) for free c, +w on the diagonal (r, r) for every c
        self._slot = np.concatenate([off_slot, diag_slot[r]])
        self._sign = np.concatenate([-np.ones(int(inner.sum())), np.ones(len(r))])
        self._src = np.concatenate([np.flatnonzero(inner), np.arange(len(r))])
        # right-hand side: Σ_{j fixed} w_ij u_j
        bnd = ~inner
        self._rhs_row, self._rhs_col, self._rhs_src = r[bnd], cols[bnd], np.flatnonzero(bnd)
        self._vals, self._face = vals, face

    def _factor_order(self, er: NDArray[np.int64], ec: NDArray[np.int64], nf: int) -> NDArray[np.int64]:
        """Number the free vertices block by block, each block in its nested-dissection order (if ``ordered``)."""
        g = sp.csr_matrix((np.ones(len(er)), (er, ec)), shape=(nf, nf))
        ncomp, comp = connected_components(g, directed=False)
        by_block = np.argsort(comp, kind="stable")
        self._blocks = np.concatenate([[0], np.cumsum(np.bincount(comp, minlength=ncomp))])
        if not self.ordered:
            return by_block
        g = g[by_block][:, by_block].tocsr()
        order = np.empty(nf, np.int64)
        for k in range(ncomp):
            a, b = self._blocks[k], self._blocks[k + 1]
            order[a:b] = a + fill_reducing_order(g[a:b, a:b])
        return by_block[order]

    def _pattern(self, er: NDArray[np.int64], ec: NDArray[np.int64], nf: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """CSC pattern of the free block: off-diagonal terms ``(er, ec)`` plus the diagonal.

        Sets ``_indices``, ``_indptr``, ``_nnz`` and each block's local pattern; returns the
        slot of every off-diagonal term and of every diagonal entry.
        """
        # scipy's counting sort + per-column merge (no global sort of the keys); every entry
        # then holds its slot number + 1, which is looked up for each term
        G = sp.csc_matrix((np.ones(len(er)), (er, ec)), shape=(nf, nf)) + sp.eye(nf, format="csc")
        G.sort_indices()
        self._nnz = G.nnz
        G.data = np.arange(1, G.nnz + 1, dtype=np.float64)
        off_slot = np.asarray(G[er, ec]).ravel().astype(np.int64) - 1 if len(er) else np.empty(0, np.int64)
        diag_slot = G.diagonal().astype(np.int64) - 1
        self._indices = G.indices.astype(np.int32)
        self._indptr = G.indptr.astype(np.int32)
        self._shape = (nf, nf)
        # block k is the slice of columns (and rows) a:b of this block-diagonal matrix
        self._block_patterns = []
        for k in range(len(self._blocks) - 1):
            a, b = self._blocks[k], self._blocks[k + 1]
            s, e = self._indptr[a], self._indptr[b]
            self._block_patterns.append((s, e, self._indices[s:e] - a, self._indptr[a : b + 1] - s))
        return off_slot, diag_slot

    def solve_scaled(
        self,
        values: NDArray[np.float64],
        face_scale: NDArray[np.float64] | None = None,
        metric: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Solve with the mean value weights scaled per face.

        Parameters
        ----------
        values : (n_vertices, d) float64
            Only the rows of the pinned vertices are read.
        face_scale : (n_faces,) float64, optional
            Positive factor ``s_T`` of every face's terms; default 1.
        metric : (n_vertices, 2 or 3) float64, optional
            Take the angles and lengths of these positions instead of the construction's
            (same pattern, so the ordering is reused).

        Returns
        -------
        (n_vertices, d) float64
        """
        out = np.array(values, np.float64, copy=True)
        if self.free.size == 0:
            return out
        base = self._vals if metric is None else mean_value_pair_weights(metric, self._faces)[self._keep]
        w = base if face_scale is None else base * np.asarray(face_scale, np.float64)[self._face]
        data = np.bincount(self._slot, self._sign * w[self._src], minlength=self._nnz)
        wb = w[self._rhs_src]
        rhs = np.stack(
            [np.bincount(self._rhs_row, wb * out[self._rhs_col, d], minlength=self._shape[0]) for d in range(out.shape[1])],
            axis=1,
        )
        x = np.empty_like(rhs)

        def block(k: int) -> None:
            a, b = self._blocks[k], self._blocks[k + 1]
            s, e, indices, indptr = self._block_patterns[k]
            B = sp.csc_matrix((data[s:e], indices, indptr), shape=(b - a, b - a))
            x[a:b] = lu_solve(B, rhs[a:b], "NATURAL" if self.ordered else None)

        n_blocks = len(self._blocks) - 1
        if n_blocks > 1 and self._shape[0] >= PARALLEL_MIN_UNKNOWNS:
            # the halves are independent and SuperLU releases the GIL: factor them side by side
            with ThreadPoolExecutor(max_workers=min(n_blocks, os.cpu_count() or 1)) as pool:
                list(pool.map(block, range(n_blocks)))
        else:
            for k in range(n_blocks):
                block(k)
        out[self.free] = x
        self.factorizations += 1  # one factorization of the (block-diagonal) system
        return out


def _block_order(A: sp.csc_matrix, block: int) -> NDArray[np.int64]:
    """:func:`fill_reducing_order` of the graph of ``block`` × ``block`` groups, expanded to the unknowns."""
    if block == 1:
        return fill_reducing_order(A)
    n = A.shape[0]
    R = sp.csr_matrix((np.ones(n), (np.arange(n) // block, np.arange(n))), shape=(n // block, n))
    q = fill_reducing_order(R @ abs(A) @ R.T)
    return (q[:, None] * block + np.arange(block)).ravel()


class SymmetricFactor:
    """Repeated factorizations of symmetric positive definite matrices sharing one sparsity pattern.

    The pattern is ordered once and analysed once; every :meth:`factor` is then only
    CHOLMOD's supernodal numeric Cholesky (through cvxopt), a few times faster than SuperLU
    on the same ordered matrix. Without cvxopt, SuperLU without pivoting in the same
    ordering.

    Parameters
    ----------
    A : (n, n) csc_matrix
        Any matrix of the pattern (both triangles stored, indices sorted); later matrices
        passed to :meth:`factor` must have exactly this ``indptr`` and ``indices``.
    ordering : {'metis', 'amd'}, optional
        'metis' (default): :func:`fill_reducing_order`, the least fill, worth its cost when
        many factorizations share it; 'amd': CHOLMOD's own minimum-degree ordering, cheaper
        for a matrix factored once (SuperLU's MMD without cvxopt).
    block : int, optional
        With 'metis': the unknowns come in consecutive groups of ``block`` that share their
        pattern (the coordinates of one vertex); the groups' graph is ordered and every group
        kept together, a ``block``² times smaller problem for METIS. Default 1.
    """

    def __init__(self, A: sp.csc_matrix, ordering: str = "metis", block: int = 1):
        if ordering not in ("metis", "amd"):
            raise ValueError(f"`ordering` must be 'metis' or 'amd', got {ordering!r}")
        A = sp.csc_matrix(A)
        self.n = A.shape[0]
        if block < 1 or self.n % block:
            raise ValueError(f"`block` must divide the matrix size {self.n}, got {block}")
        self.order = _block_order(A, block) if ordering == "metis" else None
        self._indptr, self._indices = A.indptr.copy(), A.indices.copy()
        cols = np.repeat(np.arange(self.n), np.diff(A.indptr))
        self._lower = np.flatnonzero(A.indices >= cols)
        self._cholmod = self._symbolic(A, cols)
        self._factor = None

    def _symbolic(self, A: sp.csc_matrix, cols: NDArray[np.int64]):
        try:
            from cvxopt import cholmod, matrix, spmatrix
        except ImportError:  # pragma: no cover - cvxopt is a dependency; keep working without it
            return None
        self._matrix = matrix
        rows = matrix(np.ascontiguousarray(A.indices[self._lower], np.int64))
        # the lower triangle in CSC order is cvxopt's own (column-major) order, explicit zeros
        # kept: later factorizations only overwrite the values of this matrix
        self._M = spmatrix(matrix(A.data[self._lower]), rows, matrix(cols[self._lower]), (self.n, self.n))
        M = self._M
        cholmod.options["supernodal"] = 2
        cholmod.options["postorder"] = True
        if self.order is None:
            return cholmod, cholmod.symbolic(M, uplo="L")
        return cholmod, cholmod.symbolic(M, p=matrix(np.ascontiguousarray(self.order, np.int64)), uplo="L")

    def factor(self, A: sp.csc_matrix) -> bool:
        """Factor ``A`` (same pattern); False if it is not (numerically) positive definite or not finite."""
        if A.indptr.shape != self._indptr.shape or not np.array_equal(A.indices, self._indices):
            raise ValueError("SymmetricFactor.factor: the matrix does not have the analysed sparsity pattern")
        self._factor = None
        if not np.isfinite(A.data).all():  # CHOLMOD would factor NaN entries without complaint
            return False
        if self._cholmod is not None:
            cholmod, symbolic = self._cholmod
            M = self._M
            M.V = self._matrix(A.data[self._lower])
            try:
                cholmod.numeric(M, symbolic)
            except ArithmeticError:
                return False
            self._factor = symbolic
            return True
        q = self.order
        try:
            self._factor = ordered_lu(A) if q is None else ordered_lu(A[q][:, q].tocsc(), "NATURAL")
        except RuntimeError:
            return False
        return True

    def solve(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        """``A⁻¹ b`` for the last factored ``A``; ``b`` of shape (n,) or (n, k)."""
        if self._factor is None:
            raise RuntimeError("SymmetricFactor.solve: no successful factorization")
        b = np.asarray(b, np.float64)
        if self._cholmod is not None:
            cholmod, _ = self._cholmod
            B = self._matrix(np.array(b.reshape(self.n, -1), order="F"))
            cholmod.solve(self._factor, B)
            return np.array(B).reshape(b.shape)
        q = self.order
        if q is None:
            return self._factor.solve(b)
        x = np.empty_like(b)
        x[q] = self._factor.solve(b[q])
        return x
