"""Running one filter: parameter checks, preconditions, the cache, and the report every run carries.

:func:`run_filter` is what a graph node, ``FilterSpec.run`` and the CLI commands all call, so a
filter behaves the same from every entry point.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from toolkit.cache import cache_key, cacheable, check_result
from toolkit.errors import FilterRuntimeError, PreconditionError, SymsphereError
from toolkit.mesh import Mesh
from toolkit.validate import require_closed_genus0

__all__ = ["run_filter", "Progress", "ENGINE_KEYS", "shown_params"]

#: The keys the engine adds to a filter's report; a filter's own keys are kept as it returned them
#: (a filter reporting one of these names is a bug of that filter).
ENGINE_KEYS = ("written_params", "resolved_params", "run_seconds", "cached")

Progress = Callable[[float, str], None]


def _no_progress(fraction: float, message: str = "") -> None:
    return None


def shown_params(report: dict[str, Any]) -> dict[str, Any]:
    """The parameters to show for a run: as written, with the filter's own ``params`` (its settings) over them."""
    own = report.get("params")
    return {**report.get("written_params", {}), **(own if isinstance(own, dict) else {})}


def run_filter(
    spec: Any,
    inputs: list[Mesh],
    params: dict[str, Any],
    *,
    where: str = "",
    base_dir: str | None = None,
    progress: Progress | None = None,
    checked: bool = False,
    cache: Any = None,
) -> tuple[Any, dict[str, Any]]:
    """Run ``spec`` on ``inputs`` with ``params`` as written; return ``(outputs, report)``.

    ``outputs`` is a :class:`Mesh` for a one-port filter, else ``{port: Mesh}``. The report is
    the filter's own (its keys untouched, ``params`` included) plus the engine's keys
    :data:`ENGINE_KEYS`: ``written_params`` (the run's parameters as written), ``resolved_params``
    (their absolute values) and ``run_seconds`` (the whole run); ``cached`` when the cache answered.
    """
    where = where or f"filter '{spec.id}'"
    if len(inputs) != len(spec.inputs):
        raise PreconditionError(f"{where}: takes {len(spec.inputs)} input(s), got {len(inputs)}")
    written = params if checked else spec.check_params(dict(params), where)
    context: dict[str, Any] = {"where": where, "base_dir": base_dir}
    if inputs:
        context["bbox_diagonal"] = inputs[0].bbox_diagonal
    p = spec.resolve_params(written, context)
    for port, mesh in zip(spec.inputs, inputs):
        missing = [name for name in spec.requires if not mesh.has(name)]
        if missing:
            raise PreconditionError(
                f"{where}: input '{port.name}' lacks attribute(s) {', '.join(missing)}; run a filter that produces them first"
            )
    key = None
    if cache is not None:
        if cacheable(spec):
            key = cache_key(spec, p.values, inputs)
            hit = cache.get(key, verify=lambda value: check_result(spec, inputs, value))
            if hit is not None:
                out, report = hit
                return out, {**report, "cached": True, "run_seconds": 0.0}
    if "closed_genus0" in spec.preconditions:
        for port, mesh in zip(spec.inputs, inputs):
            require_closed_genus0(mesh, f"{where}: input '{port.name}'")
    t0 = time.perf_counter()
    try:
        result = spec.fn(*inputs, p, progress or _no_progress)
    except SymsphereError:
        raise
    except (ValueError, RuntimeError, ArithmeticError, MemoryError) as exc:
        raise FilterRuntimeError(f"{where}: {type(exc).__name__}: {exc}") from exc
    seconds = time.perf_counter() - t0
    report: dict[str, Any] = {}
    if isinstance(result, tuple):
        result, report = result
        report = dict(report or {})
    if isinstance(result, Mesh):
        if len(spec.outputs) != 1:
            raise FilterRuntimeError(f"{where}: returned one mesh but declares {len(spec.outputs)} outputs")
        outs: dict[str, Mesh] = {spec.outputs[0].name: result}
    elif isinstance(result, dict):
        outs = result
        declared = {port.name for port in spec.outputs}
        if set(outs) != declared:
            raise FilterRuntimeError(f"{where}: returned ports {sorted(outs)}, declares {sorted(declared)}")
    else:
        raise FilterRuntimeError(f"{where}: returned {type(result).__name__}, expected a Mesh")
    for mesh in outs.values():
        absent = [name for name in spec.produces if not mesh.has(name)]
        if absent:
            raise FilterRuntimeError(f"{where}: declares it produces {', '.join(absent)} but did not")
    taken = [k for k in ENGINE_KEYS if k in report]
    if taken:
        raise FilterRuntimeError(f"{where}: the filter's report uses the engine's key(s) {', '.join(taken)}")
    report["run_seconds"] = seconds
    report["written_params"] = dict(p.written)
    report["resolved_params"] = dict(p.values)
    out: Any = outs[spec.outputs[0].name] if len(spec.outputs) == 1 else outs
    if key is not None:
        cache.put(key, (out, dict(report)))  # a copy: callers add keys to the report they get
    return out, report
