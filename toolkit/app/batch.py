"""Batch runs: one graph, many input meshes, locally on a process pool or on Dask.distributed.

Read this module top to bottom:

1. :func:`expand_inputs` turns files, globs and folders into a sorted list of mesh files
   (folders give the files inside them whose extension :func:`toolkit.io.readable_extensions`
   lists; not recursive).
2. :func:`bind_graph` makes the graph for one input: the input node (the one ``read`` node,
   or ``input_node``) gets ``path`` = the input, and every ``write`` node's ``path`` (and any
   other parameter a filter declares in ``writes``: ``render``, ``geometry_image``) becomes
   ``OUTDIR/<input stem>/<basename of the path written in the graph>``. Two writers with
   the same basename are an error.
3. :func:`run_one` runs one input end to end *in the worker* (hash, skip check, graph run,
   sidecar) and returns a small JSON-able record; it never raises for a bad input.
4. :func:`run_batch` dispatches :func:`run_one` over a ``ProcessPoolExecutor`` (default) or a
   Dask cluster (``dask="local"`` for a loopback ``LocalCluster``, a scheduler address, or a
   client of :func:`dask_client` reused across batches; workers import symsphere once as they
   start, through a worker plugin, and the largest inputs go first),
   reports each finished input (:mod:`toolkit.app.progress`) and writes ``OUTDIR/batch_summary.{csv,json}``.

Resuming: after an input finishes, the worker writes ``OUTDIR/<stem>/.batch.json``
atomically (input sha256, graph text, symsphere version, outputs, measures). An input is
skipped when that sidecar matches and every output exists with a ``*.provenance.json``
recording the same bound graph and symsphere version. Outputs are written atomically by the
``write`` filter, the sidecar is removed before a rerun starts and written last, so a killed
batch never leaves an input that a resumed run would accept half done; stale temporary
files of a killed run are removed when the input is redone.

A worker that dies (segfault, OOM kill) fails only its own input: on the local pool the
inputs that were in flight when the pool broke are rerun one at a time in their own
process, and the one that kills its process again is marked failed; on Dask the scheduler
retries the task once (``allowed-failures = 1`` on a local cluster) and then reports
``KilledWorker``.
"""

from __future__ import annotations

import contextlib
import csv
import glob
import hashlib
import io
import json
import os
import re
import signal
import sys
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from toolkit.errors import GraphError, SymsphereError
from toolkit.graph import Graph
from toolkit.io.jsonfile import write_json
from toolkit.io.locks import LOCK_SUFFIX, OutputLock

__all__ = [
    "BatchSummary",
    "BatchTask",
    "expand_inputs",
    "bind_graph",
    "input_node_id",
    "run_one",
    "run_batch",
    "is_up_to_date",
    "SIDECAR",
    "SUMMARY_NAME",
    "dask_client",
    "preload",
]

SIDECAR = ".batch.json"
# Per-input time limit by default: generous, so only a hung input meets it.
DEFAULT_TIMEOUT = 3600.0
SUMMARY_NAME = "batch_summary"
BATCH_SCHEMA = 1
# Temporary files left by a killed writer: atomic_path's ".<base>.<rand>.tmp<ext>" (every
# writer here goes through it: outputs, provenance, the sidecar), and the names earlier
# versions used for provenance ("<out>.provenance.json.tmp<pid>") and the sidecar
# (".batch.json.tmp..."), still cleaned out of folders such a version left.
_TEMP = re.compile(r"^\..*\.tmp[^/]*$|\.provenance\.json\.tmp\d+$|^\.batch\.json\.tmp")
# Report entries that are bookkeeping, not measures.
_NOT_MEASURES = {"seconds", "params", "written_params", "resolved_params", "type", "input_fingerprints", "path"}

Progress = Callable[[dict[str, Any], int, int], None]


