"""Mesh I/O through pymeshlab (OBJ, OFF, STL and the other formats MeshLab reads).

Reading runs pymeshlab in a forked child process: some malformed files crash its native
readers (a segmentation fault kills the whole process), so a crash becomes a
:class:`MeshIOError` here instead of killing symsphere. The file's vertex order is kept:
OBJ texture seams are not split (MeshLab keeps texture coordinates per wedge) and STL
soups are read with ``unify_vertices=False``, three vertices per triangle, so nothing
is merged unless a repair is asked for.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
from typing import Any

import numpy as np

from toolkit.errors import MeshIOError, MissingDependencyError
from toolkit.mesh import Mesh

__all__ = ["read_meshlab", "write_meshlab", "vertex_colors", "READ_EXTENSIONS", "WRITE_EXTENSIONS"]

READ_EXTENSIONS = (".obj", ".off", ".stl", ".3ds", ".dae", ".ctm", ".gltf", ".glb", ".wrl", ".x3d", ".x3dv",
                   ".vmi", ".ptx", ".tri", ".apts", ".asc", ".bre", ".fbx", ".pdb", ".qobj")
WRITE_EXTENSIONS = (".obj", ".off", ".stl", ".3ds", ".dae", ".ctm", ".wrl", ".x3d", ".vmi", ".gltf", ".glb", ".dxf")


def _pymeshlab() -> Any:
    try:
        import pymeshlab
    except Exception as exc:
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


def _load_in_child(path: str, conn: Any) -> None:
    import faulthandler

    faulthandler.disable()  # a crash here is expected and reported by the parent
    try:
        pymeshlab = _pymeshlab()
        ms = pymeshlab.MeshSet()
        kwargs = {"unify_vertices": False} if path.lower().endswith(".stl") else {}
        ms.load_new_mesh(path, **kwargs)
        m = ms.current_mesh()
        result: dict[str, Any] = {
            "vertices": np.asarray(m.vertex_matrix(), np.float64),
            "faces": np.asarray(m.face_matrix(), np.int64),
            "n_meshes": ms.mesh_number(),
        }
        colors = vertex_colors(m)
        if colors is not None:
            result["color"] = colors
        conn.send_bytes(pickle.dumps(("ok", result), protocol=pickle.HIGHEST_PROTOCOL))
    except BaseException as exc:  # report any failure to the parent, never hang it
        conn.send_bytes(pickle.dumps(("error", f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


def read_meshlab(path: str) -> Mesh:
    """Read ``path`` with pymeshlab in a child process; crashes become MeshIOError."""
    _pymeshlab()  # import once in the parent, so the forked child starts warm
    ctx = mp.get_context("fork") if hasattr(os, "fork") else mp.get_context()
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_load_in_child, args=(path, child), daemon=True)
    proc.start()
    child.close()
    payload = None
    try:
        payload = parent.recv_bytes()
    except EOFError:
        payload = None
    proc.join()
    if payload is None:
        code = proc.exitcode
        how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
        detail = _diagnose(path) or "the file is malformed or uses features MeshLab cannot read"
        raise MeshIOError(f"{path}: {detail} (the MeshLab reader crashed on it: {how})")
    status, result = pickle.loads(payload)
    if status != "ok":
        msg = str(result).replace("PyMeshLabException: ", "")
        raise MeshIOError(f"{path}: cannot read: {msg}")
    vertex_attrs = {"color": result["color"]} if "color" in result else {}
    return Mesh(result["vertices"], result["faces"], vertex_attrs=vertex_attrs)


def _diagnose(path: str) -> str | None:
    """Name what is wrong with a file that crashed the native reader (OFF only, for now)."""
    if not path.lower().endswith(".off"):
        return None
    try:
        with open(path, encoding="ascii", errors="replace") as fh:
            lines = [ln.split("#")[0].split() for ln in fh]
        lines = [ln for ln in lines if ln]
        header = lines[0]
        if header[0].upper().endswith("OFF"):
            header = header[1:] or lines[1]
            start = 1 if lines[0][1:] else 2
        else:
            start = 1
        n_v, n_f = int(header[0]), int(header[1])
        face_lines = lines[start + n_v:start + n_v + n_f]
        def ok(ln: list[str]) -> bool:  # "n i1 .. in [colour]" with indices in range
            n = int(ln[0])
            return n >= 3 and len(ln) >= n + 1 and all(0 <= int(x) < n_v for x in ln[1:n + 1])

        bad = [i for i, ln in enumerate(face_lines) if not ok(ln)]
        if len(face_lines) < n_f:
            return f"malformed OFF: header declares {n_f} faces, file has {len(face_lines)} face lines"
        if bad:
            return (f"malformed OFF: {len(bad)} of {n_f} face records are not 'n i1 .. in' with indices in "
                    f"[0, {n_v}) (first: face {bad[0]})")
    except (ValueError, IndexError):
        return "malformed OFF header or records"
    return None


def write_meshlab(mesh: Mesh, path: str) -> None:
    """Write through pymeshlab (in-process: our own arrays are always valid input)."""
    pymeshlab = _pymeshlab()
    kwargs: dict[str, Any] = {}
    if "color" in mesh.vertex_attrs:
        c = np.asarray(mesh.vertex_attrs["color"], np.float64)
        if c.shape[1] == 3:
            c = np.hstack([c, np.ones((len(c), 1))])
        kwargs["v_color_matrix"] = c
    m = pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces.astype(np.int32), **kwargs)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(m)
    try:
        ms.save_current_mesh(path, save_vertex_color="color" in mesh.vertex_attrs) \
            if path.lower().endswith((".obj", ".off", ".ply")) else ms.save_current_mesh(path)
    except Exception as exc:
        raise MeshIOError(f"{path}: cannot write: {exc}") from None
