"""The mesh-level calls of :mod:`symsphere`: parameterize, check, repair, remesh, geometry images, pictures.

Each function does what one ``symsphere`` command does, on a mesh held in memory or a path,
through the same filters (reached by id through :mod:`toolkit.registry`) with the same checks
and the same one-line :mod:`toolkit.errors` exceptions; it returns the result instead of
writing a file. Results come back in the input's kind (:mod:`symsphere._convert`).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from symsphere._convert import KINDS, Source, as_mesh, to_kind
from toolkit import registry
from toolkit.app.commands.gim import FILTER as GIM
from toolkit.app.commands.gim import RETRY_BALANCE, keep_better, no_size_meets
from toolkit.app.commands.remesh import ADAPTIVE, UNIFORM, unmet_bound
from toolkit.app.inputs import PARAMETERIZE, SAMPLED_PURPOSE
from toolkit.errors import MeshValidationError, ParamError
from toolkit.execute import run_filter
from toolkit.io.atomic import all_or_nothing
from toolkit.mesh import Mesh

__all__ = [
    "SphereMap",
    "GeometryImage",
    "parameterize",
    "check",
    "repair",
    "remesh",
    "geometry_image",
    "mesh_from_image",
    "render",
]

Progress = Callable[[float, str], None]

_TRIMESH_HINT = (
    "; trimesh.load() splits the vertices at UV seams and merges others by default: load with "
    "process=False, maintain_order=True to keep the file's vertices"
)


@contextlib.contextmanager
def _progress(progress: Progress | bool | None, label: str) -> Iterator[Progress | None]:
    """``progress`` as a filter callback: ``True`` shows the command's progress on stderr under ``label``."""
    if progress is True:
        from toolkit.app.progress import StageProgress

        with StageProgress(label) as bar:
            yield bar
    else:
        yield progress or None


def _given(**params: Any) -> dict[str, Any]:
    return {k: v for k, v in params.items() if v is not None}


def _check_trimesh(surface: Mesh, source: Source, where: str) -> None:
    """A trimesh that is not closed: the open boundary first, and how to load the file's own vertices.

    ``trimesh.load`` by default splits vertices along UV seams (and merges others), which opens a
    closed file into pieces; the message names the boundary rather than the pieces it makes.
    """
    if source.kind != "trimesh":
        return
    from toolkit.validate import problems, topology

    found = problems(topology(surface))
    boundary = [p for p in found if p.startswith("not closed")]
    if boundary:
        others = len(found) - 1
        more = f" (and {others} more problem{'s' if others > 1 else ''})" if others else ""
        raise MeshValidationError(f"{where}: {boundary[0]}{more}{_TRIMESH_HINT}")


