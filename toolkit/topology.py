"""Mesh topology from face arrays: half-edges and their twins, adjacency, incidence, rings, loops.

Connectivity only (no positions), vectorised over ``faces`` (n_faces, 3) int64. Half-edge
``3f + k`` runs from corner k to corner k+1 of face f, as in :attr:`toolkit.mesh.Mesh.half_edges`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

__all__ = [
    "half_edges",
    "half_edge_twins",
    "vertex_adjacency",
    "ring_distance",
    "vertex_corner_csr",
    "order_loop",
    "boundary_edge_mask",
    "independent_sets",
]


def half_edges(faces: NDArray[np.int64]) -> NDArray[np.int64]:
    """Directed edges of the faces: row ``3f + k`` runs from corner k to corner k+1 of face f.

    Parameters
    ----------
    faces : (n_faces, 3) int64

    Returns
    -------
    (3 n_faces, 2) int64
    """
    return np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)


def half_edge_twins(faces: NDArray[np.int64]) -> NDArray[np.int64]:
    """The opposite half-edge of every half-edge ``3f + k`` (corner k → k+1 of face f).

    Parameters
    ----------
    faces : (n_faces, 3) int64

    Returns
    -------
    (3 n_faces,) int64
        Index of a half-edge running the other way, -1 on a boundary.
    """
    m = len(faces)
    if m == 0:
        return np.empty(0, np.int64)
    a = faces.ravel()
    b = np.roll(faces, -1, axis=1).ravel()
    n = int(faces.max()) + 1
    # every directed edge once (an oriented manifold): a sparse matrix holding half-edge + 1
    # at (tail, head) answers all lookups (head, tail) without a global sort
    H = sp.csr_matrix((np.arange(1, 3 * m + 1, dtype=np.float64), (a, b)), shape=(n, n))
    if H.nnz == 3 * m:
        return np.asarray(H[b, a]).ravel().astype(np.int64) - 1
    # a directed edge used twice: the first half-edge of each key, by sorting
    key = a * n + b
    rkey = b * n + a
    order = np.argsort(key, kind="stable")
    pos = np.searchsorted(key[order], rkey)
    pos = np.minimum(pos, len(key) - 1)
    cand = order[pos]
    return np.where(key[cand] == rkey, cand, -1)


def vertex_adjacency(faces: NDArray[np.int64], n_vertices: int) -> sp.csr_matrix:
    """Symmetric 0/1 vertex adjacency through the edges of ``faces``.

    Parameters
    ----------
    faces : (n_faces, 3) int64
    n_vertices : int

    Returns
    -------
    (n_vertices, n_vertices) scipy.sparse.csr_matrix, int8
    """
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    A = sp.csr_matrix((np.ones(len(i), np.int8), (i, j)), shape=(n_vertices, n_vertices))
    A = ((A + A.T) > 0).astype(np.int8)
    return A.tocsr()


def ring_distance(adjacency: sp.csr_matrix, seeds: NDArray[np.bool_], k: int) -> NDArray[np.int64]:
    """Edge-ring distance from a seed set, counted up to ``k`` rings.

    Parameters
    ----------
    adjacency : (n_vertices, n_vertices) csr_matrix
        :func:`vertex_adjacency`.
    seeds : (n_vertices,) bool
    k : int

    Returns
    -------
    (n_vertices,) int64
        0 on the seeds, r for vertices r rings away, ``k + 1`` beyond ``k`` rings.
    """
    dist = np.full(adjacency.shape[0], k + 1, np.int64)
    cur = seeds.copy()
    dist[cur] = 0
    for r in range(1, k + 1):
        grown = (adjacency @ cur.astype(np.int8)) > 0
        new = grown & (dist > k)
        dist[new] = r
        cur = cur | new
    return dist


def vertex_corner_csr(faces: NDArray[np.int64], n_vertices: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Vertex → corner incidence in CSR form (corner ``3f + k``: corner k of face f).

    Parameters
    ----------
    faces : (n_faces, 3) int64
    n_vertices : int

    Returns
    -------
    indptr : (n_vertices + 1,) int64
    corners : (3 n_faces,) int64
        The corners at vertex v are ``corners[indptr[v]:indptr[v + 1]]``, in increasing order;
        their faces are ``corners // 3``, their positions in the face ``corners % 3``.
    """
    v = faces.ravel()
    order = np.argsort(v, kind="stable")
    indptr = np.zeros(n_vertices + 1, np.int64)
    np.cumsum(np.bincount(v, minlength=n_vertices), out=indptr[1:])
    return indptr, order


def order_loop(
    faces: NDArray[np.int64], face_side: NDArray[np.int8], twins: NDArray[np.int64] | None = None
) -> list[NDArray[np.int64]]:
    """Boundary loops of the face set ``face_side == 0``, oriented with that set on the left.

    Parameters
    ----------
    faces : (n_faces, 3) int64
    face_side : (n_faces,) int8
        0 for the faces of the set.
    twins : (3 n_faces,) int64, optional
        :func:`half_edge_twins` of ``faces``, when already computed.

    Returns
    -------
    list of (L,) int64
        The vertex ids of each loop in order; a vertex can appear in several loops or twice
        in one loop only if the boundary is not simple (callers check).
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
    """Half-edges whose face and whose twin's face lie on different sides.

    Parameters
    ----------
    faces : (n_faces, 3) int64
    face_side : (n_faces,) int8

    Returns
    -------
    (3 n_faces,) bool
    """
    twins = half_edge_twins(faces)
    side = np.repeat(face_side, 3)
    return side != side[np.maximum(twins, 0)]


def independent_sets(adjacency: sp.csr_matrix, candidates: NDArray[np.bool_], seed: int = 0) -> list[NDArray[np.int64]]:
    """Partition ``candidates`` into sets with no two vertices adjacent (Luby-style, deterministic).

    Moving one set at a time is an exact Gauss-Seidel step: no face holds two movers.

    Parameters
    ----------
    adjacency : (n_vertices, n_vertices) csr_matrix
        :func:`vertex_adjacency`.
    candidates : (n_vertices,) bool
    seed : int, optional
        Seed of the random priorities. Default 0.

    Returns
    -------
    list of (k,) int64
        The vertex ids of each set; every candidate is in exactly one.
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
