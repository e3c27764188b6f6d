"""Quasi-harmonic refinement of the hemisphere maps (the paper's ``C = B⁻¹A``).

Method §4. Per triangle of the current disk map, ``J`` is the Jacobian disk → 3D,
``A = (JᵀJ)^½``, ``τ`` the area ratio lifted (chord) triangle / disk triangle,
``B = √τ I`` and ``C = B⁻¹A``. Mapping each triangle by ``C`` and evaluating the mean
value formula there is exactly the 3D mean value weight with each triangle's
contribution scaled by ``√τ_T`` (``A`` maps the disk triangle onto a congruent copy of
the 3D one), so the re-solved system uses

    w_ij = Σ_{T ∋ ij} s_T · tan(α_T/2) / |X_j - X_i|,   s_T = τ_T^e  (e = ½: the paper)

Weights stay positive, so every iterate is again a bijection of each disk.

``mode = "isotropic"`` is the reading of the paper that reproduces its Table 1 (see
``docs/concepts/paper_method.md``): each *current* disk triangle is mapped by the
isotropic part ``(det C)^½ I`` of ``C = B⁻¹A`` (A from the current map) and the mean value
formula is evaluated there. The mean value weights of the current disk map reproduce that
map exactly (linear precision), so the re-solve changes only the sizes:

    w_ij = Σ_{T ∋ ij} s_T · tan(α'_T/2) / |u_j - u_i|,   s_T = (det C_T)^-½ = τ_T^e · (a'_T / A_T)^½

with α', u, a' the angles, positions and areas of the current disk map and A_T the surface
area; with e = ½ it is ``(sphere area / surface area)^½``, so each solve shrinks the
faces holding too much sphere area and opens the squeezed ones.

``mode = "cumulative"`` replaces the recomputed factor by a cumulative area correction
``s_T ← s_T · ρ_T^γ`` (Yoshizawa et al. 2004 style), ``ρ_T`` the normalised sphere /
surface area ratio, with each step's factor clamped to ``[1/clamp, clamp]``: it trades
angle distortion for area distortion.

A stretch-limiting pass follows (``expand_iterations`` re-solves, 0 = off; on by default in
this filter): conformal-like maps squeeze thin protrusions exponentially, and no
per-triangle scaling of *3D* weights can undo that (an isotropic factor does not change a
tube's conformal modulus). The pass re-solves with the mean value weights of the current
disk map instead, which reproduce it exactly, scaled down only on the faces squeezed below
``e^expand_below``: those open up, the rest of the map barely moves (lower L2 stretch at
almost the same angle distortion).

Every iterate is checked on the sphere; faces bent over by the stereographic lift are
untangled locally, and if that fails the refinement steps back to the previous
(bijective) iterate and stops (``stopped_early`` in the result); the stretch-limiting
pass still runs from there.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from toolkit.mover import KernelMover, repair_flips
from toolkit.params import Choice, Float, Int
from toolkit.registry import FilterSpec
from toolkit.sparse import MeanValueSystem
from toolkit.spheremaps import lift_halves, stereo_project
from toolkit.topology import vertex_adjacency
from toolkit.triangles import disk_dets, flipped_faces, log_area_min, sphere_dets, triangle_areas
from toolkit.validate import as_faces, as_vertices

__all__ = ["quasi_harmonic_refine", "MODES", "STRETCH_LIMITING", "PARAMS", "DEFAULTS", "FILTER"]

MODES = ("recompute", "cumulative", "isotropic")

# a moving-seam refinement whose smallest log area ratio (sphere / surface share) stays
# below this has collapsed a part of the surface: it is redone on the fixed seam
COLLAPSE_LOG = -20.0
# the stretch-limiting pass as the filter and spherical_parameterize run it: it opens up the
# limbs that the refinement squeezes
STRETCH_LIMITING = {"expand_iterations": 6, "expand_below": -2.0, "expand_gamma": 1.0}

# the declaration is the one source of the defaults: the core function below takes them
PARAMS = (
    Int("iterations", default=4, min=0, max=100, doc="Number of re-solves (the map settles after a few)."),
    Float(
        "tau_exponent",
        default=0.5,
        min=0.0,
        max=2.0,
        doc="Exponent e of the stereographic area factor τ in the weights (0.5 is the paper's C = B⁻¹A).",
    ),
    Choice(
        "mode",
        default="recompute",
        choices=MODES,
        doc="recompute: s_T = τ_T^e from the current map; cumulative: s_T ← s_T·ρ_T^γ with ρ_T the "
        "sphere/surface area ratio (more area-preserving, less conformal); isotropic: the current disk "
        "map's weights scaled by (det C_T)^-½ (the reading that reproduces the paper's Table 1).",
    ),
    Float("gamma", default=0.5, min=0.0, max=2.0, doc="Exponent γ of the cumulative area correction."),
    Float(
        "clamp",
        default=4.0,
        min=1.0,
        max=1e3,
        doc="The cumulative factor of one iteration is clamped to [1/clamp, clamp] (damping).",
    ),
    Float(
        "seam_gamma",
        default=0.0,
        min=0.0,
        max=2.0,
        doc="Cumulative and isotropic modes: seam angles follow the area, each seam edge's span scaled by "
        "ρ^(-seam_gamma) per iteration (0 keeps the arc-length angles).",
    ),
    Int(
        "expand_iterations",
        default=STRETCH_LIMITING["expand_iterations"],
        min=0,
        max=100,
        doc="Re-solves of the stretch-limiting pass after the refinement (0 = off): weights of the current "
        "disk map, scaled down on faces squeezed below e^expand_below.",
    ),
    Float(
        "expand_below",
        default=STRETCH_LIMITING["expand_below"],
        min=-30.0,
        max=0.0,
        doc="Natural log of the sphere/surface area ratio below which the stretch-limiting pass opens faces up.",
    ),
    Float(
        "expand_gamma", default=STRETCH_LIMITING["expand_gamma"], min=0.0, max=2.0, doc="Exponent of the stretch-limiting factor."
    ),
)
DEFAULTS = {p.name: p.default for p in PARAMS}


def quasi_harmonic_refine(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    disk_uv: NDArray[np.float64],
    face_half: NDArray[np.int8],
    seam: NDArray[np.bool_],
    iterations: int = DEFAULTS["iterations"],
    tau_exponent: float = DEFAULTS["tau_exponent"],
    mode: str = DEFAULTS["mode"],
    gamma: float = DEFAULTS["gamma"],
    clamp: float = DEFAULTS["clamp"],
    face_scale: NDArray[np.float64] | None = None,
    seam_gamma: float = DEFAULTS["seam_gamma"],
    expand_iterations: int = DEFAULTS["expand_iterations"],
    expand_below: float = DEFAULTS["expand_below"],
    expand_gamma: float = DEFAULTS["expand_gamma"],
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
        ``e`` in ``B = τ^e I``: ``s_T = τ_T^e`` (``recompute``), ``τ_T^e (a'_T / A_T)^½``
        (``isotropic``). Default 0.5 (the paper).
    mode : {'recompute', 'cumulative', 'isotropic'}
        ``recompute``: ``s_T = τ_T^e`` on the 3D mean value weights; ``cumulative``: the
        area correction below; ``isotropic``: ``s_T = τ_T^e (a'_T / A_T)^½`` on the mean
        value weights of the current disk map (module docstring).
    gamma : float, optional
        Exponent of the cumulative area correction. Default 0.5.
    clamp : float, optional
        Per-iteration bound of the cumulative factor ``ρ^γ`` in ``[1/clamp, clamp]``.
    face_scale : (n_faces,) float64, optional
        Starting factors of the cumulative mode (default 1).
    seam_gamma : float, optional
        Cumulative and isotropic modes: also move the shared seam angles so that area follows where
        it must go: each seam edge's angular span is multiplied by ``ρ_e^(-seam_gamma)``
        (ρ_e: sphere/surface area ratio around the edge, factor clamped to [½, 2]) and the
        spans renormalised to 2π. Angles stay strictly increasing, so the boundary stays
        convex and both halves keep agreeing on the equator. Default 0 (fixed arc length).
        A result that still squeezes a face below ``e^COLLAPSE_LOG`` (-20) of its area share
        is redone with ``seam_gamma = 0`` and the better one kept (``seam_redone``).
    expand_iterations : int, optional
        Re-solves of the stretch-limiting pass run after the refinement (default 6, as
        declared; 0 turns it off). Each
        takes the mean value weights of the *current disk map* (whose fixed point is the
        map itself, by linear precision) and scales them by ``(ρ_T / e^expand_below)^expand_gamma``
        on the faces whose normalised sphere / surface area ratio ``ρ_T`` is below
        ``e^expand_below`` (1 elsewhere): extreme compressions (limbs, fingers, ears)
        open up while the rest of the map barely moves. Weights stay positive, so each
        iterate is again a bijection of each disk. Stops early when the surface-area-weighted
        log compression below the floor (``expand_deficits``) is under 1e-4.
    expand_below : float, optional
        Natural log of the area ratio below which the pass expands faces. Default -2.
    expand_gamma : float, optional
        Exponent of the expansion factor. Default 1.
    system : MeanValueSystem, optional
        The precomputed mean value system of these vertices, faces and seam (as returned
        by ``hemisphere_map``); built here when omitted.

    Returns
    -------
    dict
        ``disk_uv``, ``sphere``, ``face_scale`` (the final ``s_T``), ``iterations_done``,
        ``expand_done``, ``expand_deficits`` (before each re-solve), ``stopped_early`` (bool),
        ``repaired`` (faces untangled on the way), ``flips`` (0),
        ``factorizations``, ``seam_redone`` (None, or the smallest log area ratio of a
        moving-seam result below ``COLLAPSE_LOG`` that was replaced by the fixed-seam one).
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if mode not in MODES:
        raise ValueError(f"`mode` must be one of {MODES}, got {mode!r}")
    if iterations < 0:
        raise ValueError(f"`iterations` must be >= 0, got {iterations}")
    if expand_iterations < 0:
        raise ValueError(f"`expand_iterations` must be >= 0, got {expand_iterations}")
    if not clamp >= 1.0:
        raise ValueError(f"`clamp` must be >= 1, got {clamp}")
    half = np.asarray(face_half, np.int8)
    seam = np.asarray(seam, bool)
    uv = np.array(disk_uv, np.float64, copy=True)
    south = np.zeros(len(V), bool)
    south[F[half == 1].ravel()] = True
    south &= ~seam
    area3 = triangle_areas(V, F)
    area3n = area3 / area3.sum()
    S = lift_halves(uv, south, seam)
    s = np.ones(len(F)) if face_scale is None else np.array(face_scale, np.float64, copy=True)
    solver = MeanValueSystem(V, F, seam) if system is None else system
    fact0 = solver.factorizations
    done, stopped = 0, False
    fixer = _FlipFixer(F, len(V), seam, south)
    for _ in range(iterations):
        metric = None
        if mode == "recompute":
            dd = np.abs(disk_dets(uv, F)) * 0.5
            tau = triangle_areas(S, F) / np.maximum(dd, 1e-300)
            tau = np.clip(tau, 1e-12, 1e12)
            s_new = tau**tau_exponent
        elif mode == "isotropic":
            dd = np.maximum(np.abs(disk_dets(uv, F)) * 0.5, 1e-300)
            tau = np.clip(triangle_areas(S, F) / dd, 1e-12, 1e12)
            s_new = np.clip(tau**tau_exponent * np.sqrt(dd / np.maximum(area3, 1e-300)), 1e-12, 1e12)
            metric = uv
        else:
            sa = triangle_areas(S, F)
            rho = (sa / sa.sum()) / np.maximum(area3n, 1e-300)
            step = np.clip(np.maximum(rho, 1e-300) ** gamma, 1.0 / clamp, clamp)
            s_new = np.clip(s * step, 1e-8, 1e8)
        uv_in = uv if (mode == "recompute" or seam_gamma == 0) else _move_seam(uv, S, F, seam, area3n, seam_gamma)
        step_ok = fixer.accept(solver.solve_scaled(uv_in, s_new, metric=metric), uv_in)
        if step_ok is None:
            stopped = True
            break
        uv, S = step_ok
        s = s_new
        done += 1
    expanded = 0
    floor = np.exp(expand_below)
    deficits: list[float] = []
    # runs after an early stop too: the last accepted iterate is bijective, and the limbs
    # it squeezed most are what this pass opens up
    for _ in range(expand_iterations):
        sa = triangle_areas(S, F)
        rho = (sa / sa.sum()) / np.maximum(area3n, 1e-300)
        # surface-area-weighted log compression below the floor; stop when it is small
        # (a stop on slow progress instead cost the remesh and geometry-image error bounds)
        deficit = float((area3n * np.log(np.maximum(floor / np.maximum(rho, 1e-300), 1.0))).sum())
        deficits.append(deficit)
        if deficit < 1e-4:
            break
        s_exp = np.clip(np.minimum(rho / floor, 1.0), 1e-12, 1.0) ** expand_gamma
        step_ok = fixer.accept(solver.solve_scaled(uv, s_exp, metric=uv), uv)
        if step_ok is None:
            stopped = True
            break
        uv, S = step_ok
        expanded += 1
    result = {
        "disk_uv": uv,
        "sphere": S,
        "face_scale": s,
        "iterations_done": done,
        "expand_done": expanded,
        "expand_deficits": deficits,
        "stopped_early": stopped,
        "repaired": fixer.repaired,
        "flips": int(flipped_faces(S, F).sum()),
        "factorizations": solver.factorizations - fact0,
        "seam_redone": None,
    }
    squeezed = log_area_min(V, F, S) if mode != "recompute" and seam_gamma > 0 else 0.0
    if squeezed < COLLAPSE_LOG:
        # the moving seam squeezed a limb to nothing: refine again on the arc-length seam
        # and keep the better map
        again = quasi_harmonic_refine(
            V,
            F,
            disk_uv=disk_uv,
            face_half=face_half,
            seam=seam,
            iterations=iterations,
            tau_exponent=tau_exponent,
            mode=mode,
            gamma=gamma,
            clamp=clamp,
            face_scale=face_scale,
            seam_gamma=0.0,
            expand_iterations=expand_iterations,
            expand_below=expand_below,
            expand_gamma=expand_gamma,
            system=solver,
        )
        if log_area_min(V, F, again["sphere"]) > squeezed:
            result = again | {"seam_redone": squeezed}
    return result


class _FlipFixer:
    """Accept a re-solved disk map if its lift has no flipped face, after a local repair.

    Disk maps with positive weights are bijective (Tutte-Floater); only the stereographic
    lift can bend long thin triangles along the seam over. Those are untangled on the
    sphere with the seam fixed; ``accept`` returns ``(uv, sphere)`` or None if some face
    stays flipped.
    """

    def __init__(self, faces, n_vertices, seam, south):
        self.F, self.n, self.seam, self.south = faces, n_vertices, seam, south
        self.adjacency = self.mover = None  # built on the first repair, reused later
        self.repaired = 0

    def accept(self, uv_new, uv_ref):
        S_new = lift_halves(uv_new, self.south, self.seam)
        dets = sphere_dets(S_new, self.F)
        bad = ~(dets > 0)
        if not bad.any():
            return uv_new, S_new
        if self.mover is None:
            self.adjacency, self.mover = vertex_adjacency(self.F, self.n), KernelMover(self.F, self.n)
        S_fix, remaining = repair_flips(S_new, self.F, fixed=self.seam, adjacency=self.adjacency, mover=self.mover, dets=dets)
        if remaining:
            return None
        self.repaired += int(bad.sum())
        uv_fix = stereo_project(S_fix, self.south)
        uv_fix[self.seam] = uv_ref[self.seam]
        return uv_fix, S_fix


def _move_seam(uv, S, F, seam, area3n, seam_gamma):
    """New seam angles: spans scaled by the local area ratio (see ``seam_gamma``)."""
    idx = np.flatnonzero(seam)
    th = np.mod(np.arctan2(uv[idx, 1], uv[idx, 0]), 2 * np.pi)
    order = np.argsort(th)
    idx, th = idx[order], th[order]
    span = np.mod(np.roll(th, -1) - th, 2 * np.pi)
    sa = triangle_areas(S, F)
    sa = sa / sa.sum()
    n = len(uv)
    ratio = np.bincount(F.ravel(), np.repeat(sa, 3), n) / np.maximum(np.bincount(F.ravel(), np.repeat(area3n, 3), n), 1e-300)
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
    params=PARAMS,
    requires=("half", "seam", "disk_uv"),
    produces=("disk_uv", "sphere"),
    report=("iterations_done", "expand_done", "stopped_early", "repaired", "flips", "seam_redone"),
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
    r = quasi_harmonic_refine(
        mesh.vertices,
        mesh.faces,
        disk_uv=mesh.vertex_attrs["disk_uv"],
        face_half=mesh.face_attrs["half"],
        seam=mesh.vertex_attrs["seam"],
        **p.kwargs(),
    )
    out = mesh.with_attrs(vertex={"disk_uv": r["disk_uv"], "sphere": r["sphere"]})
    return out, {k: r[k] for k in FILTER.report}
