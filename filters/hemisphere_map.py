"""Map each half to a unit disk with mean value weights and lift the disks to hemispheres.

Method §3. The seam loop gets shared angles ``θ_k = 2π · arc length / loop length``
(both halves agree exactly on the equator). Each half's boundary vertex ``k`` is pinned
at ``(cos θ_k, sin θ_k)`` and its interior solves ``Σ_j w_ij (u_j - u_i) = 0`` with
Floater's mean value weights ``w_ij = (tan(α/2) + tan(β/2)) / |X_j - X_i|`` of the 3D
triangles. The weights are positive and the boundary convex, so each disk map is a
bijection (Tutte / Floater). Interior vertices of one half only see faces of that half,
so both halves and both coordinates are one block-diagonal system: one sparse LU per
half, shared by both coordinates (:class:`toolkit.sparse.MeanValueSystem`).
The disks are lifted by inverse stereographic projection; the half whose boundary runs
clockwise in its disk (half 1, since the loop is ordered with half 0 on its left) goes
south, so every face ends up positively oriented on the sphere.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from toolkit.mover import repair_flips
from toolkit.registry import FilterSpec
from toolkit.sparse import MeanValueSystem
from toolkit.spheremaps import lift_halves, seam_arc_angles, stereo_project
from toolkit.triangles import disk_dets, sphere_dets
from toolkit.validate import as_faces, as_vertices

__all__ = ["hemisphere_map", "FILTER"]


def hemisphere_map(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    face_half: NDArray[np.int8],
    seam_loop: NDArray[np.int64],
    seam_angles: NDArray[np.float64] | None = None,
    reuse: bool = True,
) -> dict:
    """Disk maps of both halves and their stereographic lift to the unit sphere.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    face_half : (n_faces,) int8
        0 / 1 per face; the seam is the boundary between the two face sets.
    seam_loop : (L,) int64
        The seam vertices in loop order (either direction; it is oriented here so that
        half 0 lies on its left).
    seam_angles : (L,) float64, optional
        Strictly increasing angles in [0, 2π) for the loop vertices (in the given order);
        default arc-length angles.
    reuse : bool, optional
        Whether the returned ``system`` will be solved again (the refinement): its halves are
        then ordered for repeated factorizations. False when the disk maps are solved once.
        Default True.

    Returns
    -------
    dict
        ``disk_uv`` (n_vertices, 2), ``sphere`` (n_vertices, 3), ``south`` (n_vertices,) bool
        (vertices of half 1 off the seam), ``seam_angles`` (L,) in the oriented loop order,
        ``seam_loop`` (L,) oriented, ``flips_lifted`` int (faces the lift bent over: straight
        disk edges become arcs, so long thin triangles along the seam can flip), ``flips`` int
        (faces with det <= 0 left after the local repair; 0 expected), ``disk_flips`` int
        (wrongly oriented disk triangles after the repair), ``system`` (the
        :class:`toolkit.sparse.MeanValueSystem` of this seam, reusable by the refinement).
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    half = np.asarray(face_half, np.int8)
    loop = np.asarray(seam_loop, np.int64)
    if half.shape != (len(F),):
        raise ValueError(f"`face_half` must have one entry per face ({len(F)}), got {half.shape}")
    if len(loop) < 3 or len(np.unique(loop)) != len(loop):
        raise ValueError(f"`seam_loop` must be a simple loop of >= 3 vertices, got {len(loop)} entries")
    theta = seam_arc_angles(V, loop) if seam_angles is None else np.asarray(seam_angles, np.float64)
    # orientation: is the directed edge loop[0] -> loop[1] a half-edge of a half-0 face?
    f0 = F[half == 0]
    a, b = loop[0], loop[1]
    fwd = ((f0 == a) & (np.roll(f0, -1, axis=1) == b)).any()
    if not fwd:
        loop = loop[::-1].copy()
        theta = np.mod(-theta[::-1], 2 * np.pi)
        loop = np.roll(loop, 1)
        theta = np.roll(theta, 1)
    seam = np.zeros(len(V), bool)
    seam[loop] = True
    south = np.zeros(len(V), bool)
    south[F[half == 1].ravel()] = True
    south &= ~seam
    values = np.zeros((len(V), 2))
    values[loop, 0] = np.cos(theta)
    values[loop, 1] = np.sin(theta)
    system = MeanValueSystem(V, F, seam, ordered=reuse)
    uv = system.solve_scaled(values)
    S = lift_halves(uv, south, seam)
    dets = sphere_dets(S, F)
    flips_lifted = int((~(dets > 0)).sum())
    if flips_lifted:
        # straight disk edges become circular arcs on the sphere: extreme slivers can flip
        # a failed repair makes the caller try the next split: give up once it stalls
        S, remaining = repair_flips(S, F, fixed=seam, patience=8, dets=dets)
        uv = stereo_project(S, south)
    else:
        remaining = 0
    return {
        "disk_uv": uv,
        "sphere": S,
        "south": south,
        "seam_angles": theta,
        "seam_loop": loop,
        "flips": remaining,
        "flips_lifted": flips_lifted,
        "disk_flips": int(_disk_flips(uv, F, half)),
        "system": system,
    }


def _disk_flips(uv, F, half):
    d = disk_dets(uv, F)
    return ((half == 0) & ~(d > 0)).sum() + ((half == 1) & ~(d < 0)).sum()


FILTER = FilterSpec(
    id="hemisphere_map",
    version=1,
    category="parameterization",
    summary="Mean-value disk map of each half, lifted to a hemisphere by inverse stereographic projection.",
    params=(),
    requires=("half", "seam", "seam_loop"),
    produces=("disk_uv", "sphere"),
    report=("flips", "flips_lifted"),
    references=(
        "M. S. Floater: Mean value coordinates. CAGD 20 (2003). doi:10.1016/S0167-8396(03)00002-5",
        "'A spherical parameterization approach based on symmetry analysis of triangular meshes'.",
    ),
    description=__doc__,
    example='[[node]]\nid = "hemi"\ntype = "hemisphere_map"\ninputs = ["halves"]\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    r = hemisphere_map(
        mesh.vertices, mesh.faces, face_half=mesh.face_attrs["half"], seam_loop=np.asarray(mesh.meta["seam_loop"], np.int64)
    )
    out = mesh.with_attrs(
        vertex={"disk_uv": r["disk_uv"], "sphere": r["sphere"]},
        meta={"seam_loop": [int(x) for x in r["seam_loop"]], "seam_angles": [float(x) for x in r["seam_angles"]]},
    )
    return out, {"flips": r["flips"], "flips_lifted": r["flips_lifted"]}
