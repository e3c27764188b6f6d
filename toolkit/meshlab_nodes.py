"""MeshLab's own filters as graph nodes: ``meshlab.<pymeshlab filter name>``.

The spec of a MeshLab filter is built on first use from pymeshlab's own parameter list
(``pymeshlab.print_filter_parameter_list``): ``bool``/``int``/``float``/``str`` become
typed params, ``PercentageValue`` becomes a :class:`~toolkit.params.Length` (a percentage
of the bounding-box diagonal, as in MeshLab, or mesh units), anything else (colours,
matrices, mesh indices) is passed through as written. A parameter left unset keeps
MeshLab's default, computed by MeshLab on the node's input mesh. The node carries the
mesh through: the output is MeshLab's current mesh after the filter, and the dict
pymeshlab returns (for measuring filters) becomes the node's report.

MeshLab's selection flows between nodes as the boolean ``selected`` vertex and face attributes
(:data:`SELECTED`): a node whose output has a selection carries it, and the next MeshLab node
starts with it selected, so a select node followed by a ``meshing_remove_selected_*`` node
removes what MeshLab would remove in one session.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Any

import numpy as np

from toolkit.errors import FilterRuntimeError, GraphError, did_you_mean
from toolkit.filterspec import FilterSpec
from toolkit.io.meshlab import _pymeshlab, vertex_colors
from toolkit.mesh import Mesh
from toolkit.native import captured_fds
from toolkit.params import Bool, Float, Int, Length, Param

__all__ = ["filter_names", "spec_for", "parameter_list", "SELECTED"]

# The attribute (vertex and face) holding MeshLab's selection between nodes.
SELECTED = "selected"
# The scalar attribute a node's input selection is handed to MeshLab in (selected where > 0.5).
_HANDOVER = "symsphere_selected"


@dataclass(frozen=True)
class _Raw(Param):
    """A MeshLab parameter of a type symsphere does not model; passed through as written."""

    kind = "meshlab"

    def _check(self, value: Any, where: str) -> Any:
        return value


def _opt(cls: type[Param]) -> type[Param]:
    """Variant of a param type whose default ``None`` means "MeshLab's own default"."""

    @dataclass(frozen=True)
    class Optional_(cls):  # type: ignore[misc, valid-type]
        def check(self, value: Any, where: str = "") -> Any:
            return None if value is None else super().check(value, where)

        def resolve(self, written: Any, context: dict[str, Any]) -> Any:
            return None if written is None else super().resolve(written, context)

    Optional_.__name__ = cls.__name__
    Optional_.kind = cls.kind
    return Optional_


_TYPES: dict[str, type[Param]] = {
    "bool": _opt(Bool),
    "int": _opt(Int),
    "float": _opt(Float),
    "PercentageValue": _opt(Length),
}


@lru_cache(maxsize=1)
def filter_names() -> tuple[str, ...]:

    return tuple(_pymeshlab().filter_list())


@cache
def parameter_list(name: str) -> tuple[tuple[str, str, str], ...]:
    """``(param, type, default as printed)`` for a pymeshlab filter (captured from its printout)."""

    pymeshlab = _pymeshlab()
    with captured_fds((1,)) as captured:
        pymeshlab.print_filter_parameter_list(name)
    text = captured[0]
    out = []
    for line in text.splitlines():
        m = re.match(r"\t(\w+) : (\w+) = (.*)$", line)
        if m:
            out.append((m.group(1), m.group(2), m.group(3).strip()))
    return tuple(out)


def _default(kind: str, text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


# MeshLab parameters naming a file the filter writes itself (textures, snapshots, Nexus files):
# such a write would bypass the atomic writer, the input checks, provenance and batch's folders.
WRITES_FILE = frozenset({"output_file", "exportfile", "imagefilename", "textname", "texturename"})


def spec_for(name: str, where: str = "") -> FilterSpec:
    prefix = f"{where}: " if where else ""
    if name not in filter_names():
        raise GraphError(f"{prefix}unknown type 'meshlab.{name}'{did_you_mean(name, filter_names())}")
    writes = [p for p, kind, _ in parameter_list(name) if kind == "str" and p in WRITES_FILE]
    if writes or name.startswith("save_"):
        what = f"its parameter {writes[0]}" if writes else "its name"
        raise GraphError(
            f"{prefix}meshlab.{name} writes files itself ({what}), outside symsphere's checked, "
            "atomic writers; it cannot be a graph node (write meshes with a 'write' node)"
        )
    params: list[Param] = []
    for pname, kind, default in parameter_list(name):
        cls = _TYPES.get(kind)
        shown = f"MeshLab default {default}" + (
            " (computed on a unit cube; MeshLab recomputes it on the input)"
            if kind == "PercentageValue" or "." in default
            else ""
        )
        if cls is None:
            params.append(_Raw(pname, default=None, doc=f"MeshLab {kind} parameter; {shown}"))
        elif cls.kind == "length":
            params.append(cls(pname, default=None, doc=f"MeshLab percentage parameter; {shown}"))
        else:
            params.append(cls(pname, default=None, doc=f"MeshLab {kind} parameter; {shown}"))
    spec = FilterSpec(
        id=f"meshlab.{name}",
        version=1,
        category="meshlab",
        summary=f"MeshLab filter '{name}' run through pymeshlab.",
        params=tuple(params),
        carries_attributes=False,
        references=(
            "P. Cignoni et al., MeshLab: an Open-Source Mesh Processing Tool, Eurographics Italian "
            "Chapter 2008. https://www.meshlab.net",
        ),
        description="Parameters left unset keep MeshLab's own defaults, computed on the input mesh.",
    )
    spec.apply(lambda mesh, p, progress: _run(name, mesh, p))
    return spec


def _to_meshlab(value: Any, param: Param) -> Any:

    pymeshlab = _pymeshlab()
    if param.kind == "length":  # resolved to mesh units against the node's input
        return pymeshlab.PureValue(float(value))
    return value


def _select(ms: Any, mesh: Mesh) -> None:
    """Select in MeshLab's current mesh what ``mesh``'s ``selected`` attributes mark (vertices first:
    MeshLab's conditional vertex selection leaves faces alone, the face one leaves vertices)."""
    for attrs, add, kind in (
        (mesh.vertex_attrs, "add_vertex_custom_scalar_attribute", "vertex"),
        (mesh.face_attrs, "add_face_custom_scalar_attribute", "face"),
    ):
        if SELECTED not in attrs:
            continue
        chosen = np.asarray(attrs[SELECTED]).reshape(len(attrs[SELECTED]), -1)[:, 0] != 0
        if not chosen.any():
            continue
        getattr(ms.current_mesh(), add)(chosen.astype(np.float64), _HANDOVER)
        ms.apply_filter(f"compute_selection_by_condition_per_{kind}", condselect=f"{_HANDOVER} > 0.5")


def _run(name: str, mesh: Mesh, p: Any) -> tuple[Mesh, dict[str, Any]]:

    pymeshlab = _pymeshlab()
    ms = pymeshlab.MeshSet()
    kwargs: dict[str, Any] = {}
    if "color" in mesh.vertex_attrs:
        c = np.asarray(mesh.vertex_attrs["color"], np.float64)
        kwargs["v_color_matrix"] = np.hstack([c, np.ones((len(c), 1))]) if c.shape[1] == 3 else c
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=mesh.vertices, face_matrix=mesh.faces.astype(np.int32), **kwargs))
    _select(ms, mesh)
    spec = spec_for(name)
    args = {}
    for param in spec.params:
        raw = p.values[param.name]
        if raw is not None:
            args[param.name] = _to_meshlab(raw, param)
    try:
        result = ms.apply_filter(name, **args)
    except Exception as exc:
        raise FilterRuntimeError(f"meshlab.{name}: {exc}") from None
    m = ms.current_mesh()
    colors = vertex_colors(m)
    vattrs = {} if colors is None else {"color": colors}
    fattrs = {}
    if m.selected_vertex_number():
        vattrs[SELECTED] = np.asarray(m.vertex_selection_array(), bool)
    if m.selected_face_number():
        fattrs[SELECTED] = np.asarray(m.face_selection_array(), bool)
    out = Mesh(np.asarray(m.vertex_matrix()), np.asarray(m.face_matrix()), vattrs, fattrs, meta=mesh.meta)
    report = {
        k: (v.tolist() if isinstance(v, np.ndarray) else v)
        for k, v in (result or {}).items()
        if isinstance(v, (int, float, str, bool, list, np.ndarray))
    }
    return out, report
