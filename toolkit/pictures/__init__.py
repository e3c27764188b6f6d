"""Pictures of meshes and parameterizations: colour maps, per-kind scenes, cameras, backends, PNG output.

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

Modules: :mod:`~toolkit.pictures.colormaps` (palette, colour maps),
:mod:`~toolkit.pictures.scenes` (what each kind draws), :mod:`~toolkit.pictures.camera`
(views, head light), :mod:`~toolkit.pictures.open3d_backend` and
:mod:`~toolkit.pictures.software_backend` (drawing), :mod:`~toolkit.pictures.renderer`
(frames, tiling), :mod:`~toolkit.pictures.colorbar` (legend), :mod:`~toolkit.pictures.plots` (histograms and
scatter charts for the report) and :mod:`~toolkit.pictures.png`.
"""

from toolkit.pictures.camera import ALL_VIEWS, VIEWS, Camera, fit_camera, shade
from toolkit.pictures.colorbar import ColorBar, draw_colorbar
from toolkit.pictures.colormaps import BACKGROUND, CHECKER_COLORS, apply_colormap, diverging, sequential
from toolkit.pictures.plots import histogram, scatter
from toolkit.pictures.png import encode_png, read_png, write_png
from toolkit.pictures.renderer import Renderer, get_renderer, render_scene, render_views
from toolkit.pictures.scenes import (
    KINDS,
    NEEDS_SPHERE,
    Scene,
    angle_scene,
    area_scene,
    checker_parity,
    chessboard_scene,
    face_angle_distortion,
    face_log_area_ratio,
    normals_scene,
    scene_for,
    seam_scene,
    sphere_angles,
    subdivision_template,
    wireframe_scene,
)

__all__ = [
    "KINDS",
    "VIEWS",
    "ALL_VIEWS",
    "NEEDS_SPHERE",
    "BACKGROUND",
    "CHECKER_COLORS",
    "Camera",
    "ColorBar",
    "Scene",
    "Renderer",
    "diverging",
    "sequential",
    "apply_colormap",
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
    "fit_camera",
    "shade",
    "draw_colorbar",
    "render_scene",
    "render_views",
    "encode_png",
    "write_png",
    "read_png",
    "get_renderer",
    "histogram",
    "scatter",
]