class SphereMap:
    """A spherical parameterization: the sphere position of every input vertex, its measures and report.

    Made by :func:`parameterize`. Vertex ``i`` of :attr:`sphere` is vertex ``i`` of the input.

    Attributes
    ----------
    sphere : (n_vertices, 3) float64 ndarray
        Unit vectors, read-only, in the input's vertex order.
    measures : dict
        The final distortion measures (``angle``, ``area``, ``flips``, ``stretch_l2``,
        ``solid_angle_ratio``, ...; :func:`toolkit.measures.distortion`).
    report : dict
        The filter's whole report (stages, parameters, seconds, notes).
    mesh : toolkit.mesh.Mesh
        The input surface carrying ``sphere``, ``half`` and ``seam``.

    Examples
    --------
    >>> import symsphere
    >>> s = symsphere.parameterize("examples/spot.obj")
    >>> s.sphere.shape, s.measures["flips"]
    ((2930, 3), 0)
    >>> r = s.remesh(level=3)        # a toolkit Mesh, as the input was a path
    """

    def __init__(self, mesh: Mesh, report: dict[str, Any], source: Source) -> None:
        self.mesh = mesh
        self.report = report
        self.source = source

    @property
    def sphere(self) -> np.ndarray:
        return self.mesh.vertex_attrs["sphere"]

    @property
    def measures(self) -> dict[str, Any]:
        return self.report.get("final", {})

    @property
    def faces(self) -> np.ndarray:
        return self.mesh.faces

    def remesh(self, *, level: int | None = None, error: float | str | None = None, **params: Any) -> Any:
        """:func:`remesh` of this map (no new parameterization); same parameters and result."""
        return remesh(self, level=level, error=error, **params)

    def geometry_image(self, *, size: int | None = None, error: float | str | None = None, **params: Any) -> GeometryImage:
        """:func:`geometry_image` of this map (no new parameterization); same parameters and result."""
        return geometry_image(self, size=size, error=error, **params)

    def sphere_mesh(self) -> Any:
        """The sphere as a mesh in the input's kind: sphere positions as vertices, the input's faces."""
        from toolkit.app.inputs import sphere_mesh

        return to_kind(sphere_mesh(self.mesh), self.source.kind, ("surface",))

    def save(self, path: str | os.PathLike, *, force: bool = False) -> str:
        """Write the map as ``symsphere param -o`` does: sphere positions as vertices, the input's faces.

        A PLY keeps ``half`` / ``seam`` and the input positions as ``surface``. Never replaces the
        input file; an existing file only with ``force``. Returns the path written.

        Examples
        --------
        >>> s.save("out/spot_sphere.ply", force=True)   # doctest: +SKIP
        """
        from toolkit.app.inputs import sphere_mesh
        from toolkit.io import write_mesh
        from toolkit.io.paths import check_outputs

        check_outputs({"path": os.fspath(path)}, [self.source.path], force=force)
        return write_mesh(sphere_mesh(self.mesh), os.fspath(path), force=force)

    def __repr__(self) -> str:
        m = self.measures
        return (
            f"SphereMap({self.mesh.n_vertices} vertices, {self.mesh.n_faces} faces, flips {m.get('flips')}, "
            f"angle {m.get('angle', float('nan')):.3f}, area {m.get('area', float('nan')):.3f})"
        )


class GeometryImage:
    """An octahedral geometry image in memory, with the mesh rebuilt from it; made by :func:`geometry_image`.

    Attributes
    ----------
    image : (n, n, C) float32 ndarray
        The image; ``n = 2^k + 1``.
    channels : list of C str
        Channel names (``P.X P.Y P.Z N.X N.Y N.Z`` [``color.R color.G color.B``]).
    size : int
        ``n``.
    report : dict
        The filter's report: ``error`` and ``error_pct`` (measured two-sided Hausdorff distance),
        ``error_met``, ``psnr``, ``tried_sizes``, ...; ``retry`` when the map was redone.
    mesh
        The rebuilt closed mesh, ``(n - 1)² + 2`` vertices, in the input's kind.

    Examples
    --------
    >>> g = symsphere.geometry_image("examples/spot.obj", size=65)   # doctest: +SKIP
    >>> g.image.shape, g.save("out/spot.exr", force=True)             # doctest: +SKIP
    """

    def __init__(
        self, rebuilt: Mesh, report: dict[str, Any], source: Source, parameterization: dict[str, Any] | None = None
    ) -> None:
        self._rebuilt = rebuilt
        self.report = report
        self.source = source
        self.parameterization = parameterization

    @property
    def image(self) -> np.ndarray:
        return self._rebuilt.meta["geometry_image"]["array"]

    @property
    def channels(self) -> list[str]:
        return list(self._rebuilt.meta["geometry_image"]["channels"])

    @property
    def size(self) -> int:
        return int(self.image.shape[0])

    @property
    def mesh(self) -> Any:
        return to_kind(self._rebuilt, self.source.kind, ("sphere", "normal"))

    @all_or_nothing
    def save(self, path: str | os.PathLike, *, preview: str | os.PathLike | None = None, force: bool = False) -> str:
        """Write the image as ``symsphere gim -o`` does (EXR, named channels and metadata), and a PNG preview.

        Never replaces the input file; existing files only with ``force``. Returns the EXR path.
        """
        from toolkit.io.paths import check_outputs

        path = os.path.abspath(os.fspath(path))
        check_outputs(
            {"path": path, "preview": preview},
            [self.source.path],
            force=force,
            extensions={"path": (".exr",), "preview": (".png",)},
        )
        _, written = registry.get("geometry_image_write").run(self._rebuilt, path=path, force=force)
        self.report["path"] = written["path"]  # as `symsphere gim --report` records it; view(gim=...) draws it
        if preview:
            from geometryimage.preview import write_normal_preview

            write_normal_preview(self._rebuilt.meta["geometry_image"], os.fspath(preview))
        return written["path"]

    def __repr__(self) -> str:
        return f"GeometryImage({self.size}x{self.size}, error {self.report.get('error_pct', float('nan')):.3f}%)"


