"""Filter declarations: :class:`FilterSpec` and :class:`Port`.

A filter module declares ``FILTER = FilterSpec(...)`` and decorates its wrapper with
``@FILTER.apply``. The wrapper is called as ``fn(*input_meshes, p, progress)`` where
``p`` is a :class:`toolkit.params.Resolved` and ``progress(fraction, message)`` reports
progress; it returns the output mesh (or a ``{port: mesh}`` dict for several output
ports), optionally followed by a report dict: ``return out, {"n_welded": 3}``.
The declaration drives the graph's validation, the CLI's options and the generated docs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from toolkit.errors import GraphError, ParamError, did_you_mean
from toolkit.execute import run_filter
from toolkit.params import Param, Resolved

__all__ = ["Port", "FilterSpec", "CATEGORIES"]

CATEGORIES = (
    "io",
    "validation",
    "repair",
    "symmetry",
    "parameterization",
    "remeshing",
    "geometry_image",
    "render",
    "meshlab",
    "other",
)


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
        return run_filter(self, list(inputs), params, progress=progress)
