"""The application-level calls of :mod:`symsphere`: compare, report, view, graphs, batches, the filter list.

Each does what one ``symsphere`` command does, by calling the same application function
(:mod:`toolkit.app.compare`, :mod:`toolkit.app.report`, :mod:`toolkit.app.view`,
:mod:`toolkit.app.batch`, :class:`toolkit.graph.Graph`) after the same checks of its outputs.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from symsphere._convert import as_mesh
from symsphere._pipeline import GeometryImage, SphereMap
from toolkit.errors import GraphError, ParamError, SymsphereError
from toolkit.io.atomic import all_or_nothing

__all__ = ["compare", "report", "view", "run", "batch", "filters", "filter_help", "docs"]

DEFAULT_METHODS = "symmetry,zayer,saba,choi"


def _path_of(mesh: Any) -> str | None:
    return os.fspath(mesh) if isinstance(mesh, (str, os.PathLike)) else None


def _surface(mesh: Any) -> Any:
    """A path stays a path (the application reads it, naming it in messages); anything else becomes a Mesh."""
    if isinstance(mesh, (str, os.PathLike)):
        return os.fspath(mesh)
    if isinstance(mesh, SphereMap):
        return mesh.mesh
    return as_mesh(mesh)[0]


def compare(
    mesh: Any,
    methods: str | Sequence[str] = DEFAULT_METHODS,
    *,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    out_dir: str | os.PathLike | None = None,
    force: bool = False,
    allow_flips: bool = False,
    pictures: bool = True,
    width: int = 480,
    height: int = 360,
    backend: str = "auto",
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run several parameterization methods on one mesh and measure each (``symsphere compare``).

    Parameters
    ----------
    mesh : path, (V, F) arrays or any supported mesh object
        Closed genus 0.
    methods : str or sequence of str
        ``symmetry``, ``zayer``, ``saba``, ``choi`` or any filter id producing ``sphere``.
    params : mapping, optional
        Parameters per method, e.g. ``{"saba": {"max_seconds": 2}}``.
    out_dir : path, optional
        Write every sphere (PLY), ``compare.json`` and ``compare.html`` here (all or nothing).
    force, allow_flips, pictures, width, height, backend, log
        As the command's ``--force``, ``--allow-flips``, ``--no-pictures``, ``--width``, ...

    Returns
    -------
    dict
        ``rows`` (per method: ``angle``, ``area``, ``stretch_l2``, ``flips``, ``seconds``,
        ``error`` or None), ``n_faces``, ``n_vertices``, ``folder``, ``html``;
        :func:`toolkit.app.compare.format_table` prints the command's table.

    Examples
    --------
    >>> result = symsphere.compare("examples/spot.obj", "symmetry,choi")   # doctest: +SKIP
    >>> [r["flips"] for r in result["rows"]]                               # doctest: +SKIP
    [0, 0]
    """
    from toolkit.app.compare import compare as run_compare
    from toolkit.io.paths import check_output_folder

    if out_dir is not None:
        out_dir = os.fspath(out_dir)
        check_output_folder("-o", out_dir, [_path_of(mesh)], force=force)
    return run_compare(
        _surface(mesh),
        methods,
        params=params,
        out_dir=out_dir,
        force=force,
        allow_flips=allow_flips,
        pictures=pictures,
        width=width,
        height=height,
        backend=backend,
        log=log,
    )


