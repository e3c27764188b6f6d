"""Output paths checked against each other and against every input, before anything runs.

An output that is an input (the same file, also through a symlink or ``..``) is refused
whatever ``force`` says; so are two outputs naming one file, an output that is not a regular
file (a folder, FIFO, device node, socket), a parent that is a file, a folder that cannot be
written, a file name longer than the file system allows and a wrong extension. An existing
output is replaced only with ``force`` (or when the caller knows symsphere wrote it).

Inside an :func:`toolkit.io.atomic.output_run` each checked output is also locked for the run,
so a second run writing the same output is refused (``force``: it waits for the first to end).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping

from toolkit.errors import MeshIOError
from toolkit.io.atomic import check_output_folder_state, current_run, refuse_special, special_kind

__all__ = ["check_outputs", "check_output_folder", "check_cache_folder", "same_file", "check_name_length"]


def _real(path: str) -> str:
    return os.path.realpath(os.path.abspath(os.fspath(path)))


def _named(path: str) -> str:
    """``path`` with its folders resolved but not a symlink at its end (the name as the user gave it)."""
    path = os.path.abspath(os.fspath(path))
    return os.path.join(os.path.realpath(os.path.dirname(path)), os.path.basename(path))


def _inode(path: str) -> tuple[int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


def same_file(a: str, b: str) -> bool:
    """True if ``a`` and ``b`` name one file (resolved paths equal, or one inode when both exist)."""
    if _real(a) == _real(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _existing_parent(path: str) -> str:
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.lexists(parent):
        parent = os.path.dirname(parent)
    return parent


def check_name_length(label: str, path: str) -> None:
    """Refuse a file name (or path) longer than the file system holding it allows."""
    parent = _existing_parent(path)
    try:
        name_max = os.pathconf(parent, "PC_NAME_MAX") if os.path.isdir(parent) else 255
        path_max = os.pathconf(parent, "PC_PATH_MAX") if os.path.isdir(parent) else 4096
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    name = os.fsencode(os.path.basename(path))
    if len(name) > name_max:
        raise MeshIOError(f"{label} {path}: file name too long ({len(name)} bytes; this file system allows {name_max})")
    full = os.fsencode(os.path.abspath(path))
    if len(full) >= path_max:
        raise MeshIOError(f"{label} {path}: path too long ({len(full)} bytes; at most {path_max - 1})")


def check_outputs(
    outputs: Mapping[str, str | None],
    inputs: Iterable[str | None],
    *,
    force: bool,
    extensions: Mapping[str, Iterable[str]] | None = None,
    owned: Callable[[str], bool] | None = None,
    claim: bool = True,
) -> None:
    """Refuse outputs that would destroy an input, collide, or cannot be written; lock them for the run.

    Parameters
    ----------
    outputs : mapping of label -> path
        What will be written, labelled for the message (``"-o"``, ``"--report"``); None skipped.
    inputs : iterable of path
        Every file the run reads; None skipped.
    force : bool
        Whether an existing output (never an input, never anything but a regular file) may be replaced.
    extensions : mapping of label -> extensions, optional
        The extensions an output may have (``{"-o": (".ply", ".obj")}``), checked before any work.
    owned : callable, optional
        ``owned(path)`` is True for an existing output symsphere wrote before (batch reruns): it
        may be replaced without ``force``.
    claim : bool
        Lock the outputs for the open output run (False: only check).
    """
    given = [(label, os.fspath(p)) for label, p in outputs.items() if p]
    sources: dict[object, str] = {}  # resolved path, name or inode of every input -> the input
    for src in (os.fspath(p) for p in inputs if p):
        sources.setdefault(_real(src), src)
        sources.setdefault(_named(src), src)
        inode = _inode(src)
        if inode:
            sources.setdefault(inode, src)
    seen: dict[object, tuple[str, str]] = {}
    for label, path in given:
        keys = [_real(path), _named(path)] + ([_inode(path)] if _inode(path) else [])
        src = next((sources[k] for k in keys if k in sources), None)
        if src is not None:
            raise MeshIOError(
                f"{label} {path}: is the input {src}; refusing to write over an input (--force does not change that)"
            )
        other = next((seen[k] for k in keys if k in seen), None)
        if other is not None:
            raise MeshIOError(f"{label} {path}: the same file as {other[0]} {other[1]}")
        for k in keys:
            seen[k] = (label, path)
        allowed = tuple((extensions or {}).get(label, ()))
        if allowed and os.path.splitext(path)[1].lower() not in allowed:
            raise MeshIOError(
                f"{label} {path}: cannot write format '{os.path.splitext(path)[1]}' here; give one of {', '.join(allowed)}"
            )
        check_name_length(label, path)
        refuse_special(path, label)
        parent = _existing_parent(path)
        if not os.path.isdir(parent):
            raise MeshIOError(f"{label} {path}: {parent} is a file, not a folder")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise MeshIOError(f"{label} {path}: cannot write in {parent} (permission denied)")
    run = current_run() if claim else None
    for label, path in sorted(given, key=lambda lp: os.path.abspath(lp[1])):  # one order: no two runs deadlock
        mine = bool(owned and os.path.lexists(path) and owned(path))
        if run is not None and not run.declare(path, label, force, owned=mine):
            continue
        refuse_special(path, label)  # again, now that the path is ours
        if os.path.lexists(path) and not (force or mine):
            raise MeshIOError(f"{label} {path}: output exists; pass --force to replace it")


def check_output_folder(label: str, folder: str, inputs: Iterable[str | None], *, force: bool) -> None:
    """Refuse an output folder that holds (or is) an input, is not a folder, exists without ``force``
    or holds what symsphere did not write; lock it for the run."""
    real, named = _real(folder), _named(folder)
    for src in (os.fspath(p) for p in inputs if p):
        for inside in (_real(src), _named(src)):
            for top in (real, named):
                if os.path.commonpath([top, inside]) == top:
                    raise MeshIOError(
                        f"{label} {folder}: holds the input {src}; refusing to replace it (--force does not change that)"
                    )
    check_name_length(label, folder)
    run = current_run()
    if run is not None:
        run.declare(folder, label, force)
    check_output_folder_state(folder, force, label)


def check_cache_folder(label: str, folder: str, outputs: Iterable[str | None]) -> None:
    """Refuse a cache folder that is not a folder, or that is an output or lies inside one (its
    entries would land in what the run writes, or the run would write over the cache)."""
    kind = "a file" if os.path.isfile(folder) else special_kind(folder)
    if kind not in (None, "a folder"):
        raise MeshIOError(f"{label} {folder}: is {kind}, not a folder")
    inside = {_real(folder), _named(folder)}
    for out in (os.fspath(p) for p in outputs if p):
        for top in (_real(out), _named(out)):
            if any(os.path.commonpath([top, c]) == top for c in inside):
                raise MeshIOError(
                    f"{label} {folder}: is the output {out} or inside it; give a cache folder outside what the run writes"
                )
