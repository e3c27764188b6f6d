"""Run the ``symsphere`` command line in a child process, optionally under an address-space limit."""

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
GB = 2**30
# Progress lines on a non-terminal: "<name>: <stage>: 40% ..." / "done in", and a graph's "[k/n] node ... 0.1 s".
PROGRESS = re.compile(r"^(\S+: [^:]+: (\s*\d+% |done in )|\[\d+/\d+\] .* \.\.\. ([\d.]+ s|cached|failed)$)")


def snapshot(folder):
    """Every entry of ``folder``: a file's bytes, else its kind (a pipe is never opened)."""
    return {p.name: p.read_bytes() if p.is_file() else ("dir" if p.is_dir() else "other") for p in folder.iterdir()}


def symsphere(args, cwd, *, limit=None, budget=None, env=None, timeout=600):
    """Run ``symsphere args`` in a child (address space ``limit`` bytes); return (code, stderr lines)."""
    environ = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    environ.pop("SYMSPHERE_MEMORY_BUDGET", None)
    if budget is not None:
        environ["SYMSPHERE_MEMORY_BUDGET"] = budget
    if limit is not None:  # thread pools reserve address space per core; keep the child's start-up small
        environ.setdefault("OPENBLAS_NUM_THREADS", "2")

    def bound():
        if limit is not None:
            resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    argv = [a if isinstance(a, bytes) else str(a) for a in args]  # bytes: a file name that is not UTF-8
    proc = subprocess.run(
        [sys.executable, "-m", "toolkit.app.cli", *argv],
        cwd=cwd,
        env=environ,
        preexec_fn=bound,
        capture_output=True,
        text=True,
        errors="backslashreplace",
        timeout=timeout,
    )
    lines = [line for line in proc.stderr.splitlines() if line.strip() and not PROGRESS.match(line)]
    return proc.returncode, lines


def refused(args, cwd, match, **kw):
    """Assert ``args`` fails with exit 1, one line holding every phrase of ``match``, nothing written."""
    before = snapshot(cwd)
    code, lines = symsphere(args, cwd, **kw)
    assert code == 1 and len(lines) == 1, lines
    for phrase in match:
        assert phrase in lines[0], lines
    assert snapshot(cwd) == before
    return lines[0]
