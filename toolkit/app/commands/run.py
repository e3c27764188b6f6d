"""``symsphere run GRAPH.toml``: run a graph script."""

from __future__ import annotations

import argparse
import os

NAME = "run"
HELP = "run a graph script (TOML)"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("graph", metavar="GRAPH.toml")
    p.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE", help="override a parameter")
    p.add_argument("--target", action="append", metavar="NODE", help="run only what NODE needs")
    p.add_argument("--force", action="store_true", help="let writers replace existing files")
    p.add_argument("--report", metavar="REPORT.json", help="write every node's report")
    p.add_argument("--cache", metavar="DIR", help="reuse unchanged node results stored in DIR")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from toolkit.cache import Cache
    from toolkit.graph import Graph
    from toolkit.io.jsonfile import write_json
    from toolkit.io.paths import check_cache_folder, check_outputs

    graph = Graph.load(args.graph)
    for item in args.set or []:
        graph.set_from_text(item)
    reads, writes = graph.files()
    from toolkit.graph import provenance_path

    written = [p for *_, p in writes]
    check_outputs(
        {"--report": args.report},
        [args.graph] + [p for *_, p in reads] + written + [provenance_path(p) for p in written],
        force=args.force,
    )
    if args.cache:
        check_cache_folder("--cache", args.cache, [args.report, *written])
    cache = Cache(args.cache) if args.cache else None
    result = graph.run(args.target or None, progress=not args.quiet, force=args.force, cache=cache)
    total = sum(r["run_seconds"] for r in result.reports.values())
    print(f"{os.path.basename(args.graph)}: ran {len(result.order)} nodes in {total:.2f} s")
    if args.report:
        write_json(args.report, {"graph": os.path.abspath(args.graph), "nodes": result.reports}, force=args.force)
    return 0
