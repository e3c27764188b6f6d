"""Zayer, Rössl and Seidel's curvilinear spherical parameterization (2006): a baseline.

The method works in spherical coordinates (θ latitude from the north pole, φ longitude)
after cutting the surface along a *date line* between two poles, so both coordinates are
found by linear solves, then lowers the area distortion with scalar quasi-harmonic maps:

1. **Poles and date line** (the paper lets the user prescribe them; the comparison paper
   says the symmetry seam is a good guide). ``poles = "symmetry"`` (default): the plane of
   ``symmetry_plane`` (taken from the input's ``symmetry_plane`` metadata when present,
   else computed); the vertices of the edges the plane cuts form the seam band; the poles
   are the two band vertices extreme along the band's principal axis, and the date line is
   the shortest edge path between them whose edge cost grows with the distance from the
   plane, so it runs along the seam. ``"principal_axis"``: the two vertices extreme along
   the first principal axis of the vertex cloud, joined by the shortest edge path.
   ``"vertices"``: the user's ``north`` / ``south`` vertex indices (shortest edge path).
2. **Latitude**: ``u`` harmonic (cotangent weights) with ``u = 0`` at the north and ``1``
   at the south pole. Away from the poles it is an affine function of the Mercator
   coordinate ``ψ = log tan(θ/2)`` of the conformal map, so ``θ = 2 atan(exp(κ (u - u0)))``;
   the slope ``κ`` is fitted so that ``|∇ψ| = |∇φ|`` (median over faces: conformality),
   the offset ``u0`` (a Möbius boost along the pole axis) minimises the area distortion.
3. **Longitude**: ``φ`` harmonic on the surface minus the poles with a jump of ``2π``
   across the date line (faces on its left see the path vertices at ``φ + 2π``):
   one symmetric solve, pinned at one vertex.
4. **Scalar quasi-harmonic maps**: up to ``iterations`` re-solves of the latitude with
   per-face conductivities ``c_T ← c_T ρ_T^γ`` (ρ the normalised chord/surface area ratio,
   clamped to [1/clamp, clamp] per step): a face with too much sphere area conducts better,
   so its latitude gradient and hence its sphere area shrink. As in the paper only the
   latitude is corrected (the longitude stays the conformal one; re-solving it with the same
   conductivities gave both more angle and more area distortion and folded faces). The
   iteration stops at the first iterate that does not lower the area distortion or folds
   more than a few faces, and keeps the best one. Small steps (γ = 0.1) reach a lower area
   distortion than large ones, which overshoot.

Settled here where the paper is vague: the weights are cotangent (its conformal map); the
scale and offset of the latitude as above. Cotangent weights are negative across obtuse
corners, so a few faces can fold; they are untangled locally on the sphere
(``toolkit.mover.repair_flips``) and the report counts them (``flips_unrepaired``,
``repaired``). If the repair fails on the last area iterate, the previous ones are tried,
down to the conformal map; if folded faces still remain the filter fails, unless
``allow_flips``, which returns the map with ``flips`` > 0 (and ``symsphere compare`` then
writes it only with ``--allow-flips``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar
from scipy.sparse.csgraph import dijkstra
from scipy.sparse.linalg import splu

from filters.symmetry_plane import symmetry_plane
from toolkit.errors import FilterRuntimeError
from toolkit.measures import distortion
from toolkit.mover import repair_flips
from toolkit.params import Bool, Choice, Float, Int
from toolkit.registry import FilterSpec
from toolkit.triangles import flipped_faces, triangle_areas
from toolkit.validate import as_faces, as_vertices

__all__ = ["zayer_curvilinear", "choose_poles", "FILTER"]

REPAIRABLE_FACES = 50
"""An area iterate folding more faces than this (or than the conformal map) is rejected."""

PATH_PENALTY = 4.0
"""Date-line edge cost factor per mean edge length of distance from the symmetry plane."""


def _face_cot(V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """(n_faces, 3) cotangent of the angle at each corner."""
    out = np.empty(F.shape)
    for k in range(3):
        a = V[F[:, (k + 1) % 3]] - V[F[:, k]]
        b = V[F[:, (k + 2) % 3]] - V[F[:, k]]
        c = np.linalg.norm(np.cross(a, b), axis=1)
        out[:, k] = np.einsum("ij,ij->i", a, b) / np.maximum(c, 1e-300)
    return out


def _edge_terms(F: NDArray[np.int64], cot: NDArray[np.float64], c: NDArray[np.float64]):
    """Per (face, corner k) the edge opposite k: endpoints (i, j), their corners and weight ½ c cot."""
    i = np.concatenate([F[:, (k + 1) % 3] for k in range(3)])
    j = np.concatenate([F[:, (k + 2) % 3] for k in range(3)])
    face = np.tile(np.arange(len(F)), 3)
    ki = np.concatenate([np.full(len(F), (k + 1) % 3) for k in range(3)])
    kj = np.concatenate([np.full(len(F), (k + 2) % 3) for k in range(3)])
    w = 0.5 * np.concatenate([cot[:, k] for k in range(3)]) * np.tile(c, 3)
    return i, j, face, ki, kj, w


def _shortest_path(
    V: NDArray[np.float64], F: NDArray[np.int64], a: int, b: int, cost: NDArray[np.float64] | None = None
) -> NDArray[np.int64]:
    n = len(V)
    i = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    j = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    w = np.linalg.norm(V[i] - V[j], axis=1)
    if cost is not None:
        w = w * (1.0 + 0.5 * (cost[i] + cost[j])) ** 2
    G = sp.csr_matrix((np.maximum(w, 1e-300), (i, j)), shape=(n, n))
    G = G.maximum(G.T)
    _, pred = dijkstra(G, indices=a, return_predecessors=True)
    path = [b]
    while path[-1] != a:
        p = pred[path[-1]]
        if p < 0:
            raise FilterRuntimeError("zayer_curvilinear: the poles are not connected")
        path.append(int(p))
    return np.array(path[::-1], np.int64)


def choose_poles(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    poles: str = "symmetry",
    north: int = -1,
    south: int = -1,
    plane: dict | None = None,
) -> tuple[NDArray[np.int64], dict]:
    """The date line (vertex path from the north to the south pole) for ``poles`` (see the module notes).

    Returns
    -------
    path : (k,) int64
        ``path[0]`` the north, ``path[-1]`` the south pole; consecutive entries share an edge.
    info : dict
        ``north``, ``south``, ``poles`` (the rule used), ``plane`` (or None).
    """
    V, F = vertices, faces
    if poles == "vertices":
        for name, v in (("north", north), ("south", south)):
            if not 0 <= v < len(V):
                raise ValueError(f"`{name}` must be a vertex index in [0, {len(V) - 1}], got {v}")
        if north == south:
            raise ValueError(f"`north` and `south` must differ, got {north} twice")
        return _shortest_path(V, F, north, south), {"north": north, "south": south, "poles": poles, "plane": None}
    if poles == "principal_axis":
        X = V - V.mean(axis=0)
        axis = np.linalg.svd(X, full_matrices=False)[2][0]
        t = X @ axis
        a, b = int(np.argmax(t)), int(np.argmin(t))
        return _shortest_path(V, F, a, b), {"north": a, "south": b, "poles": poles, "plane": None}
    if poles != "symmetry":
        raise ValueError(f"`poles` must be 'symmetry', 'principal_axis' or 'vertices', got {poles!r}")
    if plane is None:
        sp_ = symmetry_plane(V, F)
        plane = {"point": sp_["point"], "normal": sp_["normal"]}
    c, nrm = np.asarray(plane["point"], float), np.asarray(plane["normal"], float)
    nrm = nrm / np.linalg.norm(nrm)
    d = (V - c) @ nrm
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    cut = np.sign(d[e[:, 0]]) != np.sign(d[e[:, 1]])
    band = np.unique(e[cut].ravel())
    if len(band) < 2:
        raise FilterRuntimeError("zayer_curvilinear: the symmetry plane does not cut the surface")
    P = V[band] - c
    P = P - np.outer(P @ nrm, nrm)
    axis = np.linalg.svd(P - P.mean(axis=0), full_matrices=False)[2][0]
    t = P @ axis
    a, b = int(band[np.argmax(t)]), int(band[np.argmin(t)])
    ebar = float(np.linalg.norm(V[e[:, 0]] - V[e[:, 1]], axis=1).mean())
    path = _shortest_path(V, F, a, b, cost=PATH_PENALTY * np.abs(d) / ebar)
    return path, {
        "north": a,
        "south": b,
        "poles": poles,
        "plane": {"point": list(map(float, c)), "normal": list(map(float, nrm))},
    }


def _left_shift(F: NDArray[np.int64], path: NDArray[np.int64], n: int) -> NDArray[np.float64]:
    """(n_faces, 3) 1 at corners that are interior date-line vertices of faces on its left side."""
    shift = np.zeros(F.shape)
    if len(path) < 3:
        return shift
    on_path = np.zeros(n, bool)
    on_path[path] = True
    order = np.argsort(F.ravel(), kind="stable")
    counts = np.bincount(F.ravel(), minlength=n)
    starts = np.concatenate([[0], np.cumsum(counts)])
    for k in range(1, len(path) - 1):
        p, prev, nxt = int(path[k]), int(path[k - 1]), int(path[k + 1])
        idx = order[starts[p] : starts[p + 1]]
        fs, cs = idx // 3, idx % 3
        a = F[fs, (cs + 1) % 3]  # the corner after p (CCW)
        b = F[fs, (cs + 2) % 3]  # the corner before p
        # faces around p: face f is linked to face g across edge (p, q), q not prev/nxt
        left = set(np.flatnonzero(a == nxt).tolist())  # the face with directed edge p -> next
        by_a = {int(q): t for t, q in enumerate(a)}
        stack = list(left)
        while stack:  # rotate clockwise from the seed: across edge (p, b) to the face whose a == b
            t = stack.pop()
            q = int(b[t])
            if q == prev:
                continue
            u = by_a.get(q)
            if u is not None and u not in left:
                left.add(u)
                stack.append(u)
        for t in left:
            shift[fs[t], cs[t]] = 1.0
    return shift


class _Solver:
    """The latitude and longitude solves for given per-face conductivities."""

    def __init__(self, V, F, path):
        self.V, self.F, self.n = V, F, len(V)
        self.north, self.south = int(path[0]), int(path[-1])
        self.cot = _face_cot(V, F)
        self.shift = 2.0 * np.pi * _left_shift(F, path, len(V))
        self.poles = np.zeros(self.n, bool)
        self.poles[[self.north, self.south]] = True

    def _laplacian(self, i, j, w, keep):
        n = self.n
        i, j, w = i[keep], j[keep], w[keep]
        W = sp.csr_matrix((np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n))
        return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()

    def solve(self, c, c_phi=None):
        """``(u, φ)`` with conductivities ``c`` for the latitude and ``c_phi`` (None: skip, φ = None)."""
        F, n = self.F, self.n
        i, j, face, ki, kj, w = _edge_terms(F, self.cot, c)
        L = self._laplacian(i, j, w, np.ones(len(i), bool))
        free = np.flatnonzero(~self.poles)
        u = np.zeros(n)
        u[self.south] = 1.0
        A = L[free][:, free].tocsc()
        u[free] = splu(A).solve(-(L[free][:, [self.south]] @ np.ones(1)))
        if c_phi is None:
            return u, None
        if c_phi is not c:
            i, j, face, ki, kj, w = _edge_terms(F, self.cot, c_phi)
        # longitude: edges to the poles dropped, jump across the date line
        keep = ~(self.poles[i] | self.poles[j])
        Lp = self._laplacian(i, j, w, keep)
        si, sj = self.shift[face, ki], self.shift[face, kj]
        ww = w[keep]
        dj = (sj - si)[keep]
        b = np.bincount(i[keep], ww * dj, minlength=n) + np.bincount(j[keep], -ww * dj, minlength=n)
        rest = free[1:]  # pinned: free[0] (φ is defined up to a constant)
        phi = np.zeros(n)
        phi[rest] = splu(Lp[rest][:, rest].tocsc()).solve(b[rest])
        return u, phi

    def kappa(self, u, phi):
        """Median over faces off the poles of |∇φ| / |∇u| (the Mercator slope of a conformal map)."""
        F, V = self.F, self.V
        off = ~self.poles[F].any(axis=1)
        Fo = F[off]
        pf = phi[Fo] + self.shift[off]
        g = []
        for vals in (u[Fo], pf):
            e1, e2 = V[Fo[:, 1]] - V[Fo[:, 0]], V[Fo[:, 2]] - V[Fo[:, 0]]
            d1, d2 = vals[:, 1] - vals[:, 0], vals[:, 2] - vals[:, 0]
            # gradient of the linear interpolant in the face plane
            g11, g12, g22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
            det = np.maximum(g11 * g22 - g12**2, 1e-300)
            a = (g22 * d1 - g12 * d2) / det
            b = (g11 * d2 - g12 * d1) / det
            grad = a[:, None] * e1 + b[:, None] * e2
            g.append(np.linalg.norm(grad, axis=1))
        ok = g[0] > 0
        return float(np.median(g[1][ok] / g[0][ok]))

    def sphere(self, u, phi, kappa, u0):
        theta = 2.0 * np.arctan(np.exp(np.clip(kappa * (u - u0), -700, 700)))
        theta[self.north], theta[self.south] = 0.0, np.pi
        return np.column_stack([np.sin(theta) * np.cos(phi), -np.sin(theta) * np.sin(phi), np.cos(theta)])


def _area_distortion(a3n: NDArray[np.float64], S: NDArray[np.float64], F: NDArray[np.int64]) -> float:
    s = triangle_areas(S, F)
    return float(np.abs(a3n - s / s.sum()).sum())


def zayer_curvilinear(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    poles: str = "symmetry",
    north: int = -1,
    south: int = -1,
    iterations: int = 8,
    gamma: float = 0.1,
    clamp: float = 1.5,
    plane: dict | None = None,
    allow_flips: bool = False,
) -> tuple[NDArray[np.float64], dict]:
    """Curvilinear spherical parameterization: date line, conformal (θ, φ), scalar quasi-harmonic area correction.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
        Closed genus 0, counter-clockwise seen from outside.
    poles : {'symmetry', 'principal_axis', 'vertices'}
        How the poles and the date line are chosen (module notes). Default 'symmetry'.
    north, south : int
        Pole vertex indices for ``poles = 'vertices'``.
    iterations : int
        Most scalar quasi-harmonic re-solves of the latitude (0 = the conformal
        curvilinear map). Default 8.
    gamma : float
        Exponent of the conductivity update ``c_T ← c_T ρ_T^γ``. Default 0.1.
    clamp : float
        Per-step bound of the update factor (``[1/clamp, clamp]``). Default 1.5.
    plane : dict, optional
        ``{"point", "normal"}`` of the symmetry plane (else computed when needed).
    allow_flips : bool, optional
        Return a map whose folded faces the repair could not untangle (else raise). Default False.

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Unit vectors.
    report : dict
        ``north``, ``south``, ``date_line_vertices``, ``poles``, ``plane``, ``kappa``, ``u0``,
        ``iterations_kept``, ``conformal`` (measures before the area stage), ``flips_unrepaired``,
        ``repaired``, ``flips`` (of the returned map; 0 unless the local repair failed).

    Raises
    ------
    ValueError
        On a bad ``poles`` / vertex index.
    FilterRuntimeError
        If a solve is singular or not finite, or folded faces remain and ``allow_flips`` is False.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if iterations < 0:
        raise ValueError(f"`iterations` must be >= 0, got {iterations}")
    path, info = choose_poles(V, F, poles=poles, north=north, south=south, plane=plane)
    solver = _Solver(V, F, path)
    a3 = triangle_areas(V, F)
    a3n = a3 / a3.sum()

    def evaluate(c, phi=None, kappa=None):
        try:
            u, phi_new = solver.solve(c, c if phi is None else None)
        except RuntimeError as exc:
            raise FilterRuntimeError(f"zayer_curvilinear: a solve failed ({exc}); degenerate triangles?") from None
        if phi is None:
            phi = phi_new
            if not np.isfinite(phi).all():
                raise FilterRuntimeError("zayer_curvilinear: the longitude solve is not finite (degenerate triangles?)")
            kappa = solver.kappa(u, phi)
        if not np.isfinite(u).all():
            raise FilterRuntimeError("zayer_curvilinear: the latitude solve is not finite (degenerate triangles?)")
        lo, hi = np.quantile(u, [0.01, 0.99])
        res = minimize_scalar(
            lambda u0: _area_distortion(a3n, solver.sphere(u, phi, kappa, u0), F),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-4 * (hi - lo + 1e-12)},
        )
        S = solver.sphere(u, phi, kappa, float(res.x))
        return S, float(res.fun), phi, kappa, float(res.x)

    c = np.ones(len(F))
    S, area, phi, kappa, u0 = evaluate(c)
    if flipped_faces(S, F).sum() > len(F) / 2:  # date line orientation came out reversed
        solver.shift = -solver.shift
        S, area, phi, kappa, u0 = evaluate(c)
    conformal = distortion(V, F, S)
    allowed = max(conformal["flips"], REPAIRABLE_FACES)
    kept = 0
    accepted = [(S, u0, 0)]
    for _ in range(iterations):
        s = triangle_areas(S, F)
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = (s / s.sum()) / a3n
        rho = np.where(np.isfinite(rho) & (rho > 0), rho, 1.0)
        c_new = c * np.clip(rho**gamma, 1.0 / clamp, clamp)
        T, area_t, _, _, u0_t = evaluate(c_new, phi, kappa)
        if area_t >= area or flipped_faces(T, F).sum() > allowed:
            break
        c, S, area, u0 = c_new, T, area_t, u0_t
        kept += 1
        accepted.append((S, u0, kept))
    # the best accepted iterate whose folded faces the local repair untangles; earlier
    # iterates (down to the conformal map) are the fallback
    flips0 = repaired = 0
    for S_try, u0_try, kept_try in reversed(accepted):
        flips0 = int(flipped_faces(S_try, F).sum())
        S_fix, remaining = repair_flips(S_try, F, max_rounds=80, patience=15) if flips0 else (S_try, 0)
        if remaining == 0 or kept_try == 0:
            S, u0, kept, repaired = S_fix, u0_try, kept_try, flips0 - remaining
            break
    flips = int(flipped_faces(S, F).sum())
    if flips and not allow_flips:
        raise FilterRuntimeError(
            f"zayer_curvilinear: {flips} faces stay folded after the local repair (allow_flips = true returns the map anyway)"
        )
    return S, {
        "north": info["north"],
        "south": info["south"],
        "date_line_vertices": int(len(path)),
        "poles": info["poles"],
        "plane": info["plane"],
        "kappa": kappa,
        "u0": u0,
        "iterations_kept": kept,
        "conformal": conformal,
        "flips_unrepaired": flips0,
        "repaired": repaired,
        "flips": flips,
    }


