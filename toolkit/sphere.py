"""Reusing a spherical parameterization written earlier (``symsphere param -o S.ply``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from toolkit.errors import MeshValidationError
from toolkit.mesh import Mesh

__all__ = ["attach_sphere"]


def attach_sphere(mesh: Mesh, other: Mesh, where: str = "--sphere") -> Mesh:
    """``mesh`` carrying the parameterization stored in ``other`` (a mesh read from a sphere PLY).

    ``other`` gives its ``sphere`` vertex attribute if it has one, else its vertex positions;
    its ``seam`` / ``half`` attributes come along. It must have the mesh's faces, unit-length
    positions and no flipped face; each violation is a one-line :class:`MeshValidationError`.
    """
    from toolkit.measures import flipped_faces

    if other.n_vertices != mesh.n_vertices or other.n_faces != mesh.n_faces:
        raise MeshValidationError(
            f"{where}: {other.n_vertices} vertices and {other.n_faces} faces, but the mesh has "
            f"{mesh.n_vertices} and {mesh.n_faces}; the sphere must come from this mesh")
    if not np.array_equal(other.faces, mesh.faces):
        n = int((other.faces != mesh.faces).any(axis=1).sum())
        raise MeshValidationError(f"{where}: {n} faces differ from the mesh's; the sphere must come from this mesh")
    sphere: Any = other.vertex_attrs["sphere"] if "sphere" in other.vertex_attrs else other.vertices
    sphere = np.asarray(sphere, np.float64)
    radius = np.linalg.norm(sphere, axis=1)
    off = ~(np.abs(radius - 1.0) <= 1e-5)
    if off.any():
        raise MeshValidationError(f"{where}: {int(off.sum())} vertices are not on the unit sphere")
    sphere = sphere / radius[:, None]
    flips = int(flipped_faces(sphere, mesh.faces).sum())
    if flips:
        raise MeshValidationError(f"{where}: {flips} flipped faces; not a bijective parameterization")
    vertex = {"sphere": sphere}
    vertex.update({k: other.vertex_attrs[k] for k in ("seam", "half") if k in other.vertex_attrs})
    face = {k: other.face_attrs[k] for k in ("half",) if k in other.face_attrs}
    return mesh.with_attrs(vertex=vertex, face=face)
