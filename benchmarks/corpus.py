"""Acceptance run over the shared genus-0 corpus: parameterize, remesh, geometry image.

For every mesh: the parameterization (flips, angle / area), uniform remeshes at levels 0-6
(each checked closed genus 0 and outward), the adaptive remesh at ``--error`` (measured
two-sided Hausdorff against the bound) and the geometry image chosen by the same bound
(measured error, size). Prints one row per mesh; nothing here is asserted.

Usage: ``python benchmarks/corpus.py [--error 0.5%] [--meshes bunny,spot] [--levels 0-6]``
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [os.path.dirname(HERE)] + [p for p in sys.path if os.path.abspath(p or ".") != HERE]

from toolkit import registry  # noqa: E402
from toolkit.graph import run_filter  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402
from toolkit.validate import topology  # noqa: E402

CORPUS = Path(os.environ.get("SYMSPHERE_MESHES", Path(HERE).parents[1] / "shared" / "meshes")) / "genus0"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--error", default="0.5%")
    ap.add_argument("--meshes", default="", help="comma-separated substrings of mesh names")
    ap.add_argument("--levels", default="0-6")
    ap.add_argument("--no-gim", action="store_true")
    ap.add_argument("--equalize", default="auto", choices=("auto", "on", "off"), help="the geometry image's sample-grid warp")
    args = ap.parse_args()
    lo, hi = (int(x) for x in args.levels.split("-"))
    files = sorted(p for p in CORPUS.iterdir() if p.suffix in (".obj", ".off", ".ply"))
    if args.meshes:
        files = [p for p in files if any(k in p.name for k in args.meshes.split(","))]
    spec = {k: registry.get(k) for k in ("spherical_parameterize", "remesh_uniform", "remesh_adaptive", "geometry_image")}
    print(
        f"{'mesh':34s} {'faces':>7s} {'flips':>5s} {'angle':>6s} {'area':>6s} {'param s':>7s} "
        f"{'uniform ok':>10s} {'adapt F':>8s} {'adapt H%':>8s} {'met':>4s} {'adapt s':>7s} "
        f"{'gim n':>5s} {'gim H%':>7s} {'met':>4s} {'gim s':>6s} {'cv':>5s} {'warp':>4s}"
    )
    for path in files:
        mesh = read_mesh(path)
        t = time.perf_counter()
        sph, rep = run_filter(spec["spherical_parameterize"], [mesh], {})
        ps = time.perf_counter() - t
        ok = 0
        for level in range(lo, hi + 1):
            out, _ = run_filter(spec["remesh_uniform"], [sph], {"level": level})
            t_ = topology(out)
            ok += int(t_.is_closed_genus0 and out.n_faces == 20 * 4**level)
        t = time.perf_counter()
        out, ar = run_filter(spec["remesh_adaptive"], [sph], {"error": args.error})
        a_s = time.perf_counter() - t
        ok_a = topology(out).is_closed_genus0
        gn, gh, gm, g_s, cv, warp = "-", float("nan"), "-", float("nan"), float("nan"), "-"
        if not args.no_gim:
            t = time.perf_counter()
            _, gr = run_filter(spec["geometry_image"], [sph], {"error": args.error, "equalize": args.equalize})
            g_s = time.perf_counter() - t
            gn, gh, gm = gr["size"], gr["error_pct"], "yes" if gr["error_met"] else "NO"
            cv = gr["equalize"].get("area_cv_before", float("nan"))
            warp = "yes" if gr["equalize"]["used"] else "no"
        f = rep["final"]
        print(
            f"{path.stem:34s} {mesh.n_faces:7d} {f['flips']:5d} {f['angle']:6.3f} {f['area']:6.3f} {ps:7.2f} "
            f"{ok:>4d}/{hi - lo + 1:<5d} {out.n_faces:8d} {ar['hausdorff_pct']:8.3f} "
            f"{'yes' if ar['error_met'] and ok_a else 'NO':>4s} {a_s:7.2f} {gn!s:>5s} {gh:7.3f} {gm:>4s} "
            f"{g_s:6.2f} {cv:5.2f} {warp:>4s}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
