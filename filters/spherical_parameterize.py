"""Spherical parameterization by symmetry analysis: the composed default pipeline.

Stages (method §1-5, each its own filter as well):

1. ``symmetry_plane``: Kazhdan's reflective symmetry descriptor;
2. ``symmetry_split``: two disks along one seam loop (plane, else geodesic Voronoi);
3. ``hemisphere_map``: mean-value disk maps with shared arc-length seam angles, lifted
   by inverse stereographic projection;
4. ``quasi_harmonic_refine``: re-solves with per-triangle scaled mean value weights;
5. ``seam_stitch``: kernel-restricted Gauss-Seidel smoothing of the seam band;
6. Möbius normalisation: the sphere automorphism (3 effective parameters; rotations
   change nothing) minimising the area distortion. It preserves angles of the
   spherical map and is backed off if a chord triangle would flip.
7. ``sphere_relax`` (``method = "symsphere"``): the global flip-free projected-Newton
   relaxation of a conformal + area energy over the whole sphere, across the seam; its
   area weight grows with ``balance`` (:func:`relax_weight`), and the last weight gets one
   reweighting round toward the paper's mean absolute measures (kept only where it lowers
   the sum of the two measures). It is kept only when it lowers its energy (else the report's ``notes``
   say so). On meshes of ``RELAX_MULTILEVEL_FACES`` faces or more it runs coarse to fine
   (``sphere_relax.multilevel_relax``); where it does not converge on a smaller large mesh
   (squeezed limbs), it is run again coarse to fine and the lower energy kept.
8. Orientation (``orient``): the finished map is turned once by the rotation under which
   its coarse icosahedral remesh and geometry image are closest to the surface
   (:func:`orient_for_sampling`; candidates: the map as made, its alignment of sphere points
   with vertex normals as Praun & Hoppe do, and a few seeded random rotations), or by the
   normal alignment alone (``orient = "normals"``). A rotation changes no distortion measure;
   it decides where the sampling domains' corners and cut edges land. The report's
   ``orientation`` records the rotation and its scores.

``purpose = "sampling"`` (what ``gim``, ``remesh`` and ``report`` ask for) adds one stage
before the rotation: ``sphere_relax`` again from the finished map, in the signal metric
``I + λ S²`` (``signal = SAMPLING_SIGNAL``, Sander et al. 2002's signal-specialized
metric, the normals as the signal), at the same area weight. Geometry images and remeshes
rebuild the surface piecewise linearly from samples spaced evenly on the sphere, and miss
it by its curvature times the spacing squared: that map gives the bends more sphere,
across the bend, at the price of higher angle and area distortion than the default
(``purpose = "distortion"``), which keeps the paper's two measures low. The report's
``sampling`` holds the default map's measures beside the returned map's.

``method = "paper"`` runs the paper's pipeline (stages 1-5, no stretch limiting, no
Möbius, no relaxation; ``balance`` is ignored) with the reading of its refinement that
reproduces its Table 1: 3 re-solves of the current disk maps' mean value weights scaled by
``(det C)^-½`` per triangle, ``C = B⁻¹A``, ``B = √τ I`` (``quasi_harmonic_refine``'s
``isotropic`` mode; the readings tried are in ``docs/concepts/paper_method.md``).

One ``balance`` in [0, 1] moves along the angle ↔ area trade-off. 0 is the conformal
end: stage 4 is ``conformal_refine`` instead (cotangent-harmonic re-solves of the
hemisphere maps in two overlapping stereographic charts, which also removes the seam, so
stage 5 is skipped) and nothing is relaxed; where that folds faces beyond repair (limbed
shapes: camel, scorpion, sword) it falls back to the default refinement and relaxation,
then relaxes with area weight 0 (the shape term alone), and says so in ``notes``. A
balance b > 0 runs the refinement at its default settings (3 cumulative area corrections,
γ = 1, clamp 10, then up to 6 stretch-limiting re-solves that open faces squeezed below
e^-2 of their area share), the seam stitching and the Möbius normalisation, and then
``sphere_relax`` with area weight ``relax_weight(b)``: one start, an area weight increasing
with b, so the minimiser moves monotonically toward area preservation. A weight above the
default's is reached by continuation (first the default weight, then the target from that
minimiser; past ``RELAX_WAYPOINT`` through that balance's exact map, which is kept when the
last step raised the area). Without the relaxation (``relax_iterations = 0``, more faces than
``relax_max_faces``, or a relaxation past the memory budget) b sets the refinement instead: round(10 b)
cumulative corrections and, past 0.5, seam angles that follow the area
(seam_gamma = b - ½).
A balance below ``SMALL_BALANCE`` is also compared with the conformal end: when its relaxed map
has more area distortion than the balance-0 map, the balance-0 map is kept (and ``notes`` say
so), so the two routes join without a step back on both measures.
Every stage keeps all face determinants positive (or repairs them locally and reports
it); the result is checked at the end.
A mesh of a few faces the symmetry path cannot cut into two disks (the tetrahedron: every
seam leaves a half of "ear" triangles, flat on the equator) is mapped without a seam, by
a central projection checked face by face; the report's ``path`` names the route taken.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from filters.conformal_refine import conformal_refine
from filters.hemisphere_map import hemisphere_map
from filters.quasi_harmonic_refine import quasi_harmonic_refine
from filters.seam_stitch import seam_stitch
from filters.sphere_relax import multilevel_relax, sphere_relax
from filters.symmetry_plane import symmetry_plane
from filters.symmetry_split import NoDiskSplitError, symmetry_split
from toolkit.budget import check_memory, format_bytes, memory_budget, parameterization_bytes
from toolkit.central_projection import central_projection, convex_realization, star_center
from toolkit.errors import FilterRuntimeError, PreconditionError
from toolkit.measures import distortion, sampling_estimate
from toolkit.newton import RelaxWorkspace
from toolkit.params import Bool, Choice, Float, Int
from toolkit.registry import FilterSpec
from toolkit.spheremaps import mobius_area_normalize, normal_alignment
from toolkit.triangles import flipped_faces, triangle_areas, unit, vertex_normals
from toolkit.validate import as_faces, as_vertices

__all__ = ["spherical_parameterize", "balance_settings", "relax_weight", "FILTER"]

DEFAULT_BALANCE = 0.3
METHODS = ("symsphere", "paper")
# the stretch-limiting pass of the composite's refinements: up to 6 re-solves that open faces
# squeezed below e^-2 of their area share
STRETCH_LIMITING = {"expand_iterations": 6, "expand_below": -2.0, "expand_gamma": 1.0}
# the paper's refinement as its Table 1 was made (docs/concepts/paper_method.md): the
# isotropic part of C = B⁻¹A (B = √τ I) on the current disk map, 3 re-solves, nothing else
PAPER_SETTINGS = {
    "mode": "isotropic",
    "iterations": 3,
    "tau_exponent": 0.5,
    "gamma": 1.0,
    "clamp": 10.0,
    "seam_gamma": 0.0,
    "expand_iterations": 0,
    "expand_below": STRETCH_LIMITING["expand_below"],
    "expand_gamma": STRETCH_LIMITING["expand_gamma"],
}
# the composite's refinement for a balance b > 0 (its `iterations` and `seam_gamma` follow b,
# balance_settings): a stronger, less damped area correction than quasi_harmonic_refine's
# declared γ = ½, clamp 4, so that 3 solves open what the declared settings need about 6 for,
# then the stretch-limiting pass
BALANCE_REFINE = {
    "mode": "cumulative",
    "iterations": 3,
    "tau_exponent": 0.5,
    "gamma": 1.0,
    "clamp": 10.0,
    "seam_gamma": 0.0,
    **STRETCH_LIMITING,
}
# the refinement at balance 0 where no relaxation follows a folded conformal map: the paper's
# recomputed τ^½ weights, then the stretch-limiting pass
CONFORMAL_END_REFINE = {
    "mode": "recompute",
    "iterations": 4,
    "tau_exponent": 0.5,
    "gamma": 1.0,
    "clamp": 10.0,
    "seam_gamma": 0.0,
    **STRETCH_LIMITING,
}
# relax_weight: w(b) = RELAX_K · b / (1 + RELAX_EPS - b), so w(0.3) = 3 and w(1) = 150
RELAX_EPS = 0.05
RELAX_K = 7.5
# reweighting rounds of the last relaxation (sphere_relax `reweight`: toward the paper's L1 measures)
RELAX_REWEIGHT = 1
# balances above this one relax through its map (continuation waypoint)
RELAX_WAYPOINT = 0.6
# 0: the relaxation runs at every size (the memory budget may still skip it, with a note)
RELAX_MAX_FACES = 0
# balances below this one are compared with the conformal end (balance 0), whose map is kept
# when the relaxation's has more area distortion: the front stays monotone at its low end
SMALL_BALANCE = 0.05
# from this many faces on, the first relaxation runs coarse to fine (sphere_relax.multilevel_relax):
# on large scans the single-level one can settle with a region of faces given many times their
# share of the sphere; 0: only as the retry below
RELAX_MULTILEVEL_FACES = 300_000
# from this many faces on, a first relaxation (balance > 0) that did not converge is run again
# coarse to fine, and the lower energy kept
MULTILEVEL_RETRY_FACES = 90_000


def relax_weight(balance: float) -> float:
    """Area weight ``w`` of :func:`filters.sphere_relax.sphere_relax` for a ``balance`` in (0, 1].

    Increasing from 0 (conformal energy) to 150 at ``balance = 1`` (areas dominate); 3 at
    the default 0.3.
    """
    if not 0.0 <= balance <= 1.0:
        raise ValueError(f"`balance` must be in [0, 1], got {balance!r}")
    return RELAX_K * balance / (1.0 + RELAX_EPS - balance)


def balance_settings(balance: float) -> dict:
    """Refinement settings for a ``balance`` in [0, 1] (0 angle-preserving, 1 area-preserving).

    Every setting of :func:`filters.quasi_harmonic_refine.quasi_harmonic_refine` is named, so
    the composite runs its own presets (``CONFORMAL_END_REFINE``, ``BALANCE_REFINE``) whatever
    that filter's declared defaults are.
    """
    if not 0.0 <= balance <= 1.0:
        raise ValueError(f"`balance` must be in [0, 1], got {balance!r}")
    if balance == 0.0:
        return dict(CONFORMAL_END_REFINE)
    # round(10 b) cumulative corrections; past 0.5 the seam angles also follow the area
    # (trades more angle for area)
    return BALANCE_REFINE | {"iterations": max(1, int(round(10 * balance))), "seam_gamma": max(0.0, balance - 0.5)}


@dataclass(frozen=True)
class PathOptions:
    """The symmetry path's settings besides ``balance``: the filter's parameters of the same names."""

    split_mode: str
    stitch: bool
    mobius: bool
    method: str
    relax_iterations: int
    relax_seconds: float
    relax_max_faces: int
    relax_multilevel: int
    measure_stages: bool
    # why the relaxation is skipped although asked for (the memory budget), or ""
    relax_memory: str = ""

    def can_relax(self, n_faces: int) -> bool:
        """Whether the relaxation runs on a mesh of ``n_faces`` faces."""
        return self.relax_iterations > 0 and not self.relax_skipped(n_faces)

    def relax_skipped(self, n_faces: int) -> str:
        """Why an asked-for relaxation does not run on ``n_faces`` faces (the size cap or the memory budget), or ""."""
        if 0 < self.relax_max_faces < n_faces:
            return f"{n_faces} faces > relax_max_faces {self.relax_max_faces}"
        return self.relax_memory


@dataclass
class _Run:
    """One run of the symmetry path: its planned stages and what each stage records.

    Progress is the share of the planned stages started (not of the time), so a bar moves at
    each stage; every stage adds its seconds, its measures (when ``measure_stages``) and its notes.
    """

    V: NDArray[np.float64]
    F: NDArray[np.int64]
    plan: list[str]
    progress: Callable[[float, str], None] | None
    measure_stages: bool
    seconds: dict[str, float] = field(default_factory=dict)
    stages: dict[str, dict] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def begin(self, stage: str, message: str | None = None) -> None:
        if self.progress is not None:
            self.progress(self.plan.index(stage) / len(self.plan), message or stage)

    @contextmanager
    def timed(self, stage: str):
        t = time.perf_counter()
        yield
        self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - t

    def measure(self, stage: str, S: NDArray[np.float64], known: dict | None = None) -> None:
        if self.measure_stages:
            self.stages[stage] = distortion(self.V, self.F, S) if known is None else known


def _symmetry_path(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    balance: float,
    options: PathOptions,
    progress: Callable[[float, str], None] | None = None,
) -> tuple[NDArray[np.float64], dict]:
    """The symmetry pipeline (stages 1-7 above) behind :func:`spherical_parameterize`, one named stage per step."""
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if options.method not in METHODS:
        raise ValueError(f"`method` must be one of {METHODS}, got {options.method!r}")
    paper = options.method == "paper"
    balance = float(balance)
    balance_settings(balance)  # validates the range
    relaxing = not paper and balance > 0.0 and options.can_relax(len(F))
    # with the relaxation, `balance` sets its area weight and the paper's stages give it one
    # start (the default refinement): the minimiser then moves monotonically with `balance`
    settings = PAPER_SETTINGS if paper else balance_settings(DEFAULT_BALANCE if relaxing else balance)
    mobius = options.mobius and not paper
    plan = (
        ["symmetry_plane", "symmetry_split", "hemisphere_map", "refine"]
        + ["seam_stitch"] * options.stitch
        + ["mobius"] * mobius
        + ["sphere_relax"] * relaxing
    )
    run = _Run(V, F, plan, progress, options.measure_stages)
    t_all = time.perf_counter()

    plane = _plane_stage(run)
    split, hm = _split_stage(run, plane, options.split_mode, reuse=paper or balance != 0.0)
    S = hm["sphere"]
    cr = rf = None
    if balance == 0.0 and not paper:
        cr = _conformal_stage(run, S)
        if cr is not None:
            S = cr["sphere"]
        else:
            # the conformal end is then reached by the relaxation: the default refinement and
            # weight, then the shape term alone (area weight 0), flip-free at every step
            relaxing = options.can_relax(len(F))
            run.plan += ["sphere_relax"] * relaxing
            if relaxing:
                settings = balance_settings(DEFAULT_BALANCE)
            run.notes.append(
                "conformal_refine: the first round folded faces beyond repair; fell back to "
                "quasi_harmonic_refine" + (", then sphere_relax with area weight 0" if relaxing else "")
            )
    if cr is None:
        S, rf = _refine_stage(run, split, hm, settings, options.stitch)
    S, mob_info = _mobius_stage(run, S) if mobius else (unit(S), None)
    relax = d_S = None  # d_S: the distortion of S, where the relaxation's guards measured it
    if not paper and balance > 0.0 and options.relax_iterations > 0 and not relaxing:
        run.notes.append(f"sphere_relax: skipped ({options.relax_skipped(len(F))}); the refinement followed `balance` instead")
    elif relaxing:
        S, relax, d_S = _relax_stage(run, S, balance, options)
    final = run.stages[list(run.stages)[-1]] if run.stages else d_S if d_S is not None else distortion(V, F, S)
    run.seconds["total"] = time.perf_counter() - t_all
    if final["flips"]:
        raise _FlippedMap(f"spherical_parameterize: {final['flips']} flipped faces in the final map")
    report = {
        "params": {
            "balance": balance,
            "split_mode": options.split_mode,
            "stitch": options.stitch,
            "mobius": mobius,
            "method": options.method,
            "refine": settings if rf is not None else None,
            "relax_weight": relax_weight(balance) if relax is not None else None,
        },
        "stages": run.stages,
        "final": final,
        "seconds": run.seconds,
        "plane": {k: plane[k] for k in ("point", "normal", "asymmetry")},
        "split": {k: split[k] for k in ("mode_used", "seam_length", "area_balance", "attempts")}
        | {"seam_vertices": int(len(split["seam_loop"]))},
        "refine": (
            {k: rf[k] for k in ("iterations_done", "expand_done", "stopped_early", "repaired", "factorizations")}
            if rf is not None
            else None
        ),
        "conformal": ({k: cr[k] for k in ("rounds", "change", "converged", "repaired")} if cr is not None else None),
        "mobius": mob_info,
        "relax": ({k: relax[k] for k in ("rounds", "iterations_done")} if relax is not None else None),
        "notes": run.notes,
    }
    report["halves"] = {"seam": split["seam"], "face_half": split["face_half"], "seam_loop": split["seam_loop"]}
    return S, report


def _plane_stage(run: _Run) -> dict:
    """Stage 1: the reflective symmetry plane."""
    run.begin("symmetry_plane")
    with run.timed("symmetry_plane"):
        return symmetry_plane(run.V, run.F)


def _split_stage(run: _Run, plane: dict, split_mode: str, *, reuse: bool) -> tuple[dict, dict]:
    """Stages 2-3: split and hemisphere maps, the next split tried while the lift bends faces over.

    Straight disk edges become arcs on the sphere, which can bend long thin triangles along
    the seam over; when the local repair cannot fix that, the next split is tried: the other
    candidate planes, then geodesic Voronoi. The split with the fewest flips is kept.
    ``reuse``: keep the disk maps' system for the refinement (the conformal end solves the
    disk maps once; its fall-back builds its own system).
    """
    tries = [(split_mode, np.asarray(plane["normal"]))]
    if split_mode != "voronoi":
        tries += [
            ("plane", np.asarray(c["normal"]))
            for c in sorted(plane["candidates"], key=lambda c: c["asymmetry"])
            if not np.allclose(c["normal"], plane["normal"])
        ]
        tries.append(("voronoi", np.asarray(plane["normal"])))
    best = None
    for mode, normal in tries:
        run.begin("symmetry_split", f"symmetry_split ({mode})")
        with run.timed("symmetry_split"):
            split = symmetry_split(run.V, run.F, point=plane["point"], normal=normal, mode=mode)
        run.begin("hemisphere_map")
        with run.timed("hemisphere_map"):
            hm = hemisphere_map(run.V, run.F, face_half=split["face_half"], seam_loop=split["seam_loop"], reuse=reuse)
        if hm["flips_lifted"]:
            run.notes.append(
                f"hemisphere_map ({split['mode_used']}): {hm['flips_lifted']} faces bent over by the "
                f"lift, {hm['flips']} left after the local repair"
            )
        if best is None or hm["flips"] < best[1]["flips"]:
            best = (split, hm)
        if hm["flips"] == 0:
            break
    split, hm = best
    run.measure("hemisphere_map", hm["sphere"])
    return split, hm


def _conformal_stage(run: _Run, S: NDArray[np.float64]) -> dict | None:
    """Stage 4 at balance 0: the conformal map, or None where its first round folds beyond repair.

    Limbed shapes the conformal map cannot keep bijective then take the default refinement.
    """
    run.begin("refine", "conformal_refine")
    with run.timed("conformal_refine"):
        cr = conformal_refine(run.V, run.F, sphere=S)
    if cr["repaired"]:
        run.notes.append(f"conformal_refine: {cr['repaired']} faces untangled over the rounds")
    if not cr["rounds"]:
        return None
    run.measure("conformal_refine", cr["sphere"])
    return cr


def _refine_stage(run: _Run, split: dict, hm: dict, settings: dict, stitch: bool) -> tuple[NDArray[np.float64], dict]:
    """Stages 4-5: the quasi-harmonic refinement with the preset ``settings``, then the seam stitching."""
    V, F = run.V, run.F
    run.begin("refine", "quasi_harmonic_refine")
    with run.timed("quasi_harmonic_refine"):
        rf = quasi_harmonic_refine(
            V,
            F,
            disk_uv=hm["disk_uv"],
            face_half=split["face_half"],
            seam=split["seam"],
            system=hm["system"] if hm["system"].ordered else None,
            **settings,
        )
        if rf["seam_redone"] is not None:
            run.notes.append(
                f"quasi_harmonic_refine: the moving seam squeezed faces to e^{rf['seam_redone']:.0f} "
                "of their area share; refined again with the arc-length seam (seam_gamma 0)"
            )
    if rf["repaired"]:
        run.notes.append(f"quasi_harmonic_refine: {rf['repaired']} faces untangled over the iterations")
    if rf["stopped_early"]:
        run.notes.append(f"quasi_harmonic_refine: stepped back to iterate {rf['iterations_done']} (flip not repairable)")
    S = rf["sphere"]
    run.measure("quasi_harmonic_refine", S)
    if stitch:
        run.begin("seam_stitch")
        with run.timed("seam_stitch"):
            # the isotropic factors scale the disk map's weights, not the 3D ones the stitching uses
            S = seam_stitch(
                V, F, sphere=S, seam=split["seam"], face_scale=None if settings["mode"] == "isotropic" else rf["face_scale"]
            )["sphere"]
        run.measure("seam_stitch", S)
    return S, rf


def _mobius_stage(run: _Run, S: NDArray[np.float64]) -> tuple[NDArray[np.float64], dict]:
    """Stage 6: the area-minimising Möbius normalisation."""
    run.begin("mobius")
    with run.timed("mobius"):
        S, info = mobius_area_normalize(run.V, run.F, S)
    S = unit(S)
    run.measure("mobius", S)
    return S, info


@dataclass(frozen=True)
class _RelaxStep:
    """One relaxation of the continuation chain.

    ``reweight``: run the reweighting round toward the paper's measures; ``guard_from``: the
    area weight of the previous step, whose map is kept when this step raises the area.
    """

    weight: float
    reweight: bool
    guard_from: float | None = None


def _relax_chain(balance: float) -> list[_RelaxStep]:
    """The area weights the relaxation runs through to reach ``relax_weight(balance)``.

    A large area weight (and the conformal fallback's weight 0) is reached from the default
    weight's minimiser (straight from the start, Newton crawls while squeezed limbs open under
    the strong area barrier); it also keeps the front monotone. Past ``RELAX_WAYPOINT`` the
    chain runs through that balance's exact map (same weights, same reweighting), and a last
    step that raises the area is not kept: the front stays monotone where a relaxation does
    not converge.
    """
    target, default = relax_weight(balance), relax_weight(DEFAULT_BALANCE)
    if 0.0 < target <= default:
        return [_RelaxStep(target, reweight=True)]
    if balance <= RELAX_WAYPOINT:
        return [_RelaxStep(default, reweight=False), _RelaxStep(target, reweight=True)]
    waypoint = relax_weight(RELAX_WAYPOINT)
    return [
        _RelaxStep(default, reweight=False),
        _RelaxStep(waypoint, reweight=True),
        _RelaxStep(target, reweight=True, guard_from=waypoint),
    ]


def _relax_stage(
    run: _Run, S: NDArray[np.float64], balance: float, options: PathOptions
) -> tuple[NDArray[np.float64], dict, dict | None]:
    """Stage 7: ``sphere_relax`` along :func:`_relax_chain`; a step that did not move the map is not kept.

    Returns the map, the relaxation's record (``rounds``, ``iterations_done``, ``notes``) and
    the map's distortion where a guard measured it (else None).
    """
    V, F = run.V, run.F
    run.begin("sphere_relax")
    started = time.perf_counter()
    relax = {"iterations_done": 0, "notes": [], "rounds": []}
    workspace = RelaxWorkspace(F, len(V))  # one pattern and symbolic factorization for the chain
    d_S = None
    for i, step in enumerate(_relax_chain(balance)):
        left = _seconds_left(options, started)
        if options.relax_seconds and left <= 0:
            relax["notes"].append(f"time budget spent before area weight {step.weight:g}")
            break
        relax_options = {
            "area_weight": step.weight,
            "iterations": options.relax_iterations,
            "time_budget": left,
            "reweight": RELAX_REWEIGHT if step.reweight else 0,
            "workspace": workspace,
        }
        T, r = _relax_step(V, F, S, balance, options, relax_options, first=i == 0, started=started, notes=relax["notes"])
        relax["notes"].extend(r["notes"])
        relax["rounds"].append(
            {"area_weight": step.weight} | {k: r[k] for k in ("energy_before", "energy_after", "iterations_done", "converged")}
        )
        relax["iterations_done"] += r["iterations_done"]
        T, d_T = _keep_reweighting(V, F, T, r, relax["notes"])
        if step.guard_from is not None and r["iterations_done"]:
            d_S = distortion(V, F, S) if d_S is None else d_S
            d_T = distortion(V, F, T) if d_T is None else d_T
            if d_T["area"] > d_S["area"]:
                relax["notes"].append(
                    f"area weight {step.weight:g} raised the area distortion ({d_S['area']:.3f} -> "
                    f"{d_T['area']:.3f}) from the weight {step.guard_from:g} map; that map is kept"
                )
                T, d_T = S, d_S
        if r["iterations_done"]:
            S, d_S = T, d_T
    run.seconds["sphere_relax"] = time.perf_counter() - started
    run.notes.extend(f"sphere_relax: {n}" for n in relax["notes"])
    if relax["iterations_done"]:
        run.measure("sphere_relax", S, d_S)
    return S, relax, d_S


def _seconds_left(options: PathOptions, started: float) -> float:
    """What is left of the relaxation's time budget (0: no budget)."""
    return options.relax_seconds - (time.perf_counter() - started) if options.relax_seconds else 0.0


