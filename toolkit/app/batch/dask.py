"""The Dask executor: a client for a local cluster or a scheduler, worker preload and glibc malloc settings."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from toolkit.app.batch.pool import _THREAD_VARS, _limit_threads, _threads_per_worker
from toolkit.app.batch.task import BatchTask, _crash_record, _one_line, _timeout_record, preload
from toolkit.errors import SymsphereError

__all__ = ["dask_client", "CONNECT_TIMEOUT"]


def _dask_config(workers: int) -> dict[str, Any]:
    # Local cluster: one task per worker at a time (no tasks queued on a worker that may die with
    # them) and a task whose worker died twice is failed. A remote scheduler keeps its own settings.
    # Workers are not daemonic: the MeshLab reader runs in a child process of the worker.
    # Dask's statistical profiler (a thread sampling every stack for the dashboard) is off:
    # it competes with the one task a worker runs and nobody reads it here.
    return {
        "distributed.scheduler.allowed-failures": 1,
        "distributed.scheduler.worker-saturation": 1.0,
        "distributed.worker.daemon": False,
        "distributed.worker.profile.enabled": False,
        "distributed.nanny.pre-spawn-environ": {v: _threads_per_worker(workers) for v in _THREAD_VARS},
    }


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

        raise MissingDependencyError(
            f"--dask needs dask.distributed ({exc.name} is missing); pip install 'symsphere[dask]'"
        ) from None
    import logging

    with dask.config.set(_dask_config(workers)):
        if address == "local":
            with LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.CRITICAL,
            ) as cluster:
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
    solves of a parameterization far slower than in a pool worker (the batch benchmarks in ``docs/benchmarks.md``).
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


def _run_dask(
    tasks: list[BatchTask],
    client,
    fn,
    emit: Callable[[dict[str, Any]], None],
    timeout: float | None = None,
    filter_ids: Sequence[str] = (),
    workers: int = 1,
) -> int:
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
    futures = {
        client.submit(
            fn, task, key=f"symsphere-batch-{task.batch_id[:8]}-{task.index}-{task.name}", pure=False, priority=len(order) - rank
        ): task
        for rank, task in enumerate(order)
    }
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
