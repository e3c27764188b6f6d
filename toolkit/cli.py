"""The ``symsphere`` command line.

Every user error ends as one line ``<ErrorType>: <message>`` on stderr and a non-zero
exit code (1 for bad input, 2 for bad usage); set ``SYMSPHERE_DEBUG=1`` for tracebacks.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from typing import Any

from toolkit.errors import SymsphereError

COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {}


def command(name: str):
    def deco(fn):
        COMMANDS[name] = fn
        return fn

    return deco


# ------------------------------------------------------------------- commands
@command("check")
def cmd_check(args: argparse.Namespace) -> int:
    from toolkit.io import read_mesh
    from toolkit.validate import open3d_topology, problems, topology

    failed = 0
    results = []
    for path in args.meshes:
        name = os.path.basename(path) if not args.full_paths else path
        try:
            mesh = read_mesh(path)
        except SymsphereError as exc:
            print(f"{_strip(str(exc), path, name)}", file=sys.stderr if not args.json else sys.stdout)
            results.append({"file": path, "ok": False, "problems": [str(exc)]})
            failed += 1
            continue
        t = topology(mesh)
        found = problems(t)
        record: dict[str, Any] = {"file": path, "ok": not found, "problems": found, "topology": t.as_dict()}
        if args.open3d:
            record["open3d"] = open3d_topology(mesh)
        results.append(record)
        if not args.json:
            if found:
                for line in found:
                    print(f"{name}: {line}", file=sys.stderr)
            else:
                print(f"{name}: ok: closed genus 0, outward, {t.n_vertices} vertices, {t.n_faces} faces")
            if args.open3d:
                print(f"{name}: open3d: {record['open3d']}")
        failed += bool(found)
    if args.json:
        print(json.dumps(results if len(results) > 1 else results[0], indent=2, default=str))
    return 1 if failed else 0


def _strip(message: str, path: str, name: str) -> str:
    return message.replace(path, name, 1) if message.startswith(path) else message


@command("repair")
def cmd_repair(args: argparse.Namespace) -> int:
    from filters.mesh_repair import FILTER
    from toolkit.io import read_mesh, write_mesh
    from toolkit.io.atomic import check_output_path

    check_output_path(args.output, args.force)
    mesh = read_mesh(args.mesh)
    out, report = FILTER.run(mesh, max_hole_edges=args.max_hole_edges, merge_vertices=not args.no_merge)
    write_mesh(out, args.output, force=args.force)
    changed = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in report["changes"].items() if v) or "nothing to change"
    print(f"{os.path.basename(args.mesh)}: repaired: {changed}; now {out.n_vertices} vertices, {out.n_faces} faces, "
          f"closed genus 0 -> {args.output}")
    return 0


@command("filters")
def cmd_filters(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.docs import filter_text

    if args.action == "show":
        if not args.id:
            raise SymsphereError("filters show needs a filter id, e.g. symsphere filters show mesh_repair")
        print(filter_text(registry.get(args.id)))
        return 0
    for spec in sorted(registry.all_specs(), key=lambda s: (s.category, s.id)):
        print(f"{spec.id:28s} {spec.category:17s} {spec.summary}")
    if args.meshlab:
        from toolkit import meshlab

        for name in meshlab.filter_names():
            print(f"meshlab.{name}")
    else:
        print("\n(plus MeshLab's filters as meshlab.<name>: symsphere filters --meshlab)")
    return 0


@command("run")
def cmd_run(args: argparse.Namespace) -> int:
    from toolkit.graph import Graph

    graph = Graph.load(args.graph)
    for item in args.set or []:
        graph.set_from_text(item)
    cache = None
    if args.cache:
        from toolkit.cache import Cache

        cache = Cache(args.cache)
    result = graph.run(args.target or None, progress=not args.quiet, force=args.force, cache=cache)
    total = sum(r["seconds"] for r in result.reports.values())
    print(f"{os.path.basename(args.graph)}: ran {len(result.order)} nodes in {total:.2f} s")
    if args.report:
        _write_json(args.report, {"graph": os.path.abspath(args.graph), "nodes": result.reports}, args.force)
    return 0


@command("docs")
def cmd_docs(args: argparse.Namespace) -> int:
    from toolkit import docs

    folder = args.folder
    if args.check:
        old = docs.stale(folder)
        if old:
            raise SymsphereError(f"{len(old)} generated doc page(s) are stale (first {old[0]}); "
                                 "run: symsphere docs build")
        print(f"{folder}: filter reference is up to date")
        return 0
    written = docs.build(folder)
    print(f"wrote {len(written)} pages to {folder}")
    return 0


def _write_json(path: str, data: Any, force: bool = True) -> None:
    from toolkit.io.atomic import write_json

    write_json(path, data, force=force)


# --------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    from toolkit import __version__

    ap = argparse.ArgumentParser(prog="symsphere", description=(
        "Spherical parameterization by symmetry analysis, icosahedral remeshing and geometry images."))
    ap.add_argument("--version", action="version", version=f"symsphere {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("check", help="check that meshes are closed, manifold, outward genus 0")
    p.add_argument("meshes", nargs="+", metavar="MESH")
    p.add_argument("--json", action="store_true", help="print the full topology report as JSON")
    p.add_argument("--open3d", action="store_true", help="also run Open3D's manifold/orientability checks")
    p.add_argument("--full-paths", action="store_true", help="name files by full path in messages")

    p = sub.add_parser("repair", help="repair a mesh into a closed outward genus-0 one")
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, metavar="OUT")
    p.add_argument("--force", action="store_true", help="replace OUT if it exists")
    p.add_argument("--max-hole-edges", type=int, default=0, metavar="N", help="close holes of at most N edges")
    p.add_argument("--no-merge", action="store_true", help="do not merge coincident boundary vertices")

    p = sub.add_parser("filters", help="list filters, or show one")
    p.add_argument("action", nargs="?", choices=["list", "show"], default="list")
    p.add_argument("id", nargs="?")
    p.add_argument("--meshlab", action="store_true", help="also list MeshLab's filters")

    p = sub.add_parser("run", help="run a graph script (TOML)")
    p.add_argument("graph", metavar="GRAPH.toml")
    p.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE", help="override a parameter")
    p.add_argument("--target", action="append", metavar="NODE", help="run only what NODE needs")
    p.add_argument("--force", action="store_true", help="let writers replace existing files")
    p.add_argument("--report", metavar="REPORT.json", help="write every node's report")
    p.add_argument("--cache", metavar="DIR", help="reuse unchanged node results stored in DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")

    p = sub.add_parser("docs", help="generate the filter reference from the declarations")
    p.add_argument("action", choices=["build"])
    p.add_argument("--folder", default="docs/filters")
    p.add_argument("--check", action="store_true", help="fail if the pages are stale instead of writing")

    for mod in _command_modules():
        mod.add_parser(sub)
        COMMANDS[mod.NAME] = mod.run
    return ap


def _command_modules() -> list[Any]:
    import importlib
    import pkgutil

    from toolkit import commands

    return [importlib.import_module(f"toolkit.commands.{m.name}")
            for m in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name)]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except SymsphereError as exc:
        if os.environ.get("SYMSPHERE_DEBUG"):
            raise
        name = type(exc).__name__ if type(exc).__name__ != "SymsphereError" else "error"
        print(f"{name}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: still one line, with a hint for reporting it
        if os.environ.get("SYMSPHERE_DEBUG"):
            raise
        print(f"internal error: {type(exc).__name__}: {exc} (set SYMSPHERE_DEBUG=1 for a traceback)",
              file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
