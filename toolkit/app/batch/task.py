"""One input of a batch, run in the worker: its task, its record and :func:`run_one` (hash, skip check, graph run, sidecar)."""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from toolkit.app.batch.inputs import bind_graph
from toolkit.app.batch.resume import SIDECAR, _clean_temps, is_up_to_date, sha256_file
from toolkit.app.batch.summary import BATCH_SCHEMA
from toolkit.graph import Graph
from toolkit.io.jsonfile import write_json

__all__ = ["BatchTask", "measures", "run_one", "preload"]


# Report entries that are bookkeeping, not measures.
_NOT_MEASURES = {"seconds", "run_seconds", "params", "written_params", "resolved_params", "type", "input_fingerprints", "path"}


@dataclass(frozen=True)
class BatchTask:
    """Everything a worker needs for one input (small and picklable; the mesh is read by the worker)."""

    index: int
    input: str
    name: str
    folder: str
    graph_text: str
    graph_path: str | None
    input_node: str | None = None
    force: bool = False
    batch_id: str = ""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _scalar(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    return _NOT_SCALAR


_NOT_SCALAR = object()


def measures(reports: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Scalar report entries as ``node.key`` (one level of dicts flattened: ``node.key.sub``)."""
    out: dict[str, Any] = {}
    for nid, report in reports.items():
        for key, value in report.items():
            if key in _NOT_MEASURES:
                continue
            if isinstance(value, dict):
                for sub, v in value.items():
                    v = _scalar(v)
                    if v is not _NOT_SCALAR and v is not None:
                        out[f"{nid}.{key}.{sub}"] = v
                continue
            if isinstance(value, (list, tuple)):
                if all(_scalar(v) is not _NOT_SCALAR for v in value) and len(value) <= 4:
                    out[f"{nid}.{key}"] = "; ".join(str(_scalar(v)) for v in value) if value else ""
                continue
            v = _scalar(value)
            if v is not _NOT_SCALAR:
                out[f"{nid}.{key}"] = v
    return out


def run_one(task: BatchTask) -> dict[str, Any]:
    """Run the graph on one input; return its record (never raises for a bad input or graph run).

    Record keys: ``index``, ``input``, ``name``, ``status`` (done / failed / skipped),
    ``message`` (one line), ``seconds``, ``outputs`` ({write node: path}), ``measures``,
    ``input_sha256``, ``pid``, ``host``.
    """
    import socket

    t0 = time.perf_counter()
    record: dict[str, Any] = {
        "index": task.index,
        "input": task.input,
        "name": task.name,
        "status": "failed",
        "message": "",
        "seconds": 0.0,
        "outputs": {},
        "measures": {},
        "input_sha256": "",
        "pid": os.getpid(),
        "host": socket.gethostname(),
    }
    try:
        from toolkit import __version__

        graph = Graph.loads(task.graph_text, task.graph_path)
        bound, outputs = bind_graph(graph, task.input, task.folder, task.input_node)
        digest = sha256_file(task.input)
        record["input_sha256"] = digest
        bound_text = bound.to_toml()
        side = is_up_to_date(task.folder, input_sha256=digest, graph_text=task.graph_text, bound_text=bound_text, outputs=outputs)
        if side is not None and task.batch_id and side.get("batch_id") == task.batch_id:
            # This very batch finished it already (a retried task whose first result was lost with its worker).
            record.update(status="done", seconds=side.get("seconds", 0.0), outputs=outputs, measures=side.get("measures", {}))
            return record
        if side is not None and not task.force:
            record.update(
                status="skipped",
                message="up to date",
                seconds=time.perf_counter() - t0,
                outputs=outputs,
                measures=side.get("measures", {}),
            )
            return record
        sidecar = os.path.join(task.folder, SIDECAR)
        if os.path.isdir(task.folder):
            if os.path.exists(sidecar):
                os.unlink(sidecar)  # from here until the new sidecar lands, the input counts as not done
            _clean_temps(task.folder)
        result = bound.run(force=True)  # the driver checked up front that what exists is symsphere's or --force
        record["measures"] = measures(result.reports)
        record.update(status="done", outputs=outputs, seconds=time.perf_counter() - t0)
        write_json(
            sidecar,
            {
                "schema": BATCH_SCHEMA,
                "status": "done",
                "input": task.input,
                "input_sha256": digest,
                "graph": task.graph_text,
                "graph_file": task.graph_path,
                "symsphere": __version__,
                "outputs": outputs,
                "measures": record["measures"],
                "seconds": record["seconds"],
                "batch_id": task.batch_id,
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            },
        )
    except Exception as exc:  # one input's failure is its record, never the batch's
        record.update(status="failed", message=_one_line(exc), seconds=time.perf_counter() - t0)
    return record


def _crash_record(task: BatchTask, message: str, seconds: float = 0.0) -> dict[str, Any]:
    return {
        "index": task.index,
        "input": task.input,
        "name": task.name,
        "status": "failed",
        "message": message,
        "seconds": seconds,
        "outputs": {},
        "measures": {},
        "input_sha256": "",
        "pid": None,
        "host": None,
    }


def _timeout_record(task: BatchTask, timeout: float) -> dict[str, Any]:
    return _crash_record(task, f"Timeout: no result after {timeout:g} s (--timeout); the worker was stopped", timeout)


def preload(filter_ids: Sequence[str] = ()) -> None:
    """Import what :func:`run_one` needs (the graph engine, the readers, these filters) ahead of the first task."""
    import numpy  # noqa: F401
    import scipy.sparse  # noqa: F401

    import toolkit.io  # noqa: F401
    from toolkit import registry

    for fid in filter_ids:
        registry.get(fid)