# ------------------------------------------------------------------------- functions
def parameterize(
    mesh: Any, *, balance: float | None = None, method: str | None = None, progress: Progress | bool | None = None, **params: Any
) -> SphereMap:
    """Map a closed genus-0 mesh bijectively onto the unit sphere (``symsphere param``).

    Parameters
    ----------
    mesh : path, (V, F) arrays, Mesh, trimesh.Trimesh, open3d TriangleMesh, pymeshlab Mesh or MeshSet
        The surface: ``V`` (n_vertices, 3), ``F`` (n_faces, 3), closed, manifold, genus 0, outward.
    balance : float in [0, 1], optional
        0 the conformal end, 1 the area-preserving end (default: the filter's).
    method : {'symsphere', 'paper'}, optional
        ``'paper'`` runs the paper's literal pipeline (default: the filter's).
    progress : callable or bool, optional
        ``progress(fraction, stage)`` per stage; ``True`` shows the command's progress on stderr.
    **params
        Other parameters of ``spherical_parameterize`` (``split_mode``, ``relax_iterations``, ...).

    Returns
    -------
    SphereMap
        ``.sphere`` (n_vertices, 3) in the input's vertex order, ``.measures`` (``flips`` is 0).

    Raises
    ------
    MeshValidationError
        Not closed (naming the boundary), not manifold, not genus 0, inward: the CLI's message.
    ParamError
        A parameter out of its bounds.

    Examples
    --------
    >>> import symsphere, trimesh
    >>> m = trimesh.load("examples/spot.obj", process=False, maintain_order=True)
    >>> s = symsphere.parameterize(m, balance=0.3)
    >>> s.measures["flips"]
    0
    """
    surface, source = as_mesh(mesh)
    written = _given(balance=balance, method=method, **params)
    registry.get(PARAMETERIZE).check_params(dict(written), "param")
    _check_trimesh(surface, source, f"{source.where}: input 'mesh'")
    with _progress(progress, f"{source.where}: param") as callback:
        out, report = run_filter(registry.get(PARAMETERIZE), [surface], written, where=source.where, progress=callback)
    return SphereMap(out, report, source)


def _with_sphere(
    mesh_or_map: Any,
    sphere: Any = None,
    *,
    compute: bool = True,
    require: bool = True,
    progress: Progress | None = None,
    **params: Any,
) -> tuple[Mesh, Source, dict[str, Any] | None]:
    """The surface carrying ``sphere``, its source and the parameterization's report (None when not computed here).

    The sphere comes from a :class:`SphereMap`, from ``sphere`` (a ``param`` output file, an (n, 3)
    array or a SphereMap of this mesh), from a ``sphere`` attribute of a Mesh, or is computed
    (``compute``; otherwise the mesh is returned without one). ``require``: a given sphere needs a
    closed genus-0 surface (as ``remesh`` / ``gim --sphere`` check; ``render`` does not).
    """
    from toolkit.io import read_mesh
    from toolkit.validate import attach_sphere, require_closed_genus0

    if isinstance(mesh_or_map, SphereMap):
        if sphere is not None:
            raise ParamError("sphere: a SphereMap already carries its sphere; give one or the other")
        return mesh_or_map.mesh, mesh_or_map.source, mesh_or_map.report
    surface, source = as_mesh(mesh_or_map)
    if sphere is not None:
        if require:
            _check_trimesh(surface, source, source.where)
            require_closed_genus0(surface, source.where)
        if isinstance(sphere, (str, os.PathLike)):
            other = read_mesh(os.fspath(sphere))
            where = os.path.basename(os.fspath(sphere)) if require else os.fspath(sphere)
        elif isinstance(sphere, SphereMap):
            other, where = sphere.mesh, "sphere"
        else:
            positions, where = np.asarray(sphere, np.float64), "sphere"
            if positions.ndim != 2 or positions.shape != surface.vertices.shape:
                raise MeshValidationError(
                    f"sphere: positions of shape {positions.shape}, but the mesh has "
                    f"{surface.n_vertices} vertices; the sphere must come from this mesh"
                )
            other = Mesh(positions, surface.faces)
        return attach_sphere(surface, other, where), source, None
    if "sphere" in surface.vertex_attrs:
        if require:
            require_closed_genus0(surface, source.where)
        return attach_sphere(surface, surface, source.where), source, None
    if not compute:
        return surface, source, None
    _check_trimesh(surface, source, f"{source.where}: input 'mesh'")
    out, report = run_filter(registry.get(PARAMETERIZE), [surface], _given(**params), where=source.where, progress=progress)
    return out, source, report


