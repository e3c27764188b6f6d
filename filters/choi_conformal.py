"""Choi, Lam and Lui's linear spherical conformal map (FLASH, 2015): a baseline for the conformal end.

The published algorithm (``spherical_conformal_map.m`` of the authors' code), step by step:

1. **Puncture.** Remove the most regular face (edge lengths closest to equal); the rest is
   a disk. Pin its three corners at a triangle similar to it in the plane
   ((0, 0), (1, 0) and the third corner from the 3D angle) and solve the cotangent
   Laplace equation for the other vertices: one sparse solve, both coordinates at once
   (as a complex right-hand side).
2. **Stereographic lift** of the plane, rescaled so the removed (north) face and the
   southernmost face have about the same size (the code's "optimal big triangle size").
3. **South pole step.** Project from the north pole, compute the Beltrami coefficient of
   the map plane → surface and compose with the linear Beltrami solve that cancels it,
   pinning the tenth of the vertices nearest the south pole; this removes the distortion
   the puncture left around the north pole. Lift back.
4. **Möbius normalisation** (``mobius``, on by default; the authors' later
   ``mobius_area_correction_spherical``): the sphere automorphism minimising the area
   distortion, which keeps the map conformal.

Settled here where the method leaves a choice: the orientation convention is the
project's (every face ``det > 0``; the lift is mirrored if the whole map came out
reversed); cotangent weights are negative across obtuse corners, so a few faces of a mesh
with slivers can fold. With ``repair`` (default) those are untangled locally on the
sphere (``toolkit.mover.repair_flips``) and the report counts them (``flips_unrepaired``
= what the published method gives, ``flips`` = what is returned); without it the folded
faces are returned as they are and ``flips`` says so. Faces the repair cannot untangle
make the filter fail (``allow_flips`` returns the map anyway). Where the cotangent solve
fails (degenerate triangles), the published code's fallback is used: the Tutte map
(uniform weights) of the punctured mesh, said in the report's ``fallback``.
The Möbius step is the project's boost search (``spherical_parameterize``'s
``mobius_area_normalize``: 3 boost parameters, rotations change no measure), with more
evaluations than the default pipeline because a conformal map starts far from balanced.
The measures before the Möbius step are reported as ``before_mobius``.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from toolkit.errors import FilterRuntimeError
from toolkit.measures import distortion
from toolkit.mover import repair_flips
from toolkit.params import Bool, Int
from toolkit.registry import FilterSpec
from toolkit.spheremaps import dirichlet_complex, mobius_area_normalize, puncture_map
from toolkit.triangles import flipped_faces, unit
from toolkit.validate import as_faces, as_vertices

__all__ = ["choi_conformal", "FILTER"]

MU_MAX = 1.0 - 1e-6
"""Largest Beltrami coefficient modulus passed to the linear Beltrami solver."""


def _beltrami(P: NDArray[np.float64], F: NDArray[np.int64], X: NDArray[np.float64]) -> NDArray[np.complex128]:
    """Beltrami coefficient per face of the map plane ``P`` (n, 2) → surface ``X`` (n, 3)."""
    e1 = P[F[:, 2]] - P[F[:, 1]]
    e2 = P[F[:, 0]] - P[F[:, 2]]
    e3 = P[F[:, 1]] - P[F[:, 0]]
    area2 = -e2[:, 0] * e1[:, 1] + e1[:, 0] * e2[:, 1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        gx = np.stack([e1[:, 1], e2[:, 1], e3[:, 1]], axis=1) / area2[:, None]
        gy = -np.stack([e1[:, 0], e2[:, 0], e3[:, 0]], axis=1) / area2[:, None]
        Xf = X[F]  # (m, 3 corners, 3 coords)
        du = np.einsum("mk,mkc->mc", gx, Xf)
        dv = np.einsum("mk,mkc->mc", gy, Xf)
        E = (du * du).sum(1)
        G = (dv * dv).sum(1)
        Fm = (du * dv).sum(1)
        mu = (E - G + 2j * Fm) / (E + G + 2 * np.sqrt(np.maximum(E * G - Fm**2, 0.0)))
    # degenerate plane or surface triangles: no correction there; keep |mu| < 1 (a homeomorphism)
    mu = np.where(np.isfinite(mu), mu, 0.0)
    r = np.abs(mu)
    return np.where(r > MU_MAX, mu * (MU_MAX / np.maximum(r, 1e-300)), mu)


def _linear_beltrami_solver(P, F, mu, landmark, target) -> NDArray[np.float64]:
    """The map of the plane with Beltrami coefficient ``mu`` pinned at ``landmark`` (Lui et al.)."""
    n = len(P)
    den = 1.0 - np.abs(mu) ** 2
    af = (1 - 2 * mu.real + np.abs(mu) ** 2) / den
    bf = -2 * mu.imag / den
    gf = (1 + 2 * mu.real + np.abs(mu) ** 2) / den
    f0, f1, f2 = F[:, 0], F[:, 1], F[:, 2]
    ux0, uy0 = P[f1, 1] - P[f2, 1], P[f2, 0] - P[f1, 0]
    ux1, uy1 = P[f2, 1] - P[f0, 1], P[f0, 0] - P[f2, 0]
    ux2, uy2 = P[f0, 1] - P[f1, 1], P[f1, 0] - P[f0, 0]
    area = 0.5 * np.abs(ux2 * uy1 - ux1 * uy2)  # = |cross| / 2 of two edges
    area = np.maximum(area, 1e-300)

    def q(xa, ya, xb, yb):
        return (af * xa * xb + bf * (xa * yb + xb * ya) + gf * ya * yb) / area

    v00, v11, v22 = q(ux0, uy0, ux0, uy0), q(ux1, uy1, ux1, uy1), q(ux2, uy2, ux2, uy2)
    v01, v12, v20 = q(ux1, uy1, ux0, uy0), q(ux2, uy2, ux1, uy1), q(ux0, uy0, ux2, uy2)
    I = np.concatenate([f0, f1, f2, f0, f1, f1, f2, f2, f0])
    J = np.concatenate([f0, f1, f2, f1, f0, f2, f1, f0, f2])
    Vv = np.concatenate([v00, v11, v22, v01, v01, v12, v12, v20, v20]) / 2
    A = sp.csr_matrix((-Vv, (I, J)), shape=(n, n))
    tc = target[:, 0] + 1j * target[:, 1]
    z = dirichlet_complex(A, landmark, tc)
    return np.column_stack([z.real, z.imag])


def choi_conformal(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    south_step: bool = True,
    mobius: bool = True,
    repair: bool = True,
    mobius_evaluations: int = 120,
    allow_flips: bool = False,
) -> tuple[NDArray[np.float64], dict]:
    """Choi, Lam and Lui's linear spherical conformal map, optionally Möbius-normalised.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
        Closed genus 0, counter-clockwise seen from outside.
    south_step : bool, optional
        Run step 3 (the Beltrami correction near the puncture). Default True.
    mobius : bool, optional
        Run step 4. Default True.
    repair : bool, optional
        Untangle folded faces locally on the sphere. Default True.
    mobius_evaluations : int, optional
        Energy evaluations of the Möbius search. Default 120.
    allow_flips : bool, optional
        Return a map whose folded faces the repair could not untangle (else raise). Default False.

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Unit vectors.
    report : dict
        ``removed_face``, ``flips_unrepaired`` (folded faces of the published steps 1-3),
        ``repaired``, ``flips`` (of the returned map), ``before_mobius`` (measures),
        ``mobius`` (boost and area before/after, or None), ``fallback`` (None, or why the
        cotangent map failed and the Tutte map of the published code's fallback was used).

    Raises
    ------
    FilterRuntimeError
        If the solves are singular or not finite (degenerate triangles), or folded faces
        remain and ``allow_flips`` is False.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    fallback = None
    try:
        S, big = puncture_map(V, F, weights="cotan")
    except RuntimeError as exc:  # SuperLU: singular factor
        S, big, fallback = None, None, " ".join(str(exc).split())
    if S is None or not np.isfinite(S).all():
        # the published code's fallback "if harmonic map fails due to very bad triangulations"
        fallback = fallback or "the cotangent map is not finite"
        try:
            S, big = puncture_map(V, F, weights="uniform")
        except RuntimeError as exc:
            raise FilterRuntimeError(
                f"choi_conformal: the cotangent solve failed ({fallback}) and so did "
                f"the Tutte fallback ({' '.join(str(exc).split())})"
            ) from None
    try:
        if south_step:
            order = np.argsort(S[:, 2])
            fixnum = max(int(round(len(V) / 10)), 3)
            P = S[:, :2] / (1.0 + S[:, 2])[:, None]
            mu = _beltrami(P, F, V)
            for k in (fixnum, 5 * fixnum):
                fixed = order[: min(len(V), k)]
                Q = _linear_beltrami_solver(P, F, mu, fixed, P[fixed])
                if np.isfinite(Q).all():
                    P = Q
                    break
            z = P[:, 0] + 1j * P[:, 1]
            r2 = np.abs(z) ** 2
            S = np.column_stack([2 * z.real, 2 * z.imag, 1.0 - r2]) / (1.0 + r2)[:, None]
    except RuntimeError as exc:  # SuperLU: singular factor of the Beltrami system
        raise FilterRuntimeError(
            f"choi_conformal: the south-pole Beltrami solve failed ({' '.join(str(exc).split())}); degenerate triangles?"
        ) from None
    if not np.isfinite(S).all():
        raise FilterRuntimeError("choi_conformal: the conformal map is not finite (degenerate triangles?)")
    S = unit(S)
    bad = flipped_faces(S, F)
    if bad.sum() > len(F) / 2:  # the whole map came out mirrored: reflect (changes no measure)
        S[:, 0] = -S[:, 0]
        bad = flipped_faces(S, F)
    flips0 = int(bad.sum())
    repaired = 0
    if flips0 and repair:
        S, remaining = repair_flips(S, F, max_rounds=80, patience=15)
        repaired = flips0 - remaining
    before = distortion(V, F, S)
    mob = None
    if mobius:
        S, mob = mobius_area_normalize(V, F, S, max_evaluations=mobius_evaluations)
        S = unit(S)
    flips = int(flipped_faces(S, F).sum())
    if flips and not allow_flips:
        raise FilterRuntimeError(
            f"choi_conformal: {flips} faces stay folded after the local repair (allow_flips = true returns the map anyway)"
        )
    return S, {
        "removed_face": big,
        "flips_unrepaired": flips0,
        "repaired": repaired,
        "flips": flips,
        "before_mobius": before,
        "mobius": mob,
        "fallback": fallback,
    }


FILTER = FilterSpec(
    id="choi_conformal",
    version=1,
    category="parameterization",
    summary="Baseline: Choi-Lam-Lui 2015 linear spherical conformal map (+ Möbius area normalisation).",
    params=(
        Bool("south_step", default=True, doc="Run the south-pole Beltrami correction of the puncture."),
        Bool("mobius", default=True, doc="Finish with the area-minimising Möbius normalisation (keeps angles)."),
        Bool("repair", default=True, doc="Untangle the few faces the cotangent solve folds (report counts them)."),
        Int("mobius_evaluations", default=120, min=1, max=10_000, doc="Energy evaluations of the Möbius search."),
        Bool(
            "allow_flips",
            default=False,
            doc="Return a map with faces the repair could not untangle (its report counts them) instead of failing.",
        ),
    ),
    produces=("sphere",),
    report=("removed_face", "flips_unrepaired", "repaired", "flips", "before_mobius", "mobius", "fallback"),
    preconditions=("closed_genus0",),
    references=(
        "P. T. Choi, K. C. Lam, L. M. Lui: FLASH: Fast landmark aligned spherical harmonic parameterization "
        "for genus-0 closed brain surfaces. SIAM J. Imaging Sci. 8(1) (2015) 67-94. doi:10.1137/130950008",
        "G. P. T. Choi, Y. Leung-Liu, X. Gu, L. M. Lui: Parallelizable global conformal parameterization of "
        "simply-connected surfaces via partial welding. SIAM J. Imaging Sci. 13(3) (2020) (Möbius area correction).",
    ),
    description=__doc__,
    example='[[node]]\nid = "choi"\ntype = "choi_conformal"\ninputs = ["mesh"]\nparams = { mobius = true }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    S, rep = choi_conformal(mesh.vertices, mesh.faces, **p.kwargs())
    return mesh.with_attrs(vertex={"sphere": S}), rep
