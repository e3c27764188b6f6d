"""``symsphere render MESH [--sphere S.ply] --kind K -o OUT.png``: one headless picture (the ``render`` filter)."""

from __future__ import annotations

import argparse
import os

NAME = "render"
HELP = "render a picture (chessboard, normals, distortion, wireframe, seam) to PNG"
DESCRIPTION = (
    "Render a headless PNG of a mesh or of its spherical parameterization. Kinds chessboard, area and "
    "angle need a parameterization: from --sphere, from a 'sphere' attribute of MESH, or computed here."
)
FILTER = "render"


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh", metavar="MESH")
    p.add_argument(
        "--sphere",
        metavar="S.ply",
        help="parameterization of MESH: a PLY with a 'sphere' vertex attribute, or whose vertex "
        "positions are the sphere positions (same vertex and face counts)",
    )
    add_filter_options(p, FILTER, ("kind",), required=("kind",))
    p.add_argument("-o", "--output", required=True, metavar="OUT.png")
    add_filter_options(p, FILTER, ("view", "width", "height"))
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--on-sphere", dest="on_sphere", action="store_true", default=None, help="draw on the sphere (default for --kind normals)"
    )
    g.add_argument("--on-model", dest="on_sphere", action="store_false", help="draw on the model")
    add_filter_options(p, FILTER, ("checker_count", "shading", "backend"))
    p.add_argument("--force", action="store_true", help="replace OUT.png if it exists")


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.app.inputs import PARAMETERIZE
    from toolkit.app.options import filter_params
    from toolkit.errors import ParamError
    from toolkit.io import read_mesh
    from toolkit.io.paths import check_outputs
    from toolkit.pictures import NEEDS_SPHERE
    from toolkit.pictures.renderer import check_frame
    from toolkit.validate import attach_sphere

    params = filter_params(args, FILTER, where=NAME)
    if not args.output.lower().endswith(".png"):
        raise ParamError(f"-o {args.output}: the output must be a .png file")
    check_outputs({"-o": args.output}, [args.mesh, args.sphere], force=args.force)
    width, height = (params.get(k, registry.get(FILTER).param(k).default) for k in ("width", "height"))
    check_frame(width, height, backend="software" if params.get("backend") == "software" else "open3d")
    mesh = read_mesh(args.mesh)
    kind = params["kind"]
    on_sphere = kind == "normals" if args.on_sphere is None else args.on_sphere
    note = ""
    if args.sphere:
        mesh = attach_sphere(mesh, read_mesh(args.sphere), where=args.sphere)
    elif "sphere" not in mesh.vertex_attrs and (kind in NEEDS_SPHERE or on_sphere):
        mesh, _ = registry.get(PARAMETERIZE).run(mesh)
        note = ", parameterized here"
    _, info = registry.get(FILTER).run(mesh, **params, on_sphere=on_sphere, path=os.path.abspath(args.output), force=args.force)
    view, width, height = info["view"], info["width"], info["height"]
    print(
        f"{os.path.basename(args.mesh)}: {kind} ({view}{', on the sphere' if on_sphere else ''}{note}) "
        f"{width}x{height} in {info['seconds']:.2f} s with {info['backend']} -> {args.output}"
    )
    return 0
