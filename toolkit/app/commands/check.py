"""``symsphere check MESH...``: is each mesh closed, manifold, outward genus 0?"""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

from toolkit.errors import SymsphereError

NAME = "check"
HELP = "check that meshes are closed, manifold, outward genus 0"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("meshes", nargs="+", metavar="MESH")
    p.add_argument("--json", action="store_true", help="print the full topology report as JSON")
    p.add_argument("--open3d", action="store_true", help="also run Open3D's manifold/orientability checks")
    p.add_argument("--full-paths", action="store_true", help="name files by full path in messages")


def _strip(message: str, path: str, name: str) -> str:
    return message.replace(path, name, 1) if message.startswith(path) else message


def run(args: argparse.Namespace) -> int:
    from toolkit.io import read_mesh
    from toolkit.validate import mesh_problems, open3d_topology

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
        t, found = mesh_problems(mesh)  # what every filter's precondition tests
        record: dict[str, Any] = {
            "file": path,
            "ok": not found,
            "problems": found,
            "topology": None if t is None else t.as_dict(),
        }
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
