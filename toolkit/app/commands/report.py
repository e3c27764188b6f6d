"""``symsphere report MESH -o DIR [--force]``: run the pipeline and write DIR/report.html."""

from __future__ import annotations

import argparse
import os
import sys

NAME = "report"
HELP = "parameterize, remesh, geometry image, pictures and DIR/report.html"
DESCRIPTION = (
    "Run the spherical parameterization, remesh_uniform and geometry_image on MESH and write the "
    "outputs, PNG pictures and a self-contained report.html into DIR (all or nothing)."
)


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("--force", action="store_true", help="replace DIR if it exists and holds only what symsphere wrote there")
    p.add_argument("--sphere", metavar="S.ply", help="use this parameterization instead of computing one")
    add_filter_options(p, "remesh_uniform", ("level",), prefix="remesh: ", defaults={"level": 4})
    p.add_argument("--no-geometry-image", action="store_true", help="skip the geometry image")
    add_filter_options(p, "render", ("width", "height", "backend"), prefix="pictures: ", defaults={"width": 640, "height": 480})
    p.add_argument("--embed", action="store_true", help="embed the pictures in report.html as data URIs")
    p.add_argument(
        "--sweep",
        nargs="?",
        const="0,0.3,0.6,1",
        metavar="B,B,...",
        help="also parameterize at these balance values (default 0,0.3,0.6,1) and chart this map's "
        "angle/area distortion among theirs",
    )
    p.add_argument("--cache", metavar="DIR", help="reuse unchanged node results (the parameterization) stored in DIR")
    p.add_argument("-q", "--quiet", action="store_true")


def _balances(text: str) -> list[float]:
    from toolkit.errors import ParamError

    try:
        values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise ParamError(f"--sweep {text}: expected comma-separated numbers in [0, 1], e.g. 0,0.3,0.6,1") from None
    if not values or any(not 0.0 <= b <= 1.0 for b in values):
        raise ParamError(f"--sweep {text}: every balance must be in [0, 1]")
    return values


def run(args: argparse.Namespace) -> int:
    from toolkit.app.options import filter_params
    from toolkit.app.report import make_report
    from toolkit.io.paths import check_output_folder

    remesh = filter_params(args, "remesh_uniform", where=NAME)
    check_output_folder("-o", args.output, [args.mesh, args.sphere], force=args.force)
    pictures = filter_params(args, "render", where=NAME)
    sweep = _balances(args.sweep) if args.sweep else None
    log = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr))
    result = make_report(
        args.mesh,
        args.output,
        force=args.force,
        sphere_path=args.sphere,
        width=pictures["width"],
        height=pictures["height"],
        remesh_level=remesh["level"],
        geometry_image=not args.no_geometry_image,
        embed=args.embed,
        backend=pictures.get("backend", "auto"),
        sweep=sweep,
        cache=args.cache,
        log=log,
    )
    total = sum(s for name, s in result["stages"] if not name.startswith(" "))
    for note in result["notes"]:
        print(f"note: {note}", file=sys.stderr)
    print(
        f"{os.path.basename(args.mesh)}: report in {total:.1f} s ({len(result['files'])} files, "
        f"{result['frames']} frames at {result['seconds_per_frame']:.2f} s with {result['renderer']}"
        f"{', cached: ' + ', '.join(result['cached']) if result['cached'] else ''}) "
        f"-> {result['html']}"
    )
    return 0
