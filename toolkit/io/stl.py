"""STL reader (binary and ASCII) in numpy: a triangle soup, three vertices per triangle, in file order.

Nothing is merged (as MeshLab's reader with ``unify_vertices=False``): vertex ``3 t + c`` is
corner ``c`` of triangle ``t``. A binary file's triangle count is checked against the file
size before anything is allocated; a coordinate that is not finite is an error naming the
triangle and how many are bad. Coordinates are float32, as the format defines them (ASCII
ones are rounded to float32, as MeshLab does). Normals and attribute bytes are ignored.
"""

from __future__ import annotations

import numpy as np

from toolkit.errors import MeshIOError
from toolkit.io.text import nonfinite_rows, parse_spans, plural, raise_bad_number, tokenize, verb
from toolkit.mesh import Mesh

__all__ = ["read_stl"]

_HEADER = 84  # 80-byte header + uint32 triangle count
_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])


def read_stl(raw: bytes, path: str) -> Mesh:
    """Read STL bytes; binary when the size matches the header's count, else ASCII (``solid ...``)."""
    declared = int(np.frombuffer(raw, "<u4", 1, 80)[0]) if len(raw) >= _HEADER else None
    if declared is not None and len(raw) == _HEADER + _RECORD.itemsize * declared:
        return _binary(raw, declared, path)
    head = raw[:4096]
    if head.lstrip()[:5].lower() == b"solid" and b"\0" not in head:  # binary headers may start with "solid" too
        return _ascii(raw, path)
    if declared is None:
        raise MeshIOError(
            f"{path}: {len(raw)} bytes: too short for a binary STL (84-byte header) and not an ASCII STL (no 'solid')"
        )
    need = _HEADER + _RECORD.itemsize * declared
    raise MeshIOError(
        f"{path}: binary STL header declares {plural(declared, 'triangle')} = {need} bytes, "
        f"the file has {len(raw)}; it is truncated or not an STL file"
    )


def _binary(raw: bytes, n: int, path: str) -> Mesh:
    records = np.frombuffer(raw, _RECORD, n, _HEADER)
    vertices = records["corners"].reshape(-1, 3).astype(np.float64)
    _check_finite(vertices, path)
    return Mesh(vertices, np.arange(3 * n, dtype=np.int64).reshape(-1, 3))


def _ascii(raw: bytes, path: str) -> Mesh:
    tok = tokenize(raw, comment=None)
    every = np.arange(len(tok))
    vertex = np.flatnonzero(tok.equals(every, b"vertex", fold_case=True))
    facets = np.flatnonzero(tok.equals(every, b"facet", fold_case=True))
    if len(vertex) == 0 and len(facets) == 0:
        raise MeshIOError(f"{path}: ASCII STL without any 'facet' / 'vertex' record; empty or not an STL file")
    if len(vertex) and vertex[-1] + 3 >= len(tok):
        raise MeshIOError(f"{path}: line {int(tok.line[vertex[-1]]) + 1}: 'vertex' needs 3 coordinates; the file is truncated")
    # Every facet holds exactly three vertices: count the vertex keywords between facet keywords.
    per_facet = np.diff(np.searchsorted(vertex, np.append(facets, len(tok))))
    lead = int(np.searchsorted(vertex, facets[0])) if len(facets) else len(vertex)
    wrong = np.flatnonzero(per_facet != 3)
    if lead or len(wrong):
        at = int(tok.line[vertex[0]]) + 1 if lead else int(tok.line[facets[wrong[0]]]) + 1
        what = (
            f"{plural(lead, 'vertex', 'vertices')} before the first facet"
            if lead
            else f"facet {int(wrong[0])} has {plural(int(per_facet[wrong[0]]), 'vertex', 'vertices')}, needs 3"
        )
        n_bad = len(wrong) + bool(lead)
        raise MeshIOError(f"{path}: line {at}: {what}; {n_bad} of {plural(len(facets), 'facet')} {verb(n_bad)} malformed")
    values = parse_spans(tok.buf, tok.starts[vertex + 1], tok.ends[vertex + 3])
    if values is None or len(values) != 3 * len(vertex):
        coords = (vertex[:, None] + np.arange(1, 4)).ravel()
        raise_bad_number(tok, coords, integer=False, where=path, what="vertex coordinate")
    values = values.reshape(-1, 3)
    with np.errstate(over="ignore"):  # beyond float32 range becomes inf, reported below
        vertices = values.astype(np.float32).astype(np.float64)  # STL's data model, binary or ASCII
    _check_finite(vertices, path)
    return Mesh(vertices, np.arange(len(vertices), dtype=np.int64).reshape(-1, 3))


def _check_finite(vertices: np.ndarray, path: str) -> None:
    found = nonfinite_rows(vertices.reshape(-1, 9))  # one row per triangle
    if found:
        (bad, value), t = found, int(found[0][0])
        n = len(vertices) // 3
        raise MeshIOError(
            f"{path}: triangle {t} coordinate = {value}: coordinates must be finite; {len(bad)} of "
            f"{plural(n, 'triangle')} {verb(len(bad), 'has', 'have')} non-finite corners"
        )
