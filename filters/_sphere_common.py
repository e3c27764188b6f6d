"""Private helpers shared by the spherical-parameterization filters.

Mean value weights (Floater 2003), the tensor-extended weights of the quasi-harmonic
refinement, the sparse Dirichlet solve (one ``splu`` for both coordinates), the
stereographic lift and projection, orientation tests, and small topology helpers
(half-edge twins, vertex one-rings, seam loops). Everything is vectorised.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu

# tan(α/2) is clamped to this range: a corner near 0 contributes a tiny positive weight,
# a corner near π (the Bunny's slivers) a large finite one; both keep every weight > 0.
TAN_HALF_FLOOR = 1e-3
TAN_HALF_CEIL = 1e3
# below this many unknowns the two halves are factored one after the other (threads cost more)
PARALLEL_MIN_UNKNOWNS = 4000
# Ordering of a half's first factorization: SuperLU's minimum degree on A + Aᵀ is ~20-30 %
# faster up to ~100k unknowns, but on larger blocks its factorization can collapse (measured,
# one half of the 1.1M-face subdivided bunny, 277,774 unknowns: MMD 74-137 s and 80 s for every
# refactorization with its ordering; COLAMD 4.8 s, 3.7 s; at 69k and 99k unknowns MMD 0.44 /
# 0.51 s, COLAMD 0.66 / 0.68 s). Blocks above this size use COLAMD.
COLAMD_ABOVE = 150_000


def tan_half_angles(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """``tan(α/2)`` at every corner, ``|a×b| / (|a||b| + a·b)``, clamped to a positive range.

    Parameters
    ----------
    points : (n_vertices, 2 or 3) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces, 3) float64
    """
    p = points[faces]
    e = [p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]]   # edge k: corner k -> k+1
    norm = [np.sqrt(np.einsum("ij,ij->i", v, v)) for v in e]
    # |a x b| is twice the triangle's area at every corner: one cross product per face
    if points.shape[1] == 2:
        cr = np.abs(e[0][:, 0] * e[1][:, 1] - e[0][:, 1] * e[1][:, 0])
    else:
        c = np.cross(e[0], e[1])
        cr = np.sqrt(np.einsum("ij,ij->i", c, c))
    out = np.empty(faces.shape, np.float64)
    for k in range(3):
        # corner k: a = e_k, b = -e_{k+2}
        den = norm[k] * norm[(k + 2) % 3] - np.einsum("ij,ij->i", e[k], e[(k + 2) % 3])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(den > 0, cr / np.where(den > 0, den, 1.0), TAN_HALF_CEIL)
        out[:, k] = np.clip(np.nan_to_num(t, nan=TAN_HALF_FLOOR), TAN_HALF_FLOOR, TAN_HALF_CEIL)
    return out


def edge_lengths(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """``L[:, k]`` = length of the edge from corner k to corner k+1, floored at a tiny positive value."""
    p = points[faces]
    L = np.empty(faces.shape, np.float64)
    for k in range(3):
        v = p[:, (k + 1) % 3] - p[:, k]
        L[:, k] = np.sqrt(np.einsum("ij,ij->i", v, v))
    scale = max(float(L.max()) if L.size else 1.0, 1e-300)
    return np.maximum(L, 1e-12 * scale)


def _assemble_weights(faces: NDArray[np.int64], th: NDArray[np.float64], L: NDArray[np.float64],
                      n: int) -> sp.csr_matrix:
    """Sparse ``W[i, j] += tan(α/2) / |ij|`` from per-corner ``th`` and per-edge lengths ``L``.

    Corner k of a face: edge (k, k+1) has length ``L[:, k]``, edge (k, k+2) ``L[:, k+2]``.
    """
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, m = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        rows += [i, i]
        cols += [j, m]
        vals += [th[:, k] / L[:, k], th[:, k] / L[:, (k + 2) % 3]]
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))


def mean_value_matrix(points: NDArray[np.float64], faces: NDArray[np.int64],
                      face_scale: NDArray[np.float64] | None = None,
                      n_vertices: int | None = None) -> sp.csr_matrix:
    """Floater's mean value weights, optionally scaled per triangle.

    ``W[i, j] = Σ_{T ∋ ij} s_T · tan(α_T/2) / |X_j - X_i|`` summed over the triangles T
    that hold edge ij, with α_T the angle of T at i. With ``face_scale = √τ_T`` this is
    the closed form of the paper's tensor-extended weights (method §4).

    Parameters
    ----------
    points : (n_vertices, 2 or 3) float64
    faces : (n_faces, 3) int64
    face_scale : (n_faces,) float64, optional
        Positive per-triangle factor ``s_T``; default 1.
    n_vertices : int, optional

    Returns
    -------
    (n_vertices, n_vertices) scipy.sparse.csr_matrix
        Unsymmetric, all stored entries > 0.
    """
    n = len(points) if n_vertices is None else n_vertices
    th = tan_half_angles(points, faces)
    L = edge_lengths(points, faces)
    if face_scale is not None:
        th = th * np.asarray(face_scale, np.float64)[:, None]
    return _assemble_weights(faces, th, L, n)


def tensor_mean_value_matrix(uv: NDArray[np.float64], vertices: NDArray[np.float64],
                             faces: NDArray[np.int64], tensors: NDArray[np.float64]) -> sp.csr_matrix:
    """Mean value weights of each disk triangle after mapping it by a 2×2 tensor ``C_T``.

    This is the paper's general form: with ``C_T = B_T⁻¹ A_T``, ``A_T = (J_TᵀJ_T)^½`` and
    ``B_T = √τ_T I`` it equals :func:`mean_value_matrix` with ``face_scale = √τ_T``
    (the tests check the closed form). ``vertices`` only supplies the row count.

    Parameters
    ----------
    uv : (n_vertices, 2) float64
        Current disk positions.
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    tensors : (n_faces, 2, 2) float64

    Returns
    -------
    (n_vertices, n_vertices) scipy.sparse.csr_matrix
    """
    q = uv[faces]  # (m, 3, 2)
    mapped = np.einsum("fab,fkb->fka", tensors, q)  # each triangle mapped by its tensor
    flat = mapped.reshape(-1, 2)
    local = np.arange(3 * len(faces)).reshape(-1, 3)
    th = tan_half_angles(flat, local)
    L = edge_lengths(flat, local)
    n = len(vertices)
    return _assemble_weights(faces, th, L, n)


def quasi_harmonic_tensors(uv: NDArray[np.float64], vertices: NDArray[np.float64], faces: NDArray[np.int64],
                           tau: NDArray[np.float64], exponent: float = 0.5) -> NDArray[np.float64]:
    """Per-triangle ``C = B⁻¹A``: ``A = (JᵀJ)^½`` (J: disk → 3D), ``B = τ^exponent · I``.

    Returns
    -------
    (n_faces, 2, 2) float64
    """
    q = uv[faces]
    p = vertices[faces]
    D = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)  # (m, 2, 2) columns = disk edges
    E = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # (m, 3, 2)
    J = E @ np.linalg.inv(D)  # (m, 3, 2)
    G = np.einsum("fki,fkj->fij", J, J)  # JᵀJ, symmetric positive definite
    w, U = np.linalg.eigh(G)
    A = np.einsum("fij,fj,fkj->fik", U, np.sqrt(np.maximum(w, 0.0)), U)
    return A / (tau ** exponent)[:, None, None]


def cotan_laplacian(points: NDArray[np.float64], faces: NDArray[np.int64]) -> sp.csr_matrix:
    """The cotangent Laplacian ``L = D - W``, ``W_ij = ½ Σ cot`` of the angles opposite edge ij.

    Symmetric; weights of edges between obtuse corners can be negative (it is not an
    M-matrix on meshes with slivers). Rows sum to zero.

    Parameters
    ----------
    points : (n_vertices, 3) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_vertices, n_vertices) scipy.sparse.csr_matrix
    """
    n = len(points)
    rows, cols, vals = [], [], []
    for k in range(3):
        i, j, o = faces[:, (k + 1) % 3], faces[:, (k + 2) % 3], faces[:, k]
        a, b = points[i] - points[o], points[j] - points[o]
        c = np.cross(a, b)
        cot = np.einsum("ij,ij->i", a, b) / np.maximum(np.sqrt(np.einsum("ij,ij->i", c, c)), 1e-300)
        rows += [i, j]
        cols += [j, i]
        vals += [0.5 * cot, 0.5 * cot]
    W = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()


def solve_dirichlet(W: sp.csr_matrix, fixed: NDArray[np.bool_], values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Solve ``Σ_j W_ij (u_j - u_i) = 0`` for the free vertices, ``u = values`` on ``fixed``.

    One sparse LU (``splu``, COLAMD ordering) is shared by all columns of ``values``.

    Parameters
    ----------
    W : (n, n) csr_matrix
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
    without pivoting on the minimum-degree ordering of ``A + Aᵀ`` (measured ~20 % faster
    than COLAMD with partial pivoting, and less fill), or on COLAMD above ``COLAMD_ABOVE``
    unknowns. (Reusing a stale LU as a GMRES preconditioner was measured slower: the
    weights change too much between refinement iterations.)
    """

    def __init__(self, fixed: NDArray[np.bool_]):
        self.fixed = np.asarray(fixed, bool)
        self.free = np.flatnonzero(~self.fixed)
        self.fix = np.flatnonzero(self.fixed)
        self.factorizations = 0

    def solve(self, W: sp.csr_matrix, values: NDArray[np.float64]) -> NDArray[np.float64]:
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
        return _ordered_lu(A).solve(rhs)


