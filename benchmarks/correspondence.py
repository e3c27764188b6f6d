"""Benchmark of correspondence through aligned spheres, against known answers.

Run: ``python benchmarks/correspondence.py [--cache /tmp/corr] [--seeds 3] [--quick] [--deformed [MESH ...]] [--landmarks K]``

1. Rotation recovery: for every shared closed genus-0 mesh (``../shared/meshes/genus0``), its
   sphere (``symsphere param``, cached as ``CACHE/<name>.sphere.ply``) is rotated by random
   rotations; :func:`remesh.align.align_spheres` aligns the rotated copy to the original (same
   vertex order). Printed per mesh: the median and 95th-percentile angle between the aligned
   sphere point of vertex i and the original sphere point of vertex i (worst over the seeds),
   the final score, and the seconds of one alignment. Target: median <= 2 degrees.
2. ``--deformed``: spot (or the meshes named) against a copy re-triangulated by pymeshlab's isotropic remeshing (1 %
   target length) and deformed smoothly: beyond the bounding box's middle plane across its
   longest axis, points are scaled (up to 1.2) and bent (up to 30 degrees) about an axis in
   that plane, both ramping linearly from 0 at the plane to full at the far end. The true
   partner of a copy's vertex is the closest point of spot to the vertex before deformation;
   the estimate is the point of spot over the copy's aligned sphere point. Printed: mean and
   95th-percentile distance between the two, in % of spot's bounding-box diagonal, for the
   copy only re-triangulated and also deformed, with each signal, next to the floor of any
   rotation (the rotation fitted to the true sphere points): what is left there comes from
   the two parameterizations differing, not from the alignment. With ``--landmarks K``, also
   after :func:`remesh.landmarks.match_landmarks` on the position alignment: K farthest-point
   vertices of the original, each paired with the copy's vertex whose true partner is closest
   to it, whose target is A's sphere point of that true partner; printed with the largest
   landmark residual, the flipped faces, the drag-and-relax rounds and the seconds of the
   landmark step (``--no-smooth``: the rounds alone; ``--landmark-rest surface``: relaxing
   against the copy's surface instead of its map). Unless ``--no-register``, also after
   :func:`remesh.registration.register_map` of the position alignment (and of the landmark map,
   the landmarks pinned): the copy's map moved, flip-free, until the copy → sphere → spot map is
   as rigid as it can be; printed with the flipped faces, the Newton iterations, the largest
   landmark residual (distance of a landmark's sphere point from its target) and the seconds.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

_HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(_HERE)
sys.path[:] = [REPO] + [p for p in sys.path if os.path.abspath(p or ".") != _HERE]

from scipy.spatial.transform import Rotation  # noqa: E402

from remesh.align import align_spheres  # noqa: E402
from remesh.landmarks import match_landmarks  # noqa: E402
from remesh.locate import SphereLocator, transfer  # noqa: E402
from remesh.registration import SCALE_WEIGHT, register_map  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402
from toolkit.validate import attach_sphere  # noqa: E402

SHARED = os.path.join(os.path.dirname(REPO), "shared", "meshes", "genus0")


def cached_sphere(path: str, cache: str) -> str:
    """The sphere file of ``path`` in ``cache``, made by ``symsphere param`` when absent."""
    name = os.path.splitext(os.path.basename(path))[0]
    out = os.path.join(cache, f"{name}.sphere.ply")
    if not os.path.exists(out):
        env = dict(os.environ, PYTHONPATH=REPO)
        subprocess.run([sys.executable, "-m", "toolkit.app.cli", "param", path, "-o", out, "-q"], check=True, env=env)
    return out


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1.0, 1.0)))


def rotation_table(paths: list[str], cache: str, seeds: int, rotations: int) -> None:
    print(f"{'mesh':34s} {'V':>7s} {'median deg':>10s} {'p95 deg':>9s} {'score':>9s} {'seconds':>8s}")
    for path in paths:
        name = os.path.splitext(os.path.basename(path))[0]
        mesh = attach_sphere(read_mesh(path), read_mesh(cached_sphere(path, cache)))
        S = mesh.vertex_attrs["sphere"]
        med = p95 = score = 0.0
        secs = []
        for seed in range(seeds):
            R0 = Rotation.random(random_state=seed).as_matrix()
            t = time.perf_counter()
            a = align_spheres(mesh.vertices, mesh.faces, S, mesh.vertices, mesh.faces, S @ R0.T, rotations=rotations)
            secs.append(time.perf_counter() - t)
            err = angles((S @ R0.T) @ a.rotation.T, S)
            med, p95 = max(med, float(np.median(err))), max(p95, float(np.percentile(err, 95)))
            score = max(score, a.score)
        print(f"{name:34s} {mesh.n_vertices:7d} {med:10.4f} {p95:9.4f} {score:9.2e} {np.median(secs):8.2f}", flush=True)


def deform(V: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Smooth bend (up to 30 degrees) and scale (up to 1.2) of the half beyond the bbox's middle plane."""
    axis = int(np.argmax(hi - lo))
    other = (axis + 1) % 3  # bend about this direction, in the middle plane
    mid = 0.5 * (lo + hi)
    t = np.clip((V[:, axis] - mid[axis]) / (hi[axis] - mid[axis]), 0.0, 1.0)
    d = V - mid
    d *= (1.0 + 0.2 * t)[:, None]
    turn = np.zeros((len(V), 3))
    turn[:, other] = np.radians(30.0) * t
    return mid + Rotation.from_rotvec(turn).apply(d)


