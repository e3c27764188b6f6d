"""Flip-free projected Newton on a sphere map: the energy per face, its projected Hessian, the solve and line search.

The energy of a face is ``ws · |M|² / J^p + wa · (J + 1/J)``, ``M`` the 2×2 Jacobian of the
surface triangle (rest frames ``D⁻¹``) onto its sphere triangle projected on the tangent plane
at its centroid direction (:func:`face_frames`), ``J = det M``: infinite exactly where a face
flips. :func:`grad_hess` gives its gradient and the Hessian with negative eigenvalues clamped
(closed-form eigensystem), :class:`HessianPattern` the fixed sparsity pattern of the 2n×2n
system in per-vertex tangent coordinates (:func:`vertex_frames`), and :class:`ProjectedNewton`
the iteration: one supernodal Cholesky per step (:class:`toolkit.sparse.SymmetricFactor`,
symbolic analysis kept in a :class:`RelaxWorkspace`), the rigid rotation removed from the step
(:func:`without_rotation`), an Armijo line search that keeps every face determinant positive,
and a Levenberg–Marquardt diagonal shift where no step size works. From
``COMPILED_MIN_FACES`` faces on, the per-face work runs as one compiled pass
(:mod:`toolkit.newton_kernels`, the same formulas). ``filters.sphere_relax`` drives it.
"""

from __future__ import annotations

import functools
import importlib
import time

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from toolkit.errors import ParamError
from toolkit.sparse import SymmetricFactor
from toolkit.triangles import sphere_dets

__all__ = [
    "rest_frames",
    "corner_coefficients",
    "face_frames",
    "face_energy",
    "energy_terms",
    "grad_hess",
    "svd2",
    "vertex_frames",
    "without_rotation",
    "HessianPattern",
    "newton_direction",
    "compiled_kernels",
    "RelaxWorkspace",
    "ProjectedNewton",
    "flip_free_search",
    "COMPILED_MIN_FACES",
    "FLOOR_TOL",
]

# the diagonal shift λ · (mean Hessian diagonal) of the Newton systems (Levenberg-Marquardt):
# λ grows tenfold after a step that had to be cut below STEP_SMALL of the Newton step, a
# hundredfold when no step size gave a decrease, and shrinks tenfold after a full step
DAMPING_MIN, DAMPING_MAX, STEP_SMALL = 1e-8, 1e2, 0.1
PATIENCE = 3
# from this many faces on, the Newton iterations run on the compiled kernels of
# toolkit.newton_kernels (numba); on smaller meshes numba's import and cache load cost more
# than they save, and the numpy reference below runs
COMPILED_MIN_FACES = 20_000
# decreases below this fraction of the energy's lower bound do not count as progress (the
# tangent-plane projection keeps even an exact map that far above the bound)
FLOOR_TOL = 1e-6


def rest_frames(V: NDArray[np.float64], F: NDArray[np.int64], floor: float):
    """Inverse rest edge matrices ``D⁻¹`` (n_faces, 2, 2) and rest areas (n_faces,), slivers floored.

    Each surface triangle is laid out as ``(0, 0), (l1, 0), (s3, t3)``; a triangle whose area is
    below ``floor`` (absolute) gets its height raised to reach it, so ``D`` stays invertible.
    """
    a, b, c = (np.take(V, F[:, k], axis=0) for k in range(3))
    e1, e2 = b - a, c - a
    l1 = np.maximum(np.linalg.norm(e1, axis=1), 1e-300)
    s3 = np.einsum("ij,ij->i", e2, e1) / l1
    t3 = np.linalg.norm(np.cross(e1, e2), axis=1) / l1
    t3 = np.maximum(t3, 2.0 * floor / l1)
    area = 0.5 * l1 * t3
    Dinv = np.empty((len(F), 2, 2))
    Dinv[:, 0, 0] = 1.0 / l1
    Dinv[:, 0, 1] = -s3 / (l1 * t3)
    Dinv[:, 1, 0] = 0.0
    Dinv[:, 1, 1] = 1.0 / t3
    return Dinv, area


