"""Write a mesh file atomically (PLY with all attributes, or any format MeshLab writes)."""

from __future__ import annotations

from toolkit.io import writable_extensions, write_mesh
from toolkit.params import Bool, Path
from toolkit.registry import FilterSpec

__all__ = ["FILTER"]

FILTER = FilterSpec(
    id="write",
    version=1,
    category="io",
    summary="Write the mesh to a file (temp file, then rename); provenance JSON is written beside it.",
    params=(
        Path(
            "path",
            default="out.ply",
            extensions=writable_extensions(),
            doc="File to write; relative to the graph file. The extension picks the format.",
        ),
        Bool("force", default=False, doc="Replace an existing file."),
        Bool("binary", default=True, doc="Binary PLY (ASCII when false); ignored by other formats."),
    ),
    sink=True,
    writes=("path",),
    report=("path",),
    description="The mesh passes through unchanged, so writers can sit in the middle of a chain.",
    example='[[node]]\nid = "save"\ntype = "write"\ninputs = ["sphere"]\nparams = { path = "out/spot_sphere.ply" }',
)


@FILTER.apply
def _apply(mesh, p, progress):
    path = write_mesh(mesh, p.path, force=p.force, binary=p.binary)
    return mesh, {"path": path}
