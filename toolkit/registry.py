"""The registry: finds filter declarations by id.

Filters are found through the entry-point group ``symsphere.filters`` (built-in ones
and third-party plugins alike, declared in ``pyproject.toml``); ``meshlab.<name>`` ids are
created on demand from pymeshlab's filter list (:mod:`toolkit.meshlab_nodes`). The registry
imports no filter module until its id is asked for.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from importlib import metadata
from typing import Any

from toolkit import meshlab_nodes
from toolkit.errors import GraphError, did_you_mean
from toolkit.filterspec import CATEGORIES, FilterSpec, Port

__all__ = ["Port", "FilterSpec", "CATEGORIES", "get", "ids", "all_specs", "register", "ENTRY_POINT_GROUP"]

ENTRY_POINT_GROUP = "symsphere.filters"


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


def ids(include_meshlab: bool = False) -> list[str]:
    """All known filter ids (MeshLab ones only when asked: there are ~280).

    Built-in filters are declared as entry points in ``pyproject.toml`` like any plugin.
    """
    out = sorted(set(_discover()) | {k for k in _specs if not k.startswith("meshlab.")})
    if include_meshlab:
        out += [f"meshlab.{n}" for n in meshlab_nodes.filter_names()]
    return out


def get(filter_id: str, where: str = "") -> FilterSpec:
    """The spec of ``filter_id``; ``GraphError`` with a did-you-mean if unknown."""
    if filter_id in _aliases:
        new = _aliases[filter_id]
        warnings.warn(f"filter '{filter_id}' was renamed '{new}'", DeprecationWarning, stacklevel=2)
        filter_id = new
    if filter_id in _specs:
        return _specs[filter_id]
    if filter_id.startswith("meshlab."):
        spec = meshlab_nodes.spec_for(filter_id[len("meshlab.") :], where)
        _specs[filter_id] = spec
        return spec
    eps = _discover()
    if filter_id in eps:
        try:
            spec = eps[filter_id].load()
        except Exception as exc:  # a broken plugin must not take the others down
            raise GraphError(
                f"filter '{filter_id}' cannot be loaded from {eps[filter_id].value}: {type(exc).__name__}: {exc}"
            ) from None
        if not isinstance(spec, FilterSpec):
            raise GraphError(f"entry point '{filter_id}' does not load a FilterSpec")
        return register(spec, filter_id)
    prefix = f"{where}: " if where else ""
    raise GraphError(f"{prefix}unknown type '{filter_id}'{did_you_mean(filter_id, ids())}")


def all_specs() -> list[FilterSpec]:
    return [get(i) for i in ids()]


def iter_specs(names: Iterable[str]) -> list[FilterSpec]:
    return [get(n) for n in names]