def corner_coefficients(Dinv: NDArray[np.float64]) -> NDArray[np.float64]:
    """Corner coefficients (n_faces, 3, 2) of ``D⁻¹``: a face's map is ``M = Σ_k u_k C_kᵀ`` over its corners u_k."""
    return np.stack([-(Dinv[:, 0] + Dinv[:, 1]), Dinv[:, 0], Dinv[:, 1]], axis=1)


def face_frames(S: NDArray[np.float64], F: NDArray[np.int64]):
    """Per face: orthonormal tangent frame rows (n_faces, 2, 3) at the centroid direction, and
    the projected edge matrix ``P = [u1 - u0, u2 - u0]`` (n_faces, 2, 2)."""
    a, b, c = (np.take(S, F[:, k], axis=0) for k in range(3))
    m = a + b + c
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    e1 = b - a
    x = e1 - np.einsum("ij,ij->i", e1, m)[:, None] * m
    x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)
    y = np.cross(m, x)
    E = np.stack([x, y], axis=1)
    e2 = c - a
    P = np.empty((len(F), 2, 2))
    P[:, 0, 0] = np.einsum("ij,ij->i", x, e1)
    P[:, 1, 0] = np.einsum("ij,ij->i", y, e1)
    P[:, 0, 1] = np.einsum("ij,ij->i", x, e2)
    P[:, 1, 1] = np.einsum("ij,ij->i", y, e2)
    return E, P


def face_energy(M: NDArray[np.float64], ws, wa, p: float = 2.0) -> NDArray[np.float64]:
    """``ws tr G / det G^(p/2) + wa (√det G + 1/√det G)`` per face; +inf where ``det M <= 0``."""
    J = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    return energy_terms((M * M).sum(axis=(1, 2)), J, ws, wa, p)


