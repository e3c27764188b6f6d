"""Run several spherical parameterization methods on one mesh and compare them (the paper's Table 1).

:func:`compare` is the Python API behind ``symsphere compare``: every method is a filter
reached through the registry by id (:data:`METHODS` maps the short names to ids; any filter
id that produces ``sphere`` works too), each run is measured with
:func:`toolkit.measures.distortion`, and a method that fails is reported in its row with the
reason while the others go on. With ``out_dir`` it writes every sphere (PLY, as ``param``
writes it: sphere positions as vertices, the input positions as ``surface``) and one HTML
page with the methods' pictures side by side, into a temporary folder renamed into place at
the end (all or nothing). A map with flipped faces is not written unless ``allow_flips``.
"""

from __future__ import annotations

import html
import json
import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from toolkit import registry
from toolkit.app.inputs import sphere_mesh
from toolkit.app.report import file_url, format_value, page_start
from toolkit.errors import GraphError, MeshIOError, SymsphereError
from toolkit.execute import run_filter, shown_params
from toolkit.io.atomic import atomic_folder
from toolkit.measures import distortion
from toolkit.mesh import Mesh
from toolkit.validate import require_closed_genus0

__all__ = ["METHODS", "DEFAULT_METHODS", "COLUMNS", "compare", "resolve_methods", "format_table", "build_compare_html"]

#: short method name -> filter id
METHODS = {
    "symmetry": "spherical_parameterize",
    "zayer": "zayer_curvilinear",
    "saba": "saba_embedding",
    "choi": "choi_conformal",
}
DEFAULT_METHODS = ("symmetry", "zayer", "saba", "choi")

#: (row key, header, format) of the printed table
COLUMNS = (
    ("method", "method", "{}"),
    ("angle", "angle", "{:.4f}"),
    ("area", "area", "{:.4f}"),
    ("stretch_l2", "L2 stretch", "{:.3f}"),
    ("flips", "flips", "{:d}"),
    ("seconds", "seconds", "{:.2f}"),
)

PICTURES = (("chessboard", "chessboard in (θ, φ) on the model"), ("area", "log2 area ratio sphere/model"))


def resolve_methods(methods: str | Sequence[str]) -> list[tuple[str, str]]:
    """``[(name, filter id)]`` for a comma-separated list or sequence of method names / filter ids.

    Raises
    ------
    GraphError
        On an empty list, a repeated name, or a name that is neither a method nor a filter
        producing ``sphere`` (with a did-you-mean).
    """
    names = [m.strip() for m in (methods.split(",") if isinstance(methods, str) else methods) if m.strip()]
    if not names:
        raise GraphError("compare: --methods is empty; known: " + ", ".join(METHODS))
    out, seen = [], set()
    for name in names:
        if name in seen:
            raise GraphError(f"compare: method '{name}' given twice")
        seen.add(name)
        fid = METHODS.get(name, name)
        if name not in METHODS:
            try:
                spec = registry.get(fid)
            except GraphError:
                from toolkit.errors import did_you_mean

                raise GraphError(
                    f"compare: unknown method '{name}'{did_you_mean(name, METHODS) or '.'} "
                    f"Known: {', '.join(METHODS)} (or a filter id producing 'sphere')"
                ) from None
            if "sphere" not in spec.produces:
                raise GraphError(f"compare: filter '{fid}' does not produce a 'sphere'; it is no method")
        out.append((name, fid))
    return out


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _row_measures(mesh: Mesh, sphere: np.ndarray) -> dict[str, Any]:
    m = distortion(np.asarray(mesh.vertices), np.asarray(mesh.faces), sphere)
    return m


