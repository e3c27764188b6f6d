"""``symsphere align A B [--sphere-a SA.ply] [--sphere-b SB.ply] -o SB_aligned.ply``: rotate B's sphere onto A's.

OUT is B's parameterization (as ``symsphere param`` writes it: B's vertices in B's order on the
unit sphere, B's faces, B's positions as ``surface``) rotated so that the point ``s`` of A's
sphere corresponds to the point ``s`` of B's (the ``sphere_align`` filter). A missing
``--sphere-a`` / ``--sphere-b`` is computed here. ``--landmarks pairs.csv`` (A's vertex, B's
vertex, one pair a line, an optional header line) then deforms B's map, flip-free, until each
landmark vertex of B sits exactly on A's sphere point of its partner. ``--register`` finally
moves B's map, flip-free (landmarks pinned), until B → sphere → A is as rigid as it can be.
"""

from __future__ import annotations

import argparse
import os

NAME = "align"
HELP = "rotate B's spherical parameterization onto A's (shapes in correspondence)"
FILTER = "sphere_align"


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh_a", metavar="A")
    p.add_argument("mesh_b", metavar="B")
    p.add_argument("--sphere-a", metavar="SA.ply", help="A's parameterization written by symsphere param")
    p.add_argument("--sphere-b", metavar="SB.ply", help="B's parameterization written by symsphere param")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="B's rotated sphere mesh (.ply keeps attributes)")
    add_filter_options(p, FILTER, ("signal", "rotations", "sample_level", "landmarks", "register"))
    p.add_argument("--report", metavar="R.json", help="the rotation, its angle and score")
    p.add_argument("--force", action="store_true", help="replace existing outputs")


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.app.inputs import mesh_with_sphere, sphere_mesh
    from toolkit.app.options import filter_params
    from toolkit.execute import run_filter
    from toolkit.io import writable_extensions, write_mesh
    from toolkit.io.jsonfile import write_json
    from toolkit.io.paths import check_outputs

    spec = registry.get(FILTER)
    params = filter_params(args, FILTER, where=NAME)
    spec.check_params(dict(params), NAME)
    check_outputs(
        {"-o": args.output, "--report": args.report},
        [args.mesh_a, args.mesh_b, args.sphere_a, args.sphere_b, params.get("landmarks") or None],
        force=args.force,
        extensions={"-o": writable_extensions()},
    )
    a, _ = mesh_with_sphere(args.mesh_a, args.sphere_a)
    b, _ = mesh_with_sphere(args.mesh_b, args.sphere_b)
    where = f"{os.path.basename(args.mesh_b)}: align"
    out, report = run_filter(spec, [a, b], params, where=where)
    write_mesh(sphere_mesh(out), args.output, force=args.force)
    if args.report:
        write_json(
            args.report,
            {
                "a": os.path.abspath(args.mesh_a),
                "b": os.path.abspath(args.mesh_b),
                "output": os.path.abspath(args.output),
                "align": report,
            },
            force=args.force,
        )
    matched = (
        f", {report['landmarks']} landmarks matched in {report['landmark_rounds']} rounds "
        f"(residual {report['landmark_residual']:.2g})"
        if report["landmarks"]
        else ""
    )
    if report["registration_iterations"]:
        matched += f", registered in {report['registration_iterations']} iterations"
    print(
        f"{os.path.basename(args.mesh_b)} onto {os.path.basename(args.mesh_a)}: rotation of "
        f"{report['angle_degrees']:.2f} deg, score {report['score']:.4g} (coarse {report['coarse_score']:.4g})"
        f"{matched}, {report['run_seconds']:.2f} s -> {args.output}"
    )
    return 0
