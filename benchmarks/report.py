"""End-to-end timings of the CLI on spot: ``symsphere report``, ``symsphere gim --sphere``, ``--help``.

Usage: ``python benchmarks/report.py [--baseline DIR] [--repeat 2] [--mesh examples/spot.obj]``

Each command runs in a fresh process (``python -m toolkit.app.cli`` with this tree on
``PYTHONPATH``); wall and CPU seconds (user + system of the child) are the best of ``--repeat``.
With ``--baseline`` (another checkout of the project, e.g. ``git archive <commit> | tar -x -C DIR``)
the same commands run from it, alternating with this tree, and the table gives the ratio
this/baseline (CPU) and whether the report's pictures and the geometry image's pixels are
identical. Targets (this tree): report <= 8 s, gim after the parameterization <= 2 s (the
``gim`` row includes start-up and the Open3D import), ``--help`` <= 0.3 s.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TREE = HERE.parent


def _run(tree: Path, args: list[str]) -> tuple[float, float]:
    env = dict(os.environ, PYTHONPATH=str(tree))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "toolkit.app.cli", *args],
        cwd=tree,
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _pngs_identical(a: Path, b: Path) -> str:
    from PIL import Image

    names = sorted(p.name for p in a.glob("*.png"))
    if names != sorted(p.name for p in b.glob("*.png")):
        return "different picture sets"
    same = [np.array_equal(np.asarray(Image.open(a / n)), np.asarray(Image.open(b / n))) for n in names]
    return f"{sum(same)}/{len(same)} pictures pixel-identical"


def _exr_identical(a: Path, b: Path) -> str:
    sys.path.insert(0, str(TREE))
    from geometryimage.exr import read_exr

    x, y = read_exr(str(a))[0], read_exr(str(b))[0]
    return "image pixel-identical" if x.shape == y.shape and np.array_equal(x, y) else "image DIFFERS"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, help="another checkout to compare with, run in the same session")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--mesh", type=Path, default=TREE / "examples" / "spot.obj")
    args = ap.parse_args()
    mesh = args.mesh.resolve()
    trees = {"this": TREE} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        sphere = out / "sphere.ply"
        _run(TREE, ["param", str(mesh), "-o", str(sphere)])
        commands = {
            "report": lambda name: ["report", str(mesh), "-o", str(out / f"report_{name}"), "--force"],
            "gim --sphere (0.5%)": lambda name: [
                "gim",
                str(mesh),
                "--sphere",
                str(sphere),
                "-o",
                str(out / f"{name}.exr"),
                "--force",
            ],
            "--help": lambda name: ["--help"],
        }
        best: dict[tuple[str, str], tuple[float, float]] = {}
        for _ in range(args.repeat):
            for cmd, argv in commands.items():
                for name, tree in trees.items():  # alternating, so both see the same load
                    wall, cpu = _run(tree, argv(name))
                    key = (cmd, name)
                    if key not in best or wall < best[key][0]:
                        best[key] = (wall, cpu)
        targets = {"report": 8.0, "gim --sphere (0.5%)": 2.0, "--help": 0.3}
        print(f"{mesh.name}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; best of {args.repeat}")
        print(
            f"{'command':<22} {'this wall / CPU s':>18} "
            + (f"{'baseline wall / CPU s':>22} {'CPU ratio':>9} " if args.baseline else "")
            + " target"
        )
        for cmd in commands:
            w, c = best[(cmd, "this")]
            row = f"{cmd:<22} {w:8.2f} / {c:6.2f} "
            if args.baseline:
                bw, bc = best[(cmd, "baseline")]
                row += f"{bw:11.2f} / {bc:7.2f} {c / bc:9.2f} "
            print(row + f" <= {targets[cmd]:g} s: " + ("OK" if w <= targets[cmd] else "MISSED"))
        if args.baseline:
            print(
                "report:",
                _pngs_identical(out / "report_this", out / "report_baseline"),
                "; gim:",
                _exr_identical(out / "this.exr", out / "baseline.exr"),
            )


if __name__ == "__main__":
    here = str(HERE)
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != here]
    main()
