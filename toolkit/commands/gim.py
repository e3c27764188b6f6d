"""``symsphere gim MESH -o OUT.exr (--size N | --error EPS) [--sphere S.ply] [--preview P.png]``."""

from __future__ import annotations

import argparse
import os

NAME = "gim"


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help="octahedral geometry image (EXR), size fixed or picked by an error bound")
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT.exr")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--size", type=int, metavar="N", help="image size, 2^k + 1 (e.g. 257)")
    how.add_argument("--error", metavar="EPS", help="error bound (mesh units or %% of bbox diagonal; default 0.5%%)")
    p.add_argument("--sphere", metavar="SPHERE.ply", help="reuse a parameterization written by symsphere param")
    p.add_argument("--map", choices=("equal_area", "radial"), default="equal_area", help="octahedron <-> sphere map")
    p.add_argument("--half", action="store_true", help="store half floats instead of float32")
    p.add_argument("--equalize", choices=("auto", "on", "off"), default="auto",
                   help="warp the sample grid towards equal surface area per pixel (auto: when the "
                        "parameterization's areas vary)")
    p.add_argument("--compression", choices=("zip", "zips", "zstd", "piz", "none"), default="zip",
                   help="lossless EXR compression (zstd: half the size, needs OpenEXR 3.5+ to read)")
    p.add_argument("--preview", metavar="P.png", help="also write a PNG of the normals")
    p.add_argument("--report", metavar="R.json")
    p.add_argument("--force", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.cli import _write_json
    from toolkit.commands.param import mesh_with_sphere
    from toolkit.graph import run_filter
    from toolkit.io.atomic import check_output_path
    from toolkit.params import parse_cli_value

    for path in (args.output, args.preview, args.report):
        if path:
            check_output_path(path, args.force)
    params = {"path": os.path.abspath(args.output), "force": args.force, "octahedral_map": args.map,
              "pixel_type": "half" if args.half else "float", "equalize": args.equalize,
              "compression": args.compression}
    if args.size:
        from geometryimage.octahedral import is_valid_size
        from toolkit.errors import ParamError

        if not is_valid_size(args.size):
            raise ParamError(f"--size {args.size}: must be 2^k + 1 (3, 5, 9, 17, ..., 1025)")
        params["size"] = args.size
    elif args.error:
        params["error"] = parse_cli_value(args.error)
    where = f"{os.path.basename(args.mesh)}: gim"
    registry.get("geometry_image").check_params(dict(params), where)  # fail before the parameterization
    mesh, param_report = mesh_with_sphere(args.mesh, args.sphere)
    out, report = run_filter(registry.get("geometry_image"), [mesh], params, where=where)
    if args.preview:
        from geometryimage.preview import write_normal_preview

        write_normal_preview(out.meta["geometry_image"], args.preview)
    if args.report:
        _write_json(args.report, {"input": os.path.abspath(args.mesh), "output": os.path.abspath(args.output),
                                  "geometry_image": report, "parameterization": param_report}, force=args.force)
    n = report.get("size")
    warped = " (sample grid equalized)" if report.get("equalize", {}).get("used") else ""
    print(f"{os.path.basename(args.mesh)}: {n}x{n} geometry image{warped}, error {report.get('error', float('nan')):.4g} "
          f"({report.get('error_pct', float('nan')):.3f}% of diagonal), PSNR {report.get('psnr', float('nan')):.1f} dB "
          f"-> {args.output}")
    return 0