def energy_terms(q: NDArray[np.float64], J: NDArray[np.float64], ws, wa, p: float) -> NDArray[np.float64]:
    """:func:`face_energy` from ``q = |M|²`` and ``J = det M``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        e = ws * q * np.abs(J) ** -p + wa * (J + 1.0 / J)
    return np.where(J > 0, e, np.inf)


def _rotations(t: NDArray[np.float64]) -> NDArray[np.float64]:
    c, s = np.cos(t), np.sin(t)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def svd2(m: NDArray[np.float64]):
    """Closed-form signed SVD ``M = U diag(s1, s2) Vᵀ`` of 2×2 matrices (rows ``m00, m01, m10, m11``):
    U, V rotations (n, 2, 2), ``s1 >= |s2|``, ``s2`` of the sign of ``det M``."""
    e, f = 0.5 * (m[:, 0] + m[:, 3]), 0.5 * (m[:, 0] - m[:, 3])
    g, h = 0.5 * (m[:, 2] + m[:, 1]), 0.5 * (m[:, 2] - m[:, 1])
    qq, rr = np.hypot(e, h), np.hypot(f, g)
    a1, a2 = np.arctan2(g, f), np.arctan2(h, e)
    return _rotations(0.5 * (a2 + a1)), qq + rr, qq - rr, _rotations(0.5 * (a1 - a2))


def grad_hess(M: NDArray[np.float64], ws: NDArray[np.float64], wa: NDArray[np.float64], p: float):
    """Gradient (n, 4) and PSD-projected Hessian (n, 4, 4) in ``vec(M)`` (row-major ``m00, m01, m10, m11``)
    of ``ws · |M|² J^-p + wa · (J + 1/J)`` per face, ``J = det M``.

    The energy depends on the singular values only, so the Hessian's eigenvectors are known
    in closed form (Smith, De Goes, Kim 2019): the twist and flip matrices ``U [[0, ∓1], [1, 0]] Vᵀ``
    and two combinations of ``u1 v1ᵀ``, ``u2 v2ᵀ`` (a 2×2 eigenproblem). Clamping those
    eigenvalues at zero gives the projected Hessian without a numerical eigendecomposition.
    """
    m = M.reshape(-1, 4)
    J = m[:, 0] * m[:, 3] - m[:, 1] * m[:, 2]
    q = (m * m).sum(axis=1)
    g = np.stack([m[:, 3], -m[:, 2], -m[:, 1], m[:, 0]], axis=1)  # ∂J/∂vec(M)
    Ji = 1.0 / J
    Jp = ws * J**-p
    grad = 2.0 * Jp[:, None] * m + (-p * q * Jp * Ji + wa * (1.0 - Ji * Ji))[:, None] * g
    U, s1, s2, V = svd2(m)
    pq = p * q * Ji
    flip = Jp * (2.0 + pq) + wa * (Ji * Ji - 1.0)
    twist = Jp * (2.0 - pq) + wa * (1.0 - Ji * Ji)
    e11 = Jp * (p * (p + 1.0) * q / (s1 * s1) + 2.0 * (1.0 - 2.0 * p)) + 2.0 * wa * Ji / (s1 * s1)
    e22 = Jp * (p * (p + 1.0) * q / (s2 * s2) + 2.0 * (1.0 - 2.0 * p)) + 2.0 * wa * Ji / (s2 * s2)
    e12 = Jp * (p - 2.0) * pq + wa * (1.0 + Ji * Ji)
    mid, half = 0.5 * (e11 + e22), np.sqrt((0.5 * (e11 - e22)) ** 2 + e12 * e12)
    ang = 0.5 * np.arctan2(2.0 * e12, e11 - e22)
    c, s = np.cos(ang)[:, None], np.sin(ang)[:, None]

    def vec(a, b):  # vec(a bᵀ) for column vectors a, b (n, 2)
        return (a[:, :, None] * b[:, None, :]).reshape(-1, 4)

    u1, u2, v1, v2 = U[:, :, 0], U[:, :, 1], V[:, :, 0], V[:, :, 1]
    d1, d2 = vec(u1, v1), vec(u2, v2)
    a21, a12 = vec(u2, v1), vec(u1, v2)
    modes = np.stack([c * d1 + s * d2, c * d2 - s * d1, (a21 - a12) * np.sqrt(0.5), (a21 + a12) * np.sqrt(0.5)], axis=1)
    lam = np.maximum(np.stack([mid + half, mid - half, twist, flip], axis=1), 0.0)
    H = (modes.transpose(0, 2, 1) * lam[:, None, :]) @ modes
    return grad, H


def vertex_frames(S: NDArray[np.float64]) -> NDArray[np.float64]:
    """Orthonormal tangent bases (n_vertices, 3, 2) of the unit sphere at ``S``."""
    ax = np.zeros_like(S)
    k = np.argmin(np.abs(S), axis=1)
    ax[np.arange(len(S)), k] = 1.0
    t1 = np.cross(S, ax)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(S, t1)
    return np.stack([t1, t2], axis=2)


def without_rotation(S: NDArray[np.float64], step: NDArray[np.float64]) -> NDArray[np.float64]:
    """``step`` (n, 3) tangent vectors minus its best-fitting rigid rotation ``ω × s``.

    The energy is invariant under rotations, so their Hessian block is (near) singular; the
    approximate gradient's tiny rotational part would otherwise become a large spin of the
    whole sphere in the Newton step, which the retraction turns into a poor step.
    """
    A = len(S) * np.eye(3) - S.T @ S
    omega = np.linalg.solve(A, np.cross(S, step).sum(axis=0))
    return step - np.cross(omega, S)


class HessianPattern:
    """The fixed sparsity pattern of the 2n×2n Hessian: every face's 36 entries and their slots."""

    def __init__(self, F: NDArray[np.int64], n: int):
        self.dof = (2 * F[:, :, None] + np.arange(2)).reshape(-1, 6)  # (n_faces, 6): corner-major, then x / y
        # the vertex pattern (9 pairs per face) first; every vertex pair is a 2×2 block of the
        # 2n×2n matrix, so its CSC layout and the slots follow without sorting 36 keys per face
        row = np.repeat(F, 3, axis=1)  # (n_faces, 9): pair (a, b) -> row corner a, column corner b
        col = np.tile(F, (1, 3))
        ukey, vslot = np.unique((col * n + row).ravel(), return_inverse=True)
        vslot = vslot.reshape(-1, 3, 3)
        vcol, vrow = ukey // n, ukey % n
        count = np.bincount(vcol, minlength=n)
        vptr = np.concatenate([[0], np.cumsum(count)])
        N = 2 * n
        # column 2j + β holds rows 2i, 2i + 1 of every neighbour i of j, in the vertex order
        self.indptr = np.empty(N + 1, np.int64)
        self.indptr[0:N:2], self.indptr[1:N:2] = 4 * vptr[:-1], 4 * vptr[:-1] + 2 * count
        self.indptr[N] = 4 * vptr[-1]
        self.nnz = int(self.indptr[N])
        pos = np.arange(len(ukey)) - vptr[vcol]  # place of each vertex pair within its column
        self.indices = np.empty(self.nnz, np.int64)
        for beta in range(2):
            start = 4 * vptr[vcol] + beta * 2 * count[vcol] + 2 * pos
            self.indices[start], self.indices[start + 1] = 2 * vrow, 2 * vrow + 1
        j = F[:, None, :]  # column vertex of pair (a, b)
        a_pos = vslot - vptr[j]
        slot = np.empty((len(F), 3, 2, 3, 2), np.int64)  # (face, a, α, b, β)
        for alpha in range(2):
            for beta in range(2):
                slot[:, :, alpha, :, beta] = 4 * vptr[j] + beta * 2 * count[j] + 2 * a_pos + alpha
        self.slot = slot.ravel()
        self.indices, self.indptr = self.indices.astype(np.int32), self.indptr.astype(np.int32)
        self.N = N
        self.diag = np.flatnonzero(self.indices == np.repeat(np.arange(N), np.diff(self.indptr)))

    def assemble(self, Hf: NDArray[np.float64]) -> NDArray[np.float64]:
        """The matrix entries (CSC order) of the per-face blocks ``Hf`` (n_faces, 6, 6)."""
        return np.bincount(self.slot, Hf.ravel(), minlength=self.nnz)

    def matrix(self, data: NDArray[np.float64], shift: float) -> sp.csc_matrix:
        """The assembled matrix plus ``shift`` on its diagonal (``data`` is not modified)."""
        data = data.copy()
        data[self.diag] += shift
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.N, self.N))


