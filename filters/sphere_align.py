"""Rotate B's spherical parameterization onto A's (:func:`remesh.align.align_spheres`).

Two parameterized shapes are put in correspondence by the rotation of B's sphere that best
matches a spherical signal of A (normalised surface positions, or their length): a global
search over a near-uniform set of rotations of SO(3), then a Nelder–Mead refinement of the
best candidates. The output is B with its ``sphere`` rotated (still flip-free: a rotation
keeps every face's orientation); the point ``s`` of A's sphere then corresponds to the
point ``s`` of B's, so uniform icosahedral remeshes of both at one level match vertex for
vertex. The report holds the rotation, its angle and the RMS signal difference (``score``,
in units of the shapes' RMS radius).

With ``landmarks`` (a CSV file of vertex pairs: A's vertex, B's vertex, one pair a line, an
optional header line), B's rotated map is then deformed until each landmark vertex of B sits
exactly on A's sphere point of its partner (:func:`remesh.landmarks.match_landmarks`): the map
first moves by a smooth field through the landmarks' displacements, as far as stays flip-free;
whatever is left, each landmark is dragged along its great circle as far as keeps every face
positively oriented and the map relaxed with the landmarks pinned (``sphere_relax``'s energy,
measured against B's map itself, so it changes only what the landmarks demand), until all are
there. Every step is flip-free. A landmark that cannot get closer without flipping a face is
an error naming its pair and line.

With ``register``, B's map is finally moved, flip-free, until the composed map B → sphere → A
is as rigid as it can be (:func:`remesh.registration.register_map`: a distortion of each of
B's faces against the triangle of A's surface over its sphere corners, minimised by projected
Newton, the landmarks pinned): the rotation only matches the two parameterizations up to where
they differ, the registration matches the surfaces.
"""

from __future__ import annotations

import os

import numpy as np
from scipy.spatial.transform import Rotation

from remesh.align import SIGNALS, align_spheres
from remesh.landmarks import check_pairs, match_landmarks, pair_names, read_pairs
from remesh.registration import register_map
from toolkit.params import Bool, Choice, Int, Path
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
        Path(
            "landmarks",
            default="",
            allow_empty=True,
            must_exist=True,
            extensions=(".csv", ".txt"),
            doc='CSV of vertex pairs "A vertex, B vertex" (one a line, optional header): after the rotation, '
            "B's map is deformed flip-free until each B vertex sits on its partner's point of A's sphere; \"\" = none.",
        ),
        Bool(
            "register",
            default=False,
            doc="Finally move B's map, flip-free (landmarks pinned), until B -> sphere -> A is as rigid as it can be "
            "(a non-rigid registration of the surfaces).",
        ),
    ),
    requires=("sphere",),
    produces=("sphere",),
    report=(
        "rotation",
        "angle_degrees",
        "score",
        "coarse_score",
        "candidates",
        "landmarks",
        "landmark_rounds",
        "landmark_residual",
        "landmark_arc_degrees",
        "registration_iterations",
        "registration_energy_before",
        "registration_energy_after",
    ),
    references=(
        "E. Praun, H. Hoppe: Spherical parametrization and remeshing. SIGGRAPH 2003. doi:10.1145/882262.882276",
        "M. Alexa: Super-Fibonacci spirals: fast, low-discrepancy sampling of SO(3). CVPR 2022.",
        "P. Schmidt, J. Born, M. Campen, L. Kobbelt: Distortion-minimizing injective maps between surfaces. "
        "ACM TOG 38(6), 2019. doi:10.1145/3355089.3356519",
        "P. Schmidt, D. Pieper, L. Kobbelt: Surface maps via adaptive triangulations. Computer Graphics Forum 42(2), 2023. "
        "doi:10.1111/cgf.14747",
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
    pairs = None
    if p.landmarks:
        where = f"sphere_align: landmarks {os.path.basename(p.landmarks)}"
        pairs, lines = read_pairs(p.landmarks, where)
        pairs = check_pairs(pairs, a.n_vertices, b.n_vertices, where, lines)
    r = align_spheres(
        a.vertices, a.faces, sa, b.vertices, b.faces, sb, signal=p.signal, rotations=p.rotations, sample_level=p.sample_level
    )
    progress(1.0, "aligned")
    rotated = sb @ r.rotation.T
    rotated /= np.linalg.norm(rotated, axis=1, keepdims=True)
    matched = {"landmarks": 0, "rounds": 0, "residual": 0.0, "arc_degrees": 0.0}
    if pairs is not None:
        names = pair_names(pairs, lines)
        rotated, matched = match_landmarks(rotated, b.faces, pairs[:, 1], sa[pairs[:, 0]], names=names, where=where)
        matched["landmarks"] = len(pairs)
        progress(1.0, "landmarks matched")
    registered = {"iterations": 0, "energy_before": 0.0, "energy_after": 0.0}
    if p.register:
        fixed = None
        if pairs is not None:
            fixed = np.zeros(b.n_vertices, bool)
            fixed[pairs[:, 1]] = True
        rotated, registered = register_map(a.vertices, a.faces, sa, b.vertices, b.faces, rotated, fixed=fixed)
        progress(1.0, "registered")
    out = b.with_attrs(vertex={"sphere": rotated})
    report = {
        "rotation": r.rotation.tolist(),
        "angle_degrees": float(np.degrees(Rotation.from_matrix(r.rotation).magnitude())),
        "score": r.score,
        "coarse_score": r.coarse_score,
        "candidates": r.candidates,
        "landmarks": matched["landmarks"],
        "landmark_rounds": matched["rounds"],
        "landmark_residual": matched["residual"],
        "landmark_arc_degrees": matched["arc_degrees"],
        "registration_iterations": registered["iterations"],
        "registration_energy_before": registered["energy_before"],
        "registration_energy_after": registered["energy_after"],
    }
    return out, report
