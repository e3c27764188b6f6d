"""A one-page HTML report of a parameterization run: measures, seconds per stage, pictures, params.

:func:`build_html` is a pure function (data in, HTML text out). :func:`make_report` builds the
report's graph (:func:`report_graph`: the nodes of ``examples/spot.toml`` — read,
``spherical_parameterize``, ``remesh_uniform``, ``geometry_image``, writers — plus ``render``
nodes) and runs it with :meth:`toolkit.graph.Graph.run`, so every output has its provenance
beside it and a cache can answer unchanged nodes. Everything is written into a temporary folder
beside the target and renamed into place at the end, so a failed run leaves nothing behind.
Pictures are PNG files in the same folder, referenced by relative ``<img src>`` (or embedded
as base64 data URIs with ``embed=True``), so the folder is self-contained.
"""

from __future__ import annotations

import base64
import datetime
import html
import json
import math
import os
import time
import urllib.parse
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from toolkit import __version__, registry
from toolkit.app.inputs import PARAMETERIZE, SAMPLED_PURPOSE
from toolkit.execute import shown_params
from toolkit.graph import PROVENANCE_SUFFIX, Graph
from toolkit.io.atomic import atomic_folder, output_run
from toolkit.io.jsonfile import write_json
from toolkit.validate import attach_sphere

__all__ = ["build_html", "make_report", "report_graph", "MEASURE_ROWS", "file_url"]

#: (key in toolkit.measures.distortion, label, format, ideal)
MEASURE_ROWS = (
    ("angle_deg", "angle distortion, mean |θ − θ*| (degrees)", "{:.3f}", "0"),
    ("area", "area distortion Σ|A/ΣA − A*/ΣA*|", "{:.4f}", "0"),
    ("stretch_l2", "L2 stretch (normalised)", "{:.4f}", "1"),
    ("stretch_linf", "L∞ stretch (normalised)", "{:.3f}", "1"),
    ("dilatation_mean", "conformal dilatation σ1/σ2, mean", "{:.4f}", "1"),
    ("flips", "flipped faces", "{:d}", "0"),
    ("solid_angle_ratio", "signed solid angle / 4π", "{:.6f}", "1"),
    ("log_area_std", "std of log area ratio", "{:.4f}", "0"),
)

