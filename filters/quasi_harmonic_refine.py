"""Quasi-harmonic refinement of the hemisphere maps (the paper's ``C = B⁻¹A``).

Method §4. Per triangle of the current disk map, ``J`` is the Jacobian disk → 3D,
``A = (JᵀJ)^½``, ``τ`` the area ratio lifted (chord) triangle / disk triangle,
``B = √τ I`` and ``C = B⁻¹A``. Mapping each triangle by ``C`` and evaluating the mean
value formula there is exactly the 3D mean value weight with each triangle's
contribution scaled by ``√τ_T`` (``A`` maps the disk triangle onto a congruent copy of
the 3D one), so the re-solved system uses

    w_ij = Σ_{T ∋ ij} s_T · tan(α_T/2) / |X_j - X_i|,   s_T = τ_T^e  (e = ½: the paper)

Weights stay positive, so every iterate is again a bijection of each disk.

``mode = "cumulative"`` replaces the recomputed factor by a cumulative area correction
``s_T ← s_T · ρ_T^γ`` (Yoshizawa et al. 2004 style), ``ρ_T`` the normalised sphere /
surface area ratio, with each step's factor clamped to ``[1/clamp, clamp]``: it trades
angle distortion for area distortion.

Every iterate is checked on the sphere; faces bent over by the stereographic lift are
untangled locally, and if that fails the refinement steps back to the previous
(bijective) iterate and stops (``stopped_early`` in the result).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from filters._sphere_common import (
    KernelMover,
    MeanValueSystem,
    chord_areas,
    disk_dets,
    lift_halves,
    repair_flips,
    sphere_dets,
    stereo_project,
    vertex_adjacency,
)
from toolkit.params import Choice, Float, Int
from toolkit.registry import FilterSpec
from toolkit.validate import as_faces, as_vertices

__all__ = ["quasi_harmonic_refine", "FILTER"]


def quasi_harmonic_refine(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    disk_uv: NDArray[np.float64],
    face_half: NDArray[np.int8],
    seam: NDArray[np.bool_],
    iterations: int = 4,
    tau_exponent: float = 0.5,
    mode: str = "recompute",
    gamma: float = 0.5,
    clamp: float = 4.0,
    face_scale: NDArray[np.float64] | None = None,
    seam_gamma: float = 0.0,
    system: MeanValueSystem | None = None,
) -> dict:
    """Re-solve the disk maps with per-triangle scaled mean value weights.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    disk_uv : (n_vertices, 2) float64
        Current disk positions (seam vertices on the unit circle stay fixed).
    face_half : (n_faces,) int8
        0 north, 1 south.
    seam : (n_vertices,) bool
    iterations : int, optional
        Number of re-solves. Default 4.
    tau_exponent : float, optional
        ``e`` in ``s_T = τ_T^e`` (``recompute`` mode). Default 0.5 (the paper).
    mode : {'recompute', 'cumulative'}
    gamma : float, optional
        Exponent of the cumulative area correction. Default 0.5.
    clamp : float, optional
        Per-iteration bound of the cumulative factor ``ρ^γ`` in ``[1/clamp, clamp]``.
    face_scale : (n_faces,) float64, optional
        Starting factors of the cumulative mode (default 1).
    seam_gamma : float, optional
        Cumulative mode only: also move the shared seam angles so that area follows where
        it must go: each seam edge's angular span is multiplied by ``ρ_e^(-seam_gamma)``
        (ρ_e: sphere/surface area ratio around the edge, factor clamped to [½, 2]) and the
        spans renormalised to 2π. Angles stay strictly increasing, so the boundary stays
        convex and both halves keep agreeing on the equator. Default 0 (fixed arc length).
    system : MeanValueSystem, optional
        The precomputed mean value system of these vertices, faces and seam (as returned
        by ``hemisphere_map``); built here when omitted.

    Returns
    -------
    dict
        ``disk_uv``, ``sphere``, ``face_scale`` (the final ``s_T``), ``iterations_done``,
        ``stopped_early`` (bool), ``repaired`` (faces untangled on the way), ``flips`` (0),
        ``factorizations``.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if mode not in ("recompute", "cumulative"):
        raise ValueError(f"`mode` must be 'recompute' or 'cumulative', got {mode!r}")
    if iterations < 0:
        raise ValueError(f"`iterations` must be >= 0, got {iterations}")
    if not clamp >= 1.0:
        raise ValueError(f"`clamp` must be >= 1, got {clamp}")
    half = np.asarray(face_half, np.int8)
    seam = np.asarray(seam, bool)
    uv = np.array(disk_uv, np.float64, copy=True)
    south = np.zeros(len(V), bool)
    south[F[half == 1].ravel()] = True
    south &= ~seam
    area3 = chord_areas(V, F)
    area3n = area3 / area3.sum()
    S = lift_halves(uv, south, seam)
    s = np.ones(len(F)) if face_scale is None else np.array(face_scale, np.float64, copy=True)
    solver = MeanValueSystem(V, F, seam) if system is None else system
    fact0 = solver.factorizations
    done, stopped, repaired = 0, False, 0
    adjacency = mover = None  # built on the first repair, reused by the next ones
    for _ in range(iterations):
        if mode == "recompute":
            dd = np.abs(disk_dets(uv, F)) * 0.5
            tau = chord_areas(S, F) / np.maximum(dd, 1e-300)
            tau = np.clip(tau, 1e-12, 1e12)
            s_new = tau ** tau_exponent
        else:
            sa = chord_areas(S, F)
            rho = (sa / sa.sum()) / np.maximum(area3n, 1e-300)
            step = np.clip(np.maximum(rho, 1e-300) ** gamma, 1.0 / clamp, clamp)
            s_new = np.clip(s * step, 1e-8, 1e8)
        uv_in = uv if (mode != "cumulative" or seam_gamma == 0) else _move_seam(uv, S, F, seam, area3n, seam_gamma)
        uv_new = solver.solve_scaled(uv_in, s_new)
        S_new = lift_halves(uv_new, south, seam)
        bad = ~(sphere_dets(S_new, F) > 0)
        if bad.any():
            if mover is None:
                adjacency, mover = vertex_adjacency(F, len(V)), KernelMover(F, len(V))
            S_fix, remaining = repair_flips(S_new, F, fixed=seam, adjacency=adjacency, mover=mover)
            if remaining:
                stopped = True
                break
            repaired += int(bad.sum())
            S_new = S_fix
            uv_new = stereo_project(S_new, south)
            uv_new[seam] = uv_in[seam]
        uv, S, s = uv_new, S_new, s_new
        done += 1
    return {"disk_uv": uv, "sphere": S, "face_scale": s, "iterations_done": done, "stopped_early": stopped,
            "repaired": repaired, "flips": int((~(sphere_dets(S, F) > 0)).sum()),
            "factorizations": solver.factorizations - fact0}


