"""Progress of long work on stderr: a bar on a terminal, plain lines in a log, nothing with ``--quiet``.

:class:`StageProgress` is the ``progress(fraction, message)`` callback a filter gets (the
parameterization's stages, the geometry image's size search); :class:`BatchProgress` is
:func:`toolkit.app.batch.run_batch`'s ``progress(record, k, n)`` (inputs done / failed, ETA).
The bar is tqdm's; plain lines are written when stderr is not a terminal (a CI log, a pipe)
and whenever tqdm is missing, one per stage or per input, so a log stays short and readable.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["progress_mode", "StageProgress", "BatchProgress", "format_eta"]


def progress_mode(stream: TextIO | None = None, quiet: bool = False) -> str:
    """``"off"`` with ``quiet``, ``"bar"`` when ``stream`` (default stderr) is a terminal and tqdm imports,
    else ``"lines"``."""
    if quiet:
        return "off"
    stream = stream or sys.stderr
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError):
        tty = False
    if not tty:
        return "lines"
    try:
        import tqdm  # noqa: F401
    except ImportError:
        return "lines"
    return "bar"


def format_eta(seconds: float) -> str:
    """``"42 s"``, ``"3 min 5 s"`` or ``"1 h 2 min"``."""
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s"
    return f"{s // 3600} h {s % 3600 // 60} min"


class StageProgress:
    """A filter's ``progress(fraction, message)`` callback, shown under ``label``.

    Lines mode writes ``label: 40% quasi_harmonic_refine`` each time the message changes
    (not for every fraction, so a log gets one line per stage) and ``label: done in 2.1 s``
    on :meth:`close`. Use as a context manager or call :meth:`close`.
    """

    def __init__(self, label: str, *, quiet: bool = False, stream: TextIO | None = None, mode: str | None = None):
        self.label, self.stream = label, stream or sys.stderr
        self.mode = mode or progress_mode(self.stream, quiet)
        self._bar: Any = None
        self._last = None
        self._t0 = time.perf_counter()

    def __call__(self, fraction: float, message: str = "") -> None:
        pct = int(round(100 * min(1.0, max(0.0, float(fraction)))))
        if self.mode == "bar":
            if self._bar is None:
                from tqdm import tqdm

                self._bar = tqdm(
                    total=100,
                    desc=self.label,
                    file=self.stream,
                    leave=False,
                    bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}]{postfix}",
                )
            self._bar.update(pct - self._bar.n)
            self._bar.set_postfix_str(message, refresh=True)
        elif self.mode == "lines" and message != self._last:
            print(f"{self.label}: {pct:3d}% {message}", file=self.stream, flush=True)
        self._last = message

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.mode == "lines" and self._last is not None:
            print(f"{self.label}: done in {time.perf_counter() - self._t0:.1f} s", file=self.stream, flush=True)
        self._last = None

    def __enter__(self) -> StageProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class BatchProgress:
    """``progress(record, k, n)`` for a batch: counts of done / skipped / failed inputs and an ETA.

    Lines mode writes ``[k/n] status name 1.2 s, ETA 40 s`` per finished input (with the
    one-line message of a failure); the ETA is the mean wall time per finished input so far
    times the inputs left.
    """

    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None, mode: str | None = None):
        self.stream = stream or sys.stderr
        self.mode = mode or progress_mode(self.stream, quiet)
        self.counts = {"done": 0, "skipped": 0, "failed": 0}
        self._bar: Any = None
        self._t0 = time.perf_counter()

    def __call__(self, record: dict[str, Any], k: int, n: int) -> None:
        import os

        status = record["status"]
        self.counts[status] = self.counts.get(status, 0) + 1
        name = os.path.basename(record["input"])
        tail = f": {record['message']}" if status == "failed" else ""
        if self.mode == "bar":
            from tqdm import tqdm

            if self._bar is None:
                self._bar = tqdm(total=n, desc="batch", unit="input", file=self.stream)
            if status == "failed":
                self._bar.write(f"failed {name}{tail}", file=self.stream)
            self._bar.set_postfix(
                done=self.counts["done"], skipped=self.counts["skipped"], failed=self.counts["failed"], refresh=False
            )
            self._bar.update(1)
            if k >= n:
                self.close()
        elif self.mode == "lines":
            left = n - k
            eta = f", ETA {format_eta((time.perf_counter() - self._t0) / k * left)}" if left else ""
            print(f"[{k}/{n}] {status} {name} {record['seconds']:.1f} s{eta}{tail}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
