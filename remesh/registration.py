"""Non-rigid, flip-free registration of one sphere map onto another: B → sphere → A made as rigid as it can be.

Two shapes A and B mapped onto the unit sphere (and aligned, :mod:`remesh.align`) are in
correspondence through the sphere: B's vertex i goes to the point ``φ_A(s_i)`` of A's surface
over its sphere point ``s_i`` (A's sphere triangle holding ``s_i``, its projective barycentric
coordinates, A's vertex positions). A rotation only matches the spheres up to where the two
parameterizations differ; :func:`register_map` moves B's sphere points so that the composed map
B → A is as close to an isometry as the two surfaces allow, after Schmidt et al.'s surface maps
(2019, 2023) without the overlay: each face of B with sphere corners ``s_a, s_b, s_c`` is sent to
the triangle ``T = (φ_A(s_a), φ_A(s_b), φ_A(s_c))`` of R³, and its energy is a distortion of
the linear map ``M`` (3×2) from B's rest triangle onto ``T``, through its signed singular values
(``σ2 < 0`` where ``T`` is mirrored against A's outward normal),

    E_f = w_f · ( ½ (σ1 − σ2)² + ½ β (σ1 + σ2 − 2)² ),

``w_f`` the face's share of B's area, B scaled to A's surface area: a shear term (zero for a
similarity) and ``β = scale_weight`` times a scale term. ``β = 1`` is the as-rigid-as-possible
energy ``Σ (σ_i − 1)²``; below 1 a face that grew or shrank uniformly costs less than one
that was sheared (between ARAP and the as-similar-as-possible energy, ``β = 0``, which on a
closed surface leaves the map free to slide conformally, so keep ``β > 0``).

Within one of A's sphere triangles ``φ_A`` is a smooth (projective) function of ``s``, so its
derivative on the tangent plane is known in closed form (:func:`surface_lookup`). The energy of
a face depends on the signed singular values of ``M`` only, so its Hessian in ``M`` has a
closed-form eigensystem (Smith, De Goes, Kim 2019), clamped at zero; chained through ``dφ_A``
to the two tangent coordinates per vertex it gives a projected Newton step on the pattern of
:class:`toolkit.newton.HessianPattern`, one supernodal Cholesky per step
(:class:`toolkit.sparse.SymmetricFactor`), with a Levenberg–Marquardt shift. The step is retracted
by ``x/|x|``, capped per vertex and halved until every face of B's sphere keeps a positive
orientation determinant ``((b−a)×(c−a))·(a+b+c)`` and the energy decreases (Armijo): every
iterate is a bijective map. The distortion of the surface map has no barrier against a sphere
face collapsing (a collapsed face is a finite ARAP cost), so a small multiple (``barrier``) of
``sphere_relax``'s conformal energy of B's sphere map against its start is added: infinite at a
flip, it makes the Newton step itself steer around collapsing faces instead of the line search
cutting every step short. Vertices of ``fixed`` (landmarks) do not move.

Coarse to fine (``smoothing``): the energy can first be minimised against A's and B's surfaces
smoothed by the heat flow (:func:`smoothed`), then against the surfaces themselves.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from remesh.locate import SphereLocator
from toolkit.errors import ParamError, PreconditionError
from toolkit.newton import (
    ProjectedNewton,
    RelaxWorkspace,
    corner_coefficients,
    face_frames,
    flip_free_search,
    newton_direction,
    rest_frames,
    svd2,
    vertex_frames,
)
from toolkit.operators import cotan_laplacian
from toolkit.sparse import SymmetricFactor, lu_solve
from toolkit.triangles import sphere_dets, triangle_areas, unit, vertex_normals

__all__ = ["register_map", "registration_energy", "surface_lookup", "smoothed", "SCALE_WEIGHT", "SMOOTHING"]

# the Levenberg-Marquardt shift λ · (mean diagonal): its range, its growth after a cut step
# (below STEP_SMALL of the Newton step) and its shrinking after a full one
DAMPING_MIN, DAMPING_MAX, STEP_SMALL = 1e-6, 1e3, 0.1
# three iterations in a row that lower the energy by less than ``tol`` of itself stop a level
PATIENCE = 3
# rest triangles below this fraction of B's mean face area are raised to it (slivers keep a finite energy)
REST_FLOOR = 0.02
# the default β: a face's uniform growth costs half as much as a shear of the same size
SCALE_WEIGHT = 0.5
# the default coarse-to-fine schedule: heat-flow times (relative to the area) of the levels before
# the surfaces themselves; the smoothed surfaces' energy has fewer minima (a limb caught on the
# wrong side of another is freed while both are blobs)
SMOOTHING = (0.01, 0.001)
# the barrier's area term, relative to its shape term (sphere_relax's default balance)
BARRIER_AREA = 1.5


def surface_lookup(locator: SphereLocator, positions: NDArray[np.float64], points: NDArray[np.float64], hint=None):
    """A's surface over sphere points: positions (k, 3), their derivatives (k, 3, 3) wrt the point,
    the faces (k,) and barycentric coordinates (k, 3) that hold the points.

    ``φ(s) = Σ λ_i(s) x_i`` with the projective barycentric coordinates
    ``λ_i = s·n_i / s·N`` (``n_i`` the cross products of the sphere triangle's other two
    corners, ``N`` their sum), so ``dφ/ds = (Σ x_i n_iᵀ − φ Nᵀ) / s·N``: zero along ``s``,
    since ``φ`` depends on the direction only.
    """
    fi, bary = locator.locate(points, hint)
    Fa = locator.faces[fi]
    X = positions[Fa]  # (k, 3 corners, 3)
    Sa = locator.sphere[Fa]
    n = np.stack([np.cross(Sa[:, 1], Sa[:, 2]), np.cross(Sa[:, 2], Sa[:, 0]), np.cross(Sa[:, 0], Sa[:, 1])], axis=1)
    N = n.sum(axis=1)
    p = np.einsum("ki,kij->kj", bary, X)
    sN = np.einsum("kj,kj->k", points, N)
    D = (X.transpose(0, 2, 1) @ n - p[:, :, None] * N[:, None, :]) / sN[:, None, None]
    return p, D, fi, bary


def smoothed(vertices: NDArray[np.float64], faces: NDArray[np.int64], time: float) -> NDArray[np.float64]:
    """``vertices`` after one implicit step of the heat flow, ``(M + t L) X' = M X``, ``t = time ·`` the surface's area.

    The cotangent Laplacian ``L`` and the barycentric mass matrix ``M`` make the result depend on
    the surface, not on its triangulation, and ``t`` relative to the area on its size: two
    triangulations of one shape (or a shape and its scaled copy) are smoothed alike.
    """
    V = np.array(vertices, np.float64)
    if not time > 0:
        return V
    F = np.asarray(faces, np.int64)
    area = triangle_areas(V, F)
    mass = np.bincount(F.ravel(), np.repeat(area / 3.0, 3), minlength=len(V))
    A = sp.diags(mass) + (float(time) * area.sum()) * cotan_laplacian(V, F)
    return lu_solve(sp.csc_matrix(A), mass[:, None] * V)


def _rest(V: NDArray[np.float64], F: NDArray[np.int64], scale: float):
    """Corner coefficients (m, 3, 2), ``M = Σ_k p_k C_kᵀ``, of B's rest triangles scaled by ``scale``; their areas (m,)."""
    Vs = V * scale
    Dinv, area = rest_frames(Vs, F, REST_FLOOR * triangle_areas(Vs, F).mean())
    return corner_coefficients(Dinv), area


