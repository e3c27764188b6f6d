"""Global flip-free relaxation of a spherical map: projected Newton on a conformal + area energy.

The symmetry-based map keeps each half on its own hemisphere and corrects area locally,
so area cannot cross the seam or leave a squeezed limb. This stage improves the whole
sphere map at once. Per face, with ``M`` the 2×2 Jacobian surface triangle → sphere
triangle (the surface scaled so its area equals the chord area of the start) and
``J = det M``::

    E = Σ_T  c_T · |M|² / J^p  +  w · a_T · (J + 1/J)

``energy = "conformal"`` (default): ``p = 1`` (the MIPS energy σ1/σ2 + σ2/σ1, minimal
exactly for a similarity) with uniform weights ``c_T = 1/n_faces``, because the paper's
angle distortion is a mean over corners, not over area; ``energy = "stretch"``: ``p = 2``
(Praun–Hoppe's L2 stretch of the inverse map, Sander et al. 2001) with ``c_T = a_T``.
``a_T`` is the face's share of the surface area, as in the paper's area distortion;
``w = area_weight`` moves the minimiser from conformal (0) toward area-preserving (large).
The sphere triangle is the orthographic projection of the chord triangle onto the tangent
plane at its centroid direction, whose signed area is proportional to the translated
orientation determinant ``((b−a)×(c−a))·(a+b+c)``: the energy is infinite exactly where a
face flips, so a step that lowers it never folds a face. Rest triangles below
``rest_floor`` of the mean area are raised to it (slivers keep a finite barrier).

Solver: projected Newton. Each iteration builds the per-face 4×4 Hessians in ``M`` with
their negative eigenvalues clamped (the eigenvectors of an energy of the singular values
are known in closed form, :func:`toolkit.newton.grad_hess`), chains them to per-vertex tangent
coordinates and solves the sparse 2n×2n symmetric positive definite system (one
nested-dissection ordering and symbolic analysis, then one supernodal Cholesky per
iteration: :class:`toolkit.sparse.SymmetricFactor`); from ``COMPILED_MIN_FACES`` faces on,
the per-face work runs as one compiled pass (:mod:`toolkit.newton_kernels`, same formulas).
The solver is :mod:`toolkit.newton`; this filter sets up the energy's rest frames and weights.
The step is retracted by ``x/|x|``, capped at ``max_step`` per vertex and halved until every
face keeps a positive determinant and the energy decreases (Armijo); when no step size
works, the diagonal is shifted (Levenberg–Marquardt) and the solve repeated. First-order
descent (L-BFGS) stalls on exponentially squeezed limbs, where the energy is badly
conditioned; Newton's steps do not see that scaling.

Reweighting (``reweight`` rounds, iteratively reweighted least squares): the paper's measures
are means of absolute errors (angle, area share), the energy's terms grow like their squares;
after a round, every face's two weights are divided by its current errors and the energy
minimised again from the map, which moves the minimiser toward the absolute measures (on
most shared meshes one round lowers both; ``spherical_parameterize`` keeps it only where it
lowers their sum: docs/concepts/balance.md).

A map the stage cannot improve (the energy goes down by less than ``tol``) is returned
unchanged, with a note.

Signal metric (``signal = λ > 0``): the rest triangles are measured in ``I + λ S²`` instead of
the surface's own metric (``S``: the face's shape operator, from its vertex normals;
Sander et al. 2002's signal-specialized metric with the normals as the signal), so faces
where the surface bends ask for more sphere, across the bend; the map then samples the
surface better (its geometry images and remeshes are closer to it).

Coarse to fine (:func:`multilevel_relax`, Praun–Hoppe's order): a progressive mesh of the
surface (:mod:`toolkit.hierarchy`) is mapped at its coarsest level, then its collapses are
undone level by level, each re-inserted vertex placed strictly inside the kernel of its
spherical one-ring and moved by its own Newton steps, with Newton iterations of the same
energy as the mesh grows. Limbs that the single-level iteration opens only over hundreds of
barrier-limited steps are a few faces wide on the coarse levels, where they open at once.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import FilterRuntimeError, ParamError, PreconditionError
from toolkit.hierarchy import Hierarchy, build_hierarchy, compact, insert_vertices
from toolkit.mover import KernelMover
from toolkit.newton import (
    FLOOR_TOL,
    ProjectedNewton,
    RelaxWorkspace,
    corner_coefficients,
    face_energy,
    face_frames,
    grad_hess,
    rest_frames,
    vertex_frames,
)
from toolkit.params import Choice, Float, Int
from toolkit.registry import FilterSpec
from toolkit.topology import independent_sets, vertex_adjacency
from toolkit.triangles import sphere_dets, triangle_areas, unit, vertex_normals
from toolkit.validate import as_faces, as_vertices

__all__ = ["sphere_relax", "multilevel_relax", "relax_energy", "RelaxWorkspace", "PARAMS", "DEFAULTS", "FILTER"]

UNIT_TOLERANCE = 1e-6
ENERGIES = ("conformal", "stretch")
# the declaration is the one source of the defaults: the functions below take them
PARAMS = (
    Choice(
        "energy",
        default="conformal",
        choices=ENERGIES,
        doc="Shape term: 'conformal' = MIPS with uniform face weights (the paper's angle measure is a "
        "mean over corners); 'stretch' = Praun-Hoppe's L2 stretch, surface-area weighted.",
    ),
    Float(
        "area_weight",
        default=1.5,
        min=0.0,
        max=1000.0,
        doc="Weight w of the symmetric area term J + 1/J: 0 = shape term alone, "
        "larger = more area-preserving, less angle-preserving.",
    ),
    Int("iterations", default=50, min=0, max=1000, doc="Most Newton iterations (one sparse factorization each)."),
    Float(
        "time_budget", default=0.0, min=0.0, max=1e6, doc="Stop starting new iterations after this many seconds (0 = no limit)."
    ),
    Float(
        "tol",
        default=3e-3,
        min=0.0,
        max=1.0,
        doc="Stop when three (uncut) Newton steps in a row lower the energy by less than this fraction "
        "each of its excess over the lower bound (2 + 2 w for the conformal energy).",
    ),
    Int(
        "reweight",
        default=0,
        min=0,
        max=20,
        doc="Reweighting rounds after the first minimisation: each divides every face's weights by its "
        "current distortion and minimises again, toward the paper's mean absolute measures.",
    ),
    Float(
        "signal",
        default=0.0,
        min=0.0,
        max=1.0,
        doc="Weight λ of the normals' variation in the rest metric I + λ S² (S: the shape operator of the "
        "surface scaled to the sphere's area): 0 = the surface's own metric; larger = more sphere, "
        "stretched across the bend, where the surface curves (the map samples the surface better).",
    ),
)
DEFAULTS = {p.name: p.default for p in PARAMS}
# added to the per-face errors that divide the weights in a reweighting round (no infinite weights)
REWEIGHT_EPS = 0.05
# rest triangles below this fraction of the mean rest area are raised to it: the barrier of the
# tiniest slivers otherwise cuts the first Newton steps to a few thousandths
REST_FLOOR = 0.02
# the signal metric's largest eigenvalue: a crease between two faces, whose vertex normals turn by
# a right angle over one edge, must not take the whole sphere
SIGNAL_CAP = 1e3
# multilevel_relax: the coarsest level's size, Newton iterations per intermediate level, and the
# growth of the face count between two intermediate relaxations
MULTILEVEL_COARSE_FACES = 200
MULTILEVEL_LEVEL_ITERATIONS = 4
MULTILEVEL_GROWTH = 1.6
# levels up to this many faces are relaxed to convergence (the cheap ones, where the limbs open)
MULTILEVEL_FULL_FACES = 20_000
# Newton steps of the re-inserted vertices alone after each level's insertion
MULTILEVEL_LOCAL_SWEEPS = 4
# before each relaxation of a level, faces whose energy per weight passes HOT_FACTOR times the
# median get HOT_ROUNDS sweeps of local steps of their vertices and HOT_RINGS rings around them,
# in up to HOT_PASSES passes (_hot_repair)
HOT_FACTOR, HOT_ROUNDS, HOT_RINGS, HOT_PASSES = 100.0, 12, 1, 3


def relax_energy(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    sphere: NDArray[np.float64],
    *,
    energy: str = DEFAULTS["energy"],
    area_weight: float = DEFAULTS["area_weight"],
    rest_floor: float = REST_FLOOR,
    signal: float = DEFAULTS["signal"],
) -> float:
    """The energy :func:`sphere_relax` minimises (inf if a face flips), the surface scaled to ``sphere``'s chord area.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    sphere : (n_vertices, 3) float64
        Unit vectors.
    energy, area_weight, rest_floor, signal
        As in :func:`sphere_relax`.

    Returns
    -------
    float
        ``2 + 2 w`` for an isometry up to scale.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    S = np.asarray(sphere, np.float64)
    Dinv, Ws, Wa, p = _weights(V, F, S, energy=energy, area_weight=area_weight, rest_floor=rest_floor, signal=signal)
    _, P = face_frames(S, F)
    return float(face_energy(P @ Dinv, Ws, Wa, p).sum())


