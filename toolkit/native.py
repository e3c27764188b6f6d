"""Living with native libraries: capturing what they print, and calling them in an isolated process.

:func:`captured_fds` catches what native code writes straight to the process's stdout /
stderr; :func:`run_isolated` runs a call that may crash or hang (a native reader on a
hostile file) in a child process with a time limit, so it cannot take symsphere down.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from typing import Any

__all__ = ["captured_fds", "native_path", "run_isolated", "ChildError"]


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


@contextlib.contextmanager
def native_path(path: str) -> Iterator[str]:
    """A name for ``path`` that a native library's UTF-8 string argument accepts, with the same extension.

    A file name that is not valid UTF-8 (bytes kept as surrogates by Python) cannot cross into
    such a binding: the file is then reached through a symbolic link with a plain name in a
    private temporary folder (readers and writers follow it; the extension still picks the
    format), removed afterwards.
    """
    path = os.fspath(path)
    try:
        path.encode("utf-8")
        yield path
        return
    except UnicodeEncodeError:
        pass
    ext = os.path.splitext(path)[1]
    try:
        ext.encode("utf-8")
    except UnicodeEncodeError:
        ext = ""
    with tempfile.TemporaryDirectory(prefix="symsphere-name-") as folder:
        link = os.path.join(folder, "file" + ext)
        os.symlink(os.path.abspath(path), link)
        yield link


# ---------------------------------------------------------------- isolated calls
# Address space an isolated call may map for the libraries it imports (code, not data), on top
# of its memory limit.
CHILD_LIBRARY_ROOM = 2 << 30


class ChildError(Exception):
    """An isolated call failed: the child raised, crashed or ran out of time (``str`` says which).

    ``kind`` is ``"raised"`` (``exc_type`` names the child's exception), ``"crashed"`` or
    ``"timeout"``; callers turn it into their own :class:`~toolkit.errors.SymsphereError`.
    """

    def __init__(self, message: str, *, kind: str, exc_type: str = "") -> None:
        super().__init__(message)
        self.kind = kind
        self.exc_type = exc_type


def run_isolated(func: str, *args: Any, time_limit: float, memory_limit: int | None = None) -> Any:
    """Call ``func`` (``"module:function"``) with ``args`` in a fresh Python process; return its result.

    For native code that may crash or hang on hostile input. The child is a new interpreter
    (fork + exec, so forking a threaded parent cannot corrupt its heap), is killed after
    ``time_limit`` seconds, also kills itself after that time (``alarm``) and dies with its
    parent (``PR_SET_PDEATHSIG`` on Linux). Arguments and the result travel pickled over pipes;
    the child's stdout is discarded and the tail of its stderr is kept for error messages.
    With ``memory_limit`` (bytes) the call may grow the child's address space by at most that
    much (plus ``CHILD_LIBRARY_ROOM`` for the libraries it loads): an allocation past it fails in
    the child, not in the machine. Raises :class:`ChildError`.
    """
    import pickle
    import subprocess

    read_fd, write_fd = os.pipe()
    try:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-c",
                "from toolkit.native import _child_main; _child_main()",
                str(os.getpid()),
                str(write_fd),
                repr(float(time_limit)),
                str(int(memory_limit or 0)),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            pass_fds=(write_fd,),
            env=_child_env(),
        )
    except OSError as exc:
        os.close(read_fd)
        raise ChildError(f"could not be started ({sys.executable!r}: {exc.strerror or exc})", kind="crashed") from None
    except BaseException:
        os.close(read_fd)
        raise
    finally:
        os.close(write_fd)
    # PR_SET_PDEATHSIG follows the thread that started the child: this thread waits for it below.
    deadline = time.monotonic() + time_limit
    try:
        try:
            proc.stdin.write(pickle.dumps((func, args), protocol=pickle.HIGHEST_PROTOCOL))
            proc.stdin.close()
        except (BrokenPipeError, OSError):
            pass  # the child died at once; its exit status says how
        payload, err, timed_out = _collect(read_fd, proc.stderr.fileno(), deadline)
        if timed_out:
            proc.kill()
        try:
            code = proc.wait(timeout=5)
        except subprocess.TimeoutExpired:  # the result came, but the child does not end
            proc.kill()
            code = proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(read_fd)
        proc.stderr.close()
    tail = _last_line(err)
    if timed_out:
        raise ChildError(f"did not finish within {time_limit:g} s", kind="timeout")
    if not payload:
        how = f"signal {_signal_name(-code)}" if code < 0 else f"exit code {code}"
        if code == -signal.SIGALRM:
            raise ChildError(f"did not finish within {time_limit:g} s", kind="timeout")
        raise ChildError(f"crashed ({how}{': ' + tail if tail else ''})", kind="crashed")
    try:
        result = pickle.loads(payload)
    except Exception as exc:  # a truncated payload: the child died while sending
        raise ChildError(f"crashed while sending its result ({type(exc).__name__})", kind="crashed") from None
    if result[0] != "ok":
        raise ChildError(f"{result[1]}: {result[2]}", kind="raised", exc_type=result[1])
    return result[1]


def _child_env() -> dict[str, str]:
    """The parent's environment, with its ``sys.path`` so the child imports the same modules."""
    env = dict(os.environ)
    paths = [os.path.abspath(p or os.curdir) for p in sys.path]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(p for p in paths if os.path.isdir(p)))
    return env


