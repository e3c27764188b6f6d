"""Atomic output: write to a temporary file in the target folder, then rename over the target."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator

from toolkit.errors import MeshIOError

__all__ = ["atomic_path", "check_output_path"]


def check_output_path(path: str, force: bool) -> None:
    """Refuse to replace an existing file unless ``force``."""
    if os.path.exists(path) and not force:
        raise MeshIOError(f"{path}: output exists; pass --force (force=True) to replace it")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        os.makedirs(folder, exist_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str, force: bool = False) -> Iterator[str]:
    """Yield a temporary path beside ``path`` (same extension); rename it to ``path`` on success.

    On any error the temporary file is removed and ``path`` is left as it was.
    """
    check_output_path(path, force)
    folder = os.path.dirname(os.path.abspath(path))
    base, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".tmp{ext}", dir=folder)
    os.close(fd)
    try:
        yield tmp
        if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
            raise MeshIOError(f"{path}: the writer produced no data")
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
