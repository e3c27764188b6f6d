"""One in-between shape of two meshes with the same faces, blended vertex by vertex.

The inputs are normally uniform icosahedral remeshes (``remesh_uniform``) of two shapes at one
level, made from spheres aligned by ``sphere_align``: they share the icosphere's faces and
vertex ``i`` of one corresponds to vertex ``i`` of the other. The output has those faces and
the positions ``(1 - t) A + t B``, with B first moved and scaled to A's centroid and RMS radius
(``match_scale``); it keeps A's ``sphere`` when A has one. Same faces as a closed genus-0
input, so the output is closed genus 0 for every ``t``.
"""

from __future__ import annotations

import numpy as np

from remesh.morph import matched_scale
from toolkit.errors import PreconditionError
from toolkit.mesh import Mesh
from toolkit.params import Bool, Float
from toolkit.registry import FilterSpec, Port

__all__ = ["FILTER"]

FILTER = FilterSpec(
    id="morph_blend",
    version=1,
    category="remeshing",
    summary="Blend two meshes that share their faces: (1 - t) A + t B, vertex by vertex.",
    inputs=(Port("a", "the shape at t = 0"), Port("b", "the shape at t = 1, with A's faces")),
    outputs=(Port("mesh", "the in-between shape"),),
    params=(
        Float("t", default=0.5, min=0.0, max=1.0, doc="Blend weight: 0 gives A, 1 gives B."),
        Bool("match_scale", default=True, doc="Move and scale B to A's centroid and RMS radius before blending."),
    ),
    report=("t", "vertices", "faces"),
    references=("E. Praun, H. Hoppe: Spherical parametrization and remeshing. SIGGRAPH 2003. doi:10.1145/882262.882276",),
    carries_attributes=False,
    description=__doc__,
    example=('[[node]]\nid = "halfway"\ntype = "morph_blend"\ninputs = ["ico_a", "ico_b"]\nparams = { t = 0.5 }\n'),
)


@FILTER.apply
def _apply(a, b, p, progress):
    if a.n_vertices != b.n_vertices or not np.array_equal(a.faces, b.faces):
        differ = int((a.faces != b.faces).any(axis=1).sum()) if a.faces.shape == b.faces.shape else -1
        detail = f"{differ} faces differ" if differ >= 0 else f"{a.n_faces} and {b.n_faces} faces"
        raise PreconditionError(
            f"morph_blend: the inputs must share their faces ({detail}); remesh both with "
            "remesh_uniform at one level from aligned spheres"
        )
    vb = matched_scale(b.vertices, a.vertices) if p.match_scale else b.vertices
    V = (1.0 - p.t) * a.vertices + p.t * vb
    attrs = {"sphere": a.vertex_attrs["sphere"]} if "sphere" in a.vertex_attrs else {}
    return Mesh(V, a.faces, vertex_attrs=attrs), {"t": p.t, "vertices": a.n_vertices, "faces": a.n_faces}
