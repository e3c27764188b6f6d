"""``symsphere compare MESH [--methods symmetry,zayer,saba,choi] [-o DIR]``: the paper's comparison.

Runs each method (a filter reached through the registry by id; see
:data:`toolkit.app.compare.METHODS`) on MESH and prints one table: angle and area
distortion, L2 stretch, flipped faces and seconds per method. A method that fails is
reported in its row with the reason; the others still run. With ``-o DIR`` it writes each
sphere as PLY, ``compare.json`` and ``compare.html`` (per method the chessboard and the
area map side by side) into DIR, all or nothing; a sphere with flipped faces is written only
with ``--allow-flips``. The exit status is 0 when every method succeeded, 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys

NAME = "compare"
HELP = "run several parameterization methods on a mesh and compare them (table, spheres, HTML)"
DESCRIPTION = __doc__.split("\n\n", 1)[1].replace("\n", " ") if __doc__ else HELP


def configure(p: argparse.ArgumentParser) -> None:
    from toolkit.app.compare import DEFAULT_METHODS, METHODS
    from toolkit.app.options import add_filter_options

    p.add_argument("mesh", metavar="MESH")
    p.add_argument(
        "--methods",
        default=",".join(DEFAULT_METHODS),
        help="comma-separated methods ("
        + ", ".join(f"{k} = {v}" for k, v in METHODS.items())
        + ", or any filter id producing 'sphere'); default %(default)s",
    )
    p.add_argument("-o", "--output", metavar="DIR", help="write the spheres (PLY), compare.json and compare.html here")
    p.add_argument("--force", action="store_true", help="replace DIR if it exists and holds only what symsphere wrote there")
    p.add_argument("--allow-flips", action="store_true", help="also write spheres that have flipped faces")
    p.add_argument("--no-pictures", action="store_true", help="skip the pictures of compare.html")
    add_filter_options(
        p,
        "saba_embedding",
        ("max_seconds", "iterations"),
        flags={"max_seconds": "--saba-max-seconds", "iterations": "--saba-iterations"},
        prefix="saba: ",
    )
    add_filter_options(
        p,
        "zayer_curvilinear",
        ("poles", "north", "south"),
        flags={"poles": "--zayer-poles", "north": "--zayer-north", "south": "--zayer-south"},
        prefix="zayer: ",
    )
    add_filter_options(p, "spherical_parameterize", ("balance",), prefix="symmetry: ")
    add_filter_options(p, "render", ("width", "height", "backend"), prefix="pictures: ", defaults={"width": 480, "height": 360})
    p.add_argument("-q", "--quiet", action="store_true")


def run(args: argparse.Namespace) -> int:
    from toolkit.app.compare import compare, format_table, resolve_methods
    from toolkit.app.options import filter_params
    from toolkit.io.paths import check_output_folder

    chosen = dict(resolve_methods(args.methods))
    by_filter = {fid: name for name, fid in chosen.items()}
    params = {}
    for fid in ("saba_embedding", "zayer_curvilinear", "spherical_parameterize"):
        given = filter_params(args, fid, where=NAME)
        if given and fid in by_filter:
            params[by_filter[fid]] = given
    pictures = filter_params(args, "render", where=NAME)
    if args.output:
        check_output_folder("-o", args.output, [args.mesh], force=args.force)
    log = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr))
    result = compare(
        args.mesh,
        list(chosen),
        params=params,
        out_dir=args.output,
        force=args.force,
        allow_flips=args.allow_flips,
        pictures=not args.no_pictures,
        width=pictures["width"],
        height=pictures["height"],
        backend=pictures.get("backend", "auto"),
        log=log,
    )
    print(f"{result['input']}: {result['n_faces']} faces")
    print(format_table(result["rows"]))
    if result["html"]:
        print(f"-> {result['html']}")
    return 0 if all(r["error"] is None for r in result["rows"]) else 1
