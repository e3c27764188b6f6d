"""Pictures of meshes and parameterizations: colour maps, per-kind colouring, cameras, PNG output.

Everything here is a pure function of arrays except :class:`Renderer`, which wraps one
Open3D ``OffscreenRenderer`` (created once per process and reused; Open3D allows only one
at a time) or, where Open3D rendering is unavailable, a small numpy z-buffer rasterizer.

Kinds of picture (:data:`KINDS`):

* ``chessboard`` — a regular checker in spherical polar coordinates (θ, φ) of the
  parameterization, pulled back onto the model. Each face is split into ``n × n``
  sub-triangles whose flat colour is the checker at their (sphere) centroid, so cell
  borders stay sharp without texture coordinates (no dateline or pole special cases).
* ``normals`` — the model's vertex normals as colours ``(N + 1) / 2`` (best on the sphere).
* ``area`` — per-face ``log2`` of the normalised area ratio sphere/model, symmetric
  diverging scale (blue: shrunk on the sphere, red: grown), with a colour bar.
* ``angle`` — per-face mean ``|θ - θ*|`` of the corner angles in degrees, sequential scale,
  with a colour bar.
* ``wireframe`` — every edge drawn over a light grey surface (remeshes).
* ``seam`` — faces coloured by the face attribute ``half`` (north/south), the cut (edges
  between the halves, or between two ``seam`` vertices) drawn as thick red lines.

Shading is baked into the vertex colours (a head light, Lambert) and every backend draws
unlit, so both backends give the same colours and ``shading="flat"`` gives exact ones.
"""

from __future__ import annotations

import gc
import math
import os
import struct
import tempfile
import time
import warnings
import zlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import MissingDependencyError, PreconditionError

__all__ = [
    "KINDS", "VIEWS", "ALL_VIEWS", "NEEDS_SPHERE", "BACKGROUND", "CHECKER_COLORS",
    "Camera", "ColorBar", "Scene", "Renderer",
    "diverging", "sequential", "apply_colormap", "sphere_angles", "checker_parity",
    "face_log_area_ratio", "face_angle_distortion", "subdivision_template",
    "chessboard_scene", "normals_scene", "area_scene", "angle_scene", "wireframe_scene", "seam_scene",
    "scene_for", "fit_camera", "shade", "draw_colorbar", "render_scene", "render_views",
    "encode_png", "write_png", "read_png", "get_renderer",
]

KINDS = ("chessboard", "normals", "area", "angle", "wireframe", "seam")
NEEDS_SPHERE = frozenset({"chessboard", "area", "angle"})
#: view name -> (direction from the target to the eye, up vector); +y is up, +z faces the viewer
VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "back": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "left": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "right": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
    "bottom": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
    "iso": ((1.0, 0.8, 1.0), (0.0, 1.0, 0.0)),
}
#: the views tiled 2 × 2 by ``view="all"``
ALL_VIEWS = ("front", "right", "back", "top")
BACKGROUND = (1.0, 1.0, 1.0)
CHECKER_COLORS = ((0.96, 0.62, 0.16), (0.14, 0.24, 0.52))
SURFACE_GREY = (0.80, 0.80, 0.80)
NORTH_SOUTH = ((0.55, 0.72, 0.92), (0.95, 0.78, 0.52))
SEAM_RED = (0.85, 0.08, 0.08)

# control points (t, r, g, b); the diverging centre is a light grey, distinct from the white background
_DIVERGING = np.array([
    [-1.0, 0.02, 0.19, 0.38], [-0.5, 0.26, 0.58, 0.77], [0.0, 0.88, 0.88, 0.88],
    [0.5, 0.96, 0.55, 0.40], [1.0, 0.40, 0.00, 0.12]])
_SEQUENTIAL = np.array([  # viridis, sampled
    [0.00, 0.267, 0.005, 0.329], [0.25, 0.229, 0.322, 0.546], [0.50, 0.128, 0.567, 0.551],
    [0.75, 0.369, 0.789, 0.383], [1.00, 0.993, 0.906, 0.144]])
_NAN_COLOR = (0.45, 0.45, 0.45)


# ------------------------------------------------------------------ colour maps
def _interp_table(t: NDArray[np.float64], table: NDArray[np.float64]) -> NDArray[np.float64]:
    t = np.asarray(t, np.float64)
    out = np.empty(t.shape + (3,), np.float64)
    for k in range(3):
        out[..., k] = np.interp(t, table[:, 0], table[:, k + 1])
    bad = ~np.isfinite(t)
    out[bad] = _NAN_COLOR
    return out