# ----------------------------------------------------------------------------- inputs
def expand_inputs(items: str | os.PathLike | Iterable[str | os.PathLike]) -> list[str]:
    """Absolute paths of the mesh files named by ``items`` (files, globs, folders), sorted, unique.

    A folder gives the files directly inside it whose extension is readable; a glob gives
    what it matches (folders among the matches expand the same way). An item that names
    nothing raises :class:`SymsphereError`.
    """
    from toolkit.io import readable_extensions

    if isinstance(items, (str, os.PathLike)):
        items = [items]
    exts = readable_extensions()
    out: list[str] = []

    def from_folder(folder: str) -> list[str]:
        names = sorted(os.listdir(folder))
        return [os.path.join(folder, n) for n in names
                if os.path.splitext(n)[1].lower() in exts and os.path.isfile(os.path.join(folder, n))]

    for item in items:
        item = os.fspath(item)
        if os.path.isdir(item):
            found = from_folder(item)
            if not found:
                raise SymsphereError(f"{item}: folder holds no mesh files ({', '.join(exts)})")
        elif os.path.isfile(item):
            found = [item]
        elif glob.has_magic(item):
            found = []
            for match in sorted(glob.glob(item)):
                found += from_folder(match) if os.path.isdir(match) else [match]
            if not found:
                raise SymsphereError(f"{item}: the pattern matches no files")
        else:
            raise SymsphereError(f"{item}: no such file or folder")
        out += [os.path.abspath(p) for p in found]
    unique = list(dict.fromkeys(out))
    if not unique:
        raise SymsphereError("batch: no input meshes given")
    return unique


def _names(inputs: Sequence[str]) -> list[str]:
    """Output folder name per input: the stem, or ``<stem>_<ext>`` where stems collide."""
    stems = [os.path.splitext(os.path.basename(p))[0] for p in inputs]
    names = []
    for path, stem in zip(inputs, stems):
        if stems.count(stem) > 1:
            stem = f"{stem}_{os.path.splitext(path)[1].lstrip('.').lower()}"
        names.append(stem)
    seen: dict[str, str] = {}
    reserved = {f"{SUMMARY_NAME}.csv", f"{SUMMARY_NAME}.json"}
    for path, name in zip(inputs, names):
        if name in reserved or name.endswith(LOCK_SUFFIX):
            raise SymsphereError(f"batch: input {path} would write to folder '{name}', which is the batch summary's "
                                 "name; rename it")
        if name in seen:
            raise SymsphereError(f"batch: inputs {seen[name]} and {path} would both write to folder '{name}'; "
                                 "rename one")
        seen[name] = path
    return names


# ----------------------------------------------------------------------------- graph
def input_node_id(graph, input_node: str | None = None) -> str:
    """The node that receives each input: ``input_node``, or the graph's only ``read`` node."""
    where = f"{os.path.basename(graph.path)}: " if graph.path else ""
    if input_node is not None:
        if input_node not in graph.nodes:
            from toolkit.errors import did_you_mean

            raise GraphError(f"{where}--input-node names unknown node '{input_node}'"
                             f"{did_you_mean(input_node, graph.nodes)}")
        from toolkit import registry

        spec = registry.get(graph.nodes[input_node].type)
        if "path" not in spec.param_names or spec.inputs:
            raise GraphError(f"{where}--input-node '{input_node}' ({spec.id}) is not a reader with a 'path' parameter")
        return input_node
    reads = [n.id for n in graph.nodes.values() if n.type == "read"]
    if len(reads) != 1:
        found = f"{len(reads)} ({', '.join(reads)})" if reads else "none"
        raise GraphError(f"{where}batch needs exactly one node of type 'read' to bind inputs to, found {found}; "
                         "name one with --input-node ID")
    return reads[0]


