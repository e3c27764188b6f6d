"""An interactive polyscope window of a mesh beside its spherical parameterization.

:func:`view` shows, side by side, the model, its sphere and (when given) a remesh and the mesh
rebuilt from a geometry image. Model and sphere carry the same quantities so a defect can be
found on one and located on the other: the (θ, φ) chessboard of the sphere, the log area ratio
and the angle distortion as smooth per-vertex quantities (and the angle error per corner; from
:mod:`toolkit.measures`, as in the report), the halves and the seam curve. With ``screenshot``
it draws one frame without a window through polyscope's EGL backend, so the viewer is testable
headless; where EGL cannot start, the same layout is drawn by :mod:`toolkit.pictures` (Open3D or
the software rasterizer) instead.

polyscope is an optional dependency (``pip install "symsphere[view]"``), imported only here.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import MissingDependencyError, ParamError, SymsphereError
from toolkit.mesh import Mesh

__all__ = ["view", "load_view_meshes", "corner_sphere_coords", "distortion_quantities", "SHOW", "layout_offsets", "front_camera"]

#: Quantities shown on the model and the sphere; the first one is enabled by default.
SHOW = ("checker", "area", "angle", "halves")

# Which polyscope backend this process initialised (polyscope can be initialised only once).
_PS_BACKEND: str | None = None


def _polyscope() -> Any:
    try:
        import polyscope
    except ImportError:
        raise MissingDependencyError('view needs polyscope, which is not installed; pip install "symsphere[view]"') from None
    return polyscope


def _init(ps: Any, headless: bool) -> str:
    """Initialise polyscope once: EGL without a window for screenshots, the default backend otherwise."""
    global _PS_BACKEND
    if _PS_BACKEND is None:
        backend = "openGL3_egl" if headless else "auto"
        ps.set_use_prefs_file(False)  # else polyscope leaves imgui.ini / .polyscope.ini in the working folder
        ps.init(backend)
        _PS_BACKEND = backend
    return _PS_BACKEND


def _quiet_failed_polyscope() -> None:
    """After a failed polyscope start its exit hook raises "has not been initialized" at interpreter
    exit, a second line after our one-line error; that report is dropped (any other still shows)."""
    previous = sys.unraisablehook

    def hook(unraisable: Any) -> None:
        if not (isinstance(unraisable.exc_value, RuntimeError) and "has not been initialized" in str(unraisable.exc_value)):
            previous(unraisable)

    sys.unraisablehook = hook


def corner_sphere_coords(sphere: NDArray[np.float64], faces: NDArray[np.int64], count: int) -> NDArray[np.float64]:
    """Per-corner (φ, θ) in checker cells, for polyscope's ``checker`` parameterization.

    θ (``count`` rows) and φ (``2·count`` columns) are those of :func:`toolkit.pictures.sphere_angles`,
    so the cells are the report's. φ is unwrapped within each face, so a face across the
    φ = 0 meridian does not sweep through every column.

    Returns
    -------
    (n_faces * 3, 2) float64
        Corner coordinates in face order, one cell = one unit.
    """
    from toolkit.pictures import sphere_angles

    theta, phi = sphere_angles(np.asarray(sphere, np.float64)[faces])  # (n_faces, 3) each
    low = phi < np.pi
    wraps = phi.max(axis=1, keepdims=True) - phi.min(axis=1, keepdims=True) > np.pi
    phi = np.where(wraps & low, phi + 2.0 * np.pi, phi)
    uv = np.stack([phi / (2.0 * np.pi) * 2 * count, theta / np.pi * count], axis=-1)
    return uv.reshape(-1, 2)


def layout_offsets(extents: list[NDArray[np.float64]], gap: float) -> list[float]:
    """x offsets that put boxes of the given (3,) extents in a row, ``gap`` apart (first at 0)."""
    out, x = [], 0.0
    for k, e in enumerate(extents):
        if k:
            x += extents[k - 1][0] / 2 + gap + e[0] / 2
        out.append(x)
    return out


def _read(mesh: Mesh | str) -> Mesh:
    from toolkit.io import read_mesh

    return mesh if isinstance(mesh, Mesh) else read_mesh(os.fspath(mesh))


def load_view_meshes(
    mesh: Mesh | str, sphere: Mesh | str | None = None, *, remesh: Mesh | str | None = None, gim: str | None = None
) -> dict[str, Mesh]:
    """The meshes :func:`view` shows: ``model`` (with ``sphere``), and ``remesh`` / ``gim`` when given.

    The model must be closed genus 0 and the sphere must come from it (the one-line
    :class:`~toolkit.errors.MeshValidationError` of ``param``); without ``sphere`` a ``sphere``
    attribute of the model is used, else the parameterization is computed.
    """
    from toolkit import registry
    from toolkit.app.inputs import PARAMETERIZE
    from toolkit.execute import run_filter
    from toolkit.validate import attach_sphere, require_closed_genus0

    where = os.path.basename(mesh) if isinstance(mesh, (str, os.PathLike)) else "mesh"
    model = _read(mesh)
    if sphere is None and "sphere" not in model.vertex_attrs:  # as `param` does, with its errors
        model, _ = run_filter(registry.get(PARAMETERIZE), [model], {}, where=where)
    else:  # as `remesh` / `gim --sphere` do
        require_closed_genus0(model, where)
        if sphere is not None:
            swhere = os.path.basename(sphere) if isinstance(sphere, (str, os.PathLike)) else "sphere"
            model = attach_sphere(model, _read(sphere), swhere)
        else:
            model = attach_sphere(model, model, where)
    out = {"model": model}
    if remesh is not None:
        out["remesh"] = _read(remesh)
    if gim is not None:
        out["gim"], _ = registry.get("geometry_image_read").run(path=os.path.abspath(os.fspath(gim)))
    return out


def _half_faces(m: Mesh) -> NDArray[np.int64] | None:
    if "half" in m.face_attrs:
        return np.asarray(m.face_attrs["half"]).astype(np.int64)
    if "half" in m.vertex_attrs:
        hv = np.asarray(m.vertex_attrs["half"]).astype(np.int64)
        return (hv[m.faces].sum(axis=1) >= 2).astype(np.int64)
    return None


def _seam_lines(m: Mesh, on_sphere: bool) -> NDArray[np.float64] | None:
    """The cut as (s, 2, 3) segments on the model or the sphere (None without ``half``/``seam``)."""
    from toolkit.pictures import seam_scene

    half = _half_faces(m)
    seam = m.vertex_attrs["seam"] if "seam" in m.vertex_attrs else None
    if half is None and seam is None:
        return None
    return seam_scene(m.vertices, m.faces, m.vertex_attrs["sphere"], seam=seam, half_faces=half, on_sphere=on_sphere).lines


def _placed(meshes: dict[str, Mesh]) -> list[tuple[str, Mesh, NDArray[np.float64], Any]]:
    """``(name, mesh, placed positions, place)`` for model, sphere, remesh and gim, in a row along x.

    ``place`` maps that item's own coordinates (model units; the unit sphere for ``sphere``)
    to the row, so the seam curves can be moved with their surface. The sphere is drawn at
    half the model's largest extent, centred like it.
    """
    model = meshes["model"]
    v = np.asarray(model.vertices, np.float64)
    lo, hi = v.min(axis=0), v.max(axis=0)
    center, size = (lo + hi) / 2, float((hi - lo).max()) or 1.0
    raw = [
        ("model", model, v, lambda p: p),
        (
            "sphere",
            model,
            np.asarray(model.vertex_attrs["sphere"], np.float64),
            lambda p: np.asarray(p, np.float64) * (size / 2) + center,
        ),
    ]
    raw += [(k, meshes[k], np.asarray(meshes[k].vertices, np.float64), lambda p: p) for k in ("remesh", "gim") if k in meshes]
    scaled = [(name, m, f(p), f) for name, m, p, f in raw]
    offsets = layout_offsets([p.max(axis=0) - p.min(axis=0) for _, _, p, _ in scaled], 0.25 * size)
    out = []
    for (name, m, p, f), dx in zip(scaled, offsets):
        shift = np.array([dx, 0.0, 0.0]) + center - (p.max(axis=0) + p.min(axis=0)) / 2
        out.append((name, m, p + shift, lambda q, f=f, shift=shift: f(q) + shift))
    return out


def distortion_quantities(model: Mesh) -> dict[str, NDArray[np.float64]]:
    """The area and angle distortion of ``model``'s ``sphere`` as quantities polyscope draws smoothly.

    Per face the measures jump from face to face; spread onto the vertices (and kept per corner)
    polyscope interpolates them across the surface, so a region of distortion reads as one
    shape on the model and on the sphere. The measures are those of the report:
    :func:`toolkit.measures.corner_angles` and the normalised area ratio of
    :func:`toolkit.measures.face_area_ratio`, here of each vertex's share of the area.

    Returns
    -------
    dict
        ``area`` (n_vertices,) float64: ``log2((A*_v/ΣA*) / (A_v/ΣA))`` with ``A_v`` a third of the
        area of the faces around vertex v (model) and ``A*_v`` the same on the chord triangles
        of the sphere (0 where the map keeps relative area, 0 for a vertex in no face);
        ``angle`` (n_vertices,) float64: the mean ``|θ - θ*|`` of the corners at each vertex, in
        degrees; ``angle_corners`` (n_faces · 3,) float64: ``|θ - θ*|`` of every corner in degrees,
        in face order (polyscope's ``defined_on="corners"``).
    """
    from toolkit.measures import corner_angles
    from toolkit.triangles import triangle_areas

    v = np.asarray(model.vertices, np.float64)
    s = np.asarray(model.vertex_attrs["sphere"], np.float64)
    faces = np.asarray(model.faces, np.int64)
    n = len(v)
    corners = faces.reshape(-1)
    share = np.bincount(corners, weights=np.repeat(triangle_areas(v, faces), 3), minlength=n) / 3.0
    share_s = np.bincount(corners, weights=np.repeat(triangle_areas(s, faces), 3), minlength=n) / 3.0
    with np.errstate(divide="ignore", invalid="ignore"):
        area = np.log2((share_s / share_s.sum()) / (share / share.sum()))
    error = np.degrees(np.abs(corner_angles(v, faces) - corner_angles(s, faces))).reshape(-1)
    count = np.bincount(corners, minlength=n)
    angle = np.bincount(corners, weights=error, minlength=n) / np.maximum(count, 1)
    return {"area": np.nan_to_num(area, nan=0.0, posinf=0.0, neginf=0.0), "angle": angle, "angle_corners": error}


def _show_polyscope(ps: Any, meshes: dict[str, Mesh], show: str, checker_count: int, aspect: float) -> None:
    """Register every structure and quantity (the ``show`` quantity enabled) and frame them all."""
    ps.remove_all_structures()
    ps.set_ground_plane_mode("none")
    model = meshes["model"]
    q = distortion_quantities(model)
    amax = float(np.percentile(np.abs(q["area"]), 98)) or 1.0
    uv = corner_sphere_coords(model.vertex_attrs["sphere"], model.faces, checker_count)
    half = _half_faces(model)
    placed = _placed(meshes)
    for name, m, pts, place in placed:
        sm = ps.register_surface_mesh(name, pts, np.asarray(m.faces), smooth_shade=name == "sphere")
        if name not in ("model", "sphere"):
            sm.set_edge_width(1.0)
            if "color" in m.vertex_attrs:
                sm.add_color_quantity("color", np.clip(np.asarray(m.vertex_attrs["color"], np.float64), 0, 1), enabled=True)
            continue
        sm.add_parameterization_quantity(
            "checker (θ, φ)",
            uv,
            defined_on="corners",
            coords_type="world",
            viz_style="checker",
            checker_size=1.0,
            enabled=show == "checker",
        )
        sm.add_scalar_quantity(
            "log2 area ratio", q["area"], defined_on="vertices", cmap="coolwarm", vminmax=(-amax, amax), enabled=show == "area"
        )
        sm.add_scalar_quantity(
            "angle distortion (degrees)", q["angle"], defined_on="vertices", cmap="viridis", enabled=show == "angle"
        )
        sm.add_scalar_quantity(
            "angle distortion per corner (degrees)", q["angle_corners"], defined_on="corners", cmap="viridis", enabled=False
        )
        if half is not None:
            sm.add_scalar_quantity("half", half, defined_on="faces", datatype="categorical", enabled=show == "halves")
        lines = _seam_lines(model, on_sphere=name == "sphere")
        if lines is not None and len(lines):
            seg = place(lines.reshape(-1, 3))
            ps.register_curve_network(
                f"seam ({name})", seg, np.arange(len(seg)).reshape(-1, 2), radius=0.003, color=(0.85, 0.1, 0.1)
            )
    allp = np.concatenate([pts for _, _, pts, _ in placed])
    eye, target = front_camera(allp.min(axis=0), allp.max(axis=0), aspect)
    ps.look_at(tuple(eye), tuple(target))


def front_camera(
    lo: NDArray[np.float64], hi: NDArray[np.float64], aspect: float, fov_deg: float = 45.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eye and target of a camera on +z that frames the box ``lo``..``hi`` (polyscope's vertical field of view).

    polyscope's home view fits the scene's length scale, which crops a wide row of meshes;
    this fits the row's width and height with a margin.
    """
    center = (lo + hi) / 2
    w, h, depth = hi - lo
    half_v = np.radians(fov_deg) / 2
    half_h = np.arctan(np.tan(half_v) * aspect)
    dist = 1.1 * max(w / 2 / np.tan(half_h), h / 2 / np.tan(half_v)) + depth / 2
    return center + np.array([0.0, 0.0, dist]), center


def _fallback_frame(
    meshes: dict[str, Mesh], show: str, width: int, height: int, checker_count: int, backend: str
) -> NDArray[np.uint8]:
    """The same row drawn by :mod:`toolkit.pictures`: one tile per item, side by side."""
    from toolkit import pictures as R

    kind = {"checker": "chessboard", "halves": "seam"}.get(show, show)
    model = meshes["model"]
    if kind == "seam" and _seam_lines(model, False) is None:
        kind = "chessboard"
    renderer = R.get_renderer(backend)
    items = [("model", model, False), ("sphere", model, True)]
    items += [(k, meshes[k], None) for k in ("remesh", "gim") if k in meshes]
    tile_w = max(16, width // len(items))
    tiles = []
    for _, m, on_sphere in items:
        if on_sphere is None:
            scene = R.scene_for("wireframe", m.vertices, m.faces)
        else:
            scene = R.scene_for(
                kind,
                m.vertices,
                m.faces,
                vertex_attrs=m.vertex_attrs,
                face_attrs=m.face_attrs,
                on_sphere=on_sphere,
                checker_count=checker_count,
            )
        tiles.append(
            R.render_scene(scene, view="front", width=tile_w, height=height, renderer=renderer, colorbar=on_sphere is True)
        )
    return np.concatenate(tiles, axis=1)


def view(
    mesh: Mesh | str,
    sphere: Mesh | str | None = None,
    *,
    remesh: Mesh | str | None = None,
    gim: str | None = None,
    screenshot: str | None = None,
    show: str = "checker",
    width: int = 1280,
    height: int = 640,
    checker_count: int = 8,
    backend: str = "auto",
    force: bool = True,
) -> dict[str, Any]:
    """Show ``mesh`` and its parameterization in a polyscope window, or write one frame to ``screenshot``.

    Parameters
    ----------
    mesh : Mesh or path
        Closed genus-0 model (a ``sphere`` vertex attribute is used when ``sphere`` is None;
        without either the parameterization is computed).
    sphere : Mesh or path, optional
        A ``param`` output of this mesh (same faces).
    remesh : Mesh or path, optional
        A remesh (``remesh_uniform`` output), drawn with its edges.
    gim : path, optional
        A geometry image EXR; its rebuilt mesh is drawn.
    screenshot : path, optional
        Write a PNG of ``width`` × ``height`` pixels instead of opening a window.
    show : {"checker", "area", "angle", "halves"}
        The quantity enabled first (every one is in the window's menu).
    backend : {"auto", "polyscope", "pictures"}
        For screenshots: polyscope on EGL (``auto`` falls back to :mod:`toolkit.pictures` when
        EGL cannot start), or :mod:`toolkit.pictures` directly. A window always needs polyscope.

    Returns
    -------
    dict
        ``backend`` (what drew it), ``structures`` (names shown), ``screenshot`` (path or None),
        ``note`` (why a fallback was taken, or "").

    Raises
    ------
    MissingDependencyError
        polyscope is needed but not installed (the message says how to install it).
    MeshValidationError
        The mesh is not closed genus 0, or the sphere does not come from it.
    """
    if show not in SHOW:
        raise ParamError(f"view: show = {show!r}: must be one of {', '.join(SHOW)}")
    if backend not in ("auto", "polyscope", "pictures"):
        raise ParamError(f"view: backend = {backend!r}: must be auto, polyscope or pictures")
    if screenshot is None and backend == "pictures":
        raise ParamError("view: backend 'pictures' draws screenshots only; pass a screenshot path")
    if screenshot is not None:
        from toolkit.io.atomic import check_output_path

        if not os.fspath(screenshot).lower().endswith(".png"):
            raise ParamError(f"{screenshot}: the screenshot must be a .png file")
        check_output_path(os.fspath(screenshot), force)
        from toolkit.pictures.renderer import check_frame

        pictures = backend == "pictures"  # polyscope draws one pixel per pixel, the fallback supersamples
        check_frame(width, height, supersample=2 if pictures else 1, backend="open3d" if pictures else "polyscope", what="view")
    ps = _polyscope() if backend != "pictures" else None
    meshes = load_view_meshes(mesh, sphere, remesh=remesh, gim=gim)
    names = [name for name, *_ in _placed(meshes)]
    note = ""
    if screenshot is None:
        if _PS_BACKEND == "openGL3_egl":
            raise SymsphereError(
                "view: this process already drew a screenshot without a window (EGL); polyscope cannot open a window after that"
            )
        if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            # Checked first: a failed polyscope init also prints its own errors at exit.
            raise SymsphereError(
                "view: no display to open a window on (DISPLAY is not set); pass --screenshot OUT.png to draw without one"
            )
        try:
            _init(ps, headless=False)
        except Exception as exc:  # no display: polyscope raises a plain RuntimeError
            _quiet_failed_polyscope()
            why = " ".join(str(exc).replace("[polyscope]", "").replace("[EXCEPTION]", "").split()).split(".")[0]
            where = os.environ.get("WAYLAND_DISPLAY") or os.environ.get("DISPLAY") or ""
            raise SymsphereError(
                f"view: cannot open a window on display {where!r} ({why}); pass --screenshot OUT.png to draw without one"
            ) from None
        _show_polyscope(ps, meshes, show, checker_count, 2.0)
        ps.show()
        return {"backend": "polyscope", "structures": names, "screenshot": None, "note": note}
    if ps is not None:
        try:
            _init(ps, headless=True)
        except Exception as exc:  # no EGL device here: polyscope raises a plain RuntimeError
            if backend == "polyscope":
                raise MissingDependencyError(f"view: polyscope's EGL backend cannot start ({exc})") from None
            note = f"polyscope EGL unavailable ({' '.join(str(exc).split())}); drawn with toolkit.pictures"
            ps = None
    from toolkit.pictures import read_png, write_png

    if ps is not None:
        ps.set_window_size(width, height)
        _show_polyscope(ps, meshes, show, checker_count, width / height)
        data = ps.screenshot_to_buffer(transparent_bg=False)
        rgb = np.ascontiguousarray(np.asarray(data)[..., :3], dtype=np.uint8)
        write_png(os.fspath(screenshot), rgb, force=True)
        drew = "polyscope (openGL3_egl)"
    else:
        img = _fallback_frame(meshes, show, width, height, checker_count, "auto")
        write_png(os.fspath(screenshot), img, force=True)
        drew = "toolkit.pictures"
    from toolkit.io.atomic import staged_path

    read_png(staged_path(os.fspath(screenshot)))  # what was written decodes (still under its temporary name)
    return {"backend": drew, "structures": names, "screenshot": os.fspath(screenshot), "note": note}