def _relax_step(
    V: NDArray[np.float64],
    F: NDArray[np.int64],
    S: NDArray[np.float64],
    balance: float,
    options: PathOptions,
    relax_options: dict,
    *,
    first: bool,
    started: float,
    notes: list[str],
) -> tuple[NDArray[np.float64], dict]:
    """One relaxation of the chain; the first runs coarse to fine on large meshes, or retries so.

    A first relaxation (balance > 0) of a mesh of at least ``MULTILEVEL_RETRY_FACES`` faces
    that did not converge (squeezed limbs crawl open) is tried coarse to fine from the same
    start, and the lower energy kept.
    """
    if first and options.relax_multilevel and len(F) >= options.relax_multilevel:
        return _coarse_to_fine(V, F, S, balance, relax_options, options)
    T, r = sphere_relax(V, F, S, **relax_options)
    left = _seconds_left(options, started)
    if not (
        first
        and balance > 0.0
        and len(F) >= MULTILEVEL_RETRY_FACES
        and not r["rounds"][0]["converged"]
        and r["iterations_done"]
        and not (options.relax_seconds and left <= 0)
    ):
        return T, r
    T2, r2 = _coarse_to_fine(V, F, S, balance, relax_options | {"time_budget": left}, options)
    if r2["multilevel"] and r2["energy_after"] < r["energy_after"]:
        notes.append(
            f"the relaxation did not converge (energy {r['energy_after']:.6g}); "
            f"the coarse-to-fine one reached {r2['energy_after']:.6g} and is kept"
        )
        return T2, r2
    return T, r


