"""Geometry image benchmark: sampling, EXR write/read, reconstruction, error-bound mode.

Usage: ``python benchmarks/gim.py [--level 6] [--size 1025] [--repeat 3] [--search spot,bunny,...]``

Mesh: ``toolkit.shapes.ellipsoid((2, 1, 0.5), level)`` (level 6: 81,920 faces), which carries its
exact spherical parameterization. Targets: a 1025² image sampled in <= 1 s after the
parameterization (locator build + sampling; the one-off Open3D import is excluded), EXR write
(float32, default zip level 1) <= 0.3 s. Times are the best of ``--repeat`` runs.

Size search on shared meshes (``--search``, names containing these; ``""`` skips it): each mesh is
parameterized (``spherical_parameterize``, not timed), then ``geometry_image`` at ``--search-error``
is timed whole (locator, warp, size search; target <= 2 s on spot) and its size search is
compared with the baseline of a ladder of full measurements (every size whose vertex bound
passes gets a complete :func:`toolkit.distance.hausdorff`, input resampled each time) run in the
same process on the same warp: chosen size and measured error must be identical, and the
search's time is printed as a ratio to the baseline's.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np


def _best(fn, repeat, setup=None):
    """(wall, cpu, result) of the fastest of ``repeat`` runs; cpu = process time of all threads."""
    best = (float("inf"), float("nan"), None)
    for _ in range(repeat):
        if setup is not None:
            setup()
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        if wall < best[0]:
            best = (wall, cpu, out)
    return best


def _verdict(wall, cpu, limit):
    if wall <= limit:
        return f"target <= {limit:g} s: OK"
    return f"target <= {limit:g} s: MISSED on wall time" + (" (CPU time within)" if cpu <= limit else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", type=int, default=6)
    ap.add_argument("--size", type=int, default=1025)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--errors", default="1,0.5,0.1", help="error bounds in %% of the bbox diagonal")
    ap.add_argument(
        "--search",
        default="spot,matthew__bunny,vhacd__horse,odedstein__armadillo",
        help="shared meshes (name substrings) for the size-search comparison; '' to skip",
    )
    ap.add_argument("--search-error", type=float, default=0.5, help="its bound, %% of the bbox diagonal")
    args = ap.parse_args()
    if args.search:
        search_rows(args.search.split(","), args.search_error)

    from filters.geometry_image import geometry_image
    from geometryimage.exr import read_exr, write_exr
    from geometryimage.octahedral import _grid_sphere
    from geometryimage.reconstruct import _grid_topology, reconstruct
    from geometryimage.sample import sample
    from remesh.locate import SphereLocator
    from toolkit.mesh import Mesh
    from toolkit.open3d_support import o3d
    from toolkit.shapes import ellipsoid
    from toolkit.validate import topology

    o3d()  # one-off import, not part of any timing
    mesh = ellipsoid((2.0, 1.0, 0.5), args.level)
    V, F, S = mesh.vertices, mesh.faces, mesh.vertex_attrs["sphere"]
    n = args.size
    rows: list[tuple[str, float, float, str]] = []

    def clear():
        _grid_topology.cache_clear()
        _grid_sphere.cache_clear()

    def build_and_sample():
        return sample(V, F, S, size=n, locator=SphereLocator(S, F))

    wall, cpu, _ = _best(build_and_sample, args.repeat, setup=clear)
    rows.append(
        (
            f"locator build + sample {n}², cold ({mesh.n_faces} faces)",
            wall,
            cpu,
            "first image of this size in the process; " + _verdict(wall, cpu, 1.0),
        )
    )
    wall, cpu, _ = _best(lambda: _grid_topology(n), 1, setup=clear)
    rows.append((f"  of which grid topology {n}² (cached after)", wall, cpu, ""))
    wall, cpu, _ = _best(lambda: _grid_sphere(n, "equal_area"), 1, setup=clear)
    rows.append((f"  of which grid sphere points {n}² (cached after)", wall, cpu, ""))
    wall, cpu, (img, ch) = _best(build_and_sample, args.repeat)
    rows.append((f"locator build + sample {n}², warm grid caches", wall, cpu, _verdict(wall, cpu, 1.0)))
    loc = SphereLocator(S, F)
    wall, cpu, _ = _best(lambda: loc.locate(_grid_sphere(n, "equal_area").reshape(-1, 3)), args.repeat)
    rows.append((f"  of which remesh.locate of {n * n} points", wall, cpu, ""))
    wall, cpu, _ = _best(lambda: sample(V, F, S, size=n, locator=loc), args.repeat)
    rows.append((f"sample {n}² with a built locator", wall, cpu, ""))
    from geometryimage.equalize import coarse_area_cv, equalize_grid

    wall, cpu, cv = _best(lambda: coarse_area_cv(V, F, loc, 129), args.repeat)
    rows.append(("area variation of the unwarped 129² grid ('auto' test)", wall, cpu, f"cv {cv:.2f}"))
    wall, cpu, w = _best(lambda: equalize_grid(V, F, loc, size=129, iterations=15), 1)
    rows.append(
        (
            "sample-grid warp 9² ... 129², 15 sweeps each (equalize='on')",
            wall,
            cpu,
            f"cv {w.history[-1]['cv_before']:.2f} -> {w.history[-1]['cv_after']:.2f}",
        )
    )

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "g.exr")
        for dtype, comp, level in (
            ("float", "zip", 1),
            ("float", "zips", 1),
            ("float", "zip", None),
            ("float", "zstd", 1),
            ("float", "piz", None),
            ("float", "none", None),
            ("half", "zip", 1),
        ):
            wall, cpu, _ = _best(
                lambda d=dtype, c=comp, lv=level: write_exr(path, img, ch, dtype=d, compression=c, level=lv), args.repeat
            )
            note = f"{os.path.getsize(path) / 1e6:.1f} MB"
            if (dtype, comp, level) == ("float", "zip", 1):
                note += " (default); " + _verdict(wall, cpu, 0.3)
            lvl = "" if level is None else f":{level}"
            rows.append((f"EXR write {dtype} {comp}{lvl}", wall, cpu, note))
        write_exr(path, img, ch)
        for backend in ("oiio", "openexr"):
            wall, cpu, (back, _, _) = _best(lambda b=backend: read_exr(path, backend=b), args.repeat)
            same = np.array_equal(back, img.astype(np.float32))
            rows.append((f"EXR read ({backend})", wall, cpu, "exact" if same else "DIFFERS"))

    wall, cpu, (v, f, _) = _best(lambda: reconstruct(img[:, :, :3]), args.repeat)
    t = topology(Mesh(v, f))
    rows.append(
        (
            f"reconstruct {n}² -> {len(v)} vertices",
            wall,
            cpu,
            f"closed genus 0: {t.is_closed_genus0}, outward: {t.outward} (expect V = {(n - 1) ** 2 + 2})",
        )
    )

    width = max(len(r[0]) for r in rows)
    print(
        f"ellipsoid level {args.level}: {mesh.n_vertices} vertices, {mesh.n_faces} faces; "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; best of {args.repeat}"
    )
    print(f"{'step':<{width}}  {'wall s':>7}  {'CPU s':>7}  note")
    for name, wall, cpu, note in rows:
        print(f"{name:<{width}}  {wall:7.3f}  {cpu:7.3f}  {note}")

    print()
    print(f"{'error bound':>11}  {'size':>5}  {'measured %':>10}  {'PSNR dB':>8}  {'met':>5}  {'seconds':>8}  tried")
    diag = mesh.bbox_diagonal
    for pct in (float(x) for x in args.errors.split(",")):
        t0 = time.perf_counter()
        g = geometry_image(V, F, S, error=pct / 100 * diag, max_size=1025)
        sec = time.perf_counter() - t0
        print(
            f"{pct:10.3g}%  {g.size:5d}  {100 * g.measured['hausdorff'] / diag:10.4f}  {g.psnr:8.2f}  "
            f"{str(g.error_met):>5}  {sec:8.2f}  {[e['size'] for e in g.tried]}"
        )


def _ladder(V, F, S, normals, locator, warp, error, max_size=1025):
    """The size search before the prepared, staged measurement: (size, measured, tried sizes)."""
    from geometryimage.reconstruct import reconstruct
    from geometryimage.sample import sample
    from toolkit.distance import hausdorff, point_mesh_distance

    sizes = [n for n in (2**k + 1 for k in range(1, 31)) if n <= max_size]
    tried, best = [], None
    for n in sizes:
        raw, _ = sample(V, F, S, size=n, normals=normals, locator=locator, warp=warp)
        v_rec, f_rec, _ = reconstruct(raw.astype(np.float32)[:, :, :3])
        tried.append(n)
        if n != sizes[-1] and float(point_mesh_distance(V, v_rec, f_rec)[0].max()) > error:
            continue
        best = (n, hausdorff(V, F, v_rec, f_rec))
        if best[1]["hausdorff"] <= error:
            break
    return best[0], best[1], tried


def search_rows(names, pct):
    """Size search on shared meshes: geometry_image timed whole, its search against the ladder baseline."""
    from pathlib import Path

    from filters.geometry_image import _warp, geometry_image
    from remesh.locate import SphereLocator
    from toolkit import registry
    from toolkit.io import read_mesh
    from toolkit.open3d_support import o3d

    o3d()
    corpus = Path(os.environ.get("SYMSPHERE_MESHES", Path(__file__).resolve().parents[2] / "shared" / "meshes"))
    files = sorted(p for p in (corpus / "genus0").iterdir() if any(s in p.stem for s in names))
    print(f"size search at error {pct:g}% (load average {os.getloadavg()[0]:.2f}); seconds wall / CPU")
    print(
        f"{'mesh':<24} {'faces':>6} {'size':>5} {'error %':>9} {'same':>5}  {'geometry_image':>14}  "
        f"{'warp':>11}  {'search':>11}  {'baseline':>11}  {'CPU ratio':>9}  tried"
    )
    for path in files:
        mesh, _ = registry.get("spherical_parameterize").run(read_mesh(str(path)))
        V, F, S = mesh.vertices, mesh.faces, mesh.vertex_attrs["sphere"]
        normals = mesh.vertex_normals
        error = pct / 100 * mesh.bbox_diagonal
        t, c = time.perf_counter(), time.process_time()
        g = geometry_image(V, F, S, error=error, normals=normals)
        total = (time.perf_counter() - t, time.process_time() - c)
        locator = SphereLocator(S, F)
        t, c = time.perf_counter(), time.process_time()
        warp, _ = _warp(V, F, locator, "auto", 129, 15)
        warp_t = (time.perf_counter() - t, time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        n0, m0, _ = _ladder(V, F, S, normals, locator, warp, error)
        base = (time.perf_counter() - t, time.process_time() - c)
        search = (total[0] - warp_t[0], total[1] - warp_t[1])  # locator build is in both totals' noise
        same = n0 == g.size and m0 == g.measured
        target = " (target <= 2 s: " + ("OK)" if total[0] <= 2 else "MISSED)") if "spot" in path.stem else ""
        print(
            f"{path.stem:<24} {len(F):6d} {g.size:5d} {100 * g.measured['hausdorff'] / mesh.bbox_diagonal:9.4f} "
            f"{str(same):>5}  {total[0]:6.2f} / {total[1]:5.2f}  {warp_t[0]:5.2f} / {warp_t[1]:4.2f}  "
            f"{search[0]:5.2f} / {search[1]:4.2f}  {base[0]:5.2f} / {base[1]:4.2f}  {search[1] / base[1]:9.2f}  "
            f"{[e['size'] for e in g.tried]}{target}"
        )
    print()


if __name__ == "__main__":
    # Run as a script, benchmarks/ comes first on sys.path, where benchmarks/remesh.py would shadow
    # the `remesh` package.
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != here]
    main()
