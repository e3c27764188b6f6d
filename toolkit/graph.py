"""The filter graph: nodes (id, type, inputs, params), validation, lazy execution, TOML.

Running one filter (check params, resolve them against the first input, check ``requires``
and preconditions, consult the cache, call the wrapper, check outputs) is
:func:`toolkit.execute.run_filter`, imported here. Read this module top to bottom:

1. :class:`Graph` holds nodes; :meth:`Graph.validate` checks everything that can be
   checked before running (types, ports, params, cycles, required attributes).
2. :meth:`Graph.run` executes the ancestors of the targets in topological order, with
   per-node timing and reports, and writes provenance next to every written file.
3. :func:`load` / :meth:`Graph.to_toml` read and write graph script files.
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from toolkit import __version__, registry
from toolkit.errors import GraphError, MeshIOError, did_you_mean
from toolkit.execute import Progress, run_filter
from toolkit.filterspec import FilterSpec
from toolkit.io.atomic import output_run
from toolkit.io.jsonfile import write_json
from toolkit.io.paths import check_outputs
from toolkit.mesh import Mesh
from toolkit.params import Path as PathParam
from toolkit.params import Pct, parse_cli_value

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

# ----------------------------------------------------------------------------- graph
SCHEMA = 1
PROVENANCE_SUFFIX = ".provenance.json"


def provenance_path(path: str) -> str:
    """The provenance sidecar written beside the graph output ``path``."""
    return f"{path}{PROVENANCE_SUFFIX}"


_ID = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_NODE_KEYS = {"id", "type", "inputs", "params"}


@dataclass
class Node:
    """One graph node: an instance ``id`` of filter ``type`` with ``inputs`` and ``params`` as written."""

    id: str
    type: str
    inputs: list[str] = field(default_factory=list)
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class GraphResult:
    """What :meth:`Graph.run` computed: ``outputs[node][port]`` meshes and ``reports[node]``."""

    outputs: dict[str, dict[str, Mesh]]
    reports: dict[str, dict[str, Any]]
    order: list[str]

    def mesh(self, ref: str) -> Mesh:
        node, _, port = ref.partition(".")
        ports = self.outputs[node]
        return ports[port] if port else next(iter(ports.values()))


class Graph:
    """A DAG of filter nodes. Build it in Python or load it from a TOML script.

    >>> g = Graph()
    >>> g.add("scan", "read", path="bunny.obj")
    >>> g.add("sphere", "spherical_parameterize", inputs=["scan"])
    """

    def __init__(self, path: str | None = None) -> None:
        self.nodes: dict[str, Node] = {}
        self.path = path

    # ------------------------------------------------------------------ building
    def add(self, node_id: str, type: str, inputs: list[str] | tuple[str, ...] = (), **params: Any) -> Graph:
        """Add a node; returns the graph so calls can chain."""
        if node_id in self.nodes:
            raise GraphError(f"{self._where()}duplicate node id '{node_id}'")
        self.nodes[node_id] = Node(node_id, type, list(inputs), dict(params))
        return self

    def set(self, node_id: str, param: str, value: Any) -> None:
        """Override one parameter (``--set node.param=value``)."""
        if node_id not in self.nodes:
            raise GraphError(f"{self._where()}--set names unknown node '{node_id}'{did_you_mean(node_id, self.nodes)}")
        self.nodes[node_id].params[param] = value

    def set_from_text(self, item: str) -> None:
        """Apply one ``NODE.PARAM=VALUE`` override; VALUE is read as a TOML scalar, else a string."""
        key, eq, value = item.partition("=")
        node, dot, param = key.partition(".")
        if not eq or not dot:
            raise GraphError(f"--set {item!r}: expected NODE.PARAM=VALUE")
        self.set(node, param, parse_cli_value(value))

    def _where(self, node: Node | None = None) -> str:
        parts = [os.path.basename(self.path)] if self.path else []
        if node is not None:
            parts.append(f"node '{node.id}' ({node.type})")
        return ": ".join(parts) + (": " if parts else "")

    def where(self, node: Node) -> str:
        return self._where(node)[:-2]

    # ---------------------------------------------------------------- validation
    def _source(self, node: Node, ref: str) -> tuple[str, str]:
        src, _, port = ref.partition(".")
        if src not in self.nodes:
            raise GraphError(f"{self._where(node)}input '{ref}' names unknown node '{src}'{did_you_mean(src, self.nodes)}")
        spec = registry.get(self.nodes[src].type, self.where(self.nodes[src]))
        ports = [p.name for p in spec.outputs]
        if not port:
            if len(ports) != 1:
                raise GraphError(
                    f"{self._where(node)}input '{ref}': node '{src}' has outputs {', '.join(ports)}; name one as '{src}.<port>'"
                )
            port = ports[0]
        elif port not in ports:
            raise GraphError(
                f"{self._where(node)}input '{ref}': node '{src}' has no output '{port}'"
                f"{did_you_mean(port, ports)} (outputs: {', '.join(ports)})"
            )
        return src, port

    def order(self, targets: list[str] | None = None) -> list[str]:
        """Topological order of the targets' ancestors (all nodes by default); rejects cycles."""
        state: dict[str, int] = {}
        out: list[str] = []

        def visit(nid: str, stack: list[str]) -> None:
            if state.get(nid) == 2:
                return
            if state.get(nid) == 1:
                cycle = " -> ".join(stack[stack.index(nid) :] + [nid])
                raise GraphError(f"{self._where()}cycle: {cycle}")
            state[nid] = 1
            node = self.nodes[nid]
            for ref in node.inputs:
                visit(self._source(node, ref)[0], stack + [nid])
            state[nid] = 2
            out.append(nid)

        for nid in targets or list(self.nodes):
            if nid not in self.nodes:
                raise GraphError(f"{self._where()}unknown target '{nid}'{did_you_mean(nid, self.nodes)}")
            visit(nid, [])
        return out

    def validate(self) -> dict[str, dict[str, Any]]:
        """Check everything that can be checked before running; return checked params per node.

        Checks: ids, types (with did-you-mean), input arity and ports, cycles, params
        (unknown names, types, bounds) and attributes required but never produced upstream.
        """
        if not self.nodes:
            raise GraphError(f"{self._where()}the graph has no nodes")
        checked: dict[str, dict[str, Any]] = {}
        for node in self.nodes.values():
            if not _ID.match(node.id):
                raise GraphError(f"{self._where()}node id '{node.id}' must be letters, digits, '_' or '-'")
            spec = registry.get(node.type, self.where(node))
            if len(node.inputs) != len(spec.inputs):
                names = ", ".join(p.name for p in spec.inputs) or "none"
                raise GraphError(f"{self._where(node)}takes {len(spec.inputs)} input(s) ({names}), got {len(node.inputs)}")
            for ref in node.inputs:
                self._source(node, ref)
            checked[node.id] = spec.check_params(dict(node.params), self.where(node))
            for p in spec.params:
                if isinstance(checked[node.id][p.name], Pct) and not spec.inputs:
                    raise GraphError(
                        f'{self._where(node)}{p.name} = "{checked[node.id][p.name]}": '
                        "a percentage needs an input mesh; give mesh units"
                    )
        order = self.order()
        available: dict[str, set[str] | None] = {}
        for nid in order:
            node = self.nodes[nid]
            spec = registry.get(node.type)
            upstream: set[str] | None = set()
            for ref in node.inputs:
                src = available[self._source(node, ref)[0]]
                upstream = None if (src is None or upstream is None) else (upstream | src)
            if upstream is not None and node.inputs:
                missing = [a for a in spec.requires if a not in upstream]
                if missing:
                    raise GraphError(
                        f"{self._where(node)}requires attribute(s) {', '.join(missing)} that no upstream node produces"
                    )
            if not spec.inputs:
                available[nid] = None if spec.category == "io" else set(spec.produces)
            elif not spec.carries_attributes:
                available[nid] = set(spec.produces)
            else:
                available[nid] = None if upstream is None else upstream | set(spec.produces)
        self._check_files(checked, force=True, claim=False)
        return checked

    def _check_files(
        self, checked: dict[str, dict[str, Any]], force: bool, owned: Callable[[str], bool] | None = None, claim: bool = True
    ) -> None:
        """No write (nor its provenance sidecar) replaces a file the graph reads or the graph file; none
        exists unless ``force`` (or ``owned`` says symsphere wrote it); inside an output run each is locked."""
        reads, writes = self.files(checked)
        outputs: dict[str, str] = {}
        for nid, name, path in writes:
            label = f"{self._where(self.nodes[nid])}{name} ="
            outputs[label] = path
            outputs[f"{self._where(self.nodes[nid])}{name}'s provenance"] = provenance_path(path)
        check_outputs(
            outputs, [path for _, _, path in reads] + ([self.path] if self.path else []), force=force, owned=owned, claim=claim
        )

    def base_dir(self) -> str:
        """The folder relative paths are resolved against: the graph file's, else the working directory."""
        return os.path.dirname(os.path.abspath(self.path)) if self.path else os.getcwd()

    def files(
        self, checked: dict[str, dict[str, Any]] | None = None
    ) -> tuple[list[tuple[str, str, str]], list[tuple[str, str, str]]]:
        """``(reads, writes)``: the ``(node, parameter, absolute path)`` of every file the graph reads and writes.

        A read is a ``Path`` parameter of a node without inputs (``read``, ``geometry_image_read``);
        a write is a parameter the filter declares in ``writes``.
        """
        checked = self.validate_params() if checked is None else checked
        reads: list[tuple[str, str, str]] = []
        writes: list[tuple[str, str, str]] = []
        for nid in checked:
            node = self.nodes[nid]
            spec = registry.get(node.type)
            for param in spec.params:
                value = checked[nid][param.name]
                if not isinstance(param, PathParam) or not value:
                    continue
                path = os.path.normpath(os.path.join(self.base_dir(), value))
                if param.name in spec.writes:
                    writes.append((nid, param.name, path))
                elif not spec.inputs:
                    reads.append((nid, param.name, path))
        return reads, writes

    def validate_params(self) -> dict[str, dict[str, Any]]:
        """Checked params per node (types and bounds only)."""
        return {
            nid: registry.get(n.type, self.where(n)).check_params(dict(n.params), self.where(n)) for nid, n in self.nodes.items()
        }

    # ------------------------------------------------------------------- running
    def run(
        self,
        targets: list[str] | None = None,
        *,
        progress: bool | Progress = False,
        force: bool = False,
        cache: Any = None,
        owned: Callable[[str], bool] | None = None,
    ) -> GraphResult:
        """Validate, then run the targets' ancestors in order; write provenance beside written files.

        ``force`` lets writer nodes replace existing files; ``owned(path)`` names existing files
        symsphere wrote that may be replaced without it; ``cache`` (a :class:`toolkit.cache.Cache`)
        reuses results of nodes whose filter, version, params and inputs are unchanged. All or
        nothing: every file is renamed into place only when the whole graph succeeded.
        """
        with output_run():
            return self._run(targets, progress, force, cache, owned)

    def _run(
        self, targets: list[str] | None, progress: bool | Progress, force: bool, cache: Any, owned: Callable[[str], bool] | None
    ) -> GraphResult:
        checked = self.validate()
        order = self.order(targets)
        self._check_files({nid: checked[nid] for nid in order}, force, owned)
        base_dir = self.base_dir()
        outputs: dict[str, dict[str, Mesh]] = {}
        reports: dict[str, dict[str, Any]] = {}
        for k, nid in enumerate(order):
            node = self.nodes[nid]
            spec = registry.get(node.type)
            inputs = [outputs[s][p] for s, p in (self._source(node, ref) for ref in node.inputs)]
            params = dict(checked[nid])
            if force and "force" in spec.param_names:
                params["force"] = True
            if progress is True:
                print(f"[{k + 1}/{len(order)}] {nid} ({node.type}) ...", file=sys.stderr, end="", flush=True)
            callback = progress if callable(progress) else None
            try:
                out, report = run_filter(
                    spec, inputs, params, where=self.where(node), base_dir=base_dir, progress=callback, checked=True, cache=cache
                )
            except BaseException:
                if progress is True:  # end the progress line, so the error is a line of its own
                    print(" failed", file=sys.stderr, flush=True)
                raise
            if progress is True:
                print(" cached" if report.get("cached") else f" {report['run_seconds']:.2f} s", file=sys.stderr, flush=True)
            outputs[nid] = out if isinstance(out, dict) else {spec.outputs[0].name: out}
            report["type"] = f"{spec.id}@{spec.version}"
            report["input_fingerprints"] = [m.fingerprint for m in inputs]
            reports[nid] = report
            for pname in spec.writes:
                target = report["resolved_params"].get(pname)
                if target:
                    self._write_provenance(target, node, spec, report)
        return GraphResult(outputs, reports, order)

    def _write_provenance(self, target: str, node: Node, spec: FilterSpec, report: dict[str, Any]) -> None:
        record = {
            "output": os.path.abspath(target),
            "node": node.id,
            "type": f"{spec.id}@{spec.version}",
            "symsphere": __version__,
            "params": report["written_params"],
            "resolved": report["resolved_params"],
            "input_fingerprints": report["input_fingerprints"],
            "graph_file": os.path.abspath(self.path) if self.path else None,
            "graph": self.to_toml(),
        }
        write_json(provenance_path(target), record)

    # ---------------------------------------------------------------------- TOML
    @classmethod
    def loads(cls, text: str, path: str | None = None) -> Graph:
        g = cls(path)
        where = f"{os.path.basename(path)}: " if path else ""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise GraphError(f"{where}invalid TOML: {exc}") from None
        unknown = set(data) - {"schema", "node"}
        if unknown:
            key = sorted(unknown)[0]
            raise GraphError(f"{where}unknown top-level key '{key}'{did_you_mean(key, ['schema', 'node'])}")
        schema = data.get("schema", SCHEMA)
        if schema != SCHEMA:
            raise GraphError(f"{where}schema = {schema!r}: this symsphere reads graph schema {SCHEMA}")
        nodes = data.get("node", [])
        if not isinstance(nodes, list):
            raise GraphError(f"{where}'node' must be an array of tables ([[node]])")
        for i, entry in enumerate(nodes):
            bad = set(entry) - _NODE_KEYS
            label = f"node #{i + 1}" + (f" '{entry['id']}'" if "id" in entry else "")
            if bad:
                key = sorted(bad)[0]
                raise GraphError(
                    f"{where}{label}: unknown key '{key}'{did_you_mean(key, _NODE_KEYS)} (parameters go in params = {{...}})"
                )
            for req in ("id", "type"):
                if not isinstance(entry.get(req), str):
                    raise GraphError(f"{where}{label}: missing or non-string '{req}'")
            inputs = entry.get("inputs", [])
            if isinstance(inputs, str):
                inputs = [inputs]
            if not isinstance(inputs, list) or not all(isinstance(x, str) for x in inputs):
                raise GraphError(f"{where}{label}: 'inputs' must be a list of node ids")
            params = entry.get("params", {})
            if not isinstance(params, dict):
                raise GraphError(f"{where}{label}: 'params' must be a table")
            if "force" in params:
                raise GraphError(
                    f"{where}{label}: force = {_toml_value(params['force'])}: a graph file cannot "
                    "allow itself to replace files; pass --force on the command line"
                )
            g.add(entry["id"], entry["type"], inputs, **params)
        return g

    @classmethod
    def load(cls, path: str) -> Graph:
        from toolkit.io import regular_file

        try:
            with open(regular_file(path), encoding="utf-8") as fh:
                text = fh.read()
        except MeshIOError as exc:  # not a regular file: never opened
            raise GraphError(str(exc)) from None
        except OSError as exc:
            raise GraphError(f"{path}: cannot read graph file: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise GraphError(
                f"{path}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); graph files are UTF-8 TOML"
            ) from None
        return cls.loads(text, path)

    def to_toml(self) -> str:
        lines = [f"schema = {SCHEMA}", ""]
        for node in self.nodes.values():
            lines += ["[[node]]", f"id = {_toml_value(node.id)}", f"type = {_toml_value(node.type)}"]
            if node.inputs:
                lines.append(f"inputs = {_toml_value(node.inputs)}")
            if any(k != "force" for k in node.params):
                lines.append("[node.params]")
                lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in node.params.items() if k != "force"]
            lines.append("")
        return "\n".join(lines)


def _toml_key(key: str) -> str:
    return key if re.match(r"^[A-Za-z0-9_\-]+$", key) else json.dumps(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, Pct):
        return json.dumps(str(value))
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, os.PathLike):
        return json.dumps(os.fspath(value))
    raise GraphError(f"cannot write {type(value).__name__} value {value!r} to TOML")


def load(path: str) -> Graph:
    """Load a graph script file."""
    return Graph.load(path)