def _keep_reweighting(
    V: NDArray[np.float64], F: NDArray[np.int64], T: NDArray[np.float64], r: dict, notes: list[str]
) -> tuple[NDArray[np.float64], dict | None]:
    """Keep a relaxation's reweighting round only where it lowers the sum of the paper's two measures.

    On limbed shapes whose relaxation did not converge it can trade a little angle for much
    more area. Returns the map kept and its distortion (None when no reweighting round ran).
    """
    if len(r["rounds"]) <= 1:
        return T, None
    d1, d_T = distortion(V, F, r["first_round"]), distortion(V, F, T)
    if not d_T["angle"] + d_T["area"] <= d1["angle"] + d1["area"]:
        notes.append(
            f"the reweighting round was not kept: angle / area {d1['angle']:.3f} / {d1['area']:.3f} "
            f"-> {d_T['angle']:.3f} / {d_T['area']:.3f}"
        )
        return r["first_round"], d1
    return T, d_T


ORIENTS = ("sampling", "normals", "none")
PURPOSES = ("distortion", "sampling")
# λ of the sampling map's metric I + λ S² (docs/benchmarks.md, "The sampling map")
SAMPLING_SIGNAL = 0.003
# progress fractions of the two stages after the symmetry path's planned ones
SAMPLING_PROGRESS, ORIENT_PROGRESS = 0.9, 0.95
# the orientation search: random rotations tried besides the map as made and its normal
# alignment, and the coarse outputs whose measured error scores each candidate
ORIENT_CANDIDATES = 10
ORIENT_LEVEL = 5
ORIENT_SIZE = 65
ORIENT_SAMPLES = 10_000
ORIENT_SWEEPS = 15