def _written_params(graph) -> list[tuple[str, str, str]]:
    """``(node id, param, basename)`` of every file the graph writes (params a filter declares in ``writes``).

    Unset / empty optional paths (e.g. ``geometry_image`` without ``path``) write nothing.
    """
    from toolkit import registry

    where = f"{os.path.basename(graph.path)}: " if graph.path else ""
    found: list[tuple[str, str, str]] = []
    seen: dict[str, str] = {}
    for node in graph.nodes.values():
        spec = registry.get(node.type)
        for pname in spec.writes:
            value = node.params.get(pname, next((p.default for p in spec.params if p.name == pname), None))
            if not value:
                continue
            base = os.path.basename(os.fspath(value))
            if base in seen:
                raise GraphError(f"{where}nodes '{seen[base]}' and '{node.id}' both write '{base}'; "
                                 "batch names outputs by basename, so give them different file names")
            seen[base] = node.id
            found.append((node.id, pname, base))
    return found


def bind_graph(graph, input_path: str, folder: str, input_node: str | None = None):
    """A copy of ``graph`` reading ``input_path`` and writing into ``folder``; returns ``(graph, outputs)``.

    Every file-writing parameter (``write``'s ``path``, and those of other filters that
    declare ``writes``) becomes ``folder/<basename of the path written in the graph>``;
    ``outputs`` maps ``node`` (or ``node.param`` for a second written parameter) to it.
    """
    bound = Graph(graph.path)
    for node in graph.nodes.values():
        bound.add(node.id, node.type, list(node.inputs), **dict(node.params))
    bound.set(input_node_id(graph, input_node), "path", os.path.abspath(input_path))
    outputs: dict[str, str] = {}
    for nid, pname, base in _written_params(graph):
        key = nid if nid not in outputs else f"{nid}.{pname}"
        outputs[key] = os.path.abspath(os.path.join(folder, base))
        bound.set(nid, pname, outputs[key])
    return bound, outputs


# ----------------------------------------------------------------------------- one input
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


