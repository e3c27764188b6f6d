"""The inputs of a batch and the graph bound to each: files, globs and folders expanded, one output folder per input."""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable, Sequence

from toolkit.app.batch.summary import SUMMARY_NAME
from toolkit.errors import GraphError, SymsphereError
from toolkit.graph import Graph
from toolkit.io.locks import LOCK_SUFFIX

__all__ = ["expand_inputs", "input_node_id", "bind_graph"]


def expand_inputs(items: str | os.PathLike | Iterable[str | os.PathLike]) -> list[str]:
    """Absolute paths of the mesh files named by ``items`` (files, globs, folders), sorted, unique.

    A folder gives the files directly inside it whose extension is readable; a glob gives
    what it matches (folders among the matches expand the same way). An item that names
    nothing raises :class:`SymsphereError`.
    """
    from toolkit.io import readable_extensions, regular_file

    if isinstance(items, (str, os.PathLike)):
        items = [items]
    exts = readable_extensions()
    out: list[str] = []

    def from_folder(folder: str) -> list[str]:
        names = sorted(os.listdir(folder))
        return [
            os.path.join(folder, n)
            for n in names
            if os.path.splitext(n)[1].lower() in exts and os.path.isfile(os.path.join(folder, n))
        ]

    for item in items:
        item = os.fspath(item)
        if os.path.isdir(item):
            found = from_folder(item)
            if not found:
                raise SymsphereError(f"{item}: folder holds no mesh files ({', '.join(exts)})")
        elif os.path.exists(item) and not glob.has_magic(item):
            found = [regular_file(item)]
        elif glob.has_magic(item):
            found = []
            for match in sorted(glob.glob(item)):
                found += from_folder(match) if os.path.isdir(match) else [regular_file(match)]
            if not found:
                raise SymsphereError(f"{item}: the pattern matches no files")
        else:
            raise SymsphereError(f"{item}: no such file or folder")
        out += [os.path.abspath(p) for p in found]
    unique = list(dict.fromkeys(out))
    if not unique:
        raise SymsphereError("batch: no input meshes given")
    return unique


def _names(inputs: Sequence[str]) -> list[str]:
    """Output folder name per input: the stem, or ``<stem>_<ext>`` where stems collide."""
    stems = [os.path.splitext(os.path.basename(p))[0] for p in inputs]
    names = []
    for path, stem in zip(inputs, stems):
        if stems.count(stem) > 1:
            stem = f"{stem}_{os.path.splitext(path)[1].lstrip('.').lower()}"
        names.append(stem)
    seen: dict[str, str] = {}
    reserved = {f"{SUMMARY_NAME}.csv", f"{SUMMARY_NAME}.json"}
    for path, name in zip(inputs, names):
        if name in reserved or name.endswith(LOCK_SUFFIX):
            raise SymsphereError(
                f"batch: input {path} would write to folder '{name}', which is the batch summary's name; rename it"
            )
        if name in seen:
            raise SymsphereError(f"batch: inputs {seen[name]} and {path} would both write to folder '{name}'; rename one")
        seen[name] = path
    return names


def input_node_id(graph, input_node: str | None = None) -> str:
    """The node that receives each input: ``input_node``, or the graph's only ``read`` node."""
    where = f"{os.path.basename(graph.path)}: " if graph.path else ""
    if input_node is not None:
        if input_node not in graph.nodes:
            from toolkit.errors import did_you_mean

            raise GraphError(f"{where}--input-node names unknown node '{input_node}'{did_you_mean(input_node, graph.nodes)}")
        from toolkit import registry

        spec = registry.get(graph.nodes[input_node].type)
        if "path" not in spec.param_names or spec.inputs:
            raise GraphError(f"{where}--input-node '{input_node}' ({spec.id}) is not a reader with a 'path' parameter")
        return input_node
    reads = [n.id for n in graph.nodes.values() if n.type == "read"]
    if len(reads) != 1:
        found = f"{len(reads)} ({', '.join(reads)})" if reads else "none"
        raise GraphError(
            f"{where}batch needs exactly one node of type 'read' to bind inputs to, found {found}; name one with --input-node ID"
        )
    return reads[0]


def _written_params(graph) -> list[tuple[str, str, str]]:
    """``(node id, param, basename)`` of every file the graph writes (params a filter declares in ``writes``).

    Unset / empty optional paths (e.g. ``geometry_image`` without ``path``) write nothing.
    """
    from toolkit import registry

    where = f"{os.path.basename(graph.path)}: " if graph.path else ""
    found: list[tuple[str, str, str]] = []
    seen: dict[str, str] = {}
    for node in graph.nodes.values():
        spec = registry.get(node.type)
        for pname in spec.writes:
            value = node.params.get(pname, next((p.default for p in spec.params if p.name == pname), None))
            if not value:
                continue
            base = os.path.basename(os.fspath(value))
            if base in seen:
                raise GraphError(
                    f"{where}nodes '{seen[base]}' and '{node.id}' both write '{base}'; "
                    "batch names outputs by basename, so give them different file names"
                )
            seen[base] = node.id
            found.append((node.id, pname, base))
    return found


def bind_graph(graph, input_path: str, folder: str, input_node: str | None = None):
    """A copy of ``graph`` reading ``input_path`` and writing into ``folder``; returns ``(graph, outputs)``.

    Every file-writing parameter (``write``'s ``path``, and those of other filters that
    declare ``writes``) becomes ``folder/<basename of the path written in the graph>``;
    ``outputs`` maps ``node`` (or ``node.param`` for a second written parameter) to it.
    """
    bound = Graph(graph.path)
    for node in graph.nodes.values():
        bound.add(node.id, node.type, list(node.inputs), **dict(node.params))
    bound.set(input_node_id(graph, input_node), "path", os.path.abspath(input_path))
    outputs: dict[str, str] = {}
    for nid, pname, base in _written_params(graph):
        key = nid if nid not in outputs else f"{nid}.{pname}"
        outputs[key] = os.path.abspath(os.path.join(folder, base))
        bound.set(nid, pname, outputs[key])
    return bound, outputs
