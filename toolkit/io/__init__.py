"""Reading and writing meshes by file extension.

* ``.ply``: :mod:`toolkit.io.ply` (keeps every per-vertex / per-face attribute).
* everything MeshLab reads (OBJ, OFF, STL, ...): :mod:`toolkit.io.meshlab`.

Writes are atomic (temporary file, then rename) and never replace an existing file
unless ``force=True``; inputs are never modified.
"""

from __future__ import annotations

import os

from toolkit.errors import MeshIOError
from toolkit.io.atomic import atomic_path
from toolkit.io.meshlab import READ_EXTENSIONS, WRITE_EXTENSIONS, read_meshlab, write_meshlab
from toolkit.io.ply import read_ply, write_ply
from toolkit.mesh import Mesh

__all__ = ["read_mesh", "write_mesh", "readable_extensions", "writable_extensions"]


def readable_extensions() -> tuple[str, ...]:
    return (".ply",) + READ_EXTENSIONS


def writable_extensions() -> tuple[str, ...]:
    return (".ply",) + WRITE_EXTENSIONS


def read_mesh(path: str | os.PathLike) -> Mesh:
    """Read a triangle mesh; polygons are fan-triangulated; vertex order is the file's."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise MeshIOError(f"{path}: file not found")
    if os.path.isdir(path):
        raise MeshIOError(f"{path}: is a folder, not a mesh file")
    ext = os.path.splitext(path)[1].lower()
    if ext not in readable_extensions():
        raise MeshIOError(f"{path}: unknown mesh format '{ext}'; readable: {', '.join(readable_extensions())}")
    if os.path.getsize(path) == 0:
        raise MeshIOError(f"{path}: file is empty")
    mesh = read_ply(path) if ext == ".ply" else read_meshlab(path)
    return mesh.with_attrs(meta={"source": os.path.abspath(path)})


def write_mesh(mesh: Mesh, path: str | os.PathLike, *, force: bool = False, binary: bool = True) -> str:
    """Write ``mesh`` atomically; return the absolute path written."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in writable_extensions():
        raise MeshIOError(f"{path}: cannot write format '{ext}'; writable: {', '.join(writable_extensions())}")
    src = mesh.meta.get("source")
    if src and os.path.exists(path) and os.path.samefile(src, path):
        raise MeshIOError(f"{path}: refusing to overwrite the input file")
    with atomic_path(path, force) as tmp:
        if ext == ".ply":
            write_ply(mesh, tmp, binary=binary)
        else:
            write_meshlab(mesh, tmp)
    return os.path.abspath(path)
