"""The ``symsphere`` command line.

Every subcommand is a module of :mod:`toolkit.app.commands` with ``NAME``, ``HELP``,
``configure(parser)`` and ``run(args) -> int``. Only the chosen command's options are built
(they are generated from filter declarations, which imports the filter), so ``symsphere --help``
stays quick. A command runs inside one :func:`toolkit.io.atomic.output_run`: the outputs it
checks are locked, and they are all renamed into place when it returns, or none when it fails.
Every user error ends as one line ``<ErrorType>: <message>`` on stderr and exit 1 (2 for bad
usage); anything else is our bug: one line and exit 3. ``SYMSPHERE_DEBUG=1`` shows tracebacks.
The environment's failures are the user's too (exit 1): a full disk or a missing
permission (``OSError``), memory running out (``MemoryError``; requests past the memory budget are
refused before they allocate, :mod:`toolkit.budget`), a file name that is not UTF-8 where a
library needs text. Messages are folded onto one line whatever a library put in them.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import signal
import sys
import threading
import warnings
from types import ModuleType

from toolkit import __version__
from toolkit.app import commands
from toolkit.errors import SymsphereError

__all__ = ["main", "build_parser", "command_modules"]


def command_modules() -> dict[str, ModuleType]:
    """The subcommand modules by command name (``gim-mesh`` for ``gim_mesh.py``)."""
    mods = (
        importlib.import_module(f"toolkit.app.commands.{m.name}")
        for m in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name)
    )
    return {mod.NAME: mod for mod in mods}


def build_parser(selected: str | None = None) -> tuple[argparse.ArgumentParser, dict[str, ModuleType]]:
    """The parser, with full options for the ``selected`` command only (all when None)."""
    ap = argparse.ArgumentParser(
        prog="symsphere",
        description=("Spherical parameterization by symmetry analysis, icosahedral remeshing and geometry images."),
    )
    ap.add_argument("--version", action="version", version=f"symsphere {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    mods = command_modules()
    for name, mod in mods.items():
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        if selected is None or name == selected:
            mod.configure(p)
    return ap, mods


def _selected(argv: list[str]) -> str | None:
    return next((a for a in argv if not a.startswith("-")), None)


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so every ``finally`` removes its temporary files."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated()


def _say(text: str) -> None:
    """Print an error as one line: a library's multi-line message is joined with '; '."""
    print("; ".join(line.strip() for line in str(text).splitlines() if line.strip()), file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if getattr(sys.stdout, "errors", None) == "strict" and hasattr(sys.stdout, "reconfigure"):
        sys.stdout.reconfigure(errors="surrogateescape")  # file names that are not UTF-8 print as their bytes
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate) if in_main else None
    shown, warnings.formatwarning = warnings.formatwarning, _warning_line
    try:
        return _main(argv)
    finally:
        warnings.formatwarning = shown
        if in_main:
            signal.signal(signal.SIGTERM, previous)


def _warning_line(message: Warning | str, category: type[Warning], filename: str, lineno: int, line: str | None = None) -> str:
    """A warning as one line ``warning: <Category>: <message>`` (no source file, no code line)."""
    text = "; ".join(part.strip() for part in str(message).splitlines() if part.strip())
    return f"warning: {category.__name__}: {text}\n"


def _main(argv: list[str]) -> int:
    try:
        parser, mods = build_parser(_selected(argv) or "")
        args = parser.parse_args(argv)
        from toolkit.io.atomic import output_run

        with output_run():  # the command's outputs: locked when checked, all written or none
            return mods[args.command].run(args)
    except SymsphereError as exc:
        if os.environ.get("SYMSPHERE_DEBUG"):
            raise
        name = type(exc).__name__ if type(exc).__name__ != "SymsphereError" else "error"
        _say(f"{name}: {exc}")
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("terminated", file=sys.stderr)
        return 143
    except OSError as exc:  # the environment (disk full, permissions), not our logic
        if os.environ.get("SYMSPHERE_DEBUG"):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"error: {where}{exc.strerror or exc}")
        return 1
    except MemoryError as exc:  # past what the budget checks foresee: the machine's limit, not our logic
        if os.environ.get("SYMSPHERE_DEBUG"):
            raise
        _say(f"error: out of memory ({exc or 'an allocation failed'}); try a smaller size, or raise ulimit -v")
        return 1
    except UnicodeError as exc:
        if os.environ.get("SYMSPHERE_DEBUG") or "surrogates" not in str(exc):
            return _internal(exc)
        raw = os.fsencode(exc.object[exc.start : exc.end]) if isinstance(exc, UnicodeEncodeError) else b""
        _say(
            f"error: a file name holds bytes that are not UTF-8 ({raw!r}), which this step cannot write as text; rename the file"
        )
        return 1
    except SystemExit as exc:  # argparse: --help (0) and bad usage (2)
        return int(exc.code or 0) if isinstance(exc.code, int) or exc.code is None else 2
    except Exception as exc:
        return _internal(exc)


def _internal(exc: Exception) -> int:
    """A bug: still one line, with a hint for reporting it (re-raised under ``SYMSPHERE_DEBUG``)."""
    if os.environ.get("SYMSPHERE_DEBUG"):
        raise exc
    _say(f"internal error: {type(exc).__name__}: {exc} (set SYMSPHERE_DEBUG=1 for a traceback)")
    return 3


if __name__ == "__main__":
    sys.exit(main())
