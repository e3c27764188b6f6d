"""Rotate B's spherical parameterization onto A's (:func:`remesh.align.align_spheres`).

Two parameterized shapes are put in correspondence by the rotation of B's sphere that best
matches a spherical signal of A (normalised surface positions, or their length): a global
search over a near-uniform set of rotations of SO(3), then a Nelder–Mead refinement of the
best candidates. The output is B with its ``sphere`` rotated (still flip-free: a rotation
keeps every face's orientation); the point ``s`` of A's sphere then corresponds to the
point ``s`` of B's, so uniform icosahedral remeshes of both at one level match vertex for
vertex. The report holds the rotation, its angle and the RMS signal difference (``score``,
in units of the shapes' RMS radius).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from remesh.align import SIGNALS, align_spheres
from toolkit.params import Choice, Int
from toolkit.registry import FilterSpec, Port
from toolkit.validate import check_parameterization

__all__ = ["FILTER"]

FILTER = FilterSpec(
    id="sphere_align",
    version=1,
    category="parameterization",
    summary="Rotate B's spherical parameterization to best match A's (global SO(3) search, then refinement).",
    inputs=(Port("a", "the reference shape, with its sphere"), Port("b", "the shape whose sphere is rotated")),
    outputs=(Port("mesh", "B with its sphere rotated onto A's"),),
    params=(
        Choice(
            "signal",
            default="position",
            choices=SIGNALS,
            doc="What is compared on the sphere: normalised surface positions, or only their distance to the centroid.",
        ),
        Int(
            "rotations", default=4096, min=64, max=100_000, doc="Rotations scored by the global search (near-uniform over SO(3))."
        ),
        Int(
            "sample_level",
            default=3,
            min=1,
            max=5,
            doc="Icosphere level of the points where the signals are compared (10·4^level + 2 points).",
        ),
    ),
    requires=("sphere",),
    produces=("sphere",),
    report=("rotation", "angle_degrees", "score", "coarse_score", "candidates"),
    references=(
        "E. Praun, H. Hoppe: Spherical parametrization and remeshing. SIGGRAPH 2003. doi:10.1145/882262.882276",
        "M. Alexa: Super-Fibonacci spirals: fast, low-discrepancy sampling of SO(3). CVPR 2022.",
    ),
    preconditions=("closed_genus0",),
    description=__doc__,
    example=(
        '[[node]]\nid = "aligned"\ntype = "sphere_align"\ninputs = ["param_a", "param_b"]\nparams = { signal = "position" }\n'
    ),
)


@FILTER.apply
def _apply(a, b, p, progress):
    sa = check_parameterization(a, "sphere_align: input 'a'")
    sb = check_parameterization(b, "sphere_align: input 'b'")
    r = align_spheres(
        a.vertices, a.faces, sa, b.vertices, b.faces, sb, signal=p.signal, rotations=p.rotations, sample_level=p.sample_level
    )
    progress(1.0, "aligned")
    rotated = sb @ r.rotation.T
    rotated /= np.linalg.norm(rotated, axis=1, keepdims=True)
    out = b.with_attrs(vertex={"sphere": rotated})
    report = {
        "rotation": r.rotation.tolist(),
        "angle_degrees": float(np.degrees(Rotation.from_matrix(r.rotation).magnitude())),
        "score": r.score,
        "coarse_score": r.coarse_score,
        "candidates": r.candidates,
    }
    return out, report
