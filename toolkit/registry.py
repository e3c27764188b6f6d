"""Filter declarations (:class:`FilterSpec`) and the registry that finds them.

A filter module declares ``FILTER = FilterSpec(...)`` and decorates its wrapper with
``@FILTER.apply``. The wrapper is called as ``fn(*input_meshes, p, progress)`` where
``p`` is a :class:`toolkit.params.Resolved` and ``progress(fraction, message)`` reports
progress; it returns the output mesh (or a ``{port: mesh}`` dict for several output
ports), optionally followed by a report dict: ``return out, {"n_welded": 3}``.

Filters are found through the entry-point group ``symsphere.filters`` (built-in ones
and third-party plugins alike); ``meshlab.<name>`` ids are created on demand from
pymeshlab's filter list (:mod:`toolkit.meshlab`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

from toolkit.errors import GraphError, ParamError, did_you_mean
from toolkit.params import Param, Resolved

__all__ = ["Port", "FilterSpec", "get", "ids", "all_specs", "register", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "symsphere.filters"

CATEGORIES = ("io", "validation", "repair", "symmetry", "parameterization", "remeshing",
              "geometry_image", "render", "meshlab", "other")


@dataclass(frozen=True)
class Port:
    """A named input or output of a filter."""

    name: str
    doc: str = ""


@dataclass
class FilterSpec:
    """Everything a filter declares about itself; drives the graph, the CLI and the docs.

    ``requires`` names attributes (vertex, face or metadata) the input must carry,
    ``produces`` those the filter adds. ``carries_attributes=False`` means the output is
    a new mesh that keeps none of the input's attributes (remeshers).
    ``preconditions`` names mesh checks run before apply (``"closed_genus0"``).
    ``writes`` names the ``Path`` params whose files the filter writes (the graph writes
    provenance beside them); ``sink=True`` marks a node whose output is a side effect.
    """

    id: str
    version: int
    category: str
    summary: str
    inputs: tuple[Port, ...] = (Port("mesh"),)
    outputs: tuple[Port, ...] = (Port("mesh"),)
    params: tuple[Param, ...] = ()
    requires: tuple[str, ...] = ()
    produces: tuple[str, ...] = ()
    report: tuple[str, ...] = ()
    references: tuple[str, ...] = ()
    preconditions: tuple[str, ...] = ()
    carries_attributes: bool = True
    description: str = ""
    example: str = ""
    aliases: tuple[str, ...] = ()
    sink: bool = False
    writes: tuple[str, ...] = ()
    fn: Callable[..., Any] | None = field(default=None, repr=False)

    def apply(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        """Decorator: register ``fn`` as this filter's wrapper."""
        self.fn = fn
        return fn

    # ------------------------------------------------------------------ params
    @property
    def param_names(self) -> list[str]:
        return [p.name for p in self.params]

    def param(self, name: str, where: str = "") -> Param:
        for p in self.params:
            if p.name == name:
                return p
        hint = did_you_mean(name, self.param_names)
        known = ", ".join(self.param_names) or "none"
        prefix = f"{where}: " if where else ""
        raise GraphError(f"{prefix}unknown parameter '{name}'{hint or '.'} Known: {known}")

    def check_params(self, written: dict[str, Any], where: str = "") -> dict[str, Any]:
        """Validate params as written; return canonical written values (defaults filled)."""
        out: dict[str, Any] = {}
        for name, value in written.items():
            out[name] = self.param(name, where).check(value, where)
        for p in self.params:
            if p.name not in out:
                out[p.name] = p.default
        return out

    def resolve_params(self, checked: dict[str, Any], context: dict[str, Any]) -> Resolved:
        values = {p.name: p.resolve(checked[p.name], context) for p in self.params}
        written = {p.name: p.to_written(checked[p.name]) for p in self.params}
        return Resolved(values, written)

    def validate_declaration(self) -> None:
        """Reject a spec with a missing doc, a bad category or an invalid default."""
        if not self.id or not self.summary:
            raise GraphError(f"filter '{self.id}': id and summary are required")
        if self.category not in CATEGORIES:
            raise GraphError(f"filter '{self.id}': unknown category '{self.category}' (known: {', '.join(CATEGORIES)})")
        seen = set()
        for p in self.params:
            if p.name in seen:
                raise GraphError(f"filter '{self.id}': parameter '{p.name}' declared twice")
            seen.add(p.name)
            if not p.doc:
                raise GraphError(f"filter '{self.id}': parameter '{p.name}' has no doc")
            try:
                p.check(p.default, f"filter '{self.id}' default")
            except ParamError as exc:
                raise GraphError(f"filter '{self.id}': invalid default: {exc}") from None
        if self.fn is None:
            raise GraphError(f"filter '{self.id}': no @FILTER.apply function")

    def run(self, *inputs: Any, progress: Callable[[float, str], None] | None = None, **params: Any):
        """Run the filter directly from Python: ``spec.run(mesh, tolerance="0.5%")``.

        Returns ``(outputs, report)`` where outputs is a mesh or ``{port: mesh}``.
        """
        from toolkit.graph import run_filter

        return run_filter(self, list(inputs), params, progress=progress)


