"""Atomic output: write to a temporary file in the target folder, then rename over the target."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator

from toolkit.errors import MeshIOError

__all__ = ["atomic_path", "atomic_folder", "check_output_path", "make_folders", "remove_folders"]


def check_output_path(path: str, force: bool) -> None:
    """Refuse to replace an existing file unless ``force`` (folders are made only when writing)."""
    if os.path.exists(path) and not force:
        raise MeshIOError(f"{path}: output exists; pass --force (force=True) to replace it")


def make_folders(folder: str) -> list[str]:
    """Create ``folder`` and its missing parents; return the folders created, deepest first."""
    created: list[str] = []
    f = os.path.abspath(folder)
    while not os.path.exists(f):
        created.append(f)
        f = os.path.dirname(f)
    os.makedirs(folder, exist_ok=True)
    return created


def remove_folders(created: list[str]) -> None:
    """Remove folders :func:`make_folders` created, deepest first, as long as they are empty."""
    for folder in created:
        try:
            os.rmdir(folder)
        except OSError:
            return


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
    try:
        created = make_folders(folder)
    except OSError as exc:
        raise MeshIOError(f"{path}: cannot make the folder {folder}: {exc.strerror or exc}") from None
    done = False
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=f".tmp{ext}", dir=folder)
        os.close(fd)
        try:
            yield tmp
            if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
                raise MeshIOError(f"{path}: the writer produced no data")
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode
            os.replace(tmp, path)
            done = True
        except OSError as exc:  # a full disk, a lost mount: the target is left as it was
            raise MeshIOError(f"{path}: cannot write: {exc.strerror or exc}; nothing written") from None
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    finally:
        if not done:
            remove_folders(created)


@contextlib.contextmanager
def atomic_folder(folder: str, force: bool = False) -> Iterator[str]:
    """Yield a temporary folder beside ``folder``; on success it replaces ``folder`` whole.

    All or nothing: on any error the temporary folder, and any parent folder made for it, is
    removed and ``folder`` is left as it was. An existing ``folder`` is replaced only with ``force``.
    """
    target = os.path.abspath(folder)
    if os.path.exists(target) and not force:
        raise MeshIOError(f"{target}: output exists; pass --force to replace it")
    parent = os.path.dirname(target)
    created = make_folders(parent)
    tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(target)}.tmp.", dir=parent)
    done = False
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700; give the folder the usual mode
        if os.path.exists(target):
            old = tempfile.mkdtemp(prefix=f".{os.path.basename(target)}.old.", dir=parent)
            os.rmdir(old)
            os.replace(target, old)
            os.replace(tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
        done = True
    finally:
        if os.path.exists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
        if not done:
            remove_folders(created)
