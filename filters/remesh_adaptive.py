"""Adaptive icosahedral remesh with a measured error bound (method.md §7).

Starting from the icosahedron on the unit sphere, a triangle is split 1 → 4 while its
*deviation* — the largest distance between its flat interpolant and the surface at the
same sphere points, evaluated at the input's parameter vertices inside it plus a grid of
samples — exceeds ``error`` and its level is below ``max_level``. Red–green refinement
with a 2:1 balance rule keeps the mesh conforming: no edge gets more than one hanging
vertex, triangles with two or more are split red, and those with one are split in two
(green). The output is closed, manifold, genus 0, outward and has no T-junctions
(:func:`remesh.icosahedral.adaptive_icosahedral`).

The deviation is an estimate; the two-sided Hausdorff distance between the remesh and
the input is *bounded from above* (:func:`toolkit.distance.hausdorff`: exact distances of all
vertices, all edge midpoints and 100k area-uniform samples per side, seeded, plus a bound
over every face between them, so it can only over-estimate) and reported as
``hausdorff`` (mesh units) and ``hausdorff_pct`` (percent of the input's bbox
diagonal), with ``error_met`` telling whether it is <= ``error``. While the measurement
exceeds ``error`` (and ``verify_rounds`` remain), the leaves holding the offending
samples are split once more and the result is measured again. The deviation estimate splits
leaves only above twice ``error`` (it over-estimates the distance), so the faces the bound needs
beyond that come from the measured distance. The remesh vertices are placed by a weighted
least-squares fit, so the flat triangles straddle the surface instead of lying under it. Where ``max_level`` stops
refinement the bound may not be met: the report says so, it never claims a bound it did
not measure.

Vertex attributes ``normal`` / ``color`` of the input are interpolated onto the remesh;
the remesh carries its own sphere positions as ``sphere`` and the face attribute
``level`` (int8, the refinement level of each face). With ``uv_atlas`` it also gets an
xatlas atlas as the face attribute ``wedge_uv`` (n_faces, 3, 2), as in ``remesh_uniform``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from remesh.icosahedral import ADAPTIVE_DEFAULT_LEVEL, ADAPTIVE_MAX_LEVEL, FaceBudgetError, adaptive_icosahedral
from remesh.locate import SphereLocator
from remesh.output import remesh_output
from toolkit.errors import FilterRuntimeError, ParamError
from toolkit.params import Bool, Int, Length, Pct
from toolkit.registry import FilterSpec
from toolkit.validate import as_faces, as_vertices, check_parameterization

__all__ = ["remesh_adaptive", "MAX_FACES", "FILTER"]

# the largest remesh a caller gets without asking for more
MAX_FACES = 2_000_000


def remesh_adaptive(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    sphere: NDArray[np.float64],
    error: float,
    max_level: int = ADAPTIVE_DEFAULT_LEVEL,
    verify_rounds: int = 5,
    samples: int = 4,
    hausdorff_samples: int = 100_000,
    seed: int = 0,
    locator: SphereLocator | None = None,
    max_faces: int | None = MAX_FACES,
) -> dict[str, Any]:
    """Adaptive crack-free icosahedral remesh within a deviation ``error``, with its measured Hausdorff.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Input surface positions.
    faces : (n_faces, 3) int64
        Input triangles, counter-clockwise outward.
    sphere : (n_vertices, 3) float64
        Flip-free spherical parameterization of the input (unit vectors).
    error : float
        Bound ε in mesh units, > 0.
    max_level : int, optional
        Deepest refinement level (0..20). Default 16; refinement is local, so a deep level
        costs faces only where the error needs them.
    verify_rounds : int, optional
        Measure-and-refine rounds after the deviation-driven refinement. Default 5.
    samples : int, optional
        Intervals per edge of the per-triangle sample grid. Default 4.
    hausdorff_samples : int, optional
        Area-uniform samples per side of each Hausdorff measurement. Default 100 000.
    seed : int, optional
        Seed of the measurement's sampling. Default 0.
    locator : SphereLocator, optional
        Prebuilt locator of ``(sphere, faces)``.
    max_faces : int or None, optional
        Most leaf faces the refinement may make (default ``MAX_FACES``, the declared default);
        None: no limit besides the memory budget.

    Returns
    -------
    dict
        ``vertices`` (n_out, 3) float64, ``faces`` (m_out, 3) int64, ``sphere`` (n_out, 3),
        ``face_level`` (m_out,) int64, ``source_face`` (n_out,) int64, ``source_bary``
        (n_out, 3) float64, ``deviation`` (estimated, mesh units), ``hausdorff`` (dict from
        :func:`toolkit.distance.hausdorff`), ``verify_rounds`` (rounds that refined), ``rounds``.

    Raises
    ------
    ValueError
        If ``error`` is not a positive finite number, ``max_level`` is outside 0..20, or the
        arrays are malformed.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    r = adaptive_icosahedral(
        V,
        F,
        sphere,
        error=error,
        max_level=max_level,
        samples=samples,
        verify_rounds=verify_rounds,
        hausdorff_samples=hausdorff_samples,
        seed=seed,
        locator=locator,
        max_faces=max_faces,
    )
    return {
        "vertices": r.positions,
        "faces": r.faces,
        "sphere": r.sphere,
        "face_level": r.face_level,
        "source_face": r.source_face,
        "source_bary": r.source_bary,
        "deviation": r.deviation,
        "hausdorff": r.hausdorff,
        "verify_rounds": r.verify_rounds,
        "rounds": r.rounds,
    }