def sha256_file(path: str, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def _read_json(path: str) -> Any:
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def is_up_to_date(folder: str, *, input_sha256: str, graph_text: str, bound_text: str,
                  outputs: dict[str, str]) -> dict[str, Any] | None:
    """The sidecar record of a finished input when everything still matches, else ``None``.

    Matches means: the sidecar says done, with the same input sha256, graph text, symsphere
    version and outputs; and every output exists beside a provenance file recording the
    same bound graph and symsphere version.
    """
    from toolkit import __version__

    side = _read_json(os.path.join(folder, SIDECAR))
    if not isinstance(side, dict):
        return None
    if (side.get("schema") != BATCH_SCHEMA or side.get("status") != "done" or side.get("input_sha256") != input_sha256
            or side.get("graph") != graph_text or side.get("symsphere") != __version__
            or side.get("outputs") != outputs):
        return None
    for path in outputs.values():
        prov = _read_json(f"{path}.provenance.json")
        if not os.path.isfile(path) or not isinstance(prov, dict):
            return None
        if prov.get("graph") != bound_text or prov.get("symsphere") != __version__ or prov.get("output") != path:
            return None
    return side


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


def _clean_temps(folder: str) -> None:
    for name in os.listdir(folder):
        if _TEMP.search(name):
            try:
                os.unlink(os.path.join(folder, name))
            except OSError:
                pass


def run_one(task: BatchTask) -> dict[str, Any]:
    """Run the graph on one input; return its record (never raises for a bad input or graph run).

    Record keys: ``index``, ``input``, ``name``, ``status`` (done / failed / skipped),
    ``message`` (one line), ``seconds``, ``outputs`` ({write node: path}), ``measures``,
    ``input_sha256``, ``pid``, ``host``.
    """
    import socket

    t0 = time.perf_counter()
    record: dict[str, Any] = {"index": task.index, "input": task.input, "name": task.name, "status": "failed",
                              "message": "", "seconds": 0.0, "outputs": {}, "measures": {}, "input_sha256": "",
                              "pid": os.getpid(), "host": socket.gethostname()}
    try:
        from toolkit import __version__

        graph = Graph.loads(task.graph_text, task.graph_path)
        bound, outputs = bind_graph(graph, task.input, task.folder, task.input_node)
        digest = sha256_file(task.input)
        record["input_sha256"] = digest
        bound_text = bound.to_toml()
        side = is_up_to_date(task.folder, input_sha256=digest, graph_text=task.graph_text,
                             bound_text=bound_text, outputs=outputs)
        if side is not None and task.batch_id and side.get("batch_id") == task.batch_id:
            # This very batch finished it already (a retried task whose first result was lost with its worker).
            record.update(status="done", seconds=side.get("seconds", 0.0), outputs=outputs,
                          measures=side.get("measures", {}))
            return record
        if side is not None and not task.force:
            record.update(status="skipped", message="up to date", seconds=time.perf_counter() - t0, outputs=outputs,
                          measures=side.get("measures", {}))
            return record
        sidecar = os.path.join(task.folder, SIDECAR)
        if os.path.isdir(task.folder):
            if os.path.exists(sidecar):
                os.unlink(sidecar)  # from here until the new sidecar lands, the input counts as not done
            _clean_temps(task.folder)
        result = bound.run(force=True)  # the driver checked up front that what exists is symsphere's or --force
        record["measures"] = measures(result.reports)
        record.update(status="done", outputs=outputs, seconds=time.perf_counter() - t0)
        write_json(sidecar, {
            "schema": BATCH_SCHEMA, "status": "done", "input": task.input, "input_sha256": digest,
            "graph": task.graph_text, "graph_file": task.graph_path, "symsphere": __version__,
            "outputs": outputs, "measures": record["measures"], "seconds": record["seconds"], "batch_id": task.batch_id,
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        })
    except Exception as exc:  # one input's failure is its record, never the batch's
        record.update(status="failed", message=_one_line(exc), seconds=time.perf_counter() - t0)
    return record


def _finished_meanwhile(task: BatchTask) -> dict[str, Any] | None:
    """The record of an input whose worker finished it (its sidecar from this very batch) before its result arrived."""
    side = _read_json(os.path.join(task.folder, SIDECAR))
    if not (isinstance(side, dict) and task.batch_id and side.get("batch_id") == task.batch_id
            and side.get("status") == "done"):
        return None
    record = _crash_record(task, "", side.get("seconds", 0.0))
    record.update(status="done", outputs=side.get("outputs", {}), measures=side.get("measures", {}),
                  input_sha256=side.get("input_sha256", ""))
    return record


def _tidy(folder: str) -> None:
    """After a failed input: remove what a stopped worker left (temporary files, its locks) and the folder if
    that leaves it empty; outputs of an earlier run stay."""
    if not os.path.isdir(folder):
        return
    _clean_temps(folder)
    OutputLock.remove_stale(folder)
    with contextlib.suppress(OSError):
        os.rmdir(folder)


def written_by_symsphere(path: str) -> bool:
    """True for an existing file a symsphere batch or graph wrote at ``path``: a batch sidecar or summary, a
    provenance record naming its output, or an output beside such a record."""
    from toolkit.graph import PROVENANCE_SUFFIX, provenance_path

    name = os.path.basename(path)
    if name == SIDECAR or name == f"{SUMMARY_NAME}.json":
        data = _read_json(path)
        return isinstance(data, dict) and data.get("schema") == BATCH_SCHEMA and "symsphere" in data
    if name == f"{SUMMARY_NAME}.csv":
        try:
            with open(path, encoding="utf-8", newline="") as fh:
                return fh.readline().startswith("input,name,status,message,seconds")
        except (OSError, ValueError):
            return False
    if path.endswith(PROVENANCE_SUFFIX):
        data = _read_json(path)
        return isinstance(data, dict) and data.get("output") == path[: -len(PROVENANCE_SUFFIX)]
    data = _read_json(provenance_path(path))
    return isinstance(data, dict) and data.get("output") == path


def check_tasks(graph, tasks: Sequence[BatchTask], outdir: str, force: bool) -> None:
    """Everything the batch will write, checked before any input runs (one line, nothing written).

    No output (nor its provenance, nor a sidecar or the summary) may be an input or the graph
    file; an existing one must be a regular file that a symsphere batch wrote, unless ``force``;
    every input's folder must be a folder (or absent); names must fit the file system.
    """
    from toolkit.graph import provenance_path
    from toolkit.io.paths import check_outputs

    inputs = [t.input for t in tasks] + ([graph.path] if graph.path else [])
    outputs: dict[str, str] = {"summary": os.path.join(outdir, f"{SUMMARY_NAME}.json"),
                               "summary CSV": os.path.join(outdir, f"{SUMMARY_NAME}.csv")}
    for t in tasks:
        if os.path.lexists(t.folder) and not os.path.isdir(t.folder):
            raise SymsphereError(f"batch: {t.folder} (the folder of input {t.input}) exists and is not a folder")
        _, written = bind_graph(graph, t.input, t.folder, t.input_node)
        outputs[f"{t.name}: sidecar"] = os.path.join(t.folder, SIDECAR)
        for key, path in written.items():
            outputs[f"{t.name}: {key} ="] = path
            outputs[f"{t.name}: {key}'s provenance"] = provenance_path(path)
    check_outputs(outputs, inputs, force=force, owned=written_by_symsphere, claim=False)


# ----------------------------------------------------------------------------- summary
@dataclass
class BatchSummary:
    """The records of a batch (input order) and where the summary was written."""

    records: list[dict[str, Any]]
    outdir: str
    seconds: float = 0.0
    backend: str = "local"
    workers: int = 1
    paths: dict[str, str] = field(default_factory=dict)

    @property
    def counts(self) -> dict[str, int]:
        c = {"done": 0, "failed": 0, "skipped": 0}
        for r in self.records:
            c[r["status"]] = c.get(r["status"], 0) + 1
        return c

    @property
    def ok(self) -> bool:
        return self.counts["failed"] == 0

    def by_name(self) -> dict[str, dict[str, Any]]:
        return {r["name"]: r for r in self.records}

    def as_dict(self) -> dict[str, Any]:
        from toolkit import __version__

        return {"schema": BATCH_SCHEMA, "symsphere": __version__, "outdir": self.outdir, "backend": self.backend,
                "workers": self.workers, "seconds": self.seconds, "counts": self.counts, "inputs": self.records}

    def write(self) -> dict[str, str]:
        """Write ``batch_summary.json`` and ``batch_summary.csv`` into the output folder (atomically)."""
        from toolkit.io.atomic import atomic_path

        json_path = os.path.join(self.outdir, f"{SUMMARY_NAME}.json")
        csv_path = os.path.join(self.outdir, f"{SUMMARY_NAME}.csv")
        write_json(json_path, self.as_dict())
        keys = sorted({k for r in self.records for k in r["measures"]})
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["input", "name", "status", "message", "seconds", *keys, "outputs"])
        for r in self.records:
            w.writerow([r["input"], r["name"], r["status"], r["message"], f"{r['seconds']:.3f}",
                        *[r["measures"].get(k, "") for k in keys], ";".join(r["outputs"].values())])
        with atomic_path(csv_path, force=True) as tmp:
            with open(tmp, "w", encoding="utf-8", newline="") as fh:
                fh.write(buf.getvalue())
        self.paths = {"json": json_path, "csv": csv_path}
        return self.paths