def orient_for_sampling(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    sphere: NDArray[np.float64],
    *,
    candidates: int = ORIENT_CANDIDATES,
    seed: int = 0,
) -> tuple[NDArray[np.float64], dict]:
    """Rotate a finished map to the candidate rotation whose coarse outputs are closest to the surface.

    Where the sampling domains' corners and cut edges land on the surface changes the error of
    the geometry images and remeshes by several percent, and the octahedron and the
    icosahedron prefer different rotations. Candidates: the map as made, its normal alignment
    (:func:`orient_to_normals`, Praun & Hoppe's rule) and ``candidates`` random rotations
    (seeded). Each is scored by the two-sided RMS distance (area-uniform samples, exact
    point-to-triangle) of a level-``ORIENT_LEVEL`` icosahedral remesh and of an
    ``ORIENT_SIZE``² geometry image (shorter diagonals) to the surface, each relative to the
    map as made; the lowest sum wins. Where ``geometry_image`` would warp its sample grid (the
    map as made's coarse area variation above its ``AUTO_CV``), the scored image is warped too
    (an ``ORIENT_SIZE``² warp grid), since the warp changes which rotation samples best. Both
    outputs are sampled through one point locator of the unrotated map (a rotated map is
    queried at counter-rotated points). The coarse outputs' errors rank the candidates as the
    finer ones do; a rotation changes no distortion measure, and a candidate that rounding
    would flip is skipped.

    Returns
    -------
    sphere : (n_vertices, 3) float64
    info : dict
        ``rule`` ("sampling"), ``rotation`` (3×3 list, ``sphere @ R.T``), ``chosen``
        ("as made", "normals" or "random k"), ``score`` (the chosen candidate's sum; 2 for the
        map as made), ``errors`` (its remesh and image RMS relative to the bbox diagonal, and
        the map as made's), ``candidates``, ``score_before`` / ``score_after`` (normal
        alignment scores as in :func:`orient_to_normals`), ``applied``.
    """
    from scipy.spatial.transform import Rotation

    from geometryimage.equalize import AUTO_CV, coarse_area_cv, equalize_grid
    from geometryimage.octahedral import grid_sphere
    from geometryimage.reconstruct import grid_topology, reconstruct
    from remesh.icosahedral import uniform_sphere
    from remesh.locate import SphereLocator, transfer
    from toolkit.distance import ClosestPoints, sample_surface

    V, F, S = vertices, faces, sphere
    normals = vertex_normals(V, F)
    area = triangle_areas(V, F)
    weights = np.bincount(F.ravel(), weights=np.repeat(area / 3.0, 3), minlength=len(V))
    R_n, before, _ = normal_alignment(S, normals, weights)
    rotations = [("as made", np.eye(3)), ("normals", R_n)]
    rotations += (
        [(f"random {k}", R) for k, R in enumerate(Rotation.random(candidates, random_state=seed).as_matrix())]
        if candidates
        else []
    )
    locator = SphereLocator(S, F)
    surface = ClosestPoints(V, F)
    probes = sample_surface(V, F, ORIENT_SAMPLES, seed=seed, include_vertices=False, include_edges=False)[0]
    ico, ico_faces = uniform_sphere(ORIENT_LEVEL)
    n = ORIENT_SIZE
    _, node_to_vertex, vertex_node = grid_topology(n)
    grid = grid_sphere(n).reshape(n * n, 3)[vertex_node]
    warped = coarse_area_cv(V, F, locator) > AUTO_CV
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))) or 1.0

    def rms(points, faces_out):
        there = ClosestPoints(points, faces_out).query(probes)[0]
        back = surface.query(
            sample_surface(points, faces_out, ORIENT_SAMPLES, seed=seed + 1, include_vertices=False, include_edges=False)[0]
        )[0]
        return max(float(np.sqrt(np.mean(there**2))), float(np.sqrt(np.mean(back**2)))) / diag

    scored = []
    for name, R in rotations:
        # the map S @ R.T holds the sphere point q where S holds R.T q: locate R.T q in S
        remesh = transfer(V, F, *locator.locate(ico @ R))
        turned = _TurnedLocator(locator, R)
        points = equalize_grid(V, F, turned, size=n, iterations=ORIENT_SWEEPS).points(n) if warped else grid
        nodes = transfer(V, F, *turned.locate(points))
        image = nodes[node_to_vertex].reshape(n, n, 3)
        img_v, img_f, _ = reconstruct(image)
        scored.append((name, R, rms(remesh, ico_faces), rms(img_v, img_f)))
    base = scored[0]
    ranked = sorted(scored, key=lambda c: c[2] / base[2] + c[3] / base[3])
    for choice in ranked:
        out = unit(S @ choice[1].T)
        if choice[0] == "as made" or not flipped_faces(out, F).any():
            break
    name, R, e_rem, e_img = choice
    if name == "as made":
        out = S
    after = float(np.einsum("ij,ij,i->", out, normals, weights) / weights.sum()) if weights.sum() > 0 else 0.0
    return out, {
        "rule": "sampling",
        "rotation": R.tolist(),
        "chosen": name,
        "score": e_rem / base[2] + e_img / base[3],
        "errors": {
            "remesh_level": ORIENT_LEVEL,
            "image_size": n,
            "image_warped": bool(warped),
            "remesh": e_rem,
            "image": e_img,
            "remesh_as_made": base[2],
            "image_as_made": base[3],
        },
        "candidates": len(rotations),
        "score_before": before,
        "score_after": after,
        "applied": name != "as made",
    }


