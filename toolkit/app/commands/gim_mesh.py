"""``symsphere gim-mesh IN.exr -o OUT.ply``: rebuild the mesh of a geometry image."""

from __future__ import annotations

import argparse
import os

NAME = "gim-mesh"
HELP = "rebuild the closed genus-0 mesh of a geometry image EXR"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("image", metavar="IN.exr")
    p.add_argument("-o", "--output", required=True, metavar="OUT")
    p.add_argument("--force", action="store_true")


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.io import writable_extensions, write_mesh
    from toolkit.io.paths import check_outputs

    check_outputs({"-o": args.output}, [args.image], force=args.force, extensions={"-o": writable_extensions()})
    mesh, _ = registry.get("geometry_image_read").run(path=os.path.abspath(args.image))
    mesh = mesh.replace(meta={k: v for k, v in mesh.meta.items() if k != "geometry_image"})
    write_mesh(mesh, args.output, force=args.force)
    print(f"{os.path.basename(args.image)}: {mesh.n_vertices} vertices, {mesh.n_faces} faces -> {args.output}")
    return 0
