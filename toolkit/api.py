"""A pymeshlab-like imperative API that records what it applied as a graph script.

>>> from toolkit.api import MeshSet
>>> ms = MeshSet()
>>> ms.load("examples/spot.obj")
>>> ms.apply_filter("mesh_repair")
>>> ms.save("out/spot_fixed.ply")
>>> print(ms.graph.to_toml())        # the same steps as a reusable graph file
"""

from __future__ import annotations

import os
from typing import Any

from toolkit import registry
from toolkit.graph import Graph, run_filter
from toolkit.io import read_mesh, write_mesh
from toolkit.mesh import Mesh

__all__ = ["MeshSet"]


class MeshSet:
    """Holds a current mesh; every call runs a filter on it and appends a node to :attr:`graph`."""

    def __init__(self) -> None:
        self.graph = Graph()
        self.reports: dict[str, dict[str, Any]] = {}
        self._mesh: Mesh | None = None
        self._last: str | None = None
        self._count = 0

    def _node_id(self, type_: str) -> str:
        self._count += 1
        return f"{type_.replace('.', '_')}_{self._count}"

    def load(self, path: str | os.PathLike) -> Mesh:
        path = os.path.abspath(os.fspath(path))
        self._mesh = read_mesh(path)
        nid = self._node_id("read")
        self.graph.add(nid, "read", path=path)
        self._last = nid
        return self._mesh

    def current_mesh(self) -> Mesh:
        if self._mesh is None:
            from toolkit.errors import PreconditionError

            raise PreconditionError("MeshSet has no mesh: call load() first")
        return self._mesh

    def apply_filter(self, filter_id: str, **params: Any) -> dict[str, Any]:
        """Run ``filter_id`` on the current mesh; return its report. The first output port becomes current."""
        spec = registry.get(filter_id)
        inputs = [self.current_mesh()] if spec.inputs else []
        nid = self._node_id(filter_id)
        out, report = run_filter(spec, inputs, params, where=f"node '{nid}' ({filter_id})")
        self._mesh = out if isinstance(out, Mesh) else out[spec.outputs[0].name]
        self.graph.add(nid, filter_id, [self._last] if (spec.inputs and self._last) else [], **params)
        self._last = nid
        self.reports[nid] = report
        return report

    def save(self, path: str | os.PathLike, *, force: bool = False) -> str:
        written = write_mesh(self.current_mesh(), path, force=force)
        nid = self._node_id("write")
        self.graph.add(nid, "write", [self._last] if self._last else [], path=written, force=force)
        self._last = nid
        return written
