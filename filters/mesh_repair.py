"""Repair a mesh into a closed, outward genus-0 surface where that is possible.

Repairs, in this order, each optional: merge vertices at exactly equal positions (STL
soups; only vertices on open boundary edges, so coincident vertices of a closed surface
stay apart), drop faces with a repeated corner or zero area, drop duplicate faces, drop
unreferenced vertices, make face orientation coherent and outward, close holes of at
most ``max_hole_edges`` edges (pymeshlab ``meshing_close_holes``). Surviving vertices
keep their relative order (a merged group takes the place of its first vertex).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import MeshValidationError
from toolkit.mesh import Mesh
from toolkit.params import Bool, Int
from toolkit.registry import FilterSpec
from toolkit.triangles import triangle_areas
from toolkit.validate import ZERO_AREA, as_faces, as_vertices, duplicate_face_mask, mesh_problems, topology

__all__ = ["mesh_repair", "FILTER"]


def _compact(vertices, faces, keep_vertex):
    old_to_new = np.full(len(vertices), -1, np.int64)
    old_to_new[keep_vertex] = np.arange(int(keep_vertex.sum()))
    return vertices[keep_vertex], old_to_new[faces], old_to_new


def _orient_coherently(vertices, faces):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices, face_matrix=faces.astype(np.int32)))
    ms.apply_filter("meshing_re_orient_faces_coherently")
    new = np.asarray(ms.current_mesh().face_matrix(), np.int64)
    if new.shape != faces.shape or not np.array_equal(np.sort(new, 1), np.sort(faces, 1)):
        return faces  # MeshLab changed more than orientation: keep ours
    return new


def mesh_repair(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    merge_vertices: bool = True,
    drop_degenerate: bool = True,
    drop_duplicates: bool = True,
    drop_unreferenced: bool = True,
    reorient: bool = True,
    max_hole_edges: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], dict[str, Any]]:
    """Apply the repairs; return ``vertices, faces, old_to_new, changes``.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    merge_vertices : bool
        Merge vertices on open boundary edges whose coordinates are exactly equal.
    drop_degenerate, drop_duplicates, drop_unreferenced : bool
        Remove zero-area / repeated-corner faces, repeated faces, vertices no face uses.
    reorient : bool
        Make orientation coherent and outward (positive signed volume).
    max_hole_edges : int
        Close boundary loops of at most this many edges (0 = never).

    Returns
    -------
    vertices : (n_out, 3) float64
    faces : (m_out, 3) int64
    old_to_new : (n_vertices,) int64
        New index of every input vertex, -1 where it was dropped.
    changes : dict
        Counts of what changed (``merged_vertices``, ``dropped_faces``...).
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    changes: dict[str, Any] = {}
    old_to_new = np.arange(len(V))
    if merge_vertices and len(V):
        # Only vertices on open boundary edges are candidates: merging coincident vertices
        # of an already closed surface can only make it non-manifold.
        mesh = Mesh(V, F)
        candidate = np.zeros(len(V), bool)
        candidate[mesh.edges[mesh.edge_face_count == 1].ravel()] = True
        representative = np.arange(len(V))
        idx = np.flatnonzero(candidate)
        if len(idx):
            _, first, inverse = np.unique(V[idx], axis=0, return_index=True, return_inverse=True)
            representative[idx] = idx[first[inverse.reshape(-1)]]
        merged = int((representative != np.arange(len(V))).sum())
        if merged:
            F = representative[F]
            keep = representative == np.arange(len(V))
            V, F, step = _compact(V, F, keep)
            old_to_new = step[representative[old_to_new]]
        changes["merged_vertices"] = merged
    if drop_degenerate and len(F):
        repeated = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
        area = triangle_areas(V, F)
        diag = float(np.linalg.norm(V.max(0) - V.min(0))) if len(V) else 0.0
        bad = repeated | ~(area > ZERO_AREA * max(diag, 1e-300) ** 2)
        F = F[~bad]
        changes["dropped_degenerate_faces"] = int(bad.sum())
    if drop_duplicates and len(F):
        dup = duplicate_face_mask(F)
        F = F[~dup]
        changes["dropped_duplicate_faces"] = int(dup.sum())
    if drop_unreferenced:
        used = np.zeros(len(V), bool)
        used[F.ravel()] = True
        if not used.all():
            V, F, step = _compact(V, F, used)
            old_to_new = np.where(old_to_new >= 0, step[np.maximum(old_to_new, 0)], -1)
        changes["dropped_unreferenced_vertices"] = int((~used).sum())
    if max_hole_edges > 0 and len(F):
        t = topology(Mesh(V, F))
        if t.n_boundary_edges:
            import pymeshlab

            ms = pymeshlab.MeshSet()
            ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
            ms.apply_filter("meshing_close_holes", maxholesize=int(max_hole_edges), selfintersection=False)
            m = ms.current_mesh()
            newV = np.asarray(m.vertex_matrix(), np.float64)
            if len(newV) >= len(V) and np.array_equal(newV[: len(V)], V):
                changes["added_hole_faces"] = int(m.face_number() - len(F))
                V, F = newV, np.asarray(m.face_matrix(), np.int64)
    if reorient and len(F):
        t = topology(Mesh(V, F))
        if t.n_inconsistent_edges and t.n_nonmanifold_edges == 0:
            F = _orient_coherently(V, F)
            changes["reoriented_coherently"] = True
        mesh = Mesh(V, F)
        if mesh.signed_volume < 0:
            F = F[:, [0, 2, 1]]
            changes["flipped_inward_faces"] = int(len(F))
    return V, F, old_to_new, changes


FILTER = FilterSpec(
    id="mesh_repair",
    version=1,
    category="repair",
    summary="Merge duplicate vertices, drop degenerate/duplicate faces, reorient outward, close small holes.",
    params=(
        Bool("merge_vertices", default=True, doc="Merge boundary vertices at exactly equal positions (STL soups)."),
        Bool("drop_degenerate", default=True, doc="Drop faces with a repeated corner or zero area."),
        Bool("drop_duplicates", default=True, doc="Drop faces that repeat another face's corners."),
        Bool("reorient", default=True, doc="Make orientation coherent and outward (positive volume)."),
        Int("max_hole_edges", default=0, min=0, doc="Close holes with at most this many boundary edges (0 = never)."),
        Bool("strict", default=True, doc="Fail unless the result is a closed, outward genus-0 mesh."),
    ),
    report=("changes", "problems"),
    carries_attributes=False,
    description="Vertices that survive keep their relative order; attributes are remapped to them.",
    example='[[node]]\nid = "fixed"\ntype = "mesh_repair"\ninputs = ["scan"]\nparams = { max_hole_edges = 30 }',
)


@FILTER.apply
def _apply(mesh, p, progress):
    V, F, old_to_new, changes = mesh_repair(mesh.vertices, mesh.faces, **p.kwargs("strict"))
    out = Mesh(V, F, meta=mesh.meta)
    found = mesh_problems(out)[1]
    if found and p.strict:
        raise MeshValidationError(f"cannot repair into a closed genus-0 mesh: {found[0]}")
    return out, {"changes": changes, "problems": found}
