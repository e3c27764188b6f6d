"""Our own pass over an OFF file: header counts, vertex records, face records, and their checks.

OFF is read record by record, one record per non-empty line (``#`` starts a comment), as
MeshLab reads it. The header's counts are checked against the records the file really has
before anything is allocated; each vertex record must start with three finite
coordinates, each face record must be ``k i1 .. ik`` with ``k >= 3`` and every index in
``0..n-1``. A violation is one :class:`MeshIOError` naming the record, its line and how many
records are bad.
"""

from __future__ import annotations

import re

import numpy as np

from toolkit.errors import MeshIOError
from toolkit.io.text import Scan, Tokens, nonfinite_rows, parse_spans, plural, raise_bad_number, record_spans, tokenize, verb

__all__ = ["scan_off"]

_KEYWORD = re.compile(r"(ST)?C?N?(4)?(n)?OFF")


def scan_off(raw: bytes, path: str) -> Scan | None:
    """Scan OFF bytes; None for the variants we do not parse (binary, 4-D, n-D OFF)."""
    tok = tokenize(raw)
    if len(tok) == 0:
        raise MeshIOError(f"{path}: no OFF data (only blank lines and comments)")
    keyword = tok.text(0)
    match = _KEYWORD.fullmatch(keyword)
    if not match:
        raise MeshIOError(
            f"{path}: line {int(tok.record_line[0]) + 1}: first word = '{keyword[:40]}': must be OFF "
            "(or COFF, NOFF, STOFF, ...); not an OFF file"
        )
    if match.group(2) or match.group(3) or (len(tok) > 1 and tok.text(1).upper() == "BINARY"):
        return None
    n_v, n_f, body = _header(tok, path)
    first, length = tok.record_first, tok.record_len
    n_records = len(first) - body
    if n_records < n_v + n_f:
        raise MeshIOError(
            f"{path}: header declares {plural(n_v, 'vertex', 'vertices')} and "
            f"{plural(n_f, 'face')} = {n_v + n_f} records, the file has {n_records} after the header; "
            "it is truncated or the counts are wrong"
        )
    vrec = np.arange(body, body + n_v)
    frec = np.arange(body + n_v, body + n_v + n_f)
    plain = {"OFF": 3, "NOFF": 6}.get(keyword, 0)  # values per vertex when there are only positions (and normals)
    vertices, simple_v = _vertices(tok, first, length, vrec, plain, path)
    n_triangles, faces, simple_f = _faces(tok, first, length, frec, n_v, path)
    return Scan(vertices, faces, n_triangles, simple=simple_v and simple_f)


def _header(tok: Tokens, path: str) -> tuple[int, int, int]:
    """``(n_vertices, n_faces, index of the first body record)``; counts may follow OFF on its line."""
    first, length = tok.record_first, tok.record_len
    if length[0] > 1:
        words, body = [tok.text(i) for i in range(1, min(length[0], 4))], 1
    elif len(first) > 1:
        words, body = [tok.text(first[1] + i) for i in range(min(length[1], 3))], 2
    else:
        words, body = [], 1
    try:
        counts = [int(w) for w in words[:2]]
        if len(counts) < 2 or min(counts) < 0:
            raise ValueError
    except ValueError:
        line = int(tok.record_line[min(body - 1, len(first) - 1)]) + 1
        raise MeshIOError(
            f"{path}: line {line}: header counts = '{' '.join(words)[:60]}': must be "
            "'n_vertices n_faces n_edges' (non-negative integers)"
        ) from None
    return counts[0], counts[1], body


def _values(tok: Tokens, rec, path: str, what: str) -> np.ndarray:
    """Every number of the consecutive records ``rec``, in order."""
    values = parse_spans(tok.buf, *record_spans(tok, rec))
    if values is None or len(values) != tok.record_len[rec].sum():
        tokens = np.arange(tok.record_first[rec[0]], tok.record_first[rec[-1]] + tok.record_len[rec[-1]])
        raise_bad_number(tok, tokens, integer=False, where=path, what=what)
    return values


def _line(tok: Tokens, first, record: int) -> int:
    return int(tok.record_line[record]) + 1


def _vertices(tok, first, length, rec, plain: int, path: str) -> tuple[np.ndarray, bool]:
    if len(rec) == 0:
        return np.zeros((0, 3)), plain > 0
    counts = length[rec]
    short = np.flatnonzero(counts < 3)
    if len(short):
        i = int(short[0])
        raise MeshIOError(
            f"{path}: line {_line(tok, first, rec[i])}: vertex {i} has "
            f"{plural(int(counts[i]), 'value')}, needs at least 3 (x y z); {len(short)} of "
            f"{plural(len(rec), 'vertex', 'vertices')} {verb(len(short))} short"
        )
    values = _values(tok, rec, path, "vertex value")
    offset = np.cumsum(counts) - counts
    vertices = values[offset[:, None] + np.arange(3)]
    found = nonfinite_rows(vertices)
    if found:
        (bad, value), i = found, int(found[0][0])
        raise MeshIOError(
            f"{path}: line {_line(tok, first, rec[i])}: vertex {i} coordinate = {value}: coordinates "
            f"must be finite; {len(bad)} of {plural(len(rec), 'vertex', 'vertices')} "
            f"{verb(len(bad))} non-finite"
        )
    return vertices, plain > 0 and bool((counts == plain).all())


def _faces(tok, first, length, rec, n_vertices: int, path: str) -> tuple[int, np.ndarray | None, bool]:
    if len(rec) == 0:
        return 0, np.zeros((0, 3), np.int64), True
    counts = length[rec]
    values = _values(tok, rec, path, "face value")
    offset = np.cumsum(counts) - counts
    k = values[offset]
    whole = np.isfinite(k) & (k >= 3) & (k == np.floor(k))
    bad_k = ~whole | (k + 1 > counts)
    if bad_k.any():
        bad = np.flatnonzero(bad_k)
        i = int(bad[0])
        what = (
            f"corner count = {k[i]:g}: must be an integer >= 3"
            if not whole[i]
            else f"declares {int(k[i])} corners but has {plural(int(counts[i]) - 1, 'index', 'indices')}"
        )
        raise MeshIOError(
            f"{path}: line {_line(tok, first, rec[i])}: face {i} {what}; {len(bad)} of "
            f"{plural(len(rec), 'face')} {verb(len(bad))} malformed "
            "(a face record is 'k i1 .. ik' on one line)"
        )
    k = k.astype(np.int64)
    total = int(k.sum())
    start = np.repeat(offset + 1 - (np.cumsum(k) - k), k)
    index = values[start + np.arange(total)]
    face_of_corner = np.repeat(np.arange(len(rec)), k)
    bad_corner = (index < 0) | (index >= n_vertices) | (index != np.floor(index))
    if bad_corner.any():
        c = int(np.flatnonzero(bad_corner)[0])
        i = int(face_of_corner[c])
        n_bad = len(np.unique(face_of_corner[bad_corner]))
        raise MeshIOError(
            f"{path}: line {_line(tok, first, rec[i])}: face {i} vertex index = {index[c]:g}: must be "
            f"an integer in 0..{n_vertices - 1}; {n_bad} of {plural(len(rec), 'face')} "
            f"{verb(n_bad, 'has', 'have')} bad indices"
        )
    index = index.astype(np.int64)
    n_triangles = int((k - 2).sum())
    triangles = bool((k == 3).all())
    faces = index.reshape(-1, 3) if triangles else None
    return n_triangles, faces, triangles and bool((counts == 4).all())
