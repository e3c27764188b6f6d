"""Check that a mesh is a closed, manifold, outward, genus-0 surface (what ``symsphere check`` runs)."""

from __future__ import annotations

from toolkit.errors import MeshValidationError
from toolkit.params import Bool
from toolkit.registry import FilterSpec
from toolkit.validate import mesh_problems

__all__ = ["FILTER"]

FILTER = FilterSpec(
    id="mesh_check",
    version=1,
    category="validation",
    summary="Measure topology (holes, non-manifold edges and vertices, components, orientation, genus).",
    params=(Bool("strict", default=True, doc="Fail (stop the graph) unless the mesh is closed genus 0 and outward."),),
    report=("topology", "problems"),
    description="Counts come from :func:`toolkit.validate.topology`; each defect is one line naming the count.",
    example='[[node]]\nid = "checked"\ntype = "mesh_check"\ninputs = ["scan"]',
)


@FILTER.apply
def _apply(mesh, p, progress):
    t, found = mesh_problems(mesh)
    if found and p.strict:
        raise MeshValidationError("; ".join(found))
    return mesh, {"topology": None if t is None else t.as_dict(), "problems": found}