class _TurnedLocator:
    """The point locator of ``sphere @ R.T`` from that of ``sphere``: it locates ``R.T q`` for ``q``."""

    def __init__(self, locator, rotation: NDArray[np.float64]) -> None:
        self._locator = locator
        self._rotation = rotation

    def locate(self, points: NDArray[np.float64], hint: NDArray[np.int64] | None = None):
        return self._locator.locate(np.asarray(points) @ self._rotation, hint=hint)


def orient_to_normals(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere: NDArray[np.float64]
) -> tuple[NDArray[np.float64], dict]:
    """Rotate a finished map so its sphere points follow the vertex normals (Praun & Hoppe's orientation).

    The rotation (:func:`toolkit.spheremaps.normal_alignment`, vertex-area weighted) decides
    where the sampling domains' corners and cut edges land on the surface, and so the error of
    the geometry images and remeshes made from the map; it changes no distortion measure. It is
    not applied if rounding would flip a face.

    Returns
    -------
    sphere : (n_vertices, 3) float64
    info : dict
        ``rule`` ("normals"), ``rotation`` (3×3 list, applied as ``sphere @ R.T``),
        ``score_before`` / ``score_after`` (vertex-area weighted mean of normal · sphere point),
        ``applied``.
    """
    area = triangle_areas(vertices, faces)
    weights = np.bincount(faces.ravel(), weights=np.repeat(area / 3.0, 3), minlength=len(vertices))
    R, before, after = normal_alignment(sphere, vertex_normals(vertices, faces), weights)
    out = unit(sphere @ R.T)
    applied = after > before and not flipped_faces(out, faces).any()
    if not applied:
        R, out, after = np.eye(3), sphere, before
    return out, {
        "rule": "normals",
        "rotation": R.tolist(),
        "score_before": before,
        "score_after": after,
        "applied": bool(applied),
    }