# ----------------------------------------------------------------------------- executors
def _crash_record(task: BatchTask, message: str, seconds: float = 0.0) -> dict[str, Any]:
    return {"index": task.index, "input": task.input, "name": task.name, "status": "failed", "message": message,
            "seconds": seconds, "outputs": {}, "measures": {}, "input_sha256": "", "pid": None, "host": None}


def _exit_text(code: int | None) -> str:
    if code is None:
        return "unknown exit"
    if code < 0:
        try:
            return f"signal {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit code {code}"


_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _threads_per_worker(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)


def _limit_threads(n: int) -> None:
    """Worker initializer: at most ``n`` BLAS/OpenMP threads, so N workers do not oversubscribe the cores."""
    for var in _THREAD_VARS:
        os.environ[var] = str(n)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(limits=n)


def _isolated_main(fn, task, conn, threads) -> None:
    _limit_threads(threads)
    conn.send(fn(task))
    conn.close()


def _run_isolated(fn, task: BatchTask, ctx, threads: int) -> dict[str, Any]:
    """Run ``fn(task)`` in its own process; a dying process becomes a failed record."""
    from multiprocessing.connection import wait

    t0 = time.perf_counter()
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_isolated_main, args=(fn, task, child, threads), daemon=True)
    proc.start()
    child.close()
    record = None
    try:
        wait([parent, proc.sentinel])
        if parent.poll():
            record = parent.recv()
    except (EOFError, OSError):
        record = None
    except BaseException:  # the batch is stopping: so does this input, before it writes anything more
        proc.kill()
        raise
    finally:
        proc.join()
        parent.close()
    if record is None:
        record = _crash_record(task, f"WorkerCrashed: the worker process died ({_exit_text(proc.exitcode)})",
                               time.perf_counter() - t0)
    return record


