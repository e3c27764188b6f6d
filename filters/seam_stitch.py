"""Relax the band around the seam on the sphere, without ever flipping a face.

Method §5. The band is every vertex within ``rings`` edge rings of the seam (paper: 5).
Each sweep (paper: 5) moves every band vertex toward the normalised mean-value-weighted
average of its one-ring on the sphere, but only inside its kernel: the new point ``x``
must keep ``det(p_j, p_{j+1}, x) > 0`` for every consecutive pair of its one-ring, so
the step ``t`` is halved until it does (or the vertex stays). The sweep is a true
Gauss-Seidel pass executed one independent set at a time (no two moved vertices share a
face), so each set is one vectorised update. Seam vertices may leave the equator.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from toolkit.mover import KernelMover, ring_average
from toolkit.operators import mean_value_matrix
from toolkit.params import Int
from toolkit.registry import FilterSpec
from toolkit.topology import independent_sets, ring_distance, vertex_adjacency
from toolkit.triangles import flipped_faces, sphere_dets, unit
from toolkit.validate import as_faces, as_vertices

__all__ = ["seam_stitch", "FILTER"]


def seam_stitch(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    sphere: NDArray[np.float64],
    seam: NDArray[np.bool_],
    rings: int = 5,
    sweeps: int = 5,
    face_scale: NDArray[np.float64] | None = None,
) -> dict:
    """Kernel-restricted Gauss-Seidel smoothing of the seam band on the sphere.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    sphere : (n_vertices, 3) float64
        A bijective spherical map (all face determinants > 0).
    seam : (n_vertices,) bool
    rings : int, optional
        Band width in edge rings around the seam. Default 5.
    sweeps : int, optional
        Gauss-Seidel sweeps. Default 5.
    face_scale : (n_faces,) float64, optional
        Per-triangle factors of the mean value weights (those of the refinement), default 1.

    Returns
    -------
    dict
        ``sphere`` (n_vertices, 3), ``band`` (n_vertices,) bool, ``moved`` (vertex moves
        accepted over all sweeps), ``flips`` (0 when the input had none).
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if rings < 0 or sweeps < 0:
        raise ValueError(f"`rings` and `sweeps` must be >= 0, got {rings}, {sweeps}")
    S = unit(np.asarray(sphere, np.float64))
    seam = np.asarray(seam, bool)
    A = vertex_adjacency(F, len(V))
    band = ring_distance(A, seam, rings) <= rings
    if sweeps == 0 or not band.any():
        return {"sphere": S, "band": band, "moved": 0, "flips": int(flipped_faces(S, F).sum())}
    # only the band rows of the weights are used: build them from the faces touching the band
    near = band[F].any(axis=1)
    W = mean_value_matrix(V, F[near], face_scale=None if face_scale is None else np.asarray(face_scale)[near], n_vertices=len(V))
    mover = KernelMover(F, len(V))
    sets = independent_sets(A, band)
    dets = sphere_dets(S, F)
    floor = float(np.quantile(dets[dets > 0], 0.01)) if (dets > 0).any() else 0.0
    moved = 0
    for _ in range(sweeps):
        for ind in sets:
            tgt = ring_average(A, S, ind, weights=W)
            moved += len(mover.move(S, ind, tgt, policy="largest", floor=floor))
    return {"sphere": S, "band": band, "moved": int(moved), "flips": int(flipped_faces(S, F).sum())}


FILTER = FilterSpec(
    id="seam_stitch",
    version=1,
    category="parameterization",
    summary="Smooth the seam band on the sphere (kernel-restricted Gauss-Seidel; never flips a face).",
    params=(
        Int("rings", default=5, min=0, max=100, doc="Band width: vertices within this many edge rings of the seam."),
        Int("sweeps", default=5, min=0, max=1000, doc="Number of Gauss-Seidel sweeps over the band."),
    ),
    requires=("sphere", "seam"),
    produces=("sphere",),
    report=("band_vertices", "moved", "flips"),
    references=("'A spherical parameterization approach based on symmetry analysis of triangular meshes'.",),
    description=__doc__,
    example='[[node]]\nid = "stitched"\ntype = "seam_stitch"\ninputs = ["refined"]\nparams = { rings = 5, sweeps = 5 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    r = seam_stitch(
        mesh.vertices,
        mesh.faces,
        sphere=mesh.vertex_attrs["sphere"],
        seam=mesh.vertex_attrs["seam"],
        **p.kwargs(),
    )
    out = mesh.with_attrs(vertex={"sphere": r["sphere"]})
    return out, {"band_vertices": int(r["band"].sum()), "moved": r["moved"], "flips": r["flips"]}
