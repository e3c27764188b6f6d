"""``symsphere render MESH [--sphere S.ply] --kind K -o OUT.png``: one headless picture."""

from __future__ import annotations

import argparse
import os

NAME = "render"


def add_parser(subparsers) -> argparse.ArgumentParser:
    from toolkit.pictures import KINDS, VIEWS

    p = subparsers.add_parser(NAME, help="render a picture (chessboard, normals, distortion, wireframe, seam) to PNG",
                              description="Render a headless PNG of a mesh or of its spherical parameterization. "
                                          "Kinds chessboard, area and angle need a parameterization: from --sphere, "
                                          "from a 'sphere' attribute of MESH, or computed here.")
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("--sphere", metavar="S.ply",
                   help="parameterization of MESH: a PLY with a 'sphere' vertex attribute, or whose vertex "
                        "positions are the sphere positions (same vertex and face counts)")
    p.add_argument("--kind", required=True, choices=KINDS)
    p.add_argument("-o", "--output", required=True, metavar="OUT.png")
    p.add_argument("--view", default="front", choices=[*VIEWS, "all"])
    p.add_argument("--width", type=int, default=800)
    p.add_argument("--height", type=int, default=600)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--on-sphere", dest="on_sphere", action="store_true", default=None,
                   help="draw on the sphere (default for --kind normals)")
    g.add_argument("--on-model", dest="on_sphere", action="store_false", help="draw on the model")
    p.add_argument("--checker-count", type=int, default=8, metavar="N", help="chessboard cells along θ (default 8)")
    p.add_argument("--shading", default="auto", choices=["auto", "lit", "flat"])
    p.add_argument("--backend", default="auto", choices=["auto", "open3d", "software"])
    p.add_argument("--force", action="store_true", help="replace OUT.png if it exists")
    return p


def run(args: argparse.Namespace) -> int:
    from filters.render import render
    from toolkit.errors import ParamError
    from toolkit.io import read_mesh
    from toolkit.io.atomic import check_output_path
    from toolkit.pictures import NEEDS_SPHERE, write_png
    from toolkit.report import parameterize
    from toolkit.sphere import attach_sphere

    if not args.output.lower().endswith(".png"):
        raise ParamError(f"-o {args.output}: the output must be a .png file")
    for opt, value in (("--width", args.width), ("--height", args.height)):
        if not 16 <= value <= 8192:
            raise ParamError(f"{opt} {value}: must be between 16 and 8192 pixels")
    if args.checker_count < 1:
        raise ParamError(f"--checker-count {args.checker_count}: must be >= 1")
    check_output_path(args.output, args.force)
    mesh = read_mesh(args.mesh)
    on_sphere = args.kind == "normals" if args.on_sphere is None else args.on_sphere
    note = ""
    if args.sphere:
        mesh = attach_sphere(mesh, read_mesh(args.sphere), where=args.sphere)
    elif "sphere" not in mesh.vertex_attrs and (args.kind in NEEDS_SPHERE or on_sphere):
        mesh, _ = parameterize(mesh)
        note = ", parameterized here"
    image, info = render(mesh.vertices, mesh.faces, kind=args.kind, vertex_attrs=mesh.vertex_attrs,
                         face_attrs=mesh.face_attrs, view=args.view, width=args.width, height=args.height,
                         on_sphere=on_sphere, checker_count=args.checker_count, shading=args.shading,
                         backend=args.backend)
    write_png(args.output, image, force=args.force)
    print(f"{os.path.basename(args.mesh)}: {args.kind} ({args.view}{', on the sphere' if on_sphere else ''}{note}) "
          f"{args.width}x{args.height} in {info['seconds']:.2f} s with {info['backend']} -> {args.output}")
    return 0
