"""Adaptive remesh against quadric edge collapse at the same measured two-sided Hausdorff distance.

Run: ``python benchmarks/adaptive.py [--meshes bunny,spot] [--bounds 0.5,1,0.25] [--cache DIR]
[--target 2]``

For each mesh and bound (% of the bbox diagonal) the map ``symsphere remesh`` makes (purpose
``sampling``; cached as ``<cache>/<mesh>.npy`` when ``--cache`` is given, as in ``benchmarks/downstream.py``)
is remeshed by ``filters.remesh_adaptive``; its Hausdorff distance to the input is measured with
the downstream benchmark's tool (pymeshlab ``get_hausdorff_distance`` both ways, 500k face samples
per direction, Hausdorff = the largest distance over vertices and samples, % of the diagonal).
pymeshlab's ``meshing_decimation_quadric_edge_collapse`` of the input is then bisected on its
target face count for the fewest faces whose Hausdorff (same tool) is at most ours. Printed: our
faces, our measured Hausdorff, the quadric edge collapse's faces, their ratio and whether the ratio
is within ``--target``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [os.path.dirname(_HERE), _HERE] + [p for p in sys.path if os.path.abspath(p or ".") != _HERE]

from downstream import MESHES, SHARED, error_pct, our_map  # noqa: E402

from filters.remesh_adaptive import remesh_adaptive  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402


def quadric(V, F, faces: int):
    """pymeshlab quadric edge collapse of (V, F) to ``faces`` faces, its default settings."""
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(V, np.float64), face_matrix=np.asarray(F, np.int32)))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(faces))
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


def quadric_faces_at(V, F, hausdorff_pct: float, hi: int) -> tuple[int, float]:
    """Fewest quadric-edge-collapse faces (47 counts up to ``hi``) with a measured Hausdorff <= ``hausdorff_pct``.

    The measured distance is not monotone in the face count (and its samples differ per call), so
    the grid is scanned upwards from ``hi / 6`` and the first count that reaches the distance wins:
    the count most favourable to the quadric edge collapse.
    """
    for n in np.unique(np.geomspace(max(hi / 6, 20), hi, 47).astype(int)):
        R, G = quadric(V, F, n)
        h = error_pct(V, F, R, G)[1]
        if h <= hausdorff_pct:
            return len(G), h
    return hi, float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default="bunny,spot")
    ap.add_argument("--bounds", default="0.5,1,0.25", help="error bounds, %% of the bbox diagonal")
    ap.add_argument("--cache", default=None, help="folder for the maps (<mesh>.npy), reused when present")
    ap.add_argument("--target", type=float, default=2.0, help="largest ratio ours / quadric that counts as met")
    args = ap.parse_args(argv)
    print("| mesh | bound % | faces | Hausdorff % (measured) | error_met | QEC faces | ratio | met | seconds |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.meshes.split(","):
        mesh = read_mesh(os.path.join(SHARED, "meshes", MESHES[name]))
        V, F = mesh.vertices, mesh.faces
        S, _ = our_map(name, V, F, args.cache, "sampling")
        diag = float(np.linalg.norm(np.ptp(V, axis=0)))
        for bound in (float(b) for b in args.bounds.split(",")):
            t = time.perf_counter()
            r = remesh_adaptive(V, F, sphere=S, error=bound * diag / 100.0)
            seconds = time.perf_counter() - t
            h = error_pct(V, F, r["vertices"], r["faces"])[1]
            met = r["hausdorff"]["hausdorff"] <= bound * diag / 100.0
            q, qh = quadric_faces_at(V, F, h, hi=max(2 * len(r["faces"]), 100))
            ratio = len(r["faces"]) / q
            print(
                f"| {name} | {bound:g} | {len(r['faces'])} | {h:.3f} | {met} | {q} (at {qh:.3f}) | {ratio:.2f} | "
                f"{'met' if ratio <= args.target else 'not met'} | {seconds:.1f} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
