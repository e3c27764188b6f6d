"""Optimal reflective symmetry plane of a surface (Kazhdan et al. 2003 descriptor).

The surface is voxelised as a thin shell on an N³ grid around its area-weighted
centroid ``c``; ``D`` is the Euclidean distance transform of the shell voxels and
``f = exp(-D²/R²)`` a smooth shell indicator. For a plane through ``c`` with unit
normal ``n`` the reflection is ``γ_n(x) = x - 2((x - c)·n) n`` and
``‖f - γ_n f‖² = 2(‖f‖² - ⟨f, γ_n f⟩)``, so only the correlation is needed; the
reported asymmetry is ``1 - ⟨f, γ_n f⟩/‖f‖²`` (0 = perfectly symmetric).

Search (method §1): every normal of a Fibonacci hemisphere is scored on a coarse grid,
several distinct local optima are kept (near-ties between very different planes are
common), each is refined by a shrinking pattern search on a finer grid (never on the
coarse grid, whose optimum is biased), and the best refined plane wins.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt, map_coordinates

from toolkit.budget import check_memory
from toolkit.params import Int
from toolkit.registry import FilterSpec
from toolkit.triangles import triangle_areas
from toolkit.validate import as_faces, as_vertices

__all__ = ["symmetry_plane", "FILTER"]

# Gaussian width of f, as a fraction of the shape radius (same on both grids, so the
# coarse and the fine search optimise the same function, discretised differently).
_WIDTH = 0.06


# Surface samples generated (and their voxels marked) per chunk: memory stays bounded
# whatever the triangles' count and shapes (long needles get up to 64 subdivisions per edge).
_SAMPLE_CHUNK = 1 << 20
# Peak bytes per voxel of the fine grid (distance transform, descriptor, reflected samples),
# with a margin: the model behind the memory check of ``resolution``.
_VOXEL_BYTES = 160


def _shell_voxels(
    V: NDArray[np.float64], F: NDArray[np.int64], origin: NDArray[np.float64], h: float, n: int
) -> NDArray[np.bool_]:
    """The ``n³`` voxels of spacing ``h`` from ``origin`` that no surface sample falls in (True = empty).

    Deterministic samples, about two per voxel face along every triangle, are generated and
    marked in chunks of at most ``_SAMPLE_CHUNK`` points.
    """
    occ = np.ones((n, n, n), bool)

    def mark(pts):
        idx = np.clip(np.rint((pts - origin) / h).astype(np.int64), 0, n - 1)
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = False

    mark(V)
    p0, p1, p2 = (np.take(V, F[:, k], axis=0) for k in range(3))
    longest = np.maximum(
        np.linalg.norm(p1 - p0, axis=1), np.maximum(np.linalg.norm(p2 - p1, axis=1), np.linalg.norm(p0 - p2, axis=1))
    )
    k = np.clip(np.ceil(longest / (0.5 * h)).astype(np.int64), 1, 64)  # subdivisions per edge
    for kk in np.unique(k):
        if kk == 1:
            continue
        i, j = np.meshgrid(np.arange(kk + 1), np.arange(kk + 1), indexing="ij")
        keep = (i + j) <= kk
        a = (i[keep] / kk)[None, :, None]
        b = (j[keep] / kk)[None, :, None]
        faces = np.flatnonzero(k == kk)
        per = max(1, _SAMPLE_CHUNK // a.shape[1])
        for lo in range(0, len(faces), per):
            sel = faces[lo : lo + per]
            q = p0[sel, None] + a * (p1[sel] - p0[sel])[:, None] + b * (p2[sel] - p0[sel])[:, None]
            mark(q.reshape(-1, 3))
    return occ


def _descriptor(V, F, c, radius, n):
    """Grid function f on an n³ grid covering the ball of ``radius`` around ``c``."""
    half = 1.08 * radius
    h = 2 * half / (n - 1)
    occ = _shell_voxels(V, F, c - half, h, n)
    D = distance_transform_edt(occ) * h
    f = np.exp(-((D / (_WIDTH * radius)) ** 2))
    mask = f > 0.05  # the correlation weight f(x) is negligible below
    coords = np.argwhere(mask)
    return {"f": f, "vals": f[mask], "xyz": coords * h + (c - half), "origin": c - half, "h": h, "norm2": float((f**2).sum())}


def _scores(desc, c, normals: NDArray[np.float64], chunk: int = 4_000_000) -> NDArray[np.float64]:
    """``⟨f, γ_n f⟩ / ‖f‖²`` for every normal (rows of ``normals``)."""
    xyz, vals, f = desc["xyz"], desc["vals"], desc["f"]
    rel = xyz - c
    out = np.empty(len(normals))
    per = max(1, chunk // max(len(xyz), 1))
    for s in range(0, len(normals), per):
        nn = normals[s : s + per]
        d = rel @ nn.T  # (p, k)
        refl = xyz[:, None, :] - 2.0 * d[:, :, None] * nn[None, :, :]
        g = (refl - desc["origin"]) / desc["h"]
        vals_r = map_coordinates(f, g.reshape(-1, 3).T, order=1, mode="constant", cval=0.0)
        out[s : s + per] = (vals_r.reshape(len(xyz), len(nn)) * vals[:, None]).sum(axis=0) / desc["norm2"]
    return out


def _fibonacci_hemisphere(k: int) -> NDArray[np.float64]:
    i = np.arange(k) + 0.5
    z = i / k  # z in (0, 1): hemisphere, one normal per plane
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _perturb(n: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    dirs = []
    for ang in np.arange(8) * np.pi / 4:
        d = n * np.cos(step) + np.sin(step) * (np.cos(ang) * u + np.sin(ang) * w)
        dirs.append(d)
    return np.asarray(dirs)


def symmetry_plane(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    resolution: int = 40,
    candidates: int = 3,
    coarse_resolution: int = 20,
    coarse_normals: int = 256,
) -> dict:
    """Find the plane of best reflective symmetry through the area-weighted centroid.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    resolution : int, optional
        Fine grid size N (N³ voxels) used for the refinement. Default 40.
    candidates : int, optional
        Number of distinct coarse optima refined. Default 3.
    coarse_resolution : int, optional
        Coarse grid size. Default 20.
    coarse_normals : int, optional
        Number of hemisphere normals scored on the coarse grid. Default 256.

    Returns
    -------
    dict
        ``point`` (3,) list, ``normal`` (3,) unit list (sign fixed: largest component
        positive), ``asymmetry`` float in [0, 1] (0 = perfect mirror symmetry, measured on
        the fine grid), ``candidates``: list of ``{"normal", "asymmetry"}`` refined.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if resolution < 8 or coarse_resolution < 8:
        raise ValueError(f"`resolution` and `coarse_resolution` must be >= 8, got {resolution}, {coarse_resolution}")
    if candidates < 1:
        raise ValueError(f"`candidates` must be >= 1, got {candidates}")
    grid = max(resolution, coarse_resolution)
    check_memory(f"symmetry plane on a {grid}³ voxel grid", _VOXEL_BYTES * grid**3 + 64 * len(F), "choose a smaller resolution")
    p = np.take(V, F, axis=0)
    area = triangle_areas(V, F)
    c = (p.mean(axis=1) * area[:, None]).sum(axis=0) / max(area.sum(), 1e-300)
    radius = float(np.linalg.norm(V - c, axis=1).max())
    if radius <= 0:
        raise ValueError("all vertices coincide: no symmetry plane")

    coarse = _descriptor(V, F, c, radius, coarse_resolution)
    normals = _fibonacci_hemisphere(coarse_normals)
    sc = _scores(coarse, c, normals)
    # distinct local optima: greedy by score, at least 25° apart as planes
    order = np.argsort(-sc)
    picked: list[int] = []
    cos_sep = np.cos(np.radians(25.0))
    for i in order:
        if all(abs(normals[i] @ normals[j]) < cos_sep for j in picked):
            picked.append(int(i))
        if len(picked) == candidates:
            break

    fine = _descriptor(V, F, c, radius, resolution)
    results = []
    angle_step = np.radians(8.0)
    for i in picked:
        n = normals[i]
        best = float(_scores(fine, c, n[None])[0])
        step = angle_step
        for _ in range(12):  # at most 12 pattern steps (a sphere improves forever by noise)
            if step <= np.radians(0.5):
                break
            trial = _perturb(n, step)
            s = _scores(fine, c, trial)
            j = int(np.argmax(s))
            if s[j] > best:
                best, n = float(s[j]), trial[j] / np.linalg.norm(trial[j])
            else:
                step *= 0.5
        results.append((best, n))
    best, n = max(results, key=lambda t: t[0])
    n = n * np.sign(n[np.argmax(np.abs(n))])
    return {
        "point": [float(x) for x in c],
        "normal": [float(x) for x in n],
        "asymmetry": float(max(0.0, 1.0 - best)),
        "candidates": [{"normal": [float(x) for x in nn], "asymmetry": float(max(0.0, 1.0 - s))} for s, nn in results],
    }