def check(mesh: Any, *, open3d: bool = False) -> dict[str, Any]:
    """Is the mesh closed, manifold, outward genus 0? (``symsphere check --json``)

    Parameters
    ----------
    mesh : path, (V, F) arrays or any supported mesh object
    open3d : bool
        Also run Open3D's manifold and orientability checks.

    Returns
    -------
    dict
        ``ok`` (bool), ``problems`` (the CLI's one-line descriptions, empty when ok),
        ``topology`` (counts: vertices, faces, boundary edges and loops, non-manifold edges,
        genus, signed volume, ...), ``file`` for a path, ``open3d`` when asked.

    Raises
    ------
    MeshIOError
        A file that cannot be read.

    Examples
    --------
    >>> import numpy as np, symsphere
    >>> V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    >>> symsphere.check((V, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))["ok"]
    True
    """
    from toolkit.validate import open3d_topology, problems, topology

    surface, source = as_mesh(mesh)
    t = topology(surface)
    found = problems(t)
    record: dict[str, Any] = {"file": source.path, "ok": not found, "problems": found, "topology": t.as_dict()}
    if source.path is None:
        del record["file"]
    if open3d:
        record["open3d"] = open3d_topology(surface)
    return record


def repair(
    mesh: Any,
    *,
    max_hole_edges: int | None = None,
    merge_vertices: bool | None = None,
    return_report: bool = False,
    **params: Any,
) -> Any:
    """Repair a mesh into a closed outward genus-0 one (``symsphere repair``; the ``mesh_repair`` filter).

    Welds coincident boundary vertices (STL soups), drops degenerate and duplicate faces,
    reorients, closes holes up to ``max_hole_edges``.

    Parameters
    ----------
    mesh : path, (V, F) arrays or any supported mesh object
    max_hole_edges : int, optional
        Close holes with at most this many boundary edges (default 0: never).
    merge_vertices : bool, optional
        Merge boundary vertices at exactly equal positions (default True).
    return_report : bool
        Also return the filter's report (what changed).
    **params
        Other ``mesh_repair`` parameters (``drop_degenerate``, ``reorient``, ``strict``, ...).

    Returns
    -------
    mesh, or (mesh, dict)
        The repaired mesh in the input's kind (arrays (V', F') for a path: a Mesh).

    Raises
    ------
    MeshValidationError
        The result is still not closed genus 0 (with ``strict``, the default).

    Examples
    --------
    >>> V, F = symsphere.repair((V, F))                  # doctest: +SKIP
    """
    surface, source = as_mesh(mesh)
    written = _given(max_hole_edges=max_hole_edges, merge_vertices=merge_vertices, **params)
    spec = registry.get("mesh_repair")
    spec.check_params(dict(written), "repair")
    out, report = run_filter(spec, [surface], written, where=f"filter '{spec.id}'")
    result = to_kind(out, source.kind, ())
    return (result, report) if return_report else result


