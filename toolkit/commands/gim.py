"""``symsphere gim MESH -o OUT.exr (--size N | --error EPS) [--sphere S.ply] [--preview P.png]``."""

from __future__ import annotations

import argparse
import os

NAME = "gim"
# Balance of the one retry when the default parameterization's image misses the bound.
RETRY_BALANCE = 0.6


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(NAME, help="octahedral geometry image (EXR), size fixed or picked by an error bound")
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT.exr")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--size", type=int, metavar="N", help="image size, 2^k + 1 (e.g. 257)")
    how.add_argument("--error", metavar="EPS", help="error bound (mesh units or %% of bbox diagonal; default 0.5%%)")
    p.add_argument("--sphere", metavar="SPHERE.ply", help="reuse a parameterization written by symsphere param")
    p.add_argument("--balance", type=float, default=None,
                   help="balance of the parameterization run without --sphere (default: the filter's, and "
                        f"one retry at {RETRY_BALANCE} when no size meets the bound)")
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
    if args.balance is not None and args.sphere:
        from toolkit.errors import ParamError

        raise ParamError("--balance applies to the parameterization gim runs itself; not with --sphere")
    mesh, param_report = mesh_with_sphere(args.mesh, args.sphere, balance=args.balance)
    out, report = run_filter(registry.get("geometry_image"), [mesh], params, where=where)
    if report.get("error_met") is False and not (args.sphere or args.size or args.balance is not None):
        # Sampling follows area: an area-leaning parameterization can reach a bound the default
        # misses (odedstein scorpion at 0.5 %: 0.861 % at balance 0.3, 0.480 % at 0.6, both 1025²).
        from filters.spherical_parameterize import DEFAULT_BALANCE

        first = {"balance": DEFAULT_BALANCE, "size": report["size"], "error_pct": report["error_pct"]}
        mesh2, param_report2 = mesh_with_sphere(args.mesh, None, balance=RETRY_BALANCE)
        out2, report2 = run_filter(registry.get("geometry_image"), [mesh2], dict(params, path=""), where=where)
        better = report2["error_met"] or report2["error"] < report["error"]
        if better:  # replace the first file (the path was free or --force was given)
            from geometryimage.exr import write_exr

            gi = out2.meta["geometry_image"]
            header = {k: v for k, v in gi.items() if k not in ("array", "channels", "path")}
            header["params"] = dict(header["params"], path=params["path"])
            write_exr(params["path"], gi["array"], gi["channels"], metadata=header, dtype=params["pixel_type"],
                      compression=params["compression"])
            out, report, param_report = out2, report2, param_report2
            report["path"] = params["path"]
        report["retry"] = {"balance": RETRY_BALANCE, "first_attempt": first, "kept": "retry" if better else "first"}
    if args.preview:
        from geometryimage.preview import write_normal_preview

        write_normal_preview(out.meta["geometry_image"], args.preview)
    if args.report:
        _write_json(args.report, {"input": os.path.abspath(args.mesh), "output": os.path.abspath(args.output),
                                  "geometry_image": report, "parameterization": param_report}, force=args.force)
    n = report.get("size")
    if "retry" in report:
        f = report["retry"]["first_attempt"]
        print(f"{os.path.basename(args.mesh)}: {f['size']}x{f['size']} missed the bound ({f['error_pct']:.3f}%); "
              f"parameterized again at balance {RETRY_BALANCE}, kept the {report['retry']['kept']} image")
    warped = " (sample grid equalized)" if report.get("equalize", {}).get("used") else ""
    print(f"{os.path.basename(args.mesh)}: {n}x{n} geometry image{warped}, error {report.get('error', float('nan')):.4g} "
          f"({report.get('error_pct', float('nan')):.3f}% of diagonal), PSNR {report.get('psnr', float('nan')):.1f} dB "
          f"-> {args.output}")
    return 0
