"""A progressive mesh of a closed triangle mesh: levels of independent half-edge collapses, recorded.

Each level collapses a set of half-edges ``u → v`` at once (``u`` removed, its faces handed
to ``v``, the two faces of the edge deleted). A set is valid all at once when no removed
vertex ``u'`` of another collapse lies in the one-rings of ``u`` or ``v``: then no collapse
changes the neighbourhoods the others' link conditions were checked on, and none creates
an edge or face another creates. Each collapse passes the link condition (``u`` and ``v``
share exactly the two neighbours of their edge), keeps every degree at 3 or more, and
does not turn a face's normal in 3D by more than ``MAX_TURN``; so every level of a closed
genus-0 manifold is one. Vertex ids are the fine mesh's throughout, so a coarse vertex is
the fine vertex of the same id; the record of a level undoes it exactly
(:meth:`Level.undo`), and the coarse-to-fine relaxation (:func:`filters.sphere_relax.multilevel_relax`)
re-inserts the removed vertices in that order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from toolkit.mover import KernelMover, ring_average
from toolkit.topology import half_edge_twins, vertex_adjacency, vertex_corner_csr
from toolkit.triangles import det3, unit

__all__ = ["Level", "Hierarchy", "build_hierarchy", "compact", "insert_vertices"]

# a collapse may turn no face's normal by more than this angle (cosine bound below)
MAX_TURN_COS = 0.5
# halvings of the step off the target vertex tried when a removed vertex is put back
INSERT_HALVINGS = 60
# a level removing fewer than this share of the vertices ends the hierarchy
MIN_LEVEL_SHARE = 0.01


@dataclass(frozen=True)
class Level:
    """One level's collapses: from ``fine_faces`` (global vertex ids) to the next coarser faces.

    ``removed[i] → target[i]`` are the collapsed half-edges; ``deleted`` the fine face rows
    that vanished (their rows in ``deleted_faces``); ``changed`` the flat corner indices
    ``3 f + k`` of fine faces whose corner was a removed vertex (now its target), with that
    vertex in ``changed_vertex``.
    """

    n_fine_faces: int
    removed: NDArray[np.int64]
    target: NDArray[np.int64]
    deleted: NDArray[np.int64]
    deleted_faces: NDArray[np.int64]
    changed: NDArray[np.int64]
    changed_vertex: NDArray[np.int64]

    def undo(self, coarse_faces: NDArray[np.int64]) -> NDArray[np.int64]:
        """The finer faces (global ids, fine face order) from this level's coarse faces."""
        keep = np.ones(self.n_fine_faces, bool)
        keep[self.deleted] = False
        fine = np.empty((self.n_fine_faces, 3), np.int64)
        fine[keep] = coarse_faces
        fine[self.deleted] = self.deleted_faces
        flat = fine.reshape(-1)
        flat[self.changed] = self.changed_vertex
        return fine


@dataclass(frozen=True)
class Hierarchy:
    """``levels[0]`` collapses the input mesh; ``coarse_faces`` is the last level's result."""

    n_vertices: int
    levels: tuple[Level, ...]
    coarse_faces: NDArray[np.int64]

    def active(self, depth: int) -> NDArray[np.bool_]:
        """Vertices present after ``depth`` levels of collapses (0: all)."""
        alive = np.ones(self.n_vertices, bool)
        for level in self.levels[:depth]:
            alive[level.removed] = False
        return alive


