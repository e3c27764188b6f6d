"""What both remesh filters do with a remesh: carry attributes, optional UV atlas, validation."""

from __future__ import annotations

from typing import Any

from remesh.icosahedral import remesh_validation, transfer_vertex_attrs, wedge_uv_atlas
from toolkit.mesh import Mesh


def remesh_output(mesh: Mesh, r: dict[str, Any], face_attrs: dict[str, Any], report: dict[str, Any],
                  uv_atlas: bool) -> tuple[Mesh, dict[str, Any]]:
    """The output mesh of a remesh ``r`` (``vertices``, ``faces``, ``sphere``, ``source_face``,
    ``source_bary``) of ``mesh``, and ``report`` completed with ``uv_atlas`` and ``validation``.

    Every per-vertex attribute of ``mesh`` is interpolated onto the remesh; with ``uv_atlas``
    the xatlas wedge UVs become the face attribute ``wedge_uv``.
    """
    attrs = {"sphere": r["sphere"]}
    attrs.update(transfer_vertex_attrs(mesh.vertex_attrs, mesh.faces, r["source_face"], r["source_bary"]))
    face_attrs = dict(face_attrs)
    if uv_atlas:
        wedge, info = wedge_uv_atlas(r["vertices"], r["faces"])
        face_attrs["wedge_uv"] = wedge
        report["uv_atlas"] = info
    report["validation"] = remesh_validation(r["vertices"], r["faces"])
    out = Mesh(r["vertices"], r["faces"], vertex_attrs=attrs, face_attrs=face_attrs,
               meta={k: v for k, v in mesh.meta.items() if k in ("source", "name", "path")})
    return out, report
