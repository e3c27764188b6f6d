"""Sample a spherically parameterized mesh into an octahedral geometry image.

An ``n × n`` image (``n = 2^k + 1``) has node-centred samples: node ``(i, j)`` sits at
``(u, v) = (-1 + 2 j / (n - 1), 1 - 2 i / (n - 1))`` of the square, whose sphere point is given by
the octahedral map (:mod:`geometryimage.octahedral`). The sphere point is located in the mesh's
parameterization (:func:`remesh.locate.locate`: the chord triangle hit by the ray from the
origin) and every channel is interpolated with its barycentric coordinates.

The border fold symmetry is exact by construction: only the canonical nodes
(:func:`geometryimage.octahedral.fold_index`) are sampled, and the glued nodes copy their values.

Channel names: :mod:`geometryimage.channels`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from geometryimage.channels import PREFIX, channel_names
from geometryimage.octahedral import MAPS, _require_size, grid_sphere
from geometryimage.reconstruct import grid_topology
from remesh.locate import SphereLocator, transfer
from toolkit.mesh import Mesh
from toolkit.validate import as_faces, as_vertices

__all__ = ["sample"]


def sample(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    sphere: NDArray[np.float64],
    *,
    size: int,
    mapping: str = "equal_area",
    normals: NDArray[np.float64] | None = None,
    attributes: Mapping[str, NDArray] | None = None,
    locator=None,
    warp=None,
) -> tuple[NDArray[np.float64], list[str]]:
    """Sample positions, normals and per-vertex attributes into an ``size × size`` image.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions.
    faces : (n_faces, 3) int64
        Triangles, counter-clockwise seen from outside.
    sphere : (n_vertices, 3) float64
        A valid spherical parameterization (unit vectors, no flipped faces).
    size : int
        Image size ``2^k + 1`` (3, 5, 9, ..., 1025, ...).
    mapping : {'equal_area', 'radial'}, optional
        Octahedron → sphere map. Default 'equal_area'.
    normals : (n_vertices, 3) float64, optional
        Vertex normals to interpolate (renormalised per sample). Default: area-weighted
        vertex normals of the mesh.
    attributes : mapping of str to (n_vertices,) or (n_vertices, c) float, optional
        Further per-vertex attributes (``color`` ...) to interpolate into their own channels.
    locator : remesh.locate.SphereLocator, optional
        A locator built for ``(sphere, faces)``, reused across several sizes.
    warp : geometryimage.equalize.GridWarp, optional
        Sample at the warped sphere points ``warp.points(size)`` instead of the octahedral
        map's (:mod:`geometryimage.equalize`); ``mapping`` is then not used.

    Returns
    -------
    image : (size, size, C) float64
        ``P.X P.Y P.Z N.X N.Y N.Z`` then the attribute channels; glued border nodes are equal.
    channels : list of C str
        The channel names.

    Raises
    ------
    ValueError
        Bad shapes, ``size`` not ``2^k + 1``, unknown ``mapping``.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, n_vertices=len(V))
    S = as_vertices(sphere)
    if len(S) != len(V):
        raise ValueError(f"`sphere` has {len(S)} rows, `vertices` has {len(V)}")
    try:
        n = _require_size(size)
    except ValueError as exc:
        raise ValueError(f"`size`: {exc}") from None
    if mapping not in MAPS:
        raise ValueError(f"`mapping` must be one of {', '.join(MAPS)}, got {mapping!r}")
    if normals is None:
        normals = Mesh(V, F).vertex_normals
    N = as_vertices(normals)
    if len(N) != len(V):
        raise ValueError(f"`normals` has {len(N)} rows, `vertices` has {len(V)}")

    groups: list[tuple[str, NDArray[np.float64]]] = [("position", V), ("normal", N)]
    for name, values in (attributes or {}).items():
        if name in PREFIX:
            raise ValueError(f"attribute name '{name}' is reserved for the {PREFIX[name]} channels")
        a = np.asarray(values, dtype=np.float64)
        if a.shape[0] != len(V) or a.ndim not in (1, 2):
            raise ValueError(f"attribute '{name}' has shape {a.shape}, expected ({len(V)},) or ({len(V)}, c)")
        groups.append((name, a.reshape(len(V), -1)))
    channels: list[str] = []
    for name, a in groups:
        channels += channel_names(name, a.shape[1])
    table = np.concatenate([a for _, a in groups], axis=1)

    _, node_to_vertex, vertex_node = grid_topology(n)
    if warp is None:
        points = grid_sphere(n, mapping=mapping).reshape(n * n, 3)[vertex_node]
    else:
        points = warp.points(n)
    if locator is None:
        locator = SphereLocator(S, F)
    face_index, bary = locator.locate(points)
    values = transfer(table, F, face_index, bary)
    nrm = values[:, 3:6]
    length = np.sqrt(np.einsum("ij,ij->i", nrm, nrm))
    nrm *= np.divide(1.0, length, out=np.zeros_like(length), where=length > 0)[:, None]
    image = values[node_to_vertex].reshape(n, n, -1)
    return image, channels
