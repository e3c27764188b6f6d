"""Sample a spherically parameterized mesh into an octahedral geometry image.

An ``n × n`` image (``n = 2^k + 1``) has node-centred samples: node ``(i, j)`` sits at
``(u, v) = (-1 + 2 j / (n - 1), 1 - 2 i / (n - 1))`` of the square, whose sphere point is given by
the octahedral map (:mod:`geometryimage.octahedral`). The sphere point is located in the mesh's
parameterization (:func:`remesh.locate.locate`: the chord triangle hit by the ray from the
origin) and every channel is interpolated with its barycentric coordinates.

The border fold symmetry is exact by construction: only the canonical nodes
(:func:`geometryimage.octahedral.fold_index`) are sampled, and the glued nodes copy their values.

Channel names: position → ``P.X P.Y P.Z``, normal → ``N.X N.Y N.Z``, any other attribute ``name``
with c components → ``name`` (c = 1), ``name.R name.G name.B [name.A]`` for ``color``,
``name.X name.Y name.Z [name.W]`` (c <= 4) or ``name.0 name.1 ...`` otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from geometryimage.octahedral import MAPS, _require_size, grid_sphere
from toolkit.validate import as_faces, as_vertices

__all__ = ["sample", "channel_names", "split_channels", "canonical_channel_order", "PREFIX"]

# attribute name -> channel prefix (the rest use their own name)
PREFIX = {"position": "P", "normal": "N"}
_ATTR = {v: k for k, v in PREFIX.items()}
_XYZW = ("X", "Y", "Z", "W")
_RGBA = ("R", "G", "B", "A")


def channel_names(name: str, n_components: int) -> list[str]:
    """EXR channel names of a per-vertex attribute ``name`` with ``n_components`` components."""
    prefix = PREFIX.get(name, name)
    if n_components == 1:
        return [prefix]
    if n_components <= 4:
        suffixes = _RGBA if name in ("color", "colour") else _XYZW
        return [f"{prefix}.{s}" for s in suffixes[:n_components]]
    return [f"{prefix}.{k}" for k in range(n_components)]


def _split_name(channel: str) -> tuple[str, str]:
    prefix, _, suffix = channel.rpartition(".")
    return (prefix, suffix) if prefix else (channel, "")


def _suffix_key(suffix: str) -> tuple[int, int | str]:
    for order in (_XYZW, _RGBA):
        if suffix in order:
            return (0, order.index(suffix))
    if suffix.isdigit():
        return (1, int(suffix))
    return (2, suffix)


def canonical_channel_order(channels: Sequence[str]) -> list[str]:
    """Channels ordered ``P``, ``N``, then the other groups in order of appearance, components
    X Y Z W / R G B A / 0 1 2 ... within a group (undoes EXR's sorting by name)."""
    groups: dict[str, list[str]] = {}
    for ch in channels:
        groups.setdefault(_split_name(ch)[0], []).append(ch)
    first = [g for g in ("P", "N") if g in groups]
    rest = [g for g in groups if g not in ("P", "N")]
    out: list[str] = []
    for g in first + rest:
        out += sorted(groups[g], key=lambda c: _suffix_key(_split_name(c)[1]))
    return out


def split_channels(array: NDArray[np.floating], channels: Sequence[str]) -> dict[str, NDArray]:
    """Group image channels into attributes: ``{"position": (n, n, 3), "normal": ..., name: ...}``.

    Parameters
    ----------
    array : (n, n, C) float
    channels : sequence of C str

    Returns
    -------
    dict of str to (n, n, c) arrays
        Keyed by attribute name (``P`` → ``position``, ``N`` → ``normal``), components in
        :func:`canonical_channel_order`.
    """
    array = np.asarray(array)
    channels = list(channels)
    if array.ndim != 3 or array.shape[2] != len(channels):
        raise ValueError(f"`array` has shape {array.shape} but {len(channels)} channel names were given")
    if len(set(channels)) != len(channels):
        raise ValueError(f"duplicate channel names in {channels}")
    index = {c: k for k, c in enumerate(channels)}
    out: dict[str, NDArray] = {}
    for ch in canonical_channel_order(channels):
        prefix = _split_name(ch)[0]
        out.setdefault(_ATTR.get(prefix, prefix), []).append(index[ch])
    return {name: array[:, :, idx] for name, idx in out.items()}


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
    from toolkit.mesh import Mesh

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

    from geometryimage.reconstruct import grid_topology

    _, node_to_vertex, vertex_node = grid_topology(n)
    if warp is None:
        points = grid_sphere(n, mapping=mapping).reshape(n * n, 3)[vertex_node]
    else:
        points = warp.points(n)
    if locator is None:
        from remesh.locate import SphereLocator

        locator = SphereLocator(S, F)
    face_index, bary = locator.locate(points)
    from remesh.locate import transfer

    values = transfer(table, F, face_index, bary)
    nrm = values[:, 3:6]
    length = np.sqrt(np.einsum("ij,ij->i", nrm, nrm))
    nrm *= np.divide(1.0, length, out=np.zeros_like(length), where=length > 0)[:, None]
    image = values[node_to_vertex].reshape(n, n, -1)
    return image, channels