def compact(faces: NDArray[np.int64], alive: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``faces`` renumbered to the alive vertices in their global order, and those vertex ids."""
    ids = np.flatnonzero(alive)
    local = np.full(len(alive), -1, np.int64)
    local[ids] = np.arange(len(ids))
    return local[faces], ids


def _choose(F: NDArray[np.int64], V: NDArray[np.float64], n: int, A: sp.csr_matrix, deg: NDArray[np.int64]):
    """Per vertex the shortest half-edge ``u → v`` that passes the link, degree and normal tests.

    Returns ``target`` (n,) (-1: no valid collapse), the half-edge index and its twin's.
    """
    tail, head = F.reshape(-1), np.roll(F, -1, axis=1).reshape(-1)
    opp = np.roll(F, -2, axis=1).reshape(-1)
    twin = half_edge_twins(F)
    opp_b = opp[twin]
    Ai = A.astype(np.int32)
    common = np.asarray((Ai @ Ai)[tail, head]).ravel()
    ok = (common == 2) & (deg[opp] >= 4) & (deg[opp_b] >= 4) & (deg[tail] + deg[head] >= 7)
    length = np.linalg.norm(V[head] - V[tail], axis=1)
    length[~ok] = np.inf
    # the shortest valid half-edge out of every vertex
    order = np.lexsort((length, tail))
    first = np.ones(len(order), bool)
    first[1:] = tail[order][1:] != tail[order][:-1]
    best = order[first]
    best = best[np.isfinite(length[best])]
    target = np.full(n, -1, np.int64)
    edge = np.full(n, -1, np.int64)
    target[tail[best]] = head[best]
    edge[tail[best]] = best
    # normal test on the faces of u that survive (those not holding v)
    indptr, corners = vertex_corner_csr(F, n)
    owner = np.repeat(np.arange(n), np.diff(indptr))
    has = target[owner] >= 0
    owner, corners = owner[has], corners[has]
    f, k = corners // 3, corners % 3
    p, q = F[f, (k + 1) % 3], F[f, (k + 2) % 3]
    v = target[owner]
    keep = (p != v) & (q != v)
    owner, p, q, v = owner[keep], p[keep], q[keep], v[keep]
    old = np.cross(V[p] - V[owner], V[q] - V[owner])
    new = np.cross(V[p] - V[v], V[q] - V[v])
    good = np.einsum("ij,ij->i", old, new) > MAX_TURN_COS * np.linalg.norm(old, axis=1) * np.linalg.norm(new, axis=1)
    bad = np.zeros(n, bool)
    bad[owner[~good]] = True
    target[bad] = -1
    return target, edge, twin


def _independent(A: sp.csr_matrix, target: NDArray[np.int64], length: NDArray[np.float64], seed: int):
    """A maximal set of collapses no two of which conflict (``u'`` in the one-ring of ``u`` or ``v``),
    shortest edges first."""
    n = len(target)
    cand = np.flatnonzero(target >= 0)
    if cand.size == 0:
        return cand
    rows = sp.csr_matrix((np.ones(len(cand)), (np.arange(len(cand)), cand)), shape=(len(cand), n))
    rows_v = sp.csr_matrix((np.ones(len(cand)), (np.arange(len(cand)), target[cand])), shape=(len(cand), n))
    reach = ((rows + rows_v) @ A)[:, cand]  # candidate i reaches candidate j: j in N(u_i) ∪ N(v_i)
    G = (reach + reach.T).tocoo()
    i, j = G.row[G.row != G.col], G.col[G.row != G.col]
    rank = np.empty(len(cand))
    jitter = np.random.default_rng(seed).random(len(cand))
    rank[np.lexsort((jitter, length[cand]))] = np.arange(len(cand), dtype=np.float64)
    live = np.ones(len(cand), bool)
    chosen = np.zeros(len(cand), bool)
    while live.any():
        p = np.where(live, rank, np.inf)
        low = np.full(len(cand), np.inf)
        e = live[i] & live[j]
        np.minimum.at(low, i[e], p[j[e]])
        pick = live & (p < low)
        chosen |= pick
        near = np.zeros(len(cand), bool)
        near[j[pick[i]]] = True
        live &= ~pick & ~near
    return cand[chosen]


def _collapse_level(F: NDArray[np.int64], V: NDArray[np.float64], n: int, seed: int) -> tuple[Level, NDArray[np.int64]] | None:
    """One level of independent half-edge collapses of ``F`` (global ids), or None if none is valid."""
    A = vertex_adjacency(F, n)
    deg = np.diff(A.indptr)
    target, edge, twin = _choose(F, V, n, A, deg)
    length = np.full(n, np.inf)
    has = target >= 0
    length[has] = np.linalg.norm(V[target[has]] - V[has], axis=1)
    u = _independent(A, target, length, seed)
    if u.size == 0:
        return None
    he, he_t = edge[u], twin[edge[u]]
    opp = np.roll(F, -2, axis=1).reshape(-1)
    a, b = opp[he], opp[he_t]
    # an opposite vertex of several collapses loses one edge per collapse: keep degrees >= 3
    loss = np.bincount(np.concatenate([a, b]), minlength=n)
    short = (deg - loss) < 3
    ok = ~(short[a] | short[b])
    u, he, he_t = u[ok], he[ok], he_t[ok]
    if u.size == 0:
        return None
    v = target[u]
    deleted = np.sort(np.concatenate([he // 3, he_t // 3]))
    gone = np.zeros(len(F), bool)
    gone[deleted] = True
    moving = np.full(n, -1, np.int64)
    moving[u] = v
    flat = F.reshape(-1)
    changed = np.flatnonzero((moving[flat] >= 0) & ~np.repeat(gone, 3))
    level = Level(
        n_fine_faces=len(F),
        removed=u,
        target=v,
        deleted=deleted,
        deleted_faces=F[deleted].copy(),
        changed=changed,
        changed_vertex=flat[changed].copy(),
    )
    coarse = F.copy()
    coarse.reshape(-1)[changed] = moving[flat[changed]]
    return level, coarse[~gone]


def build_hierarchy(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], *, coarse_faces: int = 20_000, max_levels: int = 64, seed: int = 0
) -> Hierarchy:
    """Collapse a closed manifold mesh level by level until at most ``coarse_faces`` faces remain.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
        Closed, oriented manifold (every level stays one, with the same genus).
    coarse_faces : int, optional
        Stop once the mesh has at most this many faces. Default 20,000.
    max_levels : int, optional
        Most levels. Default 64.
    seed : int, optional
        Tie-break of equal edge lengths.

    Returns
    -------
    Hierarchy
        Its levels may stop short of ``coarse_faces`` where a level would remove under
        ``MIN_LEVEL_SHARE`` of the vertices.
    """
    V = np.asarray(vertices, np.float64)
    F = np.asarray(faces, np.int64)
    n = len(V)
    levels: list[Level] = []
    alive = n
    while len(F) > coarse_faces and len(levels) < max_levels:
        out = _collapse_level(F, V, n, seed + len(levels))
        if out is None or len(out[0].removed) < MIN_LEVEL_SHARE * alive:
            break
        levels.append(out[0])
        alive -= len(out[0].removed)
        F = out[1]
    return Hierarchy(n_vertices=n, levels=tuple(levels), coarse_faces=F)


def insert_vertices(
    sphere: NDArray[np.float64], fine_faces: NDArray[np.int64], level: Level, *, sweeps: int = 3
) -> NDArray[np.int64]:
    """Put a level's removed vertices back on the sphere, each strictly inside the kernel of its one-ring.

    ``sphere`` (n_vertices, 3) holds the coarse map at the alive vertices and is updated in
    place at ``level.removed``. The coarse map triangulates each removed vertex's ring as a
    fan from its target ``v``, so ``v`` is a corner of the ring's kernel (only the two faces
    deleted by the collapse degenerate there): each vertex starts on the ray from ``v`` along
    the sum of those two faces' constraint normals (which points into the kernel), at half the
    largest halving of its shortest ring edge that keeps every face of its star positive
    (``det3``); then ``sweeps`` kernel-restricted moves toward the ring's centroid
    (:class:`toolkit.mover.KernelMover`, never lowering the smallest determinant of the
    star) centre it. The removed vertices of a level are never adjacent, so all move at once.

    Returns
    -------
    (k,) int64
        Removed vertices no step placed inside their kernel (empty on success; they are left at
        their target's position).
    """
    S = sphere
    n = len(S)
    u, v = level.removed, level.target
    mover = KernelMover(fine_faces, n)
    faces, corner, counts = mover.pairs(u)
    owner = np.repeat(np.arange(len(u)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    p, q = fine_faces[faces, (corner + 1) % 3], fine_faces[faces, (corner + 2) % 3]
    vo = v[owner]
    sp_, sq = S[p], S[q]
    at_v = (p == vo) | (q == vo)
    normal = unit(np.cross(sp_, sq)) * at_v[:, None]
    d = np.zeros((len(u), 3))
    np.add.at(d, owner, normal)
    sv = S[v]
    d = unit(d - np.einsum("ij,ij->i", d, sv)[:, None] * sv)
    other = np.where(p == vo, q, p)
    reach = np.minimum.reduceat(np.linalg.norm(S[other] - sv[owner], axis=1), starts)
    step = np.zeros(len(u))
    todo = np.arange(len(u))
    frac = 1.0
    for _ in range(INSERT_HALVINGS):
        if todo.size == 0:
            break
        x = unit(sv[todo] + (frac * reach[todo])[:, None] * d[todo])
        pair = np.isin(owner, todo)
        where = np.searchsorted(todo, owner[pair])
        ok_pair = det3(x[where], sp_[pair], sq[pair]) > 0
        ok = np.ones(len(todo), bool)
        np.logical_and.at(ok, where, ok_pair)
        step[todo[ok]] = frac
        todo = todo[~ok]
        frac *= 0.5
    S[u] = unit(sv + (0.5 * step * reach)[:, None] * d)
    placed = step > 0
    S[u[~placed]] = sv[~placed]
    if placed.any() and sweeps:
        A = vertex_adjacency(fine_faces, n)
        movers = u[placed]
        for _ in range(sweeps):
            mover.move(S, movers, ring_average(A, S, movers), policy="maxmin")
    return u[~placed]
