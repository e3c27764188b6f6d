"""``symsphere repair MESH -o OUT``: the ``mesh_repair`` filter on one file."""

from __future__ import annotations

import argparse
import os

NAME = "repair"
HELP = "repair a mesh into a closed outward genus-0 one"
FILTER = "mesh_repair"


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    add_filter_options(p, FILTER, ("max_hole_edges", "merge_vertices"))


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.app.options import filter_params
    from toolkit.io import read_mesh, write_mesh
    from toolkit.io.paths import check_outputs

    params = filter_params(args, FILTER, where=NAME)
    from toolkit.io import writable_extensions

    check_outputs({"-o": args.output}, [args.mesh], force=args.force, extensions={"-o": writable_extensions()})
    mesh = read_mesh(args.mesh)
    out, report = registry.get(FILTER).run(mesh, **params)
    write_mesh(out, args.output, force=args.force)
    changed = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in report["changes"].items() if v) or "nothing to change"
    print(
        f"{os.path.basename(args.mesh)}: repaired: {changed}; now {out.n_vertices} vertices, {out.n_faces} faces, "
        f"closed genus 0 -> {args.output}"
    )
    return 0
