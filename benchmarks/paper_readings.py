"""Readings of the paper's quasi-harmonic refinement (§3), each run on the paper's Table 1 models.

The paper leaves open how its tensor ``C = B⁻¹A`` (``A = (JᵀJ)^½``, ``B = √τ I``) enters the
mean value weights, which map ``A`` and ``τ`` are taken from at each re-solve, how many
re-solves run and how the seam is held. Every reading below runs the paper's stages 1-3
(``symmetry_plane``, ``symmetry_split``, ``hemisphere_map``), its refinement, then
``seam_stitch`` (5 rings, 5 sweeps unless the row says otherwise), and prints the paper's
measures beside the paper's numbers, with the largest distance to them over the three
models. ``docs/concepts/paper_method.md`` explains the readings; ``method = "paper"``
runs the ``isotropic x3`` row.

Usage::

    python benchmarks/paper_readings.py                     # all readings, skull, gargoyle, bunny
    python benchmarks/paper_readings.py --readings isotropic
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from filters.hemisphere_map import hemisphere_map  # noqa: E402
from filters.quasi_harmonic_refine import quasi_harmonic_refine  # noqa: E402
from filters.seam_stitch import seam_stitch  # noqa: E402
from filters.symmetry_plane import symmetry_plane  # noqa: E402
from filters.symmetry_split import symmetry_split  # noqa: E402
from toolkit.io import read_mesh  # noqa: E402
from toolkit.measures import distortion  # noqa: E402
from toolkit.mover import repair_flips  # noqa: E402
from toolkit.operators import quasi_harmonic_tensors, tensor_mean_value_matrix  # noqa: E402
from toolkit.sparse import DirichletSolver  # noqa: E402
from toolkit.spheremaps import lift_halves, stereo_project  # noqa: E402
from toolkit.triangles import disk_dets, sphere_dets, triangle_areas  # noqa: E402

MESHES = Path(os.environ.get("SYMSPHERE_MESHES", REPO.parent / "shared" / "meshes"))
MODELS = {
    "Skull": ("table1/nathanbert__skull.off", 0.12, 0.07),
    "Gargoyle": ("table1/jiexunxu__gargoyle.off", 0.39, 0.46),
    "Bunny": ("genus0/matthew__bunny.off", 0.23, 0.28),
}

#: label -> (quasi_harmonic_refine settings or a tensor reading's name, seam_stitch settings, seam angles)
READINGS = {
    "closed form: 3D weights x tau^1/2, recomputed, x4": ({"mode": "recompute", "iterations": 4}, {}, "arc"),
    "closed form, B = tau I (weights x tau), x4": ({"mode": "recompute", "iterations": 4, "tau_exponent": 1.0}, {}, "arc"),
    "closed form, B^-1 for B (weights x tau^-1/2), x4": ({"mode": "recompute", "iterations": 4, "tau_exponent": -0.5}, {}, "arc"),
    "closed form, tau of the initial map, one solve": ({"mode": "recompute", "iterations": 1}, {}, "arc"),
    "A of the initial map, C on the current triangles, x4": ("initial_A", {}, "arc"),
    "C as a metric (C^1/2 maps each triangle), x4": ("metric", {}, "arc"),
    "C as an FEM conductivity, div(C grad f) = 0, x4": ("fem", {}, "arc"),
    "C^-1 as an FEM conductivity, x4": ("fem_inverse", {}, "arc"),
    "cumulative rho^1/2 on 3D weights, clamp 4, x4": (
        {"mode": "cumulative", "iterations": 4, "gamma": 0.5, "clamp": 4.0},
        {},
        "arc",
    ),
    "isotropic x3 (method = paper)": ({"mode": "isotropic", "iterations": 3}, {}, "arc"),
    "isotropic x4": ({"mode": "isotropic", "iterations": 4}, {}, "arc"),
    "isotropic x5": ({"mode": "isotropic", "iterations": 5}, {}, "arc"),
    "isotropic x3, B = tau I": ({"mode": "isotropic", "iterations": 3, "tau_exponent": 1.0}, {}, "arc"),
    "isotropic x3, B^-1 for B": ({"mode": "isotropic", "iterations": 3, "tau_exponent": -0.5}, {}, "arc"),
    "isotropic x3, free seam (seam_gamma 0.5)": ({"mode": "isotropic", "iterations": 3, "seam_gamma": 0.5}, {}, "arc"),
    "isotropic x3, free seam (seam_gamma 1)": ({"mode": "isotropic", "iterations": 3, "seam_gamma": 1.0}, {}, "arc"),
    "isotropic x3, no stitching": ({"mode": "isotropic", "iterations": 3}, {"sweeps": 0}, "arc"),
    "isotropic x3, stitching 10 rings 10 sweeps": ({"mode": "isotropic", "iterations": 3}, {"rings": 10, "sweeps": 10}, "arc"),
    "isotropic x3, equally spaced seam angles": ({"mode": "isotropic", "iterations": 3}, {}, "uniform"),
}


def _sqrtm(M):
    w, U = np.linalg.eigh(M)
    return np.einsum("fij,fj,fkj->fik", U, np.sqrt(np.maximum(w, 0.0)), U)


def _fem_matrix(uv, F, K):
    """``W`` with ``Σ_j W_ij (u_j - u_i) = 0`` the linear finite elements of ``div(K grad u) = 0`` on the disk map."""
    q = uv[F]
    d2 = disk_dets(uv, F)  # twice the signed area
    grad = np.empty((len(F), 3, 2))
    for k in range(3):
        e = q[:, (k + 2) % 3] - q[:, (k + 1) % 3]
        grad[:, k] = np.stack([-e[:, 1], e[:, 0]], axis=1) / d2[:, None]
    pairs = [(i, j) for i in range(3) for j in range(3) if i != j]
    vals = [-0.5 * np.abs(d2) * np.einsum("fa,fab,fb->f", grad[:, i], K, grad[:, j]) for i, j in pairs]
    rows = np.concatenate([F[:, i] for i, _ in pairs])
    cols = np.concatenate([F[:, j] for _, j in pairs])
    return sp.csr_matrix((np.concatenate(vals), (rows, cols)), shape=(len(uv), len(uv)))


def _tensor_reading(V, F, split, hm, kind, iterations=4):
    """Re-solves with weights built from a per-face tensor on the current disk triangles."""
    seam, south = split["seam"], hm["south"]
    uv0 = hm["disk_uv"]
    uv, S = uv0, hm["sphere"]
    A0 = quasi_harmonic_tensors(uv0, V, F, np.ones(len(F)), exponent=0.5)
    solver = DirichletSolver(seam)
    for k in range(iterations):
        tau = triangle_areas(S, F) / (0.5 * np.abs(disk_dets(uv, F)))
        C = quasi_harmonic_tensors(uv, V, F, tau, exponent=0.5)
        if kind == "fem":
            W = _fem_matrix(uv, F, C)
        elif kind == "fem_inverse":
            W = _fem_matrix(uv, F, np.linalg.inv(C))
        else:
            T = A0 / np.sqrt(tau)[:, None, None] if kind == "initial_A" else _sqrtm(C)
            W = tensor_mean_value_matrix(uv, V, F, T)
        new = solver.solve(W, uv)
        S_new = lift_halves(new, south, seam)
        dets = sphere_dets(S_new, F)
        if not (dets > 0).all():
            S_new, left = repair_flips(S_new, F, fixed=seam, dets=dets)
            if left:
                return S, f"solve {k + 1} folds {left} faces beyond repair: kept solve {k}"
            new = stereo_project(S_new, south)
            new[seam] = uv[seam]
        uv, S = new, S_new
    return S, ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--readings", default="", help="run only the readings whose label contains this")
    args = ap.parse_args(argv)
    chosen = {k: v for k, v in READINGS.items() if args.readings in k}
    results: dict[str, dict[str, dict]] = {k: {} for k in chosen}
    for model, (rel, pa, pr) in MODELS.items():
        mesh = read_mesh(str(MESHES / rel))
        V, F = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
        plane = symmetry_plane(V, F)
        split = symmetry_split(V, F, point=plane["point"], normal=np.asarray(plane["normal"]), mode="auto")
        maps = {"arc": hemisphere_map(V, F, face_half=split["face_half"], seam_loop=split["seam_loop"])}
        if any(v[2] == "uniform" for v in chosen.values()):
            n = len(split["seam_loop"])
            maps["uniform"] = hemisphere_map(
                V, F, face_half=split["face_half"], seam_loop=split["seam_loop"], seam_angles=2 * np.pi * np.arange(n) / n
            )
        for label, (refine, stitch, angles) in chosen.items():
            hm = maps[angles]
            t = time.perf_counter()
            if isinstance(refine, str):
                (S, note), scale = _tensor_reading(V, F, split, hm, refine), None
            else:
                r = quasi_harmonic_refine(
                    V,
                    F,
                    disk_uv=hm["disk_uv"],
                    face_half=split["face_half"],
                    seam=split["seam"],
                    system=hm["system"],
                    **({"expand_iterations": 0} | refine),
                )
                S, scale = r["sphere"], (None if refine["mode"] == "isotropic" else r["face_scale"])
                note = f"stopped after {r['iterations_done']} solves" if r["stopped_early"] else ""
            if stitch.get("sweeps", 5):
                S = seam_stitch(V, F, sphere=S, seam=split["seam"], face_scale=scale, **stitch)["sphere"]
            d = distortion(V, F, S)
            results[label][model] = d | {"seconds": time.perf_counter() - t, "note": note}
            print(
                f"{model:9s} {label:55s} angle {d['angle']:.3f} area {d['area']:.3f} flips {d['flips']} "
                f"(paper {pa:.2f} / {pr:.2f}) {note}",
                flush=True,
            )
    print()
    print(
        "| reading | "
        + " | ".join(f"{m} ({p[1]:.2f} / {p[2]:.2f})" for m, p in MODELS.items())
        + " | largest distance | flips | notes |"
    )
    print("|---|" + "---|" * (len(MODELS) + 3))
    for label, per in results.items():
        gap = max(max(abs(per[m]["angle"] - p[1]), abs(per[m]["area"] - p[2])) for m, p in MODELS.items())
        cells = " | ".join(f"{per[m]['angle']:.3f} / {per[m]['area']:.3f}" for m in MODELS)
        notes = "; ".join(f"{m}: {per[m]['note']}" for m in MODELS if per[m]["note"])
        print(f"| {label} | {cells} | {gap:.3f} | {sum(per[m]['flips'] for m in MODELS)} | {notes} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