def compare(
    mesh: Mesh | str,
    methods: str | Sequence[str] = DEFAULT_METHODS,
    *,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    out_dir: str | None = None,
    force: bool = False,
    allow_flips: bool = False,
    pictures: bool = True,
    width: int = 480,
    height: int = 360,
    backend: str = "auto",
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run ``methods`` on ``mesh`` and measure each result.

    Parameters
    ----------
    mesh : Mesh or str
        The surface (closed genus 0), or a mesh file path.
    methods : str or sequence of str
        Method names (:data:`METHODS`) or filter ids, comma-separated or a sequence.
    params : mapping, optional
        Parameters per method name, as written (``{"saba": {"max_seconds": 5}}``).
    out_dir : str, optional
        Folder for ``<name>_<method>_sphere.ply`` and ``compare.html``; nothing is written without it.
    force : bool
        Replace an existing ``out_dir``.
    allow_flips : bool
        Let methods with an ``allow_flips`` parameter return maps with faces they could not
        untangle, and write spheres that have flipped faces.
    pictures : bool
        Render the pictures of the HTML page (``out_dir`` only).
    width, height : int
        Picture size in pixels.
    backend : str
        Renderer backend (``toolkit.pictures.get_renderer``).
    log : callable, optional
        Progress messages.

    Returns
    -------
    dict
        ``rows``: one dict per method, in order: ``method``, ``filter``, ``angle``, ``area``,
        ``stretch_l2``, ``flips``, ``seconds`` (the filter's run), ``error`` (None, or the
        one-line reason it failed: its measures are then None), ``file`` (the written PLY or
        None), ``note``, ``report`` (the filter's report); ``n_faces``, ``n_vertices``,
        ``folder`` and ``html`` (None without ``out_dir``).

    Raises
    ------
    MeshValidationError
        If the mesh is not closed genus 0 (before anything runs or is written).
    GraphError
        On an unknown method.
    """
    say = log or (lambda _m: None)
    chosen = resolve_methods(methods)
    params = dict(params or {})
    unknown = sorted(set(params) - {n for n, _ in chosen})
    if unknown:
        raise GraphError(f"compare: parameters given for methods not run: {', '.join(unknown)}")
    for name, fid in chosen:  # check every method's parameters before anything runs
        registry.get(fid).check_params(dict(params.get(name, {})), f"compare: method '{name}' ({fid})")
    if isinstance(mesh, str):
        from toolkit.io import read_mesh

        label = os.path.basename(mesh)
        mesh = read_mesh(mesh)
    else:
        label = "mesh"
    require_closed_genus0(mesh, label)
    if out_dir is not None and os.path.exists(out_dir) and not force:
        raise MeshIOError(f"{out_dir}: output exists; pass --force to replace it")
    surface = mesh.replace(vertex_attrs={}, face_attrs={})

    rows: list[dict[str, Any]] = []
    spheres: dict[str, np.ndarray] = {}
    for name, fid in chosen:
        row: dict[str, Any] = {
            "method": name,
            "filter": fid,
            "angle": None,
            "area": None,
            "stretch_l2": None,
            "flips": None,
            "seconds": None,
            "error": None,
            "file": None,
            "note": "",
            "report": None,
        }
        t0 = time.perf_counter()
        given = dict(params.get(name, {}))
        if allow_flips and "allow_flips" in registry.get(fid).param_names:
            given.setdefault("allow_flips", True)  # the method returns its folded map; the row counts the flips
        try:
            out, rep = run_filter(registry.get(fid), [surface], given, where=f"compare: method '{name}' ({fid})")
            S = np.asarray(out.vertex_attrs["sphere"], np.float64)
            m = _row_measures(surface, S)
            row.update(
                angle=m["angle"],
                area=m["area"],
                stretch_l2=m["stretch_l2"],
                flips=m["flips"],
                seconds=float(rep.get("run_seconds", time.perf_counter() - t0)),
                report=rep,
                measures=m,
            )
            spheres[name] = S
        except SymsphereError as exc:
            row.update(error=_one_line(f"{type(exc).__name__}: {exc}"), seconds=time.perf_counter() - t0)
        except Exception as exc:  # a bug in one method must not stop the others; still reported
            row.update(error=_one_line(f"internal error: {type(exc).__name__}: {exc}"), seconds=time.perf_counter() - t0)
        rows.append(row)
        say(
            f"{name}: "
            + (row["error"] or f"angle {row['angle']:.3f}, area {row['area']:.3f}, {row['flips']} flips, {row['seconds']:.1f} s")
        )

    result: dict[str, Any] = {
        "rows": rows,
        "n_vertices": mesh.n_vertices,
        "n_faces": mesh.n_faces,
        "folder": None,
        "html": None,
        "input": label,
    }
    if out_dir is None:
        return result
    result.update(
        _write_outputs(
            surface,
            label,
            rows,
            spheres,
            out_dir,
            force=force,
            allow_flips=allow_flips,
            pictures=pictures,
            width=width,
            height=height,
            backend=backend,
            say=say,
        )
    )
    return result


def _write_outputs(
    surface: Mesh,
    label: str,
    rows: list[dict[str, Any]],
    spheres: dict[str, np.ndarray],
    out_dir: str,
    *,
    force: bool,
    allow_flips: bool,
    pictures: bool,
    width: int,
    height: int,
    backend: str,
    say: Callable[[str], None],
) -> dict[str, Any]:
    from toolkit import pictures as R
    from toolkit.io import write_mesh

    out_dir = os.path.abspath(out_dir)
    stem = os.path.splitext(label)[0]
    images: dict[str, list[tuple[str, str]]] = {}
    with atomic_folder(out_dir, force) as tmp:
        renderer = R.get_renderer(backend) if pictures else None
        for row in rows:
            name = row["method"]
            if name not in spheres:
                continue
            S = spheres[name]
            mesh = surface.with_attrs(vertex={"sphere": S})
            if row["flips"] and not allow_flips:
                row["note"] = f"sphere not written: {row['flips']} flipped faces (allow_flips / --allow-flips)"
            else:
                fname = f"{stem}_{name}_sphere.ply"
                write_mesh(sphere_mesh(mesh), os.path.join(tmp, fname), force=True)
                row["file"] = fname
            if renderer is not None:
                images[name] = []
                for kind, caption in PICTURES:
                    img = R.render_scene(
                        R.scene_for(kind, mesh.vertices, mesh.faces, vertex_attrs={"sphere": S}, on_sphere=False),
                        view="front",
                        width=width,
                        height=height,
                        renderer=renderer,
                    )
                    fname = f"{name}_{kind}.png"
                    R.write_png(os.path.join(tmp, fname), img)
                    images[name].append((caption, fname))
                say(f"{name}: pictures")
        page = build_compare_html(
            title=f"symsphere compare: {stem}",
            label=label,
            n_vertices=surface.n_vertices,
            n_faces=surface.n_faces,
            rows=rows,
            images=images,
        )
        with open(os.path.join(tmp, "compare.html"), "w", encoding="utf-8", errors="surrogateescape") as fh:
            fh.write(page)
        table = [{k: v for k, v in row.items() if k not in ("report", "measures")} for row in rows]
        with open(os.path.join(tmp, "compare.json"), "w", encoding="utf-8") as fh:
            json.dump(
                {"input": label, "n_vertices": surface.n_vertices, "n_faces": surface.n_faces, "rows": table},
                fh,
                indent=2,
                default=str,
            )
    return {"folder": out_dir, "html": os.path.join(out_dir, "compare.html")}


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as a plain-text table (one line per method; a failed method shows its reason)."""
    head = [h for _, h, _ in COLUMNS]
    body = []
    for row in rows:
        if row.get("error"):
            body.append([row["method"]] + ["—"] * (len(COLUMNS) - 2) + [format_value(row.get("seconds"), "{:.2f}")])
        else:
            body.append([format_value(row.get(k), f) for k, _, f in COLUMNS])
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) if i == 0 else h.rjust(w) for i, (h, w) in enumerate(zip(head, widths)))]
    for row, cells in zip(rows, body):
        line = "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))
        extra = row.get("error") or row.get("note")
        lines.append(line + (f"  {extra}" if extra else ""))
    return "\n".join(lines)


