"""``symsphere docs build [--check] [--force]``: the filter reference generated from the declarations.

Pages it generated (they start with a generated-by line) are replaced; any other existing file
in their place only with ``--force``. All pages are written or none.
"""

from __future__ import annotations

import argparse

from toolkit.errors import SymsphereError

NAME = "docs"
HELP = "generate the filter reference from the declarations"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=["build"])
    p.add_argument("--folder", default="docs/filters")
    p.add_argument("--check", action="store_true", help="fail if the pages are stale instead of writing")
    p.add_argument("--force", action="store_true", help="also replace files that are not pages it generated")


def run(args: argparse.Namespace) -> int:
    from toolkit import docs

    if args.check:
        old = docs.stale(args.folder)
        if old:
            raise SymsphereError(f"{len(old)} generated doc page(s) are stale (first {old[0]}); run: symsphere docs build")
        print(f"{args.folder}: filter reference is up to date")
        return 0
    written = docs.build(args.folder, force=args.force)
    print(f"wrote {len(written)} pages to {args.folder}")
    return 0
