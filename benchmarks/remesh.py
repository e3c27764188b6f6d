"""Benchmark of icosahedral remeshing: speed and faces vs measured error.

Run: ``python benchmarks/remesh.py [mesh paths ...] [--quick]``

For every mesh (analytic ellipsoid and spike, plus the shared meshes given or found):

* the parameterization: ``filters.spherical_parameterize`` when it exists, else a radial
  map ``normalize(v - centroid)`` (used only when it has no flipped faces; star-shaped
  meshes), or the exact ``sphere`` of the analytic shapes;
* time of the uniform level-6 remesh after the parameterization (goal <= 0.3 s), split
  into the locator build and the remesh core, and of the whole filter (with validation);
* time of the adaptive remesh at 0.5 % (goal <= 3 s; includes the Hausdorff measurement);
* for ε = 2, 1, 0.5, 0.25 % of the bbox diagonal: adaptive faces and measured Hausdorff,
  next to the smallest uniform level whose measured Hausdorff meets the same ε.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

_HERE = os.path.dirname(os.path.abspath(__file__))
# Run as a script, this file's folder comes first on sys.path and `remesh` would name this file:
# put the repository (with the `remesh` package) there instead.
sys.path[:] = [os.path.dirname(_HERE)] + [p for p in sys.path if os.path.abspath(p or ".") != _HERE]

from filters.remesh_adaptive import FILTER as ADAPTIVE  # noqa: E402
from filters.remesh_uniform import FILTER as UNIFORM  # noqa: E402
from filters.remesh_uniform import remesh_uniform  # noqa: E402
from remesh.icosahedral import adaptive_icosahedral  # noqa: E402
from remesh.locate import SphereLocator  # noqa: E402
from toolkit import shapes  # noqa: E402
from toolkit.distance import hausdorff  # noqa: E402
from toolkit.mesh import Mesh  # noqa: E402
from toolkit.triangles import flipped_faces, unit  # noqa: E402

SHARED = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "shared", "meshes")
DEFAULT_SHARED = [
    "genus0/geometrycentral__sphere_small.ply",
    "genus0/trimesh__ballA.off",
    "genus0/odedstein__armadillo.obj",
    "genus0/common3d__spot.obj",
    "genus0/libigl__bunny.off",
]
EPS_PCT = (2.0, 1.0, 0.5, 0.25)


def spike_mesh(level: int = 6, height: float = 3.0, cap: float = 0.15) -> Mesh:
    s = shapes.icosphere(level)
    w = np.clip((s.vertices[:, 2] - (1 - cap)) / cap, 0, 1)
    return Mesh(s.vertices * (1 + height * w**2)[:, None], s.faces, vertex_attrs={"sphere": s.vertices})


def parameterize(mesh: Mesh) -> tuple[Mesh | None, str, float]:
    """(mesh with sphere, method, seconds) or (None, reason, 0)."""
    if "sphere" in mesh.vertex_attrs:
        return mesh, "exact", 0.0
    try:
        from filters.spherical_parameterize import spherical_parameterize
    except ImportError:
        spherical_parameterize = None
    if spherical_parameterize is not None:
        t = time.perf_counter()
        try:
            sphere, _ = spherical_parameterize(mesh.vertices, mesh.faces)
        except Exception as exc:  # report and skip: the benchmark is about remeshing
            return None, f"spherical_parameterize failed: {type(exc).__name__}: {exc}", 0.0
        dt = time.perf_counter() - t
        flips = int(flipped_faces(sphere, mesh.faces).sum())
        if flips:
            return None, f"spherical_parameterize left {flips} flips", dt
        return mesh.with_attrs(vertex={"sphere": sphere}), "spherical_parameterize", dt
    s = mesh.vertices - mesh.vertices.mean(axis=0)
    s = unit(s)
    flips = int(flipped_faces(s, mesh.faces).sum())
    if flips:
        return None, f"radial map has {flips} flips (not star-shaped); no spherical_parameterize yet", 0.0
    return mesh.with_attrs(vertex={"sphere": s}), "radial", 0.0


def bench(name: str, mesh: Mesh, quick: bool) -> None:
    pm, how, t_param = parameterize(mesh)
    print(
        f"\n## {name}: {mesh.n_vertices} vertices, {mesh.n_faces} faces; parameterization: {how}"
        + (f" ({t_param:.2f} s)" if t_param else "")
    )
    if pm is None:
        return
    V, F, S = pm.vertices, pm.faces, np.asarray(pm.vertex_attrs["sphere"])
    diag = pm.bbox_diagonal
    t = time.perf_counter()
    loc = SphereLocator(S, F)
    t_loc = time.perf_counter() - t
    t = time.perf_counter()
    remesh_uniform(V, F, sphere=S, level=6, locator=loc)
    t_core = time.perf_counter() - t
    t = time.perf_counter()
    UNIFORM.run(pm, level=6)
    t_filter = time.perf_counter() - t
    print(
        f"uniform level 6 (81920 faces): locator build {t_loc:.3f} s + remesh {t_core:.3f} s = "
        f"{t_loc + t_core:.3f} s (goal <= 0.3 s); filter incl. validation {t_filter:.3f} s"
    )
    t = time.perf_counter()
    _, rep = ADAPTIVE.run(pm, error="0.5%")
    t_ad = time.perf_counter() - t
    print(
        f"adaptive 0.5%: {rep['faces']} faces, measured Hausdorff {rep['hausdorff_pct']:.3f}% "
        f"(met: {rep['error_met']}), filter {t_ad:.2f} s (goal <= 3 s, incl. Hausdorff + validation)"
    )
    # Uniform levels measured once each.
    max_uniform = 6 if quick else 7
    uni = []
    for k in range(max_uniform + 1):
        r = remesh_uniform(V, F, sphere=S, level=k, locator=loc)
        h = hausdorff(V, F, r["vertices"], r["faces"], samples=100_000)["hausdorff"]
        uni.append((k, len(r["faces"]), 100 * h / diag))
    print(
        f"{'eps %':>6} | {'adaptive faces':>14} {'H %':>7} {'dev %':>7} {'vrfy':>4} {'s':>6} | "
        f"{'uniform level':>13} {'faces':>8} {'H %':>7}"
    )
    for pct in EPS_PCT:
        eps = pct / 100 * diag
        t = time.perf_counter()
        r = adaptive_icosahedral(V, F, S, error=eps, locator=loc)
        dt = time.perf_counter() - t
        hp = 100 * r.hausdorff["hausdorff"] / diag
        ok = next((u for u in uni if u[2] <= pct), None)
        us = f"{ok[0]:>13} {ok[1]:>8} {ok[2]:>7.3f}" if ok else f"{'>' + str(max_uniform):>13} {'-':>8} {'-':>7}"
        print(
            f"{pct:>6.2f} | {len(r.faces):>14} {hp:>7.3f} {100 * r.deviation / diag:>7.3f} {r.verify_rounds:>4} {dt:>6.2f} | {us}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", help="mesh files (default: a few shared meshes if present)")
    ap.add_argument("--quick", action="store_true", help="uniform levels up to 6 only")
    args = ap.parse_args()
    from toolkit.open3d_support import o3d

    o3d()  # import once, outside the timings
    bench("ellipsoid (2, 1, 0.5), level 6", shapes.ellipsoid((2.0, 1.0, 0.5), 6), args.quick)
    bench("spike (icosphere level 6, height 3)", spike_mesh(), args.quick)
    paths = args.meshes or [os.path.join(SHARED, p) for p in DEFAULT_SHARED if os.path.exists(os.path.join(SHARED, p))]
    if paths:
        from toolkit.io import read_mesh
    for p in paths:
        bench(os.path.basename(p), read_mesh(p), args.quick)


if __name__ == "__main__":
    main()
