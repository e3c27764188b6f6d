"""Render a picture of the mesh or its parameterization to a PNG (headless).

Kinds: ``chessboard`` (a checker in the sphere's polar coordinates (θ, φ), polar axis +y,
pulled back onto the model), ``normals`` (vertex normals as colours, usually on the sphere),
``area`` (per-face log2 area ratio sphere/model, diverging scale with a colour bar),
``angle`` (per-face corner-angle distortion in degrees, with a colour bar), ``wireframe``
(edges over a grey surface) and ``seam`` (faces coloured by ``half``, the cut in red).
``chessboard``, ``area`` and ``angle`` need the vertex attribute ``sphere``; ``seam`` needs
``seam`` or ``half``.

Rendering uses Open3D's offscreen renderer (one per process, reused) and falls back to a
numpy z-buffer rasterizer where Open3D cannot render (``backend`` in the report says which).
Shading is a head light baked into the vertex colours; ``shading = "flat"`` draws the exact
colours. The PNG is written atomically (temp file, then rename); the mesh passes through.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit import pictures
from toolkit.params import Bool, Choice, Int, Path
from toolkit.registry import FilterSpec

__all__ = ["render", "FILTER"]

VIEW_CHOICES = tuple(pictures.VIEWS) + ("all",)
SHADINGS = ("auto", "lit", "flat")
BACKENDS = ("auto", "open3d", "software")


def render(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    kind: str,
    sphere: NDArray[np.float64] | None = None,
    vertex_attrs: Mapping[str, Any] | None = None,
    face_attrs: Mapping[str, Any] | None = None,
    view: str = "front",
    width: int = 800,
    height: int = 600,
    on_sphere: bool | None = False,
    checker_count: int = 8,
    shading: str = "auto",
    backend: str = "auto",
) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """Render one picture of a mesh and, where the kind needs it, its spherical parameterization.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Model positions.
    faces : (n_faces, 3) int64
        Triangles, counter-clockwise seen from outside.
    kind : {'chessboard', 'normals', 'area', 'angle', 'wireframe', 'seam'}
        What to draw (see the module docstring).
    sphere : (n_vertices, 3) float64, optional
        Sphere position of every vertex; taken from ``vertex_attrs['sphere']`` when omitted.
    vertex_attrs, face_attrs : mapping, optional
        Attributes (``sphere``, ``normal``, ``seam``, ``half``) by name.
    view : {'front', 'back', 'left', 'right', 'top', 'bottom', 'iso', 'all'}
        Camera direction (+y up, +z toward the viewer); ``all`` tiles front/right/back/top 2 × 2.
    width, height : int
        Image size in pixels (>= 16).
    on_sphere : bool or None
        Draw on the unit sphere instead of the model (default False, as declared); None = the
        kind's default (sphere for ``normals``, model otherwise).
    checker_count : int
        Chessboard cells along θ ∈ [0, π]; φ gets twice as many.
    shading : {'auto', 'lit', 'flat'}
        Head-light shading; ``auto`` lights every kind but ``normals``.
    backend : {'auto', 'open3d', 'software'}
        Renderer (see :class:`toolkit.pictures.Renderer`).

    Returns
    -------
    image : (height, width, 3) uint8
        RGB, white background.
    info : dict
        ``backend``, ``seconds``, ``triangles``, and per-kind details (colour scale, cut edges...).

    Raises
    ------
    PreconditionError
        If the kind needs an attribute the input lacks, or a choice is unknown.
    MissingDependencyError
        If ``backend='open3d'`` and Open3D cannot render here.
    """
    from toolkit.errors import PreconditionError

    if shading not in SHADINGS:
        raise PreconditionError(f"render: shading = {shading!r}: must be one of {', '.join(SHADINGS)}")
    if view not in VIEW_CHOICES:
        raise PreconditionError(f"render: view = {view!r}: must be one of {', '.join(VIEW_CHOICES)}")
    t0 = time.perf_counter()
    scene = pictures.scene_for(
        kind,
        vertices,
        faces,
        sphere=sphere,
        vertex_attrs=vertex_attrs,
        face_attrs=face_attrs,
        on_sphere=on_sphere,
        checker_count=checker_count,
    )
    renderer = pictures.get_renderer(backend)
    lit = shading == "lit" or (shading == "auto" and kind != "normals")
    image = pictures.render_scene(scene, view=view, width=width, height=height, renderer=renderer, shading=lit)
    info = {"backend": renderer.name, "seconds": time.perf_counter() - t0, "triangles": int(len(scene.triangles)), **scene.info}
    return image, info


FILTER = FilterSpec(
    id="render",
    version=1,
    category="render",
    summary="Render a chessboard, normal, distortion, wireframe or seam picture to a PNG (headless).",
    params=(
        Choice(
            "kind",
            default="chessboard",
            choices=pictures.KINDS,
            doc="chessboard (checker in the sphere's (θ, φ) on the model), normals (as colours), area "
            "(log2 area ratio), angle (angle distortion, degrees), wireframe (edges), seam (the cut).",
        ),
        Choice(
            "view",
            default="front",
            choices=VIEW_CHOICES,
            doc="Camera direction (+y up, +z toward the viewer); all = front, right, back, top tiled 2 x 2.",
        ),
        Int("width", default=800, min=16, max=8192, doc="Image width in pixels."),
        Int("height", default=600, min=16, max=8192, doc="Image height in pixels."),
        Bool("on_sphere", default=False, doc="Draw on the unit sphere (the `sphere` attribute) instead of the model."),
        Path(
            "path",
            default="render.png",
            extensions=(".png",),
            doc="PNG file to write (temp file, then rename); relative to the graph file.",
        ),
        Int(
            "checker_count",
            default=8,
            min=1,
            max=256,
            doc="Chessboard cells along the polar angle θ (0..π); the azimuth φ gets twice as many.",
        ),
        Choice(
            "shading",
            default="auto",
            choices=SHADINGS,
            doc="Head-light shading: lit, flat (exact colours), auto (lit except kind normals).",
        ),
        Bool("force", default=False, doc="Replace an existing PNG."),
        Choice(
            "backend",
            default="auto",
            choices=BACKENDS,
            doc="Renderer: open3d (offscreen), software (pure NumPy), auto (open3d where it renders here).",
        ),
    ),
    report=("path", "kind", "view", "width", "height", "backend", "seconds", "triangles"),
    references=(
        "'A spherical parameterization approach based on symmetry analysis of triangular meshes': chessboard texture figures.",
    ),
    sink=True,
    writes=("path",),
    description=__doc__,
    example='[[node]]\nid = "picture"\ntype = "render"\ninputs = ["param"]\n'
    'params = { kind = "chessboard", view = "all", path = "out/spot_chessboard.png" }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    progress(0.0, f"rendering {p.kind}")
    image, info = render(
        mesh.vertices,
        mesh.faces,
        vertex_attrs=mesh.vertex_attrs,
        face_attrs=mesh.face_attrs,
        **p.kwargs("path", "force"),
    )
    path = pictures.write_png(p.path, image, force=p.force)
    return mesh, {"path": path, "kind": p.kind, "view": p.view, "width": p.width, "height": p.height, **info}
