"""Downstream accuracy: geometry images and icosahedral remeshes against Praun-Hoppe's at equal sample count.

Run: ``python benchmarks/downstream.py [--meshes spot,bunny] [--sizes 65,129,257] [--levels 5,6,7]
[--cache DIR] [--map ours|ph] [--purpose sampling|distortion] [--orient sampling|normals|none]
[--diagonal shorter|fixed] [--repeat 3]``

For each mesh our spherical parameterization for ``--purpose`` (default ``sampling``, the map
``gim`` and ``remesh`` make; cached as ``<cache>/<mesh>.npy`` when
``--cache`` is given, before its final rotation, which is applied after) is sampled into octahedral geometry
images (``filters.geometry_image`` at a fixed size, the mesh rebuilt with ``--diagonal``) and
uniform icosahedral remeshes; each output is measured against the input with one error tool for
both sides: pymeshlab ``get_hausdorff_distance`` both ways, 500k face samples per direction (RMS: the larger
direction's) plus every vertex (Hausdorff: the largest distance over vertices and samples), both in % of the
input's bounding-box diagonal. Praun-Hoppe's numbers (their SphereSample on their own map, same
tool) come from ``../shared/reference/praun_hoppe/errors.json``. A pair within 1 % of PH's number
is decided by the median of ``--repeat`` measurements (new samples each).

Also printed: the map's angle / area / L2 stretch and the reconstruction-error estimate beside PH's
map's, and the in-process sampling times from the given sphere (257² image with its locator, the
level-7 remesh with its locator). ``--map ph`` samples PH's own sphere maps instead (our sampling
of their map).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [os.path.dirname(_HERE)] + [p for p in sys.path if os.path.abspath(p or ".") != _HERE]

from filters.geometry_image import geometry_image  # noqa: E402
from filters.remesh_uniform import remesh_uniform  # noqa: E402
from filters.spherical_parameterize import orient_for_sampling, orient_to_normals, spherical_parameterize  # noqa: E402
from geometryimage.sample import sample  # noqa: E402
from remesh.locate import SphereLocator  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402
from toolkit.measures import distortion, sampling_estimate  # noqa: E402
from toolkit.triangles import unit  # noqa: E402

SHARED = os.path.join(os.path.dirname(os.path.dirname(_HERE)), "shared")
MESHES = {
    "spot": "genus0/common3d__spot.obj",
    "gargoyle": "table1/jiexunxu__gargoyle.off",
    "armadillo": "genus0/odedstein__armadillo.obj",
    "skull": "table1/nathanbert__skull.off",
    "horse": "genus0/vhacd__horse.off",
    "bunny": "genus0/matthew__bunny.off",
}
SAMPLES = 500_000


def _key(name: str) -> str:
    return os.path.splitext(os.path.basename(MESHES[name]))[0]


def error_pct(V, F, R, G) -> tuple[float, float]:
    """(RMS %, Hausdorff %) of mesh (R, G) against (V, F): pymeshlab both ways, larger direction.

    MeshLab's sampler is not reseeded between calls, so repeated calls draw new samples.
    """
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(V, np.float64), face_matrix=np.asarray(F, np.int32)))
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(R, np.float64), face_matrix=np.asarray(G, np.int32)))
    ms.set_current_mesh(0)
    diag = float(np.linalg.norm(np.ptp(np.asarray(V), axis=0)))
    rms, haus = 0.0, 0.0
    for a, b in ((0, 1), (1, 0)):
        faces = ms.get_hausdorff_distance(
            sampledmesh=a,
            targetmesh=b,
            samplevert=False,
            sampleface=True,
            samplenum=SAMPLES,
            maxdist=pymeshlab.PercentageValue(50),
        )
        verts = ms.get_hausdorff_distance(
            sampledmesh=a, targetmesh=b, samplevert=True, sampleface=False, samplenum=10**9, maxdist=pymeshlab.PercentageValue(50)
        )
        rms, haus = max(rms, faces["RMS"]), max(haus, faces["max"], verts["max"])
    return 100.0 * rms / diag, 100.0 * haus / diag


def measured(V, F, R, G, ph: tuple[float, float], repeat: int) -> tuple[float, float]:
    """(RMS %, Hausdorff %); the median of ``repeat`` measurements when either is within 1 % of PH's."""
    first = error_pct(V, F, R, G)
    if repeat <= 1 or all(abs(x - p) > 0.01 * p for x, p in zip(first, ph)):
        return first
    runs = [first] + [error_pct(V, F, R, G) for _ in range(1, repeat)]
    return tuple(float(np.median([r[k] for r in runs])) for k in range(2))


