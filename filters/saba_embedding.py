"""Saba, Yavneh, Gotsman and Sheffer's practical spherical embedding (2005): a baseline.

The method minimises the spring (Dirichlet) energy ``E = Σ_ij w_ij |s_i - s_j|²`` over
unit vectors ``s_i``. Its first stage is projected Gauss-Seidel (each vertex moves to the
normalised weighted average of its neighbours), which the authors observe lowers the
residual only for a while, after which the iterates creep towards a collapse; its second
stage is a nonlinear minimisation of the same energy with the collapse held off by
keeping the centre of mass at the origin.

What is settled here where the paper leaves room, so the baseline is reproducible and
always bijective:

* **start**: a Tutte embedding (uniform weights) of the mesh punctured at its most
  regular face, lifted stereographically (``toolkit.spheremaps.puncture_map``): bijective in
  the plane; the few chord triangles the lift bends over are untangled locally;
* **Gauss-Seidel** over independent vertex sets (no two movers share a face, so a set
  moves at once exactly as sequential Gauss-Seidel would), each move restricted to the
  vertex's kernel on the sphere (``toolkit.mover.KernelMover``): a move that would flip a
  face is shortened until it does not, so the map stays bijective at every step;
* **the nonlinear stage** is the same kernel-restricted sweep with over-relaxation
  (``relaxation`` > 1) after the plain sweeps stall, and the centre-of-mass constraint is
  enforced after every sweep by the Möbius boost that sends the area-weighted centroid of
  the vertices to the origin (backed off if it would flip a chord triangle);
* **weights**: ``cotan`` (the Dirichlet energy; negative cotangents clamped to a small
  positive floor, since a projected average needs positive weights) or ``uniform``
  (Tutte springs);
* **budget**: the method is slow (the paper's Table 1: minutes for 40k faces), so it
  stops after ``iterations`` sweeps, after ``max_seconds``, or when a sweep lowers the
  energy by less than ``tol`` (relative), whichever comes first, and reports which.

The result has 0 flipped faces by construction; if the start cannot be untangled the
filter raises rather than return a folded map.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from toolkit.errors import FilterRuntimeError
from toolkit.mover import KernelMover, repair_flips
from toolkit.operators import cotan_laplacian
from toolkit.params import Choice, Float, Int
from toolkit.registry import FilterSpec
from toolkit.spheremaps import mobius_boost, puncture_map
from toolkit.topology import independent_sets, vertex_adjacency
from toolkit.triangles import flipped_faces, triangle_areas, unit
from toolkit.validate import as_faces, as_vertices

__all__ = ["saba_embedding", "FILTER"]

CHECK_EVERY = 5
"""Sweeps between energy evaluations (the stopping test uses the mean gain per sweep)."""


def _weights(V: NDArray[np.float64], F: NDArray[np.int64], kind: str) -> sp.csr_matrix:
    n = len(V)
    if kind == "uniform":
        return vertex_adjacency(F, n).astype(np.float64).tocsr()
    W = -cotan_laplacian(V, F)
    W.setdiag(0.0)
    W.eliminate_zeros()
    floor = 1e-3 * float(np.abs(W.data).mean())
    W.data = np.maximum(W.data, floor)
    return W.tocsr()


def _energy(W: sp.coo_matrix, S: NDArray[np.float64]) -> float:
    d = S[W.row] - S[W.col]
    return float(0.5 * (W.data * (d * d).sum(axis=1)).sum())


def _recenter(S: NDArray[np.float64], F: NDArray[np.int64], vertex_area: NDArray[np.float64]) -> NDArray[np.float64]:
    c = (vertex_area[:, None] * S).sum(axis=0) / vertex_area.sum()
    a = c.copy()
    for _ in range(8):
        if a @ a < 1e-16 or a @ a >= 0.81:
            return S
        T = mobius_boost(S, a)
        if not flipped_faces(T, F).any():
            return T
        a *= 0.5
    return S


def saba_embedding(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    weights: str = "cotan",
    iterations: int = 300,
    max_seconds: float = 6.0,
    relaxation: float = 1.6,
    tol: float = 1e-5,
) -> tuple[NDArray[np.float64], dict]:
    """Flip-free projected Gauss-Seidel plus over-relaxed minimisation of the spring energy on the sphere.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
        Closed genus 0, counter-clockwise seen from outside.
    weights : {'cotan', 'uniform'}
        Spring weights (see the module notes). Default 'cotan'.
    iterations : int
        Most sweeps over all vertices. Default 300.
    max_seconds : float
        Wall-clock budget of the sweeps (seconds). Default 6.
    relaxation : float
        Over-relaxation factor of the nonlinear stage (1 = plain Gauss-Seidel). Default 1.6.
    tol : float
        Stop when a sweep lowers the energy by less than this fraction. Default 1e-5.

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Unit vectors, every face ``det > 0``.
    report : dict
        ``sweeps``, ``stage2_from`` (first over-relaxed sweep, or None), ``energy_start``,
        ``energy``, ``stopped`` ('converged' | 'iterations' | 'time'), ``repaired_start``, ``flips``.

    Raises
    ------
    ValueError
        On an unknown ``weights``.
    FilterRuntimeError
        If the start cannot be made flip-free.
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if weights not in ("cotan", "uniform"):
        raise ValueError(f"`weights` must be 'cotan' or 'uniform', got {weights!r}")
    n = len(V)
    t0 = time.perf_counter()
    S, _ = puncture_map(V, F, weights="uniform")
    S = unit(S)
    bad = flipped_faces(S, F)
    if bad.sum() > len(F) / 2:
        S[:, 0] = -S[:, 0]
        bad = flipped_faces(S, F)
    repaired = int(bad.sum())
    if repaired:
        S, remaining = repair_flips(S, F, max_rounds=100, patience=20)
        if remaining:
            raise FilterRuntimeError(f"saba_embedding: {remaining} faces of the Tutte start stay folded")
    W = _weights(V, F, weights)
    A = vertex_adjacency(F, n)
    sets = independent_sets(A, np.ones(n, bool), seed=0)
    rows = [W[ind] for ind in sets]  # each set's rows, sliced once
    mover = KernelMover(F, n)
    fa = triangle_areas(V, F)
    vertex_area = np.bincount(F.ravel(), np.repeat(fa, 3), minlength=n) / 3.0
    S = _recenter(S, F, vertex_area)
    Wc = W.tocoo()
    e0 = e = _energy(Wc, S)
    sweeps, stage2, stopped = 0, None, "iterations"
    omega = 1.0
    steps = (1.0, 0.5, 0.125)
    while sweeps < iterations:
        if time.perf_counter() - t0 > max_seconds:
            stopped = "time"
            break
        for ind, Wi in zip(sets, rows):
            avg = unit(Wi @ S)
            target = S[ind] + omega * (avg - S[ind]) if omega != 1.0 else avg
            mover.move(S, ind, target, steps=steps, policy="largest")
        S = _recenter(S, F, vertex_area)
        sweeps += 1
        if sweeps % CHECK_EVERY and sweeps < iterations:
            continue
        e_new = _energy(Wc, S)
        gain = (e - e_new) / max(e, 1e-300) / CHECK_EVERY
        e = e_new
        if gain < tol:
            if omega == 1.0 and relaxation != 1.0:
                omega, stage2 = relaxation, sweeps  # plain Gauss-Seidel stalled: the nonlinear stage
                continue
            stopped = "converged"
            break
    flips = int(flipped_faces(S, F).sum())
    if flips:  # cannot happen with kernel-restricted moves; never return a folded map silently
        raise FilterRuntimeError(f"saba_embedding: {flips} flipped faces after {sweeps} sweeps")
    return S, {
        "sweeps": sweeps,
        "stage2_from": stage2,
        "energy_start": e0,
        "energy": e,
        "stopped": stopped,
        "repaired_start": repaired,
        "flips": flips,
    }