def newton_direction(
    factor: SymmetricFactor, pattern: HessianPattern, H: NDArray[np.float64], g: NDArray[np.float64], shift: float
) -> NDArray[np.float64] | None:
    """Newton direction ``-(H + shift I)⁻¹ g`` (``H``: assembled entries); None if not positive definite."""
    if not factor.factor(pattern.matrix(H, shift)):
        return None
    d = -factor.solve(g)
    return d if np.isfinite(d).all() else None


def compiled_kernels():
    """:mod:`toolkit.newton_kernels`, or None where it cannot load (the numpy path runs instead):
    numba missing (ImportError), or no writable place for its compiled cache (numba raises
    RuntimeError when the kernels are declared)."""
    try:
        return importlib.import_module("toolkit.newton_kernels")
    except (ImportError, RuntimeError, OSError):
        return None


class RelaxWorkspace:
    """What :func:`sphere_relax` can reuse across calls on one triangulation: the Newton matrix's
    sparsity pattern and its fill-reducing order and symbolic factorization.

    Parameters
    ----------
    faces : (n_faces, 3) int64
    n_vertices : int
    """

    def __init__(self, faces: NDArray[np.int64], n_vertices: int):
        self.faces = np.array(faces, np.int64, copy=True)
        self.n = int(n_vertices)
        self.pattern = HessianPattern(self.faces, self.n)
        self.factor: SymmetricFactor | None = None

    def check(self, F: NDArray[np.int64], n: int) -> None:
        if n != self.n or F.shape != self.faces.shape or not np.array_equal(F, self.faces):
            raise ParamError("sphere_relax: `workspace` was made for another triangulation")


def flip_free_search(S, step, alpha: float, F, test, fixed=None, halvings: int = 30):
    """Backtracking along the path ``S + α step`` retracted to the sphere, from ``alpha`` halving.

    Returns ``(X, α, result)`` for the first α whose map keeps every face positive
    (:func:`toolkit.triangles.sphere_dets`) and for which ``test(X, α)`` returns a result (not
    None), or None. ``fixed`` vertices keep their place in every candidate.
    """
    for _ in range(halvings):
        X = S + alpha * step
        X /= np.linalg.norm(X, axis=1, keepdims=True)
        if fixed is not None:
            X[fixed] = S[fixed]
        if (sphere_dets(X, F) > 0).all():
            result = test(X, alpha)
            if result is not None:
                return X, alpha, result
        alpha *= 0.5
    return None


