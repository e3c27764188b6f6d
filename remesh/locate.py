"""Point location on a spherical parameterization, and attribute transfer.

A valid (flip-free, outward) spherical parameterization ``sphere`` of a closed genus-0
mesh makes the chord triangles ``sphere[faces]`` a star-shaped polyhedron around the
origin, so the ray from the origin through a unit vector ``s`` hits exactly one
triangle (method.md §7). :func:`locate` finds it with Open3D's ``RaycastingScene``
(float32, all rays cast at once) and then recomputes the barycentric coordinates in
float64 from the *projective* formula

    λ_i(s) = s · n_i / s · (n_0 + n_1 + n_2),   n_0 = b × c, n_1 = c × a, n_2 = a × b,

which is the barycentric coordinate of the ray's hit point on the chord triangle
``(a, b, c)`` (the determinant cancels; no matrix inversion, no float32 error). A hit
is accepted when ``min λ >= -tol``; rays that miss or land numerically outside (aimed
at a vertex or along an edge, or float32 round-off) go through a fallback that tests
the faces around the nearest sphere vertices and, if that fails, all faces (chunked),
keeping the face with the largest ``min λ``. Barycentric coordinates are finally
clipped to ``[0, 1]`` and renormalised, so every point gets a face.

:class:`SphereLocator` builds the scene (and the per-face cross products) once and
answers many queries; :func:`transfer` evaluates any per-vertex attribute at located
points.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from toolkit.topology import vertex_corner_csr

__all__ = ["SphereLocator", "locate", "transfer", "projective_bary"]

# Accept a ray-cast hit when every float64 barycentric coordinate is >= -_TOL.
_TOL = 1e-7
# A hinted face is kept without a ray cast when every barycentric coordinate is >= this: far
# enough inside that no float32 ray cast or other face could claim the point.
_HINT_MARGIN = 1e-4
# Fallback stage 1: faces around this many nearest sphere vertices.
_KNN = 8
# Fallback stage 2: faces tested per chunk in the brute-force search.
_CHUNK = 2_000_000


def projective_bary(
    points: NDArray[np.float64], a: NDArray[np.float64], b: NDArray[np.float64], c: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Projective barycentric coordinates of rays ``points`` on chord triangles ``(a, b, c)``.

    Parameters
    ----------
    points : (k, 3) float64
        Ray directions from the origin (need not be unit).
    a, b, c : (k, 3) float64
        Triangle corners (one triangle per point).

    Returns
    -------
    bary : (k, 3) float64
        ``λ`` with ``Σ λ = 1`` and ``(λ_0 a + λ_1 b + λ_2 c) ∥ points``; all ``λ >= 0``
        iff the ray passes through the triangle. Rows for rays parallel to the
        triangle's plane are ``nan``.
    """
    num = np.stack(
        [
            np.einsum("ij,ij->i", points, np.cross(b, c)),
            np.einsum("ij,ij->i", points, np.cross(c, a)),
            np.einsum("ij,ij->i", points, np.cross(a, b)),
        ],
        axis=1,
    )
    den = num.sum(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


class SphereLocator:
    """Locate unit vectors in the chord triangles of a spherical parameterization.

    Parameters
    ----------
    sphere : (n_vertices, 3) float64
        Unit-sphere positions of the mesh vertices (a flip-free parameterization).
    faces : (n_faces, 3) int64
        Triangles, counter-clockwise seen from outside.

    Notes
    -----
    Building costs one Open3D BVH build over the faces; Open3D is
    imported lazily on first construction.
    """

    def __init__(self, sphere: Any, faces: Any) -> None:
        from toolkit.open3d_support import o3d

        self.sphere = np.ascontiguousarray(sphere, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        if self.sphere.ndim != 2 or self.sphere.shape[1] != 3:
            raise ValueError(f"`sphere` must have shape (n, 3), got {self.sphere.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise ValueError(f"`faces` must have shape (m, 3) with m > 0, got {self.faces.shape}")
        if self.faces.min() < 0 or self.faces.max() >= len(self.sphere):
            raise ValueError(f"`faces` indexes vertices outside [0, {len(self.sphere)})")
        a, b, c = (np.take(self.sphere, self.faces[:, k], axis=0) for k in range(3))
        # Per-face normals of the three planes through the origin and one triangle edge.
        self._n = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=1)  # (m, 3, 3)
        core = o3d().core
        self._scene = o3d().t.geometry.RaycastingScene()
        self._scene.add_triangles(
            core.Tensor(self.sphere.astype(np.float32)),
            core.Tensor(self.faces.astype(np.uint32)),
        )
        self._tree = None
        self._vf = None

    # ------------------------------------------------------------------ helpers
    def _bary(self, points: NDArray[np.float64], face_index: NDArray[np.int64]) -> NDArray[np.float64]:
        # np.take and column sums instead of fancy indexing and axis=1 reductions: much faster
        # on millions of (k, 3) rows, and this runs once per image sample.
        num = np.einsum("kij,kj->ki", np.take(self._n, face_index, axis=0), points)
        den = num[:, 0] + num[:, 1] + num[:, 2]
        ok = den > 0
        num /= np.where(ok, den, 1.0)[:, None]
        num[~ok] = -np.inf
        return num

    def _vertex_faces(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        if self._vf is None:
            start, corners = vertex_corner_csr(self.faces, len(self.sphere))
            self._vf = (corners // 3, start)
        return self._vf

    def _fallback(self, points: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Best face for each point: faces around the nearest vertices, then brute force."""
        k = len(points)
        if self._tree is None:
            self._tree = cKDTree(self.sphere)
        knn = min(_KNN, len(self.sphere))
        _, near = self._tree.query(points, k=knn)
        near = near.reshape(k, knn)
        face_of, start = self._vertex_faces()
        best_face = np.zeros(k, np.int64)
        best_min = np.full(k, -np.inf)
        # Candidate (point, face) pairs from the one-rings of the nearest vertices.
        counts = start[near + 1] - start[near]  # (k, knn)
        point_of = np.repeat(np.arange(k), counts.sum(axis=1))
        offsets = np.repeat(start[near].ravel(), counts.ravel())
        within = np.arange(counts.sum()) - np.repeat(np.cumsum(counts.ravel()) - counts.ravel(), counts.ravel())
        cand = face_of[offsets + within]
        score = self._bary(points[point_of], cand).min(axis=1)
        order = np.lexsort((-score, point_of))
        first = np.ones(len(order), bool)
        first[1:] = point_of[order][1:] != point_of[order][:-1]
        sel = order[first]
        best_face[point_of[sel]] = cand[sel]
        best_min[point_of[sel]] = score[sel]
        # Brute force over all faces for the points still outside.
        todo = np.flatnonzero(best_min < -_TOL)
        if len(todo):
            m = len(self.faces)
            step = max(1, _CHUNK // max(m, 1))
            for i in range(0, len(todo), step):
                idx = todo[i : i + step]
                num = np.einsum("fij,kj->kfi", self._n, points[idx])  # (s, m, 3)
                den = num.sum(axis=2)
                with np.errstate(divide="ignore", invalid="ignore"):
                    score = np.where(den > 0, num.min(axis=2) / np.where(den > 0, den, 1.0), -np.inf)
                f = score.argmax(axis=1)
                s = score[np.arange(len(idx)), f]
                better = s > best_min[idx]
                best_face[idx[better]] = f[better]
                best_min[idx[better]] = s[better]
        return best_face, self._bary(points, best_face)

    # -------------------------------------------------------------------- query
    def locate(self, points: Any, hint: NDArray[np.int64] | None = None) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """Face hit by the ray through each point and barycentric coordinates on it.

        Parameters
        ----------
        points : (k, 3) array_like
            Directions (normally unit vectors); need not be normalised.
        hint : (k,) int64, optional
            A guess of each point's face (where it was before a small move): a point at least
            ``_HINT_MARGIN`` inside its guessed face (every barycentric coordinate) keeps it
            without a ray cast; the others are cast.

        Returns
        -------
        face_index : (k,) int64
            Index into ``faces`` of the chord triangle the ray from the origin hits.
        bary : (k, 3) float64
            Barycentric coordinates on that triangle, in ``[0, 1]``, rows summing to 1.
        """
        pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        k = len(pts)
        if k == 0:
            return np.zeros(0, np.int64), np.zeros((0, 3))
        if not np.isfinite(pts).all():
            raise ValueError(f"`points` has {int((~np.isfinite(pts)).any(axis=1).sum())} non-finite rows")
        length = np.sqrt(np.einsum("ij,ij->i", pts, pts))[:, None]
        if (length == 0).any():
            raise ValueError(f"`points` has {int((length == 0).sum())} zero vectors (no direction)")
        pts = pts / length
        if hint is not None:
            return self._locate_hinted(pts, np.asarray(hint, np.int64))
        return self._cast(pts)

    def _locate_hinted(self, pts: NDArray[np.float64], hint: NDArray[np.int64]):
        if hint.shape != (len(pts),) or (len(hint) and (hint.min() < 0 or hint.max() >= len(self.faces))):
            raise ValueError(f"`hint` must be ({len(pts)},) face indices in [0, {len(self.faces)})")
        bary = self._bary(pts, hint)
        cast = np.flatnonzero(~(_row_min(bary) >= _HINT_MARGIN))
        face_index = hint.copy()
        if len(cast):
            face_index[cast], bary[cast] = self._cast(pts[cast])
        return face_index, bary

    def _cast(self, pts: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """:meth:`locate` of unit vectors by ray casting (and the fallback)."""
        from toolkit.open3d_support import o3d

        k = len(pts)
        rays = np.zeros((k, 6), np.float32)
        rays[:, 3:] = pts
        hit = self._scene.cast_rays(o3d().core.Tensor(rays))
        prim = hit["primitive_ids"].numpy().astype(np.int64)
        valid = (prim >= 0) & (prim < len(self.faces))
        face_index = np.where(valid, prim, 0)
        bary = self._bary(pts, face_index)
        lowest = _row_min(bary)
        bad = ~valid | ~(lowest >= -_TOL)
        if bad.any():
            idx = np.flatnonzero(bad)
            f, b = self._fallback(pts[idx])
            # Keep the ray-cast face when it was (numerically) no worse than the fallback's.
            better = ~valid[idx] | ~(lowest[idx] >= _row_min(b))
            face_index[idx[better]] = f[better]
            bary[idx[better]] = b[better]
            lowest[idx[better]] = _row_min(b[better])
        # Rows inside their face already sum to 1 (projective formula); only rows with a
        # negative (or non-finite) coordinate are clipped and renormalised.
        out = np.flatnonzero(~(lowest >= 0))
        if len(out):
            b = np.clip(np.nan_to_num(bary[out], nan=0.0, neginf=0.0), 0.0, 1.0)
            total = b.sum(axis=1, keepdims=True)
            zero = total[:, 0] <= 0
            if zero.any():  # cannot happen for a valid parameterization; pick the centroid
                b[zero] = 1.0 / 3.0
                total[zero] = 1.0
            bary[out] = b / total
        return face_index, bary

    __call__ = locate


def _row_min(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Smallest of the three columns of a (k, 3) array (much faster than ``a.min(axis=1)`` on many rows)."""
    return np.minimum(np.minimum(a[:, 0], a[:, 1]), a[:, 2])


def locate(sphere: Any, faces: Any, points: Any) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Locate unit vectors in a spherical parameterization (one-shot :class:`SphereLocator`).

    Parameters
    ----------
    sphere : (n_vertices, 3) float64
        Unit-sphere positions of the mesh vertices (flip-free parameterization).
    faces : (n_faces, 3) int64
        Triangles, counter-clockwise seen from outside.
    points : (k, 3) float64
        Query directions (unit vectors).

    Returns
    -------
    face_index : (k,) int64
        Face of ``faces`` whose chord triangle the ray from the origin through each
        point hits.
    bary : (k, 3) float64
        Barycentric coordinates on that chord triangle, in ``[0, 1]``, summing to 1;
        ``bary @ sphere[faces[face_index]]`` is parallel to the point.
    """
    return SphereLocator(sphere, faces).locate(points)


def transfer(values: Any, faces: Any, face_index: NDArray[np.int64], bary: NDArray[np.float64]) -> NDArray[np.float64]:
    """Evaluate a per-vertex attribute at located points by barycentric interpolation.

    Parameters
    ----------
    values : (n_vertices, ...) array_like
        Any per-vertex attribute (positions, normals, colours, scalars).
    faces : (n_faces, 3) int64
        The faces ``face_index`` refers to.
    face_index : (k,) int64
        Face of each point (from :func:`locate`).
    bary : (k, 3) float64
        Barycentric coordinates of each point in its face.

    Returns
    -------
    out : (k, ...) float64
        ``Σ_i bary[:, i] * values[faces[face_index, i]]``. Normals are not renormalised.
    """
    vals = np.asarray(values, dtype=np.float64)
    corners = np.take(np.asarray(faces, dtype=np.int64), np.asarray(face_index, dtype=np.int64), axis=0)
    k = len(corners)
    # A (k, n_vertices) sparse matrix with the three weights per row: faster than
    # gathering (k, 3, c) corner values for an einsum.
    weights = sp.csr_matrix(
        (np.asarray(bary, np.float64).ravel(), corners.ravel(), np.arange(0, 3 * k + 1, 3)), shape=(k, len(vals))
    )
    flat = vals.reshape(len(vals), -1)
    return np.asarray(weights @ flat).reshape((k,) + vals.shape[1:])