FILTER = FilterSpec(
    id="saba_embedding",
    version=1,
    category="parameterization",
    summary="Baseline: Saba et al. 2005 spherical embedding (projected Gauss-Seidel on the spring energy), flip-free.",
    params=(
        Choice(
            "weights",
            default="cotan",
            choices=("cotan", "uniform"),
            doc="Spring weights: cotangent (Dirichlet energy, negatives clamped) or uniform (Tutte).",
        ),
        Int("iterations", default=300, min=0, max=1_000_000, doc="Most Gauss-Seidel sweeps over all vertices."),
        Float(
            "max_seconds",
            default=6.0,
            min=0.0,
            max=86_400.0,
            doc="Wall-clock budget of the sweeps in seconds (the method is slow; the report says if it hit it).",
        ),
        Float(
            "relaxation",
            default=1.6,
            min=1.0,
            max=1.95,
            doc="Over-relaxation of the nonlinear stage once plain sweeps stall (1 = plain Gauss-Seidel).",
        ),
        Float("tol", default=1e-5, min=0.0, max=1.0, doc="Stop when a sweep lowers the energy by less than this fraction."),
    ),
    produces=("sphere",),
    report=("sweeps", "stage2_from", "energy_start", "energy", "stopped", "repaired_start", "flips"),
    preconditions=("closed_genus0",),
    references=(
        "S. Saba, I. Yavneh, C. Gotsman, A. Sheffer: Practical spherical embedding of manifold triangle meshes. "
        "Shape Modeling International (SMI) 2005.",
        "C. Gotsman, X. Gu, A. Sheffer: Fundamentals of spherical parameterization for 3D meshes. "
        "ACM Trans. Graph. 22(3) (SIGGRAPH 2003).",
    ),
    description=__doc__,
    example='[[node]]\nid = "saba"\ntype = "saba_embedding"\ninputs = ["mesh"]\nparams = { max_seconds = 8.0 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    S, rep = saba_embedding(mesh.vertices, mesh.faces, **p.kwargs())
    return mesh.with_attrs(vertex={"sphere": S}), rep
