"""Mesh I/O through pymeshlab (the formats MeshLab reads that symsphere does not parse itself).

Reading runs pymeshlab in an isolated child process (:func:`toolkit.native.run_isolated`): a
malformed file can crash a native reader (a segmentation fault would kill symsphere) or make
it loop, so a crash or a run past the time limit becomes a one-line :class:`MeshIOError`.
The limit grows with the file size; ``SYMSPHERE_READ_TIME_LIMIT`` (seconds) overrides it.
When our own pass over the file (OBJ, OFF) has counted its vertices and triangles, the
reader must return exactly those counts: a reader that drops a record is an error, never
a silently smaller mesh. The file's vertex order is kept: OBJ texture seams are not split
(MeshLab keeps texture coordinates per wedge) and STL soups are read with
``unify_vertices=False``, so nothing is merged unless a repair is asked for.
"""

from __future__ import annotations

import importlib.util
import os
from typing import TYPE_CHECKING, Any

import numpy as np

from toolkit.budget import memory_budget
from toolkit.errors import MeshIOError, MissingDependencyError, ParamError, raise_interrupt
from toolkit.mesh import Mesh
from toolkit.native import native_path

if TYPE_CHECKING:
    from toolkit.io.text import Scan

__all__ = ["read_meshlab", "write_meshlab", "vertex_colors", "read_time_limit", "READ_EXTENSIONS", "WRITE_EXTENSIONS"]

READ_EXTENSIONS = (
    ".obj",
    ".off",
    ".stl",
    ".3ds",
    ".dae",
    ".ctm",
    ".gltf",
    ".glb",
    ".wrl",
    ".x3d",
    ".x3dv",
    ".vmi",
    ".ptx",
    ".tri",
    ".apts",
    ".asc",
    ".bre",
    ".fbx",
    ".pdb",
    ".qobj",
)
WRITE_EXTENSIONS = (".obj", ".off", ".stl", ".3ds", ".dae", ".ctm", ".wrl", ".x3d", ".vmi", ".gltf", ".glb", ".dxf")

TIME_LIMIT_ENV = "SYMSPHERE_READ_TIME_LIMIT"
# The native reader gets this many seconds, plus some per megabyte of file.
_BASE_SECONDS = 30.0
_SECONDS_PER_MB = 2.0
# A longer SYMSPHERE_READ_TIME_LIMIT is taken as this (a week: no limit in practice, and within
# what the child's alarm and the parent's wait accept).
MAX_TIME_LIMIT = 7 * 24 * 3600.0


def _pymeshlab() -> Any:
    try:
        import pymeshlab
    except Exception as exc:
        raise_interrupt(exc)
        raise MissingDependencyError(f"pymeshlab is not usable ({exc}); pip install pymeshlab") from None
    return pymeshlab


def vertex_colors(m: Any) -> np.ndarray | None:
    """A pymeshlab mesh's vertex colours, or None when they are only MeshLab's uniform default."""
    if not m.has_vertex_color() or m.vertex_number() == 0:
        return None
    colors = np.asarray(m.vertex_color_matrix(), np.float64)
    if np.allclose(colors, colors[:1]) and np.allclose(colors[0], [0.75, 0.75, 0.75, 1.0], atol=0.01):
        return None
    return colors


def read_time_limit(size_bytes: int) -> float:
    """Seconds the native reader may take on a file of ``size_bytes``: ``SYMSPHERE_READ_TIME_LIMIT`` (at most
    ``MAX_TIME_LIMIT``) or a base plus a per-megabyte allowance, generous for a good file on a busy machine."""
    text = os.environ.get(TIME_LIMIT_ENV, "").strip()
    if text:
        try:
            value = float(text)
            if not value > 0 or value == float("inf"):
                raise ValueError
        except ValueError:
            raise ParamError(f"{TIME_LIMIT_ENV} = '{text}': must be a positive number of seconds") from None
        return min(value, MAX_TIME_LIMIT)
    return min(_BASE_SECONDS + _SECONDS_PER_MB * size_bytes / 1e6, MAX_TIME_LIMIT)