def remesh(
    mesh_or_map: Any,
    *,
    level: int | None = None,
    error: float | str | None = None,
    sphere: Any = None,
    max_level: int | None = None,
    max_faces: int | None = None,
    uv_atlas: bool | None = None,
    return_report: bool = False,
) -> Any:
    """Icosahedral remesh: uniform at ``level``, or adaptive within a measured ``error`` (``symsphere remesh``).

    Parameters
    ----------
    mesh_or_map : SphereMap, or a mesh (path, (V, F) arrays, any supported mesh object)
        A mesh is parameterized first (unless ``sphere`` is given or it is a Mesh carrying ``sphere``),
        with ``purpose='sampling'``: the map whose remeshes are closest to the surface.
    level : int, optional
        Uniform: the icosahedron subdivided ``level`` times, ``20·4^level`` faces. The default
        when ``error`` is not given either is the filter's default level.
    error : float or str, optional
        Adaptive: two-sided Hausdorff bound, mesh units or ``"0.5%"`` of the bounding-box diagonal.
    sphere : path, (n_vertices, 3) array or SphereMap, optional
        A parameterization of ``mesh_or_map`` to use (``--sphere``).
    max_level, max_faces : int, optional
        Adaptive: deepest leaf level and face budget.
    uv_atlas : bool, optional
        Also compute a UV atlas (xatlas).
    return_report : bool
        Also return the filter's report (``hausdorff``, ``hausdorff_pct``, ...).

    Returns
    -------
    mesh, or (mesh, dict)
        Closed genus 0, in the input's kind (a trimesh for a trimesh, ``(V, F)`` for arrays,
        a Mesh carrying ``sphere`` for a path or a Mesh).

    Raises
    ------
    SymsphereError
        The adaptive bound is not met at ``max_level`` (the CLI's message).

    Examples
    --------
    >>> r = symsphere.remesh(s, level=4)
    >>> r.faces.shape
    (5120, 3)
    """
    if level is not None and error is not None:
        raise ParamError("remesh: give level (uniform) or error (adaptive), not both")
    if error is None:
        spec = registry.get(UNIFORM)
        params = _given(level=level, uv_atlas=uv_atlas)
        spec.check_params(dict(params), "remesh")
        params["measure"] = True
    else:
        spec = registry.get(ADAPTIVE)
        params = _given(error=error, max_level=max_level, max_faces=max_faces, uv_atlas=uv_atlas)
        spec.check_params(dict(params), "remesh")
    surface, source, _ = _with_sphere(mesh_or_map, sphere, purpose=SAMPLED_PURPOSE)
    where = f"{source.where}: remesh"
    out, report = run_filter(spec, [surface], params, where=where)
    if report.get("error_met") is False:
        raise unmet_bound(where, report)
    result = to_kind(out, source.kind)
    return (result, report) if return_report else result


