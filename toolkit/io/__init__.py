"""Reading and writing meshes by file extension.

* ``.ply``: :mod:`toolkit.io.ply` (keeps every per-vertex / per-face attribute).
* ``.stl``: :mod:`toolkit.io.stl` (binary and ASCII, a triangle soup).
* ``.obj`` / ``.off``: our own pass (:mod:`toolkit.io.obj`, :mod:`toolkit.io.off`) checks every
  record; a file of plain positions and triangles is read by it, anything more (polygons,
  colours) by MeshLab, whose result must then match the pass's counts.
* everything else MeshLab reads: :mod:`toolkit.io.meshlab`, in an isolated, time-limited process.

Bad input is a one-line :class:`~toolkit.errors.MeshIOError` naming the problem and the count;
vertex order is the file's, and nothing is merged, dropped or reordered. Writes are atomic
(temporary file, then rename) and never replace an existing file unless ``force=True``;
inputs are never modified.
"""

from __future__ import annotations

import os
import stat

import numpy as np

from toolkit.errors import MeshIOError
from toolkit.io.atomic import atomic_path
from toolkit.io.meshlab import READ_EXTENSIONS, WRITE_EXTENSIONS, read_meshlab, write_meshlab
from toolkit.io.ply import read_ply, write_ply
from toolkit.io.text import nonfinite_rows
from toolkit.mesh import Mesh

__all__ = ["read_mesh", "write_mesh", "readable_extensions", "writable_extensions", "UV_EXTENSIONS", "regular_file"]

#: Formats that keep per-corner UVs (the face attribute ``wedge_uv`` of a UV atlas).
UV_EXTENSIONS = (".ply", ".obj")


def readable_extensions() -> tuple[str, ...]:
    return (".ply",) + READ_EXTENSIONS


def writable_extensions() -> tuple[str, ...]:
    return (".ply",) + WRITE_EXTENSIONS


def read_mesh(path: str | os.PathLike) -> Mesh:
    """Read a triangle mesh; vertex order is the file's; polygons are triangulated (PLY: as fans)."""
    from toolkit.validate import check_scale

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    _check_file(path, ext)
    if ext in (".ply", ".stl", ".obj", ".off"):
        raw = _read_bytes(path)
        if ext == ".ply":
            mesh = read_ply(path, raw)
        elif ext == ".stl":
            from toolkit.io.stl import read_stl

            mesh = read_stl(raw, path)
        else:
            mesh = _read_scanned(path, raw, ext)
    else:
        _read_bytes(path, 1)  # a permission problem is ours to report, not the native reader's
        mesh = read_meshlab(path)
    _check_finite(mesh.vertices, path)
    check_scale(mesh.vertices, path)
    return mesh.with_attrs(meta={"source": os.path.abspath(path)})


def regular_file(path: str) -> str:
    """``path`` when it names a regular file; a pipe, socket or device raises :class:`MeshIOError`, unopened
    (opening a pipe blocks until something writes into it). Every input file passes here first."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise MeshIOError(f"{path}: file not found") from None
    except OSError as exc:
        raise MeshIOError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(mode):
        raise MeshIOError(f"{path}: is a folder, not a file")
    if not stat.S_ISREG(mode):
        raise MeshIOError(f"{path}: not a regular file (a pipe, socket or device); only files are read")
    return path


def _check_file(path: str, ext: str) -> None:
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise MeshIOError(f"{path}: file not found") from None
    except OSError as exc:
        raise MeshIOError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise MeshIOError(f"{path}: is a folder, not a mesh file")
    if ext not in readable_extensions():
        raise MeshIOError(f"{path}: unknown mesh format '{ext}'; readable: {', '.join(readable_extensions())}")
    if not stat.S_ISREG(st.st_mode):
        raise MeshIOError(f"{path}: not a regular file (a pipe, socket or device); only files are read")
    if st.st_size == 0:
        raise MeshIOError(f"{path}: file is empty")


def _read_bytes(path: str, size: int = -1) -> bytes:
    try:
        with open(path, "rb") as fh:
            return fh.read(size)
    except OSError as exc:
        raise MeshIOError(f"{path}: cannot read: {(exc.strerror or str(exc)).lower()}") from None


def _read_scanned(path: str, raw: bytes, ext: str) -> Mesh:
    """OBJ / OFF: our own pass checks every record; it is the reader unless the file needs MeshLab."""
    from toolkit.io.obj import scan_obj
    from toolkit.io.off import scan_off

    scan = scan_obj(raw, path) if ext == ".obj" else scan_off(raw, path)
    if scan is not None and scan.simple:
        return Mesh(scan.vertices, scan.faces)
    return read_meshlab(path, expect=scan)


def _check_finite(vertices: np.ndarray, path: str) -> None:
    found = nonfinite_rows(vertices)
    if found:
        (bad, value), i = found, int(found[0][0])
        raise MeshIOError(
            f"{path}: vertex {i} coordinate = {value}: coordinates must be finite; {len(bad)} of "
            f"{len(vertices)} vertices {'is' if len(bad) == 1 else 'are'} non-finite"
        )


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
