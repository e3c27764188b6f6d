"""Icosahedral remeshing of a spherically parameterized mesh (method.md §7).

Two constructions over the icosahedron on the unit sphere:

* :func:`uniform_sphere` — the icosahedron subdivided ``level`` times (1 → 4, midpoints
  projected to the sphere; reuses :func:`toolkit.shapes.subdivide_sphere`):
  ``20·4^k`` faces, ``10·4^k + 2`` vertices.
* :func:`adaptive_icosahedral` — red–green refinement with a 2:1 balance rule on the
  20 base triangles. A leaf triangle is split 1 → 4 (red) while its *deviation*
  exceeds ``error`` and its level is below ``max_level``; then leaves are split until
  no edge carries more than one hanging vertex and no leaf has two or more hanging
  edge midpoints (2:1 balance, red closure); finally every leaf with exactly one
  hanging midpoint is split in two (green closure). The result is closed, manifold,
  genus 0, outward and free of T-junctions.

The *deviation* of a remesh triangle with sphere corners ``s_a, s_b, s_c`` and
surface corners ``X(s_a), X(s_b), X(s_c)`` is the largest distance between its flat
interpolant and the surface at the same sphere points: a sphere point ``s`` inside the
spherical triangle has projective barycentric coordinates ``λ(s)`` on the chord
triangle (:func:`remesh.locate.projective_bary`), the remesh surface there is
``Σ λ_i X(s_i)`` and the input surface is ``X(s)`` (ray location in the input's
parameterization, :class:`remesh.locate.SphereLocator`). It is evaluated at the
*overlay vertices* (the input's parameter vertices inside the triangle, where the
piecewise-linear input surface has its kinks, so ``X(s)`` is the input vertex itself)
plus a fixed grid of samples on the triangle (edge points included, which approximate
the crossings of input edges with the triangle's edges). All of it is vectorised per
refinement round (all pending leaves at once), never per triangle.

The deviation is an estimate that over-estimates the distance to the surface (it compares
points at the same sphere point, not the closest ones), so it splits leaves only above
``deviation_factor`` times the bound; the two-sided Hausdorff distance of the result is then
bounded from above (:func:`toolkit.distance.hausdorff`) and the verify rounds split the leaves
that hold samples farther than ``error`` and measure again, so the faces go where the measured
distance needs them.

The remesh vertices are not left on the surface: a flat triangle over a curved patch lies on
one side of it, so each vertex is placed by a weighted least-squares fit
(:func:`_fit_positions`) that makes the triangles straddle the surface they cover, which lowers
the distance reached with a given number of faces. The sphere positions, the faces and the
source locations (the surface point at each sphere point, for attribute transfer) stay as made.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse.linalg import splu

from remesh.locate import SphereLocator, projective_bary, transfer
from toolkit.budget import format_bytes, memory_budget
from toolkit.distance import ClosestPoints, hausdorff
from toolkit.shapes import icosahedron, subdivide_sphere
from toolkit.triangles import unit

__all__ = [
    "uniform_sphere",
    "uniform_counts",
    "adaptive_icosahedral",
    "ADAPTIVE_MAX_LEVEL",
    "ADAPTIVE_DEFAULT_LEVEL",
    "AdaptiveResult",
    "FaceBudgetError",
    "sample_pattern",
]

MAX_LEVEL = 10
# Adaptive refinement is local: a level-k leaf exists only where the error asks for it, so it
# may go deeper than any uniform level (thin limbs need it to meet the bound).
# 20 keeps the smallest edge (~1e-6 rad) well above float64 and the float32 ray casting.
ADAPTIVE_MAX_LEVEL = 20
# Deepest uniform level: 20·4^8 = 1,310,720 faces.
UNIFORM_MAX_LEVEL = 8
ADAPTIVE_DEFAULT_LEVEL = 16
# The deviation estimate (distance at the same sphere point) over-estimates the Hausdorff
# distance where the parameterization shears, so it refines leaves only down to this level;
# deeper leaves are made only where the *measured* Hausdorff distance exceeds the bound (the
# verify rounds). Without this cap, raising max_level made the estimate alone split far more
# leaves than the bound needs.
DEVIATION_LEVEL = 10
# Sample points located per chunk of the deviation estimate, so its memory does not grow with
# the number of leaves evaluated at once.
DEVIATION_CHUNK = 1 << 18
# Peak bytes per leaf of a refinement and of its measurement (green closure included), with a
# margin: the memory budget caps the leaves at budget / LEAF_BYTES, checked before each split.
LEAF_BYTES = 2400
# Peak bytes per leaf of the least-squares placement, with a margin: above budget / FIT_BYTES
# leaves the vertices stay on the surface (the placement lowers the error; it is not needed for it).
FIT_BYTES = 12000
# Least-squares placement: solves, the later ones weighting each row by 1 + FIT_WEIGHT·(r / r_max)²
# of its residual r in the previous solve, so the largest distances (what the Hausdorff bound sees)
# count more than in a plain least-squares fit.
FIT_ROUNDS = 2
FIT_WEIGHT = 4.0
# The deviation estimate (same sphere point) over-estimates the distance to the surface; leaves
# are split by it above DEVIATION_FACTOR times the bound, the verify rounds split the rest.
DEVIATION_FACTOR = 2.0
# Closest-point rounds of the placement: each sample's target becomes the projection of its
# current position onto the plane of the nearest input face (point-to-plane, as in ICP), so the fit
# minimises the distance the Hausdorff measure sees rather than the one at the same sphere point.
CLOSEST_ROUNDS = 4
# Each closest-point round reweights the rows as the first solves do, with this (stronger) weight:
# the fit leans towards the largest distances. Much stronger weights make it oscillate.
CLOSEST_WEIGHT = 16.0


def uniform_counts(level: int) -> tuple[int, int]:
    """``(n_vertices, n_faces)`` of the level-``level`` icosphere: ``(10·4^k + 2, 20·4^k)``."""
    return 10 * 4 ** int(level) + 2, 20 * 4 ** int(level)


def uniform_sphere(level: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The icosahedron subdivided ``level`` times, on the unit sphere.

    Parameters
    ----------
    level : int
        Number of 1 → 4 subdivisions, ``0 <= level <= MAX_LEVEL``.

    Returns
    -------
    sphere : (10·4^level + 2, 3) float64
        Unit vectors; the 12 icosahedron vertices first, then one vertex per edge of each level.
    faces : (20·4^level, 3) int64
        Counter-clockwise seen from outside.
    """
    level = int(level)
    if not 0 <= level <= MAX_LEVEL:
        raise ValueError(f"`level` must be in [0, {MAX_LEVEL}], got {level}")
    v, f = _uniform_cached(level)
    return v.copy(), f.copy()