def build_compare_html(
    *,
    title: str,
    label: str,
    n_vertices: int,
    n_faces: int,
    rows: Sequence[Mapping[str, Any]],
    images: Mapping[str, Sequence[tuple[str, str]]],
) -> str:
    """The one-page comparison: the table, then per method its pictures side by side (pure function)."""
    e = html.escape
    out = page_start(title) + [
        f"<p>{e(label)}: {n_vertices} vertices, {n_faces} faces. Angle: mean |θ − θ*| (radians); "
        "area: Σ|A/ΣA − A*/ΣA*|; L2 stretch normalised (1 ideal); seconds of the method's run.</p>",
        "<table><tr>" + "".join(f"<th>{e(h)}</th>" for _, h, _ in COLUMNS) + "<th>filter</th><th>note</th></tr>",
    ]
    for row in rows:
        cells = [f"<td>{e(row['method'])}</td>"]
        for key, _, fmt in COLUMNS[1:]:
            cells.append(f'<td class="num">{e(format_value(row.get(key), fmt))}</td>')
        note = row.get("error") or row.get("note") or ""
        link = f' <a href="{e(file_url(row["file"]), quote=True)}">sphere PLY</a>' if row.get("file") else ""
        cells.append(f"<td><code>{e(row['filter'])}</code></td><td>{e(note)}{link}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    if images:
        out.append("<h2>Pictures</h2><table><tr><th>method</th>" + "".join(f"<th>{e(c)}</th>" for _, c in PICTURES) + "</tr>")
        for row in rows:
            shots = images.get(row["method"])
            if not shots:
                continue
            out.append(
                f"<tr><td>{e(row['method'])}</td>"
                + "".join(
                    f'<td><img src="{e(file_url(f), quote=True)}" alt="{e(c, quote=True)}" style="max-width:100%"></td>'
                    for c, f in shots
                )
                + "</tr>"
            )
        out.append("</table>")
    params = {row["method"]: shown_params(row["report"]) if row.get("report") else None for row in rows}
    out.append("<h2>Parameters</h2><table><tr><th>method</th><th>parameters</th></tr>")
    for name, value in params.items():
        out.append(f"<tr><td>{e(name)}</td><td><code>{e(json.dumps(value, default=str, sort_keys=True))}</code></td></tr>")
    out.append("</table></body></html>")
    return "\n".join(out)