def report(
    mesh: Any,
    out_dir: str | os.PathLike,
    *,
    force: bool = False,
    sphere: str | os.PathLike | None = None,
    remesh_level: int = 4,
    geometry_image: bool = True,
    width: int = 640,
    height: int = 480,
    embed: bool = False,
    backend: str = "auto",
    sweep: Sequence[float] | None = None,
    name: str | None = None,
    cache: str | os.PathLike | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Parameterize, remesh, geometry image, pictures and ``out_dir/report.html`` (``symsphere report``).

    Parameters
    ----------
    mesh : path, SphereMap, (V, F) arrays or any supported mesh object
        A SphereMap's parameterization is used as it is; an object in memory is written to a
        temporary PLY named ``name`` first, so the outputs are named ``<name>_sphere.ply``, ...
        (default: the stem of the file a SphereMap came from, else ``mesh``).
    out_dir : path
        The folder to write (replaced only with ``force``; never one holding the input).
    sphere : path, optional
        A ``param`` output to use (``--sphere``).
    remesh_level, geometry_image, width, height, embed, backend, sweep
        As the command's ``--level``, ``--no-geometry-image``, ``--width``, ``--height``,
        ``--embed``, ``--backend``, ``--sweep``.
    cache : path, optional
        A folder of cached node results (``--cache``): an unchanged parameterization is reused.

    Returns
    -------
    dict
        ``folder``, ``html``, ``files``, ``stages`` [(name, seconds)], ``measures``, ``notes``, ...

    Examples
    --------
    >>> symsphere.report("examples/spot.obj", "out/spot", force=True)["html"]   # doctest: +SKIP
    '.../out/spot/report.html'
    """
    from toolkit.app.report import make_report
    from toolkit.io import write_mesh
    from toolkit.io.paths import check_output_folder

    out_dir = os.fspath(out_dir)
    sphere_path = os.fspath(sphere) if sphere is not None else None
    options = dict(
        force=force,
        sphere_path=sphere_path,
        width=width,
        height=height,
        remesh_level=remesh_level,
        geometry_image=geometry_image,
        embed=embed,
        backend=backend,
        sweep=sweep,
        cache=os.fspath(cache) if cache is not None else None,
        log=log,
    )
    path = _path_of(mesh)
    check_output_folder("-o", out_dir, [path, sphere_path], force=force)
    if path is not None:
        return make_report(path, out_dir, **options)
    if name is None:
        origin = mesh.source.path if isinstance(mesh, SphereMap) else None
        name = os.path.splitext(os.path.basename(origin))[0] if origin else "mesh"
    if os.sep in name or not name:
        raise ParamError(f"name = {name!r}: must be a file name without a folder")
    with tempfile.TemporaryDirectory(prefix="symsphere-report-") as tmp:
        written = write_mesh(_surface(mesh), os.path.join(tmp, f"{name}.ply"), force=True)
        return make_report(written, out_dir, **options)


def view(
    mesh_or_map: Any,
    sphere: Any = None,
    *,
    remesh: Any = None,
    gim: str | os.PathLike | GeometryImage | None = None,
    screenshot: str | os.PathLike | None = None,
    show: str = "checker",
    width: int = 1280,
    height: int = 640,
    checker_count: int = 8,
    backend: str = "auto",
    force: bool = False,
) -> dict[str, Any]:
    """The model beside its sphere in a polyscope window, or one frame of it as a PNG (``symsphere view``).

    Parameters
    ----------
    mesh_or_map : SphereMap, or a mesh (path, (V, F) arrays, any supported mesh object)
        Without a parameterization (``sphere``, a SphereMap, a ``sphere`` attribute) one is computed.
    sphere : path or Mesh, optional
        A ``param`` output of this mesh.
    remesh : path or any supported mesh object, optional
        A remesh, drawn with its edges.
    gim : path or GeometryImage, optional
        A geometry image; its rebuilt mesh is drawn.
    screenshot : path, optional
        Write a ``width`` × ``height`` PNG instead of opening a window (polyscope on EGL, else
        :mod:`toolkit.pictures`).
    show : {'checker', 'area', 'angle', 'halves'}
        The quantity enabled first.

    Returns
    -------
    dict
        ``backend``, ``structures`` (names drawn), ``screenshot``, ``note``.

    Examples
    --------
    >>> symsphere.view(s, screenshot="out/view.png", show="area", force=True)   # doctest: +SKIP
    """
    from toolkit.app.view import view as run_view
    from toolkit.io.paths import check_outputs

    if width < 16 or height < 16:
        raise ParamError(f"--width/--height {width}x{height}: must be at least 16x16")
    if checker_count < 1:
        raise ParamError(f"--checker-count {checker_count}: must be at least 1")
    gim_path = gim
    if isinstance(gim, GeometryImage):
        gim_path = gim.report.get("path") or None
        if not gim_path:
            raise ParamError("gim: this GeometryImage was not saved; view draws an EXR file (GeometryImage.save)")
    inputs = [_path_of(mesh_or_map), _path_of(sphere), _path_of(remesh), _path_of(gim_path)]
    screenshot = os.fspath(screenshot) if screenshot is not None else None
    check_outputs({"--screenshot": screenshot}, inputs, force=force)
    return run_view(
        _surface(mesh_or_map),
        _surface(sphere) if sphere is not None else None,
        remesh=_surface(remesh) if remesh is not None else None,
        gim=os.fspath(gim_path) if gim_path else None,
        screenshot=screenshot,
        show=show,
        width=width,
        height=height,
        checker_count=checker_count,
        backend=backend,
        force=force,
    )


def _graph(graph_or_path: Any, overrides: Mapping[str, Any]) -> Any:
    """The graph, loaded when a path, with ``overrides`` applied (on a copy of a given Graph)."""
    import copy

    from toolkit.graph import Graph

    if isinstance(graph_or_path, Graph):
        graph = copy.deepcopy(graph_or_path) if overrides else graph_or_path
    elif isinstance(graph_or_path, (str, os.PathLike)):
        graph = Graph.load(os.fspath(graph_or_path))
    else:
        raise GraphError(f"a graph is a toolkit.graph.Graph or a TOML file path, not a {type(graph_or_path).__name__}")
    for key, value in overrides.items():
        if isinstance(value, Mapping):
            for param, v in value.items():
                graph.set(key, param, v)
            continue
        node, sep, param = key.partition(".") if "." in key else key.partition("__")
        if not sep or not param:
            raise GraphError(f"override {key}={value!r}: name it NODE.PARAM, NODE__PARAM or NODE={{PARAM: VALUE}}")
        graph.set(node, param, value)
    return graph


@all_or_nothing
def run(
    graph_or_path: Any,
    *,
    targets: Sequence[str] | None = None,
    force: bool = False,
    cache: str | os.PathLike | None = None,
    report: str | os.PathLike | None = None,
    progress: bool = False,
    **overrides: Any,
) -> Any:
    """Run a graph script (``symsphere run``), with parameter overrides (``--set``).

    Parameters
    ----------
    graph_or_path : toolkit.graph.Graph or path of a TOML graph
    targets : sequence of str, optional
        Run only what these nodes need.
    force : bool
        Let writer nodes replace existing files.
    cache : path, optional
        Reuse unchanged node results stored in this folder.
    report : path, optional
        Also write every node's report as JSON.
    **overrides
        ``sphere={"balance": 0.8}``, or ``**{"sphere.balance": 0.8}``, or ``sphere__balance=0.8``.

    Returns
    -------
    toolkit.graph.GraphResult
        ``.mesh("node")``, ``.reports``, ``.order``.

    Examples
    --------
    >>> res = symsphere.run("examples/spot.toml", sphere={"balance": 0.8}, force=True)   # doctest: +SKIP
    >>> res.mesh("sphere").vertex_attrs["sphere"].shape                                   # doctest: +SKIP
    (2930, 3)
    """
    from toolkit.cache import Cache
    from toolkit.graph import provenance_path
    from toolkit.io.jsonfile import write_json
    from toolkit.io.paths import check_cache_folder, check_outputs

    graph = _graph(graph_or_path, overrides)
    reads, writes = graph.files()
    report = os.fspath(report) if report is not None else None
    written = [p for *_, p in writes]
    check_outputs(
        {"--report": report},
        ([graph.path] if graph.path else []) + [p for *_, p in reads] + written + [provenance_path(p) for p in written],
        force=force,
    )
    if cache is not None:
        check_cache_folder("cache", os.fspath(cache), [report, *written])
    result = graph.run(
        list(targets) if targets else None,
        progress=progress,
        force=force,
        cache=Cache(os.fspath(cache)) if cache is not None else None,
    )
    if report:
        write_json(report, {"graph": os.path.abspath(graph.path) if graph.path else None, "nodes": result.reports}, force=force)
    return result


def batch(
    graph_or_path: Any,
    inputs: Any,
    outdir: str | os.PathLike,
    *,
    workers: int | None = None,
    dask: Any = None,
    force: bool = False,
    input_node: str | None = None,
    timeout: float | None = None,
    progress: Any = False,
    **overrides: Any,
) -> Any:
    """Run a graph once per input mesh, on a process pool or Dask (``symsphere batch``).

    Parameters
    ----------
    graph_or_path : toolkit.graph.Graph or path of a TOML graph
    inputs : path, glob, folder, or a list of them
    outdir : path
        ``outdir/<input stem>/<basename of each write node's path>`` and ``batch_summary.{csv,json}``.
    workers, dask, force, input_node, progress
        As :func:`toolkit.app.batch.run_batch`.
    timeout : float, optional
        Seconds per input (default the command's).
    **overrides
        Parameter overrides, as in :func:`run`.

    Returns
    -------
    toolkit.app.batch.BatchSummary
        ``.records`` (one per input: status, seconds, measures), ``.counts``, ``.ok``, ``.paths``.

    Examples
    --------
    >>> summary = symsphere.batch("examples/spot.toml", ["examples/spot.obj"], "out/batch", workers=1)  # doctest: +SKIP
    >>> summary.counts["done"]                                                                       # doctest: +SKIP
    1
    """
    from toolkit.app.batch import DEFAULT_TIMEOUT, run_batch

    graph = _graph(graph_or_path, overrides)
    return run_batch(
        graph,
        inputs,
        os.fspath(outdir),
        workers=workers,
        dask=dask,
        force=force,
        input_node=input_node,
        progress=progress,
        timeout=DEFAULT_TIMEOUT if timeout is None else timeout,
    )


def filters(*, meshlab: bool = False) -> list[Any]:
    """The declared filters, as ``symsphere filters`` lists them (by category, then id).

    Parameters
    ----------
    meshlab : bool
        Also MeshLab's filters that can be graph nodes (``meshlab.<name>``, built from pymeshlab's
        list; those that write files themselves cannot).

    Returns
    -------
    list of toolkit.filterspec.FilterSpec
        ``.id``, ``.category``, ``.summary``, ``.params``, ...; a plugin that cannot be loaded is
        left out with a warning naming why.

    Examples
    --------
    >>> [f.id for f in symsphere.filters()][:2]
    ['geometry_image', 'geometry_image_read']
    """
    from toolkit import registry

    specs = []
    for fid in registry.ids():
        try:
            specs.append(registry.get(fid))
        except GraphError as exc:
            warnings.warn(str(exc), stacklevel=2)
    specs.sort(key=lambda s: (s.category, s.id))
    if meshlab:
        for fid in registry.ids(include_meshlab=True):
            if fid.startswith("meshlab."):
                try:
                    specs.append(registry.get(fid))
                except GraphError:  # a MeshLab filter that writes files itself cannot be a node
                    continue
    return specs


def filter_help(filter_id: str) -> str:
    """One filter's reference text (``symsphere filters show ID``): parameters, units, rules, example.

    Raises
    ------
    GraphError
        An unknown id (with a did-you-mean).

    Examples
    --------
    >>> print(symsphere.filter_help("mesh_repair"))   # doctest: +SKIP
    """
    from toolkit import registry
    from toolkit.docs import filter_text

    return filter_text(registry.get(filter_id))


def docs(folder: str | os.PathLike = "docs/filters", *, check: bool = False) -> list[str]:
    """Write the filter reference generated from the declarations (``symsphere docs build [--check]``).

    Parameters
    ----------
    folder : path
        Where the pages go.
    check : bool
        Write nothing; raise if a page is stale.

    Returns
    -------
    list of str
        The pages written (empty with ``check``).

    Raises
    ------
    SymsphereError
        With ``check``, when a page differs from its declaration.

    Examples
    --------
    >>> symsphere.docs("docs/filters", check=True)   # doctest: +SKIP
    []
    """
    from toolkit import docs as reference

    folder = os.fspath(folder)
    if check:
        old = reference.stale(folder)
        if old:
            raise SymsphereError(f"{len(old)} generated doc page(s) are stale (first {old[0]}); run: symsphere docs build")
        return []
    return reference.build(folder)