def _collect(result_fd: int, err_fd: int, deadline: float) -> tuple[bytes, bytes, bool]:
    """Read both pipes to their end or until ``deadline``; return (result, stderr tail, timed out)."""
    import selectors

    chunks: list[bytes] = []
    err = b""
    have_result = False
    sel = selectors.DefaultSelector()
    sel.register(result_fd, selectors.EVENT_READ)
    sel.register(err_fd, selectors.EVENT_READ)
    try:
        while sel.get_map():
            left = deadline - time.monotonic()
            if left <= 0:
                return b"".join(chunks), err, not have_result
            for key, _ in sel.select(timeout=left):
                data = os.read(key.fd, 1 << 20)
                if not data:
                    sel.unregister(key.fd)
                    if key.fd == result_fd:  # the result is complete: give stderr a moment, no more
                        have_result = True
                        deadline = min(deadline, time.monotonic() + 2.0)
                elif key.fd == result_fd:
                    chunks.append(data)
                else:
                    err = (err + data)[-4096:]
    finally:
        sel.close()
    return b"".join(chunks), err, False


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return str(number)


def _last_line(err: bytes) -> str:
    lines = [ln.strip() for ln in err.decode("utf-8", "replace").splitlines() if ln.strip()]
    return lines[-1][:200] if lines else ""


def _die_with_parent(parent_pid: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); exit if it already has."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _limit_address_space(room: int) -> None:
    """Let this process's address space grow by at most ``room`` bytes from now (``RLIMIT_AS``)."""
    import resource

    from toolkit.budget import vm_size

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = vm_size() + room
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    if soft == resource.RLIM_INFINITY or limit < soft:
        resource.setrlimit(resource.RLIMIT_AS, (limit, hard))


def _child_main() -> None:
    """Entry point of :func:`run_isolated`'s child: ``argv = [parent pid, result fd, time limit]``."""
    import faulthandler
    import importlib
    import pickle

    parent_pid, result_fd, time_limit = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    memory_limit = int(sys.argv[4]) if len(sys.argv) > 4 else 0
    _die_with_parent(parent_pid)
    faulthandler.disable()  # a crash is reported by the parent, in one line
    if hasattr(signal, "alarm"):  # a backstop that needs no parent: the default SIGALRM action kills
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        signal.alarm(max(1, math.ceil(time_limit)) + 1)
    with os.fdopen(result_fd, "wb") as out:
        try:
            func, args = pickle.load(sys.stdin.buffer)
            if memory_limit > 0:
                _limit_address_space(memory_limit + CHILD_LIBRARY_ROOM)
            module, _, name = func.partition(":")
            result: tuple = ("ok", getattr(importlib.import_module(module), name)(*args))
        except BaseException as exc:  # report every failure to the parent
            result = ("error", type(exc).__name__, str(exc))
        try:
            data = pickle.dumps(result, protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:
            data = pickle.dumps(("error", type(exc).__name__, f"the result cannot be pickled: {exc}"))
        out.write(data)
    sys.stderr.flush()
    os._exit(0)  # skip the interpreter's teardown: a native library's exit handlers cannot hang or crash us
