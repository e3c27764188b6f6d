"""The Dask worker plugin of :mod:`toolkit.app.batch`: symsphere imported once, when a worker starts.

A separate module because it subclasses ``distributed``'s ``WorkerPlugin`` at import time,
and is imported only when a batch runs on Dask (distributed stays an optional dependency).
Without it the first task on every worker pays the imports (NumPy, SciPy, the graph engine,
the filters of the graph) inside its own measured time, and concurrently with the other
worker's first task.
"""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

__all__ = ["SymspherePreload"]


class SymspherePreload(WorkerPlugin):
    """Limit BLAS threads and import symsphere and the graph's filters on every (also later) worker."""

    name = "symsphere-preload"

    def __init__(self, filter_ids: tuple[str, ...], threads: int):
        self.filter_ids = tuple(filter_ids)
        self.threads = int(threads)

    def setup(self, worker) -> None:
        from toolkit.app.batch import _limit_threads, preload

        _limit_threads(self.threads)
        preload(self.filter_ids)
