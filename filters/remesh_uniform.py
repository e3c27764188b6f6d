"""Uniform icosahedral remesh of a spherically parameterized mesh (method.md §7).

The icosahedron subdivided ``level`` times (``20·4^level`` faces, ``10·4^level + 2``
vertices, :func:`remesh.icosahedral.uniform_sphere`) is mapped onto the surface: every
icosphere vertex ``s`` is located in the input's parameterization (the ray from the
origin through ``s`` hits one chord triangle of ``sphere``,
:class:`remesh.locate.SphereLocator`) and its position is the barycentric interpolation
of that triangle's corners. Vertex attributes ``normal`` (renormalised) and ``color``
(clipped to [0, 1]) present on the input are interpolated the same way; the output
carries the icosphere positions as its own ``sphere`` attribute (a valid
parameterization of the remesh). No other input attribute survives.

With ``uv_atlas`` the remesh also gets an xatlas UV atlas as the face attribute
``wedge_uv`` (n_faces, 3, 2): the UV of each face corner (xatlas splits vertices along
chart seams; storing per-corner UVs keeps the remesh's vertices unsplit). The report
holds ``uv_atlas = {atlas_vertices, charts}``.

The report validates the output with :func:`toolkit.validate.topology` (closed, genus 0,
outward) and Open3D's checks (:func:`toolkit.validate.open3d_topology`), and with
``measure`` also holds the two-sided sampled Hausdorff distance to the input.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from remesh.icosahedral import UNIFORM_MAX_LEVEL, uniform_sphere
from remesh.locate import SphereLocator, transfer
from remesh.output import remesh_output
from toolkit.budget import check_memory
from toolkit.distance import hausdorff
from toolkit.params import Bool, Int
from toolkit.registry import FilterSpec
from toolkit.validate import as_faces, as_vertices, check_parameterization

__all__ = ["remesh_uniform", "FILTER"]

# Peak bytes per face of a uniform remesh and its measurement, with a margin: the model behind
# the memory check of ``level``.
FACE_BYTES = 1600


def remesh_uniform(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    sphere: NDArray[np.float64],
    level: int,
    locator: SphereLocator | None = None,
) -> dict[str, Any]:
    """Map the level-``level`` icosphere onto a parameterized surface.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Input surface positions.
    faces : (n_faces, 3) int64
        Input triangles, counter-clockwise outward.
    sphere : (n_vertices, 3) float64
        Flip-free spherical parameterization of the input (unit vectors).
    level : int
        Subdivisions of the icosahedron, ``0..UNIFORM_MAX_LEVEL``.
    locator : SphereLocator, optional
        Prebuilt locator of ``(sphere, faces)``.

    Returns
    -------
    dict
        ``vertices`` (10·4^level + 2, 3) float64 surface positions, ``faces``
        (20·4^level, 3) int64, ``sphere`` (10·4^level + 2, 3) icosphere positions,
        ``source_face`` (n_out,) int64 and ``source_bary`` (n_out, 3) float64: where
        each output vertex lies in the input (for attribute transfer).

    Raises
    ------
    ValueError
        If ``level`` is outside ``0..UNIFORM_MAX_LEVEL`` or the arrays are malformed.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    level = int(level)
    if not 0 <= level <= UNIFORM_MAX_LEVEL:
        raise ValueError(f"`level` must be in [0, {UNIFORM_MAX_LEVEL}], got {level}")
    loc = locator if locator is not None else SphereLocator(sphere, F)
    S, G = uniform_sphere(level)
    fi, b = loc.locate(S)
    return {"vertices": transfer(V, F, fi, b), "faces": G, "sphere": S, "source_face": fi, "source_bary": b}


FILTER = FilterSpec(
    id="remesh_uniform",
    version=1,
    category="remeshing",
    summary="Uniform icosahedral remesh (20·4^level faces) through the spherical parameterization.",
    params=(
        Int(
            "level",
            default=5,
            min=0,
            max=UNIFORM_MAX_LEVEL,
            doc="Subdivisions of the icosahedron: 20·4^level faces, 10·4^level + 2 vertices.",
        ),
        Bool(
            "uv_atlas",
            default=False,
            doc="Also compute an xatlas UV atlas of the remesh (face attribute wedge_uv, (n_faces, 3, 2)).",
        ),
        Bool(
            "measure",
            default=False,
            doc="Measure the two-sided sampled Hausdorff distance to the input (costs more time than the remesh itself).",
        ),
    ),
    requires=("sphere",),
    produces=("sphere",),
    report=("faces", "vertices", "level", "validation", "hausdorff", "hausdorff_pct", "hausdorff_detail", "uv_atlas"),
    references=(
        "E. Praun, H. Hoppe: Spherical parametrization and remeshing. SIGGRAPH 2003. doi:10.1145/882262.882276",
        "'A spherical parameterization approach based on symmetry analysis of triangular meshes', remeshing.",
    ),
    preconditions=("closed_genus0",),
    carries_attributes=False,
    description=__doc__,
    example='[[node]]\nid = "ico"\ntype = "remesh_uniform"\ninputs = ["param"]\nparams = { level = 6 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    sphere = check_parameterization(mesh, "remesh_uniform")
    faces = 20 * 4**p.level
    check_memory(f"remesh_uniform: level {p.level} ({faces} faces)", FACE_BYTES * faces, "choose a lower level")
    r = remesh_uniform(mesh.vertices, mesh.faces, sphere=sphere, level=p.level)
    progress(0.5, "remeshed")
    report: dict[str, Any] = {"faces": int(len(r["faces"])), "vertices": int(len(r["vertices"])), "level": p.level}
    if p.measure:
        h = hausdorff(mesh.vertices, mesh.faces, r["vertices"], r["faces"])
        report["hausdorff"] = h["hausdorff"]
        report["hausdorff_pct"] = 100.0 * h["hausdorff"] / mesh.bbox_diagonal
        report["hausdorff_detail"] = h
    return remesh_output(mesh, r, {}, report, p.uv_atlas)