class ProjectedNewton:
    """Flip-free projected Newton on one mesh; the energy's face weights are given per call."""

    def __init__(
        self, F: NDArray[np.int64], n: int, Dinv: NDArray[np.float64], p: float, max_step: float, workspace: RelaxWorkspace
    ):
        self.F, self.n, self.Dinv, self.p, self.max_step = F, n, Dinv, p, max_step
        self.workspace = workspace
        self.pattern = workspace.pattern
        self.kernels = compiled_kernels() if len(F) >= COMPILED_MIN_FACES else None

    @functools.cached_property
    def C(self) -> NDArray[np.float64]:
        """Corner coefficients (n_faces, 3, 2): ``M = P D⁻¹ = Σ_k u_k C_kᵀ`` over the projected corners u_k."""
        return np.ascontiguousarray(corner_coefficients(self.Dinv))

    @functools.cached_property
    def B(self) -> NDArray[np.float64]:
        """``∂vec(M)/∂u`` (n_faces, 4, 6) over (u0x, u0y, u1x, u1y, u2x, u2y), for the numpy path."""
        B = np.zeros((len(self.F), 4, 6))
        for i in range(2):
            for k in range(3):
                B[:, 2 * i : 2 * i + 2, 2 * k + i] = self.C[:, k]
        return B

    @functools.cached_property
    def Fc(self) -> NDArray[np.int64]:
        """The faces C-ordered, for the compiled kernels (one compiled specialisation)."""
        return np.ascontiguousarray(self.F, np.int64)

    def total(self, S, Ws, Wa) -> float:
        if self.kernels is not None:
            q, J = self.kernels.face_q_j(S, self.Fc, self.C)
            return float(energy_terms(q, J, Ws, Wa, self.p).sum())
        _, P = face_frames(S, self.F)
        return float(face_energy(P @ self.Dinv, Ws, Wa, self.p).sum())

    def system(self, S, T, Ws, Wa):
        """Gradient (2n,), the Newton matrix's entries (CSC order of the pattern) and its mean
        diagonal at the map ``S`` with tangent bases ``T``."""
        F, n, pattern = self.F, self.n, self.pattern
        if self.kernels is not None:
            g, H = np.zeros(2 * n), np.zeros(pattern.nnz)
            trace = self.kernels.newton_system(S, self.Fc, T, self.C, Ws, Wa, float(self.p), pattern.slot, g, H)
            return g, H, trace / (2 * n)
        Ef, P = face_frames(S, F)
        # chain u_k = E_f s_k, s_k = s + T_k δ_k: ∂u_k/∂δ_k = E_f T_k (2×2)
        B = self.B
        Bt = np.empty_like(B)
        for k in range(3):
            Bt[:, :, 2 * k : 2 * k + 2] = B[:, :, 2 * k : 2 * k + 2] @ (Ef @ np.take(T, F[:, k], axis=0))
        gM, HM = grad_hess(P @ self.Dinv, Ws, Wa, self.p)
        gf = (gM[:, None, :] @ Bt)[:, 0]
        Hf = Bt.transpose(0, 2, 1) @ (HM @ Bt)
        g = np.bincount(pattern.dof.ravel(), gf.ravel(), minlength=2 * n)
        return g, pattern.assemble(Hf), float(np.trace(Hf, axis1=1, axis2=2).sum() / (2 * n))

    def pinned(self, g, H, base: float, fixed: NDArray[np.bool_]):
        """The system with the tangent coordinates of the ``fixed`` vertices held: their gradient
        zero, their rows and columns of the matrix an identity (scaled by ``base``), so the
        Newton direction there is zero and elsewhere that of the free vertices alone."""
        pattern = self.pattern
        dof = np.repeat(fixed, 2)
        cols = np.repeat(np.arange(pattern.N), np.diff(pattern.indptr))
        held = dof[pattern.indices] | dof[cols]
        H = np.where(held, 0.0, H)
        H[pattern.diag[dof]] = base
        return np.where(dof, 0.0, g), H

    def minimise(self, S, Ws, Wa, iterations: int, tol: float, deadline: float | None, fixed: NDArray[np.bool_] | None = None):
        """Newton iterations from ``S``; returns the new map and the round's report.

        ``fixed`` (n,) bool marks vertices that do not move; with any, the rotation is no gauge
        freedom and is kept in the step."""
        F, n, pattern, pw, max_step = self.F, self.n, self.pattern, self.p, self.max_step
        if fixed is not None and not fixed.any():
            fixed = None
        Ws, Wa = np.ascontiguousarray(Ws, np.float64), np.ascontiguousarray(Wa, np.float64)

        def total(X):
            return self.total(X, Ws, Wa)

        E0 = E = total(S)
        # decreases are measured against the excess over the energy's lower bound (an isometry
        # up to scale: MIPS >= 2, J + 1/J >= 2; the stretch term has none), not the total,
        # which a large area weight would make almost constant
        floor = 2.0 * float(Wa.sum()) + (2.0 * float(Ws.sum()) if pw == 1.0 else 0.0)
        notes: list[str] = []
        done, converged = 0, False
        lam = DAMPING_MIN
        small = 0
        history: list[tuple[float, float, float]] = []
        for _ in range(int(iterations)):
            if deadline is not None and time.perf_counter() > deadline:
                notes.append(f"stopped by the time budget after {done} iterations")
                break
            T = vertex_frames(S)
            g, H, base = self.system(S, T, Ws, Wa)  # once per iteration: the damping retries only shift its diagonal
            if fixed is not None:
                g, H = self.pinned(g, H, base, fixed)
            ws = self.workspace
            if ws.factor is None:
                ws.factor = SymmetricFactor(pattern.matrix(H, 0.0), block=2)  # 2 tangent coordinates per vertex
            accepted = False
            # Levenberg-Marquardt style fallback: if the Newton step finds no decrease (the
            # frozen face frames make the gradient approximate near very skewed faces), retry
            # with a larger diagonal shift, which tends to a scaled gradient step
            while True:
                d = newton_direction(ws.factor, pattern, H, g, lam * base)
                if d is None:
                    break
                step = np.einsum("nij,nj->ni", T, d.reshape(n, 2))
                step = without_rotation(S, step) if fixed is None else step
                d = np.einsum("nji,nj->ni", T, step).ravel()
                slope = float(g @ d)
                if not slope < 0:
                    if lam >= DAMPING_MAX:
                        break
                    lam = min(DAMPING_MAX, 100.0 * lam)
                    continue
                big = float(np.sqrt((step * step).sum(axis=1)).max())

                def armijo(X, a, slope=slope, E=E):
                    E1 = total(X)
                    return E1 if E1 <= E + 1e-4 * a * slope else None

                found = flip_free_search(S, step, min(1.0, max_step / big) if big > 0 else 1.0, F, armijo)
                if found is not None:
                    X, alpha, E1 = found
                    accepted = True
                if accepted or lam >= DAMPING_MAX:
                    break
                lam = min(DAMPING_MAX, 100.0 * lam)
            if not accepted:
                notes.append(f"line search found no decrease after {done} iterations; stopped")
                break
            S, Eprev, E = X, E, E1
            done += 1
            history.append((E, alpha, lam))
            lam = max(DAMPING_MIN, 0.1 * lam) if alpha >= 0.5 else min(DAMPING_MAX, 10.0 * lam) if alpha < STEP_SMALL else lam
            # a barrier-limited stretch (steps cut short while squeezed faces open) looks like
            # convergence: count only small decreases of uncut steps, PATIENCE of them in a row
            small = small + 1 if Eprev - E <= tol * (Eprev - floor) + FLOOR_TOL * floor and alpha >= 0.5 else 0
            if small >= PATIENCE:
                converged = True
                break
        return S, {
            "energy_before": E0,
            "energy_after": E,
            "energy_floor": floor,
            "iterations_done": done,
            "converged": converged,
            "history": history,
            "notes": notes,
        }