def _mp_context():
    """``forkserver`` where available: workers fork from a clean single-threaded server, never from a
    driver that may run threads (forking those can corrupt the child's heap); else the default."""
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["numpy", "scipy.sparse", "toolkit.graph", "toolkit.io"])
        return ctx
    return multiprocessing.get_context()


def _timeout_record(task: BatchTask, timeout: float) -> dict[str, Any]:
    return _crash_record(task, f"Timeout: no result after {timeout:g} s (--timeout); the worker was stopped", timeout)


def _kill_workers(pool) -> None:
    """Kill the pool's worker processes and wait until they are gone (their locks with them)."""
    procs = list(getattr(pool, "_processes", {}).values())  # no public way to stop a task
    for proc in procs:
        proc.kill()
    for proc in procs:
        proc.join(10)


@contextlib.contextmanager
def _stopped_on_interrupt(pool):
    """SIGTERM or Ctrl-C of the driver stops the pool's workers at once: no input goes on to finish
    (and to be skipped by a rerun) after the summary called it interrupted."""
    try:
        yield
    except BaseException:
        _kill_workers(pool)
        pool.shutdown(wait=False, cancel_futures=True)
        raise


def _run_pool(tasks: list[BatchTask], workers: int, fn, emit: Callable[[dict[str, Any]], None],
              timeout: float | None = None) -> None:
    """Run on a ProcessPoolExecutor with at most ``workers`` inputs in flight.

    An input still running ``timeout`` seconds after it started fails; its pool is stopped
    (a running task cannot be cancelled otherwise) and the other inputs in flight run again.
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    ctx = _mp_context()
    threads = _threads_per_worker(workers)
    pending = deque(tasks)
    while pending:
        suspects: list[BatchTask] = []
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_limit_threads,
                                 initargs=(threads,)) as pool, _stopped_on_interrupt(pool):
            inflight: dict[Any, BatchTask] = {}
            started: dict[Any, float] = {}
            while (pending or inflight) and not suspects:
                while pending and len(inflight) < workers:
                    task = pending.popleft()
                    fut = pool.submit(fn, task)
                    inflight[fut], started[fut] = task, time.monotonic()
                left = None if timeout is None else max(0.0, min(started.values()) + timeout - time.monotonic())
                done, _ = wait(inflight, timeout=left, return_when=FIRST_COMPLETED)
                if not done and timeout is not None:
                    now = time.monotonic()
                    late = [f for f in inflight if now - started[f] >= timeout]
                    for fut in late:
                        emit(_timeout_record(inflight.pop(fut), timeout))
                    pending.extendleft(sorted(inflight.values(), key=lambda t: -t.index))
                    inflight.clear()
                    _kill_workers(pool)
                    pool.shutdown(wait=False, cancel_futures=True)
                    break
                for fut in done:
                    task = inflight.pop(fut)
                    try:
                        emit(fut.result())
                    except BrokenProcessPool:
                        suspects.append(task)
                    except Exception as exc:  # e.g. the task could not be pickled
                        emit(_crash_record(task, _one_line(exc)))
            if suspects:  # the pool broke: everything still in flight is a suspect
                suspects += list(inflight.values())
                for fut in inflight:
                    fut.cancel()
        # Rerun the suspects one by one in their own process: the one that dies again is the culprit.
        for task in sorted(suspects, key=lambda t: t.index):
            emit(_run_isolated(fn, task, ctx, threads))


def preload(filter_ids: Sequence[str] = ()) -> None:
    """Import what :func:`run_one` needs (the graph engine, the readers, these filters) ahead of the first task."""
    import numpy  # noqa: F401
    import scipy.sparse  # noqa: F401

    import toolkit.io  # noqa: F401
    from toolkit import registry

    for fid in filter_ids:
        registry.get(fid)


def _dask_config(workers: int) -> dict[str, Any]:
    # Local cluster: one task per worker at a time (no tasks queued on a worker that may die with
    # them) and a task whose worker died twice is failed. A remote scheduler keeps its own settings.
    # Workers are not daemonic: the MeshLab reader runs in a child process of the worker.
    # Dask's statistical profiler (a thread sampling every stack for the dashboard) is off:
    # it competes with the one task a worker runs and nobody reads it here.
    return {"distributed.scheduler.allowed-failures": 1, "distributed.scheduler.worker-saturation": 1.0,
            "distributed.worker.daemon": False, "distributed.worker.profile.enabled": False,
            "distributed.nanny.pre-spawn-environ": {v: _threads_per_worker(workers) for v in _THREAD_VARS}}


#: Seconds to reach a remote scheduler before ``--dask ADDRESS`` fails.
CONNECT_TIMEOUT = 5.0


@contextlib.contextmanager
def dask_client(address: str, workers: int):
    """A ``distributed.Client`` for ``address``, closed (with its cluster) on exit.

    ``"local"`` starts a loopback LocalCluster of ``workers`` processes, with the settings of
    :func:`_dask_config` held for the cluster's whole life (a worker the nanny restarts after a
    crash reads them again); any other address reaches that scheduler, which keeps its own.
    Pass the client to :func:`run_batch` (``dask=client``) to reuse one cluster across several
    batches. An unreachable scheduler is a one-line :class:`SymsphereError` after
    :data:`CONNECT_TIMEOUT` seconds.
    """
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as exc:
        from toolkit.errors import MissingDependencyError

        raise MissingDependencyError(f"--dask needs dask.distributed ({exc.name} is missing); "
                                     "pip install 'symsphere[dask]'") from None
    import logging

    with dask.config.set(_dask_config(workers)):
        if address == "local":
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None, silence_logs=logging.CRITICAL) as cluster:
                with Client(cluster) as client:
                    yield client
            return
        try:
            client = Client(address, timeout=f"{CONNECT_TIMEOUT:g}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise SymsphereError(f"--dask {address}: cannot reach the scheduler ({_one_line(exc)})") from None
        with client:
            yield client


# glibc mallopt parameters, and the fixed values _malloc_like_a_process sets.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD_BYTES = 32 << 20  # glibc's own ceiling for its dynamic threshold on 64-bit
_TRIM_THRESHOLD_BYTES = 2 * _MMAP_THRESHOLD_BYTES


def _malloc_like_a_process() -> None:
    """Undo Dask's ``MALLOC_TRIM_THRESHOLD_`` on a worker (glibc only; elsewhere nothing).

    Dask's nannies start workers with that variable to hand freed memory back to the OS, and
    setting it switches off glibc's dynamic mmap threshold: every NumPy temporary above 128 KiB
    is then mmap'ed, zero-filled by page faults and unmapped again, which makes the sparse
    solves of a parameterization far slower than in a pool worker (README, Measured: Batch).
    A fixed large mmap threshold and trim threshold give back the plain process's behaviour.
    """
    if "MALLOC_TRIM_THRESHOLD_" not in os.environ or not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_BYTES)
        libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD_BYTES)
    except (OSError, AttributeError):  # not glibc (musl): its malloc ignores the variable anyway
        pass


def _worker_setup(filter_ids: tuple[str, ...], threads: int) -> None:
    """What every Dask worker runs once as it starts: malloc and thread settings, then :func:`preload`."""
    _malloc_like_a_process()
    _limit_threads(threads)
    preload(filter_ids)


def _register_preload(client, filter_ids: Sequence[str], workers: int) -> None:
    import functools

    from toolkit.app.dask_worker import SymspherePreload

    plugin = SymspherePreload(functools.partial(_worker_setup, tuple(filter_ids), _threads_per_worker(workers)))
    if hasattr(client, "register_plugin"):
        client.register_plugin(plugin)
    else:  # distributed < 2023.9
        client.register_worker_plugin(plugin)


def _run_dask(tasks: list[BatchTask], client, fn, emit: Callable[[dict[str, Any]], None],
              timeout: float | None = None, filter_ids: Sequence[str] = (), workers: int = 1) -> int:
    """Run on the Dask ``client``; return its number of workers.

    Workers get the :class:`~toolkit.app.dask_worker.SymspherePreload` plugin first, and the
    largest input files are submitted with the highest priority, so a big mesh does not start
    last and leave the other workers idle at the end. With ``timeout``, when no result arrives
    for that long the inputs still without one fail (Dask cannot stop a running task).
    """
    from distributed import wait

    _register_preload(client, filter_ids, workers)
    n_workers = len(client.scheduler_info().get("workers", {})) or workers

    def size(task: BatchTask) -> int:
        try:
            return os.path.getsize(task.input)
        except OSError:
            return 0

    order = sorted(tasks, key=lambda t: (-size(t), t.index))
    futures = {client.submit(fn, task, key=f"symsphere-batch-{task.batch_id[:8]}-{task.index}-{task.name}",
                             pure=False, priority=len(order) - rank): task
               for rank, task in enumerate(order)}
    remaining = set(futures)
    while remaining:
        try:
            done, remaining = wait(list(remaining), timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        if not done:  # no result for `timeout` seconds: the rest fail
            for fut in sorted(remaining, key=lambda f: futures[f].index):
                emit(_timeout_record(futures[fut], timeout))
                fut.cancel()
            break
        for fut in sorted(done, key=lambda f: futures[f].index):
            task = futures[fut]
            try:  # waits again if the result was lost with its worker and is being recomputed
                record = fut.result()
            except Exception as exc:
                if type(exc).__name__ == "KilledWorker":
                    message = f"WorkerCrashed: the worker process died ({str(exc).split('. ')[0]})"
                else:
                    message = _one_line(exc)
                record = _crash_record(task, message)
            emit(record)
            fut.release()
    return n_workers


def run_batch(graph, inputs, outdir, *, workers: int | None = None, dask: Any = None, force: bool = False,
              input_node: str | None = None, progress: bool | Progress = False, timeout: float | None = DEFAULT_TIMEOUT,
              _task_fn: Callable[[BatchTask], dict[str, Any]] | None = None) -> BatchSummary:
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


def _run(graph, files, outdir, n_workers, client, force, input_node, progress, timeout, task_fn, t0
         ) -> BatchSummary:
    """:func:`run_batch` once its inputs are known and its Dask client (if any) connected."""
    from toolkit.io.atomic import make_folders, remove_folders

    text = graph.to_toml()
    gpath = os.path.abspath(graph.path) if graph.path else None
    batch_id = uuid.uuid4().hex
    tasks = [BatchTask(i, path, name, os.path.join(outdir, name), text, gpath, input_node, force, batch_id)
             for i, (path, name) in enumerate(zip(files, _names(files)))]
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
                records[t.index] = (_finished_meanwhile(t)
                                    or _crash_record(t, "Interrupted: the batch stopped before this input finished"))
            if records[t.index]["status"] == "failed":
                _tidy(t.folder)
        summary = BatchSummary([records[t.index] for t in tasks], outdir, time.perf_counter() - t0,
                               "dask" if client is not None else "local", n_workers)
        summary.write()
    return summary
