"""``symsphere param MESH -o OUT [--report REPORT.json]``: the spherical parameterization.

OUT holds the input's vertices in the input's order, moved onto the unit sphere, and the
input's faces (PLY also keeps ``half`` / ``seam`` attributes and the input positions as
``surface``). REPORT holds the measures of every stage, the parameters and the seconds per
stage (``seconds.total``).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

NAME = "param"


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help="map a closed genus-0 mesh bijectively onto the unit sphere")
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="sphere mesh (.ply keeps attributes)")
    p.add_argument("--report", metavar="REPORT.json", help="measures per stage, parameters and seconds")
    p.add_argument("--balance", type=float, default=None,
                   help="angle <-> area trade-off in [0, 1] (0 = angles, 1 = areas; default: the filter's)")
    p.add_argument("--split-mode", choices=("auto", "plane", "voronoi"), default="auto")
    p.add_argument("--force", action="store_true", help="replace existing outputs")
    return p


def parameterize_file(path: str, **params) -> tuple:
    """Read, validate and parameterize ``path``; return ``(mesh with 'sphere', report, read seconds)``."""
    from filters.spherical_parameterize import FILTER
    from toolkit.graph import run_filter
    from toolkit.io import read_mesh

    t = time.perf_counter()
    mesh = read_mesh(path)
    read_seconds = time.perf_counter() - t
    params = {k: v for k, v in params.items() if v is not None}
    out, report = run_filter(FILTER, [mesh], params, where=os.path.basename(path))
    return out, report, read_seconds


def mesh_with_sphere(mesh_path: str, sphere_path: str | None, **params) -> tuple:
    """The mesh of ``mesh_path`` carrying ``sphere``: from ``sphere_path`` (a ``param`` output) or computed.

    Returns ``(mesh, param_report or None)``.
    """
    from toolkit.io import read_mesh
    from toolkit.sphere import attach_sphere
    from toolkit.validate import require_closed_genus0

    if not sphere_path:
        out, report, _ = parameterize_file(mesh_path, **params)
        return out, report
    mesh = read_mesh(mesh_path)
    require_closed_genus0(mesh, os.path.basename(mesh_path))
    return attach_sphere(mesh, read_mesh(sphere_path), os.path.basename(sphere_path)), None


def sphere_mesh(mesh):
    """The output of ``param``: sphere positions as vertices, the input's faces and attributes."""
    attrs = {k: mesh.vertex_attrs[k] for k in mesh.vertex_attrs if k != "sphere"}
    attrs["surface"] = mesh.vertices
    return mesh.replace(vertices=mesh.vertex_attrs["sphere"], vertex_attrs=attrs)


def run(args: argparse.Namespace) -> int:
    from toolkit.cli import _write_json
    from toolkit.io import write_mesh
    from toolkit.io.atomic import check_output_path

    check_output_path(args.output, args.force)
    if args.report:
        check_output_path(args.report, args.force)
    out, report, read_seconds = parameterize_file(args.mesh, balance=args.balance, split_mode=args.split_mode)
    write_mesh(sphere_mesh(out), args.output, force=args.force)
    final = report["final"]
    stages = report.get("stage_seconds", {})
    if args.report:
        _write_json(args.report, {
            "input": os.path.abspath(args.mesh), "output": os.path.abspath(args.output),
            "n_vertices": out.n_vertices, "n_faces": out.n_faces,
            "params": report["params"], "resolved": report["resolved"],
            "measures": {"final": final, **{f"stage:{k}": v for k, v in report.get("stages", {}).items()}},
            "stages": report.get("stages", {}), "final": final,
            "seconds": {**stages, "read": read_seconds, "total": stages.get("total", report["seconds"])},
            "notes": report.get("notes", []), "split": report.get("split"), "plane": report.get("plane"),
            "refine": report.get("refine"), "conformal": report.get("conformal"),
        }, force=args.force)
    print(f"{os.path.basename(args.mesh)}: {out.n_faces} faces on the sphere, {final['flips']} flips, "
          f"angle {final['angle']:.3f}, area {final['area']:.3f}, "
          f"{stages.get('total', report['seconds']):.2f} s -> {args.output}")
    for note in report.get("notes", []):
        print(f"note: {note}", file=sys.stderr)
    return 0
