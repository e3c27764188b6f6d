"""Running a batch: :func:`run_batch` checks the graph and every output, then dispatches the inputs and writes the summary."""

from __future__ import annotations

import contextlib
import os
import time
import uuid
from collections.abc import Callable
from typing import Any

from toolkit.app.batch.dask import _run_dask, dask_client
from toolkit.app.batch.inputs import _names, _written_params, expand_inputs, input_node_id
from toolkit.app.batch.pool import _run_pool
from toolkit.app.batch.resume import SIDECAR, _read_json, _tidy, check_tasks
from toolkit.app.batch.summary import SUMMARY_NAME, BatchSummary
from toolkit.app.batch.task import BatchTask, _crash_record, run_one
from toolkit.errors import SymsphereError
from toolkit.graph import Graph
from toolkit.io.locks import OutputLock

__all__ = ["run_batch", "DEFAULT_TIMEOUT", "Progress"]


# Per-input time limit by default: generous, so only a hung input meets it.
DEFAULT_TIMEOUT = 3600.0


Progress = Callable[[dict[str, Any], int, int], None]


def run_batch(
    graph,
    inputs,
    outdir,
    *,
    workers: int | None = None,
    dask: Any = None,
    force: bool = False,
    input_node: str | None = None,
    progress: bool | Progress = False,
    timeout: float | None = DEFAULT_TIMEOUT,
    _task_fn: Callable[[BatchTask], dict[str, Any]] | None = None,
) -> BatchSummary:
    """Run ``graph`` once per input mesh; return the :class:`BatchSummary` (also written to ``outdir``).

    Parameters
    ----------
    graph : Graph or path
        The graph; its one ``read`` node (or ``input_node``) gets each input's path, every
        ``write`` node writes ``outdir/<input stem>/<basename of its path>``.
    inputs : path, glob, folder, or a list of them
        See :func:`expand_inputs`.
    outdir : path
        Output folder (created); holds one folder per input and ``batch_summary.{csv,json}``.
    workers : int, optional
        Parallel workers (default: CPU cores, at most the number of inputs).
    dask : str or distributed.Client, optional
        ``"local"`` for a loopback ``distributed.LocalCluster`` of ``workers`` processes, a
        scheduler address (``tcp://host:8786``), or a client of :func:`dask_client` to reuse
        (left open); ``None`` runs on a local process pool. The scheduler is reached before
        anything is written, so an unreachable one leaves ``outdir`` untouched.
    force : bool
        Redo inputs whose outputs are up to date.
    progress : bool or callable
        ``True`` shows a :class:`toolkit.app.progress.BatchProgress` on stderr (a bar on a
        terminal, else a ``[k/n] status name seconds, ETA`` line per finished input); a
        callable gets ``(record, k, n)``.
    timeout : float or None
        Seconds an input may run before it fails with a timeout (None: no limit).

    The summary is written whatever happens: an interrupted batch records the inputs it did
    not finish as failed, then re-raises.
    """
    t0 = time.perf_counter()
    if timeout is not None and not timeout > 0:
        raise SymsphereError(f"--timeout {timeout}: must be > 0 seconds")
    if not isinstance(graph, Graph):
        graph = Graph.load(os.fspath(graph))
    graph.validate()  # fail fast on a bad graph, before any worker starts
    input_node_id(graph, input_node)
    _written_params(graph)
    files = expand_inputs(inputs)
    outdir = os.path.abspath(os.fspath(outdir))
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise SymsphereError(f"{outdir}: output folder is a file")
    if workers is not None and workers < 1:
        raise SymsphereError(f"--workers {workers}: must be at least 1")
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(files)))
    with contextlib.ExitStack() as stack:
        client = None
        if dask is not None and not isinstance(dask, str):
            client = dask
        elif dask:
            client = stack.enter_context(dask_client(dask, n_workers))
        return _run(graph, files, outdir, n_workers, client, force, input_node, progress, timeout, _task_fn, t0)


def _run(graph, files, outdir, n_workers, client, force, input_node, progress, timeout, task_fn, t0) -> BatchSummary:
    """:func:`run_batch` once its inputs are known and its Dask client (if any) connected."""
    from toolkit.io.atomic import make_folders, remove_folders

    text = graph.to_toml()
    gpath = os.path.abspath(graph.path) if graph.path else None
    batch_id = uuid.uuid4().hex
    tasks = [
        BatchTask(i, path, name, os.path.join(outdir, name), text, gpath, input_node, force, batch_id)
        for i, (path, name) in enumerate(zip(files, _names(files)))
    ]
    try:
        created = make_folders(outdir)
    except OSError as exc:
        raise SymsphereError(f"{outdir}: cannot make the output folder: {exc.strerror or exc}") from None
    lock = OutputLock(os.path.join(outdir, SUMMARY_NAME), "batch -o")
    try:
        lock.acquire(wait=False)  # one batch at a time per output folder
        try:
            check_tasks(graph, tasks, outdir, force)
        except BaseException:
            lock.release()
            raise
    except BaseException:
        remove_folders(created)
        raise
    try:
        return _run_locked(graph, tasks, outdir, n_workers, client, progress, timeout, task_fn, t0)
    finally:
        lock.release()


def _finished_meanwhile(task: BatchTask) -> dict[str, Any] | None:
    """The record of an input whose worker finished it (its sidecar from this very batch) before its result arrived."""
    side = _read_json(os.path.join(task.folder, SIDECAR))
    if not (isinstance(side, dict) and task.batch_id and side.get("batch_id") == task.batch_id and side.get("status") == "done"):
        return None
    record = _crash_record(task, "", side.get("seconds", 0.0))
    record.update(
        status="done",
        outputs=side.get("outputs", {}),
        measures=side.get("measures", {}),
        input_sha256=side.get("input_sha256", ""),
    )
    return record


def _run_locked(graph, tasks, outdir, n_workers, client, progress, timeout, task_fn, t0) -> BatchSummary:
    fn = task_fn or run_one
    if progress is True:
        from toolkit.app.progress import BatchProgress

        progress = BatchProgress()
    report = progress if callable(progress) else None
    records: dict[int, dict[str, Any]] = {}

    def emit(record: dict[str, Any]) -> None:
        records[record["index"]] = record
        if report is not None:
            report(record, len(records), len(tasks))

    try:
        if client is not None:
            filter_ids = sorted({node.type for node in graph.nodes.values()})
            n_workers = _run_dask(tasks, client, fn, emit, timeout, filter_ids, n_workers)
        else:
            _run_pool(tasks, n_workers, fn, emit, timeout)
    finally:
        for t in tasks:
            if t.index not in records:
                records[t.index] = _finished_meanwhile(t) or _crash_record(
                    t, "Interrupted: the batch stopped before this input finished"
                )
            if records[t.index]["status"] == "failed":
                _tidy(t.folder)
        summary = BatchSummary(
            [records[t.index] for t in tasks],
            outdir,
            time.perf_counter() - t0,
            "dask" if client is not None else "local",
            n_workers,
        )
        summary.write()
    return summary
