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

NAME = "param"
HELP = "map a closed genus-0 mesh bijectively onto the unit sphere"
FILTER = "spherical_parameterize"


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="sphere mesh (.ply keeps attributes)")
    p.add_argument("--report", metavar="REPORT.json", help="measures per stage, parameters and seconds")
    add_filter_options(p, FILTER, ("balance", "split_mode", "method", "relax_iterations", "relax_seconds", "purpose"))
    p.add_argument("--force", action="store_true", help="replace existing outputs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> int:
    from toolkit.app.inputs import parameterize_file, sphere_mesh
    from toolkit.app.options import filter_params
    from toolkit.app.progress import StageProgress
    from toolkit.execute import shown_params
    from toolkit.io import write_mesh
    from toolkit.io.jsonfile import write_json
    from toolkit.io.paths import check_outputs

    params = filter_params(args, FILTER, where=NAME)
    from toolkit.io import writable_extensions

    check_outputs(
        {"-o": args.output, "--report": args.report}, [args.mesh], force=args.force, extensions={"-o": writable_extensions()}
    )
    with StageProgress(f"{os.path.basename(args.mesh)}: param", quiet=args.quiet) as progress:
        out, report, read_seconds = parameterize_file(args.mesh, progress, **params)
    write_mesh(sphere_mesh(out), args.output, force=args.force)
    final = report["final"]
    stages = report.get("seconds", {})
    if args.report:
        write_json(
            args.report,
            {
                "input": os.path.abspath(args.mesh),
                "output": os.path.abspath(args.output),
                "n_vertices": out.n_vertices,
                "n_faces": out.n_faces,
                "path": report.get("path"),
                "params": shown_params(report),
                "resolved": report["resolved_params"],
                "measures": {"final": final, **{f"stage:{k}": v for k, v in report.get("stages", {}).items()}},
                "stages": report.get("stages", {}),
                "final": final,
                "seconds": {**stages, "read": read_seconds, "total": stages.get("total", report["run_seconds"])},
                "notes": report.get("notes", []),
                "split": report.get("split"),
                "plane": report.get("plane"),
                "refine": report.get("refine"),
                "conformal": report.get("conformal"),
                "orientation": report.get("orientation"),
                "estimate": report.get("estimate"),
                "sampling": report.get("sampling"),
            },
            force=args.force,
        )
    print(
        f"{os.path.basename(args.mesh)}: {out.n_faces} faces on the sphere, {final['flips']} flips, "
        f"angle {final['angle']:.3f}, area {final['area']:.3f}, "
        f"{stages.get('total', report['run_seconds']):.2f} s -> {args.output}"
    )
    for note in report.get("notes", []):
        print(f"note: {note}", file=sys.stderr)
    return 0