def _coarse_to_fine(
    V: NDArray[np.float64],
    F: NDArray[np.int64],
    S: NDArray[np.float64],
    balance: float,
    relax_options: dict,
    options: PathOptions,
) -> tuple[NDArray[np.float64], dict]:
    """:func:`filters.sphere_relax.multilevel_relax` from ``S``, its coarsest level mapped by this
    pipeline at the balance of the first area weight (the default's, or ``balance`` below it)."""
    b0 = balance if 0.0 < balance <= DEFAULT_BALANCE else DEFAULT_BALANCE
    coarse = replace(
        options,
        method="symsphere",
        relax_iterations=relax_options["iterations"],
        relax_seconds=0.0,
        relax_max_faces=0,
        relax_multilevel=0,
        measure_stages=False,
    )
    return multilevel_relax(V, F, lambda Vc, Fc: _symmetry_path(Vc, Fc, b0, coarse)[0], start=S, **relax_options)


TINY_FACES = 100
"""Largest mesh the seamless fallback maps when the symmetry path fails.

Only meshes of a few faces leave the symmetry path without two disks (the tetrahedron
has none); on a larger mesh a failure is a defect to report, not one to paper over with
a map that ignores the shape's symmetry.
"""


def _within_memory(options: PathOptions, n_faces: int) -> PathOptions:
    """The options with the relaxation skipped where its estimated memory passes the budget but the
    stages before it fit: a large scan gets the paper stages' map, with a note, instead of a refusal."""
    if not options.can_relax(n_faces) or options.method == "paper":
        return options
    budget, source = memory_budget()
    need = parameterization_bytes(n_faces, True)
    if need <= budget or parameterization_bytes(n_faces, False) > budget:
        return options
    why = f"it needs an estimated {format_bytes(need)}, over the memory budget {format_bytes(budget)} ({source})"
    return replace(options, relax_memory=why)


class _FlippedMap(FilterRuntimeError):
    """The symmetry path's final map has flipped faces: raised rather than returned."""


def spherical_parameterize(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    balance: float = DEFAULT_BALANCE,
    split_mode: str = "auto",
    stitch: bool = True,
    mobius: bool = True,
    method: str = "symsphere",
    relax_iterations: int = 50,
    relax_seconds: float = 0.0,
    relax_max_faces: int = RELAX_MAX_FACES,
    relax_multilevel: int = RELAX_MULTILEVEL_FACES,
    measure_stages: bool = True,
    orient: str = "sampling",
    purpose: str = "distortion",
    progress: Callable[[float, str], None] | None = None,
) -> tuple[NDArray[np.float64], dict]:
    """Bijective map of a closed genus-0 surface onto the unit sphere.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
        Closed genus-0, counter-clockwise seen from outside (the filter checks this).
    balance : float, optional
        Angle ↔ area trade-off in [0, 1]: 0 keeps angles best (the conformal map, see
        above), 1 areas. Default 0.3.
    split_mode : {'auto', 'plane', 'voronoi'}
    stitch : bool, optional
        Run the seam stitching stage. Default True.
    mobius : bool, optional
        Run the area-minimising Möbius normalisation. Default True.
    method : {'symsphere', 'paper'}, optional
        'symsphere' (default): the stages above plus the global relaxation; 'paper': the
        paper's pipeline in the reading that reproduces its Table 1 (``balance`` and
        ``mobius`` are then ignored).
    relax_iterations : int, optional
        Most Newton iterations of the relaxation (its cost: one sparse factorization each).
        Default 50; 0 skips the stage.
    relax_seconds : float, optional
        Time budget of the relaxation in seconds (0: none): the trade of quality for time.
    relax_max_faces : int, optional
        Skip the relaxation (with a note) on meshes with more faces: a budget of time (each
        Newton iteration factors a 2n×2n sparse matrix). Default 0: no limit; the relaxation is
        then skipped, with a note, only where its memory estimate
        (:func:`toolkit.budget.parameterization_bytes`) passes the budget and the stages before
        it fit (a larger mesh is refused in one line before any stage).
    relax_multilevel : int, optional
        Relax meshes of at least this many faces coarse to fine
        (:func:`filters.sphere_relax.multilevel_relax`; the coarsest level mapped by this
        pipeline). Default ``RELAX_MULTILEVEL_FACES``; below it (and everywhere with 0) only
        as a retry, on meshes of at least ``MULTILEVEL_RETRY_FACES`` faces whose relaxation
        (balance > 0) did not converge, kept where it reaches a lower energy.
    measure_stages : bool, optional
        Measure the distortion after every stage (else only at the end).
    orient : {'sampling', 'normals', 'none'}, optional
        The map's final rotation (not with ``method='paper'``): 'sampling' (default) the
        candidate whose coarse remesh and geometry image are closest to the surface
        (:func:`orient_for_sampling`), 'normals' the alignment of sphere points with vertex
        normals (:func:`orient_to_normals`), 'none' the map as made.
    purpose : {'distortion', 'sampling'}, optional
        'distortion' (default): the map that keeps angle and area distortion low;
        'sampling': that map relaxed once more in the signal metric (:func:`_sampling_stage`),
        whose geometry images and remeshes are closer to the surface.
    progress : callable, optional
        ``progress(fraction, stage)`` as each stage starts (fraction: stages started / planned).

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Unit vectors; every face has ``det(s_a, s_b, s_c) > 0``.
    report : dict
        ``path`` (``"symmetry"``, the paper's pipeline, or the seamless fallback's
        ``"central_projection"`` / ``"convex_realization"``, see Notes), ``params`` (settings
        used), ``stages`` (measures per stage), ``final`` (measures), ``seconds`` (per stage
        and ``total``), ``plane``, ``split``, ``refine`` (None when the conformal refinement
        ran), ``conformal`` (its rounds; None otherwise), ``mobius``, ``relax`` (``rounds``:
        area weight, energies, iterations, convergence of each relaxation; None when it did not
        run), ``notes`` (repairs, skipped or stopped stages), ``orientation`` (the final
        rotation and its scores, :func:`orient_to_normals`; None when not oriented),
        ``estimate`` (the returned map's reconstruction-error estimate,
        :func:`toolkit.measures.sampling_estimate`; L2 and L∞ stretch are in ``final``),
        ``sampling`` (``purpose = 'sampling'``: λ, the relaxation's record and the default
        map's measures; None otherwise),
        ``halves`` (arrays ``seam``, ``face_half``, ``seam_loop``).

    Notes
    -----
    The seamless fallback runs only when the symmetry path fails on a mesh of at most
    ``TINY_FACES`` faces: its split finds no two disks (a tetrahedron has none) or its
    final map has a flipped face. It projects the vertices radially onto the sphere from
    a point that sees every face from inside (``central_projection``: the mesh is
    star-shaped about it), else from the centroid of a convex polyhedron with the same
    faces (``convex_realization``), and keeps the map only if every face passes the
    orientation test. ``balance``, ``split_mode`` and ``stitch`` do not apply there;
    ``plane``, ``split``, ``refine`` and ``conformal`` are None, ``halves`` has no seam and
    ``notes`` says why the fallback ran.

    Raises
    ------
    ResourceLimitError
        Before the first stage, when the estimated memory of the run
        (:func:`toolkit.budget.parameterization_bytes`) is over the memory budget.
    FilterRuntimeError
        If the final map has a flipped face (never observed on the shared corpus), or a tiny
        mesh the symmetry path fails on has no seamless map either (its faces are not a
        simplicial sphere).
    """

    if orient not in ORIENTS:  # before any work
        raise ValueError(f"`orient` must be one of {ORIENTS}, got {orient!r}")
    if purpose not in PURPOSES:
        raise ValueError(f"`purpose` must be one of {PURPOSES}, got {purpose!r}")
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    unused = np.flatnonzero(np.bincount(F.ravel(), minlength=len(V)) == 0)
    if len(unused):  # no face places them on the sphere, and the vertex order must be kept
        raise PreconditionError(
            f"spherical_parameterize: {len(unused)} of {len(V)} vertices belong to no face "
            f"(first {int(unused[0])}); they have no place on the sphere. "
            "symsphere repair removes them"
        )
    t_all = time.perf_counter()
    options = PathOptions(
        split_mode=split_mode,
        stitch=stitch,
        mobius=mobius,
        method=method,
        relax_iterations=relax_iterations,
        relax_seconds=relax_seconds,
        relax_max_faces=relax_max_faces,
        relax_multilevel=relax_multilevel,
        measure_stages=measure_stages,
    )
    options = _within_memory(options, len(F))
    relaxes = options.can_relax(len(F)) and method != "paper"  # the paper's method has no relaxation
    check_memory(f"spherical_parameterize: {len(F)} faces", parameterization_bytes(len(F), relaxes), "decimate the mesh")
    try:
        S, report = _symmetry_path(V, F, balance, options, progress)
        report = {"path": "symmetry", **report}
        if method != "paper" and 0.0 < balance < SMALL_BALANCE:
            S, report = _keep_conformal_end(V, F, S, report, options)
    except (NoDiskSplitError, _FlippedMap) as exc:
        if len(F) > TINY_FACES:
            raise
        why = (
            "the symmetry split found no two disks"
            if isinstance(exc, NoDiskSplitError)
            else "the symmetry path's map has flipped faces"
        )
        params = {"balance": float(balance), "split_mode": split_mode, "stitch": stitch, "mobius": mobius, "refine": None}
        S, report = _seamless_map(V, F, why=why, params=params, mobius=mobius, measure_stages=measure_stages, t_all=t_all)
    report["sampling"] = None
    report["params"]["purpose"] = purpose
    if purpose == "sampling":
        if progress is not None:
            progress(SAMPLING_PROGRESS, "sphere_relax (signal metric)")
        S = _sampling_stage(V, F, S, report, balance, options)
    report["orientation"] = None
    if orient != "none" and method != "paper":
        if progress is not None:
            progress(ORIENT_PROGRESS, f"orientation ({orient})")
        t = time.perf_counter()
        S, report["orientation"] = (orient_for_sampling if orient == "sampling" else orient_to_normals)(V, F, S)
        if report["orientation"]["applied"]:  # the same measures up to rounding: those of the returned map
            report["final"] = distortion(V, F, S)
        report["seconds"]["orientation"] = time.perf_counter() - t
    report["estimate"] = sampling_estimate(V, F, S)
    report["seconds"]["total"] = time.perf_counter() - t_all
    return S, report