def geometry_image(
    mesh_or_map: Any,
    *,
    size: int | None = None,
    error: float | str | None = None,
    sphere: Any = None,
    balance: float | None = None,
    max_size: int | None = None,
    octahedral_map: str | None = None,
    pixel_type: str | None = None,
    equalize: str | None = None,
    compression: str | None = None,
    progress: Progress | bool | None = None,
) -> GeometryImage:
    """An octahedral geometry image, its size fixed or picked by a measured error bound (``symsphere gim``).

    Parameters
    ----------
    mesh_or_map : SphereMap, or a mesh (path, (V, F) arrays, any supported mesh object)
        A mesh is parameterized here (``purpose='sampling'``: the map whose images are closest
        to the surface); when no size up to ``max_size`` meets ``error`` it is
        parameterized once more at an area-leaning balance and the better image is kept, as the
        CLI does.
    size : int, optional
        ``2^k + 1`` pixels a side; without it the smallest size meeting ``error`` is chosen.
    error : float or str, optional
        Two-sided Hausdorff bound, mesh units or ``"0.5%"`` of the diagonal (default the filter's).
    sphere : path, (n_vertices, 3) array or SphereMap, optional
        A parameterization to use (``--sphere``).
    balance : float, optional
        Balance of the parameterization computed here (not with a map or ``sphere``).
    max_size, octahedral_map, pixel_type, equalize, compression : optional
        The ``geometry_image`` filter's parameters.
    progress : callable or bool, optional
        ``progress(fraction, stage)``; ``True`` shows the command's progress on stderr.

    Returns
    -------
    GeometryImage
        ``.image`` (n, n, C) float32, ``.channels``, ``.report``, ``.mesh`` (rebuilt, in the
        input's kind), ``.save(path)`` (EXR).

    Raises
    ------
    SymsphereError
        No size up to ``max_size`` meets the bound (the CLI's message, naming the best error).
    ParamError
        ``balance`` with a map or ``sphere``.

    Examples
    --------
    >>> g = s.geometry_image(size=65)
    >>> g.image.shape[:2]
    (65, 65)
    """
    spec = registry.get(GIM)
    params = _given(
        size=size,
        error=error,
        max_size=max_size,
        octahedral_map=octahedral_map,
        pixel_type=pixel_type,
        equalize=equalize,
        compression=compression,
    )
    spec.check_params(dict(params), "gim")
    mapped = isinstance(mesh_or_map, SphereMap) or sphere is not None
    if balance is not None:
        if mapped:
            raise ParamError("--balance applies to the parameterization gim runs itself; not with --sphere")
        registry.get(PARAMETERIZE).check_params({"balance": balance}, "gim")
    label = (
        mesh_or_map.source.where
        if isinstance(mesh_or_map, SphereMap)
        else os.path.basename(os.fspath(mesh_or_map))
        if isinstance(mesh_or_map, (str, os.PathLike))
        else "mesh"
    )
    with _progress(progress if not mapped else None, f"{label}: param") as callback:
        surface, source, param_report = _with_sphere(
            mesh_or_map, sphere, progress=callback, balance=balance, purpose=SAMPLED_PURPOSE
        )
    computed = param_report is not None and not isinstance(mesh_or_map, SphereMap)
    where = f"{source.where}: gim"
    with _progress(progress, f"{source.where}: gim") as callback:
        out, report = run_filter(spec, [surface], params, where=where, progress=callback)
    if report.get("error_met") is False and computed and "size" not in params and balance is None:

        def again() -> tuple[Mesh, dict[str, Any], dict[str, Any] | None]:
            with _progress(progress, f"{source.where}: param (balance {RETRY_BALANCE})") as callback:
                surface2, _, param_report2 = _with_sphere(
                    mesh_or_map, progress=callback, balance=RETRY_BALANCE, purpose=SAMPLED_PURPOSE
                )
            with _progress(progress, f"{source.where}: gim (balance {RETRY_BALANCE})") as callback:
                out2, report2 = run_filter(spec, [surface2], params, where=where, progress=callback)
            return out2, report2, param_report2

        out, report, param_report = keep_better((out, report, param_report), again)
    if report.get("error_met") is False and "size" not in params:
        raise no_size_meets(where, report, surface.bbox_diagonal)
    return GeometryImage(out, report, source, param_report)