FILTER = FilterSpec(
    id="symmetry_plane",
    version=1,
    category="symmetry",
    summary="Find the optimal reflective symmetry plane (Kazhdan's reflective symmetry descriptor).",
    params=(
        Int("resolution", default=40, min=8, max=256, doc="Fine voxel grid size N (N³ voxels) for the refinement."),
        Int(
            "candidates",
            default=3,
            min=1,
            max=16,
            doc="Number of distinct coarse optima refined on the fine grid; the best wins.",
        ),
    ),
    produces=("symmetry_plane",),
    report=("normal", "asymmetry"),
    references=(
        "M. Kazhdan, B. Chazelle, D. Dobkin, T. Funkhouser, S. Rusinkiewicz: A Reflective Symmetry Descriptor "
        "for 3D Models. Algorithmica 38 (2003). doi:10.1007/s00453-003-1050-5",
    ),
    description=__doc__,
    example='[[node]]\nid = "plane"\ntype = "symmetry_plane"\ninputs = ["mesh"]\nparams = { resolution = 40 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    plane = symmetry_plane(mesh.vertices, mesh.faces, resolution=p.resolution, candidates=p.candidates)
    meta = {"point": plane["point"], "normal": plane["normal"], "asymmetry": plane["asymmetry"]}
    return mesh.with_attrs(meta={"symmetry_plane": meta}), {"normal": plane["normal"], "asymmetry": plane["asymmetry"]}