def _ordered_lu(A: sp.csc_matrix, permc_spec: str | None = None):
    """SuperLU of an M-matrix without pivoting; ordering MMD on A + Aᵀ, COLAMD above ``COLAMD_ABOVE``."""
    if permc_spec is None:
        permc_spec = "COLAMD" if A.shape[0] > COLAMD_ABOVE else "MMD_AT_PLUS_A"
    return splu(A, permc_spec=permc_spec, diag_pivot_thresh=0.0, options={"SymmetricMode": True})


def fill_reducing_order(A: sp.spmatrix) -> NDArray[np.int64]:
    """Symmetric fill-reducing ordering of ``A``: METIS nested dissection of the pattern of A + Aᵀ.

    ``A[q][:, q]`` factors with far less fill than SuperLU's own orderings on these
    mesh matrices (measured, unpivoted LU of a 69,198-unknown mean value block:
    4.6M nonzeros in L + U and 0.26 s vs 5.9M / 0.55 s with MMD on A + Aᵀ; a
    277,774-unknown block 22.7M / 1.5 s vs 43.8M / 8.2 s with COLAMD). Computing it
    costs about as much as one factorization, so it pays from the second solve on;
    callers that solve once use :func:`_ordered_lu`. Falls back to SuperLU's MMD
    ordering when pymetis is not installed.
    """
    n = A.shape[0]
    G = (abs(A) + abs(A.T)).tocsr()
    G.setdiag(0)
    G.eliminate_zeros()
    try:
        import pymetis
    except ImportError:  # pragma: no cover - pymetis is a dependency; keep working without it
        return np.argsort(_ordered_lu(A.tocsc(), "MMD_AT_PLUS_A").perm_c)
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
    fixed pattern (same matrix as :func:`mean_value_matrix` + :meth:`DirichletSolver.solve`).
    Each block (half) is ordered once by :func:`fill_reducing_order` and every solve
    factors it in that order (measured on the Bunny's 17,181-unknown halves: 0.058 s per
    factorization vs 0.089 s with MMD, for a 0.12 s ordering paid once).
    """

    def __init__(self, points: NDArray[np.float64], faces: NDArray[np.int64], fixed: NDArray[np.bool_]):
        super().__init__(fixed)
        n = len(points)
        self._faces = faces
        rows, cols, face = [], [], []
        fidx = np.arange(len(faces))
        for k in range(3):
            i, j, m = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
            rows += [i, i]
            cols += [j, m]
            face += [fidx, fidx]
        rows, cols, face = np.concatenate(rows), np.concatenate(cols), np.concatenate(face)
        vals = self._corner_weights(points)
        pos = np.full(n, -1, np.int64)
        pos[self.free] = np.arange(len(self.free))
        keep = pos[rows] >= 0  # only rows of free vertices enter the system
        self._keep = keep
        rows, cols, vals, face = rows[keep], cols[keep], vals[keep], face[keep]
        nf = len(self.free)
        # the free block is block diagonal (one block per half): number the free vertices
        # component by component and factor each block on its own (smaller orderings)
        inner0 = pos[cols] >= 0
        g = sp.csr_matrix((np.ones(int(inner0.sum())), (pos[rows[inner0]], pos[cols[inner0]])), shape=(nf, nf))
        ncomp, comp = connected_components(g, directed=False)
        order = np.argsort(comp, kind="stable")
        self.free = self.free[order]
        pos[self.free] = np.arange(nf)
        self._blocks = np.concatenate([[0], np.cumsum(np.bincount(comp, minlength=ncomp))])
        r, c = pos[rows], pos[cols]
        inner = c >= 0
        # matrix entries: -w at (r, c) for free c, +w on the diagonal (r, r) for every c
        er = np.concatenate([r[inner], r])
        ec = np.concatenate([c[inner], r])
        key = ec * nf + er  # column-major, so the unique keys are CSC order
        ukey, self._slot = np.unique(key, return_inverse=True)
        self._sign = np.concatenate([-np.ones(int(inner.sum())), np.ones(len(r))])
        self._src = np.concatenate([np.flatnonzero(inner), np.arange(len(r))])
        self._nnz = len(ukey)
        ucol = ukey // nf
        self._indices = (ukey % nf).astype(np.int32)
        self._indptr = np.concatenate([[0], np.cumsum(np.bincount(ucol, minlength=nf))]).astype(np.int32)
        self._shape = (nf, nf)
        # right-hand side: Σ_{j fixed} w_ij u_j
        bnd = ~inner
        self._rhs_row, self._rhs_col, self._rhs_src = r[bnd], cols[bnd], np.flatnonzero(bnd)
        self._vals, self._face = vals, face
        self._orders: dict[int, NDArray[np.int64]] = {}

    def _corner_weights(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """``tan(α/2) / |ij|`` per (corner, edge) pair, in the order of the stored pattern."""
        th = tan_half_angles(points, self._faces)
        L = edge_lengths(points, self._faces)
        return np.concatenate([v for k in range(3) for v in (th[:, k] / L[:, k], th[:, k] / L[:, (k + 2) % 3])])

    def solve_scaled(self, values: NDArray[np.float64], face_scale: NDArray[np.float64] | None = None,
                     metric: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Solve with weights scaled by ``face_scale`` (n_faces,), default 1; ``values`` (n, d).

        ``metric`` (n, 2 or 3): take the angles and lengths of these positions instead of
        the construction's (same pattern, so the ordering is reused).
        """
        out = np.array(values, np.float64, copy=True)
        if self.free.size == 0:
            return out
        base = self._vals if metric is None else self._corner_weights(metric)[self._keep]
        w = base if face_scale is None else base * np.asarray(face_scale, np.float64)[self._face]
        data = np.bincount(self._slot, self._sign * w[self._src], minlength=self._nnz)
        A = sp.csc_matrix((data, self._indices, self._indptr), shape=self._shape)
        wb = w[self._rhs_src]
        rhs = np.stack([np.bincount(self._rhs_row, wb * out[self._rhs_col, d], minlength=self._shape[0])
                        for d in range(out.shape[1])], axis=1)
        x = np.empty_like(rhs)

        def block(k: int) -> None:
            a, b = self._blocks[k], self._blocks[k + 1]
            B = A[a:b, a:b].tocsc() if len(self._blocks) > 2 else A
            q = self._orders.get(k)
            if q is None:
                # the pattern never changes: one nested-dissection ordering per block, kept
                q = self._orders[k] = fill_reducing_order(B)
            lu = _ordered_lu(B[q][:, q].tocsc(), "NATURAL")
            x[a + q] = lu.solve(rhs[a:b][q])

        n_blocks = len(self._blocks) - 1
        if n_blocks > 1 and self._shape[0] >= PARALLEL_MIN_UNKNOWNS:
            # the halves are independent and SuperLU releases the GIL: factor them side by
            # side (measured 2x on two cores for the factorizations)
            with ThreadPoolExecutor(max_workers=min(n_blocks, os.cpu_count() or 1)) as pool:
                list(pool.map(block, range(n_blocks)))
        else:
            for k in range(n_blocks):
                block(k)
        out[self.free] = x
        self.factorizations += 1  # one factorization of the (block-diagonal) system
        return out