def our_map(name: str, V, F, cache: str | None, orient: str, purpose: str = "sampling") -> tuple[np.ndarray, float]:
    """Our map for ``purpose`` with the final rotation ``orient``, and its seconds (0 when cached).

    The map as made (``orient='none'``) is cached as ``<cache>/<mesh>.npy``; the final
    rotation is then applied here by the function ``spherical_parameterize`` ends with, so the
    rotations can be compared on one map.
    """
    path = os.path.join(cache, f"{name}.npy") if cache else None
    if path and os.path.exists(path):
        S, seconds = np.load(path), 0.0
    else:
        t = time.perf_counter()
        S, _ = spherical_parameterize(V, F, orient="none", purpose=purpose, measure_stages=False)
        seconds = time.perf_counter() - t
        if path:
            os.makedirs(cache, exist_ok=True)
            np.save(path, S)
    t = time.perf_counter()
    if orient == "sampling":
        S = orient_for_sampling(V, F, S)[0]
    elif orient == "normals":
        S = orient_to_normals(V, F, S)[0]
    return S, seconds + (time.perf_counter() - t if orient != "none" else 0.0)


def ph_map(name: str) -> np.ndarray:
    path = os.path.join(SHARED, "reference", "praun_hoppe", f"{_key(name)}_sphere.obj")
    return unit(read_mesh(path).vertices)


