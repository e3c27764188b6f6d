"""Geometry image → closed genus-0 triangle mesh (Praun & Hoppe 2003, octahedral layout).

Each cell of the ``n × n`` node grid is split along the diagonal parallel to the octahedron edge
of its quadrant (the ``(1, -1)`` diagonal in the quadrants ``u v > 0``, ``(1, 1)`` in the others),
so the triangulation contains the octahedron's twelve edges and is symmetric under the border
folds. The glued border nodes are welded (:func:`geometryimage.octahedral.fold_index`): the result
has ``(n - 1)² + 2`` vertices and ``2 (n - 1)²`` faces, counter-clockwise seen from outside (the
octahedral unfolding preserves orientation, so counter-clockwise in (u, v) is outward).

Vertex order: the canonical nodes in row-major order (row 0 is v = 1); vertex 0 is the south
pole (the four corners).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from geometryimage.channels import split_channels
from geometryimage.octahedral import _require_size, fold_index, grid_sphere
from toolkit.mesh import Mesh
from toolkit.triangles import unit

__all__ = ["grid_topology", "reconstruct", "mesh_from_image"]


@lru_cache(maxsize=8)
def _grid_topology(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h = (n - 1) // 2
    i = np.arange(n - 1, dtype=np.int64)[:, None]
    j = np.arange(n - 1, dtype=np.int64)[None, :]
    # Corners of cell (i, j) in (u, v): A = (u0, v0), B = (u1, v0), C = (u1, v1), D = (u0, v1),
    # counter-clockwise in the square; rows run downwards in v.
    D = np.broadcast_to(i * n + j, (n - 1, n - 1)).ravel()
    C = D + 1
    A = D + n
    B = A + 1
    anti = np.broadcast_to((j >= h) == (i < h), (n - 1, n - 1)).ravel()  # quadrants I, III: D-B
    node_faces = np.empty(((n - 1) * (n - 1), 2, 3), np.int64)
    node_faces[:, 0, 0] = A
    node_faces[:, 0, 1] = B
    node_faces[:, 0, 2] = np.where(anti, D, C)
    node_faces[:, 1, 0] = np.where(anti, B, A)
    node_faces[:, 1, 1] = C
    node_faces[:, 1, 2] = D
    node_faces = node_faces.reshape(-1, 3)
    canon = fold_index(n).ravel()
    vertex_node = np.flatnonzero(canon == np.arange(n * n))
    node_to_vertex = np.empty(n * n, np.int64)
    node_to_vertex[vertex_node] = np.arange(len(vertex_node))
    node_to_vertex = node_to_vertex[canon]
    faces = node_to_vertex[node_faces]
    for a in (faces, node_to_vertex, vertex_node):
        a.setflags(write=False)
    return faces, node_to_vertex, vertex_node


def grid_topology(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """The welded triangulation of an ``n × n`` octahedral image (cached, read-only).

    Parameters
    ----------
    n : int
        Image size, ``2^k + 1``.

    Returns
    -------
    faces : (2 (n - 1)², 3) int64
        Triangles over the welded vertices, counter-clockwise seen from outside.
    node_to_vertex : (n * n,) int64
        Welded vertex of every node (flat index ``i * n + j``).
    vertex_node : ((n - 1)² + 2,) int64
        The canonical node of every vertex.
    """
    return _grid_topology(_require_size(n))


def reconstruct(
    positions: NDArray[np.floating],
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Rebuild the triangle mesh of a geometry image.

    Parameters
    ----------
    positions : (n, n, 3) float
        Node positions (the ``P`` channels), ``n = 2^k + 1``. Glued border nodes should hold
        equal values; the canonical node's value (:func:`fold_index`) is used.

    Returns
    -------
    vertices : ((n - 1)² + 2, 3) float64
    faces : (2 (n - 1)², 3) int64
        Closed, genus 0, counter-clockwise seen from outside.
    vertex_node : ((n - 1)² + 2,) int64
        Flat node index ``i * n + j`` of every vertex: ``image.reshape(n * n, -1)[vertex_node]``
        gives any other channel per vertex.

    Raises
    ------
    ValueError
        If ``positions`` is not (n, n, 3) with ``n = 2^k + 1``, or holds non-finite values.
    """
    P = np.asarray(positions)
    if P.ndim != 3 or P.shape[0] != P.shape[1] or P.shape[2] != 3:
        raise ValueError(f"`positions` must have shape (n, n, 3), got {P.shape}")
    n = P.shape[0]
    faces, _, vertex_node = grid_topology(n)
    vertices = P.reshape(n * n, 3)[vertex_node].astype(np.float64)
    if not np.isfinite(vertices).all():
        raise ValueError(f"`positions` has {int((~np.isfinite(vertices)).any(axis=1).sum())} non-finite nodes")
    return vertices, faces.copy(), vertex_node.copy()


def mesh_from_image(
    array: NDArray[np.floating],
    channels: list[str] | tuple[str, ...],
    *,
    mapping: str = "equal_area",
    meta: dict | None = None,
    sphere: NDArray[np.floating] | None = None,
):
    """A :class:`toolkit.mesh.Mesh` from an image array with named channels.

    Parameters
    ----------
    array : (n, n, C) float
        Image; must contain ``P.X P.Y P.Z``.
    channels : sequence of C str
        Channel names (``P.X P.Y P.Z N.X N.Y N.Z color.R ...``).
    mapping : {'equal_area', 'radial'}, optional
        Octahedral map the image was sampled with; gives the ``sphere`` attribute.
    meta : dict, optional
        Metadata for the mesh.
    sphere : ((n - 1)² + 2, 3) float, optional
        The sphere point of each welded vertex when the image was sampled at warped points
        (:mod:`geometryimage.equalize`); default the octahedral map's points (also a valid
        parameterization of the rebuilt mesh, just not the one it was sampled with).

    Returns
    -------
    Mesh
        Vertex attributes ``sphere`` (the node's sphere point: a valid parameterization),
        ``normal`` (renormalised ``N``, if present) and one attribute per other channel group.
    """
    groups = split_channels(array, channels)
    if "position" not in groups:
        raise ValueError(f"image has no P.X P.Y P.Z channels (channels: {', '.join(channels)})")
    vertices, faces, vertex_node = reconstruct(groups.pop("position"))
    n = array.shape[0]
    if sphere is None:
        sphere = grid_sphere(n, mapping=mapping).reshape(n * n, 3)[vertex_node]
    else:
        sphere = np.asarray(sphere, np.float64)
        if sphere.shape != (len(vertices), 3):
            raise ValueError(f"`sphere` has shape {sphere.shape}, expected ({len(vertices)}, 3)")
    attrs = {"sphere": sphere}
    for name, values in groups.items():
        per_vertex = values.reshape(n * n, -1)[vertex_node].astype(np.float64)
        if name == "normal":
            per_vertex = unit(per_vertex)
        if per_vertex.shape[1] == 1:
            per_vertex = per_vertex[:, 0]
        attrs[name] = per_vertex
    return Mesh(vertices, faces, vertex_attrs=attrs, meta=meta)