def _move_seam(uv, S, F, seam, area3n, seam_gamma):
    """New seam angles: spans scaled by the local area ratio (see ``seam_gamma``)."""
    idx = np.flatnonzero(seam)
    th = np.mod(np.arctan2(uv[idx, 1], uv[idx, 0]), 2 * np.pi)
    order = np.argsort(th)
    idx, th = idx[order], th[order]
    span = np.mod(np.roll(th, -1) - th, 2 * np.pi)
    sa = chord_areas(S, F)
    sa = sa / sa.sum()
    n = len(uv)
    ratio = np.bincount(F.ravel(), np.repeat(sa, 3), n) / np.maximum(np.bincount(F.ravel(), np.repeat(area3n, 3), n),
                                                                     1e-300)
    r_edge = np.sqrt(np.maximum(ratio[idx] * ratio[np.roll(idx, -1)], 1e-300))
    span = span * np.clip(r_edge ** (-seam_gamma), 0.5, 2.0)
    span *= 2 * np.pi / span.sum()
    th_new = th[0] + np.concatenate([[0.0], np.cumsum(span)[:-1]])
    out = uv.copy()
    out[idx, 0] = np.cos(th_new)
    out[idx, 1] = np.sin(th_new)
    return out


FILTER = FilterSpec(
    id="quasi_harmonic_refine",
    version=1,
    category="parameterization",
    summary="Quasi-harmonic refinement: re-solve the disk maps with mean value weights scaled by √τ per triangle.",
    params=(
        Int("iterations", default=4, min=0, max=100, doc="Number of re-solves (it converges in 2-3)."),
        Float("tau_exponent", default=0.5, min=0.0, max=2.0,
              doc="Exponent e of the stereographic area factor τ in the weights (0.5 is the paper's C = B⁻¹A)."),
        Choice("mode", default="recompute", choices=("recompute", "cumulative"),
               doc="recompute: s_T = τ_T^e from the current map; cumulative: s_T ← s_T·ρ_T^γ with ρ_T the "
                   "sphere/surface area ratio (more area-preserving, less conformal)."),
        Float("gamma", default=0.5, min=0.0, max=2.0, doc="Exponent γ of the cumulative area correction."),
        Float("clamp", default=4.0, min=1.0, max=1e3,
              doc="The cumulative factor of one iteration is clamped to [1/clamp, clamp] (damping)."),
        Float("seam_gamma", default=0.0, min=0.0, max=2.0,
              doc="Cumulative mode: seam angles follow the area, each seam edge's span scaled by "
                  "ρ^(-seam_gamma) per iteration (0 keeps the arc-length angles)."),
    ),
    requires=("half", "seam", "disk_uv"),
    produces=("disk_uv", "sphere"),
    report=("iterations_done", "stopped_early", "repaired", "flips"),
    references=(
        "'A spherical parameterization approach based on symmetry analysis of triangular meshes'.",
        "S. Yoshizawa, A. Belyaev, H.-P. Seidel: A fast and simple stretch-minimizing mesh parameterization. "
        "SMI 2004. doi:10.1109/SMI.2004.1314507",
    ),
    description=__doc__,
    example='[[node]]\nid = "refined"\ntype = "quasi_harmonic_refine"\ninputs = ["hemi"]\nparams = { iterations = 4 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    r = quasi_harmonic_refine(mesh.vertices, mesh.faces, disk_uv=mesh.vertex_attrs["disk_uv"],
                              face_half=mesh.face_attrs["half"], seam=mesh.vertex_attrs["seam"],
                              iterations=p.iterations, tau_exponent=p.tau_exponent, mode=p.mode,
                              gamma=p.gamma, clamp=p.clamp, seam_gamma=p.seam_gamma)
    out = mesh.with_attrs(vertex={"disk_uv": r["disk_uv"], "sphere": r["sphere"]})
    return out, {k: r[k] for k in ("iterations_done", "stopped_early", "repaired", "flips")}
