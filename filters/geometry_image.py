"""Octahedral geometry image of a spherically parameterized mesh, with error-bound size control.

The mesh's ``sphere`` attribute (a flip-free spherical parameterization) is resampled on the
``n × n`` node grid of the octahedral layout (Praun & Hoppe 2003; method.md §8): node ``(u, v)``
of the square goes to the sphere by the equal-area octahedral map (Clarberg 2008) or by radial
projection, is located in the parameterization and gets the interpolated position, normal and
(optionally) colour. The border fold symmetry holds bit for bit.

Sample-grid warp (``equalize``): where the parameterization squeezes part of the surface
(limbs), a uniform grid undersamples it. The warp moves the nodes of a coarse grid
(``equalize_size``², default 129²) on the sphere, never folding a triangle, until its triangles
cover nearly equal surface areas, and the image's nodes follow by barycentric interpolation
(:mod:`geometryimage.equalize`). The layout, the border folds and the way back are unchanged;
the output's ``sphere`` holds the warped node points, unless the rebuilt mesh's shorter
diagonals (``diagonal``) would flip a face of them: the warp keeps only the fixed pattern's
triangles positive, so the output then gets the octahedral map's node points (flip-free under
either diagonal, and what a reader of the EXR gets), and the report's ``sphere`` says which.
'auto' warps when the unwarped coarse triangles' areas vary (coefficient of variation > 0.33).
On shapes with limbs the warp lets a smaller image meet the same error bound.

Size: ``size = 2^k + 1`` fixed, or ``size = 0``: the smallest ``k`` (``n = 3, 5, 9, ...`` up to
``max_size``) whose rebuilt mesh is within ``error`` of the input, measured as the two-sided
sampled Hausdorff distance (:func:`toolkit.distance.hausdorff`) between the input and the mesh
rebuilt from the image *as stored* (float32 or half). A size is rejected early when the input's
own vertices are already farther than ``error`` from its rebuilt mesh (a lower bound of the
Hausdorff distance), or as soon as any part of the measurement exceeds it
(:func:`toolkit.distance.measure`); the input is sampled and its BVH built once for all
sizes. The measured error is always reported; when no size up to ``max_size`` meets the
bound the largest is returned with ``error_met = false``.

The output mesh is the rebuilt one (``(n - 1)² + 2`` vertices, closed genus 0, outward) with
``sphere`` (its node's sphere point), ``normal`` and ``color``; the image itself is in
``meta["geometry_image"]`` = ``{"array": (n, n, C) float32, "channels": [...], ...}``. With
``path`` set the image is also written as an EXR file (atomically), with the layout, map, bbox,
source fingerprint, params and measured error in its header. Half images store positions relative
to the input's bounding box (:mod:`geometryimage.precision`), so the size and the relative error
do not depend on the shape's scale or position (within float32's reach). Each size is checked against the memory budget
(:mod:`geometryimage.memory`) before it is sampled.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from geometryimage.equalize import AUTO_CV
from geometryimage.exr import write_geometry_image
from geometryimage.memory import check_image_memory
from geometryimage.octahedral import MAPS, is_valid_size
from geometryimage.precision import decode_positions, encode_positions, position_frame
from geometryimage.reconstruct import DIAGONALS, mesh_from_image, reconstruct
from geometryimage.sample import sample
from toolkit import __version__
from toolkit.errors import ParamError
from toolkit.io.atomic import check_output_path
from toolkit.params import Bool, Choice, Int, Length, Path, Pct
from toolkit.registry import FilterSpec
from toolkit.triangles import flipped_faces
from toolkit.validate import as_faces, as_vertices, check_parameterization

__all__ = ["geometry_image", "GeometryImage", "FILTER"]

PIXEL_DTYPES = {"float": np.float32, "half": np.float16}
EQUALIZE = ("auto", "on", "off")
# the error bound a caller gets without naming one: a share of the input's bounding-box diagonal
DEFAULT_ERROR = Pct(0.5)


@dataclass
class GeometryImage:
    """Result of :func:`geometry_image`.

    Attributes
    ----------
    image : (n, n, C) float32
        The image as stored (half-rounded values when ``pixel_type='half'``).
    channels : list of C str
    size : int
    vertices, faces, vertex_node : arrays
        The rebuilt mesh (see :func:`geometryimage.reconstruct.reconstruct`).
    measured : dict
        :func:`toolkit.distance.hausdorff` of input vs rebuilt mesh (mesh units).
    psnr : float
        ``20 log10(diagonal / rms)`` in dB (``inf`` for a zero rms).
    error_met : bool or None
        Whether ``measured['hausdorff'] <= error`` (None when no bound was given).
    equalize : dict
        ``mode``, ``used`` and the coarse triangles' surface-area coefficient of variation
        before (``area_cv_before``) and after (``area_cv_after``) the warp.
    sphere : ((n - 1)² + 2, 3) float64 or None
        Warped sphere point of each rebuilt vertex (None: the octahedral map's).
    diagonal : str
        The diagonal rule of the rebuilt mesh (:mod:`geometryimage.reconstruct`).
    sphere_source : str
        'warped' (``sphere`` holds the warped node points), or 'octahedral' (``sphere`` is None:
        the octahedral map's node points, what a reader of the EXR gets). A warped image whose
        shorter diagonals would flip a face of the warped points gets the octahedral points:
        the warp keeps only the fixed pattern's triangles positive, while the octahedral map's
        points keep every cell positive under either diagonal.
    position_frame : (offset (3,), scale) or None
        For half images: positions are stored as ``(P - offset) / scale``
        (:mod:`geometryimage.precision`); None for float.
    stored_positions : (n, n, 3) float16 or None
        For half images: the stored ``P`` channels, exactly as the EXR file holds them.
    tried : list of dict
        Every size tried: ``size``, ``hausdorff`` (None if rejected early) and, for a size rejected
        early, ``vertex_bound`` (the input's vertices' largest distance to the rebuilt mesh) and
        ``lower_bound`` (the largest distance found before stopping): both lower bounds of the
        Hausdorff distance.
    """

    image: NDArray[np.float32]
    channels: list[str]
    size: int
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    vertex_node: NDArray[np.int64]
    measured: dict[str, float]
    psnr: float
    error_met: bool | None
    tried: list[dict[str, Any]] = field(default_factory=list)
    equalize: dict[str, Any] = field(default_factory=dict)
    sphere: NDArray[np.float64] | None = None
    diagonal: str = "shorter"
    sphere_source: str = "octahedral"
    position_frame: tuple[NDArray[np.float64], float] | None = None
    stored_positions: NDArray[np.float16] | None = None


def _valid_size_or_raise(name: str, n: int) -> None:
    if not is_valid_size(n):
        raise ValueError(f"`{name}` must be 2^k + 1 (3, 5, 9, ..., 1025, ...), got {n}")


def geometry_image(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    sphere: NDArray[np.float64],
    *,
    size: int = 0,
    error: float | Pct | None = DEFAULT_ERROR,
    mapping: str = "equal_area",
    max_size: int = 1025,
    normals: NDArray[np.float64] | None = None,
    attributes: dict[str, NDArray] | None = None,
    pixel_type: str = "float",
    samples: int = 100_000,
    seed: int = 0,
    equalize: str = "auto",
    equalize_size: int = 129,
    equalize_sweeps: int = 15,
    diagonal: str = "shorter",
    progress: Callable[[float, str], None] | None = None,
) -> GeometryImage:
    """Sample an octahedral geometry image, choosing its size by a measured error bound.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions.
    faces : (n_faces, 3) int64
        Triangles, counter-clockwise seen from outside (closed, genus 0).
    sphere : (n_vertices, 3) float64
        Flip-free spherical parameterization (unit vectors).
    size : int, optional
        ``2^k + 1``: that size; 0 (default): the smallest size meeting ``error``.
    error : float or Pct or None, optional
        Bound on the two-sided Hausdorff distance: mesh units, or a :class:`~toolkit.params.Pct`
        of the input's bounding-box diagonal (default ``DEFAULT_ERROR``, the declared default).
        None: no bound (only with a fixed size; ``error_met`` is then None).
    mapping : {'equal_area', 'radial'}, optional
        Octahedron → sphere map. Default 'equal_area'.
    max_size : int, optional
        Largest size tried when ``size == 0`` (``2^k + 1``). Default 1025.
    normals : (n_vertices, 3) float64, optional
        Vertex normals; default area-weighted normals of the mesh.
    attributes : dict of str to (n_vertices, c) float, optional
        More per-vertex attributes to sample (``color``).
    pixel_type : {'float', 'half'}, optional
        Precision the image is stored (and measured) at. Default 'float'.
    samples : int, optional
        Area-uniform samples per mesh for the Hausdorff measurement. Default 100 000.
    seed : int, optional
        Seed of the measurement sampling. Default 0.
    equalize : {'auto', 'on', 'off'}, optional
        Warp the sample grid so its coarse triangles cover nearly equal surface areas
        (:mod:`geometryimage.equalize`). 'auto' (default) warps when the unwarped coarse
        triangles' surface areas have a coefficient of variation above ``AUTO_CV``.
    equalize_size : int, optional
        Size ``2^k + 1`` of the coarse grid that is warped. Default 129.
    equalize_sweeps : int, optional
        Relaxation sweeps per coarse level. Default 15.
    diagonal : {'shorter', 'fixed'}, optional
        How the rebuilt mesh splits each cell (:mod:`geometryimage.reconstruct`). Default 'shorter'.
    progress : callable, optional
        ``progress(fraction, message)`` before each size is tried.

    Returns
    -------
    GeometryImage

    Raises
    ------
    ValueError
        Bad shapes, a size that is not ``2^k + 1``, ``size == 0`` without a positive ``error``,
        an unknown mapping or pixel type.
    """
    from remesh.locate import SphereLocator
    from toolkit.distance import SampledSurface, measure
    from toolkit.mesh import Mesh

    V = as_vertices(vertices)
    F = as_faces(faces, n_vertices=len(V))
    S = as_vertices(sphere)
    if len(S) != len(V):
        raise ValueError(f"`sphere` has {len(S)} rows, `vertices` has {len(V)}")
    if mapping not in MAPS:
        raise ValueError(f"`mapping` must be one of {', '.join(MAPS)}, got {mapping!r}")
    if equalize not in EQUALIZE:
        raise ValueError(f"`equalize` must be one of {', '.join(EQUALIZE)}, got {equalize!r}")
    _valid_size_or_raise("equalize_size", equalize_size)
    if isinstance(equalize_sweeps, bool) or not isinstance(equalize_sweeps, (int, np.integer)) or equalize_sweeps < 1:
        raise ValueError(f"`equalize_sweeps` must be an integer >= 1, got {equalize_sweeps!r}")
    if diagonal not in DIAGONALS:
        raise ValueError(f"`diagonal` must be one of {', '.join(DIAGONALS)}, got {diagonal!r}")
    if pixel_type not in PIXEL_DTYPES:
        raise ValueError(f"`pixel_type` must be 'float' or 'half', got {pixel_type!r}")
    if isinstance(error, Pct):
        error = error.of(float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))))
    if error is not None and (not math.isfinite(error) or error <= 0):
        raise ValueError(f"`error` must be a finite number > 0, got {error!r}")
    if size == 0:
        if error is None:
            raise ValueError("`error` is required when `size` is 0 (choose the size by error)")
        _valid_size_or_raise("max_size", max_size)
        sizes = [n for n in (2**k + 1 for k in range(1, 31)) if n <= max_size]
    else:
        _valid_size_or_raise("size", size)
        sizes = [size]
    if normals is None:
        normals = Mesh(V, F).vertex_normals
    bbox_diagonal = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    check_image_memory(sizes[0], samples, equalize_size if equalize != "off" else 0)  # before any work
    locator = SphereLocator(S, F)
    dtype = PIXEL_DTYPES[pixel_type]
    frame = position_frame(V) if pixel_type == "half" else None  # half: relative to the bbox, at any scale
    warp, warp_info = _warp(V, F, locator, equalize, equalize_size, equalize_sweeps)

    tried: list[dict[str, Any]] = []
    best = None
    reference = SampledSurface(V, F, samples=samples, seed=seed)  # sampled and its BVH built once
    for k, n in enumerate(sizes):
        check_image_memory(n, samples, equalize_size if equalize != "off" else 0)
        if progress is not None:  # the share of candidate sizes reached; a search that meets the bound ends early
            progress(0.9 * k / len(sizes), f"size {n}x{n}")
        raw, channels = sample(
            V, F, S, size=n, mapping=mapping, normals=normals, attributes=attributes, locator=locator, warp=warp
        )
        stored = None
        if frame is None:
            image = raw.astype(dtype).astype(np.float32)  # what is stored
        else:  # half: positions relative to the bbox, the other channels as they are
            stored = encode_positions(raw[:, :, :3], *frame)
            image = np.empty(raw.shape, np.float32)
            image[:, :, :3] = decode_positions(stored, *frame)
            image[:, :, 3:] = raw[:, :, 3:].astype(np.float16)
        v_rec, f_rec, vertex_node = reconstruct(image[:, :, :3], diagonal=diagonal)
        entry: dict[str, Any] = {"size": n, "vertex_bound": None, "hausdorff": None}
        # A size below the largest is rejected as soon as part of the measurement exceeds the
        # bound, cheapest part first (the input's vertices' distance to the rebuilt surface).
        stop = error if error is not None and n != sizes[-1] else None
        measured = measure(reference, SampledSurface(v_rec, f_rec, samples=samples, seed=seed + 1), stop_above=stop)
        if measured.get("stopped"):
            entry.update(vertex_bound=measured["vertex_bound"], lower_bound=measured["lower_bound"])
            tried.append(entry)
            continue
        entry["hausdorff"] = measured["hausdorff"]
        tried.append(entry)
        best = (n, image, channels, v_rec, f_rec, vertex_node, measured, stored)
        if error is None or measured["hausdorff"] <= error:
            break
    n, image, channels, v_rec, f_rec, vertex_node, measured, stored = best
    rms = measured["rms"]
    psnr = float(20.0 * math.log10(bbox_diagonal / rms)) if rms > 0 else float("inf")
    met = None if error is None else bool(measured["hausdorff"] <= error)
    sphere_out = None if warp is None else warp.points(n)
    if sphere_out is not None and diagonal != "fixed" and flipped_faces(sphere_out, f_rec).any():
        sphere_out = None
    return GeometryImage(
        image=image,
        channels=channels,
        size=n,
        vertices=v_rec,
        faces=f_rec,
        vertex_node=vertex_node,
        measured=measured,
        psnr=psnr,
        error_met=met,
        tried=tried,
        equalize=warp_info,
        sphere=sphere_out,
        diagonal=diagonal,
        sphere_source="octahedral" if sphere_out is None else "warped",
        position_frame=frame,
        stored_positions=stored,
    )


def _warp(V, F, locator, mode: str, size: int, sweeps: int):
    """The sample-grid warp for ``mode`` (None when unwarped) and what was decided, and why."""
    from geometryimage.equalize import coarse_area_cv, equalize_grid

    info: dict[str, Any] = {"mode": mode, "used": False}
    if mode == "off":
        return None, info
    cv = coarse_area_cv(V, F, locator, size)
    info["area_cv_before"] = cv
    if mode == "auto" and cv <= AUTO_CV:
        return None, info
    warp = equalize_grid(V, F, locator, size=size, iterations=sweeps)
    info.update(used=True, size=size, sweeps=sweeps, area_cv_after=warp.history[-1]["cv_after"])
    return warp, info


# ------------------------------------------------------------------------------- filter
SIZES = "2^k + 1 (3, 5, 9, 17, ..., 8193; the memory budget refuses sizes too large for it)"


def _size_or_zero(n: int) -> bool:
    return n == 0 or is_valid_size(n)


FILTER = FilterSpec(
    id="geometry_image",
    version=1,
    category="geometry_image",
    summary="Octahedral geometry image (positions, normals, colours) with error-bound size control and EXR export.",
    params=(
        Int(
            "size",
            default=0,
            min=0,
            max=8193,
            rule=_size_or_zero,
            rule_doc=f"{SIZES}, or 0 to choose by error",
            doc="Image size 2^k + 1 (3, 5, 9, ..., 8193, within the memory budget); "
            "0 = the smallest size whose rebuilt mesh is within `error`.",
        ),
        Length(
            "error",
            default=DEFAULT_ERROR,
            relative_to="bbox_diagonal",
            min=0,
            max=Pct(100),
            doc="Bound on the measured two-sided Hausdorff distance between input and rebuilt mesh: "
            "mesh units, or percent of the input bounding-box diagonal.",
        ),
        Choice(
            "diagonal",
            default="shorter",
            choices=DIAGONALS,
            doc="How the rebuilt mesh splits each image cell: 'shorter' (the shorter 3D diagonal, recomputed "
            "from the pixels; recorded as symsphere:diagonal in the EXR) or 'fixed' (parallel to the "
            "octahedron edge of its quadrant, the pattern of images without that key).",
        ),
        Choice(
            "octahedral_map",
            default="equal_area",
            choices=MAPS,
            doc="Octahedron to sphere map: equal_area (Clarberg; every pixel covers the same sphere area) "
            "or radial (central projection).",
        ),
        Int(
            "max_size",
            default=1025,
            min=3,
            max=8193,
            rule=is_valid_size,
            rule_doc=SIZES,
            doc="Largest size tried when size = 0 (2^k + 1).",
        ),
        Path(
            "path",
            default="",
            allow_empty=True,
            extensions=(".exr",),
            doc='EXR file to write (atomically); "" = do not write a file.',
        ),
        Choice(
            "pixel_type",
            default="float",
            choices=("float", "half"),
            doc="EXR pixel type; the error is measured on the values as stored.",
        ),
        Choice(
            "compression",
            default="zip",
            choices=("zip", "zips", "zstd", "piz", "none"),
            doc="Lossless EXR compression: zip (zlib per 16 scanlines, level 1; fastest that every reader opens), "
            "zips (per scanline), zstd (much smaller, about as fast; needs OpenEXR 3.5+ to read), "
            "piz (wavelet) or none.",
        ),
        Bool("include_color", default=True, doc="Also sample the vertex attribute `color` when the input has it."),
        Bool("force", default=False, doc="Replace an existing EXR file at `path`."),
        Choice(
            "equalize",
            default="auto",
            choices=EQUALIZE,
            doc="Warp the sample grid so that its coarse triangles cover nearly equal surface areas "
            "(more samples where the parameterization squeezes the surface; flip-free, border folds kept): "
            "auto = when the unwarped coarse triangles' areas vary (coefficient of variation > 0.33), on, off.",
        ),
        Int(
            "equalize_size",
            default=129,
            min=3,
            max=1025,
            rule=is_valid_size,
            rule_doc=SIZES,
            doc="Size 2^k + 1 of the coarse grid the warp moves (relaxed coarse to fine from 9).",
        ),
        Int("equalize_sweeps", default=15, min=1, max=1000, doc="Relaxation sweeps per coarse level."),
        Int(
            "samples",
            default=100_000,
            min=0,
            max=10_000_000,
            doc="Area-uniform samples per mesh for the Hausdorff measurement (plus all vertices and edge midpoints).",
        ),
    ),
    requires=("sphere",),
    produces=("sphere", "normal", "geometry_image"),
    report=(
        "size",
        "n_vertices",
        "n_faces",
        "error",
        "error_pct",
        "error_bound",
        "error_met",
        "rms",
        "psnr",
        "tried_sizes",
        "equalize",
        "path",
    ),
    references=(
        "E. Praun, H. Hoppe, Spherical parametrization and remeshing, ACM SIGGRAPH 2003, doi:10.1145/1201775.882276",
        "X. Gu, S. J. Gortler, H. Hoppe, Geometry images, ACM SIGGRAPH 2002, doi:10.1145/566654.566589",
        "P. Clarberg, Fast equal-area mapping of the (hemi)sphere using SIMD, Journal of Graphics Tools 13(3), 2008, "
        "doi:10.1080/2151237X.2008.10129266",
    ),
    preconditions=("closed_genus0",),
    carries_attributes=False,
    writes=("path",),
    description="The output is the mesh rebuilt from the image; the image is in meta['geometry_image'] "
    "(array (n, n, C) float32, channels P.X P.Y P.Z N.X N.Y N.Z [color.R color.G color.B]).",
    example='[[node]]\nid = "gim"\ntype = "geometry_image"\ninputs = ["param"]\n'
    'params = { error = "0.5%", path = "out/bunny.exr" }',
)


@FILTER.apply
def _apply(mesh, p, progress):
    where = "filter 'geometry_image'"
    if p.size == 0 and not p.error > 0:
        raise ParamError(f"{where}: error = {p.written['error']!r}: must be > 0 when size = 0")
    sphere = check_parameterization(mesh, where)
    if p.path:
        check_output_path(p.path, p.force)  # before the work, not after
    attributes = {}
    if p.include_color and "color" in mesh.vertex_attrs:
        attributes["color"] = mesh.vertex_attrs["color"]
    normals = mesh.vertex_attrs["normal"] if "normal" in mesh.vertex_attrs else None
    progress(0.0, "sampling")
    gim = geometry_image(
        mesh.vertices,
        mesh.faces,
        sphere,
        size=p.size,
        error=p.error if p.error > 0 else None,
        mapping=p.octahedral_map,
        max_size=p.max_size,
        normals=normals,
        attributes=attributes,
        pixel_type=p.pixel_type,
        samples=p.samples,
        equalize=p.equalize,
        equalize_size=p.equalize_size,
        equalize_sweeps=p.equalize_sweeps,
        diagonal=p.diagonal,
        progress=progress,
    )
    bbox_diagonal = mesh.bbox_diagonal
    measured = dict(gim.measured)
    error_info = {
        "hausdorff": measured["hausdorff"],
        "hausdorff_pct": 100.0 * measured["hausdorff"] / bbox_diagonal if bbox_diagonal > 0 else 0.0,
        "max_ab": measured["max_ab"],
        "max_ba": measured["max_ba"],
        "mean": measured["mean"],
        "rms": measured["rms"],
        "psnr": gim.psnr,
        "bound": p.error,
        "met": gim.error_met,
        "samples": p.samples,
    }
    lo, hi = mesh.bbox
    header = {
        "layout": "octahedral",
        "octahedral_map": p.octahedral_map,
        "diagonal": gim.diagonal,
        "size": gim.size,
        "bbox": [float(x) for x in (*lo, *hi)],
        "source_fingerprint": mesh.fingerprint,
        "params": dict(p.written),
        "error": error_info,
        "equalize": gim.equalize,
        "filter": f"{FILTER.id}@{FILTER.version}",
    }
    header["software"] = f"symsphere {__version__}"
    if gim.position_frame is not None:
        header["position_offset"] = [float(x) for x in gim.position_frame[0]]
        header["position_scale"] = gim.position_frame[1]
    meta = dict(mesh.meta)
    meta["geometry_image"] = record = {"array": gim.image, "channels": list(gim.channels), **header, "path": ""}
    if gim.stored_positions is not None:
        record["stored_positions"] = gim.stored_positions
    if p.path:
        progress(0.9, "writing EXR")
        record["path"] = write_geometry_image(p.path, record, force=p.force)
    out = mesh_from_image(gim.image, gim.channels, mapping=p.octahedral_map, meta=meta, sphere=gim.sphere, diagonal=gim.diagonal)
    path = record["path"]
    report = {
        "size": gim.size,
        "n_vertices": out.n_vertices,
        "n_faces": out.n_faces,
        "error": measured["hausdorff"],
        "error_pct": error_info["hausdorff_pct"],
        "error_bound": p.error,
        "error_met": gim.error_met,
        "rms": measured["rms"],
        "psnr": gim.psnr,
        "tried_sizes": [t["size"] for t in gim.tried],
        "equalize": gim.equalize,
        "path": path,
        "diagonal": gim.diagonal,
        "sphere": gim.sphere_source,
    }
    return out, report