# ---------------------------------------------------------------------- registry
_specs: dict[str, FilterSpec] = {}
_entry_points: dict[str, Any] | None = None
_aliases: dict[str, str] = {}

def _discover() -> dict[str, Any]:
    global _entry_points
    if _entry_points is None:
        eps: dict[str, Any] = {}
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            eps.setdefault(ep.name, ep)
        _entry_points = eps
    return _entry_points


def register(spec: FilterSpec, name: str | None = None) -> FilterSpec:
    """Register a spec (plugins normally use the entry point instead)."""
    key = name or spec.id
    if key != spec.id:
        raise GraphError(f"entry point '{key}' loads filter '{spec.id}': the names must be equal")
    existing = _specs.get(spec.id)
    if existing is not None and existing is not spec:
        raise GraphError(f"filter id '{spec.id}' is registered twice")
    spec.validate_declaration()
    _specs[spec.id] = spec
    for alias in spec.aliases:
        _aliases[alias] = spec.id
    return spec


def builtin_ids() -> list[str]:
    """Ids of the built-in filters: the modules of the ``filters`` package (not imported)."""
    import pkgutil

    import filters

    return sorted(info.name for info in pkgutil.iter_modules(filters.__path__) if not info.name.startswith("_"))


def ids(include_meshlab: bool = False) -> list[str]:
    """All known filter ids (MeshLab ones only when asked: there are ~280).

    Built-in filters are declared as entry points in ``pyproject.toml`` like any plugin;
    the ``filters`` package is also scanned so a source checkout works uninstalled.
    """
    out = sorted(set(_discover()) | set(builtin_ids()) | {k for k in _specs if not k.startswith("meshlab.")})
    if include_meshlab:
        from toolkit import meshlab

        out += [f"meshlab.{n}" for n in meshlab.filter_names()]
    return out


def get(filter_id: str, where: str = "") -> FilterSpec:
    """The spec of ``filter_id``; ``GraphError`` with a did-you-mean if unknown."""
    if filter_id in _aliases:
        import warnings

        new = _aliases[filter_id]
        warnings.warn(f"filter '{filter_id}' was renamed '{new}'", DeprecationWarning, stacklevel=2)
        filter_id = new
    if filter_id in _specs:
        return _specs[filter_id]
    if filter_id.startswith("meshlab."):
        from toolkit import meshlab

        spec = meshlab.spec_for(filter_id[len("meshlab."):], where)
        _specs[filter_id] = spec
        return spec
    eps = _discover()
    if filter_id in eps:
        spec = eps[filter_id].load()
        if not isinstance(spec, FilterSpec):
            raise GraphError(f"entry point '{filter_id}' does not load a FilterSpec")
        return register(spec, filter_id)
    if filter_id in builtin_ids():
        spec = getattr(importlib.import_module(f"filters.{filter_id}"), "FILTER", None)
        if isinstance(spec, FilterSpec):
            return register(spec, filter_id)
    prefix = f"{where}: " if where else ""
    raise GraphError(f"{prefix}unknown type '{filter_id}'{did_you_mean(filter_id, ids())}")


def all_specs() -> list[FilterSpec]:
    return [get(i) for i in ids()]


def iter_specs(names: Iterable[str]) -> list[FilterSpec]:
    return [get(n) for n in names]