def _weights(V, F, S, *, energy: str, area_weight: float, rest_floor: float, signal: float = 0.0):
    """``D⁻¹``, the per-face weights of the shape and area terms and the exponent ``p`` of ``energy``."""
    if energy not in ENERGIES:
        raise ParamError(f"sphere_relax: `energy` must be one of {ENERGIES}, got {energy!r}")
    Dinv, A = _rest_setup(V, F, S, rest_floor, signal)
    share = A / A.sum()
    if energy == "conformal":
        return Dinv, np.full(len(F), 1.0 / len(F)), float(area_weight) * share, 1.0
    return Dinv, share, float(area_weight) * share, 2.0


def _rest_setup(V, F, S, rest_floor: float, signal: float = 0.0):
    """Rest frames of the surface scaled to the start's total chord area, in the signal metric if ``signal``."""
    scale = np.sqrt(triangle_areas(S, F).sum() / max(triangle_areas(V, F).sum(), 1e-300))
    Vs = V * scale
    mean = triangle_areas(Vs, F).mean()
    Dinv, A = rest_frames(Vs, F, rest_floor * mean)
    if signal > 0.0:
        Dinv, A = _signal_frames(Vs, F, Dinv, A, signal)
    return Dinv, A


def _signal_frames(Vs, F, Dinv, A, signal: float):
    """Rest frames and areas in the metric ``I + λ S²`` (Sander et al. 2002's signal-specialized
    metric with the normals as the signal), rescaled to the surface's total area.

    ``S`` is each face's shape operator in its rest frame: the derivative of the linearly
    interpolated vertex normals, symmetrised. A piecewise-linear rebuild from samples misses
    the surface by its curvature times the sample spacing squared, so where the normals turn
    fast the map should give the surface more sphere (denser samples); the metric does that
    across the bend only (a cylinder's samples tighten around it, not along it).
    """
    N = vertex_normals(Vs, F)
    a, b, c = (np.take(Vs, F[:, k], axis=0) for k in range(3))
    u1 = unit(b - a)
    e2 = c - a
    u2 = unit(e2 - np.einsum("ij,ij->i", e2, u1)[:, None] * u1)
    dN = np.stack([N[F[:, 1]] - N[F[:, 0]], N[F[:, 2]] - N[F[:, 0]]], axis=2) @ Dinv  # (f, 3, 2)
    Sh = np.stack([u1, u2], axis=1) @ dN  # (f, 2, 2) in the rest frame's axes
    k, Q = np.linalg.eigh(0.5 * (Sh + Sh.transpose(0, 2, 1)))
    g = np.minimum(1.0 + signal * k * k, SIGNAL_CAP)
    g[~np.isfinite(g)] = 1.0
    Ag = A * np.sqrt(g[:, 0] * g[:, 1])
    s = np.sqrt(Ag.sum() / A.sum())
    # rest coordinates y = G^½ x: D⁻¹ becomes D⁻¹ G^-½ (G^-½ = Q diag(g^-½) Qᵀ), then rescaled
    Gmh = np.einsum("fij,fkj,fj->fik", Q, Q, 1.0 / np.sqrt(g))
    return (Dinv @ Gmh) * s, Ag / (s * s)


