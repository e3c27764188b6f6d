"""``symsphere gim-mesh IN.exr -o OUT.ply``: rebuild the mesh of a geometry image."""

from __future__ import annotations

import argparse
import os

NAME = "gim-mesh"


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help="rebuild the closed genus-0 mesh of a geometry image EXR")
    p.add_argument("image", metavar="IN.exr")
    p.add_argument("-o", "--output", required=True, metavar="OUT")
    p.add_argument("--force", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from filters.geometry_image_read import geometry_image_read
    from toolkit.io import write_mesh
    from toolkit.io.atomic import check_output_path

    check_output_path(args.output, args.force)
    mesh = geometry_image_read(os.path.abspath(args.image))
    mesh = mesh.replace(meta={k: v for k, v in mesh.meta.items() if k != "geometry_image"})
    write_mesh(mesh, args.output, force=args.force)
    print(f"{os.path.basename(args.image)}: {mesh.n_vertices} vertices, {mesh.n_faces} faces -> {args.output}")
    return 0
