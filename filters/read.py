"""Read a mesh file (PLY keeps all attributes; other formats go through pymeshlab)."""

from __future__ import annotations

from toolkit.io import read_mesh
from toolkit.params import Path
from toolkit.registry import FilterSpec

__all__ = ["read", "FILTER"]


def read(path: str):
    """Read ``path`` (see :func:`toolkit.io.read_mesh`); vertex order is the file's."""
    return read_mesh(path)


FILTER = FilterSpec(
    id="read",
    version=1,
    category="io",
    summary="Read a mesh file (OBJ, OFF, PLY, STL and the other formats MeshLab reads).",
    inputs=(),
    params=(Path("path", default="mesh.ply", must_exist=True, doc="File to read; relative to the graph file."),),
    report=("n_vertices", "n_faces"),
    description="PLY files keep every per-vertex and per-face property as a named attribute; "
    "nothing is merged or reordered (STL soups stay soups: use mesh_repair).",
    example='[[node]]\nid = "scan"\ntype = "read"\nparams = { path = "spot.obj" }',
)


@FILTER.apply
def _apply(p, progress):
    mesh = read(p.path)
    return mesh, {"n_vertices": mesh.n_vertices, "n_faces": mesh.n_faces}
