"""Write the geometry image carried by a ``geometry_image`` output as an EXR file.

``geometry_image`` keeps its image in ``meta["geometry_image"]`` (array, channel names and the
header: layout, octahedral map, bbox, source fingerprint, params, measured error). This writer
stores exactly that record, with the pixel type and compression the image was made with, so an
image can be computed once, inspected or compared, and written only when it is the one wanted.
"""

from __future__ import annotations

from geometryimage.exr import write_geometry_image
from toolkit.params import Bool, Path
from toolkit.registry import FilterSpec

__all__ = ["FILTER"]

FILTER = FilterSpec(
    id="geometry_image_write",
    version=1,
    category="io",
    summary="Write the geometry image of a geometry_image output to an EXR file (temp file, then rename).",
    params=(
        Path("path", default="out.exr", extensions=(".exr",), doc="EXR file to write; relative to the graph file."),
        Bool("force", default=False, doc="Replace an existing file."),
    ),
    requires=("geometry_image",),
    sink=True,
    writes=("path",),
    report=("path", "size"),
    references=("E. Praun, H. Hoppe, Spherical parametrization and remeshing, ACM SIGGRAPH 2003, doi:10.1145/1201775.882276",),
    description=__doc__,
    example='[[node]]\nid = "exr"\ntype = "geometry_image_write"\ninputs = ["gim"]\nparams = { path = "out/bunny.exr" }',
)


@FILTER.apply
def _apply(mesh, p, progress):
    record = mesh.meta["geometry_image"]
    path = write_geometry_image(p.path, record, force=p.force)
    out = mesh.with_attrs(meta={"geometry_image": {**record, "path": path}})
    return out, {"path": path, "size": int(record["array"].shape[0])}