def mesh_from_image(
    path_or_image: Any,
    *,
    channels: list[str] | tuple[str, ...] | None = None,
    octahedral_map: str = "equal_area",
    kind: str | None = None,
) -> Any:
    """The closed genus-0 mesh of a geometry image (``symsphere gim-mesh``).

    Parameters
    ----------
    path_or_image : path, GeometryImage or (n, n, C) ndarray
        An EXR written by :meth:`GeometryImage.save` / ``symsphere gim``, an image in memory, or
        a bare array whose first channels are ``P.X P.Y P.Z`` (then ``N.X N.Y N.Z``).
    channels : sequence of C str, optional
        Channel names of a bare array (default ``P.X P.Y P.Z`` [``N.X N.Y N.Z``]).
    octahedral_map : {'equal_area', 'radial'}
        The map a bare array was sampled with.
    kind : str, optional
        The kind to return (:data:`symsphere._convert.KINDS`); default a Mesh, or a
        GeometryImage's input kind.

    Returns
    -------
    mesh
        ``(n - 1)² + 2`` vertices and ``2 (n - 1)²`` faces, closed genus 0, outward, carrying
        ``sphere`` and ``normal`` where the kind holds them.

    Raises
    ------
    MeshIOError
        An unreadable file, not square ``2^k + 1``, no ``P`` channels.

    Examples
    --------
    >>> m = symsphere.mesh_from_image("out/spot.exr")     # doctest: +SKIP
    """
    from toolkit.errors import MeshIOError

    if isinstance(path_or_image, GeometryImage):
        out = path_or_image._rebuilt
        kind = kind or path_or_image.source.kind
    elif isinstance(path_or_image, (str, os.PathLike)):
        out, _ = registry.get("geometry_image_read").run(path=os.path.abspath(os.fspath(path_or_image)))
    else:
        from geometryimage.octahedral import MAPS, is_valid_size
        from geometryimage.reconstruct import mesh_from_image as rebuild

        array = np.asarray(path_or_image)
        if array.ndim != 3 or array.shape[0] != array.shape[1] or not is_valid_size(array.shape[0]):
            raise MeshIOError(f"image: shape {array.shape}; a geometry image is (n, n, C) with n = 2^k + 1")
        from geometryimage.memory import check_read_memory

        check_read_memory("image", array.shape[1], array.shape[0], array.shape[2])  # before any copy of it
        names = (
            list(channels)
            if channels is not None
            else (["P.X", "P.Y", "P.Z", "N.X", "N.Y", "N.Z"][: 6 if array.shape[2] >= 6 else 3])
        )
        if len(names) != array.shape[2] and channels is None:
            names += [f"C{k}" for k in range(len(names), array.shape[2])]
        if len(names) != array.shape[2] or not {"P.X", "P.Y", "P.Z"} <= set(names):
            raise MeshIOError(f"image: {array.shape[2]} channels named {names}; P.X P.Y P.Z are needed, one name each")
        if octahedral_map not in MAPS:
            raise ParamError(f"octahedral_map = {octahedral_map!r}: must be one of {', '.join(MAPS)}")
        if not np.isfinite(array).all():
            raise MeshIOError(f"image: {int((~np.isfinite(array)).sum())} non-finite pixel values")
        out = rebuild(array, names, mapping=octahedral_map)
    out = out.replace(meta={k: v for k, v in out.meta.items() if k != "geometry_image"})
    kind = kind or "mesh"
    if kind not in KINDS:
        raise ParamError(f"kind = {kind!r}: must be one of {', '.join(KINDS)}")
    return to_kind(out, kind, ("sphere", "normal"))


def render(
    mesh_or_map: Any,
    path: str | os.PathLike,
    *,
    kind: str = "chessboard",
    sphere: Any = None,
    on_sphere: bool | None = None,
    force: bool = False,
    **params: Any,
) -> dict[str, Any]:
    """One headless PNG picture: chessboard, normals, distortion, wireframe, seam (``symsphere render``).

    Parameters
    ----------
    mesh_or_map : SphereMap, or a mesh (path, (V, F) arrays, any supported mesh object)
        Kinds that need a parameterization compute one when none is given.
    path : path
        The PNG to write (never over an input; an existing file only with ``force``).
    kind : str
        One of :data:`toolkit.pictures.KINDS` (``chessboard``, ``normals``, ``area``, ``angle``, ...).
    sphere : path, (n_vertices, 3) array or SphereMap, optional
        A parameterization to use (``--sphere``).
    on_sphere : bool, optional
        Draw on the sphere instead of the model (default: only for ``normals``).
    **params
        The ``render`` filter's ``view``, ``width``, ``height``, ``checker_count``, ``shading``, ``backend``.

    Returns
    -------
    dict
        The filter's report: ``view``, ``width``, ``height``, ``backend``, ``seconds``, ...

    Examples
    --------
    >>> symsphere.render(s, "out/chess.png", kind="chessboard", width=320, height=240, force=True)  # doctest: +SKIP
    """
    from toolkit.io.paths import check_outputs
    from toolkit.pictures import NEEDS_SPHERE

    spec = registry.get("render")
    written = dict(params, kind=kind)
    spec.check_params(dict(written), "render")
    if not os.fspath(path).lower().endswith(".png"):
        raise ParamError(f"-o {os.fspath(path)}: the output must be a .png file")
    inputs = [
        mesh_or_map if isinstance(mesh_or_map, (str, os.PathLike)) else None,
        sphere if isinstance(sphere, (str, os.PathLike)) else None,
    ]
    check_outputs({"-o": os.fspath(path)}, inputs, force=force)
    on_sphere = kind == "normals" if on_sphere is None else on_sphere
    needed = kind in NEEDS_SPHERE or on_sphere
    surface, _, _ = _with_sphere(mesh_or_map, sphere, compute=needed, require=False)
    _, info = spec.run(surface, **written, on_sphere=on_sphere, path=os.path.abspath(os.fspath(path)), force=force)
    return info