def _check_sphere(S: NDArray[np.float64], F: NDArray[np.int64], n: int) -> NDArray[np.float64]:
    if S.shape != (n, 3) or not np.isfinite(S).all():
        raise PreconditionError(f"sphere_relax: sphere must be a finite ({n}, 3) array, got shape {S.shape}")
    off = int((~(np.abs(np.linalg.norm(S, axis=1) - 1.0) <= UNIT_TOLERANCE)).sum())
    if off:
        raise PreconditionError(f"sphere_relax: {off} of {n} sphere points are off the unit sphere")
    S = S / np.linalg.norm(S, axis=1, keepdims=True)
    flips = int((~(sphere_dets(S, F) > 0)).sum())
    if flips:
        raise PreconditionError(
            f"sphere_relax: {flips} of {len(F)} faces are flipped or degenerate in the input "
            "sphere map; not a bijective parameterization"
        )
    return S


def sphere_relax(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    sphere: NDArray[np.float64],
    *,
    energy: str = DEFAULTS["energy"],
    area_weight: float = DEFAULTS["area_weight"],
    iterations: int = DEFAULTS["iterations"],
    time_budget: float = DEFAULTS["time_budget"],
    tol: float = DEFAULTS["tol"],
    rest_floor: float = REST_FLOOR,
    max_step: float = 0.5,
    reweight: int = DEFAULTS["reweight"],
    signal: float = DEFAULTS["signal"],
    workspace: RelaxWorkspace | None = None,
    fixed: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.float64], dict]:
    """Minimise the blended stretch energy over the sphere map by flip-free projected Newton.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions (any units; the surface is rescaled to the start's chord area).
    faces : (n_faces, 3) int64
        Counter-clockwise seen from outside.
    sphere : (n_vertices, 3) float64
        A bijective start: unit vectors (within 1e-6), every face determinant > 0.
    energy : {'conformal', 'stretch'}, optional
        The shape term (see the module notes). Default 'conformal'.
    area_weight : float, optional
        ``w`` >= 0: 0 is the shape term alone, larger values preserve area more. Default 1.5.
    iterations : int, optional
        Most Newton iterations (each one sparse factorization). Default 50.
    time_budget : float, optional
        Stop starting new iterations after this many seconds (0: no limit).
    tol : float, optional
        Stop when three iterations in a row take at least half the Newton step and lower the
        energy by less than this fraction each of its excess over the lower bound (2 + 2 w for
        the conformal energy). Default 3e-3.
    rest_floor : float, optional
        Rest triangles smaller than this fraction of the mean area are raised to it (slivers
        keep a finite, well-defined barrier, and their barrier does not cut every Newton step
        short). Default ``REST_FLOOR`` (0.02).
    max_step : float, optional
        Largest tangent displacement of any vertex in one step (unit sphere). Default 0.5.
    reweight : int, optional
        Reweighting rounds after the first minimisation (iteratively reweighted least
        squares, :func:`_reweighted`); each starts from the last map. Default 0.
    signal : float, optional
        λ >= 0 of the rest metric ``I + λ S²`` (:func:`_signal_frames`): 0 (default) is the
        surface's own metric; larger values give the map more room where the surface bends,
        across the bend, so its samples rebuild the surface more closely.
    workspace : RelaxWorkspace, optional
        Reused by calls on the same triangulation (a continuation over several area
        weights): the sparsity pattern and symbolic factorization are then built once.
    fixed : (n_vertices,) bool, optional
        Vertices held where ``sphere`` puts them (pinned landmarks); the others are relaxed.

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Unit vectors, every face determinant > 0; the input when the energy did not go down by
        at least ``tol`` of its excess over the lower bound.
    report : dict
        ``energy_before``, ``energy_after`` (the first round's energy, with the given weights),
        ``iterations_done`` (all rounds), ``converged`` (the last round), ``seconds``,
        ``history`` (per accepted iteration: energy of its round, step fraction, diagonal
        shift used), ``rounds`` (per round: energy before and after, iterations, converged),
        ``first_round`` (the map after the first round), ``notes`` (list of str).

    Raises
    ------
    ParamError
        For an out-of-range option.
    PreconditionError
        If ``sphere`` has the wrong shape, points off the unit sphere or flipped faces (the
        message names the count).
    """
    t0 = time.perf_counter()
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    n = len(V)
    for name, val, lo in (
        ("area_weight", area_weight, 0.0),
        ("iterations", iterations, 0),
        ("time_budget", time_budget, 0.0),
        ("tol", tol, 0.0),
        ("rest_floor", rest_floor, 0.0),
        ("reweight", reweight, 0),
        ("signal", signal, 0.0),
    ):
        if not np.isfinite(val) or val < lo:
            raise ParamError(f"sphere_relax: `{name}` must be a finite number >= {lo}, got {val!r}")
    if not max_step > 0:
        raise ParamError(f"sphere_relax: `max_step` must be > 0, got {max_step!r}")
    S0 = _check_sphere(np.asarray(sphere, np.float64), F, n)
    if fixed is not None:
        fixed = np.asarray(fixed)
        if fixed.shape != (n,) or fixed.dtype != np.bool_:
            raise ParamError(f"sphere_relax: `fixed` must be a ({n},) bool mask, got {fixed.dtype} {fixed.shape}")
    Dinv, Ws, Wa, pw = _weights(V, F, S0, energy=energy, area_weight=area_weight, rest_floor=rest_floor, signal=signal)
    if workspace is None:
        workspace = RelaxWorkspace(F, n)
    else:
        workspace.check(F, n)
    newton = ProjectedNewton(F, n, Dinv, pw, max_step, workspace)
    deadline = t0 + time_budget if time_budget else None
    S, rnd = newton.minimise(S0, Ws, Wa, int(iterations), tol, deadline, fixed)
    notes, rounds = list(rnd["notes"]), [rnd]
    E0, E = rnd["energy_before"], rnd["energy_after"]
    if rnd["iterations_done"] == 0 or E0 - E <= tol * (E0 - rnd["energy_floor"]) + FLOOR_TOL * rnd["energy_floor"]:
        notes.append(f"the energy went down by less than tol ({E0:.6g} -> {E:.6g}): the input map is kept")
        S, rnd["energy_after"], rnd["iterations_done"] = S0, E0, 0
    first = S
    if rnd["iterations_done"]:
        for _ in range(int(reweight)):
            if deadline is not None and time.perf_counter() > deadline:
                notes.append(f"time budget ({time_budget:g} s) spent before reweighting round {len(rounds)}")
                break
            Ws, Wa = _reweighted(newton, S, Ws, Wa)
            S, rnd = newton.minimise(S, Ws, Wa, int(iterations), tol, deadline, fixed)
            notes.extend(f"reweighting round {len(rounds)}: {m}" for m in rnd["notes"])
            rounds.append(rnd)
    last = rounds[-1]
    return S, {
        "first_round": first,
        "energy_before": E0,
        "energy_after": rounds[0]["energy_after"],
        "iterations_done": sum(r["iterations_done"] for r in rounds),
        "converged": last["converged"],
        "seconds": time.perf_counter() - t0,
        "history": [h for r in rounds for h in r["history"]],
        "rounds": [{k: r[k] for k in ("energy_before", "energy_after", "iterations_done", "converged")} for r in rounds],
        "notes": notes,
    }


