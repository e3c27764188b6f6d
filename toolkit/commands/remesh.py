"""``symsphere remesh MESH -o OUT (--level K | --error EPS) [--sphere S.ply] [--report R.json]``."""

from __future__ import annotations

import argparse
import os

from toolkit.errors import SymsphereError

NAME = "remesh"


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help="icosahedral remesh: uniform level K, or adaptive within an error bound")
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT")
    how = p.add_mutually_exclusive_group(required=True)
    how.add_argument("--level", type=int, metavar="K", help="uniform: icosahedron subdivided K times (0-8)")
    how.add_argument("--error", metavar="EPS", help="adaptive: error bound, mesh units or percent of bbox diagonal "
                                                     "(e.g. 0.5%%)")
    p.add_argument("--max-level", type=int, default=None, help="adaptive: deepest subdivision level")
    p.add_argument("--sphere", metavar="SPHERE.ply", help="reuse a parameterization written by symsphere param")
    p.add_argument("--report", metavar="R.json")
    p.add_argument("--uv-atlas", action="store_true", help="also compute a UV atlas of the remesh (xatlas)")
    p.add_argument("--force", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.cli import _write_json
    from toolkit.commands.param import mesh_with_sphere
    from toolkit.graph import run_filter
    from toolkit.io import write_mesh
    from toolkit.io.atomic import check_output_path
    from toolkit.params import parse_cli_value

    check_output_path(args.output, args.force)
    if args.report:
        check_output_path(args.report, args.force)
    where = f"{os.path.basename(args.mesh)}: remesh"
    if args.level is not None:
        spec = registry.get("remesh_uniform")
        params = {"level": args.level, "uv_atlas": args.uv_atlas, "measure": True}
    else:
        spec = registry.get("remesh_adaptive")
        params = {"error": parse_cli_value(args.error), "uv_atlas": args.uv_atlas}
        if args.max_level is not None:
            params["max_level"] = args.max_level
    spec.check_params(dict(params), where)  # bad values fail before the parameterization runs
    mesh, param_report = mesh_with_sphere(args.mesh, args.sphere)
    out, report = run_filter(spec, [mesh], params, where=where)
    if report.get("error_met") is False:
        raise SymsphereError(
            f"{where}: measured Hausdorff {report['hausdorff']:.6g} ({report['hausdorff_pct']:.3f}% of diagonal) "
            f"exceeds the bound {report['resolved']['error']:.6g} with refinement up to level "
            f"{report['resolved']['max_level']}; the parameterization compresses parts of this surface too much "
            "for that depth (nothing written)")
    write_mesh(out, args.output, force=args.force)
    if args.report:
        _write_json(args.report, {"input": os.path.abspath(args.mesh), "output": os.path.abspath(args.output),
                                  "remesh": report, "parameterization": param_report}, force=args.force)
    h = report.get("hausdorff")
    hs = f", Hausdorff {h:.4g} ({report.get('hausdorff_pct', 0):.3f}% of diagonal)" if h is not None else ""
    print(f"{os.path.basename(args.mesh)}: {out.n_faces} faces, {out.n_vertices} vertices{hs}, "
          f"closed genus 0 -> {args.output}")
    return 0
