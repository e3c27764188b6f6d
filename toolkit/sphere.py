"""Reusing a spherical parameterization written earlier (``symsphere param -o S.ply``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from toolkit.errors import MeshValidationError, PreconditionError
from toolkit.mesh import Mesh
from toolkit.triangles import flipped_faces

__all__ = ["attach_sphere", "check_parameterization", "validated_sphere"]

UNIT_TOLERANCE = 1e-6


def validated_sphere(sphere: Any, faces: np.ndarray, where: str, error: type[Exception] = PreconditionError
                     ) -> np.ndarray:
    """``sphere`` as unit float64 vectors, after checking it is a bijective parameterization of ``faces``.

    Raises ``error`` (one line, with counts) for a wrong shape, non-finite values, points off
    the unit sphere (beyond ``UNIT_TOLERANCE``) or flipped / degenerate faces.
    """
    s = np.asarray(sphere, np.float64)
    if s.ndim != 2 or s.shape[1] != 3 or not np.isfinite(s).all():
        raise error(f"{where}: sphere positions must be finite (n_vertices, 3), got shape {s.shape}")
    radius = np.linalg.norm(s, axis=1)
    off = ~(np.abs(radius - 1.0) <= UNIT_TOLERANCE)
    if off.any():
        raise error(f"{where}: {int(off.sum())} vertices are not on the unit sphere")
    s = s / radius[:, None]
    flips = int(flipped_faces(s, faces).sum())
    if flips:
        raise error(f"{where}: {flips} of {len(faces)} faces flipped or degenerate on the sphere; "
                    "not a bijective parameterization")
    return s


def check_parameterization(mesh: Mesh, where: str) -> np.ndarray:
    """The unit ``sphere`` of ``mesh``; :class:`PreconditionError` if it is missing or not bijective."""
    if "sphere" not in mesh.vertex_attrs:
        raise PreconditionError(f"{where}: input lacks vertex attribute 'sphere'; run spherical_parameterize first")
    return validated_sphere(mesh.vertex_attrs["sphere"], mesh.faces, where)


def attach_sphere(mesh: Mesh, other: Mesh, where: str = "--sphere") -> Mesh:
    """``mesh`` carrying the parameterization stored in ``other`` (a mesh read from a sphere PLY).

    ``other`` gives its ``sphere`` vertex attribute if it has one, else its vertex positions;
    its ``seam`` / ``half`` attributes come along. It must have the mesh's faces, unit-length
    positions and no flipped face; each violation is a one-line :class:`MeshValidationError`.
    """
    if other.n_vertices != mesh.n_vertices or other.n_faces != mesh.n_faces:
        raise MeshValidationError(
            f"{where}: {other.n_vertices} vertices and {other.n_faces} faces, but the mesh has "
            f"{mesh.n_vertices} and {mesh.n_faces}; the sphere must come from this mesh")
    if not np.array_equal(other.faces, mesh.faces):
        n = int((other.faces != mesh.faces).any(axis=1).sum())
        raise MeshValidationError(f"{where}: {n} faces differ from the mesh's; the sphere must come from this mesh")
    raw = other.vertex_attrs["sphere"] if "sphere" in other.vertex_attrs else other.vertices
    sphere = validated_sphere(raw, mesh.faces, where, MeshValidationError)
    vertex = {"sphere": sphere}
    vertex.update({k: other.vertex_attrs[k] for k in ("seam", "half") if k in other.vertex_attrs})
    face = {k: other.face_attrs[k] for k in ("half",) if k in other.face_attrs}
    return mesh.with_attrs(vertex=vertex, face=face)