@lru_cache(maxsize=4)
def _uniform_cached(level: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    if level == 0:
        v, f = icosahedron()
    else:
        v, f = subdivide_sphere(*_uniform_cached(level - 1))
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


def sample_pattern(n: int) -> NDArray[np.float64]:
    """Barycentric grid ``(i, j, k) / n`` with ``i + j + k = n``, corners excluded.

    Returns
    -------
    bary : ((n + 1)(n + 2)/2 - 3, 3) float64
        Includes points on the edges (``n - 1`` per edge).
    """
    n = max(int(n), 1)
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    i, j = i[keep], j[keep]
    b = np.stack([i, j, n - i - j], axis=1) / n
    return b[b.max(axis=1) < 1.0]


class _EdgeMap:
    """Sorted map ``undirected edge (lo, hi) -> midpoint vertex id``; vectorised lookups."""

    def __init__(self) -> None:
        self.keys = np.zeros(0, np.int64)
        self.vals = np.zeros(0, np.int64)

    @staticmethod
    def key(a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        return (lo << 32) | hi

    def lookup(self, keys: NDArray[np.int64]) -> NDArray[np.int64]:
        if len(self.keys) == 0:
            return np.full(len(keys), -1, np.int64)
        pos = np.searchsorted(self.keys, keys)
        pos = np.minimum(pos, len(self.keys) - 1)
        return np.where(self.keys[pos] == keys, self.vals[pos], -1)

    def insert(self, keys: NDArray[np.int64], vals: NDArray[np.int64]) -> None:
        k = np.concatenate([self.keys, keys])
        v = np.concatenate([self.vals, vals])
        order = np.argsort(k, kind="stable")
        self.keys, self.vals = k[order], v[order]


@dataclass
class AdaptiveResult:
    """Output of :func:`adaptive_icosahedral`.

    Attributes
    ----------
    sphere : (n, 3) float64
        Unit-sphere positions of the remesh vertices (a valid parameterization of the remesh).
    faces : (m, 3) int64
        Conforming triangles (red leaves plus green halves), counter-clockwise outward.
    positions : (n, 3) float64
        Remesh positions: fitted by least squares near ``X(sphere)`` (with ``fit``), else
        the surface positions ``X(sphere)`` evaluated on the input.
    source_face, source_bary : (n,) int64, (n, 3) float64
        Location of every remesh vertex's sphere point in the input (for attribute transfer).
    face_level : (m,) int64
        Refinement level of the red leaf each face comes from.
    face_leaf : (m,) int64
        Index of that leaf in ``leaf_faces``.
    leaf_faces : (k, 3) int64
        The red leaves before green closure.
    deviation : float
        Largest estimated deviation over the final leaves (mesh units).
    rounds : int
        Refinement rounds run.
    hausdorff : dict
        Two-sided Hausdorff distance to the input, an upper bound
        (:func:`toolkit.distance.hausdorff`; empty until measured).
    verify_rounds : int
        Verification rounds that refined something.
    """

    sphere: NDArray[np.float64]
    faces: NDArray[np.int64]
    positions: NDArray[np.float64]
    source_face: NDArray[np.int64]
    source_bary: NDArray[np.float64]
    face_level: NDArray[np.int64]
    face_leaf: NDArray[np.int64]
    leaf_faces: NDArray[np.int64]
    deviation: float
    rounds: int
    stats: dict[str, Any] = field(default_factory=dict)
    hausdorff: dict[str, Any] = field(default_factory=dict)
    verify_rounds: int = 0


class _OverBudget(Exception):
    """Raised inside the refinement when the next split would pass the face budget."""


class FaceBudgetError(ValueError):
    """The error bound needs more faces than the budget allows; carries the best error reached."""

    def __init__(self, max_faces: int | None, faces: int, hausdorff: float, memory: str = "") -> None:
        self.max_faces, self.faces, self.hausdorff, self.memory = max_faces, faces, hausdorff, memory
        limit = f"the {max_faces} leaves the memory budget {memory} allows" if memory else f"max_faces = {max_faces}"
        super().__init__(f"the bound needs more than {limit} faces; best measured error {hausdorff:.6g} with {faces} faces")


class _Refiner:
    """State of one adaptive refinement: vertices, leaves, edge map, overlay owners."""

    def __init__(self, locator: SphereLocator, vertices: NDArray[np.float64], pattern: int) -> None:
        self.loc = locator
        self.V = vertices  # input positions
        self.F0 = locator.faces
        self.U = locator.sphere  # input sphere positions (overlay vertices)
        s, f = icosahedron()
        self.cap = 1024
        self.n = 0
        self.S = np.zeros((self.cap, 3))
        self.X = np.zeros((self.cap, 3))
        self.src_f = np.zeros(self.cap, np.int64)
        self.src_b = np.zeros((self.cap, 3))
        self._add_vertices(s)
        self.F = f.copy()
        self.lev = np.zeros(len(f), np.int64)
        self.err = np.full(len(f), np.nan)
        self.edges = _EdgeMap()
        self.pattern = sample_pattern(pattern)
        # Overlay owners: the leaf each input vertex lies in (argmax of min barycentric).
        best = np.full(len(self.U), -np.inf)
        owner = np.zeros(len(self.U), np.int64)
        for t in range(len(f)):
            a, b, c = (np.broadcast_to(s[f[t, k]], self.U.shape) for k in range(3))
            score = np.nan_to_num(projective_bary(self.U, a, b, c), nan=-np.inf).min(axis=1)
            better = score > best
            owner[better] = t
            best[better] = score[better]
        self.owner = owner
        self.rounds = 0

    # ---------------------------------------------------------------- vertices
    def _add_vertices(self, s: NDArray[np.float64]) -> NDArray[np.int64]:
        k = len(s)
        while self.n + k > self.cap:
            self.cap *= 2
            for name in ("S", "X", "src_f", "src_b"):
                old = getattr(self, name)
                new = np.zeros((self.cap,) + old.shape[1:], old.dtype)
                new[: self.n] = old[: self.n]
                setattr(self, name, new)
        fi, b = self.loc.locate(s)
        ids = np.arange(self.n, self.n + k)
        self.S[ids] = s
        self.X[ids] = transfer(self.V, self.F0, fi, b)
        self.src_f[ids] = fi
        self.src_b[ids] = b
        self.n += k
        return ids

    def midpoints(self, a: NDArray[np.int64], b: NDArray[np.int64]) -> NDArray[np.int64]:
        """Ids of the midpoints of edges (a, b), created where missing."""
        keys = _EdgeMap.key(a, b)
        ids = self.edges.lookup(keys)
        missing = ids < 0
        if missing.any():
            new_keys, inverse = np.unique(keys[missing], return_inverse=True)
            lo = (new_keys >> 32).astype(np.int64)
            hi = (new_keys & 0xFFFFFFFF).astype(np.int64)
            new_ids = self._add_vertices(unit(self.S[lo] + self.S[hi]))
            self.edges.insert(new_keys, new_ids)
            ids[missing] = new_ids[inverse.reshape(-1)]
        return ids

    # ------------------------------------------------------------------ leaves
    max_leaves: int | None = None
    fit: bool = False
    closest: ClosestPoints | None = None
    fit_leaves: int = 0

    def check_budget(self, parents: NDArray[np.int64]) -> None:
        """Raise :class:`_OverBudget` before a split that would pass ``max_leaves`` leaves."""
        if self.max_leaves is not None and len(self.F) + 3 * len(np.unique(parents)) > self.max_leaves:
            raise _OverBudget()

    def split(self, parents: NDArray[np.int64]) -> NDArray[np.int64]:
        """Red-split leaves ``parents`` 1 → 4; return the indices of all children."""
        parents = np.unique(parents)
        p = len(parents)
        if p == 0:
            return parents
        tri = self.F[parents]
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        mids = self.midpoints(np.concatenate([a, b, c]), np.concatenate([b, c, a]))
        ab, bc, ca = mids[:p], mids[p : 2 * p], mids[2 * p :]
        corner = np.concatenate([np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1), np.stack([c, ca, bc], 1)])
        centre = np.stack([ab, bc, ca], 1)
        first_new = len(self.F)
        self.F[parents] = centre
        self.F = np.concatenate([self.F, corner])
        child_lev = self.lev[parents] + 1
        self.lev[parents] = child_lev
        self.lev = np.concatenate([self.lev, np.tile(child_lev, 3)])
        self.err[parents] = np.nan
        self.err = np.concatenate([self.err, np.full(3 * p, np.nan)])
        # Hand the overlay vertices of each parent to the child containing them.
        slot = np.full(len(self.F), -1, np.int64)
        slot[parents] = np.arange(p)
        mine = np.flatnonzero(slot[self.owner] >= 0)
        if len(mine):
            q = slot[self.owner[mine]]
            u = self.U[mine]
            sab, sbc, sca = self.S[ab[q]], self.S[bc[q]], self.S[ca[q]]
            in_a = np.einsum("ij,ij->i", u, np.cross(sab, sca)) > 0
            in_b = np.einsum("ij,ij->i", u, np.cross(sbc, sab)) > 0
            in_c = np.einsum("ij,ij->i", u, np.cross(sca, sbc)) > 0
            new_owner = self.owner[mine].copy()
            new_owner = np.where(in_a, first_new + q, new_owner)
            new_owner = np.where(in_b & ~in_a, first_new + p + q, new_owner)
            new_owner = np.where(in_c & ~in_a & ~in_b, first_new + 2 * p + q, new_owner)
            self.owner[mine] = new_owner
        return np.concatenate([parents, first_new + np.arange(3 * p)])

    def deviation(self, leaves: NDArray[np.int64]) -> NDArray[np.float64]:
        """Estimated deviation of each leaf (overlay vertices + sample grid), mesh units."""
        k = len(leaves)
        out = np.zeros(k)
        if k == 0:
            return out
        B = self.pattern
        step = max(1, DEVIATION_CHUNK // max(len(B), 1))  # leaves per chunk: memory bounded whatever k is
        for lo in range(0, k if len(B) else 0, step):
            tri = self.F[leaves[lo : lo + step]]
            sc = self.S[tri]  # (chunk, 3, 3)
            pts = unit(np.einsum("pc,kcd->kpd", B, sc)).reshape(-1, 3)
            fi, b = self.loc.locate(pts)
            truth = transfer(self.V, self.F0, fi, b).reshape(len(tri), len(B), 3)
            interp = np.einsum("pc,kcd->kpd", B, self.X[tri])
            out[lo : lo + step] = np.linalg.norm(interp - truth, axis=2).max(axis=1)
        pos = np.full(len(self.F), -1, np.int64)
        pos[leaves] = np.arange(k)
        mine = np.flatnonzero(pos[self.owner] >= 0)
        if len(mine):
            q = pos[self.owner[mine]]
            tri = self.F[leaves[q]]
            sc = self.S[tri]
            lam = projective_bary(self.U[mine], sc[:, 0], sc[:, 1], sc[:, 2])
            lam = np.nan_to_num(lam, nan=1.0 / 3.0)
            interp = np.einsum("kc,kcd->kd", lam, self.X[tri])
            np.maximum.at(out, q, np.linalg.norm(interp - self.V[mine], axis=1))
        return out

    def hanging(self) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """Midpoint id of every leaf edge (-1 if none) and whether a quarter point exists."""
        f = self.F
        a = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
        b = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
        mid = self.edges.lookup(_EdgeMap.key(a, b))
        deep = np.zeros(len(a), bool)
        has = mid >= 0
        if has.any():
            q1 = self.edges.lookup(_EdgeMap.key(a[has], mid[has]))
            q2 = self.edges.lookup(_EdgeMap.key(mid[has], b[has]))
            deep[has] = (q1 >= 0) | (q2 >= 0)
        m = len(f)
        return mid.reshape(3, m).T, deep.reshape(3, m).T

    def balance(self) -> NDArray[np.int64]:
        """Split until 2:1 balanced with at most one hanging midpoint per leaf; return new leaves."""
        touched = []
        while True:
            mid, deep = self.hanging()
            forced = np.flatnonzero(deep.any(axis=1) | ((mid >= 0).sum(axis=1) >= 2))
            if len(forced) == 0:
                break
            touched.append(self.split(forced))
        return np.unique(np.concatenate(touched)) if touched else np.zeros(0, np.int64)

    def close(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Green closure: faces and their leaf index."""
        mid, _ = self.hanging()
        count = (mid >= 0).sum(axis=1)
        if (count > 1).any():  # balance() guarantees this never happens
            raise RuntimeError(f"adaptive refinement left {int((count > 1).sum())} leaves with >1 hanging vertex")
        plain = np.flatnonzero(count == 0)
        green = np.flatnonzero(count == 1)
        faces = [self.F[plain]]
        leaf = [plain]
        if len(green):
            e = np.argmax(mid[green] >= 0, axis=1)  # edge k runs corner k -> corner k+1
            m = mid[green, e]
            t = self.F[green]
            r = np.arange(len(green))
            ca, cb, cc = t[r, e], t[r, (e + 1) % 3], t[r, (e + 2) % 3]
            faces += [np.stack([ca, m, cc], 1), np.stack([m, cb, cc], 1)]
            leaf += [green, green]
        return np.concatenate(faces), np.concatenate(leaf)


def adaptive_icosahedral(
    vertices: Any,
    faces: Any,
    sphere: Any,
    *,
    error: float,
    max_level: int = ADAPTIVE_DEFAULT_LEVEL,
    min_level: int = 0,
    samples: int = 4,
    verify_rounds: int = 5,
    hausdorff_samples: int = 100_000,
    seed: int = 0,
    locator: SphereLocator | None = None,
    max_faces: int | None = None,
    deviation_factor: float = DEVIATION_FACTOR,
    fit: bool = True,
) -> AdaptiveResult:
    """Adaptive crack-free icosahedral remesh of a parameterized surface, with a measured error.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Input surface positions.
    faces : (n_faces, 3) int64
        Input triangles, counter-clockwise outward.
    sphere : (n_vertices, 3) float64
        Flip-free spherical parameterization of the input (unit vectors).
    error : float
        Bound ε in mesh units (> 0): leaves whose deviation exceeds it are split.
    max_level : int, optional
        Deepest refinement level, ``0..ADAPTIVE_MAX_LEVEL`` (20). Default 16 (refinement is
        local: a level-16 face is one of 20·4^16 ≈ 8.6e10, but only where the error needs it).
        The deviation estimate refines down to ``DEVIATION_LEVEL`` (10); deeper leaves come
        only from the verify rounds, where the measured distance exceeds ``error``.
    min_level : int, optional
        Every leaf is refined at least this deep. Default 0.
    samples : int, optional
        The per-triangle sample grid has ``samples`` intervals per edge
        (``(samples+1)(samples+2)/2 - 3`` points) on top of the overlay vertices. Default 4.
    verify_rounds : int, optional
        After refinement the two-sided Hausdorff distance to the input is bounded from
        above (:func:`toolkit.distance.hausdorff`); while the bound exceeds ``error`` and
        rounds remain, the leaves holding the offending samples and bound cells (located
        through the sphere) are split once more, refined by deviation again and measured again.
        0 measures once and refines nothing. Default 5 (the deviation estimate splits only above
        ``deviation_factor`` times the bound, so the measured rounds do more of the refinement).
    hausdorff_samples : int, optional
        Area-uniform samples per side of each measurement (plus vertices and edge midpoints).
    seed : int, optional
        Seed of the measurement's sampling. Default 0.
    locator : SphereLocator, optional
        A prebuilt locator of ``(sphere, faces)`` (reused across calls).
    max_faces : int, optional
        Budget: refinement that would need more leaves than this stops with
        :class:`FaceBudgetError` (carrying the best measured error). None: no budget.
    deviation_factor : float, optional
        Leaves are split by the deviation estimate while it exceeds ``deviation_factor · error``;
        above 1 the estimate refines less and the verify rounds (the measured distance) refine
        where it is needed. Default ``DEVIATION_FACTOR`` (2).
    fit : bool, optional
        Place the remesh vertices by weighted least squares (:func:`_fit_positions`) instead of
        on the surface, so each flat triangle straddles the patch it covers (when the memory
        budget holds it: ``budget / FIT_BYTES`` leaves; ``stats["fitted"]`` says). Default True.

    Returns
    -------
    AdaptiveResult
        Conforming remesh (sphere positions, faces, surface positions, source
        locations, per-face level), the largest estimated deviation and the measured
        Hausdorff distance (``hausdorff``, see :func:`toolkit.distance.hausdorff`).
    """
    v = np.ascontiguousarray(vertices, np.float64)
    f0 = np.ascontiguousarray(faces, np.int64)
    if not np.isfinite(error) or error <= 0:
        raise ValueError(f"`error` must be a finite number > 0, got {error!r}")
    max_level = int(max_level)
    if not 0 <= max_level <= ADAPTIVE_MAX_LEVEL:
        raise ValueError(f"`max_level` must be in [0, {ADAPTIVE_MAX_LEVEL}], got {max_level}")
    loc = locator if locator is not None else SphereLocator(sphere, f0)
    U = loc.sphere
    R = _Refiner(loc, v, samples)
    R.fit = bool(fit)
    dev_error = float(deviation_factor) * error
    budget, source = memory_budget()
    memory_leaves = max(budget // LEAF_BYTES, 20)
    R.fit_leaves = budget // FIT_BYTES
    by_memory = max_faces is None or max_faces > memory_leaves
    R.max_leaves = memory_leaves if by_memory else max_faces
    try:
        _refine_by_deviation(R, np.arange(len(R.F)), dev_error, min(max_level, DEVIATION_LEVEL), min_level)
        res = _result(R)
        return _verify(R, res, v, f0, U, error, max_level, min_level, verify_rounds, hausdorff_samples, seed, dev_error)
    except _OverBudget:
        res = _result(R)
        h = hausdorff(v, f0, res.positions, res.faces, samples=hausdorff_samples, seed=seed)
        memory = f"{format_bytes(budget)} ({source})" if by_memory else ""
        raise FaceBudgetError(R.max_leaves, len(res.faces), h["hausdorff"], memory) from None


def _verify(R, res, v, f0, U, error, max_level, min_level, verify_rounds, hausdorff_samples, seed, dev_error) -> AdaptiveResult:
    """Measure; while the Hausdorff bound exceeds ``error``, split the leaves at fault and measure again.

    At fault are the leaves holding a sample farther than ``error`` from the other surface or
    a cell of the bound (:func:`toolkit.distance.hausdorff`) bounded above it: on the input
    (``a``) they are located through the sphere, on the remesh (``b``) they are their faces.
    """
    rounds = 0
    while True:
        h, det = hausdorff(
            v, f0, res.positions, res.faces, samples=hausdorff_samples, seed=seed, return_samples=True, cells_above=error
        )
        if h["hausdorff"] <= error or rounds >= verify_rounds:
            break
        fa, ba, da = (np.concatenate(x) for x in zip(det["a"], det["cells_a"]))
        fb, _, db = (np.concatenate(x) for x in zip(det["b"], det["cells_b"]))
        far_a = da > error
        pts = unit(np.einsum("kc,kcd->kd", ba[far_a], U[f0[fa[far_a]]]))
        leaves = [res.face_leaf[SphereLocator(res.sphere, res.faces).locate(pts)[0]]] if len(pts) else []
        leaves.append(res.face_leaf[fb[db > error]])
        leaves = np.unique(np.concatenate(leaves))
        leaves = leaves[R.lev[leaves] < max_level]
        if len(leaves) == 0:
            break
        rounds += 1
        R.check_budget(leaves)
        children = R.split(leaves)
        forced = R.balance()
        _refine_by_deviation(R, np.unique(np.concatenate([children, forced])), dev_error, max_level, min_level)
        res = _result(R)
    res.hausdorff = h
    res.verify_rounds = rounds
    return res


def _refine_by_deviation(R: _Refiner, pending: NDArray[np.int64], error: float, max_level: int, min_level: int) -> None:
    """Evaluate pending leaves, split those deviating more than ``error``, rebalance; repeat."""
    while len(pending):
        R.rounds += 1
        cand = pending[R.lev[pending] < max_level]
        dev = R.deviation(cand)
        R.err[cand] = dev
        split = cand[(dev > error) | (R.lev[cand] < min_level)]
        R.check_budget(split)
        children = R.split(split)
        forced = R.balance()
        pending = np.unique(np.concatenate([children, forced]))


def _result(R: _Refiner) -> AdaptiveResult:
    # Leaves at max_level were never evaluated: measure them so `deviation` covers every leaf.
    unknown = np.flatnonzero(np.isnan(R.err))
    if len(unknown):
        R.err[unknown] = R.deviation(unknown)
    out_faces, face_leaf = R.close()
    n = R.n
    fitted = R.fit and len(R.F) <= R.fit_leaves
    positions = _fit_positions(R, out_faces) if fitted else R.X[:n].copy()
    return AdaptiveResult(
        sphere=R.S[:n].copy(),
        faces=out_faces,
        positions=positions,
        source_face=R.src_f[:n].copy(),
        source_bary=R.src_b[:n].copy(),
        face_level=R.lev[face_leaf],
        face_leaf=face_leaf,
        leaf_faces=R.F.copy(),
        deviation=float(R.err.max()) if len(R.err) else 0.0,
        rounds=R.rounds,
        stats={"n_leaves": int(len(R.F)), "n_green": int(len(out_faces) - len(R.F)), "fitted": bool(fitted)},
    )


def _fit_positions(R: _Refiner, faces: NDArray[np.int64], pattern: int = 6, anchor: float = 1e-4) -> NDArray[np.float64]:
    """Weighted least-squares vertex positions: flat triangles that straddle the surface they cover.

    Each output triangle contributes a grid of sample points and each input vertex one row
    (at its projective barycentric coordinates in the output face over it); the positions
    minimise the weighted squared distances between the interpolant and the surface point at
    the same sphere point (``FIT_ROUNDS`` reweighted solves), then between each sample and its
    projection on the nearest input face's plane (``CLOSEST_ROUNDS``, reweighted by
    ``CLOSEST_WEIGHT``), with a weak pull
    (``anchor``, relative) towards the surface points so every vertex is determined.
    """
    n = R.n
    S, X = R.S[:n], R.X[:n]
    B = np.vstack([np.eye(3), sample_pattern(pattern)])
    m, p = len(faces), len(B)
    pts = unit(np.einsum("pc,kcd->kpd", B, S[faces])).reshape(-1, 3)
    T = np.vstack(
        [transfer(R.V, R.F0, *R.loc.locate(pts[lo : lo + DEVIATION_CHUNK])) for lo in range(0, m * p, DEVIATION_CHUNK)] + [R.V]
    )  # chunks: bounded ray casting
    del pts
    of, ob = SphereLocator(S, faces).locate(R.U)
    cols = np.concatenate([np.broadcast_to(faces[:, None, :], (m, p, 3)).reshape(-1), faces[of].reshape(-1)])
    vals = np.concatenate([np.broadcast_to(B[None], (m, p, 3)).reshape(-1), ob.reshape(-1)])
    rows = m * p + len(R.U)
    A = sparse.csr_matrix((vals, cols, 3 * np.arange(rows + 1)), shape=(rows, n))  # three corners a row
    del cols, vals
    mu = anchor * A.shape[0] / n
    w = np.ones(A.shape[0])
    for _ in range(FIT_ROUNDS):
        M = (A.T @ sparse.diags(w) @ A + mu * sparse.identity(n)).tocsc()
        P = splu(M).solve(A.T @ (w[:, None] * T) + mu * X)
        r = np.linalg.norm(A @ P - T, axis=1)
        w = 1.0 + FIT_WEIGHT * (r / max(r.max(), 1e-300)) ** 2
    if CLOSEST_ROUNDS:
        if R.closest is None:  # one BVH of the input for every fit of this refinement
            R.closest = ClosestPoints(R.V, R.F0)
        closest = R.closest
        k = m * p
        fn = np.cross(R.V[R.F0[:, 1]] - R.V[R.F0[:, 0]], R.V[R.F0[:, 2]] - R.V[R.F0[:, 0]])
        fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
        T = T.copy()
        for _ in range(CLOSEST_ROUNDS):
            q = A[:k] @ P
            prim = np.concatenate(
                [closest.query(q[lo : lo + DEVIATION_CHUNK])[1] for lo in range(0, k, DEVIATION_CHUNK)]
            )  # chunks: bounded temporaries
            nn = fn[prim]
            T[:k] = q - np.einsum("ij,ij->i", q - R.V[R.F0[prim, 0]], nn)[:, None] * nn
            M = (A.T @ sparse.diags(w) @ A + mu * sparse.identity(n)).tocsc()
            P = splu(M).solve(A.T @ (w[:, None] * T) + mu * X)
            r = np.linalg.norm(A @ P - T, axis=1)
            w = 1.0 + CLOSEST_WEIGHT * (r / max(r.max(), 1e-300)) ** 2
    return P