def _sampling_stage(
    V: NDArray[np.float64], F: NDArray[np.int64], S: NDArray[np.float64], report: dict, balance: float, options: PathOptions
) -> NDArray[np.float64]:
    """The sampling map: ``sphere_relax`` from the finished map in the metric ``I + λ S²`` (``λ = SAMPLING_SIGNAL``).

    Same area weight as ``balance``'s relaxation (0 at balance 0), no reweighting (the
    paper's absolute measures are not its aim). Where no relaxation runs (``method =
    'paper'``, the seamless fallback, ``relax_iterations = 0``, more faces than
    ``relax_max_faces`` or a relaxation past the memory budget) the map is returned as it is
    and ``notes`` say so.
    """
    why = (
        "method 'paper' has no relaxation"
        if options.method == "paper"
        else f"the {report['path']} fallback has no relaxation"
        if report["path"] != "symmetry"
        else "the relaxation is off (relax_iterations 0)"
        if options.relax_iterations <= 0
        else options.relax_skipped(len(F))
        if not options.can_relax(len(F))
        else None
    )
    if why is not None:
        report["notes"].append(f"purpose 'sampling': {why}; the default map is returned")
        return S
    t = time.perf_counter()
    T, r = sphere_relax(
        V,
        F,
        S,
        area_weight=relax_weight(balance) if balance > 0.0 else 0.0,
        signal=SAMPLING_SIGNAL,
        iterations=options.relax_iterations,
        time_budget=options.relax_seconds,
    )
    report["notes"].extend(f"sampling relaxation: {n}" for n in r["notes"])
    before = report["final"]
    if r["iterations_done"]:
        report["final"] = distortion(V, F, T)
        if options.measure_stages:
            report["stages"]["sphere_relax_signal"] = report["final"]
    report["sampling"] = {
        "signal": SAMPLING_SIGNAL,
        "iterations_done": r["iterations_done"],
        "converged": r["converged"],
        "distortion_map": {k: before[k] for k in ("angle", "area", "flips", "stretch_l2", "stretch_linf")},
        "estimate_before": sampling_estimate(V, F, S),
    }
    report["seconds"]["sphere_relax_signal"] = time.perf_counter() - t
    return T


def _keep_conformal_end(
    V: NDArray[np.float64], F: NDArray[np.int64], S: NDArray[np.float64], report: dict, options: PathOptions
) -> tuple[NDArray[np.float64], dict]:
    """Keep the balance-0 map instead of a small balance's map that has more area distortion.

    Balance 0 takes the conformal route and a balance above it the relaxation from the
    default refinement: two different starts, so without this check the smallest balances
    could land above the conformal end on both measures, against the monotone front.
    """
    t = time.perf_counter()
    try:
        S0, r0 = _symmetry_path(V, F, 0.0, options)
    except _FlippedMap:
        return S, report
    report["seconds"]["conformal_end"] = time.perf_counter() - t
    d, d0 = report["final"], r0["final"]
    if d0["area"] < d["area"]:
        report["notes"].append(
            f"balance {report['params']['balance']:g}: the relaxed map (angle / area "
            f"{d['angle']:.3f} / {d['area']:.3f}) has more area distortion than the conformal end "
            f"({d0['angle']:.3f} / {d0['area']:.3f}); the conformal end's map is kept"
        )
        report["final"] = d0
        report["stages"]["conformal_end"] = d0
        S = S0
    return S, report


