"""Vectorised tokenising of text mesh files (OBJ, OFF, ASCII STL), for our own checks and reads.

A file is split into whitespace-separated tokens with numpy over its bytes (no Python loop
over lines or vertices); every non-empty line is a *record*, whose first token is its
keyword (OBJ ``v`` / ``f``) or its first value (OFF). Numbers are parsed in bulk by
:func:`parse_spans` from byte ranges of the file (``numpy.fromstring``); only when that
fails is the offending token looked for, one by one, to name its line. Line numbers in
messages are 1-based, as an editor shows them.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import MeshIOError

__all__ = ["Scan", "Tokens", "tokenize", "parse_spans", "record_spans", "leading_integers", "raise_bad_number", "plural", "verb"]

# Above this many byte ranges, parse_spans masks the buffer instead of joining slices.
_JOIN_LIMIT = 64


def plural(count: int, word: str, words: str | None = None) -> str:
    return f"{count} {word if count == 1 else (words or word + 's')}"


def verb(count: int, one: str = "is", many: str = "are") -> str:
    return one if count == 1 else many


@dataclass
class Scan:
    """What our own pass over a text mesh file found.

    ``vertices`` (n, 3) float64 are the positions in file order; ``faces`` (m, 3) int64 are set
    only when every face is a triangle (else None); ``n_triangles`` counts the triangles the
    faces make (a k-gon makes k - 2). ``simple`` means the file holds nothing beyond
    positions and triangles, so the scan *is* the mesh and no native reader is needed.
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64] | None
    n_triangles: int
    simple: bool


@dataclass
class Tokens:
    """The tokens of a byte buffer (``buf``, comments blanked): ``starts`` / ``ends`` (exclusive) byte
    offsets, and per non-empty line (*record*) its first token, its token count and its line."""

    buf: NDArray[np.uint8]
    starts: NDArray[np.int64]
    ends: NDArray[np.int64]
    record_first: NDArray[np.int64]
    record_len: NDArray[np.int64]
    record_line: NDArray[np.int64]  # 0-based

    def __len__(self) -> int:
        return len(self.starts)

    @cached_property
    def line(self) -> NDArray[np.int64]:
        """0-based line of every token."""
        return np.repeat(self.record_line, self.record_len)

    def text(self, i: int) -> str:
        return bytes(self.buf[self.starts[i] : self.ends[i]]).decode("utf-8", "replace")

    def equals(self, index: NDArray[np.int64], word: bytes, *, fold_case: bool = False) -> NDArray[np.bool_]:
        """For tokens ``index``: whether each token is exactly ``word``."""
        index = np.asarray(index, np.int64)
        start = self.starts[index]
        ok = (self.ends[index] - start) == len(word)
        for k, ch in enumerate(word):
            got = self.buf[np.minimum(start + k, len(self.buf) - 1)]
            ok &= (got == ch) | (got == ch - 32) if fold_case and 97 <= ch <= 122 else got == ch
        return ok


def nonfinite_rows(values: NDArray[np.floating]) -> tuple[NDArray[np.int64], float] | None:
    """Rows of the 2-D ``values`` holding a non-finite number, and the first such number; None if all are finite."""
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if not len(bad):
        return None
    row = values[bad[0]]
    return bad, float(row[~np.isfinite(row)][0])


def _blank_comments(raw: bytes, buf: NDArray[np.uint8], newlines: NDArray[np.int64], comment: int) -> NDArray[np.uint8]:
    """``buf``, or a copy with every byte from ``comment`` to the end of its line set to a space."""
    if raw.find(bytes([comment])) < 0:
        return buf
    hashes = np.flatnonzero(buf == comment)
    line_end = np.append(newlines, len(buf))[np.searchsorted(newlines, hashes)]
    first = np.ones(len(hashes), bool)
    first[1:] = line_end[1:] != line_end[:-1]  # one range per line: from its first '#'
    lo, hi = hashes[first], line_end[first]
    length = hi - lo
    out = buf.copy()
    out[np.repeat(lo - (np.cumsum(length) - length), length) + np.arange(int(length.sum()))] = 32
    return out


