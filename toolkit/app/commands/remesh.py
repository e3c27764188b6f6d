"""``symsphere remesh MESH -o OUT (--level K | --error EPS) [--sphere S.ply] [--report R.json]``."""

from __future__ import annotations

import argparse
import os
from typing import Any

NAME = "remesh"
HELP = "icosahedral remesh: uniform level K, or adaptive within an error bound"
UNIFORM, ADAPTIVE = "remesh_uniform", "remesh_adaptive"


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.inputs import PARAMETERIZE, SAMPLED_PURPOSE
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT")
    how = p.add_mutually_exclusive_group(required=True)
    add_filter_options(how, UNIFORM, ("level",), prefix="uniform: ")
    add_filter_options(how, ADAPTIVE, ("error",), prefix="adaptive: ")
    add_filter_options(p, ADAPTIVE, ("max_level", "max_faces"), prefix="adaptive: ")
    add_filter_options(p, UNIFORM, ("uv_atlas",))
    p.add_argument("--sphere", metavar="SPHERE.ply", help="reuse a parameterization written by symsphere param")
    add_filter_options(
        p, PARAMETERIZE, ("purpose",), prefix="parameterization run without --sphere: ", defaults={"purpose": SAMPLED_PURPOSE}
    )
    p.add_argument("--report", metavar="R.json")
    p.add_argument("--force", action="store_true")


def unmet_bound(where: str, report: dict[str, Any]) -> Exception:
    """The error of an adaptive remesh whose measured distance exceeds its bound (nothing is written)."""
    from toolkit.errors import SymsphereError

    return SymsphereError(
        f"{where}: measured Hausdorff {report['hausdorff']:.6g} ({report['hausdorff_pct']:.3f}% of diagonal) "
        f"exceeds the bound {report['resolved_params']['error']:.6g} with refinement up to level "
        f"{report['resolved_params']['max_level']}; the parameterization compresses parts of this surface too much "
        "for that depth (nothing written)"
    )


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.app.inputs import PARAMETERIZE, mesh_with_sphere
    from toolkit.app.options import filter_params, refuse_unused
    from toolkit.execute import run_filter
    from toolkit.io import write_mesh
    from toolkit.io.jsonfile import write_json
    from toolkit.io.paths import check_outputs

    uniform = filter_params(args, UNIFORM, where=NAME)
    adaptive = filter_params(args, ADAPTIVE, where=NAME)
    if "level" in uniform:
        refuse_unused(NAME, [k for k in ("max_level", "max_faces") if k in adaptive], "to the adaptive remesh (--error)")
        spec, params = registry.get(UNIFORM), dict(uniform, measure=True)
    else:
        spec, params = registry.get(ADAPTIVE), adaptive
        if "uv_atlas" in uniform:
            params["uv_atlas"] = uniform["uv_atlas"]
    spec.check_params(dict(params), NAME)
    from toolkit.errors import ParamError
    from toolkit.io import UV_EXTENSIONS, writable_extensions

    if params.get("uv_atlas") and os.path.splitext(args.output)[1].lower() not in UV_EXTENSIONS:
        raise ParamError(f"-o {args.output}: --uv-atlas needs a format that stores per-corner UVs: {' or '.join(UV_EXTENSIONS)}")
    check_outputs(
        {"-o": args.output, "--report": args.report},
        [args.mesh, args.sphere],
        force=args.force,
        extensions={"-o": writable_extensions()},
    )
    where = f"{os.path.basename(args.mesh)}: remesh"
    purpose = filter_params(args, PARAMETERIZE, where=NAME)["purpose"]
    mesh, param_report = mesh_with_sphere(args.mesh, args.sphere, purpose=purpose)
    out, report = run_filter(spec, [mesh], params, where=where)
    if report.get("error_met") is False:
        raise unmet_bound(where, report)
    write_mesh(out, args.output, force=args.force)
    if args.report:
        write_json(
            args.report,
            {
                "input": os.path.abspath(args.mesh),
                "output": os.path.abspath(args.output),
                "remesh": report,
                "parameterization": param_report,
            },
            force=args.force,
        )
    h = report.get("hausdorff")
    hs = f", Hausdorff {h:.4g} ({report.get('hausdorff_pct', 0):.3f}% of diagonal)" if h is not None else ""
    print(f"{os.path.basename(args.mesh)}: {out.n_faces} faces, {out.n_vertices} vertices{hs}, closed genus 0 -> {args.output}")
    return 0
