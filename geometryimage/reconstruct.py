"""Geometry image → closed genus-0 triangle mesh (Praun & Hoppe 2003, octahedral layout).

Each cell of the ``n × n`` node grid is split in two triangles along one of its diagonals:

* ``"shorter"`` (the default, recorded as ``diagonal = "shorter"`` in an EXR's metadata): the
  diagonal whose two node positions are closer in 3D (squared lengths in float64 of the stored
  values); on a tie, in the four cells at the square's corners (the south pole) and in the eight
  cells beside the midpoints of its edges (fixed points of the folds: the two cells there are each
  other's fold image with a whole triangle's welded nodes in common), the fixed pattern's. A reader
  recomputes it from the pixels alone. Where the map stretches a cell across a ridge or valley the
  shorter diagonal follows it instead of cutting across it: the rebuilt mesh is closer to the
  surface. The rule reads only node values and glued nodes hold equal values, so the border folds
  stay seamless;
* ``"fixed"`` (images without the key): the diagonal parallel to the octahedron edge of its
  quadrant (the ``(1, -1)`` diagonal in the quadrants ``u v > 0``, ``(1, 1)`` in the others), so
  the triangulation contains the octahedron's twelve edges and is symmetric under the border folds.

Either way every cell is a disk of the folded square (a sphere), so the mesh is closed genus 0.
The glued border nodes are welded (:func:`geometryimage.octahedral.fold_index`): the result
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

__all__ = ["DIAGONALS", "grid_topology", "cell_diagonals", "reconstruct", "mesh_from_image"]

DIAGONALS = ("shorter", "fixed")


@lru_cache(maxsize=8)
def _cells(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Corner nodes ``(A, B, C, D)`` of every cell, its fixed-pattern diagonal, its corner-cell flag."""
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
    # cells on a node that a border fold maps to itself or to a corner (the four edge midpoints and
    # the south pole): the two cells beside an edge midpoint are fold images sharing all three welded
    # nodes of a triangle, so only a fold-symmetric choice (the fixed one) keeps them from doubling it
    on_border = (i % (n - 2) == 0) | (j % (n - 2) == 0)
    special = ((i % (n - 2) == 0) & ((j % (n - 2) == 0) | (j == h - 1) | (j == h))) | (
        (j % (n - 2) == 0) & ((i == h - 1) | (i == h))
    )
    corner = np.broadcast_to(special & on_border, (n - 1, n - 1)).ravel()
    corners = np.stack([A, B, C, D])
    for a in (corners, anti, corner):
        a.setflags(write=False)
    return corners, anti, corner


def _cell_faces(n: int, anti: np.ndarray) -> np.ndarray:
    """Node triangles of every cell, split along B-D where ``anti`` and along A-C elsewhere."""
    (A, B, C, D), _, _ = _cells(n)
    node_faces = np.empty(((n - 1) * (n - 1), 2, 3), np.int64)
    node_faces[:, 0, 0] = A
    node_faces[:, 0, 1] = B
    node_faces[:, 0, 2] = np.where(anti, D, C)
    node_faces[:, 1, 0] = np.where(anti, B, A)
    node_faces[:, 1, 1] = C
    node_faces[:, 1, 2] = D
    return node_faces.reshape(-1, 3)


@lru_cache(maxsize=8)
def _grid_topology(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    node_faces = _cell_faces(n, _cells(n)[1])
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


def cell_diagonals(positions: NDArray[np.floating], diagonal: str = "shorter") -> NDArray[np.bool_]:
    """Which diagonal splits each cell: True for B-D (the ``(1, -1)`` direction), False for A-C.

    Parameters
    ----------
    positions : (n, n, 3) float
        Node positions; the canonical node's value of each glued border node is used.
    diagonal : {'shorter', 'fixed'}, optional
        The rule (module docstring). Default 'shorter'.

    Returns
    -------
    ((n - 1)², ) bool
        Cells in row-major order (cell ``(i, j)`` has nodes ``(i, j)`` to ``(i + 1, j + 1)``).
    """
    if diagonal not in DIAGONALS:
        raise ValueError(f"`diagonal` must be one of {', '.join(DIAGONALS)}, got {diagonal!r}")
    P = np.asarray(positions)
    n = P.shape[0]
    (A, B, C, D), anti, corner = _cells(n)
    if diagonal == "fixed":
        return anti.copy()
    canon = fold_index(n).ravel()
    X = P.reshape(n * n, 3)[canon].astype(np.float64)
    ac = X[A] - X[C]
    bd = X[B] - X[D]
    ac2 = np.einsum("ij,ij->i", ac, ac)
    bd2 = np.einsum("ij,ij->i", bd, bd)
    out = np.where(bd2 < ac2, True, np.where(ac2 < bd2, False, anti))
    out[corner] = anti[corner]
    return out


def reconstruct(
    positions: NDArray[np.floating],
    diagonal: str = "shorter",
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64]]:
    """Rebuild the triangle mesh of a geometry image.

    Parameters
    ----------
    positions : (n, n, 3) float
        Node positions (the ``P`` channels), ``n = 2^k + 1``. Glued border nodes should hold
        equal values; the canonical node's value (:func:`fold_index`) is used.
    diagonal : {'shorter', 'fixed'}, optional
        How each cell is split (module docstring). Default 'shorter'.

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
    if diagonal not in DIAGONALS:
        raise ValueError(f"`diagonal` must be one of {', '.join(DIAGONALS)}, got {diagonal!r}")
    n = P.shape[0]
    faces, node_to_vertex, vertex_node = grid_topology(n)
    vertices = P.reshape(n * n, 3)[vertex_node].astype(np.float64)
    if not np.isfinite(vertices).all():
        raise ValueError(f"`positions` has {int((~np.isfinite(vertices)).any(axis=1).sum())} non-finite nodes")
    if diagonal == "fixed":
        return vertices, faces.copy(), vertex_node.copy()
    faces = node_to_vertex[_cell_faces(n, cell_diagonals(P, diagonal))]
    return vertices, faces, vertex_node.copy()


def mesh_from_image(
    array: NDArray[np.floating],
    channels: list[str] | tuple[str, ...],
    *,
    mapping: str = "equal_area",
    meta: dict | None = None,
    sphere: NDArray[np.floating] | None = None,
    diagonal: str = "shorter",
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
    diagonal : {'shorter', 'fixed'}, optional
        How each cell is split (module docstring). Default 'shorter'.

    Returns
    -------
    Mesh
        Vertex attributes ``sphere`` (the node's sphere point: a valid parameterization),
        ``normal`` (renormalised ``N``, if present) and one attribute per other channel group.
    """
    groups = split_channels(array, channels)
    if "position" not in groups:
        raise ValueError(f"image has no P.X P.Y P.Z channels (channels: {', '.join(channels)})")
    vertices, faces, vertex_node = reconstruct(groups.pop("position"), diagonal=diagonal)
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