class _Problem:
    """The registration energy of one pair of surfaces (possibly smoothed) over B's sphere map."""

    def __init__(self, locator, Xa, Fa, Vb, Fb, beta, scale):
        self.locator, self.Xa, self.F, self.beta = locator, Xa, Fb, float(beta)
        self.Na = vertex_normals(Xa, Fa)
        self.C, area = _rest(Vb, Fb, scale)
        self.w = area / area.sum()
        self.hint = None

    def evaluate(self, S):
        """Energy, half its gradient in ``M`` per face (m, 3, 2) and the lookup (positions, derivatives, faces).

        ``M`` is written in an orthonormal frame ``E`` (3×2) of its image triangle's plane, oriented
        by A's outward normal there (A's vertex normals interpolated at the corners), and its
        signed singular values are those of the 2×2 ``EᵀM`` with rotations on both sides: a face
        whose image is mirrored has ``σ2 < 0`` and costs as much as it is far from every
        rotation, instead of nothing.
        """
        p, D, fi, bary = surface_lookup(self.locator, self.Xa, S, self.hint)
        normal = np.einsum("ki,kij->kj", bary, self.Na[self.locator.faces[fi]])
        P = p[self.F]  # (m, 3 corners, 3)
        M = P.transpose(0, 2, 1) @ self.C
        nA = normal[self.F].sum(axis=1)
        nT = np.cross(M[:, :, 0], M[:, :, 1])
        nf = unit(np.where((np.einsum("mi,mi->m", nT, nA) < 0)[:, None], -nT, nT) + 1e-300 * nA)
        e1 = M[:, :, 0] - np.einsum("mi,mi->m", M[:, :, 0], nf)[:, None] * nf
        e1 = unit(e1 + (np.linalg.norm(e1, axis=1) < 1e-300)[:, None] * np.cross(nf, np.eye(3)[np.argmin(np.abs(nf), axis=1)]))
        E = np.stack([e1, np.cross(nf, e1)], axis=2)  # (m, 3, 2)
        U, s1, s2, V = svd2((E.transpose(0, 2, 1) @ M).reshape(-1, 4))
        sig = np.stack([s1, s2], axis=1)  # signed: U, V rotations, σ2 < 0 where the image is mirrored
        Vt = V.transpose(0, 2, 1)
        shear, grow = sig[:, 0] - sig[:, 1], sig.sum(axis=1) - 2.0
        psi = np.stack([shear + self.beta * grow, -shear + self.beta * grow], axis=1)  # ∂Ψ/∂σ_i
        u = E @ U  # (m, 3, 2): the left singular vectors in space
        half = 0.5 * (u * psi[:, None, :]) @ Vt
        e = 0.5 * self.w * (shear**2 + self.beta * grow**2)
        self.frames = (u, sig, Vt.transpose(0, 2, 1), nf, psi)
        return float(e.sum()), half, (p, D, fi)

    def hessians(self):
        """Per-face projected Hessians (m, 6, 6) of the energy in ``vec(M)`` at the last :meth:`evaluate`.

        ``Ψ = ½ (σ1 − σ2)² + ½ β (σ1 + σ2 − 2)²`` is a function of the signed singular values, so
        its Hessian's eigenvectors are known (Smith, De Goes, Kim 2019): the two scalings
        ``(u1 v1ᵀ ± u2 v2ᵀ)/√2`` (eigenvalues 2β and 2), the flip ``(u2 v1ᵀ + u1 v2ᵀ)/√2`` (2),
        the twist ``(u2 v1ᵀ − u1 v2ᵀ)/√2`` (``(Ψ_1 + Ψ_2)/(σ1 + σ2)``) and the tilts out of the
        plane ``n v_iᵀ`` (``Ψ_i / σ_i``), each clamped at zero. Holding the rotation fixed instead
        (Gauss–Newton) gives the twist the eigenvalue 2: faces then resist turning, and a bend
        converges like the local-global iteration, slowly.
        """
        u, sig, v, nf, psi = self.frames
        t = sig.sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            twist = np.where(np.abs(t) > 1e-12, psi.sum(axis=1) / t, 0.0)
            tilt = np.where(np.abs(sig) > 1e-12, psi / sig, 0.0)

        def vec(a, b):
            return (a[:, :, None] * b[:, None, :]).reshape(-1, 6)

        d1, d2 = vec(u[:, :, 0], v[:, :, 0]), vec(u[:, :, 1], v[:, :, 1])
        a21, a12 = vec(u[:, :, 1], v[:, :, 0]), vec(u[:, :, 0], v[:, :, 1])
        r = np.sqrt(0.5)
        modes = np.stack(
            [(d1 + d2) * r, (d1 - d2) * r, (a21 - a12) * r, (a21 + a12) * r, vec(nf, v[:, :, 0]), vec(nf, v[:, :, 1])], axis=1
        )
        two = np.full(len(t), 2.0)
        lam = np.stack([2.0 * self.beta * np.ones(len(t)), two, twist, two, tilt[:, 0], tilt[:, 1]], axis=1)
        lam = np.maximum(lam, 0.0) * self.w[:, None]
        return (modes.transpose(0, 2, 1) * lam[:, None, :]) @ modes


