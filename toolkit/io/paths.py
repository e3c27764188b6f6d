"""Output paths checked against each other and against every input, before anything runs.

An output that is an input (the same file, also through a symlink or ``..``) is refused
whatever ``force`` says; so are two outputs naming one file, an output that is a folder, a
parent that is a file and a folder that cannot be written.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping

from toolkit.errors import MeshIOError

__all__ = ["check_outputs", "same_file"]


def _real(path: str) -> str:
    return os.path.realpath(os.path.abspath(os.fspath(path)))


def same_file(a: str, b: str) -> bool:
    """True if ``a`` and ``b`` name one file (resolved paths equal, or one inode when both exist)."""
    if _real(a) == _real(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs: Mapping[str, str | None], inputs: Iterable[str | None], *, force: bool) -> None:
    """Refuse outputs that would destroy an input, collide, or cannot be written.

    Parameters
    ----------
    outputs : mapping of label -> path
        What will be written, labelled for the message (``"-o"``, ``"--report"``); None skipped.
    inputs : iterable of path
        Every file the run reads; None skipped.
    force : bool
        Whether an existing output (never an input) may be replaced.
    """
    given = [(label, os.fspath(p)) for label, p in outputs.items() if p]
    sources = [os.fspath(p) for p in inputs if p]
    for k, (label, path) in enumerate(given):
        for src in sources:
            if same_file(path, src):
                raise MeshIOError(f"{label} {path}: is the input {src}; refusing to write over an input "
                                  "(--force does not change that)")
        for other_label, other in given[:k]:
            if same_file(path, other):
                raise MeshIOError(f"{label} {path}: the same file as {other_label} {other}")
        if os.path.isdir(path):
            raise MeshIOError(f"{label} {path}: is a folder, not a file")
        if os.path.lexists(path) and not force:
            raise MeshIOError(f"{label} {path}: output exists; pass --force to replace it")
        parent = os.path.dirname(os.path.abspath(path))
        while not os.path.exists(parent):
            parent = os.path.dirname(parent)
        if not os.path.isdir(parent):
            raise MeshIOError(f"{label} {path}: {parent} is a file, not a folder")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise MeshIOError(f"{label} {path}: cannot write in {parent} (permission denied)")


def check_output_folder(label: str, folder: str, inputs: Iterable[str | None], *, force: bool) -> None:
    """Refuse an output folder that holds (or is) an input, or exists without ``force``."""
    real = _real(folder)
    for src in (os.fspath(p) for p in inputs if p):
        inside = os.path.commonpath([real, _real(src)]) == real
        if inside:
            raise MeshIOError(f"{label} {folder}: holds the input {src}; refusing to replace it "
                              "(--force does not change that)")
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise MeshIOError(f"{label} {folder}: is a file, not a folder")
    if os.path.exists(folder) and not force:
        raise MeshIOError(f"{label} {folder}: output exists; pass --force to replace it")
