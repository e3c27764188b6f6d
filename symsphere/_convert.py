"""The meshes people already hold, to and from :class:`toolkit.mesh.Mesh`, without reordering a vertex.

An input is a path, ``(V, F)`` arrays, a :class:`toolkit.mesh.Mesh`, a ``trimesh.Trimesh``, an
Open3D ``TriangleMesh`` (legacy or tensor), a pymeshlab ``Mesh`` / ``MeshSet`` or a
:class:`toolkit.api.MeshSet`. Each is recognised by its type's module and attributes (duck
typing), so none of those libraries is imported unless the input came from it. :func:`as_mesh`
copies the arrays once as they are; :func:`to_kind` gives an output back in the input's kind,
and as ``(V, F)`` arrays where that kind cannot hold it (a path names a file, not a result: its
outputs are :class:`~toolkit.mesh.Mesh` objects, which keep every attribute).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from toolkit.errors import MeshValidationError
from toolkit.mesh import Mesh

__all__ = ["Source", "as_mesh", "to_kind", "KINDS"]

#: Every kind an output can be given in (``kind=`` of :func:`symsphere.mesh_from_image`).
KINDS = ("mesh", "arrays", "trimesh", "open3d", "open3d.t", "pymeshlab", "pymeshlab.MeshSet")


@dataclass(frozen=True)
class Source:
    """Where an input came from: its ``kind`` (one of :data:`KINDS`), the name errors use, its path if any."""

    kind: str
    where: str
    path: str | None = None


def _module(obj: Any) -> str:
    return type(obj).__module__ or ""


def _arrays(vertices: Any, faces: Any, where: str) -> Mesh:
    """A :class:`Mesh` of the given arrays; a wrong shape or index is a one-line :class:`MeshValidationError`."""
    if np.iscomplexobj(vertices):  # casting would drop the imaginary part silently
        raise MeshValidationError(f"{where}: vertices must be real numbers, got a complex array")
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces)
    except (TypeError, ValueError) as exc:
        raise MeshValidationError(f"{where}: vertices and faces must be numeric arrays ({exc})") from None
    if f.size and not np.issubdtype(f.dtype, np.integer):
        if not (np.issubdtype(f.dtype, np.floating) and np.array_equal(f, np.round(f))):
            raise MeshValidationError(f"{where}: faces must be integer vertex indices, got dtype {f.dtype}")
    try:
        return Mesh(v, f.astype(np.int64, copy=False))
    except ValueError as exc:
        raise MeshValidationError(f"{where}: {exc}") from None


def as_mesh(mesh: Any, name: str = "mesh") -> tuple[Mesh, Source]:
    """The :class:`Mesh` of any supported input and its :class:`Source`; vertex ``i`` stays vertex ``i``.

    Parameters
    ----------
    mesh : path, (V, F) arrays, Mesh, trimesh.Trimesh, open3d TriangleMesh, pymeshlab Mesh or MeshSet
        ``V`` is (n_vertices, 3) float, ``F`` (n_faces, 3) int, counter-clockwise seen from outside.
    name : str
        How errors name an input that is not a file (a file is named by its base name, as the CLI does).

    Returns
    -------
    (Mesh, Source)

    Raises
    ------
    MeshIOError
        A path that cannot be read (the CLI's messages).
    MeshValidationError
        Arrays of the wrong shape, or indices out of range.
    TypeError
        An object that is none of the supported kinds.

    Examples
    --------
    >>> import numpy as np
    >>> m, src = as_mesh((np.eye(3), [[0, 1, 2]]))
    >>> m.n_faces, src.kind
    (1, 'arrays')
    """
    from toolkit.io import read_mesh

    if isinstance(mesh, (str, os.PathLike)):
        path = os.fspath(mesh)
        return read_mesh(path), Source("mesh", os.path.basename(path), path)
    if isinstance(mesh, Mesh):
        return mesh, Source("mesh", name)
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        return _arrays(mesh[0], mesh[1], name), Source("arrays", name)
    module = _module(mesh)
    if module.startswith("open3d"):
        if hasattr(mesh, "triangle") and hasattr(mesh, "vertex"):  # tensor API: open3d.t.geometry.TriangleMesh
            return (_arrays(mesh.vertex.positions.numpy(), mesh.triangle.indices.numpy(), name), Source("open3d.t", name))
        if hasattr(mesh, "triangles") and hasattr(mesh, "vertices"):
            return _arrays(np.asarray(mesh.vertices), np.asarray(mesh.triangles), name), Source("open3d", name)
    if module.startswith("pymeshlab"):
        if hasattr(mesh, "vertex_matrix"):
            return _arrays(mesh.vertex_matrix(), mesh.face_matrix(), name), Source("pymeshlab", name)
        if hasattr(mesh, "current_mesh"):
            if mesh.mesh_number() == 0:
                raise MeshValidationError(f"{name}: the pymeshlab MeshSet holds no mesh")
            current = mesh.current_mesh()
            return _arrays(current.vertex_matrix(), current.face_matrix(), name), Source("pymeshlab.MeshSet", name)
    if module.startswith("toolkit") and hasattr(mesh, "current_mesh"):  # toolkit.api.MeshSet
        return mesh.current_mesh(), Source("mesh", name)
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):  # trimesh.Trimesh and look-alikes
        where = name
        if module.startswith("trimesh"):
            file_name = (getattr(mesh, "metadata", None) or {}).get("file_name")
            where = f"{file_name} (trimesh)" if file_name and name == "mesh" else name
        return _arrays(mesh.vertices, mesh.faces, where), Source("trimesh" if module.startswith("trimesh") else "arrays", where)
    raise TypeError(
        f"{name}: a {type(mesh).__module__}.{type(mesh).__name__} is not a mesh symsphere reads; "
        "give a path, (V, F) arrays, a trimesh, Open3D or pymeshlab mesh"
    )


def to_kind(out: Mesh, kind: str, attributes: tuple[str, ...] = ("sphere",)) -> Any:
    """``out`` in ``kind``; vertex attributes named in ``attributes`` come along where the kind holds them.

    Parameters
    ----------
    out : Mesh
        The result to return.
    kind : str
        One of :data:`KINDS`.
    attributes : tuple of str
        Per-vertex (n_vertices, 3) attributes to carry: trimesh ``vertex_attributes``, Open3D
        tensor ``vertex[...]``, pymeshlab custom point attributes. ``"mesh"`` keeps all of them.

    Returns
    -------
    Mesh, (V, F) tuple of (n, 3) float64 and (m, 3) int64 arrays, trimesh.Trimesh,
    open3d TriangleMesh, pymeshlab Mesh or MeshSet

    Examples
    --------
    >>> from toolkit.shapes import icosphere
    >>> V, F = to_kind(icosphere(1), "arrays")
    >>> V.shape, F.shape
    ((42, 3), (80, 3))
    """
    v = np.array(out.vertices, dtype=np.float64)
    f = np.array(out.faces, dtype=np.int64)
    carried = {
        k: np.array(out.vertex_attrs[k], np.float64)
        for k in attributes
        if k in out.vertex_attrs and np.ndim(out.vertex_attrs[k]) == 2
    }
    if kind == "mesh":
        return out
    if kind == "arrays":
        return v, f
    if kind == "trimesh":
        import trimesh

        return trimesh.Trimesh(vertices=v, faces=f, vertex_attributes=carried, process=False, validate=False)
    if kind in ("open3d", "open3d.t"):
        from toolkit.open3d_support import o3d

        o = o3d()
        if kind == "open3d":
            return o.geometry.TriangleMesh(o.utility.Vector3dVector(v), o.utility.Vector3iVector(f.astype(np.int32)))
        t = o.t.geometry.TriangleMesh(o.core.Tensor(v), o.core.Tensor(f))
        for name, value in carried.items():
            t.vertex[name] = o.core.Tensor(value)
        return t
    if kind in ("pymeshlab", "pymeshlab.MeshSet"):
        import pymeshlab

        m = pymeshlab.Mesh(vertex_matrix=v, face_matrix=f.astype(np.int32))
        for name, value in carried.items():
            m.add_vertex_custom_point_attribute(value, name)
        if kind == "pymeshlab":
            return m
        ms = pymeshlab.MeshSet()
        ms.add_mesh(m, "symsphere")
        return ms
    raise ValueError(f"kind = {kind!r}: must be one of {', '.join(KINDS)}")
