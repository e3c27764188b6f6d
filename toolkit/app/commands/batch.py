"""``symsphere batch GRAPH.toml INPUTS... -o OUTDIR``: run a graph once per input mesh.

Outputs go to ``OUTDIR/<input stem>/<basename of each write node's path>``; the summary to
``OUTDIR/batch_summary.csv`` and ``.json``. Exit code 1 when any input failed.
"""

from __future__ import annotations

import argparse
import os

NAME = "batch"


HELP = "run a graph script once per input mesh (process pool or Dask)"
DESCRIPTION = (
    "Run GRAPH once per input mesh: the graph's read node (or --input-node) reads each input, "
    "every write node writes OUTDIR/<input stem>/<basename of its path>. Inputs whose outputs "
    "are up to date (same graph, parameters, input sha256 and symsphere version) are skipped."
)


def seconds(text: str) -> float:
    """A positive, finite number of seconds; past ``MAX_TIME_LIMIT`` (a week) it is taken as that."""
    import math

    from toolkit.io.meshlab import MAX_TIME_LIMIT

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number of seconds") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number of seconds > 0")
    return min(value, MAX_TIME_LIMIT)


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("graph", metavar="GRAPH.toml")
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="mesh files, globs (quote them) or folders")
    p.add_argument("-o", "--outdir", required=True, metavar="OUTDIR")
    p.add_argument("--workers", type=int, metavar="N", help="parallel workers (default: CPU cores)")
    p.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on Dask: 'local' for a loopback LocalCluster of N worker processes, or a scheduler address tcp://host:port",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="redo inputs whose outputs are up to date, and replace existing files a batch did not write",
    )
    p.add_argument("--input-node", metavar="ID", help="node that reads each input (default: the one 'read' node)")
    p.add_argument("--set", action="append", metavar="NODE.PARAM=VALUE", help="override a parameter")
    from toolkit.app.batch import DEFAULT_TIMEOUT

    p.add_argument(
        "--timeout",
        type=seconds,
        default=DEFAULT_TIMEOUT,
        metavar="SECONDS",
        help=f"an input still running after this long fails (default {DEFAULT_TIMEOUT:g}; longer than a week counts as a week)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no per-input progress lines")


def run(args: argparse.Namespace) -> int:
    from toolkit.app.batch import run_batch
    from toolkit.graph import Graph

    graph = Graph.load(args.graph)
    for item in args.set or []:
        graph.set_from_text(item)
    summary = run_batch(
        graph,
        args.inputs,
        args.outdir,
        workers=args.workers,
        dask=args.dask,
        force=args.force,
        input_node=args.input_node,
        progress=not args.quiet,
        timeout=args.timeout,
    )
    c = summary.counts
    print(
        f"{os.path.basename(args.graph)}: {len(summary.records)} inputs: {c['done']} done, {c['failed']} failed, "
        f"{c['skipped']} skipped in {summary.seconds:.1f} s ({summary.backend}, {summary.workers} workers) "
        f"-> {summary.paths['csv']}"
    )
    return 0 if summary.ok else 1
