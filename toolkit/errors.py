"""The exception hierarchy of symsphere.

Every error a user can cause derives from :class:`SymsphereError`; the CLI prints
``<ClassName>: <message>`` on one line and exits non-zero, never a traceback.
Messages follow ``<where>: <what> = <value>: <rule>; <context>. <hint>``, where
``<where>`` names the file, node id and filter type that are involved.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "raise_interrupt",
    "SymsphereError",
    "ParamError",
    "MeshValidationError",
    "MeshIOError",
    "PreconditionError",
    "GraphError",
    "FilterRuntimeError",
    "MissingDependencyError",
    "ResourceLimitError",
    "did_you_mean",
]


class SymsphereError(Exception):
    """Base class of every error symsphere raises on purpose."""


class ParamError(SymsphereError, ValueError):
    """A parameter value is of the wrong type or out of its bounds."""


class MeshValidationError(SymsphereError, ValueError):
    """A mesh fails a structural check (holes, genus, non-manifold edges, ...)."""


class MeshIOError(SymsphereError, OSError):
    """A mesh file cannot be read or written."""


class PreconditionError(SymsphereError):
    """A filter's input lacks something the filter requires."""


class GraphError(SymsphereError):
    """A graph script is malformed: unknown type, bad port, cycle, unknown key."""


class FilterRuntimeError(SymsphereError, RuntimeError):
    """A filter failed while running (a solver did not converge, ...)."""


class MissingDependencyError(SymsphereError, ImportError):
    """An optional dependency needed by a feature is not installed or unusable."""


class ResourceLimitError(SymsphereError, MemoryError):
    """A request would take more memory than the budget allows (:mod:`toolkit.budget`); refused before it runs."""


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest known name, or ``""``."""
    match = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f"; did you mean '{match[0]}'?" if match else ""


def raise_interrupt(exc: BaseException) -> None:
    """Re-raise the interrupt (Ctrl-C, SIGTERM) behind ``exc``, if any: a native module whose
    initialisation a signal cut short reports a plain ImportError, which must not read as a
    missing dependency (nor let the run go on)."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        seen.add(id(link))
        if not isinstance(link, Exception):
            raise link
        link = link.__cause__ or link.__context__
