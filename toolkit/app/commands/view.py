"""``symsphere view MESH [--sphere S.ply] [--remesh R.ply] [--gim G.exr] [--screenshot OUT.png]``.

An interactive polyscope window with the model and its sphere side by side (chessboard in
(θ, φ), log area ratio, angle distortion, halves, seam), plus a remesh and a geometry image when
given. ``--screenshot`` draws one frame without a window (polyscope on EGL, else
toolkit.pictures). Needs the ``view`` extra: ``pip install "symsphere[view]"``.
"""

from __future__ import annotations

import argparse
import os

NAME = "view"
HELP = "interactive viewer: model and sphere side by side with distortion, halves and seam (polyscope)"
DESCRIPTION = __doc__.split("\n\n", 1)[1].strip()


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.view import SHOW

    p.add_argument("mesh", metavar="MESH")
    p.add_argument(
        "--sphere",
        metavar="S.ply",
        help="parameterization of MESH written by symsphere param (default: a 'sphere' attribute of MESH, or computed)",
    )
    p.add_argument("--remesh", metavar="R.ply", help="also show this remesh")
    p.add_argument("--gim", metavar="G.exr", help="also show the mesh rebuilt from this geometry image")
    p.add_argument("--screenshot", metavar="OUT.png", help="write one frame to OUT.png instead of a window")
    p.add_argument("--show", choices=SHOW, default="checker", help="quantity shown first (default: checker)")
    p.add_argument("--width", type=int, default=1280, help="screenshot width in pixels")
    p.add_argument("--height", type=int, default=640, help="screenshot height in pixels")
    p.add_argument("--checker-count", type=int, default=8, metavar="N", help="checker rows in θ (2N columns in φ)")
    p.add_argument(
        "--backend",
        choices=("auto", "polyscope", "pictures"),
        default="auto",
        help="screenshot drawer: polyscope on EGL, toolkit.pictures, or auto (EGL, else pictures)",
    )
    p.add_argument("--force", action="store_true", help="replace OUT.png if it exists")


def run(args: argparse.Namespace) -> int:
    import sys

    from toolkit.app.view import view
    from toolkit.errors import ParamError
    from toolkit.io.paths import check_outputs

    if args.width < 16 or args.height < 16:
        raise ParamError(f"--width/--height {args.width}x{args.height}: must be at least 16x16")
    if args.checker_count < 1:
        raise ParamError(f"--checker-count {args.checker_count}: must be at least 1")
    check_outputs({"--screenshot": args.screenshot}, [args.mesh, args.sphere, args.remesh, args.gim], force=args.force)
    info = view(
        args.mesh,
        args.sphere,
        remesh=args.remesh,
        gim=args.gim,
        screenshot=args.screenshot,
        show=args.show,
        width=args.width,
        height=args.height,
        checker_count=args.checker_count,
        backend=args.backend,
        force=args.force,
    )
    if info["note"]:
        print(f"note: {info['note']}", file=sys.stderr)
    if info["screenshot"]:
        print(
            f"{os.path.basename(args.mesh)}: {', '.join(info['structures'])} ({args.show}) "
            f"{args.width}x{args.height} with {info['backend']} -> {info['screenshot']}"
        )
    return 0