FILTER = FilterSpec(
    id="zayer_curvilinear",
    version=1,
    category="parameterization",
    summary="Baseline: Zayer-Rössl-Seidel 2006 curvilinear spherical parameterization (date line, θ/φ solves, "
    "scalar quasi-harmonic area correction).",
    params=(
        Choice(
            "poles",
            default="symmetry",
            choices=("symmetry", "principal_axis", "vertices"),
            doc="Pole / date-line rule: along the symmetry seam, the principal axis ends, or the given vertices.",
        ),
        Int("north", default=-1, min=-1, max=2**62, doc="North pole vertex index (poles = 'vertices')."),
        Int("south", default=-1, min=-1, max=2**62, doc="South pole vertex index (poles = 'vertices')."),
        Int(
            "iterations",
            default=8,
            min=0,
            max=100,
            doc="Most scalar quasi-harmonic latitude re-solves; stops when the area distortion stops falling "
            "(0 = the conformal curvilinear map).",
        ),
        Float("gamma", default=0.1, min=0.0, max=4.0, doc="Exponent of the per-face conductivity update."),
        Float("clamp", default=1.5, min=1.0, max=100.0, doc="Per-step bound of the conductivity update factor."),
        Bool(
            "allow_flips",
            default=False,
            doc="Return a map with faces the repair could not untangle (its report counts them) instead of failing.",
        ),
    ),
    produces=("sphere",),
    report=(
        "north",
        "south",
        "date_line_vertices",
        "poles",
        "kappa",
        "u0",
        "iterations_kept",
        "conformal",
        "flips_unrepaired",
        "repaired",
        "flips",
    ),
    preconditions=("closed_genus0",),
    references=(
        "R. Zayer, C. Rössl, H.-P. Seidel: Curvilinear spherical parameterization. Shape Modeling International (SMI) 2006.",
        "R. Zayer, C. Rössl, H.-P. Seidel: Setting the boundary free: a composite approach to surface "
        "parameterization. SGP 2005 (quasi-harmonic maps).",
    ),
    description=__doc__,
    example='[[node]]\nid = "zayer"\ntype = "zayer_curvilinear"\ninputs = ["mesh"]\nparams = { poles = "symmetry" }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    plane = mesh.meta.get("symmetry_plane")
    S, rep = zayer_curvilinear(mesh.vertices, mesh.faces, plane=plane, **p.kwargs())
    return mesh.with_attrs(vertex={"sphere": S}), rep
