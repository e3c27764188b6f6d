"""Resuming a batch: the per-input sidecar, the up-to-date check, and what a stopped run left behind.

After an input finishes, its worker writes ``OUTDIR/<stem>/.batch.json`` last (input sha256,
graph text, symsphere version, outputs, measures); :func:`is_up_to_date` accepts an input only
when that sidecar matches and every output sits beside a provenance record of the same bound
graph. :func:`check_tasks` checks everything a batch will write before any input runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
from collections.abc import Sequence
from typing import Any

from toolkit.app.batch.inputs import bind_graph
from toolkit.app.batch.summary import BATCH_SCHEMA, SUMMARY_NAME
from toolkit.errors import SymsphereError
from toolkit.io.locks import OutputLock

__all__ = ["SIDECAR", "sha256_file", "is_up_to_date", "written_by_symsphere", "check_tasks"]


SIDECAR = ".batch.json"


# Temporary files left by a killed writer: atomic_path's ".<base>.<rand>.tmp<ext>" (every
# writer here goes through it: outputs, provenance, the sidecar), and the names earlier
# versions used for provenance ("<out>.provenance.json.tmp<pid>") and the sidecar
# (".batch.json.tmp..."), still cleaned out of folders such a version left.
_TEMP = re.compile(r"^\..*\.tmp[^/]*$|\.provenance\.json\.tmp\d+$|^\.batch\.json\.tmp")


def sha256_file(path: str, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def _read_json(path: str) -> Any:
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def is_up_to_date(
    folder: str, *, input_sha256: str, graph_text: str, bound_text: str, outputs: dict[str, str]
) -> dict[str, Any] | None:
    """The sidecar record of a finished input when everything still matches, else ``None``.

    Matches means: the sidecar says done, with the same input sha256, graph text, symsphere
    version and outputs; and every output exists beside a provenance file recording the
    same bound graph and symsphere version.
    """
    from toolkit import __version__

    side = _read_json(os.path.join(folder, SIDECAR))
    if not isinstance(side, dict):
        return None
    if (
        side.get("schema") != BATCH_SCHEMA
        or side.get("status") != "done"
        or side.get("input_sha256") != input_sha256
        or side.get("graph") != graph_text
        or side.get("symsphere") != __version__
        or side.get("outputs") != outputs
    ):
        return None
    for path in outputs.values():
        prov = _read_json(f"{path}.provenance.json")
        if not os.path.isfile(path) or not isinstance(prov, dict):
            return None
        if prov.get("graph") != bound_text or prov.get("symsphere") != __version__ or prov.get("output") != path:
            return None
    return side


def _clean_temps(folder: str) -> None:
    for name in os.listdir(folder):
        if _TEMP.search(name):
            try:
                os.unlink(os.path.join(folder, name))
            except OSError:
                pass


def _tidy(folder: str) -> None:
    """After a failed input: remove what a stopped worker left (temporary files, its locks) and the folder if
    that leaves it empty; outputs of an earlier run stay."""
    if not os.path.isdir(folder):
        return
    _clean_temps(folder)
    OutputLock.remove_stale(folder)
    with contextlib.suppress(OSError):
        os.rmdir(folder)


def written_by_symsphere(path: str) -> bool:
    """True for an existing file a symsphere batch or graph wrote at ``path``: a batch sidecar or summary, a
    provenance record naming its output, or an output beside such a record."""
    from toolkit.graph import PROVENANCE_SUFFIX, provenance_path

    name = os.path.basename(path)
    if name == SIDECAR or name == f"{SUMMARY_NAME}.json":
        data = _read_json(path)
        return isinstance(data, dict) and data.get("schema") == BATCH_SCHEMA and "symsphere" in data
    if name == f"{SUMMARY_NAME}.csv":
        try:
            with open(path, encoding="utf-8", newline="") as fh:
                return fh.readline().startswith("input,name,status,message,seconds")
        except (OSError, ValueError):
            return False
    if path.endswith(PROVENANCE_SUFFIX):
        data = _read_json(path)
        return isinstance(data, dict) and data.get("output") == path[: -len(PROVENANCE_SUFFIX)]
    data = _read_json(provenance_path(path))
    return isinstance(data, dict) and data.get("output") == path


def check_tasks(graph, tasks: Sequence[Any], outdir: str, force: bool) -> None:
    """Everything the batch will write (``tasks``: one :class:`~toolkit.app.batch.task.BatchTask` per input), checked
    before any input runs (one line, nothing written).

    No output (nor its provenance, nor a sidecar or the summary) may be an input or the graph
    file; an existing one must be a regular file that a symsphere batch wrote, unless ``force``;
    every input's folder must be a folder (or absent); names must fit the file system.
    """
    from toolkit.graph import provenance_path
    from toolkit.io.paths import check_outputs

    inputs = [t.input for t in tasks] + ([graph.path] if graph.path else [])
    outputs: dict[str, str] = {
        "summary": os.path.join(outdir, f"{SUMMARY_NAME}.json"),
        "summary CSV": os.path.join(outdir, f"{SUMMARY_NAME}.csv"),
    }
    for t in tasks:
        if os.path.lexists(t.folder) and not os.path.isdir(t.folder):
            raise SymsphereError(f"batch: {t.folder} (the folder of input {t.input}) exists and is not a folder")
        _, written = bind_graph(graph, t.input, t.folder, t.input_node)
        outputs[f"{t.name}: sidecar"] = os.path.join(t.folder, SIDECAR)
        for key, path in written.items():
            outputs[f"{t.name}: {key} ="] = path
            outputs[f"{t.name}: {key}'s provenance"] = provenance_path(path)
    check_outputs(outputs, inputs, force=force, owned=written_by_symsphere, claim=False)
