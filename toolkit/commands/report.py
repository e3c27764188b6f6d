"""``symsphere report MESH -o DIR [--force]``: run the pipeline and write DIR/report.html."""

from __future__ import annotations

import argparse
import os
import sys

NAME = "report"


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(NAME, help="parameterize, remesh, geometry image, pictures and DIR/report.html",
                              description="Run the spherical parameterization (and remesh_uniform + geometry_image "
                                          "when available) on MESH and write the outputs, PNG pictures and a "
                                          "self-contained report.html into DIR (all or nothing).")
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("--force", action="store_true", help="replace DIR if it exists")
    p.add_argument("--sphere", metavar="S.ply", help="use this parameterization instead of computing one")
    p.add_argument("--level", type=int, default=4, help="remesh_uniform level (default 4)")
    p.add_argument("--no-geometry-image", action="store_true", help="skip the geometry image")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--embed", action="store_true", help="embed the pictures in report.html as data URIs")
    p.add_argument("--backend", default="auto", choices=["auto", "open3d", "software"])
    p.add_argument("-q", "--quiet", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from toolkit.errors import ParamError
    from toolkit.report import make_report

    for opt, value in (("--width", args.width), ("--height", args.height)):
        if not 16 <= value <= 8192:
            raise ParamError(f"{opt} {value}: must be between 16 and 8192 pixels")
    if not 0 <= args.level <= 8:
        raise ParamError(f"--level {args.level}: must be between 0 and 8")
    log = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr))
    result = make_report(args.mesh, args.output, force=args.force, sphere_path=args.sphere, width=args.width,
                         height=args.height, remesh_level=args.level, geometry_image=not args.no_geometry_image,
                         embed=args.embed, backend=args.backend, log=log)
    total = sum(s for name, s in result["stages"] if not name.startswith(" "))
    for note in result["notes"]:
        print(f"note: {note}", file=sys.stderr)
    print(f"{os.path.basename(args.mesh)}: report in {total:.1f} s ({len(result['files'])} files, "
          f"{result['frames']} frames at {result['seconds_per_frame']:.2f} s with {result['renderer']}) "
          f"-> {result['html']}")
    return 0