def diverging(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Blue - grey - red colours for ``t`` in [-1, 1] (clipped); NaN gives dark grey.

    Returns
    -------
    t.shape + (3,) float64
        RGB in [0, 1].
    """
    return _interp_table(np.clip(t, -1.0, 1.0), _DIVERGING)


def sequential(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Viridis-like colours for ``t`` in [0, 1] (clipped); NaN gives dark grey."""
    return _interp_table(np.clip(t, 0.0, 1.0), _SEQUENTIAL)


def apply_colormap(values: NDArray[np.float64], cmap: str, vmin: float, vmax: float) -> NDArray[np.float64]:
    """Map ``values`` linearly from ``[vmin, vmax]`` onto ``cmap`` ("diverging" or "sequential")."""
    values = np.asarray(values, np.float64)
    span = vmax - vmin if vmax > vmin else 1.0
    t = (values - vmin) / span
    if cmap == "diverging":
        return diverging(2.0 * t - 1.0)
    if cmap == "sequential":
        return sequential(t)
    raise ValueError(f"`cmap` must be 'diverging' or 'sequential', got {cmap!r}")


# --------------------------------------------------------------- sphere helpers
def sphere_angles(sphere: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Polar angle θ ∈ [0, π] from +y and azimuth φ ∈ [0, 2π) about +y (from +z toward +x).

    The polar axis is +y, the up direction of every view but top/bottom, so the checker's
    meridians run vertically in the front view. Vectors need not be unit.

    Parameters
    ----------
    sphere : (n, 3) float64

    Returns
    -------
    theta, phi : (n,) float64
    """
    s = np.asarray(sphere, np.float64)
    r = np.linalg.norm(s, axis=-1)
    r = np.where(r > 0, r, 1.0)
    theta = np.arccos(np.clip(s[..., 1] / r, -1.0, 1.0))
    phi = np.mod(np.arctan2(s[..., 0], s[..., 2]), 2.0 * np.pi)
    return theta, phi


def checker_parity(sphere: NDArray[np.float64], count: int) -> NDArray[np.int64]:
    """0/1 checker of ``count`` rows in θ and ``2·count`` columns in φ (square cells at the equator)."""
    if count < 1:
        raise ValueError(f"`count` must be >= 1, got {count}")
    theta, phi = sphere_angles(sphere)
    row = np.minimum(np.floor(theta / np.pi * count), count - 1).astype(np.int64)
    col = np.minimum(np.floor(phi / (2.0 * np.pi) * 2 * count), 2 * count - 1).astype(np.int64)
    return (row + col) % 2


def _face_areas(points: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    p = points[faces]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def face_log_area_ratio(vertices: NDArray[np.float64], faces: NDArray[np.int64],
                        sphere: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-face ``log2((A*/ΣA*) / (A/ΣA))``: A model areas, A* chord-triangle areas on the sphere.

    Returns
    -------
    (n_faces,) float64
        0 where the map keeps relative area; ±inf/NaN for degenerate faces.
    """
    a = _face_areas(np.asarray(vertices, np.float64), faces)
    s = _face_areas(np.asarray(sphere, np.float64), faces)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log2((s / s.sum()) / (a / a.sum()))


def face_angle_distortion(vertices: NDArray[np.float64], faces: NDArray[np.int64],
                          sphere: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-face mean ``|θ - θ*|`` over the three corners, in degrees (model vs sphere chord triangle)."""
    from toolkit.measures import corner_angles

    d = np.abs(corner_angles(np.asarray(vertices, np.float64), faces)
               - corner_angles(np.asarray(sphere, np.float64), faces))
    return np.degrees(d.mean(axis=1))


# ------------------------------------------------------------------ scenes
@dataclass
class ColorBar:
    """A colour-bar legend: ``cmap`` over ``[vmin, vmax]`` with a ``label`` and tick texts."""

    cmap: str
    vmin: float
    vmax: float
    label: str
    ticks: tuple[str, str, str] = ("", "", "")


@dataclass
class Scene:
    """What to draw: a triangle soup or mesh with per-vertex colours, optional lines and legend.

    ``points`` (k, 3) float64, ``triangles`` (t, 3) int64, ``colors`` (k, 3) float64 in [0, 1],
    ``normals`` (k, 3) float64 (for shading; None = no shading), ``lines`` (s, 2, 3) float64.
    """

    points: NDArray[np.float64]
    triangles: NDArray[np.int64]
    colors: NDArray[np.float64]
    normals: NDArray[np.float64] | None = None
    lines: NDArray[np.float64] | None = None
    line_color: tuple[float, float, float] = (0.05, 0.05, 0.05)
    line_width: float = 1.0
    colorbar: ColorBar | None = None
    info: dict[str, Any] = field(default_factory=dict)


def subdivision_template(n: int) -> NDArray[np.float64]:
    """Barycentric corners of the ``n²`` sub-triangles of a triangle split ``n`` times per edge.

    Returns
    -------
    (n*n, 3, 3) float64
        ``T[s, c]`` are the weights of the parent corners for corner ``c`` of sub-triangle ``s``;
        sub-triangles keep the parent's orientation.
    """
    if n < 1:
        raise ValueError(f"`n` must be >= 1, got {n}")
    tris = []
    for i in range(n):
        for j in range(n - i):
            tris.append(((i, j), (i + 1, j), (i, j + 1)))
            if i + j <= n - 2:
                tris.append(((i + 1, j), (i + 1, j + 1), (i, j + 1)))
    ij = np.array(tris, np.float64)  # (n², 3, 2)
    return np.stack([(n - ij[..., 0] - ij[..., 1]) / n, ij[..., 0] / n, ij[..., 1] / n], axis=-1)


class _Soup:
    """Faces split into unshared sub-triangles; interpolates per-vertex data onto their corners."""

    def __init__(self, faces: NDArray[np.int64], n: int):
        self.faces = faces
        self.template = subdivision_template(n)
        self.n_sub = len(self.template)

    def interp(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """(n_vertices, d) -> (n_faces * n_sub * 3, d) values at the sub-triangle corners."""
        v = np.asarray(values, np.float64)[self.faces]  # (f, 3, d)
        out = np.einsum("scw,fwd->fscd", self.template, v)
        return out.reshape(-1, v.shape[-1])

    @property
    def triangles(self) -> NDArray[np.int64]:
        return np.arange(len(self.faces) * self.n_sub * 3, dtype=np.int64).reshape(-1, 3)


def _unit(x: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.where(n > 0, n, 1.0)


def _vertex_normals(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    p = vertices[faces]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # area weighted
    vn = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return _unit(vn)


def _check_sphere(sphere: Any, n_vertices: int, kind: str) -> NDArray[np.float64]:
    if sphere is None:
        raise PreconditionError(f"render: kind '{kind}' needs a parameterization (vertex attribute 'sphere'); "
                                "run spherical_parameterize first or pass --sphere")
    s = np.asarray(sphere, np.float64)
    if s.shape != (n_vertices, 3) or not np.isfinite(s).all():
        raise PreconditionError(f"render: 'sphere' must be finite ({n_vertices}, 3), got shape {s.shape}")
    return s


def _geometry(vertices, faces, sphere, on_sphere, soup: _Soup | None):
    """Points and shading normals of the drawn surface (model or unit sphere)."""
    if on_sphere:
        base = _unit(sphere)
        if soup is None:
            return base, base.copy()
        p = _unit(soup.interp(base))
        return p, p.copy()
    vn = _vertex_normals(vertices, faces)
    if soup is None:
        return vertices, vn
    return soup.interp(vertices), _unit(soup.interp(vn))


def _auto_subdivision(n_faces: int, target: int = 200_000) -> int:
    return int(np.clip(round(math.sqrt(target / max(n_faces, 1))), 1, 16))


def chessboard_scene(vertices, faces, sphere, *, count: int = 8, on_sphere: bool = False,
                     subdivision: int = 0) -> Scene:
    """Checker of ``count`` × ``2·count`` cells in (θ, φ) of ``sphere``, drawn on the model or the sphere.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    sphere : (n_vertices, 3) float64
        Sphere position of every vertex (normalised here).
    count : int
        Cells along θ (0..π); φ gets twice as many.
    on_sphere : bool
        Draw on the unit sphere instead of the model.
    subdivision : int
        Splits per face edge (each face becomes ``n²`` flat-coloured sub-triangles); 0 = choose so
        the scene has about 200k triangles (1..16).
    """
    n = subdivision or _auto_subdivision(len(faces))
    soup = _Soup(faces, n)
    s_corner = soup.interp(_unit(sphere)).reshape(-1, 3, 3)
    parity = checker_parity(s_corner.mean(axis=1), count)
    colors = np.repeat(np.asarray(CHECKER_COLORS, np.float64)[parity], 3, axis=0)
    pts, nrm = _geometry(vertices, faces, sphere, on_sphere, soup)
    return Scene(pts, soup.triangles, colors, nrm, info={"subdivision": n, "checker_count": count})


def normals_scene(vertices, faces, sphere=None, *, normals=None, on_sphere: bool = True) -> Scene:
    """The model's vertex normals as colours ``(N + 1) / 2``, on the sphere (default) or the model."""
    nrm_model = _unit(np.asarray(normals, np.float64)) if normals is not None else _vertex_normals(vertices, faces)
    colors = 0.5 * (nrm_model + 1.0)
    pts, nrm = _geometry(vertices, faces, sphere, on_sphere, None)
    return Scene(np.asarray(pts, np.float64), faces, colors, nrm)


def _per_face(vertices, faces, sphere, face_colors, on_sphere) -> Scene:
    soup = _Soup(faces, 1)
    pts, nrm = _geometry(vertices, faces, sphere, on_sphere, soup)
    return Scene(pts, soup.triangles, np.repeat(face_colors, 3, axis=0), nrm)


def area_scene(vertices, faces, sphere, *, on_sphere: bool = False, vmax: float | None = None) -> Scene:
    """Per-face log2 area ratio, diverging scale symmetric about 0 (±vmax, default the 98th percentile
    of |value| but at least 0.5, i.e. a factor √2)."""
    x = face_log_area_ratio(vertices, faces, sphere)
    finite = np.isfinite(x)
    if vmax is None:
        vmax = max(float(np.quantile(np.abs(x[finite]), 0.98)) if finite.any() else 0.0, 0.5)
    colors = apply_colormap(np.where(np.isnan(x), np.nan, np.clip(x, -vmax, vmax)), "diverging", -vmax, vmax)
    sc = _per_face(vertices, faces, sphere, colors, on_sphere)
    sc.colorbar = ColorBar("diverging", -vmax, vmax, "log2 area ratio (sphere / model)",
                           (f"{-vmax:+.2g}", "0", f"{vmax:+.2g}"))
    sc.info = {"vmin": -vmax, "vmax": vmax, "min": float(np.nanmin(x)) if finite.any() else float("nan"),
               "max": float(np.nanmax(x)) if finite.any() else float("nan")}
    return sc


def angle_scene(vertices, faces, sphere, *, on_sphere: bool = False, vmax: float | None = None) -> Scene:
    """Per-face mean corner-angle distortion in degrees, sequential scale 0..vmax (default the 98th
    percentile, at least 1°)."""
    x = face_angle_distortion(vertices, faces, sphere)
    finite = np.isfinite(x)
    if vmax is None:
        vmax = max(float(np.quantile(x[finite], 0.98)) if finite.any() else 0.0, 1.0)
    colors = apply_colormap(x, "sequential", 0.0, vmax)
    sc = _per_face(vertices, faces, sphere, colors, on_sphere)
    sc.colorbar = ColorBar("sequential", 0.0, vmax, "angle distortion (degrees)",
                           ("0", f"{vmax / 2:.3g}", f"{vmax:.3g}"))
    sc.info = {"vmin": 0.0, "vmax": vmax, "max": float(np.nanmax(x)) if finite.any() else float("nan")}
    return sc


def _edges(faces: NDArray[np.int64]) -> NDArray[np.int64]:
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def wireframe_scene(vertices, faces, sphere=None, *, on_sphere: bool = False) -> Scene:
    """Every edge as a dark line over a light grey surface."""
    pts, nrm = _geometry(vertices, faces, sphere, on_sphere, None)
    pts = np.asarray(pts, np.float64)
    e = _edges(faces)
    colors = np.tile(np.asarray(SURFACE_GREY), (len(pts), 1))
    return Scene(pts, faces, colors, nrm, lines=pts[e], line_width=1.0, info={"edges": len(e)})


def seam_scene(vertices, faces, sphere=None, *, seam=None, half_faces=None, half_vertices=None,
               on_sphere: bool = False) -> Scene:
    """Faces coloured by hemisphere (``half``: 0 north blue, 1 south orange), the cut in red.

    Cut edges are the edges between faces of different halves when a face ``half`` is known
    (or derived from the vertex ``half`` by majority), else edges whose two ends are ``seam`` vertices.
    """
    if half_faces is None and half_vertices is not None:
        hv = np.asarray(half_vertices).astype(np.int64)
        half_faces = (hv[faces].sum(axis=1) >= 2).astype(np.int64)
    if half_faces is None and seam is None:
        raise PreconditionError("render: kind 'seam' needs the vertex attribute 'seam' or the attribute 'half'; "
                                "run symmetry_split first")
    pts, nrm = _geometry(vertices, faces, sphere, on_sphere, _Soup(faces, 1))
    if half_faces is not None:
        hf = np.clip(np.asarray(half_faces).astype(np.int64), 0, 1)
        fc = np.asarray(NORTH_SOUTH, np.float64)[hf]
    else:
        fc = np.tile(np.asarray(SURFACE_GREY), (len(faces), 1))
    draw = np.asarray(sphere if on_sphere else vertices, np.float64)
    if on_sphere:
        draw = _unit(draw)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    face_of = np.tile(np.arange(len(faces)), 3)
    key = np.sort(e, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, face_of = key[order], face_of[order]
    same = (key[1:] == key[:-1]).all(axis=1)  # consecutive pair = the two faces of an interior edge
    a, b = face_of[:-1][same], face_of[1:][same]
    edge = key[:-1][same]
    if half_faces is not None:
        cut = edge[hf[a] != hf[b]]
    else:
        sv = np.asarray(seam).astype(bool)
        uniq = np.unique(key, axis=0)
        cut = uniq[sv[uniq[:, 0]] & sv[uniq[:, 1]]]
    sc = Scene(pts, np.arange(3 * len(faces), dtype=np.int64).reshape(-1, 3), np.repeat(fc, 3, axis=0), nrm,
               lines=draw[cut] if len(cut) else None, line_color=SEAM_RED, line_width=3.0,
               info={"cut_edges": int(len(cut))})
    return sc


def scene_for(kind: str, vertices, faces, *, sphere=None, vertex_attrs=None, face_attrs=None,
              on_sphere: bool | None = None, checker_count: int = 8) -> Scene:
    """Build the :class:`Scene` of one kind (see :data:`KINDS`) from arrays and attribute dicts.

    ``on_sphere=None`` picks the kind's default (the sphere for ``normals``, the model otherwise).
    """
    if kind not in KINDS:
        raise PreconditionError(f"render: kind = {kind!r}: must be one of {', '.join(KINDS)}")
    vertices = np.asarray(vertices, np.float64)
    faces = np.asarray(faces, np.int64)
    va = dict(vertex_attrs or {})
    fa = dict(face_attrs or {})
    if sphere is None and "sphere" in va:
        sphere = va["sphere"]
    if on_sphere is None:
        on_sphere = kind == "normals"
    if sphere is not None or kind in NEEDS_SPHERE or on_sphere:
        sphere = _check_sphere(sphere, len(vertices), kind)
    if kind == "chessboard":
        return chessboard_scene(vertices, faces, sphere, count=checker_count, on_sphere=on_sphere)
    if kind == "normals":
        return normals_scene(vertices, faces, sphere, normals=va.get("normal"), on_sphere=on_sphere)
    if kind == "area":
        return area_scene(vertices, faces, sphere, on_sphere=on_sphere)
    if kind == "angle":
        return angle_scene(vertices, faces, sphere, on_sphere=on_sphere)
    if kind == "wireframe":
        return wireframe_scene(vertices, faces, sphere, on_sphere=on_sphere)
    return seam_scene(vertices, faces, sphere, seam=va.get("seam"), half_faces=fa.get("half"),
                      half_vertices=va.get("half"), on_sphere=on_sphere)


# ------------------------------------------------------------------ camera
@dataclass(frozen=True)
class Camera:
    """A perspective camera: ``eye`` looks at ``center`` with ``up``; ``fov`` vertical, degrees."""

    eye: tuple[float, float, float]
    center: tuple[float, float, float]
    up: tuple[float, float, float]
    fov: float

    def basis(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        eye, center = np.asarray(self.eye), np.asarray(self.center)
        f = _unit(center - eye)
        r = _unit(np.cross(f, np.asarray(self.up)))
        return r, np.cross(r, f), f

    def project(self, points: NDArray[np.float64], width: int, height: int):
        """Pixel coordinates (x right, y down, pixel centres at +0.5) and view depth of ``points``."""
        r, u, f = self.basis()
        d = np.asarray(points, np.float64) - np.asarray(self.eye)
        z = d @ f
        focal = 0.5 * height / math.tan(math.radians(self.fov) / 2.0)
        zs = np.where(z > 1e-12, z, 1e-12)
        return 0.5 * width + focal * (d @ r) / zs, 0.5 * height - focal * (d @ u) / zs, z


def fit_camera(points: NDArray[np.float64], view: str = "front", *, aspect: float = 4 / 3,
               fov: float = 30.0, margin: float = 1.06) -> Camera:
    """A camera from ``view`` (see :data:`VIEWS`) whose frustum holds the bounding sphere of ``points``.

    Parameters
    ----------
    points : (n, 3) float64
    view : str
        A key of :data:`VIEWS`.
    aspect : float
        Width / height of the image.
    fov : float
        Vertical field of view in degrees.
    margin : float
        Extra room around the bounding sphere (1 = touching).
    """
    if view not in VIEWS:
        raise PreconditionError(f"render: view = {view!r}: must be one of {', '.join(VIEWS)}, all")
    p = np.asarray(points, np.float64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = float(np.linalg.norm(p - center, axis=1).max()) or 1.0
    half_v = math.radians(fov) / 2.0
    half = min(half_v, math.atan(math.tan(half_v) * aspect))
    dist = radius * margin / math.sin(half)
    direction, up = VIEWS[view]
    eye = center + dist * _unit(np.asarray(direction, np.float64))
    return Camera(tuple(eye.tolist()), tuple(center.tolist()), up, fov)


def shade(colors: NDArray[np.float64], normals: NDArray[np.float64], camera: Camera,
          ambient: float = 0.35) -> NDArray[np.float64]:
    """Bake a two-sided Lambert head light (slightly above-left of the eye) into ``colors``."""
    r, u, f = camera.basis()
    light = _unit(-f + 0.35 * u - 0.25 * r)
    lam = np.abs(np.asarray(normals, np.float64) @ light)
    return np.clip(colors * (ambient + (1.0 - ambient) * lam)[:, None], 0.0, 1.0)


# ------------------------------------------------------------------ backends
def _downsample(img: NDArray[np.float64], ss: int) -> NDArray[np.float64]:
    if ss == 1:
        return img
    h, w = img.shape[0] // ss, img.shape[1] // ss
    return img[: h * ss, : w * ss].reshape(h, ss, w, ss, -1).mean(axis=(1, 3))


class _Open3DBackend:
    name = "open3d"

    def __init__(self) -> None:
        from toolkit.open3d_support import o3d

        self.o3d = o3d()
        self.rendering = self.o3d.visualization.rendering
        self._renderer = None
        self._size: tuple[int, int] | None = None

    def _get(self, width: int, height: int):
        if self._size != (width, height):
            if self._renderer is not None:  # Open3D allows one renderer: release before making another
                self._renderer = None
                gc.collect()
            from toolkit.native import captured_fds

            with captured_fds((1, 2)):  # Filament prints its start-up banner natively
                r = self.rendering.OffscreenRenderer(width, height)
            r.scene.view.set_post_processing(False)  # no tone mapping: colours come out as given
            r.scene.set_background([*BACKGROUND, 1.0])
            self._renderer, self._size = r, (width, height)
        return self._renderer

    def draw(self, scene: Scene, colors: NDArray[np.float64], camera: Camera, width: int, height: int,
             ss: int, lines: NDArray[np.float64] | None) -> NDArray[np.float64]:
        o3d = self.o3d
        r = self._get(width, height)
        r.scene.clear_geometry()
        tm = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.array(scene.points, np.float64)),
                                       o3d.utility.Vector3iVector(np.array(scene.triangles, np.int32)))
        tm.vertex_colors = o3d.utility.Vector3dVector(np.array(colors, np.float64))
        mat = self.rendering.MaterialRecord()
        mat.shader = "defaultUnlit"
        r.scene.add_geometry("surface", tm, mat)
        if lines is not None and len(lines):
            ls = o3d.geometry.LineSet(
                o3d.utility.Vector3dVector(np.array(lines.reshape(-1, 3), np.float64)),
                o3d.utility.Vector2iVector(np.arange(2 * len(lines), dtype=np.int32).reshape(-1, 2)))
            ls.paint_uniform_color(list(scene.line_color))
            lm = self.rendering.MaterialRecord()
            lm.shader = "unlitLine"
            lm.line_width = float(scene.line_width * ss)
            r.scene.add_geometry("lines", ls, lm)
        r.setup_camera(float(camera.fov), np.asarray(camera.center, np.float32), np.asarray(camera.eye, np.float32),
                       np.asarray(camera.up, np.float32))
        img = np.asarray(r.render_to_image())
        return img[..., :3].astype(np.float64) / 255.0


class _SoftwareBackend:
    """Numpy z-buffer rasterizer: Gouraud-interpolated vertex colours, depth-tested lines."""

    name = "software"
    chunk = 3_000_000

    def draw(self, scene: Scene, colors: NDArray[np.float64], camera: Camera, width: int, height: int,
             ss: int, lines: NDArray[np.float64] | None) -> NDArray[np.float64]:
        img = np.empty((height, width, 3), np.float64)
        img[:] = BACKGROUND
        zbuf = np.full(height * width, np.inf)
        x, y, z = camera.project(scene.points, width, height)
        tri = np.asarray(scene.triangles, np.int64)
        tri = tri[(z[tri] > 1e-9).all(axis=1)]
        tx, ty = x[tri], y[tri]
        x0 = np.clip(np.ceil(tx.min(axis=1) - 0.5), 0, width).astype(np.int64)
        x1 = np.clip(np.floor(tx.max(axis=1) - 0.5), -1, width - 1).astype(np.int64)
        y0 = np.clip(np.ceil(ty.min(axis=1) - 0.5), 0, height).astype(np.int64)
        y1 = np.clip(np.floor(ty.max(axis=1) - 0.5), -1, height - 1).astype(np.int64)
        bw, bh = x1 - x0 + 1, y1 - y0 + 1
        area2 = (tx[:, 1] - tx[:, 0]) * (ty[:, 2] - ty[:, 0]) - (tx[:, 2] - tx[:, 0]) * (ty[:, 1] - ty[:, 0])
        keep = (bw > 0) & (bh > 0) & (np.abs(area2) > 1e-12)
        idx = np.nonzero(keep)[0]
        counts = (bw * bh)[idx]
        flat = img.reshape(-1, 3)
        start = 0
        while start < len(idx):
            csum = np.cumsum(counts[start:])
            stop = start + max(1, int(np.searchsorted(csum, self.chunk)))
            sel, cnt = idx[start:stop], counts[start:stop]
            t = np.repeat(sel, cnt)
            local = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            px = x0[t] + local % bw[t]
            py = y0[t] + local // bw[t]
            cx, cy = px + 0.5, py + 0.5
            X, Y = tx[t], ty[t]
            w0 = (X[:, 1] - cx) * (Y[:, 2] - cy) - (X[:, 2] - cx) * (Y[:, 1] - cy)
            w1 = (X[:, 2] - cx) * (Y[:, 0] - cy) - (X[:, 0] - cx) * (Y[:, 2] - cy)
            w2 = (X[:, 0] - cx) * (Y[:, 1] - cy) - (X[:, 1] - cx) * (Y[:, 0] - cy)
            a = area2[t]
            w = np.stack([w0, w1, w2], axis=1) / a[:, None]
            inside = (w >= -1e-9).all(axis=1)
            t, px, py, w = t[inside], px[inside], py[inside], w[inside]
            zc = z[tri[t]]
            depth = 1.0 / (w / zc).sum(axis=1)  # perspective-correct view depth
            pix = py * width + px
            order = np.lexsort((depth, pix))
            pix, depth, t, w = pix[order], depth[order], t[order], w[order]
            first = np.ones(len(pix), bool)
            first[1:] = pix[1:] != pix[:-1]
            pix, depth, t, w = pix[first], depth[first], t[first], w[first]
            win = depth < zbuf[pix]
            pix, depth, t, w = pix[win], depth[win], t[win], w[win]
            zbuf[pix] = depth
            flat[pix] = np.einsum("kc,kcd->kd", w, colors[tri[t]])
            start = stop
        if lines is not None and len(lines):
            self._lines(flat, zbuf, lines, scene, camera, width, height, ss)
        return img

    @staticmethod
    def _lines(flat, zbuf, lines, scene, camera, width, height, ss):
        a, b = lines[:, 0], lines[:, 1]
        ax, ay, _ = camera.project(a, width, height)
        bx, by, _ = camera.project(b, width, height)
        n = np.clip(np.ceil(np.hypot(bx - ax, by - ay)).astype(np.int64) + 1, 2, 4 * max(width, height))
        seg = np.repeat(np.arange(len(lines)), n)
        s = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n - 1, n)
        p = a[seg] + (b[seg] - a[seg]) * s[:, None]
        x, y, z = camera.project(p, width, height)
        radius = 0.5 * scene.line_width * ss
        r = int(math.ceil(radius))
        tol = 0.01 * float(np.linalg.norm(np.asarray(camera.eye) - np.asarray(camera.center)))
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                if dx * dx + dy * dy > max(radius, 0.5) ** 2 + 1e-9:
                    continue
                px = np.floor(x).astype(np.int64) + dx
                py = np.floor(y).astype(np.int64) + dy
                ok = (px >= 0) & (px < width) & (py >= 0) & (py < height) & (z > 0)
                pix = py[ok] * width + px[ok]
                vis = z[ok] <= zbuf[pix] + tol
                flat[pix[vis]] = scene.line_color


class Renderer:
    """Draws :class:`Scene` objects into RGB arrays with one backend, reused across frames.

    ``backend``: ``"open3d"`` (offscreen Filament, EGL surfaceless), ``"software"`` (numpy) or
    ``"auto"`` (Open3D if it can create a renderer, else software with a warning). The
    environment variable ``SYMSPHERE_RENDER_BACKEND`` overrides ``"auto"``.
    """

    def __init__(self, backend: str = "auto"):
        if backend == "auto":
            backend = os.environ.get("SYMSPHERE_RENDER_BACKEND", "auto")
        if backend not in ("auto", "open3d", "software"):
            raise PreconditionError(f"render: backend = {backend!r}: must be auto, open3d or software")
        self._backend: Any = None
        if backend in ("auto", "open3d"):
            try:
                b = _Open3DBackend()
                b._get(64, 48)
                self._backend = b
            except Exception as exc:  # MissingDependencyError, or EGL/Filament failing to start
                if backend == "open3d":
                    raise MissingDependencyError(f"render: Open3D offscreen rendering is unavailable "
                                                 f"({type(exc).__name__}: {exc})") from None
                warnings.warn(f"Open3D offscreen rendering unavailable ({type(exc).__name__}: {exc}); "
                              "using the numpy software rasterizer", RuntimeWarning, stacklevel=2)
        if self._backend is None:
            self._backend = _SoftwareBackend()
        self.frames = 0
        self.seconds = 0.0

    @property
    def name(self) -> str:
        return self._backend.name

    def draw(self, scene: Scene, camera: Camera, width: int, height: int, *, supersample: int = 2,
             shading: bool = True) -> NDArray[np.uint8]:
        """One frame: (height, width, 3) uint8, supersampled ``supersample``² times and box-filtered."""
        t0 = time.perf_counter()
        ss = max(1, int(supersample))
        colors = np.asarray(scene.colors, np.float64)
        if shading and scene.normals is not None:
            colors = shade(colors, scene.normals, camera)
        lines = None
        if scene.lines is not None and len(scene.lines):
            # lift the lines a little toward the eye so the surface does not hide them
            eye = np.asarray(camera.eye)
            radius = float(np.linalg.norm(eye - np.asarray(camera.center)))
            lines = scene.lines + 0.003 * radius * _unit(eye - scene.lines)
        img = self._backend.draw(scene, colors, camera, width * ss, height * ss, ss, lines)
        out = np.clip(np.rint(_downsample(img, ss) * 255.0), 0, 255).astype(np.uint8)
        self.frames += 1
        self.seconds += time.perf_counter() - t0
        return out


_RENDERERS: dict[str, Renderer] = {}


def get_renderer(backend: str = "auto") -> Renderer:
    """The process-wide :class:`Renderer` for ``backend`` (created on first use)."""
    if backend not in _RENDERERS:
        _RENDERERS[backend] = Renderer(backend)
    return _RENDERERS[backend]


# ------------------------------------------------------------------ colour bar, composition
def _font(size: int):
    try:
        from PIL import ImageFont
    except ImportError:
        return None
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def draw_colorbar(img: NDArray[np.uint8], bar: ColorBar, x0: int, width: int) -> NDArray[np.uint8]:
    """Draw a vertical colour bar (vmax at the top) with its ticks and label into columns
    ``[x0, x0 + width)`` of ``img`` (modified in place and returned). Text needs Pillow; without
    it the bar is drawn unlabelled."""
    h = img.shape[0]
    top, bottom = int(0.12 * h), int(0.88 * h)
    bw = max(6, width // 4)
    bx = x0 + max(2, width // 10)
    t = np.linspace(1.0, 0.0, bottom - top)
    colors = apply_colormap(bar.vmin + t * (bar.vmax - bar.vmin), bar.cmap, bar.vmin, bar.vmax)
    img[top:bottom, bx:bx + bw] = np.rint(colors[:, None, :] * 255).astype(np.uint8)
    img[top - 1:bottom + 1, [bx - 1, bx + bw]] = 0
    img[[top - 1, bottom], bx - 1:bx + bw + 1] = 0
    font = _font(max(10, h // 40))
    if font is None:
        return img
    from PIL import Image, ImageDraw

    pil = Image.fromarray(img)
    d = ImageDraw.Draw(pil)
    tx = bx + bw + 4
    lo, mid, hi = bar.ticks
    for text, yy in ((hi, top), (mid, (top + bottom) // 2), (lo, bottom)):
        d.text((tx, yy), text, fill=(0, 0, 0), font=font, anchor="lm")
    d.text((img.shape[1] - 3, max(2, top - 8)), bar.label, fill=(0, 0, 0), font=font, anchor="rb")
    img[:] = np.asarray(pil)
    return img


def render_scene(scene: Scene, *, view: str = "front", width: int = 800, height: int = 600,
                 renderer: Renderer | None = None, shading: bool = True, supersample: int = 2,
                 colorbar: bool = True) -> NDArray[np.uint8]:
    """Render one view (or ``"all"``: :data:`ALL_VIEWS` tiled 2 × 2) into (height, width, 3) uint8.

    With a colour bar the object is fitted into the middle ``width - 2·bar`` columns and the bar
    drawn into the free right margin, so every frame keeps the renderer's size (no re-creation).
    """
    if width < 16 or height < 16:
        raise PreconditionError(f"render: image size {width}x{height}: must be at least 16x16")
    renderer = renderer or get_renderer()
    has_bar = colorbar and scene.colorbar is not None
    bar_w = max(40, width // 7) if has_bar else 0
    if view == "all":
        tw, th = width // 2, height // 2
        out = np.empty((height, width, 3), np.uint8)
        out[:] = np.rint(np.asarray(BACKGROUND) * 255).astype(np.uint8)
        aspect = (width - 4 * bar_w) / height  # after the 2x reduction the right tile keeps bar_w free
        for k, v in enumerate(ALL_VIEWS):
            cam = fit_camera(scene.points, v, aspect=aspect)
            frame = renderer.draw(scene, cam, width, height, supersample=supersample, shading=shading)
            tile = frame[: th * 2, : tw * 2].reshape(th, 2, tw, 2, 3).mean(axis=(1, 3))
            r, c = divmod(k, 2)
            out[r * th:(r + 1) * th, c * tw:(c + 1) * tw] = np.rint(tile).astype(np.uint8)
    else:
        cam = fit_camera(scene.points, view, aspect=(width - 2 * bar_w) / height)
        out = renderer.draw(scene, cam, width, height, supersample=supersample, shading=shading)
    if has_bar:
        draw_colorbar(out, scene.colorbar, width - bar_w, bar_w)
    return out


def render_views(scene: Scene, views: tuple[str, ...], **kw: Any) -> dict[str, NDArray[np.uint8]]:
    """:func:`render_scene` for several views."""
    return {v: render_scene(scene, view=v, **kw) for v in views}


# ------------------------------------------------------------------ PNG
def encode_png(rgb: NDArray[np.uint8]) -> bytes:
    """8-bit RGB PNG bytes of a (height, width, 3) uint8 array (filter 0, zlib level 6)."""
    a = np.ascontiguousarray(rgb, np.uint8)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"`rgb` must be (height, width, 3) uint8, got {a.shape}")
    h, w = a.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), np.uint8), a.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def write_png(path: str, rgb: NDArray[np.uint8], *, force: bool = True) -> str:
    """Write ``rgb`` as a PNG atomically (temp file in the same folder, then ``os.replace``)."""
    from toolkit.io.atomic import check_output_path

    check_output_path(path, force)
    data = encode_png(rgb)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".render.", suffix=".tmp.png", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return os.path.abspath(path)


def read_png(path_or_bytes: str | bytes) -> NDArray[np.uint8]:
    """Read an 8-bit RGB/RGBA non-interlaced PNG into (height, width, 3) uint8 (alpha dropped).

    Handles every PNG row filter, so PNGs from other writers work too.
    """
    data = path_or_bytes if isinstance(path_or_bytes, bytes) else open(path_or_bytes, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    pos, idat, hdr = 8, [], None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat.append(body)
        pos += 12 + n
    if hdr is None:
        raise ValueError("PNG without IHDR")
    w, h, depth, ctype, _, _, interlace = hdr
    if depth != 8 or ctype not in (2, 6) or interlace:
        raise ValueError(f"unsupported PNG (bit depth {depth}, colour type {ctype}, interlace {interlace})")
    bpp = 3 if ctype == 2 else 4
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, 1 + w * bpp)
    out = np.zeros((h, w * bpp), np.int64)
    prev = np.zeros(w * bpp, np.int64)
    for r in range(h):
        f, line = raw[r, 0], raw[r, 1:].astype(np.int64)
        if f == 0:
            cur = line
        elif f == 2:
            cur = (line + prev) & 255
        else:
            cur = np.zeros_like(line)
            for i in range(len(line)):
                left = cur[i - bpp] if i >= bpp else 0
                up = prev[i]
                ul = prev[i - bpp] if i >= bpp else 0
                if f == 1:
                    pred = left
                elif f == 3:
                    pred = (left + up) >> 1
                else:
                    p = left + up - ul
                    pa, pb, pc = abs(p - left), abs(p - up), abs(p - ul)
                    pred = left if pa <= pb and pa <= pc else (up if pb <= pc else ul)
                cur[i] = (line[i] + pred) & 255
        out[r] = cur
        prev = cur
    return out.reshape(h, w, bpp)[..., :3].astype(np.uint8)
