"""``symsphere filters [show ID]``: the declared filters, or one filter's reference."""

from __future__ import annotations

import argparse
import sys

from toolkit.errors import GraphError, SymsphereError

NAME = "filters"
HELP = "list filters, or show one"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", nargs="?", choices=["list", "show"], default="list")
    p.add_argument("id", nargs="?")
    p.add_argument("--meshlab", action="store_true", help="also list MeshLab's filters")


def run(args: argparse.Namespace) -> int:
    from toolkit import registry
    from toolkit.docs import filter_text

    if args.action == "show":
        if not args.id:
            raise SymsphereError("filters show needs a filter id, e.g. symsphere filters show mesh_repair")
        print(filter_text(registry.get(args.id)))
        return 0
    specs, broken = [], []
    for fid in registry.ids():
        try:
            specs.append(registry.get(fid))
        except GraphError as exc:
            broken.append(str(exc))
    for spec in sorted(specs, key=lambda s: (s.category, s.id)):
        print(f"{spec.id:28s} {spec.category:17s} {spec.summary}")
    for message in broken:
        print(f"warning: {message}", file=sys.stderr)
    if args.meshlab:
        for fid in registry.ids(include_meshlab=True):
            if fid.startswith("meshlab."):
                print(fid)
    else:
        print("\n(plus MeshLab's filters as meshlab.<name>: symsphere filters --meshlab)")
    return 0
