"""Flip-free vertex moves on the sphere: the kernel-restricted mover and the local flip repair.

A vertex of a spherical triangulation may move anywhere inside the kernel of its one-ring
(every incident face keeps ``det > 0``); :class:`KernelMover` moves an independent set of
vertices at once (no face holds two movers), each as far toward its target as its kernel
allows. :func:`repair_flips` untangles faces with ``det <= 0`` with it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from toolkit.topology import independent_sets, vertex_adjacency, vertex_corner_csr
from toolkit.triangles import det3, sphere_dets, unit

__all__ = ["KernelMover", "ring_average", "repair_flips"]


class KernelMover:
    """Move independent vertices on the sphere without ever creating a flipped face.

    For a set of movers (no two adjacent) with targets ``x_v``, each mover tries the
    positions ``normalize(s_v + t (x_v - s_v))`` for ``t`` in ``steps`` and keeps, per
    vertex, the largest ``t`` whose incident faces all stay above the threshold
    ``min(det_before, floor)`` (``largest`` policy), or the ``t`` maximising the smallest
    incident determinant (``maxmin`` policy, used to untangle flips). ``t = 0`` (stay) is
    always a candidate, so no face ever gets worse than its own floor.

    Parameters
    ----------
    faces : (n_faces, 3) int64
        The spherical triangulation.
    n_vertices : int
    """

    def __init__(self, faces: NDArray[np.int64], n_vertices: int):
        self.F = faces
        self.indptr, corners = vertex_corner_csr(faces, n_vertices)
        self.vf, self.corner = corners // 3, corners % 3
        self._plans: dict[bytes, tuple] = {}  # per mover set: its incident faces (callers reuse their sets)
        self._seen: set[int] = set()
        self._kept = 0

    def pairs(self, movers: NDArray[np.int64]):
        """The incident faces of ``movers``: ``(face ids, corner of the mover in each, count per mover)``."""
        starts, ends = self.indptr[movers], self.indptr[movers + 1]
        counts = ends - starts
        idx = np.repeat(starts - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts) + np.arange(counts.sum())
        return self.vf[idx], self.corner[idx], counts

    def _plan(self, movers: NDArray[np.int64]):
        """``pairs`` plus the other corners' vertices, the owner of each pair and the segment starts.

        Kept for a mover set seen before (sweeps over fixed independent sets), up to about two
        covers of the mesh's faces; ever-new sets (flip repair) are never kept.
        """
        key = movers.tobytes()
        plan = self._plans.get(key)
        if plan is not None:
            return plan
        faces, corner, counts = self.pairs(movers)
        F = self.F
        plan = (
            F[faces, (corner + 1) % 3],
            F[faces, (corner + 2) % 3],
            counts,
            np.repeat(np.arange(len(movers)), counts),
            np.concatenate([[0], np.cumsum(counts)[:-1]]),
        )
        digest = hash(key)
        if digest in self._seen:
            if self._kept + len(faces) > 6 * len(F):
                self._plans.clear()
                self._kept = 0
            self._plans[key] = plan
            self._kept += len(faces)
        else:
            if len(self._seen) > 4096:
                self._seen.clear()
            self._seen.add(digest)
        return plan

    def move(
        self,
        S: NDArray[np.float64],
        movers: NDArray[np.int64],
        targets: NDArray[np.float64],
        steps: tuple[float, ...] = (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125),
        policy: str = "largest",
        floor: float = 0.0,
    ) -> NDArray[np.int64]:
        """Move ``movers`` toward ``targets`` in place in ``S``.

        Parameters
        ----------
        S : (n_vertices, 3) float64
            Sphere positions, updated in place.
        movers : (k,) int64
            An independent set (no two share a face).
        targets : (k, 3) float64
        steps : tuple of float, optional
            The trial fractions ``t`` of the way to the target, largest first.
        policy : {'largest', 'maxmin'}, optional
        floor : float, optional
            ``largest`` policy: determinants above this never need to stay above their
            current value. Default 0.

        Returns
        -------
        (m,) int64
            The movers that moved.
        """
        if movers.size == 0:
            return np.zeros(0, np.int64)
        pv, qv, counts, owner, starts = self._plan(movers)
        p = S[pv]
        q = S[qv]
        cur = S[movers]
        det_now = det3(cur[owner], p, q)
        best_t = np.zeros(len(movers))
        if policy == "largest":
            # Each trial only for the movers without a valid step yet (the largest valid t wins),
            # so most of the work is the first trial; per pair the arithmetic is unchanged.
            thr_pair = np.minimum(det_now, floor)
            todo = np.arange(len(movers))
            c, tg, pp, qq, sthr = cur, targets, p, q, thr_pair  # the movers still to place, their pairs
            sub_owner, sub_counts, sub_starts = owner, counts, starts
            for t in steps:
                x = unit(c + t * (tg - c))
                d = det3(x[sub_owner], pp, qq)
                ok_pair = (d > sthr) & (d > 0)
                ok = np.logical_and.reduceat(ok_pair, sub_starts)
                best_t[todo[ok]] = t
                if ok.all():
                    break
                keep, pair_keep = ~ok, np.repeat(~ok, sub_counts)
                todo, c, tg, sub_counts = todo[keep], c[keep], tg[keep], sub_counts[keep]
                pp, qq, sthr = pp[pair_keep], qq[pair_keep], sthr[pair_keep]
                sub_owner = np.repeat(np.arange(len(todo)), sub_counts)
                sub_starts = np.concatenate([[0], np.cumsum(sub_counts)[:-1]])
        else:
            best_val = np.minimum.reduceat(det_now, starts)
            for t in steps:
                x = unit(cur + t * (targets - cur))
                d = det3(x[owner], p, q)
                val = np.minimum.reduceat(d, starts)
                take = val > best_val
                best_t[take] = t
                best_val[take] = val[take]
        x = cur + best_t[:, None] * (targets - cur)
        x = unit(x)
        moved = best_t > 0
        S[movers[moved]] = x[moved]
        return movers[moved]


def ring_average(
    adjacency: sp.csr_matrix, S: NDArray[np.float64], rows: NDArray[np.int64], weights: sp.csr_matrix | None = None
) -> NDArray[np.float64]:
    """Normalised (weighted) average of the one-ring positions of ``rows``.

    Parameters
    ----------
    adjacency : (n_vertices, n_vertices) csr_matrix
        :func:`toolkit.topology.vertex_adjacency`.
    S : (n_vertices, 3) float64
        Sphere positions.
    rows : (k,) int64
    weights : (n_vertices, n_vertices) csr_matrix, optional
        Weights of the neighbours instead of 1.

    Returns
    -------
    (k, 3) float64
        Unit vectors (zero where the average vanishes).
    """
    M = adjacency[rows] if weights is None else weights[rows]
    return unit(M @ S)


def repair_flips(
    S: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    fixed: NDArray[np.bool_] | None = None,
    max_rounds: int = 30,
    adjacency: sp.csr_matrix | None = None,
    mover: KernelMover | None = None,
    patience: int | None = None,
    dets: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], int]:
    """Untangle faces with ``det <= 0`` by moving their vertices towards their one-ring centroid.

    Each round moves independent sets of the vertices of bad faces with the ``maxmin``
    policy (a move never lowers the smallest determinant around the moved vertex).

    Parameters
    ----------
    S : (n_vertices, 3) float64
        Sphere positions (not modified).
    faces : (n_faces, 3) int64
    fixed : (n_vertices,) bool, optional
        Vertices that never move.
    max_rounds : int, optional
        Default 30.
    adjacency : (n_vertices, n_vertices) csr_matrix, optional
        :func:`toolkit.topology.vertex_adjacency` of ``faces``, to reuse it across calls.
    mover : KernelMover, optional
        A :class:`KernelMover` of ``faces``, to reuse it across calls.
    patience : int, optional
        Give up once the number of bad faces has not reached a new minimum for this many
        rounds (failing repairs stall, they do not creep to success; callers with a
        fallback use it). Default: never.
    dets : (n_faces,) float64, optional
        The callers' :func:`toolkit.triangles.sphere_dets` of ``S``, when already computed.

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
        moved = [
            mover.move(S, ind, ring_average(A, S, ind), steps=steps, policy="maxmin")
            for ind in independent_sets(A, cand2, seed=rnd)
        ]
        moved = np.concatenate(moved) if moved else np.zeros(0, np.int64)
        if moved.size:
            touched = np.unique(mover.pairs(moved)[0])
            d[touched] = sphere_dets(S, faces[touched])
    return S, int((~(d > 0)).sum())
