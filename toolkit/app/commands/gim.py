"""``symsphere gim MESH -o OUT.exr (--size N | --error EPS) [--sphere S.ply] [--preview P.png]``.

With an error bound, the size search stops at ``--max-size``: when no size up to it meets the
bound the command fails naming the best error reached, and writes nothing.

When the command parameterizes the mesh itself and no size meets the error bound, it
parameterizes once more at an area-leaning balance (sampling follows area, so such a map can
reach a bound the default misses) and keeps the better image; the image is computed in memory
and written once, by the ``geometry_image_write`` filter.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from typing import Any

NAME = "gim"
HELP = "octahedral geometry image (EXR), size fixed or picked by an error bound"
FILTER = "geometry_image"
# Balance of the one retry when the default parameterization's image misses the bound.
RETRY_BALANCE = 0.6


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.inputs import PARAMETERIZE, SAMPLED_PURPOSE
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT.exr")
    how = p.add_mutually_exclusive_group()
    add_filter_options(how, FILTER, ("size", "error"))
    add_filter_options(p, FILTER, ("max_size",))
    p.add_argument("--sphere", metavar="SPHERE.ply", help="reuse a parameterization written by symsphere param")
    add_filter_options(
        p,
        PARAMETERIZE,
        ("balance",),
        prefix=f"parameterization run without --sphere (retried once at {RETRY_BALANCE} when "
        "no size meets the bound unless given): ",
    )
    add_filter_options(
        p, PARAMETERIZE, ("purpose",), prefix="parameterization run without --sphere: ", defaults={"purpose": SAMPLED_PURPOSE}
    )
    add_filter_options(p, FILTER, ("octahedral_map", "equalize", "compression"), flags={"octahedral_map": "--map"})
    pixel = p.add_mutually_exclusive_group()  # --half --pixel-type float is a contradiction: a usage error
    add_filter_options(pixel, FILTER, ("pixel_type",))
    pixel.add_argument("--half", action="store_true", help="shorthand for --pixel-type half")
    p.add_argument("--preview", metavar="P.png", help="also write a PNG of the normals")
    p.add_argument("--report", metavar="R.json")
    p.add_argument("--force", action="store_true")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


def keep_better(
    first: tuple[Any, dict[str, Any], dict[str, Any] | None],
    again: Callable[[], tuple[Any, dict[str, Any], dict[str, Any] | None]],
) -> tuple[Any, dict[str, Any], dict[str, Any] | None]:
    """The retry of an image that missed its bound: ``again()`` at :data:`RETRY_BALANCE`, the better one kept.

    ``first`` and ``again()`` are ``(image mesh, geometry_image report, parameterization report)``;
    the kept report says what happened under ``retry``.
    """
    from toolkit import registry
    from toolkit.app.inputs import PARAMETERIZE

    out, report, param_report = first
    default = registry.get(PARAMETERIZE).param("balance").default
    attempt = {"balance": default, "size": report["size"], "error_pct": report["error_pct"]}
    out2, report2, param_report2 = again()
    better = report2["error_met"] or report2["error"] < report["error"]
    if better:
        out, report, param_report = out2, report2, param_report2
    report["retry"] = {"balance": RETRY_BALANCE, "first_attempt": attempt, "kept": "retry" if better else "first"}
    return out, report, param_report


def no_size_meets(where: str, report: dict[str, Any], diagonal: float) -> Exception:
    """The error of a size search that found no size within the bound (nothing is written)."""
    from toolkit.errors import SymsphereError

    return SymsphereError(
        f"{where}: no size up to max_size = {report['resolved_params']['max_size']} meets the bound "
        f"{report['error_bound']:.6g} ({100 * report['error_bound'] / diagonal:.3f}% of diagonal); "
        f"best error reached {report['error']:.6g} ({report['error_pct']:.3f}%) at {report['size']}x{report['size']}"
        "; raise --max-size or the bound (nothing written)"
    )


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.app.inputs import PARAMETERIZE, mesh_with_sphere
    from toolkit.app.options import filter_params, refuse_unused
    from toolkit.app.progress import StageProgress
    from toolkit.errors import ParamError
    from toolkit.execute import run_filter
    from toolkit.io.jsonfile import write_json
    from toolkit.io.paths import check_outputs

    params = filter_params(args, FILTER, where=NAME)
    if "size" in params:
        refuse_unused(NAME, [k for k in ("max_size",) if k in params], "when --error picks the size")
    mapping = filter_params(args, PARAMETERIZE, where=NAME)
    balance, purpose = mapping.get("balance"), mapping["purpose"]
    if args.half:
        params["pixel_type"] = "half"
    if balance is not None and args.sphere:
        raise ParamError("--balance applies to the parameterization gim runs itself; not with --sphere")
    check_outputs(
        {"-o": args.output, "--preview": args.preview, "--report": args.report},
        [args.mesh, args.sphere],
        force=args.force,
        extensions={"-o": (".exr",), "--preview": (".png",)},
    )
    where = f"{os.path.basename(args.mesh)}: gim"
    spec = registry.get(FILTER)
    if params.get("size"):  # refuse a size past the memory budget before parameterizing
        from geometryimage.memory import check_image_memory

        check_image_memory(int(params["size"]), spec.param("samples").default)
    name = os.path.basename(args.mesh)
    with StageProgress(f"{name}: param", quiet=args.quiet) as progress:
        mesh, param_report = mesh_with_sphere(args.mesh, args.sphere, progress, balance=balance, purpose=purpose)
    with StageProgress(f"{name}: gim", quiet=args.quiet) as progress:
        out, report = run_filter(spec, [mesh], params, where=where, progress=progress)
    if report.get("error_met") is False and not (args.sphere or "size" in params or balance is not None):

        def again() -> tuple[Any, dict[str, Any], dict[str, Any] | None]:
            with StageProgress(f"{name}: param (balance {RETRY_BALANCE})", quiet=args.quiet) as progress:
                mesh2, param_report2 = mesh_with_sphere(args.mesh, None, progress, balance=RETRY_BALANCE, purpose=purpose)
            with StageProgress(f"{name}: gim (balance {RETRY_BALANCE})", quiet=args.quiet) as progress:
                out2, report2 = run_filter(spec, [mesh2], params, where=where, progress=progress)
            return out2, report2, param_report2

        out, report, param_report = keep_better((out, report, param_report), again)
    if report.get("error_met") is False and "size" not in params:
        raise no_size_meets(where, report, mesh.bbox_diagonal)
    out, written = registry.get("geometry_image_write").run(out, path=os.path.abspath(args.output), force=args.force)
    report["path"] = written["path"]
    if args.preview:
        from geometryimage.preview import write_normal_preview

        write_normal_preview(out.meta["geometry_image"], args.preview)
    if args.report:
        write_json(
            args.report,
            {
                "input": os.path.abspath(args.mesh),
                "output": os.path.abspath(args.output),
                "geometry_image": report,
                "parameterization": param_report,
            },
            force=args.force,
        )
    n = report.get("size")
    if "retry" in report:
        f = report["retry"]["first_attempt"]
        print(
            f"{os.path.basename(args.mesh)}: {f['size']}x{f['size']} missed the bound ({f['error_pct']:.3f}%); "
            f"parameterized again at balance {RETRY_BALANCE}, kept the {report['retry']['kept']} image"
        )
    warped = " (sample grid equalized)" if report.get("equalize", {}).get("used") else ""
    print(
        f"{os.path.basename(args.mesh)}: {n}x{n} geometry image{warped}, error {report.get('error', float('nan')):.4g} "
        f"({report.get('error_pct', float('nan')):.3f}% of diagonal), PSNR {report.get('psnr', float('nan')):.1f} dB "
        f"-> {args.output}"
    )
    return 0