def _local_newton(
    V,
    F,
    S,
    movers,
    *,
    sweeps: int,
    energy: str = DEFAULTS["energy"],
    area_weight: float = DEFAULTS["area_weight"],
    rest_floor: float = REST_FLOOR,
    max_step: float = 0.5,
    weights: tuple | None = None,
    **_,
):
    """Newton steps of the vertices ``movers`` alone (no two share a face), the others fixed.

    With the others fixed the energy splits into one term per mover (its star), so each mover
    takes its own 2×2 Newton step (its block of the projected Hessian), halved until its
    star's energy decreases, which keeps every face of the star positive (the energy is
    infinite on a flipped face). ``S`` is the level's map, updated in place. ``weights``:
    :func:`_weights` of ``F`` computed before (a part of a mesh keeps the whole mesh's scale).
    """
    n = len(V)
    if weights is None:
        weights = _weights(V, F, S, energy=energy, area_weight=area_weight, rest_floor=rest_floor)
    Dinv, Ws, Wa, pw = weights
    faces, corner, counts = KernelMover(F, n).pairs(movers)
    owner = np.repeat(np.arange(len(movers)), counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    Fs, Ds, ws, wa = F[faces], Dinv[faces], Ws[faces], Wa[faces]
    # ∂vec(M)/∂u_c for the mover's corner c: M = Σ_k u_k C_kᵀ, C = corner coefficients of D⁻¹
    C = corner_coefficients(Ds)[np.arange(len(faces)), corner]  # (m, 2)
    Bc = np.zeros((len(faces), 4, 2))
    Bc[:, 0:2, 0], Bc[:, 2:4, 1] = C, C

    def star_energy(X, sel):
        _, P = face_frames(X, Fs[sel])
        return face_energy(P @ Ds[sel], ws[sel], wa[sel], pw)

    for _ in range(sweeps):
        T = vertex_frames(S[movers])
        Ef, P = face_frames(S, Fs)
        chain = Bc @ (Ef @ T[owner])  # (m, 4, 2)
        gM, HM = grad_hess(P @ Ds, ws, wa, pw)
        gb = np.zeros((len(movers), 2))
        Hb = np.zeros((len(movers), 2, 2))
        np.add.at(gb, owner, (gM[:, None, :] @ chain)[:, 0])
        np.add.at(Hb, owner, chain.transpose(0, 2, 1) @ HM @ chain)
        tr = np.maximum(Hb[:, 0, 0] + Hb[:, 1, 1], 1e-300)
        Hb[:, 0, 0] += 1e-8 * tr
        Hb[:, 1, 1] += 1e-8 * tr
        d = -np.linalg.solve(Hb, gb[:, :, None])[:, :, 0]
        step = np.einsum("nij,nj->ni", T, d)
        big = np.linalg.norm(step, axis=1)
        step *= np.minimum(1.0, max_step / np.maximum(big, 1e-300))[:, None]
        e_now = np.add.reduceat(star_energy(S, slice(None)), starts)
        alpha = np.ones(len(movers))
        todo = np.isfinite(step).all(axis=1)
        done = np.zeros(len(movers), bool)
        X = S.copy()
        for _ls in range(12):
            if not todo.any():
                break
            X[movers[todo]] = unit(S[movers[todo]] + alpha[todo, None] * step[todo])
            pair = todo[owner]
            e = np.full(len(faces), np.inf)
            e[pair] = star_energy(X, pair)
            ok = todo & (np.add.reduceat(e, starts) < e_now)
            done |= ok
            todo &= ~ok
            alpha[todo] *= 0.5
        S[movers[done]] = X[movers[done]]
    return S


def _hot_repair(
    V,
    F,
    S,
    *,
    energy: str = DEFAULTS["energy"],
    area_weight: float = DEFAULTS["area_weight"],
    rest_floor: float = REST_FLOOR,
    max_step: float = 0.5,
    **_,
) -> int:
    """Local Newton sweeps around the faces whose energy density passes ``HOT_FACTOR`` times the median.

    A vertex re-inserted next to a degenerate surface triangle can land where its kernel is a
    sliver: a few faces then hold as much energy as the rest of the mesh, and their barrier
    cuts every global Newton step to a few thousandths. The vertices of those faces and their
    rings take ``HOT_ROUNDS`` Gauss-Seidel sweeps of their own steps, one independent set at a
    time (on the part of the mesh they touch, in the whole mesh's scale), over up to
    ``HOT_PASSES`` passes that find the hot faces again. ``S`` is updated in place. Returns the
    most hot faces a pass found.
    """
    weights = _weights(V, F, S, energy=energy, area_weight=area_weight, rest_floor=rest_floor)
    Dinv, Ws, Wa, pw = weights
    found = 0
    _, P = face_frames(S, F)
    density = face_energy(P @ Dinv, Ws, Wa, pw) / (Ws + Wa)
    limit = HOT_FACTOR * np.median(density)
    for _ in range(HOT_PASSES):
        hot = density > limit
        if not hot.any():
            break
        found = max(found, int(hot.sum()))
        near = np.zeros(len(V), bool)
        near[F[hot]] = True
        for _ in range(HOT_RINGS):
            near[F[near[F].any(axis=1)]] = True
        part = np.flatnonzero(near[F].any(axis=1))
        ids = np.unique(F[part])
        local = np.full(len(V), -1, np.int64)
        local[ids] = np.arange(len(ids))
        Fp = local[F[part]]
        Sp = S[ids]
        sets = independent_sets(vertex_adjacency(Fp, len(ids)), near[ids])
        sub = tuple(w[part] for w in weights[:3]) + (pw,)
        for _ in range(HOT_ROUNDS):  # Gauss-Seidel sweeps, one independent set at a time
            for movers in sets:
                Sp = _local_newton(V[ids], Fp, Sp, movers, sweeps=1, max_step=max_step, weights=sub)
        S[ids] = Sp
        _, P = face_frames(Sp, Fp)  # only the part's faces changed
        density[part] = face_energy(P @ sub[0], sub[1], sub[2], pw) / (sub[1] + sub[2])
    return found


def multilevel_relax(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    coarse_map: Callable[[NDArray[np.float64], NDArray[np.int64]], NDArray[np.float64]],
    *,
    start: NDArray[np.float64] | None = None,
    coarse_faces: int = MULTILEVEL_COARSE_FACES,
    level_iterations: int = MULTILEVEL_LEVEL_ITERATIONS,
    growth: float = MULTILEVEL_GROWTH,
    full_faces: int = MULTILEVEL_FULL_FACES,
    local_sweeps: int = MULTILEVEL_LOCAL_SWEEPS,
    hierarchy: Hierarchy | None = None,
    **relax,
) -> tuple[NDArray[np.float64], dict]:
    """Coarse-to-fine :func:`sphere_relax`: map a progressive mesh's coarsest level, then undo its levels.

    The mesh is collapsed to about ``coarse_faces`` faces (:func:`toolkit.hierarchy.build_hierarchy`),
    the coarse mesh (its vertices a subset of the input's, in the input's order) is mapped by
    ``coarse_map(vertices, faces)``, and its levels are undone one by one: every re-inserted
    vertex goes strictly inside the kernel of its spherical one-ring
    (:func:`toolkit.hierarchy.insert_vertices`), so each level's map is flip-free by
    construction, and once the mesh has grown ``growth`` times since the last relaxation,
    ``level_iterations`` Newton iterations of the same energy relax it, after a local repair of
    its hot spots (:func:`_hot_repair`: faces next to degenerate surface triangles whose barrier
    would cut every global step). A squeezed limb opens
    on the coarse levels, where few faces span it, instead of crawling open over the fine
    mesh's iterations. The finest level then runs :func:`sphere_relax` with ``relax`` (its
    keyword options: energy, weights, iterations, reweighting, workspace).

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
        Closed genus 0, counter-clockwise.
    coarse_map : callable
        ``(vertices, faces) -> sphere``: a flip-free unit map of the coarsest level.
    start : (n_vertices, 3) float64, optional
        A flip-free map of the input (the single-level start): the result is checked against
        it, and where the coarse-to-fine path fails (a vertex with no kernel step) it is
        relaxed single-level instead.
    coarse_faces, level_iterations, growth, full_faces
        The coarsest level's size, the Newton iterations per intermediate relaxation, the
        growth of the face count between them, and the largest level relaxed to convergence
        (with ``relax``'s iterations) instead.
    hierarchy : Hierarchy, optional
        A hierarchy of ``faces`` built before.

    Returns
    -------
    sphere, report
        As :func:`sphere_relax` (its ``time_budget`` counts from this call's start, across the
        levels); the report adds ``levels`` (per relaxed level: faces,
        iterations, seconds) and ``multilevel`` (False where the single-level fall-back ran).
        ``energy_before`` is the energy of ``start`` when given.
    """
    t0 = time.perf_counter()
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    n = len(V)
    h = build_hierarchy(V, F, coarse_faces=coarse_faces) if hierarchy is None else hierarchy
    t_build = time.perf_counter() - t0
    if not h.levels:
        if start is None:
            raise ParamError("multilevel_relax: the mesh has no coarser level and no `start` was given")
        S, rep = sphere_relax(V, F, start, **relax)
        return S, rep | {"levels": [], "multilevel": False}
    depth = len(h.levels)
    Fc, ids = compact(h.coarse_faces, h.active(depth))
    S = np.zeros((n, 3))
    t = time.perf_counter()
    try:
        S[ids] = _check_sphere(np.asarray(coarse_map(V[ids], Fc), np.float64), Fc, len(ids))
    except (FilterRuntimeError, PreconditionError) as exc:
        if start is None:
            raise
        S, rep = sphere_relax(V, F, start, **relax)
        rep["notes"] = [f"coarse-to-fine: the coarsest level was not mapped ({exc}); relaxed single-level"] + rep["notes"]
        return S, rep | {"levels": [], "multilevel": False}
    levels = [{"faces": len(Fc), "iterations": None, "seconds": time.perf_counter() - t}]
    level_relax = {k: relax[k] for k in ("energy", "area_weight", "rest_floor", "max_step", "tol") if k in relax}
    budget = float(relax.get("time_budget", 0.0) or 0.0)

    def left() -> float:
        """What is left of ``relax``'s time budget for the next relaxation (0: no budget; spent: a
        sliver, so it stops before its first iteration)."""
        return max(budget - (time.perf_counter() - t0), 1e-9) if budget else 0.0

    fine = h.coarse_faces
    relaxed_at = len(fine)
    notes: list[str] = []
    for d in range(depth, 0, -1):
        level = h.levels[d - 1]
        fine = level.undo(fine)
        failed = insert_vertices(S, fine, level)
        alive = h.active(d - 1)
        if local_sweeps and not failed.size:
            Fl, ids = compact(fine, alive)
            local = np.full(n, -1, np.int64)
            local[ids] = np.arange(len(ids))
            S[ids] = _local_newton(V[ids], Fl, S[ids], local[level.removed], sweeps=local_sweeps, **level_relax)
        if failed.size or not (sphere_dets(S, fine) > 0).all():
            notes.append(
                f"coarse-to-fine: {failed.size} re-inserted vertices found no kernel step at level {d}; "
                "relaxed single-level instead"
            )
            if start is None:
                raise FilterRuntimeError(notes[-1])
            S, rep = sphere_relax(V, F, start, **relax)
            rep["notes"] = notes + rep["notes"]
            return S, rep | {"levels": levels, "multilevel": False}
        if d > 1 and len(fine) >= growth * relaxed_at and level_iterations > 0:
            t = time.perf_counter()
            Fl, ids = compact(fine, alive)
            its = relax.get("iterations", 50) if len(fine) <= full_faces else level_iterations
            Sl = S[ids]
            _hot_repair(V[ids], Fl, Sl, **level_relax)
            Sl, r = sphere_relax(V[ids], Fl, Sl, iterations=its, time_budget=left(), **level_relax)
            S[ids] = Sl
            relaxed_at = len(fine)
            levels.append(
                {
                    "faces": len(fine),
                    "iterations": r["iterations_done"],
                    "energy_before": r["energy_before"],
                    "energy_after": r["energy_after"],
                    "seconds": time.perf_counter() - t,
                }
            )
    t = time.perf_counter()
    _hot_repair(V, F, S, **level_relax)
    S, rep = sphere_relax(V, F, S, **(relax | {"time_budget": left()}))
    levels.append({"faces": len(F), "iterations": rep["iterations_done"], "seconds": time.perf_counter() - t})
    if start is not None:
        kw = {k: relax[k] for k in ("energy", "area_weight", "rest_floor") if k in relax}
        rep["energy_before"] = relax_energy(V, F, start, **kw)
    rep["notes"] = notes + rep["notes"]
    rep["seconds"] = time.perf_counter() - t0
    return S, rep | {"levels": levels, "multilevel": True, "hierarchy_seconds": t_build}


def _reweighted(newton: ProjectedNewton, S: NDArray[np.float64], Ws: NDArray[np.float64], Wa: NDArray[np.float64]):
    """Face weights divided by the current per-face distortions (iteratively reweighted least squares).

    The paper's measures are means of absolute errors (angle, area share), while the energy's
    terms grow like their squares near a similarity: dividing each term by its face's current
    error, ``√(MIPS − 2)`` for the shape and ``|log J|`` for the area (plus ``REWEIGHT_EPS``),
    makes the next minimiser approach the absolute (L1) measures. Each term's total weight is kept.
    """
    _, P = face_frames(S, newton.F)
    M = P @ newton.Dinv
    J = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    shape = np.sqrt(np.maximum((M * M).sum(axis=(1, 2)) / J - 2.0, 0.0)) + REWEIGHT_EPS
    area = np.abs(np.log(J)) + REWEIGHT_EPS
    ws, wa = Ws / shape, Wa / area
    return ws * (Ws.sum() / ws.sum()), wa * (Wa.sum() / wa.sum()) if Wa.sum() > 0 else Wa


FILTER = FilterSpec(
    id="sphere_relax",
    version=1,
    category="parameterization",
    summary="Global flip-free relaxation of a sphere map: projected Newton on a conformal + area energy.",
    params=PARAMS,
    requires=("sphere",),
    produces=("sphere",),
    report=("energy_before", "energy_after", "iterations_done", "converged", "rounds", "notes"),
    references=(
        "E. Praun, H. Hoppe: Spherical parametrization and remeshing. SIGGRAPH 2003. doi:10.1145/882262.882276",
        "P. V. Sander, J. Snyder, S. J. Gortler, H. Hoppe: Texture mapping progressive meshes. SIGGRAPH 2001. "
        "doi:10.1145/383259.383307",
        "P. V. Sander, S. J. Gortler, J. Snyder, H. Hoppe: Signal-specialized parametrization. EGWR 2002.",
        "J. Teran, E. Sifakis, G. Irving, R. Fedkiw: Robust quasistatic finite elements and flesh simulation. "
        "SCA 2005 (projected Newton). doi:10.1145/1073368.1073394",
        "B. Smith, F. De Goes, T. Kim: Analytic eigensystems for isotropic distortion energies. ACM TOG 38(1), 2019. "
        "doi:10.1145/3241041",
    ),
    description=__doc__,
    example='[[node]]\nid = "relax"\ntype = "sphere_relax"\ninputs = ["param"]\nparams = { area_weight = 0.5 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    # the engine has checked `requires`: the input carries a sphere
    S, rep = sphere_relax(mesh.vertices, mesh.faces, mesh.vertex_attrs["sphere"], **p.kwargs())
    out = mesh.with_attrs(vertex={"sphere": S})
    return out, {k: rep[k] for k in FILTER.report}
