"""symsphere in Python: one call from the meshes people already hold.

Spherical parameterization of closed genus-0 meshes, icosahedral remeshing and octahedral
geometry images, each a function that takes a path, ``(V, F)`` arrays, a
:class:`toolkit.mesh.Mesh`, a ``trimesh.Trimesh``, an Open3D ``TriangleMesh`` (legacy or
tensor) or a pymeshlab ``Mesh`` / ``MeshSet``, and gives its result back in that kind (as
``(V, F)`` arrays where the kind cannot hold it). Vertex ``i`` of the input is vertex ``i`` of
every per-vertex output. Each function does the job of one ``symsphere`` command with the same
checks; bad input raises the command's one-line message as a :mod:`toolkit.errors` exception.

Nothing heavy is imported until a function is first used, so ``import symsphere`` is quick.

Examples
--------
>>> import symsphere, trimesh
>>> m = trimesh.load("examples/spot.obj", process=False, maintain_order=True)
>>> s = symsphere.parameterize(m)
>>> r = s.remesh(level=4)
>>> type(r).__name__, r.faces.shape, s.measures["flips"]
('Trimesh', (5120, 3), 0)
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_WHERE = {
    "symsphere._pipeline": (
        "SphereMap",
        "GeometryImage",
        "parameterize",
        "check",
        "repair",
        "remesh",
        "geometry_image",
        "mesh_from_image",
        "render",
    ),
    "symsphere._tools": ("compare", "report", "view", "run", "batch", "filters", "filter_help", "docs"),
    "symsphere._correspond": ("align",),
    "symsphere._convert": ("as_mesh", "to_kind", "KINDS"),
    "toolkit.errors": (
        "SymsphereError",
        "ParamError",
        "MeshValidationError",
        "MeshIOError",
        "PreconditionError",
        "GraphError",
        "FilterRuntimeError",
        "MissingDependencyError",
    ),
}
_LAZY = {name: module for module, names in _WHERE.items() for name in names}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'symsphere' has no attribute '{name}'")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