def stereo_lift(uv: NDArray[np.float64], south: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Inverse stereographic projection from the equatorial plane.

    north: ``(u, v) ↦ (2u, 2v, 1 - r²)/(1 + r²)``; south: ``(2u, 2v, r² - 1)/(1 + r²)``.
    """
    r2 = (uv ** 2).sum(axis=1)
    z = np.where(south, r2 - 1.0, 1.0 - r2)
    out = np.column_stack([2 * uv[:, 0], 2 * uv[:, 1], z]) / (1.0 + r2)[:, None]
    return out


def lift_halves(uv: NDArray[np.float64], south: NDArray[np.bool_], seam: NDArray[np.bool_]) -> NDArray[np.float64]:
    """:func:`stereo_lift` with the seam vertices snapped exactly onto the equator."""
    S = stereo_lift(uv, south)
    r = np.linalg.norm(uv[seam], axis=1, keepdims=True)
    S[seam, :2] = uv[seam] / np.maximum(r, 1e-300)
    S[seam, 2] = 0.0
    return S


def mobius_boost(points: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    """The sphere automorphism of the ball Möbius map sending ``a`` (|a| < 1) to the origin.

    ``T_a(x) = ((1 - |a|²)(x - a) - |x - a|² a) / (1 - 2 a·x + |a|²)`` for unit ``x``;
    conformal and orientation preserving (with rotations, these are all Möbius maps of
    the sphere; rotations do not change any distortion measure).
    """
    a = np.asarray(a, np.float64)
    a2 = float(a @ a)
    xa = points @ a
    diff = points - a
    num = (1.0 - a2) * diff - (diff * diff).sum(axis=1, keepdims=True) * a
    out = num / (1.0 - 2.0 * xa + a2)[:, None]
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def stereo_project(points: NDArray[np.float64], south: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Inverse of :func:`stereo_lift` (north chart projects from the south pole and vice versa)."""
    z = np.where(south, -points[:, 2], points[:, 2])
    return points[:, :2] / (1.0 + z)[:, None]


def det3(a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise ``det(a, b, c)`` computed as ``a · ((b - a) × (c - a))``.

    Identical in exact arithmetic to ``a · (b × c)`` but accurate for tiny triangles
    (the error scales with the edge lengths, not with |a| = 1). Written out per
    component: twice as fast as ``np.cross`` + ``einsum`` on (n, 3) arrays.
    """
    return _det_rows(a.T, b.T, c.T)


def _det_rows(a, b, c):
    """:func:`det3` on coordinate rows: ``a``, ``b``, ``c`` are (3, n)."""
    u0, u1, u2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    v0, v1, v2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    return a[0] * (u1 * v2 - u2 * v1) + a[1] * (u2 * v0 - u0 * v2) + a[2] * (u0 * v1 - u1 * v0)


def _corner_rows(points: NDArray[np.float64], faces: NDArray[np.int64]):
    """The three corners of every face as (3, n_faces) coordinate rows (one gather per corner)."""
    P = np.ascontiguousarray(points.T)
    return P[:, faces[:, 0]], P[:, faces[:, 1]], P[:, faces[:, 2]]


def sphere_dets(sphere: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """``det(s_a, s_b, s_c)`` per face (> 0: positively oriented), see :func:`det3`.

    Gathers coordinate rows rather than (n, 3) rows: 3x faster on a 2.2M-face mesh.
    """
    return _det_rows(*_corner_rows(sphere, faces))


def disk_dets(uv: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Twice the signed area of every disk triangle."""
    a, b, c = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def chord_areas(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Area of every (flat) triangle of ``points[faces]``."""
    a, b, c = _corner_rows(points, faces)
    u0, u1, u2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    v0, v1, v2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    return 0.5 * np.sqrt((u1 * v2 - u2 * v1) ** 2 + (u2 * v0 - u0 * v2) ** 2 + (u0 * v1 - u1 * v0) ** 2)


def log_area_min(vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere: NDArray[np.float64]) -> float:
    """Smallest ``log((A*/ΣA*) / (A/ΣA))`` over the faces (chord areas on the sphere)."""
    a3, s = chord_areas(vertices, faces), chord_areas(sphere, faces)
    with np.errstate(divide="ignore"):
        return float(np.min(np.log(np.maximum(s / s.sum(), 1e-300) / np.maximum(a3 / a3.sum(), 1e-300))))


def half_edge_twins(faces: NDArray[np.int64]) -> NDArray[np.int64]:
    """For half-edge ``3f + k`` (corner k → k+1 of face f) the index of the opposite half-edge (-1 if none)."""
    m = len(faces)
    a = faces.ravel()
    b = np.roll(faces, -1, axis=1).ravel()
    n = int(faces.max()) + 1 if m else 0
    key = a * n + b
    rkey = b * n + a
    order = np.argsort(key, kind="stable")
    pos = np.searchsorted(key[order], rkey)
    pos = np.minimum(pos, len(key) - 1)
    cand = order[pos]
    return np.where(key[cand] == rkey, cand, -1)


def vertex_adjacency(faces: NDArray[np.int64], n_vertices: int) -> sp.csr_matrix:
    """Symmetric 0/1 vertex adjacency (CSR, int8)."""
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    A = sp.csr_matrix((np.ones(len(i), np.int8), (i, j)), shape=(n_vertices, n_vertices))
    A = ((A + A.T) > 0).astype(np.int8)
    return A.tocsr()


def ring_distance(adjacency: sp.csr_matrix, seeds: NDArray[np.bool_], k: int) -> NDArray[np.int64]:
    """Ring distance (0 on seeds) up to ``k``; vertices further away get ``k + 1``."""
    dist = np.full(adjacency.shape[0], k + 1, np.int64)
    cur = seeds.copy()
    dist[cur] = 0
    for r in range(1, k + 1):
        grown = (adjacency @ cur.astype(np.int8)) > 0
        new = grown & (dist > k)
        dist[new] = r
        cur = cur | new
    return dist


def vertex_face_csr(faces: NDArray[np.int64], n_vertices: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """CSR incidence ``vertex → faces``: ``(indptr, face_ids)``."""
    v = faces.ravel()
    order = np.argsort(v, kind="stable")
    indptr = np.zeros(n_vertices + 1, np.int64)
    np.cumsum(np.bincount(v, minlength=n_vertices), out=indptr[1:])
    return indptr, order // 3


def seam_arc_angles(vertices: NDArray[np.float64], loop: NDArray[np.int64]) -> NDArray[np.float64]:
    """``θ_k = 2π · (3D arc length up to loop vertex k) / (loop length)``, ``θ_0 = 0``."""
    p = vertices[loop]
    seg = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    seg = np.maximum(seg, 1e-12 * max(seg.max(), 1e-300))
    cum = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    return 2.0 * np.pi * cum / seg.sum()


def order_loop(faces: NDArray[np.int64], face_side: NDArray[np.int8],
               twins: NDArray[np.int64] | None = None) -> list[NDArray[np.int64]]:
    """Boundary loops of the face set ``face_side == 0``, oriented with that set on the left.

    Returns a list of vertex-id arrays (one per loop); a vertex can appear in several
    loops or twice in one loop only if the boundary is not simple (callers check).
    """
    twins = half_edge_twins(faces) if twins is None else twins
    side = np.repeat(face_side, 3)
    has_twin = twins >= 0
    other = np.where(has_twin, side[np.maximum(twins, 0)], 1 - side)
    bnd = np.flatnonzero((side == 0) & (other != 0))
    if bnd.size == 0:
        return []
    tails = faces.ravel()[bnd]
    heads = np.roll(faces, -1, axis=1).ravel()[bnd]
    nxt: dict[int, list[int]] = {}
    for t, h in zip(tails.tolist(), heads.tolist()):
        nxt.setdefault(t, []).append(h)
    loops = []
    remaining = {t: list(h) for t, h in nxt.items()}
    while remaining:
        start = next(iter(remaining))
        loop = [start]
        cur = start
        while True:
            outs = remaining.get(cur)
            if not outs:
                break
            h = outs.pop()
            if not outs:
                del remaining[cur]
            if h == start:
                break
            loop.append(h)
            cur = h
        loops.append(np.asarray(loop, np.int64))
    return loops


def boundary_edge_mask(faces: NDArray[np.int64], face_side: NDArray[np.int8]) -> NDArray[np.bool_]:
    """Half-edge mask: the half-edge's face and its twin's face are on different sides."""
    twins = half_edge_twins(faces)
    side = np.repeat(face_side, 3)
    return side != side[np.maximum(twins, 0)]


def independent_sets(adjacency: sp.csr_matrix, candidates: NDArray[np.bool_],
                     seed: int = 0) -> list[NDArray[np.int64]]:
    """Partition ``candidates`` into sets with no two vertices adjacent (Luby-style, deterministic).

    Moving one set at a time is an exact Gauss-Seidel step: no face holds two movers.
    """
    n = adjacency.shape[0]
    prio = np.random.default_rng(seed).permutation(n).astype(np.float64)
    coo = adjacency.tocoo()
    keep = candidates[coo.row] & candidates[coo.col]
    i, j = coo.row[keep], coo.col[keep]  # the candidate subgraph only
    left = candidates.copy()
    sets = []
    while left.any():
        p = np.where(left, prio, -1.0)
        nbmax = np.full(n, -1.0)
        live = left[i] & left[j]
        np.maximum.at(nbmax, i[live], p[j[live]])
        pick = left & (p > nbmax)
        sets.append(np.flatnonzero(pick))
        left &= ~pick
    return sets


class KernelMover:
    """Move independent vertices on the sphere without ever creating a flipped face.

    For a set of movers (no two adjacent) with targets ``x_v``, each mover tries the
    positions ``normalize(s_v + t (x_v - s_v))`` for ``t`` in ``steps`` and keeps, per
    vertex, the largest ``t`` whose incident faces all stay above the threshold
    ``min(det_before, floor)`` (``largest`` policy), or the ``t`` maximising the smallest
    incident determinant (``maxmin`` policy, used to untangle flips). ``t = 0`` (stay) is
    always a candidate, so no face ever gets worse than its own floor.
    """

    def __init__(self, faces: NDArray[np.int64], n_vertices: int):
        self.F = faces
        self.indptr, self.vf = vertex_face_csr(faces, n_vertices)
        corner_of = np.argsort(faces.ravel(), kind="stable") % 3
        self.corner = corner_of

    def pairs(self, movers: NDArray[np.int64]):
        starts, ends = self.indptr[movers], self.indptr[movers + 1]
        counts = ends - starts
        idx = np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts) + np.arange(counts.sum())
        return self.vf[idx], self.corner[idx], counts

    def move(self, S: NDArray[np.float64], movers: NDArray[np.int64], targets: NDArray[np.float64],
             steps: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125),
             policy: str = "largest", floor: float = 0.0) -> NDArray[np.int64]:
        """Move ``movers`` in place in ``S``; returns how many vertices moved."""
        if movers.size == 0:
            return np.zeros(0, np.int64)
        faces, corner, counts = self.pairs(movers)
        owner = np.repeat(np.arange(len(movers)), counts)
        F = self.F
        p = S[F[faces, (corner + 1) % 3]]
        q = S[F[faces, (corner + 2) % 3]]
        cur = S[movers]
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        det_now = det3(cur[owner], p, q)
        thr_pair = np.minimum(det_now, floor) if policy == "largest" else np.full_like(det_now, -np.inf)
        best_t = np.zeros(len(movers))
        best_val = np.minimum.reduceat(det_now, starts) if policy == "maxmin" else None
        valid_found = np.zeros(len(movers), bool)
        for t in steps:
            x = cur + t * (targets - cur)
            x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)
            d = det3(x[owner], p, q)
            if policy == "largest":
                ok_pair = (d > thr_pair) & (d > 0)
                ok = np.logical_and.reduceat(ok_pair, starts)
                take = ok & ~valid_found
                best_t[take] = t
                valid_found |= ok
            else:
                val = np.minimum.reduceat(d, starts)
                take = val > best_val
                best_t[take] = t
                best_val[take] = val[take]
        x = cur + best_t[:, None] * (targets - cur)
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        moved = best_t > 0
        S[movers[moved]] = x[moved]
        return movers[moved]


def ring_average(adjacency: sp.csr_matrix, S: NDArray[np.float64], rows: NDArray[np.int64],
                 weights: sp.csr_matrix | None = None) -> NDArray[np.float64]:
    """Normalised (weighted) average of the one-ring positions of ``rows``."""
    M = adjacency[rows] if weights is None else weights[rows]
    avg = M @ S
    return avg / np.maximum(np.linalg.norm(avg, axis=1, keepdims=True), 1e-300)


def repair_flips(S: NDArray[np.float64], faces: NDArray[np.int64], *, fixed: NDArray[np.bool_] | None = None,
                 max_rounds: int = 30, adjacency: sp.csr_matrix | None = None,
                 mover: KernelMover | None = None, patience: int | None = None,
                 dets: NDArray[np.float64] | None = None) -> tuple[NDArray[np.float64], int]:
    """Untangle faces with ``det <= 0`` by moving their vertices towards their one-ring centroid.

    Each round moves independent sets of the vertices of bad faces with the ``maxmin``
    policy (a move never lowers the smallest determinant around the moved vertex).
    ``adjacency`` and ``mover`` (a :class:`KernelMover` of ``faces``) may be passed to
    reuse them across calls. With ``patience`` the repair gives up once the number of bad
    faces has not reached a new minimum for that many rounds (failing repairs stall, they
    do not creep to success; callers with a fallback use it). ``dets``: the callers'
    ``sphere_dets(S, faces)``, when already computed.

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Repaired copy.
    remaining : int
        Faces still with det <= 0 (0 on success).
    """
    S = np.array(S, np.float64, copy=True)
    n = len(S)
    A = vertex_adjacency(faces, n) if adjacency is None else adjacency
    mover = KernelMover(faces, n) if mover is None else mover
    steps = (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625, 0.0078125)
    best, best_round = None, 0
    # determinants are computed once and then only refreshed on the faces around moved
    # vertices (the others cannot change): the rounds cost what the bad region costs
    d = sphere_dets(S, faces) if dets is None else np.array(dets, np.float64, copy=True)
    for rnd in range(max_rounds):
        bad = ~(d > 0)
        if not bad.any():
            return S, 0
        nbad = int(bad.sum())
        if best is None or nbad < best:
            best, best_round = nbad, rnd
        elif patience is not None and rnd - best_round >= patience:
            return S, nbad
        cand = np.zeros(n, bool)
        cand[faces[bad].ravel()] = True
        if fixed is not None:
            cand &= ~fixed
        # also let the one-ring of bad vertices relax: it widens the kernel
        cand2 = cand | ((A @ cand.astype(np.int8)) > 0) if rnd % 3 == 2 else cand
        if fixed is not None:
            cand2 &= ~fixed
        moved = [mover.move(S, ind, ring_average(A, S, ind), steps=steps, policy="maxmin")
                 for ind in independent_sets(A, cand2, seed=rnd)]
        moved = np.concatenate(moved) if moved else np.zeros(0, np.int64)
        if moved.size:
            touched = np.unique(mover.pairs(moved)[0])
            d[touched] = sphere_dets(S, faces[touched])
    return S, int((~(d > 0)).sum())
