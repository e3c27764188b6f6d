"""The Dask worker plugin of :mod:`toolkit.app.batch`: symsphere imported once, when a worker starts.

A separate module because it subclasses ``distributed``'s ``WorkerPlugin`` at import time,
and is imported only when a batch runs on Dask (distributed stays an optional dependency).
Without it the first task on every worker pays the imports (NumPy, SciPy, the graph engine,
the filters of the graph) inside its own measured time, and concurrently with the other
worker's first task.
"""

from __future__ import annotations

from collections.abc import Callable

from distributed.diagnostics.plugin import WorkerPlugin

__all__ = ["SymspherePreload"]


class SymspherePreload(WorkerPlugin):
    """Run ``setup_fn()`` on every worker, present and future (batch passes its thread limit and preload).

    The function is handed in (pickled by reference) rather than imported here, so this module
    and :mod:`toolkit.app.batch` do not import each other.
    """

    name = "symsphere-preload"

    def __init__(self, setup_fn: Callable[[], None]):
        self.setup_fn = setup_fn

    def setup(self, worker) -> None:
        self.setup_fn()
