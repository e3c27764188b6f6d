"""The local executor: a process pool with crash isolation (a dying worker fails only its own input) and timeouts."""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from toolkit.app.batch.task import BatchTask, _crash_record, _one_line, _timeout_record

__all__: list[str] = []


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
        record = _crash_record(
            task, f"WorkerCrashed: the worker process died ({_exit_text(proc.exitcode)})", time.perf_counter() - t0
        )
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


def _run_pool(
    tasks: list[BatchTask], workers: int, fn, emit: Callable[[dict[str, Any]], None], timeout: float | None = None
) -> None:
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
        with (
            ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_limit_threads, initargs=(threads,)) as pool,
            _stopped_on_interrupt(pool),
        ):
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
