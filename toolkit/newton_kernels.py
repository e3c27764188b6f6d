"""Compiled per-face kernels of the projected-Newton relaxation (:mod:`toolkit.newton`).

The Newton iteration's per-face work (tangent frames, the 2×2 Jacobian, its closed-form
clamped eigensystem, the chain to per-vertex tangent coordinates and the scatter into the
sparse matrix) is a few hundred flops on a handful of numbers per face: as stacked numpy
operations it costs an array pass (and a temporary) per flop group; compiled, one pass over
the faces. The arithmetic is the same, formula for formula, as the numpy reference in
:mod:`toolkit.newton` (``face_frames``, ``grad_hess``), and the tests hold the two
to each other.

The kernels use numpy's floating-point semantics (a division by zero gives inf or NaN, as in
the reference, instead of raising).

Importing this module imports numba and loads (or, the first time on a machine, compiles
and caches) the kernels: callers import it lazily, where it pays off.
"""

from __future__ import annotations

from math import atan2, cos, hypot, sin, sqrt

import numba
import numpy as np

__all__ = ["newton_system", "face_q_j"]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _frame(S, ia, ib, ic, x, y):
    """Orthonormal tangent rows ``x, y`` at the centroid direction of face (ia, ib, ic) and its
    projected edge matrix ``P = [u1 - u0, u2 - u0]`` as (p00, p01, p10, p11)."""
    m0 = S[ia, 0] + S[ib, 0] + S[ic, 0]
    m1 = S[ia, 1] + S[ib, 1] + S[ic, 1]
    m2 = S[ia, 2] + S[ib, 2] + S[ic, 2]
    nm = sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    m0, m1, m2 = m0 / nm, m1 / nm, m2 / nm
    e1x, e1y, e1z = S[ib, 0] - S[ia, 0], S[ib, 1] - S[ia, 1], S[ib, 2] - S[ia, 2]
    e2x, e2y, e2z = S[ic, 0] - S[ia, 0], S[ic, 1] - S[ia, 1], S[ic, 2] - S[ia, 2]
    dm = e1x * m0 + e1y * m1 + e1z * m2
    x0, x1, x2 = e1x - dm * m0, e1y - dm * m1, e1z - dm * m2
    nx = max(sqrt(x0 * x0 + x1 * x1 + x2 * x2), 1e-300)
    x[0], x[1], x[2] = x0 / nx, x1 / nx, x2 / nx
    y[0] = m1 * x[2] - m2 * x[1]
    y[1] = m2 * x[0] - m0 * x[2]
    y[2] = m0 * x[1] - m1 * x[0]
    p00 = x[0] * e1x + x[1] * e1y + x[2] * e1z
    p10 = y[0] * e1x + y[1] * e1y + y[2] * e1z
    p01 = x[0] * e2x + x[1] * e2y + x[2] * e2z
    p11 = y[0] * e2x + y[1] * e2y + y[2] * e2z
    return p00, p01, p10, p11


@numba.njit(cache=True, error_model="numpy", inline="always")
def _jacobian(S, F, C, f, x, y):
    """Face f's 2×2 Jacobian ``M = P D⁻¹`` as (m00, m01, m10, m11), with its tangent rows in ``x, y``."""
    p00, p01, p10, p11 = _frame(S, F[f, 0], F[f, 1], F[f, 2], x, y)
    return (
        p00 * C[f, 1, 0] + p01 * C[f, 2, 0],
        p00 * C[f, 1, 1] + p01 * C[f, 2, 1],
        p10 * C[f, 1, 0] + p11 * C[f, 2, 0],
        p10 * C[f, 1, 1] + p11 * C[f, 2, 1],
    )