def farthest_points(V: np.ndarray, k: int) -> np.ndarray:
    """``k`` farthest-point samples of the points ``V`` (Euclidean), from the one farthest from their centroid."""
    picked = [int(np.argmax(np.linalg.norm(V - V.mean(axis=0), axis=1)))]
    d = np.linalg.norm(V - V[picked[0]], axis=1)
    for _ in range(k - 1):
        picked.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(V - V[picked[-1]], axis=1))
    return np.array(picked)


def deformed_table(
    spot_path: str,
    cache: str,
    rotations: int,
    landmarks: int = 0,
    rest: str = "map",
    smooth: bool = True,
    register: bool = True,
    scale_weight: float = SCALE_WEIGHT,
) -> None:
    import pymeshlab

    from toolkit import registry
    from toolkit.distance import _closest_on_triangles, point_mesh_distance
    from toolkit.mesh import Mesh

    a = attach_sphere(read_mesh(spot_path), read_mesh(cached_sphere(spot_path, cache)))
    SA = a.vertex_attrs["sphere"]
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(a.vertices, a.faces))
    ms.meshing_isotropic_explicit_remeshing(targetlen=pymeshlab.PercentageValue(1.0))
    m = ms.current_mesh()
    Vr, Fr = m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)
    _, face = point_mesh_distance(Vr, a.vertices, a.faces)
    corners = [a.vertices[a.faces[face, k]] for k in range(3)]
    truth = _closest_on_triangles(Vr, *corners)
    # The truth's sphere point on A (barycentric coordinates in its face), for the best-rotation floor.
    e0, e1, e2 = corners[1] - corners[0], corners[2] - corners[0], truth - corners[0]
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((e0, e0), (e0, e1), (e1, e1)))
    d20, d21 = np.einsum("ij,ij->i", e2, e0), np.einsum("ij,ij->i", e2, e1)
    den = d00 * d11 - d01 * d01
    v, w = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
    truth_sphere = transfer(SA, a.faces, face, np.stack([1 - v - w, v, w], axis=1))
    truth_sphere /= np.linalg.norm(truth_sphere, axis=1, keepdims=True)
    lo, hi = a.vertices.min(axis=0), a.vertices.max(axis=0)
    diag = float(np.linalg.norm(hi - lo))
    loc = SphereLocator(SA, a.faces)

    def error(sphere_b: np.ndarray) -> tuple[float, float]:
        fi, bary = loc.locate(sphere_b)
        err = 100.0 * np.linalg.norm(transfer(a.vertices, a.faces, fi, bary) - truth, axis=1) / diag
        return float(err.mean()), float(np.percentile(err, 95))

    def registered(label, what, V, start, pins=None):
        t = time.perf_counter()
        fixed = None
        if pins is not None:
            fixed = np.zeros(len(V), bool)
            fixed[pins] = True
        S, rep = register_map(a.vertices, a.faces, SA, V, Fr, start, fixed=fixed, scale_weight=scale_weight, locator=loc)
        seconds = time.perf_counter() - t
        mean, p95 = error(S)
        residual = f"residual {np.linalg.norm(S[pins] - truth_sphere[pins], axis=1).max():.1e}, " if pins is not None else ""
        print(
            f"{label:16s} {what:26s} {mean:7.2f} {p95:7.2f} {'':>7s} {seconds:8.2f}"
            f"   {residual}{rep['flipped']} flips, {rep['iterations']} iterations"
        )

    name = os.path.splitext(os.path.basename(spot_path))[0]
    print(f"{name} re-triangulated by isotropic remeshing at 1 %: {len(Vr)} vertices; error in % of the diagonal")
    print(f"{'copy':16s} {'rotation from':26s} {'mean %':>7s} {'p95 %':>7s} {'score':>7s} {'seconds':>8s}")
    if landmarks:
        # the copy's landmark vertices: those whose true partners are nearest A's farthest-point samples
        pick = farthest_points(a.vertices, landmarks)
        lm_b = np.array([int(np.argmin(np.linalg.norm(truth - a.vertices[i], axis=1))) for i in pick])
    for label, V in (("re-triangulated", Vr), ("+ deformed", deform(Vr, lo, hi))):
        b, _ = registry.get("spherical_parameterize").run(Mesh(V, Fr))
        SB = b.vertex_attrs["sphere"]
        for signal in ("position", "radius"):
            t = time.perf_counter()
            al = align_spheres(a.vertices, a.faces, SA, V, Fr, SB, signal=signal, rotations=rotations)
            seconds = time.perf_counter() - t
            mean, p95 = error(SB @ al.rotation.T)
            print(f"{label:16s} {'align, ' + signal:26s} {mean:7.2f} {p95:7.2f} {al.score:7.3f} {seconds:8.2f}")
            if register and signal == "position":
                registered(label, "+ registered", V, SB @ al.rotation.T)
            if landmarks and signal == "position":
                relax = None
                if rest == "surface":
                    from filters.sphere_relax import sphere_relax

                    def relax(X, fixed, V=V):
                        return sphere_relax(V, Fr, X, fixed=fixed)[0]

                t = time.perf_counter()
                S, rep = match_landmarks(SB @ al.rotation.T, Fr, lm_b, truth_sphere[lm_b], relax, smooth=smooth)
                seconds = time.perf_counter() - t
                mean, p95 = error(S)
                what = f"+ {landmarks} landmarks ({rest})"
                print(
                    f"{label:16s} {what:26s} {mean:7.2f} {p95:7.2f} {'':>7s} {seconds:8.2f}"
                    f"   residual {rep['residual']:.1e}, {rep['flipped']} flips, {rep['rounds']} rounds"
                )
                if register:
                    registered(label, f"+ {landmarks} landmarks + registered", V, S, lm_b)
        best, _ = Rotation.align_vectors(truth_sphere, SB)
        mean, p95 = error(SB @ best.as_matrix().T)
        print(f"{label:16s} {'best rotation (truth)':26s} {mean:7.2f} {p95:7.2f} {'':>7s} {'':>8s}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="*", help="meshes (default: every shared genus-0 mesh)")
    ap.add_argument("--cache", default="/tmp/corr")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--rotations", type=int, default=4096)
    ap.add_argument("--quick", action="store_true", help="spot only, one seed")
    ap.add_argument(
        "--deformed", nargs="*", metavar="MESH", help="also the re-triangulated, deformed copies of these meshes (default spot)"
    )
    ap.add_argument("--landmarks", type=int, default=0, metavar="K", help="also with K farthest-point landmarks")
    ap.add_argument(
        "--landmark-rest",
        choices=("map", "surface"),
        default="map",
        help="what the pinned relaxation keeps: the copy's map (default) or its surface (sphere_relax)",
    )
    ap.add_argument("--no-smooth", action="store_true", help="landmarks by the drag-and-relax rounds alone (no smooth field)")
    ap.add_argument("--no-rotations", action="store_true", help="skip the rotation-recovery table")
    ap.add_argument("--no-register", action="store_true", help="skip the non-rigid registration rows")
    ap.add_argument(
        "--scale-weight", type=float, default=SCALE_WEIGHT, help="the registration's price of a face's uniform scale (1: ARAP)"
    )
    args = ap.parse_args()
    os.makedirs(args.cache, exist_ok=True)
    spot = os.path.join(REPO, "examples", "spot.obj")
    paths = [spot] if args.quick else (args.meshes or sorted(os.path.join(SHARED, f) for f in os.listdir(SHARED)))
    if not args.no_rotations:
        rotation_table(paths, args.cache, 1 if args.quick else args.seeds, args.rotations)
    if args.deformed is not None:
        for path in args.deformed or [spot]:
            deformed_table(
                path,
                args.cache,
                args.rotations,
                args.landmarks,
                args.landmark_rest,
                not args.no_smooth,
                not args.no_register,
                args.scale_weight,
            )


if __name__ == "__main__":
    main()
