"""What several commands read: a mesh, and its spherical parameterization read from a file or computed."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

from toolkit import registry
from toolkit.execute import run_filter
from toolkit.io import read_mesh
from toolkit.mesh import Mesh
from toolkit.validate import attach_sphere, require_closed_genus0

__all__ = ["parameterize_file", "mesh_with_sphere", "sphere_mesh", "PARAMETERIZE", "SAMPLED_PURPOSE"]

PARAMETERIZE = "spherical_parameterize"
# the `purpose` of the maps that commands sample (gim, remesh, report): the one whose
# geometry images and remeshes are closest to the surface
SAMPLED_PURPOSE = "sampling"
Progress = Callable[[float, str], None]


def parameterize_file(path: str, progress: Progress | None = None, **params: Any) -> tuple[Mesh, dict[str, Any], float]:
    """Read, validate and parameterize ``path``; return ``(mesh with 'sphere', report, read seconds)``.

    ``progress(fraction, stage)`` is the filter's progress callback (e.g. a
    :class:`toolkit.app.progress.StageProgress`).
    """
    t = time.perf_counter()
    mesh = read_mesh(path)
    read_seconds = time.perf_counter() - t
    params = {k: v for k, v in params.items() if v is not None}
    out, report = run_filter(registry.get(PARAMETERIZE), [mesh], params, where=os.path.basename(path), progress=progress)
    return out, report, read_seconds


def mesh_with_sphere(
    mesh_path: str, sphere_path: str | None, progress: Progress | None = None, **params: Any
) -> tuple[Mesh, dict[str, Any] | None]:
    """The mesh of ``mesh_path`` carrying ``sphere``: from ``sphere_path`` (a ``param`` output) or computed.

    Returns ``(mesh, param_report or None)``.
    """
    if not sphere_path:
        out, report, _ = parameterize_file(mesh_path, progress, **params)
        return out, report
    mesh = read_mesh(mesh_path)
    require_closed_genus0(mesh, os.path.basename(mesh_path))
    return attach_sphere(mesh, read_mesh(sphere_path), os.path.basename(sphere_path)), None


def sphere_mesh(mesh: Mesh) -> Mesh:
    """The output of ``param``: sphere positions as vertices, the input's faces and attributes."""
    attrs = {k: mesh.vertex_attrs[k] for k in mesh.vertex_attrs if k != "sphere"}
    attrs["surface"] = mesh.vertices
    return mesh.replace(vertices=mesh.vertex_attrs["sphere"], vertex_attrs=attrs)