def _seamless_map(
    V: NDArray[np.float64], F: NDArray[np.int64], *, why: str, params: dict, mobius: bool, measure_stages: bool, t_all: float
) -> tuple[NDArray[np.float64], dict]:
    """Map a tiny mesh the symmetry path cannot by a central projection that is checked to be flip-free.

    From a point that sees every face from inside when there is one, otherwise from the
    centroid of a convex polyhedron with the same faces, which always sees every face;
    the Möbius normalisation then spreads the area as on the symmetry path.
    """

    seconds = {"symmetry_path": time.perf_counter() - t_all}
    stages: dict[str, dict] = {}
    t = time.perf_counter()
    star = star_center(V, F)
    S = central_projection(V, F, star[0]) if star is not None else None
    if S is not None:
        path = "central_projection"
        note = f"{why}; mapped by central projection from the {star[1]}, which sees every face from inside"
    else:
        failed = [
            why,
            "no point sees every face from inside"
            if star is None
            else f"the central projection from the {star[1]} is not one-to-one",
        ]
        try:
            P = convex_realization(F, len(V))
        except ValueError as exc:
            raise FilterRuntimeError(
                f"spherical_parameterize: no flip-free map of this {len(F)}-face mesh: "
                + ", ".join(failed)
                + f", and no convex polyhedron with its faces could be built: {exc}"
            ) from None
        S = central_projection(P, F, P.mean(axis=0))
        if S is None:
            raise FilterRuntimeError(
                f"spherical_parameterize: no flip-free map of this {len(F)}-face mesh: "
                + ", ".join(failed)
                + ", and the projection of its convex realization "
                "flips faces"
            )
        path = "convex_realization"
        note = (
            f"{' and '.join(failed)}; mapped by central projection of a convex polyhedron with the same "
            "faces (Tutte embedding lifted by Maxwell-Cremona)"
        )
    seconds[path] = time.perf_counter() - t
    if measure_stages:
        stages[path] = distortion(V, F, S)
    mob_info = None
    if mobius:
        t = time.perf_counter()
        boosted, mob_info = mobius_area_normalize(V, F, S)
        boosted = boosted / np.linalg.norm(boosted, axis=1, keepdims=True)
        measured = distortion(V, F, boosted)
        if measured["flips"]:  # the boost's own check passed; this one is the final word
            mob_info = {**mob_info, "boost": [0.0, 0.0, 0.0], "area_after": mob_info["area_before"]}
        else:
            S = boosted
            if measure_stages:
                stages["mobius"] = measured
        seconds["mobius"] = time.perf_counter() - t
    final = stages[list(stages)[-1]] if stages else distortion(V, F, S)
    if final["flips"]:
        raise FilterRuntimeError(f"spherical_parameterize: {final['flips']} flipped faces in the {path} map")
    seconds["total"] = time.perf_counter() - t_all
    report = {
        "path": path,
        "params": params,
        "stages": stages,
        "final": final,
        "seconds": seconds,
        "plane": None,
        "split": None,
        "refine": None,
        "conformal": None,
        "mobius": mob_info,
        "notes": [note],
        "halves": {"seam": np.zeros(len(V), bool), "face_half": np.zeros(len(F), np.int8), "seam_loop": np.zeros(0, np.int64)},
    }
    return S, report


FILTER = FilterSpec(
    id="spherical_parameterize",
    version=1,
    category="parameterization",
    summary="Bijective spherical parameterization by symmetry analysis (plane, split, disks, refine, stitch, relax).",
    params=(
        Float(
            "balance",
            default=DEFAULT_BALANCE,
            min=0.0,
            max=1.0,
            doc="Angle ↔ area trade-off: 0 = conformal end (conformal_refine; the literal τ^½ refinement where "
            "the conformal map folds), 1 = area-preserving end (long cumulative area correction).",
        ),
        Choice(
            "split_mode", default="auto", choices=("auto", "plane", "voronoi"), doc="How the seam is found (see symmetry_split)."
        ),
        Bool("stitch", default=True, doc="Smooth the seam band on the sphere after the refinement."),
        Bool("mobius", default=True, doc="Finish with the area-minimising Möbius normalisation."),
        Choice(
            "method",
            default="symsphere",
            choices=METHODS,
            doc="'symsphere': the paper's stages, then the global flip-free relaxation (sphere_relax); "
            "'paper': the paper's pipeline (balance and mobius ignored) in the reading of its refinement "
            "that reproduces its Table 1 (docs/concepts/paper_method.md).",
        ),
        Int(
            "relax_iterations",
            default=50,
            min=0,
            max=1000,
            doc="Most Newton iterations of the global relaxation (one sparse factorization each); 0 skips it.",
        ),
        Float(
            "relax_seconds",
            default=0.0,
            min=0.0,
            max=1e6,
            doc="Time budget of the global relaxation in seconds (0 = none): trades map quality for time.",
        ),
        Int(
            "relax_max_faces",
            default=RELAX_MAX_FACES,
            min=0,
            max=100_000_000,
            doc="Skip the global relaxation (with a note) on meshes with more faces than this; 0 = no limit "
            "(the relaxation is skipped, with a note, only where its estimated memory passes the budget).",
        ),
        Choice(
            "orient",
            default="sampling",
            choices=ORIENTS,
            doc="The map's final rotation (no distortion measure changes; it decides where the sampling "
            "domains' corners land): 'sampling' = the candidate whose coarse remesh and geometry image "
            "are closest to the surface, 'normals' = sphere points aligned with vertex normals "
            "(Praun-Hoppe), 'none' = as made.",
        ),
        Int(
            "relax_multilevel",
            default=RELAX_MULTILEVEL_FACES,
            min=0,
            max=100_000_000,
            doc="Relax meshes of at least this many faces coarse to fine (a progressive mesh's coarsest level "
            "mapped first, its collapses undone level by level); smaller ones only where the relaxation of a "
            "mesh of 90,000 faces or more does not converge (kept where it reaches a lower energy); 0 = only so.",
        ),
        Choice(
            "purpose",
            default="distortion",
            choices=PURPOSES,
            doc="'distortion' = the map with low angle and area distortion; 'sampling' = that map relaxed "
            "once more in a metric that gives the surface's bends more sphere, so geometry images and "
            "remeshes made from it are closer to the surface (higher angle and area distortion).",
        ),
    ),
    produces=("sphere", "half", "seam", "seam_loop", "symmetry_plane"),
    report=("path", "final", "stages", "seconds", "params", "notes", "orientation", "estimate", "sampling"),
    preconditions=("closed_genus0",),
    references=(
        "'A spherical parameterization approach based on symmetry analysis of triangular meshes'.",
        "M. S. Floater: Mean value coordinates. CAGD 20 (2003).",
        "E. Praun, H. Hoppe: Spherical parametrization and remeshing. SIGGRAPH 2003. doi:10.1145/882262.882276",
        "P. V. Sander, S. J. Gortler, J. Snyder, H. Hoppe: Signal-specialized parametrization. EGWR 2002.",
        "J. Teran, E. Sifakis, G. Irving, R. Fedkiw: Robust quasistatic finite elements and flesh simulation. "
        "SCA 2005 (projected Newton). doi:10.1145/1073368.1073394",
    ),
    description=__doc__,
    example='[[node]]\nid = "param"\ntype = "spherical_parameterize"\ninputs = ["mesh"]\nparams = { balance = 0.5 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    S, rep = spherical_parameterize(mesh.vertices, mesh.faces, progress=progress, **p.kwargs())
    halves = rep.pop("halves")
    vh = np.zeros(mesh.n_vertices, np.int8)
    vh[mesh.faces[halves["face_half"] == 1].ravel()] = 1
    vh[halves["seam"]] = 0
    out = mesh.with_attrs(
        vertex={"sphere": S, "half": vh, "seam": halves["seam"]},
        face={"half": halves["face_half"]},
        meta={"seam_loop": [int(x) for x in halves["seam_loop"]], "symmetry_plane": rep["plane"]},
    )
    return out, rep