PAGE_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1100px;
color:#222;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ddd;padding:.25em .6em;text-align:left}
th{background:#f4f4f4}td.num{text-align:right;font-variant-numeric:tabular-nums}
.grid{display:flex;flex-wrap:wrap;gap:1em}figure{margin:0;flex:0 1 auto}
figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#555}
.note{color:#8a5a00}code{background:#f4f4f4;padding:0 .2em}
"""


def format_value(value: Any, fmt: str = "{}") -> str:
    if value is None:
        return "—"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def _src(image: Any, folder: str | None, embed: bool) -> str:
    """The ``src`` of an image given as a file name (relative to ``folder``) or PNG bytes."""
    if isinstance(image, bytes):
        return "data:image/png;base64," + base64.b64encode(image).decode("ascii")
    if embed and folder is not None:
        with open(os.path.join(folder, image), "rb") as fh:
            return "data:image/png;base64," + base64.b64encode(fh.read()).decode("ascii")
    return html.escape(file_url(str(image)), quote=True)


def file_url(name: str) -> str:
    """A relative URL for the file ``name`` (``#``, ``%``, ``?``, spaces and the rest percent-encoded).

    The name's own bytes are encoded (``os.fsencode``), so a file name that is not UTF-8 links to itself.
    """
    return urllib.parse.quote(os.fsencode(name), safe="/")


def page_start(title: str) -> list[str]:
    """The opening lines of a self-contained page (doctype, head with :data:`PAGE_CSS`, the title as heading)."""
    e = html.escape
    return [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(title)}</title>",
        f"<style>{PAGE_CSS}</style></head><body>",
        f"<h1>{e(title)}</h1>",
    ]


def build_html(
    *,
    title: str,
    summary: Mapping[str, Any],
    measures: Mapping[str, Any] | None,
    stages: Sequence[tuple[str, float]],
    images: Sequence[tuple[str, Any]],
    params: Mapping[str, Any],
    notes: Sequence[str] = (),
    files: Sequence[tuple[str, str]] = (),
    folder: str | None = None,
    embed: bool = False,
) -> str:
    """The report page as one HTML string (inline CSS, no scripts, no external resources).

    Parameters
    ----------
    title : str
    summary : mapping
        Key/value rows shown first (input file, vertex and face counts, renderer...).
    measures : mapping or None
        :func:`toolkit.measures.distortion` output (plus ``angle_deg``); rows from :data:`MEASURE_ROWS`.
    stages : sequence of (name, seconds)
    images : sequence of (caption, image)
        ``image`` is a file name relative to the report folder, or PNG bytes (embedded).
    params : mapping
        Parameters used, by stage; values are shown as JSON.
    notes : sequence of str
        Skipped stages and other remarks.
    files : sequence of (description, file name)
        Output files, linked relatively.
    folder : str, optional
        The report folder (needed with ``embed=True`` to read image files).
    embed : bool
        Inline image files as base64 data URIs.
    """
    e = html.escape
    out = page_start(title)
    out.append(
        "<table>"
        + "".join(f"<tr><th>{e(str(k))}</th><td>{e(format_value(v))}</td></tr>" for k, v in summary.items())
        + "</table>"
    )
    for n in notes:
        out.append(f'<p class="note">{e(n)}</p>')
    out.append("<h2>Measures</h2>")
    if measures:
        out.append("<table><tr><th>measure</th><th>value</th><th>ideal</th></tr>")
        for key, label, fmt, ideal in MEASURE_ROWS:
            if key in measures:
                out.append(
                    f'<tr><td>{e(label)}</td><td class="num">{e(format_value(measures[key], fmt))}</td><td>{e(ideal)}</td></tr>'
                )
        out.append("</table>")
    else:
        out.append("<p>No parameterization, so no distortion measures.</p>")
    out.append("<h2>Seconds per stage</h2><table><tr><th>stage</th><th>seconds</th></tr>")
    for name, sec in stages:
        out.append(f'<tr><td>{e(name)}</td><td class="num">{sec:.3f}</td></tr>')
    total = sum(s for name, s in stages if not name.startswith(" "))  # indented rows are sub-stages
    out.append(f'<tr><th>total</th><th class="num">{total:.3f}</th></tr></table>')
    out.append('<h2>Pictures</h2><div class="grid">')
    for caption, image in images:
        out.append(
            f'<figure><img src="{_src(image, folder, embed)}" alt="{e(caption, quote=True)}">'
            f"<figcaption>{e(caption)}</figcaption></figure>"
        )
    out.append("</div>")
    if files:
        out.append("<h2>Files</h2><ul>")
        for desc, name in files:
            out.append(f'<li>{e(desc)}: <a href="{e(file_url(name), quote=True)}">{e(name)}</a></li>')
        out.append("</ul>")
    out.append("<h2>Parameters</h2><table><tr><th>stage</th><th>parameters</th></tr>")
    for stage, value in params.items():
        text = json.dumps(value, default=str, sort_keys=True, ensure_ascii=False)
        out.append(f"<tr><td>{e(stage)}</td><td><code>{e(text)}</code></td></tr>")
    out.append("</table>")
    stamp = datetime.datetime.now().isoformat(timespec="seconds")
    out.append(f'<p style="color:#888;font-size:.8em">symsphere report, {e(stamp)}</p></body></html>')
    return "\n".join(out)


# ------------------------------------------------------------------ pipeline helpers
def _measures(mesh: Any) -> dict[str, Any]:
    from toolkit.measures import distortion

    m = distortion(np.array(mesh.vertices), np.array(mesh.faces), np.array(mesh.vertex_attrs["sphere"]))
    m["angle_deg"] = math.degrees(m["angle"])
    return m


def _histograms(mesh: Any, width: int) -> list[tuple[str, str, np.ndarray]]:
    """(file, caption, picture) of the log area ratio per face and the angle error per corner."""
    from toolkit.measures import corner_angles
    from toolkit.pictures import face_log_area_ratio, histogram

    v, f, s = np.asarray(mesh.vertices), np.asarray(mesh.faces), np.asarray(mesh.vertex_attrs["sphere"])
    w, h = max(320, width * 2 // 3), max(200, width * 3 // 8)
    area = face_log_area_ratio(v, f, s)
    angle = np.degrees(corner_angles(s, f) - corner_angles(v, f)).ravel()
    return [
        (
            "area_histogram.png",
            "histogram of the per-face log2 area ratio sphere/model (0: area kept)",
            histogram(area, xlabel="log2 area ratio", title="faces", width=w, height=h, marker=0.0),
        ),
        (
            "angle_histogram.png",
            "histogram of the per-corner angle error θ* − θ in degrees (0: angle kept)",
            histogram(angle, xlabel="angle error (degrees)", title="corners", width=w, height=h, marker=0.0),
        ),
    ]


def _sweep_chart(
    rows: Sequence[Mapping[str, Any]], this: Mapping[str, Any], this_balance: float | None, width: int
) -> np.ndarray:
    from toolkit.pictures import scatter

    pts = [(r["angle_deg"], r["area"]) for r in rows]
    labels = [f"balance {r['balance']:g}" for r in rows]
    mine = next((k for k, r in enumerate(rows) if this_balance is not None and abs(r["balance"] - this_balance) < 1e-12), None)
    if mine is None:
        pts.append((float(this["angle_deg"]), float(this["area"])))
        labels.append("this map")
        mine = len(pts) - 1
    else:
        labels[mine] += " (this map)"
    return scatter(
        pts,
        labels,
        highlight=mine,
        xlabel="angle distortion, mean |corner angle error| (degrees)",
        ylabel="area distortion",
        title="balance sweep",
        width=max(360, width * 2 // 3),
        height=max(240, width // 2),
    )


# ------------------------------------------------------------------ the report's graph
#: (file, render kind, view, on_sphere, caption) of the pictures of the mapped mesh, one render node each.
SHOTS = (
    (
        "chessboard_all.png",
        "chessboard",
        "all",
        False,
        "chessboard in (θ, φ) of the sphere on the model: front, right, back, top",
    ),
    ("chessboard_sphere.png", "chessboard", "iso", True, "the same checker on the sphere"),
    ("normals_sphere.png", "normals", "front", True, "model normals as colours, drawn on the sphere"),
    ("area.png", "area", "front", False, "per-face log2 area ratio sphere/model"),
    ("angle.png", "angle", "front", False, "per-face angle distortion (degrees)"),
)
SEAM_SHOT = ("seam.png", "seam", "front", False, "the cut: faces by half, seam in red")
WIREFRAME = "remesh_wireframe.png"
#: The graph the report ran, saved in its folder (``symsphere run`` reruns it).
GRAPH_FILE = "report.toml"


def _picture_node(fname: str) -> str:
    return "picture_" + os.path.splitext(fname)[0]


def report_graph(
    folder: str,
    mesh_path: str,
    source: str,
    *,
    name: str,
    remesh_level: int,
    geometry_image: bool,
    width: int,
    height: int,
    backend: str,
    seam: bool,
    sweep: Sequence[float] = (),
) -> Graph:
    """The report's graph: the nodes of ``examples/spot.toml`` plus render nodes, writing into ``folder``.

    ``source`` says where the sphere comes from: ``"compute"`` (``spherical_parameterize`` on
    the mesh read), ``"carried"`` (the mesh file carries a ``sphere`` attribute) or ``"stored"``
    (the report already wrote ``<name>_sphere.ply`` with the given sphere into ``folder``).
    Each balance of ``sweep`` gets a ``spherical_parameterize`` node of its own. Outputs are
    named relative to the graph file ``folder/report.toml``, so its TOML holds across a move.
    """
    g = Graph(os.path.join(folder, GRAPH_FILE))
    sphere_file = f"{name}_sphere.ply"
    if source == "stored":
        g.add("scan", "read", path=sphere_file)
        mapped = model = "scan"
        if sweep:
            g.add("model", "read", path=os.path.abspath(mesh_path))
            model = "model"
    else:
        g.add("scan", "read", path=os.path.abspath(mesh_path))
        mapped = model = "scan"
        if source == "compute":
            g.add("sphere", PARAMETERIZE, ["scan"], purpose=SAMPLED_PURPOSE)
            mapped = "sphere"
        g.add("save_sphere", "write", [mapped], path=sphere_file)
    g.add("remeshed", "remesh_uniform", [mapped], level=remesh_level)
    g.add("save_remesh", "write", ["remeshed"], path=f"{name}_remesh{remesh_level}.ply")
    if geometry_image:
        g.add("gim", "geometry_image", [mapped], path=f"{name}_gim.exr")
    look = {"width": width, "height": height, "backend": backend}
    for fname, kind, view, on_sphere, _ in SHOTS + ((SEAM_SHOT,) if seam else ()):
        g.add(_picture_node(fname), "render", [mapped], kind=kind, view=view, on_sphere=on_sphere, path=fname, **look)
    g.add(_picture_node(WIREFRAME), "render", ["remeshed"], kind="wireframe", view="front", path=WIREFRAME, **look)
    for k, b in enumerate(sweep):
        g.add(f"sweep_{k}", PARAMETERIZE, [model], balance=float(b))
    return g


def _relocate_provenance(tmp: str, out_dir: str) -> list[str]:
    """Point the provenance files written in the temporary folder at the folder they end up in; their names."""
    names = []
    for fname in sorted(os.listdir(tmp)):
        if not fname.endswith(PROVENANCE_SUFFIX):
            continue
        path = os.path.join(tmp, fname)
        with open(path, encoding="utf-8") as fh:
            record = json.load(fh)

        def moved(value: Any) -> Any:
            if isinstance(value, str) and os.path.dirname(value) == tmp:
                return os.path.join(out_dir, os.path.basename(value))
            return value

        for key in ("output", "graph_file"):
            record[key] = moved(record.get(key))
        if isinstance(record.get("resolved"), dict):
            record["resolved"] = {k: moved(v) for k, v in record["resolved"].items()}
        write_json(path, record, force=True)
        names.append(fname)
    return names


def make_report(
    mesh_path: str,
    out_dir: str,
    *,
    force: bool = False,
    sphere_path: str | None = None,
    width: int = 640,
    height: int = 480,
    remesh_level: int = 4,
    geometry_image: bool = True,
    embed: bool = False,
    backend: str = "auto",
    sweep: Sequence[float] | None = None,
    cache: Any = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the report's graph on ``mesh_path`` and write ``out_dir`` (``report.html``, PLYs, EXR, PNGs).

    The graph (:func:`report_graph`, saved as ``report.toml``) reads the mesh, parameterizes it
    (unless ``sphere_path`` is given or the mesh already carries ``sphere``), writes the sphere
    PLY, runs ``remesh_uniform`` at ``remesh_level`` and ``geometry_image`` (unless
    ``geometry_image=False``) and renders the pictures; :meth:`toolkit.graph.Graph.run` runs it,
    so every file it writes has its provenance beside it and ``cache`` (a
    :class:`toolkit.cache.Cache` or a folder) reuses unchanged nodes. The report adds histograms
    of the per-face log area ratio and the per-corner angle error; with ``sweep`` (balance
    values) the mesh is also parameterized at each balance and a chart places this map's
    (angle, area) distortion among theirs. Everything goes into a temporary folder beside
    ``out_dir`` that is renamed into place last; an existing ``out_dir`` is replaced only with
    ``force``.

    Returns
    -------
    dict
        ``folder``, ``html`` (path), ``files`` (names), ``stages`` [(name, seconds)],
        ``measures``, ``notes``, ``renderer``, ``frames``, ``seconds_per_frame``, ``sweep``
        ([{balance, angle_deg, area, flips}], empty without ``sweep``), ``provenance`` (the
        provenance files), ``cached`` (the nodes the cache answered).
    """
    from toolkit import pictures as R
    from toolkit.cache import Cache
    from toolkit.io import read_mesh, write_mesh
    from toolkit.io.paths import check_cache_folder

    say = log or (lambda _msg: None)
    out_dir = os.path.abspath(out_dir)
    name = os.path.splitext(os.path.basename(mesh_path))[0]
    if isinstance(cache, (str, os.PathLike)):
        cache = Cache(os.fspath(cache))
    if cache is not None and cache.folder:
        check_cache_folder("--cache", cache.folder, [out_dir])
    stages: list[tuple[str, float]] = []
    notes: list[str] = []
    params: dict[str, Any] = {}
    images: list[tuple[str, str]] = []

    def timed(stage: str, fn: Callable[[], Any]) -> Any:
        t0 = time.perf_counter()
        value = fn()
        stages.append((stage, time.perf_counter() - t0))
        say(f"{stage}: {stages[-1][1]:.2f} s")
        return value

    with atomic_folder(out_dir, force) as tmp:
        mesh = timed("read", lambda: read_mesh(mesh_path))
        sphere_file = f"{name}_sphere.ply"
        if sphere_path:
            given = read_mesh(sphere_path)
            mesh = timed("read sphere", lambda: attach_sphere(mesh, given))
            notes.append(f"Parameterization read from {os.path.basename(sphere_path)}.")
            source = "stored"
            timed("write sphere PLY", lambda: write_mesh(mesh, os.path.join(tmp, sphere_file), force=True))
            write_json(
                os.path.join(tmp, sphere_file + PROVENANCE_SUFFIX),
                {
                    "output": os.path.join(out_dir, sphere_file),
                    "made_by": "symsphere report --sphere",
                    "symsphere": __version__,
                    "inputs": [os.path.abspath(mesh_path), os.path.abspath(sphere_path)],
                    "input_fingerprints": [mesh.fingerprint, given.fingerprint],
                },
                force=True,
            )
        elif "sphere" in mesh.vertex_attrs:
            notes.append("The input already carries a 'sphere' attribute; it is used as the parameterization.")
            source = "carried"
        else:
            source = "compute"
        this_balance = registry.get(PARAMETERIZE).check_params({}, PARAMETERIZE)["balance"] if source == "compute" else None
        others = [b for b in sweep or () if this_balance is None or abs(b - this_balance) >= 1e-12]
        va, fa = mesh.vertex_attrs, mesh.face_attrs
        seam = source == "compute" or "seam" in va or "half" in va or "half" in fa
        graph = report_graph(
            tmp,
            mesh_path,
            source,
            name=name,
            remesh_level=remesh_level,
            geometry_image=geometry_image,
            width=width,
            height=height,
            backend=backend,
            seam=seam,
            sweep=others,
        )
        renderer = R.get_renderer(backend)
        frames0, secs0 = renderer.frames, renderer.seconds
        with output_run(own=True):  # the graph's files land in the temporary folder, which moves as one
            result = graph.run(progress=log is not None, cache=cache)
        reports = result.reports
        cached = [nid for nid in result.order if reports[nid].get("cached")]
        mapped = "sphere" if source == "compute" else "scan"
        mesh = result.mesh(mapped)

        def node_stage(nid: str, label: str) -> None:
            rep = reports[nid]
            stages.append((f"{label} (cached)" if rep.get("cached") else label, rep["run_seconds"]))

        node_stage("scan", "read back sphere PLY" if source == "stored" else "read (graph)")
        if source == "compute":
            prep = reports["sphere"]
            node_stage("sphere", PARAMETERIZE)
            params[PARAMETERIZE] = shown_params(prep)
            if not prep.get("cached"):
                stages.extend((f"  {PARAMETERIZE} / {key}", sec) for key, sec in prep["seconds"].items() if key != "total")
            measures = {**prep["final"], "angle_deg": math.degrees(prep["final"]["angle"])}
            if prep.get("sampling"):
                default_map = prep["sampling"]["distortion_map"]
                notes.append(
                    f"The map is made for sampling (purpose '{SAMPLED_PURPOSE}': a last relaxation in a metric that "
                    "gives the surface's bends more sphere), so the remesh and the geometry image are closer to the "
                    f"surface; the default map (`symsphere param`) has angle {math.degrees(default_map['angle']):.3f}° "
                    f"and area {default_map['area']:.4f}."
                )
        else:
            measures = timed("measures", lambda: _measures(mesh))
        if "save_sphere" in reports:
            node_stage("save_sphere", "write sphere PLY")
        files = [("model with the 'sphere' vertex attribute (PLY)", sphere_file)]

        remesh = result.mesh("remeshed")
        node_stage("remeshed", f"remesh_uniform (level {remesh_level})")
        node_stage("save_remesh", "write remesh PLY")
        params["remesh_uniform"] = shown_params(reports["remeshed"])
        files.append(
            (f"uniform icosahedral remesh, level {remesh_level} ({remesh.n_faces} faces)", f"{name}_remesh{remesh_level}.ply")
        )
        if not geometry_image:
            notes.append("Geometry image not requested.")
        else:
            grep = reports["gim"]
            node_stage("gim", "geometry_image")
            params["geometry_image"] = {k: v for k, v in shown_params(grep).items() if k != "path"}
            files.append((f"geometry image {grep.get('size', '')}² (EXR)", f"{name}_gim.exr"))
            measures = {**measures, "gim_size": grep.get("size"), "gim_error_pct": grep.get("error_pct")}

        t0 = time.perf_counter()
        for fname, _kind, _view, _on_sphere, caption in SHOTS + ((SEAM_SHOT,) if seam else ()):
            images.append((caption, fname))
        images.append((f"uniform remesh, level {remesh_level} ({remesh.n_faces} faces)", WIREFRAME))
        gim_out = result.mesh("gim") if geometry_image else None
        if gim_out is not None and "geometry_image" in gim_out.meta:
            try:
                from geometryimage.preview import normal_preview

                R.write_png(os.path.join(tmp, "gim_normals.png"), normal_preview(gim_out.meta["geometry_image"]))
                images.append(("geometry image normals, (N + 1) / 2", "gim_normals.png"))
            except (ImportError, ValueError) as exc:
                notes.append(f"geometry image preview skipped: {exc}")
        for fname, caption, img in _histograms(mesh, width):
            R.write_png(os.path.join(tmp, fname), img)
            images.append((caption, fname))
        rendered = sum(reports[nid]["run_seconds"] for nid in result.order if reports[nid]["type"].startswith("render@"))
        stages.append(("pictures", rendered + time.perf_counter() - t0))
        sweep_rows: list[dict[str, Any]] = []
        if sweep:
            swept = iter(f"sweep_{k}" for k in range(len(others)))
            for b in sweep:
                if this_balance is not None and abs(b - this_balance) < 1e-12:
                    m = reports["sphere"].get("sampling") or {}
                    m = measures if not m else {**m["distortion_map"], "angle_deg": math.degrees(m["distortion_map"]["angle"])}
                else:
                    m = reports[next(swept)]["final"]
                    m = {**m, "angle_deg": math.degrees(m["angle"])}
                sweep_rows.append(
                    {"balance": float(b), "angle_deg": float(m["angle_deg"]), "area": float(m["area"]), "flips": int(m["flips"])}
                )
                say(f"  balance {b:g}: angle {m['angle_deg']:.3f}°, area {m['area']:.4f}")
            stages.append(
                (
                    f"balance sweep ({', '.join(f'{b:g}' for b in sweep)})",
                    sum(reports[f"sweep_{k}"]["run_seconds"] for k in range(len(others))),
                )
            )
            R.write_png(os.path.join(tmp, "balance_sweep.png"), _sweep_chart(sweep_rows, measures, this_balance, width))
            images.append(("angle and area distortion of this map (red) and of the other balance values", "balance_sweep.png"))
            params["balance sweep"] = sweep_rows
        frames = renderer.frames - frames0
        per_frame = (renderer.seconds - secs0) / frames if frames else 0.0
        params["render"] = {"width": width, "height": height, "backend": renderer.name, "supersample": 2}
        provenance = _relocate_provenance(tmp, out_dir)
        with open(os.path.join(tmp, GRAPH_FILE), "w", encoding="utf-8") as fh:
            fh.write("# The graph `symsphere report` ran; output paths are relative to this file.\n" + graph.to_toml())
        files.append(("the graph this report ran (symsphere run)", GRAPH_FILE))
        summary = {
            "input": os.path.basename(mesh_path),
            "vertices": mesh.n_vertices,
            "faces": mesh.n_faces,
            "renderer": f"{renderer.name} ({frames} frames, {per_frame:.3f} s per frame)",
        }
        if cached:
            summary["cache"] = f"{len(cached)} node(s) reused: {', '.join(cached)}"
        if "gim_size" in measures:
            summary["geometry image"] = (
                f"{measures['gim_size']}² pixels, Hausdorff "
                f"{format_value(measures.get('gim_error_pct'), '{:.3f}')}% of the bbox diagonal"
            )
        page = build_html(
            title=f"symsphere report: {name}",
            summary=summary,
            measures=measures,
            stages=stages,
            images=images,
            params=params,
            notes=notes,
            files=files,
            folder=tmp,
            embed=embed,
        )
        with open(os.path.join(tmp, "report.html"), "w", encoding="utf-8", errors="surrogateescape") as fh:
            fh.write(page)
    return {
        "folder": out_dir,
        "html": os.path.join(out_dir, "report.html"),
        "files": [f for _, f in files] + [f for _, f in images],
        "stages": stages,
        "measures": measures,
        "notes": notes,
        "renderer": renderer.name,
        "frames": frames,
        "seconds_per_frame": per_frame,
        "sweep": sweep_rows,
        "provenance": provenance,
        "cached": cached,
    }