def rebuilt_image(V, F, S, size: int, diagonal: str):
    gim = geometry_image(V, F, S, size=size, samples=1000, diagonal=diagonal)
    return gim.vertices, gim.faces


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", default=",".join(MESHES))
    ap.add_argument("--sizes", default="65,129,257")
    ap.add_argument("--levels", default="5,6,7")
    ap.add_argument("--cache", default=None, help="folder for our maps (<mesh>.npy), reused when present")
    ap.add_argument("--map", choices=("ours", "ph"), default="ours")
    ap.add_argument("--purpose", choices=("sampling", "distortion"), default="sampling")
    ap.add_argument(
        "--orient",
        choices=("sampling", "normals", "none"),
        default="sampling",
        help="our map's final rotation (spherical_parameterize `orient`)",
    )
    ap.add_argument("--diagonal", choices=("shorter", "fixed"), default="shorter")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    names = [m for m in args.meshes.split(",") if m]
    for m in names:
        if m not in MESHES:
            ap.error(f"unknown mesh {m!r} (known: {', '.join(MESHES)})")
    sizes = [int(x) for x in args.sizes.split(",") if x]
    levels = [int(x) for x in args.levels.split(",") if x]
    with open(os.path.join(SHARED, "reference", "praun_hoppe", "errors.json")) as fh:
        ph = json.load(fh)

    img_rows, rem_rows, map_rows = [], [], []
    wins = {"image rms": [0, 0], "image haus": [0, 0], "remesh rms": [0, 0], "remesh haus": [0, 0]}
    for name in names:
        mesh = read_mesh(os.path.join(SHARED, "meshes", MESHES[name]))
        V, F = mesh.vertices, mesh.faces
        ref = ph[_key(name)]
        if args.map == "ph":
            S, t_map = ph_map(name), 0.0
        else:
            S, t_map = our_map(name, V, F, args.cache, args.orient, args.purpose)
        d = distortion(V, F, S)
        est = sampling_estimate(V, F, S)
        S_ph = ph_map(name)
        est_ph = sampling_estimate(V, F, S_ph)
        t_img, t_rem = [], []
        for _ in range(2):  # the first run also pays for imports and caches
            t = time.perf_counter()
            sample(V, F, S, size=257, locator=SphereLocator(S, F))
            t_img.append(time.perf_counter() - t)
            t = time.perf_counter()
            remesh_uniform(V, F, sphere=S, level=7)
            t_rem.append(time.perf_counter() - t)
        t_img, t_rem = min(t_img), min(t_rem)
        map_rows.append(
            (
                name,
                d["angle"],
                d["area"],
                d["stretch_l2"],
                est,
                d["flips"],
                ref["param"]["angle"],
                ref["param"]["area"],
                ref["param"]["l2_stretch"],
                est_ph,
                t_map,
                t_img,
                t_rem,
            )
        )
        cells = []
        for n in sizes:
            R, G = rebuilt_image(V, F, S, n, args.diagonal)
            p = ref["gim"][str(n)]
            rms, haus = measured(V, F, R, G, (p["rms_pct"], p["haus_pct"]), args.repeat)
            cells.append((n, p["rms_pct"], rms, p["haus_pct"], haus))
            wins["image rms"][0] += rms <= p["rms_pct"]
            wins["image haus"][0] += haus <= p["haus_pct"]
            wins["image rms"][1] += 1
            wins["image haus"][1] += 1
            print(
                f"  {name} image {n}: RMS {p['rms_pct']:.4f} / {rms:.4f}  Hausdorff {p['haus_pct']:.3f} / {haus:.3f}", flush=True
            )
        img_rows.append((name, cells))
        cells = []
        for k in levels:
            out = remesh_uniform(V, F, sphere=S, level=k)
            p = ref["remesh"][str(k)]
            rms, haus = measured(V, F, out["vertices"], out["faces"], (p["rms_pct"], p["haus_pct"]), args.repeat)
            cells.append((k, p["rms_pct"], rms, p["haus_pct"], haus))
            wins["remesh rms"][0] += rms <= p["rms_pct"]
            wins["remesh haus"][0] += haus <= p["haus_pct"]
            wins["remesh rms"][1] += 1
            wins["remesh haus"][1] += 1
            print(
                f"  {name} remesh L{k}: RMS {p['rms_pct']:.4f} / {rms:.4f}  Hausdorff {p['haus_pct']:.3f} / {haus:.3f}",
                flush=True,
            )
        rem_rows.append((name, cells))

    ours = "" if args.map == "ph" else f", purpose {args.purpose}, orient {args.orient}"
    print(f"\nmap: {args.map}{ours}, image diagonal: {args.diagonal}")
    print("\nGeometry images, RMS % and Hausdorff % of the bbox diagonal (PH / ours):\n")
    print("| mesh | " + " | ".join(f"{n}² RMS | {n}² Hausdorff" for n in sizes) + " |")
    print("|---|" + "---|---|" * len(sizes))
    for name, cells in img_rows:
        print(f"| {name} | " + " | ".join(f"{a:.4f} / {b:.4f} | {c:.3f} / {e:.3f}" for _, a, b, c, e in cells) + " |")
    print("\nIcosahedral remesh level k against PH's octahedral remesh at about the same vertex count (PH / ours):\n")
    print("| mesh | " + " | ".join(f"L{k} RMS | L{k} Hausdorff" for k in levels) + " |")
    print("|---|" + "---|---|" * len(levels))
    for name, cells in rem_rows:
        print(f"| {name} | " + " | ".join(f"{a:.4f} / {b:.4f} | {c:.3f} / {e:.3f}" for _, a, b, c, e in cells) + " |")
    print("\nwins (ours <= PH): " + ", ".join(f"{k} {w}/{n}" for k, (w, n) in wins.items()))
    print("\nThe maps (ours / PH), and sampling seconds from the given sphere:\n")
    print("| mesh | angle | area | L2 stretch | estimate | flips | map s | 257² image s | L7 remesh s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, a, ar, l2, est, fl, pa, par, pl2, pest, tm, ti, tr in map_rows:
        print(
            f"| {name} | {a:.3f} / {pa:.3f} | {ar:.3f} / {par:.3f} | {l2:.3f} / {pl2:.3f} | {est:.3f} / {pest:.3f} "
            f"| {fl} | {tm:.1f} | {ti:.2f} | {tr:.2f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
