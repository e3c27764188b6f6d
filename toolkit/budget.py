"""Memory budget: how much a planned allocation may take, checked before it is made.

Sizes a user or a file declares (an image size, an EXR header, a render size, a sample count)
decide how much memory a step allocates. Each such step estimates its peak from the declared
sizes and calls :func:`check_memory` first, so an oversized request ends as one line naming the
size and the estimate, exit 1, instead of swapping, a ``MemoryError`` half way or a native
crash. The budget is the smallest of

* ``SYMSPHERE_MEMORY_BUDGET`` (bytes, or with a unit: ``512M``, ``4G``), default half of the
  physical memory;
* the memory the kernel reports available (``MemAvailable``; there may be no swap);
* the room left under the address-space limit (``ulimit -v``, ``RLIMIT_AS``) and under the
  control group's ``memory.max``.
"""

from __future__ import annotations

import os
import re
import resource

from toolkit.errors import ParamError, ResourceLimitError

__all__ = [
    "BUDGET_ENV",
    "memory_budget",
    "check_memory",
    "format_bytes",
    "parse_bytes",
    "vm_size",
    "parameterization_bytes",
]

BUDGET_ENV = "SYMSPHERE_MEMORY_BUDGET"
# Without SYMSPHERE_MEMORY_BUDGET one step may plan at most this share of the physical memory.
DEFAULT_SHARE = 0.5
# The spherical parameterization's peak growth: a fixed part (compiled kernels, thread pools)
# plus bytes per face, with the global relaxation (its Newton matrix and Cholesky factor
# dominate) and without it; fitted with a margin above the peak resident memory measured on the
# Bunny and its subdivisions (docs/benchmarks.md).
PARAM_BASE_BYTES = 160 * 2**20
PARAM_RELAX_FACE_BYTES = 3500
PARAM_FACE_BYTES = 1300
_UNITS = {"": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def parse_bytes(text: str, name: str = BUDGET_ENV) -> int:
    """``"4G"``, ``"512M"``, ``"1e9"`` → bytes (binary units, optional trailing ``B`` / ``iB``)."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", text)
    if not m:
        raise ParamError(f"{name} = {text!r}: must be a number of bytes, optionally with K, M, G or T")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not value >= 1 or value > 2**62:
        raise ParamError(f"{name} = {text!r}: must be at least 1 byte and at most 4 EiB")
    return int(value)


def format_bytes(n: float) -> str:
    """``1.5 GB``-style text (powers of 1024), for messages."""
    for unit, size in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20), ("KB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} bytes"


def _meminfo() -> dict[str, int]:
    try:
        with open("/proc/meminfo") as f:
            return {k: int(v.split()[0]) * 1024 for k, v in (line.split(":", 1) for line in f if ":" in line)}
    except (OSError, ValueError):
        return {}


def vm_size() -> int:
    """Bytes of address space this process holds now (``VmSize``)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return 0


def _cgroup_room() -> int | None:
    try:
        with open("/proc/self/cgroup") as f:
            rel = next((line.strip().split(":", 2)[2] for line in f if line.startswith("0::")), None)
        if rel is None:
            return None
        base = os.path.join("/sys/fs/cgroup", rel.lstrip("/"))
        with open(os.path.join(base, "memory.max")) as f:
            limit = f.read().strip()
        if limit == "max":
            return None
        with open(os.path.join(base, "memory.current")) as f:
            return max(int(limit) - int(f.read().strip()), 0)
    except (OSError, ValueError, IndexError):
        return None


def memory_budget() -> tuple[int, str]:
    """Bytes one step may still allocate, and what sets that limit (for the message)."""
    info = _meminfo()
    text = os.environ.get(BUDGET_ENV, "").strip()
    if text:
        limits = [(parse_bytes(text), BUDGET_ENV)]
    elif "MemTotal" in info:
        limits = [(int(DEFAULT_SHARE * info["MemTotal"]), f"half the physical memory; set {BUDGET_ENV} to change")]
    else:
        limits = []
    if "MemAvailable" in info:
        limits.append((info["MemAvailable"], "the memory available"))
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        limits.append((max(soft - vm_size(), 0), "the room under the address-space limit (ulimit -v)"))
    room = _cgroup_room()
    if room is not None:
        limits.append((room, "the room under the control group's memory.max"))
    if not limits:
        return 2**62, "no limit known"
    return min(limits)


def check_memory(what: str, need: float, hint: str = "") -> None:
    """Raise :class:`ResourceLimitError` when ``need`` bytes pass the budget, before anything is allocated.

    ``what`` names the request and its declared size (``"gim: size 4097x4097"``); ``hint`` says
    how to ask for less.
    """
    budget, source = memory_budget()
    if need > budget:
        more = f"; {hint}" if hint else ""
        raise ResourceLimitError(
            f"{what} needs an estimated {format_bytes(need)}, over the memory budget "
            f"{format_bytes(budget)} ({source}){more} (nothing written)"
        )


def parameterization_bytes(n_faces: int, relax: bool) -> float:
    """Estimated peak memory growth of a spherical parameterization of ``n_faces`` faces, with or
    without the global relaxation: checked before the first stage allocates."""
    return PARAM_BASE_BYTES + (PARAM_RELAX_FACE_BYTES if relax else PARAM_FACE_BYTES) * float(n_faces)
