"""Atomic output: write to a temporary file in the target folder, then rename over the target.

Inside an :func:`output_run` (every ``symsphere`` command runs in one, and so does
:meth:`toolkit.graph.Graph.run`) the outputs are all or nothing: each declared output is locked
(:mod:`toolkit.io.locks`) when it is checked, before the work; writers write temporary files,
and only when the whole run succeeds are they renamed into place together. A failure anywhere
(an error, a full disk, SIGTERM, Ctrl-C) removes every temporary file and every folder made
for them, so nothing of the run remains.

Only regular files are ever replaced: a folder, FIFO, device node or socket at an output path
is an error whatever ``force`` says. Temporary names stay within 255 bytes whatever the
output name.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import json
import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from typing import Any

from toolkit.errors import MeshIOError
from toolkit.io.locks import LOCK_SUFFIX, NAME_MAX, OutputLock, short_name

__all__ = [
    "atomic_path",
    "atomic_folder",
    "check_output_path",
    "make_folders",
    "remove_folders",
    "output_run",
    "current_run",
    "staged_path",
    "special_kind",
    "FOLDER_MANIFEST",
    "written_folder",
    "all_or_nothing",
]

#: The list of files symsphere wrote into an output folder (``report``, ``compare``): with
#: ``--force`` only a folder holding nothing else is replaced.
FOLDER_MANIFEST = ".symsphere-files.json"
_TAG = 8 + len(".tmp")  # mkstemp's random part and our marker


def special_kind(path: str) -> str | None:
    """What is at ``path`` when it is not a regular file (or a symlink to one) nor absent, else None."""
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None  # absent, or a dangling symlink (replacing the link touches nothing else)
    except OSError as exc:
        return f"unreadable ({exc.strerror or exc})"
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return None
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def refuse_special(path: str, label: str = "") -> None:
    """Raise when something other than a regular file sits at the output ``path``."""
    kind = special_kind(path)
    if kind:
        where = f"{label} {path}" if label else path
        raise MeshIOError(f"{where}: is {kind}; symsphere replaces only regular files (--force does not change that)")


def check_output_path(path: str, force: bool) -> None:
    """Refuse to replace an existing file unless ``force``, and anything but a regular file always."""
    refuse_special(path)
    if os.path.lexists(path) and not force:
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


def _temp_file(path: str) -> str:
    """A new empty temporary file beside ``path`` (same extension, name within 255 bytes)."""
    folder = os.path.dirname(os.path.abspath(path))
    base, ext = os.path.splitext(os.path.basename(path))
    room = NAME_MAX - 2 - _TAG - len(os.fsencode(ext))
    fd, tmp = tempfile.mkstemp(prefix=f".{short_name(base, max(room, 1))}.", suffix=f".tmp{ext}", dir=folder)
    os.close(fd)
    return tmp


def _unlink(path: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)


def _finish_temp(tmp: str, path: str) -> None:
    if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
        raise MeshIOError(f"{path}: the writer produced no data; nothing written")
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp creates 0600; give the file the usual mode


# ----------------------------------------------------------------------------- the run
class OutputRun:
    """The declared outputs of one run: locked, written as temporaries, renamed into place together."""

    def __init__(self) -> None:
        self.locks: dict[str, OutputLock] = {}
        self.replace: dict[str, bool] = {}  # may an existing file at the path be replaced?
        self.labels: dict[str, str] = {}
        self.staged: dict[str, str] = {}
        self.created: list[list[str]] = []

    def declare(self, path: str, label: str, force: bool, owned: bool = False) -> bool:
        """Lock ``path`` for this run (waiting for another run only with ``force``); False if already declared."""
        key = os.path.abspath(path)
        if key in self.locks:
            return False
        if os.path.basename(key).endswith(LOCK_SUFFIX):  # releasing a lock of this name would delete the output
            raise MeshIOError(f"{label} {path}: names ending in {LOCK_SUFFIX} are symsphere's output locks; choose another name")
        try:
            self.created.append(make_folders(os.path.dirname(key)))
        except OSError as exc:
            raise MeshIOError(f"{label} {path}: cannot make the folder {os.path.dirname(key)}: {exc.strerror or exc}") from None
        lock = OutputLock(key, label)
        lock.acquire(wait=force)
        self.locks[key], self.labels[key], self.replace[key] = lock, label, force or owned
        return True

    def stage(self, key: str, tmp: str) -> None:
        old = self.staged.pop(key, None)
        if old and old != tmp:
            _unlink(old)
        self.staged[key] = tmp

    def commit(self) -> None:
        """Rename every staged file into place (sidecars first); on a failure undo the new ones."""
        order = sorted(self.staged, key=lambda k: (not k.endswith(".provenance.json"), k))
        for key in order:  # everything is checked again before the first rename
            refuse_special(key, self.labels[key])
            if os.path.lexists(key) and not self.replace[key]:
                raise MeshIOError(
                    f"{self.labels[key]} {key}: appeared while this run worked; pass --force to replace it (nothing written)"
                )
        made: list[str] = []
        try:
            for key in order:
                tmp = self.staged[key]
                if self.replace[key] or not hasattr(os, "link"):
                    existed = os.path.lexists(key)
                    os.replace(tmp, key)
                    if not existed:
                        made.append(key)
                else:  # a hard link fails if the name exists: nothing created meanwhile is replaced
                    try:
                        os.link(tmp, key, follow_symlinks=False)
                    except FileExistsError:
                        raise MeshIOError(
                            f"{self.labels[key]} {key}: appeared while this run worked; pass "
                            "--force to replace it (nothing written)"
                        ) from None
                    except OSError:  # a file system without hard links
                        if os.path.lexists(key):
                            raise MeshIOError(
                                f"{self.labels[key]} {key}: appeared while this run worked; pass "
                                "--force to replace it (nothing written)"
                            ) from None
                        os.replace(tmp, key)
                    made.append(key)
                    _unlink(tmp)
                del self.staged[key]
        except OSError as exc:
            for key in made:
                _unlink(key)
            raise MeshIOError(f"{exc.filename or ''}: cannot write: {exc.strerror or exc}; nothing written") from None
        except BaseException:
            for key in made:
                _unlink(key)
            raise

    def abort(self) -> None:
        for tmp in self.staged.values():
            _unlink(tmp)
        self.staged.clear()

    def close(self) -> None:
        for lock in self.locks.values():
            lock.release()
        for created in reversed(self.created):
            remove_folders(created)


_RUN: contextvars.ContextVar[OutputRun | None] = contextvars.ContextVar("symsphere_output_run", default=None)


def current_run() -> OutputRun | None:
    """The :class:`OutputRun` of this thread, if one is open."""
    return _RUN.get()


@contextlib.contextmanager
def output_run(own: bool = False) -> Iterator[OutputRun]:
    """Make the outputs written inside all or nothing (joins the run already open, if any).

    ``own=True`` opens a run of its own even inside another: for the files of a folder output
    (``report``), which are renamed into the temporary folder first and moved with it as one.
    """
    run = _RUN.get()
    if run is not None and not own:
        yield run
        return
    run = OutputRun()
    token = _RUN.set(run)
    try:
        try:
            yield run
            run.commit()
        finally:
            run.abort()  # what is still staged: an error, or a commit that stopped
    finally:
        _RUN.reset(token)
        run.close()


def all_or_nothing(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Run ``fn`` inside an :func:`output_run`, as the command line runs a command: the outputs it
    checks are locked and renamed into place together when it returns, none when it raises."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with output_run():
            return fn(*args, **kwargs)

    return wrapper


def staged_path(path: str) -> str:
    """Where the output ``path`` is until its run commits (the temporary file), else ``path`` itself."""
    run = _RUN.get()
    return run.staged.get(os.path.abspath(path), path) if run is not None else path


@contextlib.contextmanager
def atomic_path(path: str, force: bool = False) -> Iterator[str]:
    """Yield a temporary path beside ``path`` (same extension); it becomes ``path`` on success.

    Outside a run it is renamed at once; inside one, for a declared output, when the run commits.
    On any error the temporary file is removed and ``path`` is left as it was.
    """
    run = _RUN.get()
    key = os.path.abspath(path)
    if run is not None and key in run.locks:
        refuse_special(path, run.labels[key])
        tmp = _temp_file(key)
        try:
            yield tmp
            _finish_temp(tmp, path)
        except OSError as exc:  # a full disk, a lost mount
            _unlink(tmp)
            raise MeshIOError(f"{path}: cannot write: {exc.strerror or exc}; nothing written") from None
        except BaseException:
            _unlink(tmp)
            raise
        run.stage(key, tmp)
        return
    check_output_path(path, force)
    folder = os.path.dirname(key)
    try:
        created = make_folders(folder)
    except OSError as exc:
        raise MeshIOError(f"{path}: cannot make the folder {folder}: {exc.strerror or exc}") from None
    done = False
    try:
        try:
            tmp = _temp_file(key)
        except OSError as exc:
            raise MeshIOError(f"{path}: cannot write in {folder}: {exc.strerror or exc}; nothing written") from None
        try:
            yield tmp
            _finish_temp(tmp, path)
            refuse_special(path)
            os.replace(tmp, path)
            done = True
        except OSError as exc:  # a full disk, a lost mount: the target is left as it was
            raise MeshIOError(f"{path}: cannot write: {exc.strerror or exc}; nothing written") from None
        finally:
            _unlink(tmp)
    finally:
        if not done:
            remove_folders(created)


# ----------------------------------------------------------------------------- folders
def _listed(folder: str) -> list[str] | None:
    try:
        with open(os.path.join(folder, FOLDER_MANIFEST), encoding="utf-8") as fh:
            listed = json.load(fh).get("files")
    except (OSError, ValueError, AttributeError):
        return None
    if not isinstance(listed, list) or not all(isinstance(n, str) for n in listed):
        return None
    return listed


def _foreign(folder: str, listed: list[str] | None) -> list[str]:
    """What ``folder`` holds that is not in its manifest ``listed`` (everything when there is none)."""
    found = []
    for root, dirs, files in os.walk(folder):
        for name in files + [d for d in dirs if os.path.islink(os.path.join(root, d))]:
            found.append(os.path.relpath(os.path.join(root, name), folder))
    keep = set(listed or ()) | ({FOLDER_MANIFEST} if listed is not None else set())
    return sorted(set(found) - keep)


def written_folder(folder: str) -> list[str] | None:
    """The files symsphere wrote into ``folder`` when that is all it holds (its manifest), else None."""
    listed = _listed(folder)
    if listed is None or _foreign(folder, listed):
        return None
    return listed


def check_output_folder_state(folder: str, force: bool, label: str = "") -> None:
    """Refuse a folder output that is a file or symlink, or exists without ``force``, or holds what symsphere
    did not write (``force`` replaces only a folder written by symsphere)."""
    where = f"{label} {folder}" if label else folder
    if os.path.islink(folder):
        raise MeshIOError(f"{where}: is a symlink; give the folder itself")
    if os.path.lexists(folder) and not os.path.isdir(folder):
        raise MeshIOError(f"{where}: is a file, not a folder")
    if not os.path.exists(folder):
        return
    if not force:
        raise MeshIOError(f"{where}: output exists; pass --force to replace it")
    if os.listdir(folder) and written_folder(folder) is None:  # an empty folder holds nothing to lose
        foreign = _foreign(folder, _listed(folder))
        first = f" ({foreign[0]!r} first)" if foreign else ""
        raise MeshIOError(
            f"{where}: holds files symsphere did not write{first}; --force replaces only "
            "a folder symsphere wrote: remove them or choose another folder"
        )


def _remove_written(old: str, listed: list[str]) -> None:
    """Remove what symsphere wrote in ``old`` (and the folder, if that leaves it empty)."""
    for name in listed + [FOLDER_MANIFEST]:
        path = os.path.join(old, name)
        if os.path.islink(path) or os.path.isfile(path):
            _unlink(path)
    for root, _dirs, _files in sorted(os.walk(old, topdown=False), key=lambda t: -len(t[0])):
        with contextlib.suppress(OSError):
            os.rmdir(root)


@contextlib.contextmanager
def atomic_folder(folder: str, force: bool = False) -> Iterator[str]:
    """Yield a temporary folder beside ``folder``; on success it replaces ``folder`` whole.

    All or nothing: on any error the temporary folder, and any parent folder made for it, is
    removed and ``folder`` is left as it was. An existing ``folder`` is replaced only with
    ``force``, and only when it holds nothing but what symsphere wrote there (its manifest);
    the replaced folder's other files, if any appeared, are never deleted.
    """
    target = os.path.abspath(folder)
    check_output_folder_state(target, force)
    parent = os.path.dirname(target)
    created = make_folders(parent)
    name = short_name(os.path.basename(target), NAME_MAX - 2 - len(".tmp.") - 8 - 4)
    tmp = tempfile.mkdtemp(prefix=f".{name}.tmp.", dir=parent)
    done = False
    try:
        yield tmp
        files = sorted(os.path.relpath(os.path.join(root, n), tmp) for root, _, names in os.walk(tmp) for n in names)
        with open(os.path.join(tmp, FOLDER_MANIFEST), "w", encoding="utf-8") as fh:
            json.dump({"written_by": "symsphere", "files": files}, fh, indent=1)
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700; give the folder the usual mode
        check_output_folder_state(target, force)  # again: another process may have made it meanwhile
        if os.path.exists(target):
            listed = written_folder(target) or []
            old = tempfile.mkdtemp(prefix=f".{name}.old.", dir=parent)
            os.rmdir(old)
            os.replace(target, old)
            os.replace(tmp, target)
            _remove_written(old, listed)
        else:
            os.rename(tmp, target)
        done = True
    finally:
        if os.path.exists(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
        if not done:
            remove_folders(created)