@numba.njit(cache=True, error_model="numpy", inline="always")
def _eigensystem(m00, m01, m10, m11, ws, wa, p, grad, modes, lam):
    """Gradient (4,), Hessian eigenvectors (4, 4 rows) and clamped eigenvalues (4,) in ``vec(M)`` of
    ``ws |M|² J^-p + wa (J + 1/J)``: ``toolkit.newton.grad_hess``, one face."""
    J = m00 * m11 - m01 * m10
    q = m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11
    Ji = 1.0 / J
    Jp = ws * J**-p
    cg = -p * q * Jp * Ji + wa * (1.0 - Ji * Ji)
    grad[0] = 2.0 * Jp * m00 + cg * m11
    grad[1] = 2.0 * Jp * m01 - cg * m10
    grad[2] = 2.0 * Jp * m10 - cg * m01
    grad[3] = 2.0 * Jp * m11 + cg * m00
    e, f = 0.5 * (m00 + m11), 0.5 * (m00 - m11)
    g, h = 0.5 * (m10 + m01), 0.5 * (m10 - m01)
    qq, rr = hypot(e, h), hypot(f, g)
    a1, a2 = atan2(g, f), atan2(h, e)
    s1, s2 = qq + rr, qq - rr
    tu, tv = 0.5 * (a2 + a1), 0.5 * (a1 - a2)
    cu, su, cv, sv = cos(tu), sin(tu), cos(tv), sin(tv)  # U, V: rotations by tu, tv
    pq = p * q * Ji
    flip = Jp * (2.0 + pq) + wa * (Ji * Ji - 1.0)
    twist = Jp * (2.0 - pq) + wa * (1.0 - Ji * Ji)
    e11 = Jp * (p * (p + 1.0) * q / (s1 * s1) + 2.0 * (1.0 - 2.0 * p)) + 2.0 * wa * Ji / (s1 * s1)
    e22 = Jp * (p * (p + 1.0) * q / (s2 * s2) + 2.0 * (1.0 - 2.0 * p)) + 2.0 * wa * Ji / (s2 * s2)
    e12 = Jp * (p - 2.0) * pq + wa * (1.0 + Ji * Ji)
    mid, half = 0.5 * (e11 + e22), sqrt((0.5 * (e11 - e22)) ** 2 + e12 * e12)
    ang = 0.5 * atan2(2.0 * e12, e11 - e22)
    c, s = cos(ang), sin(ang)
    r = sqrt(0.5)
    # vec(a bᵀ) = (ax bx, ax by, ay bx, ay by) with u1 = (cu, su), u2 = (-su, cu), v1 = (cv, sv), v2 = (-sv, cv)
    d1 = (cu * cv, cu * sv, su * cv, su * sv)
    d2 = (su * sv, -su * cv, -cu * sv, cu * cv)
    a21 = (-su * cv, -su * sv, cu * cv, cu * sv)
    a12 = (-cu * sv, cu * cv, -su * sv, su * cv)
    for k in range(4):
        modes[0, k] = c * d1[k] + s * d2[k]
        modes[1, k] = c * d2[k] - s * d1[k]
        modes[2, k] = (a21[k] - a12[k]) * r
        modes[3, k] = (a21[k] + a12[k]) * r
    lam[0] = max(mid + half, 0.0)
    lam[1] = max(mid - half, 0.0)
    lam[2] = max(twist, 0.0)
    lam[3] = max(flip, 0.0)


@numba.njit(cache=True, error_model="numpy")
def newton_system(S, F, T, C, ws, wa, p, slot, g, H):
    """Add every face's gradient and projected Hessian in per-vertex tangent coordinates to ``g``, ``H``.

    Parameters
    ----------
    S : (n_vertices, 3) float64
        The current map (unit vectors).
    F : (n_faces, 3) int64
    T : (n_vertices, 3, 2) float64
        Tangent bases: vertex v moves by ``T[v] δ_v``.
    C : (n_faces, 3, 2) float64
        Corner coefficients of the Jacobian, ``M = Σ_k u_k C[f, k]ᵀ`` (u_k: projected corners).
    ws, wa : (n_faces,) float64
        Shape and area weights.
    p : float
        Exponent of the shape term.
    slot : (n_faces * 36,) int64
        Where entry (2a + α, 2b + β) of face f's 6×6 block goes in ``H`` (``f * 36 + 6 row + col``).
    g : (2 n_vertices,) float64
        Gradient, accumulated in place.
    H : (nnz,) float64
        Matrix entries, accumulated in place.

    Returns
    -------
    float
        The trace of all face blocks (the damping's scale).
    """
    grad = np.empty(4)
    modes = np.empty((4, 4))
    lam = np.empty(4)
    Bt = np.empty((4, 6))
    W = np.empty((4, 6))
    R = np.empty((2, 2))
    x = np.empty(3)
    y = np.empty(3)
    trace = 0.0
    for f in range(F.shape[0]):
        m00, m01, m10, m11 = _jacobian(S, F, C, f, x, y)
        _eigensystem(m00, m01, m10, m11, ws[f], wa[f], p, grad, modes, lam)
        # ∂vec(M)/∂δ: corner k's projected position moves by R_k δ_k, R_k = [x; y] T[v_k]
        for k in range(3):
            v = F[f, k]
            for a in range(2):
                R[0, a] = x[0] * T[v, 0, a] + x[1] * T[v, 1, a] + x[2] * T[v, 2, a]
                R[1, a] = y[0] * T[v, 0, a] + y[1] * T[v, 1, a] + y[2] * T[v, 2, a]
            for i in range(2):
                for j in range(2):
                    for a in range(2):
                        Bt[2 * i + j, 2 * k + a] = C[f, k, j] * R[i, a]
        for col in range(6):
            acc = 0.0
            for r in range(4):
                acc += grad[r] * Bt[r, col]
            g[2 * F[f, col // 2] + col % 2] += acc
            for mo in range(4):
                acc = 0.0
                for r in range(4):
                    acc += modes[mo, r] * Bt[r, col]
                W[mo, col] = acc * sqrt(lam[mo])
        base = f * 36
        for r in range(6):
            for s in range(r, 6):
                acc = W[0, r] * W[0, s] + W[1, r] * W[1, s] + W[2, r] * W[2, s] + W[3, r] * W[3, s]
                H[slot[base + 6 * r + s]] += acc
                if s != r:
                    H[slot[base + 6 * s + r]] += acc
                else:
                    trace += acc
    return trace


@numba.njit(cache=True, error_model="numpy")
def face_q_j(S, F, C):
    """``|M|²`` and ``det M`` (n_faces,) of every face's Jacobian at the map ``S`` (see :func:`newton_system`)."""
    nf = F.shape[0]
    q = np.empty(nf)
    J = np.empty(nf)
    x = np.empty(3)
    y = np.empty(3)
    for f in range(nf):
        m00, m01, m10, m11 = _jacobian(S, F, C, f, x, y)
        q[f] = m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11
        J[f] = m00 * m11 - m01 * m10
    return q, J
