"""What each kind of picture draws: a :class:`Scene` of coloured triangles, lines and a legend.

Every scene is a pure function of the mesh arrays, the sphere positions and attributes; the
per-face distortion colours come from :mod:`toolkit.measures`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import PreconditionError
from toolkit.measures import corner_angles, face_area_ratio
from toolkit.pictures.colorbar import ColorBar
from toolkit.pictures.colormaps import CHECKER_COLORS, NORTH_SOUTH, SEAM_RED, SURFACE_GREY, apply_colormap
from toolkit.pictures.vectors import unit

__all__ = [
    "KINDS",
    "NEEDS_SPHERE",
    "Scene",
    "sphere_angles",
    "checker_parity",
    "face_log_area_ratio",
    "face_angle_distortion",
    "subdivision_template",
    "chessboard_scene",
    "normals_scene",
    "area_scene",
    "angle_scene",
    "wireframe_scene",
    "seam_scene",
    "scene_for",
]

KINDS = ("chessboard", "normals", "area", "angle", "wireframe", "seam")
NEEDS_SPHERE = frozenset({"chessboard", "area", "angle"})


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


def face_log_area_ratio(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per-face ``log2((A*/ΣA*) / (A/ΣA))``: A model areas, A* chord-triangle areas on the sphere.

    The ratio is :func:`toolkit.measures.face_area_ratio`, whose natural log gives the
    ``log_area_*`` statistics of :func:`toolkit.measures.distortion`.

    Returns
    -------
    (n_faces,) float64
        0 where the map keeps relative area; ±inf/NaN for degenerate faces.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log2(face_area_ratio(vertices, faces, sphere))


def face_angle_distortion(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], sphere: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Per-face mean ``|θ - θ*|`` over the three corners, in degrees (model vs sphere chord triangle).

    The corner angles are :func:`toolkit.measures.corner_angles`, as in the ``angle`` of
    :func:`toolkit.measures.distortion` (the mean of these over every corner, in radians).
    """
    d = np.abs(corner_angles(np.asarray(vertices, np.float64), faces) - corner_angles(np.asarray(sphere, np.float64), faces))
    return np.degrees(d.mean(axis=1))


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


def _vertex_normals(vertices: NDArray[np.float64], faces: NDArray[np.int64]) -> NDArray[np.float64]:
    p = vertices[faces]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])  # area weighted
    vn = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return unit(vn)


def _check_sphere(sphere: Any, n_vertices: int, kind: str) -> NDArray[np.float64]:
    if sphere is None:
        raise PreconditionError(
            f"render: kind '{kind}' needs a parameterization (vertex attribute 'sphere'); "
            "run spherical_parameterize first or pass --sphere"
        )
    s = np.asarray(sphere, np.float64)
    if s.shape != (n_vertices, 3) or not np.isfinite(s).all():
        raise PreconditionError(f"render: 'sphere' must be finite ({n_vertices}, 3), got shape {s.shape}")
    return s


def _geometry(vertices, faces, sphere, on_sphere, soup: _Soup | None):
    """Points and shading normals of the drawn surface (model or unit sphere)."""
    if on_sphere:
        base = unit(sphere)
        if soup is None:
            return base, base.copy()
        p = unit(soup.interp(base))
        return p, p.copy()
    vn = _vertex_normals(vertices, faces)
    if soup is None:
        return vertices, vn
    return soup.interp(vertices), unit(soup.interp(vn))


def _auto_subdivision(n_faces: int, target: int = 200_000) -> int:
    return int(np.clip(round(math.sqrt(target / max(n_faces, 1))), 1, 16))


def chessboard_scene(vertices, faces, sphere, *, count: int = 8, on_sphere: bool = False, subdivision: int = 0) -> Scene:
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
    s_corner = soup.interp(unit(sphere)).reshape(-1, 3, 3)
    parity = checker_parity(s_corner.mean(axis=1), count)
    colors = np.repeat(np.asarray(CHECKER_COLORS, np.float64)[parity], 3, axis=0)
    pts, nrm = _geometry(vertices, faces, sphere, on_sphere, soup)
    return Scene(pts, soup.triangles, colors, nrm, info={"subdivision": n, "checker_count": count})


def normals_scene(vertices, faces, sphere=None, *, normals=None, on_sphere: bool = True) -> Scene:
    """The model's vertex normals as colours ``(N + 1) / 2``, on the sphere (default) or the model."""
    nrm_model = unit(np.asarray(normals, np.float64)) if normals is not None else _vertex_normals(vertices, faces)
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
    sc.colorbar = ColorBar("diverging", -vmax, vmax, "log2 area ratio (sphere / model)", (f"{-vmax:+.2g}", "0", f"{vmax:+.2g}"))
    sc.info = {
        "vmin": -vmax,
        "vmax": vmax,
        "min": float(np.nanmin(x)) if finite.any() else float("nan"),
        "max": float(np.nanmax(x)) if finite.any() else float("nan"),
    }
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
    sc.colorbar = ColorBar("sequential", 0.0, vmax, "angle distortion (degrees)", ("0", f"{vmax / 2:.3g}", f"{vmax:.3g}"))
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


def seam_scene(vertices, faces, sphere=None, *, seam=None, half_faces=None, half_vertices=None, on_sphere: bool = False) -> Scene:
    """Faces coloured by hemisphere (``half``: 0 north blue, 1 south orange), the cut in red.

    Cut edges are the edges between faces of different halves when a face ``half`` is known
    (or derived from the vertex ``half`` by majority), else edges whose two ends are ``seam`` vertices.
    """
    if half_faces is None and half_vertices is not None:
        hv = np.asarray(half_vertices).astype(np.int64)
        half_faces = (hv[faces].sum(axis=1) >= 2).astype(np.int64)
    if half_faces is None and seam is None:
        raise PreconditionError(
            "render: kind 'seam' needs the vertex attribute 'seam' or the attribute 'half'; run symmetry_split first"
        )
    pts, nrm = _geometry(vertices, faces, sphere, on_sphere, _Soup(faces, 1))
    if half_faces is not None:
        hf = np.clip(np.asarray(half_faces).astype(np.int64), 0, 1)
        fc = np.asarray(NORTH_SOUTH, np.float64)[hf]
    else:
        fc = np.tile(np.asarray(SURFACE_GREY), (len(faces), 1))
    draw = np.asarray(sphere if on_sphere else vertices, np.float64)
    if on_sphere:
        draw = unit(draw)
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
    sc = Scene(
        pts,
        np.arange(3 * len(faces), dtype=np.int64).reshape(-1, 3),
        np.repeat(fc, 3, axis=0),
        nrm,
        lines=draw[cut] if len(cut) else None,
        line_color=SEAM_RED,
        line_width=3.0,
        info={"cut_edges": int(len(cut))},
    )
    return sc


def scene_for(
    kind: str,
    vertices,
    faces,
    *,
    sphere=None,
    vertex_attrs=None,
    face_attrs=None,
    on_sphere: bool | None = None,
    checker_count: int = 8,
) -> Scene:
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
    return seam_scene(
        vertices, faces, sphere, seam=va.get("seam"), half_faces=fa.get("half"), half_vertices=va.get("half"), on_sphere=on_sphere
    )