def tokenize(raw: bytes, *, comment: int | None = ord("#")) -> Tokens:
    """Split ``raw`` into tokens and records; bytes from ``comment`` to the end of a line are ignored.

    Every byte <= 32 (space, tab, CR, LF, NUL, ...) separates tokens.
    """
    buf = np.frombuffer(raw, np.uint8)
    newlines = np.flatnonzero(buf == 10)
    if comment is not None:
        buf = _blank_comments(raw, buf, newlines, comment)
    solid = np.zeros(len(buf) + 2, bool)
    np.greater(buf, 32, out=solid[1:-1])
    change = np.flatnonzero(solid[1:] != solid[:-1])  # token starts and ends, alternating
    starts, ends = change[0::2], change[1::2]
    per_line = np.diff(np.searchsorted(starts, np.append(newlines, len(buf))), prepend=0)
    record_line = np.flatnonzero(per_line)
    record_len = per_line[record_line]
    record_first = np.cumsum(record_len) - record_len
    return Tokens(buf, starts, ends, record_first, record_len, record_line)


def record_spans(tok: Tokens, records: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Byte ranges ``[lo, hi)`` covering the (sorted) ``records``, one per run of consecutive records."""
    if len(records) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    brk = np.flatnonzero(np.diff(records) != 1)
    run_first = records[np.append(0, brk + 1)]
    run_last = records[np.append(brk, len(records) - 1)]
    lo = tok.starts[tok.record_first[run_first]]
    hi = tok.ends[tok.record_first[run_last] + tok.record_len[run_last] - 1]
    return lo, hi


def parse_spans(buf: NDArray[np.uint8], lo: NDArray[np.int64], hi: NDArray[np.int64], dtype: type = np.float64) -> NDArray | None:
    """All numbers in the (sorted, disjoint) byte ranges ``[lo, hi)`` of ``buf``, or None if one is not a number."""
    if len(lo) == 0:
        return np.zeros(0, dtype)
    if len(lo) == 1:
        text = buf[lo[0] : hi[0]].tobytes()
    elif len(lo) <= _JOIN_LIMIT:
        text = b" ".join(buf[a:b].tobytes() for a, b in zip(lo.tolist(), hi.tolist()))
    else:
        mark = np.zeros(len(buf) + 1, np.int8)
        mark[lo] += 1
        mark[hi] -= 1
        text = np.where(np.cumsum(mark[:-1], dtype=np.int8) > 0, buf, np.uint8(32)).tobytes()
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # numpy < 2 warns where numpy 2 raises
        try:
            return np.fromstring(text, dtype=dtype, sep=" ")
        except (ValueError, DeprecationWarning):
            return None


def leading_integers(
    buf: NDArray[np.uint8], starts: NDArray[np.int64], ends: NDArray[np.int64], stop: int
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """The integer each token ``[starts, ends)`` begins with, up to its end or the first ``stop`` byte.

    Digits are accumulated column by column over all tokens at once (an OBJ corner ``7/3/2``
    gives 7). Returns ``(values, ok)``; ``ok`` is False for a token that is not ``[+-]digits``
    before its end or ``stop``, or has more than 18 digits.
    """
    last = len(buf) - 1
    sign = buf[np.minimum(starts, last)]
    negative = sign == ord("-")
    begin = starts + (negative | (sign == ord("+")))
    pos = begin.copy()
    value = np.zeros(len(starts), np.int64)
    bad = pos >= ends
    live = ~bad
    for _ in range(19):
        if not live.any():
            break
        byte = buf[np.minimum(pos, last)]
        digit = byte - np.uint8(48)  # wraps around below '0'
        is_digit = live & (digit < 10)
        bad |= (live ^ is_digit) & (byte != stop)  # a number ends at its token's end or at `stop`
        value = np.where(is_digit, value * 10 + digit, value)
        pos += is_digit
        live = is_digit & (pos < ends)
    n_digits = pos - begin
    return np.where(negative, -value, value), ~bad & ~live & (n_digits > 0) & (n_digits <= 18)


def raise_bad_number(tok: Tokens, index: NDArray[np.int64], *, integer: bool, where: str, what: str) -> None:
    """Raise the error for the first of tokens ``index`` that is not a number (an error path: a loop is fine)."""
    conv = int if integer else float
    for i in np.asarray(index).tolist():
        word = bytes(tok.buf[tok.starts[i] : tok.ends[i]])
        try:
            conv(word)
        except ValueError:
            shown = word.decode("utf-8", "replace")
            shown = shown if len(shown) <= 40 else shown[:37] + "..."
            kind = "an integer" if integer else "a number"
            raise MeshIOError(f"{where}: line {int(tok.line[i]) + 1}: {what} = '{shown}': must be {kind}") from None
    raise MeshIOError(f"{where}: cannot parse the {what}s: {len(index)} tokens, but not as many numbers")
