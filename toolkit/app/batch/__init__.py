"""Batch runs: one graph, many input meshes, locally on a process pool or on Dask.distributed.

The package re-exports its public names here (``from toolkit.app.batch import run_batch``);
one module per job, read in this order: :mod:`~toolkit.app.batch.inputs` (inputs, binding),
:mod:`~toolkit.app.batch.task` (one input in the worker), :mod:`~toolkit.app.batch.resume`
(sidecar, skip check, output checks), :mod:`~toolkit.app.batch.pool` (the local process pool),
:mod:`~toolkit.app.batch.dask` (Dask.distributed), :mod:`~toolkit.app.batch.summary` (the
summary files) and :mod:`~toolkit.app.batch.run` (:func:`run_batch`, the orchestration).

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

from toolkit.app.batch.dask import CONNECT_TIMEOUT, dask_client
from toolkit.app.batch.inputs import bind_graph, expand_inputs, input_node_id
from toolkit.app.batch.resume import SIDECAR, check_tasks, is_up_to_date, sha256_file, written_by_symsphere
from toolkit.app.batch.run import DEFAULT_TIMEOUT, Progress, run_batch
from toolkit.app.batch.summary import BATCH_SCHEMA, SUMMARY_NAME, BatchSummary
from toolkit.app.batch.task import BatchTask, measures, preload, run_one

__all__ = [
    "BatchSummary",
    "BatchTask",
    "expand_inputs",
    "bind_graph",
    "input_node_id",
    "run_one",
    "run_batch",
    "is_up_to_date",
    "measures",
    "sha256_file",
    "written_by_symsphere",
    "check_tasks",
    "SIDECAR",
    "SUMMARY_NAME",
    "BATCH_SCHEMA",
    "DEFAULT_TIMEOUT",
    "CONNECT_TIMEOUT",
    "Progress",
    "dask_client",
    "preload",
]