FILTER = FilterSpec(
    id="remesh_adaptive",
    version=2,
    category="remeshing",
    summary="Adaptive crack-free icosahedral remesh within an error bound, with the measured Hausdorff distance.",
    params=(
        Length(
            "error",
            default=Pct(0.5),
            min=0,
            max=Pct(50),
            relative_to="bbox_diagonal",
            doc="Error bound ε (> 0): mesh units, or percent of the input bounding-box diagonal.",
        ),
        Int(
            "max_level",
            default=ADAPTIVE_DEFAULT_LEVEL,
            min=0,
            max=ADAPTIVE_MAX_LEVEL,
            doc="Deepest refinement level (a level-k face is one of the 20·4^k icosphere faces); refinement is "
            "local, so deep levels appear only where the error needs them.",
        ),
        Int(
            "verify_rounds",
            default=5,
            min=0,
            max=10,
            doc="Measure-and-refine rounds: while the measured Hausdorff exceeds ε, split the leaves at fault.",
        ),
        Int(
            "max_faces",
            default=MAX_FACES,
            min=20,
            max=100_000_000,
            doc="Budget: stop with an error naming the best error reached when the bound needs more leaf faces.",
        ),
        Bool(
            "uv_atlas",
            default=False,
            doc="Also compute an xatlas UV atlas of the remesh (face attribute wedge_uv, (n_faces, 3, 2)).",
        ),
    ),
    requires=("sphere",),
    produces=("sphere",),
    report=(
        "faces",
        "vertices",
        "levels",
        "error",
        "error_pct",
        "hausdorff",
        "hausdorff_pct",
        "error_met",
        "hausdorff_detail",
        "deviation",
        "verify_rounds",
        "validation",
        "uv_atlas",
    ),
    references=(
        "E. Praun, H. Hoppe: Spherical parametrization and remeshing. SIGGRAPH 2003. doi:10.1145/882262.882276",
        "R. E. Bank, A. H. Sherman, A. Weiser: Refinement algorithms and data structures for regular local "
        "mesh refinement. Scientific Computing, IMACS 1983 (red-green refinement).",
        "'A spherical parameterization approach based on symmetry analysis of triangular meshes', remeshing.",
    ),
    preconditions=("closed_genus0",),
    carries_attributes=False,
    description=__doc__,
    example='[[node]]\nid = "adaptive"\ntype = "remesh_adaptive"\ninputs = ["param"]\n'
    'params = { error = "0.5%", max_level = 16 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    if not p.error > 0:
        raise ParamError(f"remesh_adaptive: error = {p.written.get('error')!r}: must be > 0")
    sphere = check_parameterization(mesh, "remesh_adaptive")
    try:
        r = remesh_adaptive(mesh.vertices, mesh.faces, sphere=sphere, **p.kwargs("uv_atlas"))  # the atlas: remesh_output's
    except FaceBudgetError as exc:
        diag = mesh.bbox_diagonal
        limit, fix = (
            (f"the {exc.max_faces} leaf faces the memory budget {exc.memory} allows", "the memory budget")
            if exc.memory
            else (f"max_faces = {p.max_faces} faces", "max_faces")
        )
        raise FilterRuntimeError(
            f"remesh_adaptive: error = {p.error:.6g} ({100 * p.error / diag:.4g}% of diagonal) needs more than "
            f"{limit}; best error reached {exc.hausdorff:.6g} "
            f"({100 * exc.hausdorff / diag:.4g}%) with {exc.faces} faces; raise {fix} or the bound"
        ) from None
    progress(0.8, "remeshed and measured")
    diag = mesh.bbox_diagonal
    h = r["hausdorff"]
    counts = np.bincount(r["face_level"], minlength=1)
    report: dict[str, Any] = {
        "faces": int(len(r["faces"])),
        "vertices": int(len(r["vertices"])),
        "levels": {str(k): int(c) for k, c in enumerate(counts) if c},
        "error": float(p.error),
        "error_pct": 100.0 * p.error / diag,
        "hausdorff": h["hausdorff"],
        "hausdorff_pct": 100.0 * h["hausdorff"] / diag,
        "error_met": bool(h["hausdorff"] <= p.error),
        "hausdorff_detail": h,
        "deviation": r["deviation"],
        "verify_rounds": r["verify_rounds"],
    }
    return remesh_output(mesh, r, {"level": r["face_level"].astype(np.int8)}, report, p.uv_atlas)
