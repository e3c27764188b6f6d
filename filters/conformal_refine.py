"""Conformal refinement on the sphere: cotangent-harmonic re-solves in two stereographic charts.

The angle-preserving end of ``spherical_parameterize`` (``balance = 0``). A closed genus-0
surface has a conformal map onto the sphere, unique up to Möbius maps; discretely, with
cotangent weights, it is harmonic in every stereographic chart. Starting from a bijective
spherical map (the hemisphere maps), this filter runs Schwarz's alternating method on two
overlapping caps:

1. north chart (projection from the south pole): the vertices with ``z > -overlap`` are
   re-solved with the cotangent Laplacian of the surface, the others stay at their chart
   positions and act as the boundary;
2. south chart (projection from the north pole), the same with ``z < overlap``.

A fixed point is harmonic in both charts, which differ by an inversion, hence conformal.
The free sets and their factorizations are set up once (from the starting map); each
round is four triangular solves. Rounds stop when no vertex moves more than ``tol``.

Cotangent weights are negative across obtuse corners and the fixed boundary of a cap is
not convex, so a round can fold faces; a few (up to max(50, 0.1 % of the faces)) are
untangled locally on the sphere. If there are more, or the untangling fails, the
refinement steps back to the previous round's (bijective) map and stops
(``stopped_early``; ``rounds = 0`` means the input is returned unchanged). Shapes with
long limbs fail there: a conformal map squeezes a limb exponentially, past double
precision.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from toolkit.mover import KernelMover, repair_flips
from toolkit.operators import cotan_laplacian
from toolkit.params import Float, Int
from toolkit.registry import FilterSpec
from toolkit.sparse import SymmetricFactor
from toolkit.spheremaps import stereo_lift, stereo_project
from toolkit.topology import vertex_adjacency
from toolkit.triangles import flipped_faces, sphere_dets, unit
from toolkit.validate import as_faces, as_vertices

__all__ = ["conformal_refine", "FILTER"]

# a round whose solve folds more faces than this is not repaired but rejected: slivers fold
# a few faces a round, while a round that fails on a limbed shape folds whole regions
REPAIR_MAX_FACES = 50
REPAIR_MAX_SHARE = 0.001


class _Chart:
    """One cap: its free vertices, the factored free block and the coupling to the boundary."""

    def __init__(self, L, free: NDArray[np.bool_], south: bool):
        self.south = south
        self.free = np.flatnonzero(free)
        fixed = np.flatnonzero(~free)
        rows = L[self.free]
        Lfb = rows[:, fixed].tocsc()
        used = np.flatnonzero(np.diff(Lfb.indptr) > 0)  # fixed vertices next to a free one
        self.bnd = fixed[used]
        self.Lfb = Lfb[:, used]
        # the Dirichlet block of the cotangent Laplacian is symmetric positive definite
        # (the P1 stiffness matrix): one Cholesky. Factored once, so in CHOLMOD's own
        # ordering: a METIS order costs more than the fill it saves, at every size
        A = rows[:, self.free].tocsc()
        A.sort_indices()
        self.factor = SymmetricFactor(A, ordering="amd")
        if not self.factor.factor(A):
            raise RuntimeError("the cap's cotangent block is not positive definite (degenerate triangles)")

    def solve(self, S: NDArray[np.float64]) -> NDArray[np.float64]:
        rhs = -(self.Lfb @ stereo_project(S[self.bnd], np.full(len(self.bnd), self.south)))
        p = self.factor.solve(rhs)
        out = S.copy()
        out[self.free] = stereo_lift(p, np.full(len(self.free), self.south))
        return out


def conformal_refine(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    *,
    sphere: NDArray[np.float64],
    iterations: int = 3,
    overlap: float = 0.6,
    tol: float = 1e-3,
) -> dict:
    """Alternating cotangent-harmonic re-solves in the north and south stereographic charts.

    Parameters
    ----------
    vertices : (n_vertices, 3) float64
    faces : (n_faces, 3) int64
    sphere : (n_vertices, 3) float64
        A bijective spherical map (every face determinant > 0) with vertices on both sides
        of the equator: the caps are ``z > -overlap`` and ``z < overlap`` of this map.
    iterations : int, optional
        Most rounds (one north and one south solve each). Default 3: the angle distortion
        settles within a few rounds; later rounds mostly drift along the Möbius maps, which
        the final normalisation fixes anyway.
    overlap : float, optional
        Half-height of the band ``|z| < overlap`` that both caps re-solve. Default 0.6.
    tol : float, optional
        Stop when no vertex moved more than this (chord length on the unit sphere). Default 1e-3.

    Returns
    -------
    dict
        ``sphere``, ``rounds`` (accepted rounds), ``change`` (largest vertex move of the
        last accepted round), ``converged``, ``stopped_early``, ``repaired`` (faces
        untangled), ``flips`` (0 for a bijective input).

    Raises
    ------
    ValueError
        If a cap would have no boundary (no vertex with ``z <= -overlap`` or ``z >= overlap``).
    """
    V = as_vertices(vertices)
    F = as_faces(faces, len(V))
    if iterations < 0:
        raise ValueError(f"`iterations` must be >= 0, got {iterations}")
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f"`overlap` must be in [0, 1), got {overlap}")
    S = np.array(sphere, np.float64, copy=True)
    if S.shape != V.shape or not np.isfinite(S).all():
        raise ValueError(f"`sphere` must be a finite ({len(V)}, 3) array, got shape {S.shape}")
    S = unit(S)
    z = S[:, 2]
    for name, count in (("z <= -overlap", int((z <= -overlap).sum())), ("z >= overlap", int((z >= overlap).sum()))):
        if count == 0:
            raise ValueError(f"`sphere`: no vertex with {name} (overlap {overlap}): a cap would have no boundary")
    L = cotan_laplacian(V, F)
    rounds, repaired, change, stopped = 0, 0, 0.0, False
    try:
        charts = (_Chart(L, z > -overlap, south=False), _Chart(L, z < overlap, south=True))
    except RuntimeError:  # not positive definite (degenerate triangles)
        charts, stopped = None, True
    adjacency = mover = None  # for the local repairs: built on the first, reused by the next
    for _ in range(iterations if charts else 0):
        T = S
        for chart in charts:
            T = chart.solve(T)
        if not np.isfinite(T).all():
            stopped = True
            break
        dets = sphere_dets(T, F)
        bad = ~(dets > 0)
        if bad.sum() > max(REPAIR_MAX_FACES, REPAIR_MAX_SHARE * len(F)):
            stopped = True  # a folded region, not a few slivers: do not spend seconds untangling it
            break
        if bad.any():
            if mover is None:
                adjacency, mover = vertex_adjacency(F, len(V)), KernelMover(F, len(V))
            T, remaining = repair_flips(T, F, max_rounds=60, patience=10, dets=dets, adjacency=adjacency, mover=mover)
            if remaining:
                stopped = True
                break
            repaired += int(bad.sum())
        change = float(np.sqrt(((T - S) ** 2).sum(axis=1)).max())
        S = T
        rounds += 1
        if change < tol:
            break
    return {
        "sphere": S,
        "rounds": rounds,
        "change": change,
        "converged": rounds > 0 and change < tol,
        "stopped_early": stopped,
        "repaired": repaired,
        "flips": int(flipped_faces(S, F).sum()),
    }


FILTER = FilterSpec(
    id="conformal_refine",
    version=1,
    category="parameterization",
    summary="Conformal refinement: alternating cotangent-harmonic re-solves in two stereographic charts.",
    params=(
        Int("iterations", default=3, min=0, max=100, doc="Most rounds (one north and one south re-solve each)."),
        Float(
            "overlap",
            default=0.6,
            min=0.0,
            max=0.99,
            doc="Both caps re-solve the band -overlap < z < overlap of the input map (height on the unit sphere).",
        ),
        Float(
            "tol",
            default=1e-3,
            min=0.0,
            max=1.0,
            doc="Stop when no vertex moved more than this in a round (chord length on the unit sphere).",
        ),
    ),
    requires=("sphere",),
    produces=("sphere",),
    report=("rounds", "change", "converged", "stopped_early", "repaired", "flips"),
    references=(
        "P. T. Choi, K. C. Lam, L. M. Lui: FLASH: Fast landmark aligned spherical harmonic parameterization "
        "for genus-0 closed brain surfaces. SIAM J. Imaging Sci. 8 (2015). doi:10.1137/130950008",
        "U. Pinkall, K. Polthier: Computing discrete minimal surfaces and their conjugates. "
        "Experimental Math. 2 (1993) (cotangent weights).",
        "H. A. Schwarz: Über einen Grenzübergang durch alternierendes Verfahren (1870).",
    ),
    description=__doc__,
    example='[[node]]\nid = "conformal"\ntype = "conformal_refine"\ninputs = ["hemi"]\nparams = { iterations = 3 }\n',
)


@FILTER.apply
def _apply(mesh, p, progress):
    r = conformal_refine(mesh.vertices, mesh.faces, sphere=mesh.vertex_attrs["sphere"], **p.kwargs())
    out = mesh.with_attrs(vertex={"sphere": r["sphere"]})
    return out, {k: r[k] for k in FILTER.report}
