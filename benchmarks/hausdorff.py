"""Benchmark of the Hausdorff upper bound: its cost over the sampled part, and how far above the samples it lands.

Run: ``python benchmarks/hausdorff.py [--quick]``

For each pair (the sample mesh against its uniform and adaptive remeshes, a fine icosphere
against a coarse one) it prints the CPU seconds of :func:`toolkit.distance.hausdorff` and of
its sampled part alone (``measure`` with a bound that settles every face at once), the
reported upper bound, the largest sampled distance, the cells the bound evaluated and
whether it converged.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [os.path.dirname(_HERE)] + [p for p in sys.path if os.path.abspath(p or ".") != _HERE]

import toolkit.distance as distance  # noqa: E402
from filters.remesh_adaptive import FILTER as ADAPTIVE  # noqa: E402
from filters.remesh_uniform import FILTER as UNIFORM  # noqa: E402
from filters.spherical_parameterize import FILTER as PARAM  # noqa: E402
from toolkit import shapes  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402


def _cpu(fn, *args, **kwargs):
    t = time.process_time()
    out = fn(*args, **kwargs)
    return time.process_time() - t, out


def _sampled_only(a, b):
    """The sampled part alone: every cell settles on its first bound (an unlimited tolerance)."""
    return distance.hausdorff(a.vertices, a.faces, b.vertices, b.faces, rtol=1e300)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the largest pair")
    args = ap.parse_args()
    spot = read_mesh(os.path.join(os.path.dirname(_HERE), "examples", "spot.obj"))
    param, _ = PARAM.run(spot)
    pairs = [
        ("spot vs uniform level 5", spot, UNIFORM.run(param, level=5)[0]),
        ("spot vs adaptive 0.25%", spot, ADAPTIVE.run(param, error="0.25%")[0]),
    ]
    if not args.quick:
        pairs.append(("icosphere 7 vs icosphere 5", shapes.icosphere(7), shapes.icosphere(5)))
    distance.hausdorff(spot.vertices, spot.faces, spot.vertices, spot.faces, samples=10)  # Open3D's start-up
    print(f"{'pair':28s} {'bound s':>8s} {'sampled s':>9s} {'bound':>11s} {'sampled':>11s} {'cells':>9s} conv")
    for name, a, b in pairs:
        t_bound, h = _cpu(distance.hausdorff, a.vertices, a.faces, b.vertices, b.faces)
        t_sampled, _ = _cpu(_sampled_only, a, b)
        sampled = max(h["sampled_ab"], h["sampled_ba"])
        print(
            f"{name:28s} {t_bound:8.2f} {t_sampled:9.2f} {h['hausdorff']:11.6g} {sampled:11.6g} "
            f"{h['bound_cells']:9d} {h['bound_converged']}"
        )


if __name__ == "__main__":
    main()