def _load(path: str) -> dict[str, Any]:
    """Run in the child: load ``path`` with pymeshlab and return its arrays (and real vertex colours)."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    kwargs = {"unify_vertices": False} if path.lower().endswith(".stl") else {}
    ms.load_new_mesh(path, **kwargs)
    m = ms.current_mesh()
    result: dict[str, Any] = {
        "vertices": np.asarray(m.vertex_matrix(), np.float64),
        "faces": np.asarray(m.face_matrix(), np.int64),
    }
    colors = vertex_colors(m)
    if colors is not None:
        result["color"] = colors
    return result


def read_meshlab(path: str, expect: Scan | None = None) -> Mesh:
    """Read ``path`` with pymeshlab in an isolated child process.

    ``expect`` is our own :class:`~toolkit.io.text.Scan` of the file, when there is one: the
    reader's vertex and triangle counts must match it. Crashes, time-outs, reader errors and
    mismatches raise :class:`MeshIOError`.
    """
    from toolkit.native import ChildError, native_path, run_isolated

    if importlib.util.find_spec("pymeshlab") is None:
        raise MissingDependencyError(f"{path}: reading this format needs pymeshlab: pip install pymeshlab")
    limit = read_time_limit(os.path.getsize(path))
    try:
        with native_path(path) as name:  # a file name that is not UTF-8 reaches MeshLab through a link
            result = run_isolated("toolkit.io.meshlab:_load", name, time_limit=limit, memory_limit=memory_budget()[0])
    except ChildError as exc:
        if exc.kind == "timeout":
            raise MeshIOError(
                f"{path}: cannot read: the MeshLab reader {exc} (the limit grows with the file "
                f"size; {TIME_LIMIT_ENV}=SECONDS changes it)"
            ) from None
        if exc.kind == "crashed":
            raise MeshIOError(
                f"{path}: cannot read: the MeshLab reader {exc}; the file is malformed or uses features MeshLab cannot read"
            ) from None
        raise MeshIOError(f"{path}: cannot read: {_one_line(str(exc))}") from None
    vertices, faces = result["vertices"], result["faces"]
    if expect is not None:
        if len(vertices) != len(expect.vertices):
            raise MeshIOError(
                f"{path}: the MeshLab reader returned {len(vertices)} vertices, the file has "
                f"{len(expect.vertices)}; refusing to change the vertex count (vertex order is kept)"
            )
        if len(faces) != expect.n_triangles:
            raise MeshIOError(
                f"{path}: the MeshLab reader returned {len(faces)} triangles, the file's faces make "
                f"{expect.n_triangles}; it dropped some (MeshLab skips faces it finds invalid: a repeated vertex, "
                "a bad texture index, ...)"
            )
    bad = (faces < 0) | (faces >= len(vertices))
    if bad.any():
        raise MeshIOError(
            f"{path}: the MeshLab reader returned {int(bad.any(axis=1).sum())} of {len(faces)} "
            f"triangles with vertex indices outside 0..{len(vertices) - 1}; the file is malformed"
        )
    vertex_attrs = {"color": result["color"]} if "color" in result else {}
    return Mesh(vertices, faces, vertex_attrs=vertex_attrs)


def _one_line(message: str) -> str:
    """pymeshlab's multi-line load errors as one line: its "Error details" when present."""
    lines = [ln.strip() for ln in message.replace("PyMeshLabException: ", "").splitlines() if ln.strip()]
    details = [ln.split(":", 1)[1].strip() for ln in lines if ln.startswith("Error details:")]
    return details[0] if details and details[0] else "; ".join(lines)


def write_meshlab(mesh: Mesh, path: str) -> None:
    """Write through pymeshlab (in-process: our own arrays are always valid input)."""
    pymeshlab = _pymeshlab()
    kwargs: dict[str, Any] = {}
    if "color" in mesh.vertex_attrs:
        c = np.asarray(mesh.vertex_attrs["color"], np.float64)
        if c.shape[1] == 3:
            c = np.hstack([c, np.ones((len(c), 1))])
        kwargs["v_color_matrix"] = c
    obj = path.lower().endswith(".obj")
    uv = obj and "wedge_uv" in mesh.face_attrs
    if uv:  # per-corner UVs (a UV atlas), as OBJ vt records
        kwargs["w_tex_coords_matrix"] = np.asarray(mesh.face_attrs["wedge_uv"], np.float64).reshape(-1, 2)
    m = pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces.astype(np.int32), **kwargs)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(m)
    try:
        with native_path(path) as name:  # a file name that is not UTF-8 reaches MeshLab through a link
            if uv:
                ms.save_current_mesh(name, save_vertex_color="color" in mesh.vertex_attrs, save_wedge_texcoord=True)
            elif path.lower().endswith((".obj", ".off", ".ply")):
                ms.save_current_mesh(name, save_vertex_color="color" in mesh.vertex_attrs)
            else:
                ms.save_current_mesh(name)
    except Exception as exc:
        raise MeshIOError(f"{path}: cannot write: {exc}") from None
    finally:
        if obj and os.path.lexists(path + ".mtl"):
            os.unlink(path + ".mtl")  # MeshLab's default material, named after the temporary file
    if uv:
        _drop_material(path)


def _drop_material(path: str) -> None:
    """Remove the reference to the material file MeshLab writes with texture coordinates (we do not keep it)."""
    with open(path, "rb") as fh:
        text = fh.read()
    name = os.path.basename(path).encode()
    text = text.replace(b"mtllib ./" + name + b".mtl\n", b"", 1).replace(b"usemtl material_0\n", b"", 1)
    with open(path, "wb") as fh:
        fh.write(text)
