"""Capturing what native libraries print straight to the process's stdout / stderr."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator

__all__ = ["captured_fds"]


@contextlib.contextmanager
def captured_fds(fds: tuple[int, ...] = (1,)) -> Iterator[list[str]]:
    """Redirect file descriptors ``fds`` to a temporary file; the yielded list receives the text.

    Native code (MeshLab's parameter printout, Filament's start-up banner) writes to the
    descriptors directly, past ``sys.stdout``; this captures it at the descriptor level.
    """
    out: list[str] = []
    with tempfile.TemporaryFile(mode="w+") as tmp:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(fd) for fd in fds]
        for fd in fds:
            os.dup2(tmp.fileno(), fd)
        try:
            yield out
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            for fd, keep in zip(fds, saved):
                os.dup2(keep, fd)
                os.close(keep)
            tmp.seek(0)
            out.append(tmp.read())