def registration_energy(
    vertices_a: Any,
    faces_a: Any,
    sphere_a: Any,
    vertices_b: Any,
    faces_b: Any,
    sphere_b: Any,
    *,
    scale_weight: float = SCALE_WEIGHT,
    locator: SphereLocator | None = None,
) -> float:
    """The energy :func:`register_map` minimises, for B's map ``sphere_b`` (0 for an isometry B → A).

    Parameters as in :func:`register_map`.
    """
    Va, Fa, Sa, Vb, Fb, Sb = _arrays(vertices_a, faces_a, sphere_a, vertices_b, faces_b, sphere_b)
    loc = locator or SphereLocator(Sa, Fa)
    scale = np.sqrt(triangle_areas(Va, Fa).sum() / triangle_areas(Vb, Fb).sum())
    return _Problem(loc, Va, Fa, Vb, Fb, scale_weight, scale).evaluate(Sb)[0]


def _arrays(vertices_a, faces_a, sphere_a, vertices_b, faces_b, sphere_b):
    Va, Sa, Vb, Sb = (np.asarray(x, np.float64) for x in (vertices_a, sphere_a, vertices_b, sphere_b))
    Fa, Fb = np.asarray(faces_a, np.int64), np.asarray(faces_b, np.int64)
    for name, V, S, F in (("A", Va, Sa, Fa), ("B", Vb, Sb, Fb)):
        if V.ndim != 2 or V.shape[1] != 3 or S.shape != V.shape or F.ndim != 2 or F.shape[1] != 3 or not len(F):
            raise ParamError(
                f"registration: {name} needs (n, 3) vertices and sphere points and (m, 3) faces, "
                f"got {V.shape}, {S.shape}, {F.shape}"
            )
        if not (np.isfinite(V).all() and np.isfinite(S).all()) or F.min() < 0 or F.max() >= len(V):
            raise ParamError(f"registration: {name}'s arrays hold non-finite values or out-of-range face indices")
        flips = int((~(sphere_dets(S / np.linalg.norm(S, axis=1, keepdims=True), F) > 0)).sum())
        if flips:
            raise PreconditionError(f"registration: {flips} of {len(F)} faces of {name}'s sphere map are flipped")
    if not triangle_areas(Vb, Fb).sum() > 0 or not triangle_areas(Va, Fa).sum() > 0:
        raise ParamError("registration: a surface has no area")
    return Va, Fa, Sa / np.linalg.norm(Sa, axis=1, keepdims=True), Vb, Fb, Sb / np.linalg.norm(Sb, axis=1, keepdims=True)


