"""Read an octahedral geometry image (EXR) and rebuild its mesh.

The inverse of ``geometry_image``'s EXR export: channels are put back in their written order
(EXR sorts them by name), the mesh is rebuilt by splitting every cell along the diagonal the
header's ``diagonal`` names (``shorter``: the shorter 3D diagonal; absent: ``fixed``, parallel to
its quadrant's octahedron edge) and welding the glued border nodes (``(n - 1)² + 2`` vertices,
closed genus 0, outward; :mod:`geometryimage.reconstruct`). The vertices get ``sphere`` (their
node's sphere point under the map named in the header, ``equal_area`` when absent), ``normal``
from the ``N`` channels and one attribute per other channel group (``color``). The image and the
header metadata are kept in ``meta["geometry_image"]``.
"""

from __future__ import annotations

import numpy as np

from geometryimage.exr import read_exr
from geometryimage.octahedral import MAPS, is_valid_size
from geometryimage.precision import decode_positions
from geometryimage.reconstruct import DIAGONALS, mesh_from_image
from toolkit.errors import MeshIOError
from toolkit.params import Path
from toolkit.registry import FilterSpec

__all__ = ["geometry_image_read", "FILTER"]

# A rebuilt face whose area is below this share of the squared diagonal counts as degenerate.
DEGENERATE_AREA = 1e-12


def geometry_image_read(path: str):
    """Read a geometry image EXR and rebuild its mesh.

    Parameters
    ----------
    path : str
        EXR file written by ``geometry_image`` (or any square ``2^k + 1`` EXR with ``P.X P.Y P.Z``).

    Returns
    -------
    Mesh
        ``(n - 1)² + 2`` vertices, ``2 (n - 1)²`` faces; attributes ``sphere``, ``normal``, ...;
        ``meta["geometry_image"]`` = ``{"array", "channels", **header}``.

    Raises
    ------
    MeshIOError
        Unreadable file, not square ``2^k + 1``, no ``P`` channels, unknown octahedral map, a size
        past the memory budget (checked on the header, before the pixels are read), or positions
        whose rebuilt mesh is all degenerate (one point, or a line).
    """
    array, channels, header = read_exr(path)
    h, w = array.shape[:2]
    if h != w or not is_valid_size(h):
        raise MeshIOError(f"{path}: image is {w}×{h}; a geometry image is square with size 2^k + 1")
    if not {"P.X", "P.Y", "P.Z"} <= set(channels):
        raise MeshIOError(f"{path}: no P.X P.Y P.Z channels (channels: {', '.join(channels)})")
    if header.get("layout", "octahedral") != "octahedral":
        raise MeshIOError(f"{path}: layout = {header['layout']!r}: only 'octahedral' is supported")
    mapping = header.get("octahedral_map", "equal_area")
    if mapping not in MAPS:
        raise MeshIOError(f"{path}: octahedral_map = {mapping!r}: must be one of {', '.join(MAPS)}")
    diagonal = header.get("diagonal", "fixed")
    if diagonal not in DIAGONALS:
        raise MeshIOError(f"{path}: diagonal = {diagonal!r}: must be one of {', '.join(DIAGONALS)}")
    if not np.isfinite(array).all():
        raise MeshIOError(f"{path}: {int((~np.isfinite(array)).sum())} non-finite pixel values")
    p_idx = [channels.index(c) for c in ("P.X", "P.Y", "P.Z")]
    stored = None
    if "position_scale" in header:  # half images store positions relative to the bbox
        stored = array[:, :, p_idx].astype(np.float16)
        array[:, :, p_idx] = decode_positions(stored, _vector(path, header, "position_offset"), float(header["position_scale"]))
    positions = array[:, :, p_idx]
    if not (positions.max(axis=(0, 1)) > positions.min(axis=(0, 1))).any():
        raise MeshIOError(
            f"{path}: all {h * w} pixels hold the same position: the rebuilt mesh would be a point (not a geometry image)"
        )
    meta = {"source": str(path), "geometry_image": {"array": array, "channels": channels, **header}}
    if stored is not None:
        meta["geometry_image"]["stored_positions"] = stored
    mesh = mesh_from_image(array, channels, mapping=mapping, meta=meta, diagonal=diagonal)
    flat = mesh.face_areas <= DEGENERATE_AREA * mesh.bbox_diagonal**2
    if flat.all():
        raise MeshIOError(
            f"{path}: all {len(flat)} rebuilt faces have zero area (the positions lie on a line): not a geometry image"
        )
    return mesh


def _vector(path: str, header: dict, key: str) -> np.ndarray:
    """The header's position offset, checked with its scale: three finite numbers and one positive."""
    try:
        value = np.asarray(header.get(key), dtype=np.float64).reshape(-1)
        scale = float(header["position_scale"])
    except (TypeError, ValueError):
        value, scale = np.zeros(0), float("nan")
    if value.shape != (3,) or not np.isfinite(value).all() or not (np.isfinite(scale) and scale > 0):
        raise MeshIOError(
            f"{path}: header {key} = {header.get(key)!r}, position_scale = "
            f"{header.get('position_scale')!r}: must be three finite numbers and a positive one"
        )
    return value


FILTER = FilterSpec(
    id="geometry_image_read",
    version=1,
    category="io",
    summary="Read an octahedral geometry image (EXR) and rebuild its closed genus-0 mesh.",
    inputs=(),
    params=(
        Path("path", default="mesh.exr", must_exist=True, doc="EXR file written by geometry_image; relative to the graph file."),
    ),
    produces=("sphere", "geometry_image"),
    report=("size", "n_vertices", "n_faces", "channels", "octahedral_map", "error"),
    references=("E. Praun, H. Hoppe, Spherical parametrization and remeshing, ACM SIGGRAPH 2003, doi:10.1145/1201775.882276",),
    carries_attributes=False,
    description="Channels are reordered by the symsphere:channels header (EXR stores them sorted by name).",
    example='[[node]]\nid = "gim"\ntype = "geometry_image_read"\nparams = { path = "out/bunny.exr" }',
)


@FILTER.apply
def _apply(p, progress):
    mesh = geometry_image_read(p.path)
    info = mesh.meta["geometry_image"]
    return mesh, {
        "size": int(info["array"].shape[0]),
        "n_vertices": mesh.n_vertices,
        "n_faces": mesh.n_faces,
        "channels": list(info["channels"]),
        "octahedral_map": info.get("octahedral_map", "equal_area"),
        "error": info.get("error"),
    }
