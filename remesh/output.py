"""What a remesh gives back: the output mesh with carried attributes, an optional UV atlas, validation.

Both remesh filters (``remesh_uniform``, ``remesh_adaptive``) end in :func:`remesh_output`:
the input's ``normal`` and ``color`` vertex attributes (where present) are interpolated at the
located remesh vertices (:func:`transfer_vertex_attrs`; no other input attribute is carried),
xatlas may add a per-corner UV atlas (:func:`wedge_uv_atlas`) and the result is checked
(:func:`remesh_validation`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from remesh.locate import transfer
from toolkit.errors import MissingDependencyError, raise_interrupt
from toolkit.mesh import Mesh
from toolkit.triangles import unit
from toolkit.validate import open3d_topology, problems, topology

__all__ = ["remesh_output", "transfer_vertex_attrs", "remesh_validation", "wedge_uv_atlas"]


def remesh_output(
    mesh: Mesh, r: dict[str, Any], face_attrs: dict[str, Any], report: dict[str, Any], uv_atlas: bool
) -> tuple[Mesh, dict[str, Any]]:
    """The output mesh of a remesh of ``mesh``, and the filter's report completed.

    The vertex attributes ``normal`` (renormalised) and ``color`` (clipped to [0, 1]) of ``mesh``,
    where present, are interpolated onto the remesh; no other vertex attribute is carried. With
    ``uv_atlas`` the xatlas wedge UVs become the face attribute ``wedge_uv``.

    Parameters
    ----------
    mesh : Mesh
        The remeshed input (its ``faces`` are what ``source_face`` indexes).
    r : dict
        The remesh: ``vertices`` (k, 3) float64, ``faces`` (m, 3) int64, ``sphere`` (k, 3)
        float64, ``source_face`` (k,) int64 and ``source_bary`` (k, 3) float64 (where each
        remesh vertex lies in ``mesh``).
    face_attrs : dict
        Face attributes of the output, (m, ...) arrays.
    report : dict
        Completed in place with ``uv_atlas`` (if requested) and ``validation``.
    uv_atlas : bool

    Returns
    -------
    mesh : Mesh
        Vertex attribute ``sphere`` plus the carried ones; ``source``, ``name`` and ``path``
        metadata of the input.
    report : dict
    """
    attrs = {"sphere": r["sphere"]}
    attrs.update(transfer_vertex_attrs(mesh.vertex_attrs, mesh.faces, r["source_face"], r["source_bary"]))
    face_attrs = dict(face_attrs)
    if uv_atlas:
        wedge, info = wedge_uv_atlas(r["vertices"], r["faces"])
        face_attrs["wedge_uv"] = wedge
        report["uv_atlas"] = info
    report["validation"] = remesh_validation(r["vertices"], r["faces"])
    out = Mesh(
        r["vertices"],
        r["faces"],
        vertex_attrs=attrs,
        face_attrs=face_attrs,
        meta={k: v for k, v in mesh.meta.items() if k in ("source", "name", "path")},
    )
    return out, report


def transfer_vertex_attrs(
    attrs: Any, faces: Any, face_index: NDArray[np.int64], bary: NDArray[np.float64], names: tuple[str, ...] = ("normal", "color")
) -> dict[str, NDArray[np.float64]]:
    """Interpolate the named per-vertex attributes present in ``attrs`` at located points.

    ``normal`` is renormalised, ``color`` clipped to [0, 1]; absent names are skipped.
    """
    out: dict[str, NDArray[np.float64]] = {}
    for name in names:
        if name not in attrs:
            continue
        val = transfer(attrs[name], faces, face_index, bary)
        if name == "normal":
            val = unit(val)
        elif name == "color":
            val = np.clip(val, 0.0, 1.0)
        out[name] = val
    return out


def remesh_validation(vertices: Any, faces: Any) -> dict[str, Any]:
    """Structural checks of a remesh: :func:`toolkit.validate.topology` plus Open3D's.

    Returns
    -------
    dict
        ``closed``, ``manifold``, ``oriented``, ``outward``, ``genus``, ``euler_characteristic``,
        ``closed_genus0`` (no problem reported), ``problems`` (list of str), ``open3d``
        (:func:`toolkit.validate.open3d_topology`), ``ok`` (everything passes and Open3D
        agrees: edge- and vertex-manifold, orientable, Euler characteristic 2).
    """
    m = Mesh(vertices, faces)
    t = topology(m)
    found = problems(t, allow_unreferenced=False)
    o = open3d_topology(m)
    o3d_ok = o["edge_manifold"] and o["vertex_manifold"] and o["orientable"] and o["euler_characteristic"] == 2
    return {
        "closed": t.closed,
        "manifold": t.manifold,
        "oriented": t.oriented,
        "outward": t.outward,
        "genus": t.genus,
        "euler_characteristic": t.euler_characteristic,
        "closed_genus0": not found,
        "problems": found,
        "open3d": o,
        "ok": (not found) and o3d_ok,
    }


def wedge_uv_atlas(vertices: Any, faces: Any) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """A UV atlas of a mesh with xatlas, as per-face-corner ("wedge") coordinates.

    xatlas splits vertices along chart seams (``vmapping, indices, uvs =
    xatlas.parametrize(v, f)``); the face order is kept, so the atlas is returned per
    face corner without touching the mesh's vertices.

    Returns
    -------
    wedge_uv : (n_faces, 3, 2) float64
        UV of corner k of face f in ``[0, 1]²``.
    info : dict
        ``atlas_vertices`` (after seam splitting), ``charts`` (connected UV pieces).
    """
    try:
        import xatlas
    except ImportError as exc:  # pragma: no cover - xatlas is a dependency
        raise_interrupt(exc)
        raise MissingDependencyError(f"xatlas is not usable ({exc}); pip install xatlas") from None
    v = np.ascontiguousarray(vertices, np.float32)
    f = np.ascontiguousarray(faces, np.uint32)
    vmapping, indices, uvs = xatlas.parametrize(v, f)
    indices = np.asarray(indices, np.int64)
    if indices.shape != f.shape or not np.array_equal(np.asarray(vmapping)[indices], f):
        raise RuntimeError("xatlas reordered the faces; cannot express the atlas per face corner")
    wedge = np.asarray(uvs, np.float64)[indices]
    nv = len(uvs)
    e = np.concatenate([indices[:, [0, 1]], indices[:, [1, 2]]])
    charts, _ = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(nv, nv)), directed=False)
    return wedge, {"atlas_vertices": int(nv), "charts": int(charts)}
