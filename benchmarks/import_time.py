"""What ``import symsphere`` costs over starting Python: the median wall time of fresh processes.

Usage: ``python benchmarks/import_time.py [--repeat 7] [--target 0.3]``

Runs ``python -c pass``, ``python -c "import symsphere"`` and, for scale, the first call's
imports (``import symsphere; symsphere.parameterize``) alternately in fresh processes with this
tree on ``PYTHONPATH``, and prints each median and the difference to ``python -c pass``. The
package imports its modules on first use, so the import itself should stay within ``--target``
seconds of an empty interpreter.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

TREE = Path(__file__).resolve().parent.parent

CASES = (
    ("python -c pass", "pass"),
    ("import symsphere", "import symsphere"),
    ("import symsphere; symsphere.parameterize", "import symsphere; symsphere.parameterize"),
)


def _wall(code: str) -> float:
    env = dict(os.environ, PYTHONPATH=str(TREE))
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], cwd=TREE, env=env, check=True)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7, help="fresh processes per case (default 7)")
    ap.add_argument("--target", type=float, default=0.3, help="seconds allowed over python -c pass (default 0.3)")
    args = ap.parse_args()
    times: dict[str, list[float]] = {label: [] for label, _ in CASES}
    for _ in range(max(1, args.repeat)):
        for label, code in CASES:  # alternated, so a busy moment hits every case alike
            times[label].append(_wall(code))
    base = statistics.median(times[CASES[0][0]])
    print(f"{'case':45s} {'median s':>9s} {'over pass':>10s}")
    for label, _ in CASES:
        med = statistics.median(times[label])
        print(f"{label:45s} {med:9.3f} {med - base:10.3f}")
    over = statistics.median(times["import symsphere"]) - base
    print(
        f"import symsphere: {over:.3f} s over python -c pass; target <= {args.target:g} s: "
        f"{'met' if over <= args.target else 'NOT met'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
