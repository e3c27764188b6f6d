"""Discrete operators of a triangle mesh: mean value weights, their tensor form, the cotangent Laplacian.

Mean value weights (Floater 2003), the tensor-extended weights of the quasi-harmonic
refinement (``C = B⁻¹A`` per triangle) and the cotangent Laplacian (Pinkall & Polthier
1993), assembled as sparse matrices from ``points`` (n_vertices, 2 or 3) float64 and
``faces`` (n_faces, 3) int64, together with their per-corner ingredients.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = [
    "TAN_HALF_FLOOR",
    "TAN_HALF_CEIL",
    "tan_half_angles",
    "edge_lengths",
    "mean_value_pairs",
    "mean_value_pair_weights",
    "mean_value_matrix",
    "tensor_mean_value_matrix",
    "quasi_harmonic_tensors",
    "cotan_laplacian",
]


# tan(α/2) is clamped to this range: a corner near 0 contributes a tiny positive weight,
# a corner near π (a sliver) a large finite one; both keep every weight > 0.
TAN_HALF_FLOOR = 1e-3
TAN_HALF_CEIL = 1e3


def _edges(points: NDArray[np.float64], faces: NDArray[np.int64]):
    """Every face's edge vectors (edge k: corner k -> k+1) and their lengths."""
    p = np.take(points, faces, axis=0)
    e = [p[:, 1] - p[:, 0], p[:, 2] - p[:, 1], p[:, 0] - p[:, 2]]
    return e, [np.sqrt(np.einsum("ij,ij->i", v, v)) for v in e]


def _tan_half(e: list, norm: list) -> NDArray[np.float64]:
    """``tan(α/2)`` per corner from :func:`_edges`, clamped (see :func:`tan_half_angles`)."""
    # |a x b| is twice the triangle's area at every corner: one cross product per face
    if e[0].shape[1] == 2:
        cr = np.abs(e[0][:, 0] * e[1][:, 1] - e[0][:, 1] * e[1][:, 0])
    else:
        c = np.cross(e[0], e[1])
        cr = np.sqrt(np.einsum("ij,ij->i", c, c))
    out = np.empty((len(cr), 3), np.float64)
    for k in range(3):
        # corner k: a = e_k, b = -e_{k+2}
        den = norm[k] * norm[(k + 2) % 3] - np.einsum("ij,ij->i", e[k], e[(k + 2) % 3])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(den > 0, cr / np.where(den > 0, den, 1.0), TAN_HALF_CEIL)
        out[:, k] = np.clip(np.nan_to_num(t, nan=TAN_HALF_FLOOR), TAN_HALF_FLOOR, TAN_HALF_CEIL)
    return out


def _floored_lengths(norm: list) -> NDArray[np.float64]:
    """Edge lengths of :func:`_edges` as (n_faces, 3), floored at ``1e-12`` of the longest."""
    L = np.stack(norm, axis=1)
    scale = max(float(L.max()) if L.size else 1.0, 1e-300)
    return np.maximum(L, 1e-12 * scale)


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
    return _tan_half(*_edges(points, faces))


def edge_lengths(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """Length of every face's three edges, floored at a tiny positive value (``1e-12`` of the longest).

    Parameters
    ----------
    points : (n_vertices, 2 or 3) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (n_faces, 3) float64
        Column k is the edge from corner k to corner k+1, in units of ``points``.
    """
    return _floored_lengths(_edges(points, faces)[1])


def mean_value_pairs(faces: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Row and column of every (corner, edge) term of the mean value weights.

    Corner k of a face contributes to ``W[i, j]`` and ``W[i, m]``, with ``i, j, m`` its
    corners k, k+1, k+2; the terms are ordered corner 0, 1, 2, each over all faces, the
    order of :func:`mean_value_pair_weights`.

    Parameters
    ----------
    faces : (n_faces, 3) int64

    Returns
    -------
    rows, cols : (6 n_faces,) int64
    """
    rows, cols = [], []
    for k in range(3):
        i, j, m = faces[:, k], faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        rows += [i, i]
        cols += [j, m]
    return np.concatenate(rows), np.concatenate(cols)


def _pair_weights(th: NDArray[np.float64], L: NDArray[np.float64]) -> NDArray[np.float64]:
    """``tan(α/2) / |ij|`` per (corner, edge) term from per-corner ``th`` and per-edge ``L``.

    Corner k of a face: edge (k, k+1) has length ``L[:, k]``, edge (k, k+2) ``L[:, k+2]``.
    """
    return np.concatenate([v for k in range(3) for v in (th[:, k] / L[:, k], th[:, k] / L[:, (k + 2) % 3])])


def mean_value_pair_weights(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    """The unscaled mean value terms ``tan(α/2) / |X_j - X_i|`` in the order of :func:`mean_value_pairs`.

    Parameters
    ----------
    points : (n_vertices, 2 or 3) float64
    faces : (n_faces, 3) int64

    Returns
    -------
    (6 n_faces,) float64
        All > 0 (see :func:`tan_half_angles`), in inverse units of ``points``.
    """
    e, norm = _edges(points, faces)  # shared by the angles and the lengths
    return _pair_weights(_tan_half(e, norm), _floored_lengths(norm))


def _assemble_weights(faces: NDArray[np.int64], th: NDArray[np.float64], L: NDArray[np.float64], n: int) -> sp.csr_matrix:
    """Sparse ``W[i, j] += tan(α/2) / |ij|`` from per-corner ``th`` and per-edge lengths ``L``."""
    return sp.csr_matrix((_pair_weights(th, L), mean_value_pairs(faces)), shape=(n, n))


def mean_value_matrix(
    points: NDArray[np.float64],
    faces: NDArray[np.int64],
    face_scale: NDArray[np.float64] | None = None,
    n_vertices: int | None = None,
) -> sp.csr_matrix:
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


def tensor_mean_value_matrix(
    uv: NDArray[np.float64], vertices: NDArray[np.float64], faces: NDArray[np.int64], tensors: NDArray[np.float64]
) -> sp.csr_matrix:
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


def quasi_harmonic_tensors(
    uv: NDArray[np.float64],
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    tau: NDArray[np.float64],
    exponent: float = 0.5,
) -> NDArray[np.float64]:
    """Per-triangle ``C = B⁻¹A``: ``A = (JᵀJ)^½`` (J: disk → 3D), ``B = τ^exponent · I``.

    Parameters
    ----------
    uv : (n_vertices, 2) float64
        Disk positions.
    vertices : (n_vertices, 3) float64
        Surface positions.
    faces : (n_faces, 3) int64
    tau : (n_faces,) float64
        Positive per-triangle area factor ``τ_T``.
    exponent : float, optional
        Default 0.5 (the paper's ``B = √τ I``).

    Returns
    -------
    (n_faces, 2, 2) float64
    """
    q = np.take(uv, faces, axis=0)
    p = np.take(vertices, faces, axis=0)
    D = np.stack([q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]], axis=2)  # (m, 2, 2) columns = disk edges
    E = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # (m, 3, 2)
    J = E @ np.linalg.inv(D)  # (m, 3, 2)
    G = np.einsum("fki,fkj->fij", J, J)  # JᵀJ, symmetric positive definite
    w, U = np.linalg.eigh(G)
    A = np.einsum("fij,fj,fkj->fik", U, np.sqrt(np.maximum(w, 0.0)), U)
    return A / (tau**exponent)[:, None, None]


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
