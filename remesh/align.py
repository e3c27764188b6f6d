"""Rotational alignment of two spherical parameterizations.

Two shapes mapped onto the unit sphere are in correspondence once their spheres are rotated
into agreement: the point ``s`` of A's sphere then matches the point ``s`` of B's sphere. The
rotation ``R`` (B's aligned sphere is ``sphere_b @ R.T``) minimises the mean squared
difference of a spherical signal of the two shapes,

    E(R) = mean_p || f_A(p) - f_B(R^T p) ||²,

over sample points ``p`` (an icosphere). The signal is the surface position relative to the
centroid, divided by the RMS radius (``"position"``: unique optimum for any shape, as the
position map is injective), or only its length (``"radius"``: invariant to rotating the
shapes in space, at the price of the shapes' own rotational symmetries).

The search is global then local: ``E`` is evaluated with nearest-sample lookups on a dense
icosphere for a near-uniform set of rotations covering SO(3) (a super-Fibonacci spiral,
Alexa 2022), and the best few are refined by Nelder–Mead on a rotation vector with ``E``
evaluated exactly through :class:`remesh.locate.SphereLocator` (piecewise-linear signals).
Only proper rotations are searched: a reflection would turn every face of B's sphere inside
out, which is no parameterization.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from remesh.icosahedral import uniform_sphere
from remesh.locate import SphereLocator, transfer

__all__ = ["Alignment", "align_spheres", "rotation_grid", "spherical_signal", "SIGNALS"]

SIGNALS = ("position", "radius")


@dataclass(frozen=True)
class Alignment:
    """The rotation taking B's sphere onto A's, and how well the signals then agree.

    ``rotation`` is a (3, 3) proper rotation matrix (B's aligned sphere is ``sphere_b @ rotation.T``);
    ``score`` the RMS signal difference after alignment (0 for identical shapes, in units of the
    shapes' RMS radius); ``coarse_score`` the best score of the global search; ``candidates`` the
    number of rotations the global search scored.
    """

    rotation: NDArray[np.float64]
    score: float
    coarse_score: float
    candidates: int


def rotation_grid(n: int) -> NDArray[np.float64]:
    """``n`` near-uniformly spread rotations of SO(3) as (n, 4) unit quaternions (x, y, z, w).

    The super-Fibonacci spiral (M. Alexa, CVPR 2022): deterministic and with a low dispersion.
    """
    if n < 1:
        raise ValueError(f"`n` must be at least 1, got {n}")
    phi = np.sqrt(2.0)
    psi = 1.533751168755204288118041
    i = np.arange(n, dtype=np.float64) + 0.5
    s = i / n
    r = np.sqrt(s)
    big_r = np.sqrt(1.0 - s)
    alpha = 2.0 * np.pi * i / phi
    beta = 2.0 * np.pi * i / psi
    return np.stack([r * np.sin(alpha), r * np.cos(alpha), big_r * np.sin(beta), big_r * np.cos(beta)], axis=1)


def spherical_signal(vertices: Any, signal: str = "position") -> NDArray[np.float64]:
    """Per-vertex signal of a surface, normalised for translation and scale.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
        Surface positions.
    signal : {"position", "radius"}
        ``position``: ``(x - c) / r_rms`` (3 channels); ``radius``: its length (1 channel).

    Returns
    -------
    (n_vertices, k) float64
    """
    if signal not in SIGNALS:
        raise ValueError(f"`signal` must be one of {', '.join(SIGNALS)}, got {signal!r}")
    V = np.asarray(vertices, dtype=np.float64)
    d = V - V.mean(axis=0)
    rms = float(np.sqrt(np.einsum("ij,ij->", d, d) / max(len(d), 1)))
    if not rms > 0:
        raise ValueError("the surface has no extent (all vertices coincide)")
    d /= rms
    if signal == "radius":
        return np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
    return d


def _sampled(locator: SphereLocator, values: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    fi, b = locator.locate(points)
    return transfer(values, locator.faces, fi, b)


def align_spheres(
    vertices_a: Any,
    faces_a: Any,
    sphere_a: Any,
    vertices_b: Any,
    faces_b: Any,
    sphere_b: Any,
    *,
    signal: str = "position",
    rotations: int = 4096,
    sample_level: int = 3,
    lookup_level: int = 5,
    refine: int = 4,
    locators: tuple[SphereLocator | None, SphereLocator | None] = (None, None),
) -> Alignment:
    """Rotation of B's sphere that best matches A's signal (global SO(3) search, then refinement).

    Parameters
    ----------
    vertices_a, faces_a, sphere_a : arrays
        Shape A: positions (n_a, 3), faces (m_a, 3), flip-free unit sphere (n_a, 3).
    vertices_b, faces_b, sphere_b : arrays
        Shape B, likewise (any vertex count).
    signal : {"position", "radius"}
        What is compared (see :func:`spherical_signal`).
    rotations : int
        Rotations scored by the global search (:func:`rotation_grid`).
    sample_level : int
        Icosphere level of the sample points ``p`` (``10·4^level + 2`` points).
    lookup_level : int
        Icosphere level on which B's signal is tabulated for the global search's nearest lookups.
    refine : int
        How many of the best global candidates are refined locally.
    locators : pair of SphereLocator or None
        Prebuilt locators of ``(sphere_a, faces_a)`` and ``(sphere_b, faces_b)``.

    Returns
    -------
    Alignment
    """
    if rotations < 1 or refine < 1:
        raise ValueError(f"`rotations` and `refine` must be at least 1, got {rotations} and {refine}")
    loc_a = locators[0] or SphereLocator(sphere_a, faces_a)
    loc_b = locators[1] or SphereLocator(sphere_b, faces_b)
    fa_v = spherical_signal(vertices_a, signal)
    fb_v = spherical_signal(vertices_b, signal)
    P, _ = uniform_sphere(sample_level)
    fa = _sampled(loc_a, fa_v, P)
    Q, _ = uniform_sphere(lookup_level)
    fb_q = _sampled(loc_b, fb_v, Q)
    tree = cKDTree(Q)

    quats = rotation_grid(rotations)
    mats = Rotation.from_quat(quats).as_matrix()  # (n, 3, 3)
    scores = np.empty(len(mats))
    chunk = max(1, 2_000_000 // len(P))
    for i in range(0, len(mats), chunk):
        m = mats[i : i + chunk]
        # R^T p for every rotation and sample: p @ R (row vectors).
        pts = np.einsum("pj,njk->npk", P, m).reshape(-1, 3)
        _, near = tree.query(pts)
        diff = fb_q[near].reshape(len(m), len(P), -1) - fa[None]
        scores[i : i + len(m)] = np.einsum("npk,npk->n", diff, diff) / len(P)
    best = np.argsort(scores)[:refine]

    def energy(rotvec: NDArray[np.float64]) -> float:
        R = Rotation.from_rotvec(rotvec).as_matrix()
        d = _sampled(loc_b, fb_v, P @ R) - fa
        return float(np.einsum("pk,pk->", d, d) / len(P))

    step = np.sqrt(np.pi**2 / rotations) * 0.5  # about the grid's spacing, in radians
    best_vec, best_e = None, np.inf
    for k in best:
        x0 = Rotation.from_quat(quats[k]).as_rotvec()
        simplex = np.vstack([x0, x0 + step * np.eye(3)])
        res = minimize(
            energy, x0, method="Nelder-Mead", options={"initial_simplex": simplex, "xatol": 1e-6, "fatol": 1e-12, "maxiter": 2000}
        )
        if res.fun < best_e:
            best_vec, best_e = res.x, float(res.fun)
    R = Rotation.from_rotvec(best_vec).as_matrix()
    return Alignment(
        rotation=R, score=float(np.sqrt(best_e)), coarse_score=float(np.sqrt(scores[best[0]])), candidates=int(len(mats))
    )
