"""One lock per output: two runs writing the same file or folder never interleave.

The lock is a small hidden file beside the output (``.<name>.symsphere-lock``), held with
``flock`` for as long as the run owns the output and removed when it lets go; a lock file left
by a killed run is not held, so the next run simply takes it over. Beside the output means every
process that can write the output sees the same lock, whatever its user, ``TMPDIR`` or host.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import os
import stat
import time

from toolkit.errors import MeshIOError

__all__ = ["OutputLock", "short_name", "NAME_MAX", "LOCK_SUFFIX"]

#: Longest file name (bytes) the temporary and lock names are kept within.
NAME_MAX = 255
LOCK_SUFFIX = ".symsphere-lock"
_HEADER = b"symsphere lock"


def short_name(name: str, room: int) -> str:
    """``name`` cut to at most ``room`` UTF-8 bytes (with a hash of the whole when cut), so the
    temporary and lock names made from a long but legal output name stay within :data:`NAME_MAX`."""
    raw = os.fsencode(name)
    if len(raw) <= room:
        return name
    tag = hashlib.sha256(raw).hexdigest()[:12]
    cut = raw[: max(0, room - len(tag) - 1)]
    return os.fsdecode(cut).encode("utf-8", "ignore").decode("utf-8", "ignore") + "~" + tag


def _lock_path(path: str) -> str:
    folder, name = os.path.split(os.path.abspath(path))
    return os.path.join(folder, "." + short_name(name, NAME_MAX - 1 - len(LOCK_SUFFIX)) + LOCK_SUFFIX)


def _holder(fd: int) -> str:
    try:
        text = os.pread(fd, 200, 0).decode("utf-8", "replace").split()
    except OSError:
        return ""
    return f" (pid {text[2]})" if len(text) > 2 and text[2].isdigit() else ""


class OutputLock:
    """The lock of one output path; :meth:`acquire` it before checking the output, :meth:`release` at the end."""

    def __init__(self, path: str, label: str = "") -> None:
        self.path = os.path.abspath(path)
        self.label = label
        self.lock_path = _lock_path(path)
        self._fd: int | None = None

    def _where(self) -> str:
        return f"{self.label} {self.path}" if self.label else self.path

    def acquire(self, wait: bool) -> None:
        """Take the lock; a lock held by another run is an error, or with ``wait`` waited for."""
        while True:
            try:
                fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
            except OSError as exc:
                raise MeshIOError(
                    f"{self._where()}: cannot write in {os.path.dirname(self.lock_path)}: {exc.strerror or exc}"
                ) from None
            try:
                st = os.fstat(fd)
                if not stat.S_ISREG(st.st_mode) or (st.st_size and not os.pread(fd, len(_HEADER), 0) == _HEADER):
                    raise MeshIOError(f"{self._where()}: {self.lock_path} is in the way and is not a symsphere lock; remove it")
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
                except BlockingIOError:
                    raise MeshIOError(
                        f"{self._where()}: another symsphere run{_holder(fd)} is writing it; "
                        "wait for it to finish (with --force this run waits and then replaces it)"
                    ) from None
                try:
                    now = os.stat(self.lock_path, follow_symlinks=False)
                except FileNotFoundError:
                    now = None
                if now is None or (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
                    os.close(fd)  # the previous holder removed it as we waited: take the new one
                    fd = -1
                    continue
                self._fd = fd
                try:  # who holds it, for the message of a run that finds it held (a full disk leaves it empty)
                    os.ftruncate(fd, 0)
                    os.pwrite(fd, f"{_HEADER.decode()} {os.getpid()} {time.time():.0f}\n".encode(), 0)
                except OSError:
                    pass
                return
            except BaseException:
                if fd >= 0:
                    os.close(fd)
                raise

    def release(self) -> None:
        """Remove the lock file (while still holding it, so no waiter takes a file about to vanish) and let go."""
        if self._fd is None:
            return
        try:
            os.unlink(self.lock_path)
        except OSError as exc:
            if exc.errno != errno.ENOENT:
                pass
        os.close(self._fd)
        self._fd = None

    @staticmethod
    def remove_stale(folder: str) -> None:
        """Remove lock files in ``folder`` that no running process holds (left by a killed run)."""
        try:
            names = [n for n in os.listdir(folder) if n.startswith(".") and n.endswith(LOCK_SUFFIX)]
        except OSError:
            return
        for name in names:
            path = os.path.join(folder, name)
            try:
                fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
            except OSError:
                continue
            try:
                if os.pread(fd, len(_HEADER), 0) not in (_HEADER, b""):
                    continue
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                os.unlink(path)
            except OSError:
                pass
            finally:
                os.close(fd)