class _Barrier:
    """``weight`` times the distortion of B's sphere map against its start (``sphere_relax``'s conformal
    energy with the start's tangent-plane triangles as rest): zero gradient at the start, infinite
    where a face flips, so the Newton system sees a face squeezed toward a flip."""

    def __init__(self, S0, F, weight, workspace):
        _, P0 = face_frames(S0, F)
        area = P0[:, 0, 0] * P0[:, 1, 1] - P0[:, 0, 1] * P0[:, 1, 0]
        self.newton = ProjectedNewton(F, len(S0), np.linalg.inv(P0), 1.0, 1.0, workspace)
        self.weight = float(weight)
        self.Ws = np.full(len(F), float(weight) / len(F))
        self.Wa = float(weight) * BARRIER_AREA * area / area.sum()

    def total(self, S):
        return self.newton.total(S, self.Ws, self.Wa)

    def system(self, S, T):
        return self.newton.system(S, T, self.Ws, self.Wa)[:2]


def _minimise(problem: _Problem, S, fixed, barrier: _Barrier, workspace, iterations, tol, max_step, deadline):
    """Projected Newton iterations on ``problem`` (plus ``barrier``) from ``S``, flip-free line search;
    the new map and the level's report."""
    F, n, pattern = problem.F, len(S), workspace.pattern

    def evaluate(X):
        e, r, look = problem.evaluate(X)
        return e, (e + barrier.total(X) if barrier.weight > 0 else e), r, look

    E0, Et, r, (_, D, fi) = evaluate(S)
    E = E0
    lam, small, done, notes, history = DAMPING_MIN, 0, 0, [], []
    for _ in range(int(iterations)):
        if deadline is not None and time.perf_counter() > deadline:
            notes.append(f"stopped by the time budget after {done} iterations")
            break
        problem.hint = fi
        T = vertex_frames(S)
        G = np.einsum("nij,njk->nik", D, T)  # (n, 3, 2): dφ per tangent coordinate
        if fixed is not None:
            G[fixed] = 0.0
        # ∂vec(M)[i, j] / ∂δ_k[a] = G_k[i, a] C_k[j]; vec in (i, j) order, δ in (k, a) order
        B = np.einsum("mkia,mkj->mijka", G[F], problem.C).reshape(len(F), 6, 6)
        wB = problem.w[:, None, None] * B
        g = np.bincount(pattern.dof.ravel(), 2.0 * (r.reshape(-1, 1, 6) @ wB).ravel(), minlength=2 * n)
        H = pattern.assemble(B.transpose(0, 2, 1) @ (problem.hessians() @ B))
        if barrier.weight > 0:
            gb, Hb = barrier.system(S, T)
            g, H = g + gb, H + Hb
        base = max(float(H[pattern.diag].mean()), 1e-300)
        if fixed is not None:
            g, H = barrier.newton.pinned(g, H, base, fixed)
        if workspace.factor is None:
            workspace.factor = SymmetricFactor(pattern.matrix(H, 0.0), block=2)
        accepted = False
        while True:
            d = newton_direction(workspace.factor, pattern, H, g, lam * base)
            if d is None or not float(g @ d) < 0:
                if lam >= DAMPING_MAX:
                    break
                lam = min(DAMPING_MAX, 10.0 * lam)
                continue
            slope = float(g @ d)
            step = np.einsum("nij,nj->ni", T, d.reshape(n, 2))
            big = float(np.sqrt((step * step).sum(axis=1)).max())

            def armijo(X, a, slope=slope, Et=Et):
                out = evaluate(X)
                return out if out[1] <= Et + 1e-4 * a * slope else None

            found = flip_free_search(S, step, min(1.0, max_step / big) if big > 0 else 1.0, F, armijo, fixed)
            if found is not None:
                X, alpha, (E1, Et1, r1, look1) = found
                accepted = True
            if accepted or lam >= DAMPING_MAX:
                break
            lam = min(DAMPING_MAX, 10.0 * lam)
        if not accepted:
            notes.append(f"line search found no decrease after {done} iterations; stopped")
            break
        S, Eprev, Etprev, E, Et, r, (_, D, fi) = X, E, Et, E1, Et1, r1, look1
        done += 1
        history.append((E, alpha, lam))
        lam = max(DAMPING_MIN, 0.1 * lam) if alpha >= 0.5 else min(DAMPING_MAX, 10.0 * lam) if alpha < STEP_SMALL else lam
        small = small + 1 if Etprev - Et <= tol * Eprev else 0  # measured on the registration energy, not the barrier's
        if small >= PATIENCE:
            break
    problem.hint = None
    return S, {"energy_before": E0, "energy_after": E, "iterations": done, "notes": notes, "history": history}


