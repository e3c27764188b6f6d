"""Our own pass over a Wavefront OBJ file: vertex positions, face corners, and their checks.

Every ``v`` line must hold three finite coordinates and every ``f`` corner a vertex index in
``1..n`` (or ``-1..-k``, counting back from the last ``v`` line above it, as the format
says); anything else is a one-line :class:`MeshIOError` naming the line and how many
records are bad, so no reader can silently drop a vertex or a face. Texture and normal
indices (the ``3/2`` of ``7/3/2``) are not read: symsphere does not use them.
"""

from __future__ import annotations

import numpy as np

from toolkit.errors import MeshIOError
from toolkit.io.text import (
    Scan,
    Tokens,
    leading_integers,
    nonfinite_rows,
    parse_spans,
    plural,
    raise_bad_number,
    record_spans,
    tokenize,
    verb,
)

__all__ = ["scan_obj"]


def scan_obj(raw: bytes, path: str) -> Scan:
    """Scan OBJ bytes; ``Scan.simple`` when every ``v`` has exactly 3 numbers and every ``f`` 3 corners."""
    tok = tokenize(raw)
    is_v, is_f = _keywords(tok)
    work = tok.buf.copy()
    work[tok.starts[tok.record_first[is_v]]] = 32  # blanked keywords: a run of v lines is plain numbers
    vertices, simple_v = _vertices(tok, work, is_v, path)
    n_triangles, faces = _faces(tok, is_v, is_f, len(vertices), path)
    return Scan(vertices, faces, n_triangles, simple=simple_v and faces is not None)


def _keywords(tok: Tokens) -> tuple[np.ndarray, np.ndarray]:
    """Per record: is it a ``v`` line, is it an ``f`` line."""
    start = tok.starts[tok.record_first]
    one = (tok.ends[tok.record_first] - start) == 1
    key = tok.buf[start]
    return one & (key == ord("v")), one & (key == ord("f"))


def _numeric_tokens(tok: Tokens, records: np.ndarray) -> np.ndarray:
    """Token indices of ``records`` without their keyword (for the error path)."""
    first, length = tok.record_first[records], tok.record_len[records] - 1
    return np.repeat(first + 1 - (np.cumsum(length) - length), length) + np.arange(int(length.sum()))


def _vertices(tok: Tokens, work, is_v, path: str) -> tuple[np.ndarray, bool]:
    rec = np.flatnonzero(is_v)
    if len(rec) == 0:
        return np.zeros((0, 3)), True
    counts = tok.record_len[rec] - 1
    short = np.flatnonzero(counts < 3)
    if len(short):
        i = int(short[0])
        raise MeshIOError(
            f"{path}: line {int(tok.record_line[rec[i]]) + 1}: vertex {i + 1} has "
            f"{plural(int(counts[i]), 'coordinate')}, needs 3 (x y z); {len(short)} of "
            f"{plural(len(rec), 'vertex', 'vertices')} {verb(len(short))} short"
        )
    values = parse_spans(work, *record_spans(tok, rec))
    if values is None or len(values) != counts.sum():
        raise_bad_number(tok, _numeric_tokens(tok, rec), integer=False, where=path, what="vertex coordinate")
    offset = np.cumsum(counts) - counts
    vertices = values[offset[:, None] + np.arange(3)]
    found = nonfinite_rows(vertices)
    if found:
        (bad, value), i = found, int(found[0][0])
        raise MeshIOError(
            f"{path}: line {int(tok.record_line[rec[i]]) + 1}: vertex {i + 1} coordinate = {value}: "
            f"coordinates must be finite; {len(bad)} of {plural(len(rec), 'vertex', 'vertices')} "
            f"{verb(len(bad))} non-finite"
        )
    return vertices, bool((counts == 3).all())


def _faces(tok: Tokens, is_v, is_f, n_vertices: int, path: str) -> tuple[int, np.ndarray | None]:
    rec = np.flatnonzero(is_f)
    if len(rec) == 0:
        return 0, np.zeros((0, 3), np.int64)
    corners = tok.record_len[rec] - 1
    short = np.flatnonzero(corners < 3)
    if len(short):
        i = int(short[0])
        raise MeshIOError(
            f"{path}: line {int(tok.record_line[rec[i]]) + 1}: face has "
            f"{plural(int(corners[i]), 'corner')}, needs at least 3; {len(short)} of "
            f"{plural(len(rec), 'face')} {verb(len(short))} short"
        )
    corner = _numeric_tokens(tok, rec)
    index, ok = leading_integers(tok.buf, tok.starts[corner], tok.ends[corner], stop=ord("/"))
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        raise MeshIOError(
            f"{path}: line {int(tok.line[corner[k]]) + 1}: face corner = '{tok.text(corner[k])[:40]}': "
            "must start with an integer vertex index (v, v/vt, v//vn or v/vt/vn)"
        )
    # A negative index counts back from the last vertex defined above the face's line.
    face_of_corner = np.repeat(np.arange(len(rec)), corners)
    defined_before = (np.cumsum(is_v) - is_v)[rec][face_of_corner]
    resolved = np.where(index > 0, index - 1, defined_before + index)
    bad_corner = (index == 0) | (resolved < 0) | (resolved >= n_vertices)
    if bad_corner.any():
        bad_faces = np.unique(face_of_corner[bad_corner])
        k = int(np.flatnonzero(bad_corner)[0])
        back = int(defined_before[k])
        rule = f"must be in 1..{n_vertices}" + (f" or -1..-{back} (counting back)" if back else "")
        hint = ". The file looks 0-based; OBJ indices start at 1" if (index == 0).any() else ""
        raise MeshIOError(
            f"{path}: line {int(tok.line[corner[k]]) + 1}: face vertex index = {int(index[k])}: "
            f"{rule}; {len(bad_faces)} of {plural(len(rec), 'face')} {verb(len(bad_faces), 'has', 'have')} "
            f"bad indices{hint}"
        )
    n_triangles = int((corners - 2).sum())
    faces = resolved.reshape(-1, 3) if (corners == 3).all() else None
    return n_triangles, faces