def register_map(
    vertices_a: Any,
    faces_a: Any,
    sphere_a: Any,
    vertices_b: Any,
    faces_b: Any,
    sphere_b: Any,
    *,
    fixed: NDArray[np.bool_] | None = None,
    scale_weight: float = SCALE_WEIGHT,
    barrier: float = 1e-3,
    smoothing: tuple[float, ...] = SMOOTHING,
    iterations: int = 100,
    tol: float = 1e-3,
    max_step: float = 0.1,
    time_budget: float = 0.0,
    locator: SphereLocator | None = None,
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """B's sphere map moved, flip-free, until B → sphere → A is as rigid (up to local scale) as it can be.

    Parameters
    ----------
    vertices_a, faces_a, sphere_a : arrays
        Shape A: positions (n_a, 3), faces (m_a, 3), flip-free unit sphere map (n_a, 3).
    vertices_b, faces_b, sphere_b : arrays
        Shape B likewise; ``sphere_b`` already aligned to A's (a rotation, landmarks).
    fixed : (n_b,) bool, optional
        B's vertices that keep their sphere points (landmarks).
    scale_weight : float, optional
        ``β`` >= 0: the price of a face's uniform scale relative to its shear (1: ARAP; 0: ASAP).
        Default ``SCALE_WEIGHT``.
    barrier : float, optional
        Weight of the start map's conformal distortion (infinite where a face of B's sphere
        flips): keeps the Newton steps away from collapsing faces; 0 leaves that to the line
        search alone. Default 1e-3.
    smoothing : tuple of int, optional
        Coarse to fine: the heat-flow times (relative to the area, :func:`smoothed`) of both
        surfaces for each level before the surfaces themselves; ``()``: the surfaces alone.
        Default ``SMOOTHING``.
    iterations : int, optional
        Most Newton iterations per level. Default 100.
    tol : float, optional
        A level stops after three iterations in a row lower the energy by less than this
        fraction of itself. Default 1e-3.
    max_step : float, optional
        Longest move of a vertex in one iteration (on the unit sphere). Default 0.1.
    time_budget : float, optional
        Stop starting iterations after this many seconds (0: no limit).
    locator : SphereLocator, optional
        A prebuilt locator of ``(sphere_a, faces_a)``.

    Returns
    -------
    sphere : (n_b, 3) float64
        B's new map: unit rows, every face's orientation determinant positive, ``fixed`` rows unchanged.
    report : dict
        ``energy_before``, ``energy_after`` (of the unsmoothed surfaces), ``iterations``
        (total), ``levels`` (per level: smoothing time, energies, iterations and ``history``, the
        energy, step size and damping of every iteration), ``flipped`` (0),
        ``fixed_moved`` (largest move of a fixed vertex: 0), ``seconds``, ``notes``.
    """
    t0 = time.perf_counter()
    Va, Fa, Sa, Vb, Fb, Sb = _arrays(vertices_a, faces_a, sphere_a, vertices_b, faces_b, sphere_b)
    for name, val in (("scale_weight", scale_weight), ("barrier", barrier), ("tol", tol), ("time_budget", time_budget)):
        if not np.isfinite(val) or val < 0:
            raise ParamError(f"registration: `{name}` must be a finite number >= 0, got {val!r}")
    if not max_step > 0 or int(iterations) < 0 or not all(np.isfinite(k) and k >= 0 for k in smoothing):
        raise ParamError("registration: `max_step` must be > 0, `iterations` and the `smoothing` times >= 0")
    if fixed is not None:
        fixed = np.asarray(fixed)
        if fixed.shape != (len(Vb),) or fixed.dtype != np.bool_:
            raise ParamError(f"registration: `fixed` must be a ({len(Vb)},) bool mask, got {fixed.dtype} {fixed.shape}")
        if not fixed.any():
            fixed = None
    loc = locator or SphereLocator(Sa, Fa)
    scale = np.sqrt(triangle_areas(Va, Fa).sum() / triangle_areas(Vb, Fb).sum())
    workspace = RelaxWorkspace(Fb, len(Vb))
    guard = _Barrier(Sb, Fb, barrier, workspace)
    deadline = t0 + time_budget if time_budget else None
    S = Sb.copy()
    levels, notes = [], []
    final = _Problem(loc, Va, Fa, Vb, Fb, scale_weight, scale)
    E_start = final.evaluate(S)[0]
    for heat in [float(k) for k in smoothing] + [0.0]:
        problem = final
        if heat:
            problem = _Problem(loc, smoothed(Va, Fa, heat), Fa, smoothed(Vb, Fb, heat), Fb, scale_weight, scale)
        S, rep = _minimise(problem, S, fixed, guard, workspace, iterations, tol, max_step, deadline)
        levels.append({"smoothing": heat} | {k: rep[k] for k in ("energy_before", "energy_after", "iterations", "history")})
        notes.extend(f"level {len(levels)}: {m}" for m in rep["notes"])
    moved = 0.0
    if fixed is not None:
        moved = float(np.abs(S[fixed] - Sb[fixed]).max())
        S[fixed] = np.asarray(sphere_b, np.float64)[fixed]  # bit for bit as given (no renormalisation)
    return S, {
        "energy_before": E_start,
        "energy_after": final.evaluate(S)[0],
        "iterations": sum(lv["iterations"] for lv in levels),
        "levels": levels,
        "flipped": int((~(sphere_dets(S, Fb) > 0)).sum()),
        "fixed_moved": moved,
        "seconds": time.perf_counter() - t0,
        "notes": notes,
    }
