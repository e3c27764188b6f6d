"""Landmark-matched sphere maps: B's map deformed, flip-free, until chosen vertices sit on given points.

After two spheres are aligned by a rotation (:mod:`remesh.align`), a few vertex pairs known to
correspond (landmarks: vertex ``a_i`` of A, vertex ``b_i`` of B) pin the correspondence down:
B's sphere point of ``b_i`` must become A's sphere point of ``a_i``, exactly, and the map must
stay a bijection (every face's orientation determinant ``((b−a)×(c−a))·(a+b+c)`` positive)
throughout. :func:`match_landmarks` first moves the whole map by a smooth field through the
landmarks' displacements (:func:`smooth_field`; a rotation of them all is reproduced exactly),
as far along it as keeps every face above a share of its determinant. What is left is a
homotopy: each round moves every landmark along the great circle to its target, as far as
stays flip-free, dragging its neighbourhood with it (the vertices within a radius turn about
the same axis by an angle that falls smoothly to zero at the radius, which stays short of
every other landmark), then relaxes the map with the landmarks pinned (by default
:func:`map_relaxation`: ``sphere_relax``'s energy against the map itself, so it changes only
what the landmarks demand). A landmark that gets no closer in a round makes the call fail with
a message naming its pair.

:func:`read_pairs` and :func:`check_pairs` read and check the pairs (``a, b`` per line, an
optional header line) with one-line errors naming the line or the count.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from toolkit.errors import FilterRuntimeError, ParamError
from toolkit.newton import ProjectedNewton, RelaxWorkspace, face_frames
from toolkit.triangles import sphere_dets, unit

__all__ = [
    "read_pairs",
    "parse_pairs",
    "check_pairs",
    "pair_names",
    "smooth_field",
    "map_relaxation",
    "match_landmarks",
    "MAX_PAIRS",
]

# the most pairs a landmark file may hold, and its largest size in bytes (a landmark is a hand- or
# sample-picked point: thousands of them are a different problem, and a huge file a mistake)
MAX_PAIRS = 1000
MAX_BYTES = 1 << 20
# a drag step is accepted when every face keeps at least this share of its determinant
KEEP = 0.25
# the drag radius: at most this many times the landmark's remaining arc, at most a quarter
# circle, and at most this share of the arc to the nearest other landmark
RADIUS_ARCS = 3.0
RADIUS_MAX = 0.5 * np.pi
RADIUS_SHARE = 0.9
# a landmark whose drag step stays below this share of its remaining arc is blocked in a round
T_MIN = 1e-3

_SPLIT = re.compile(r"[,;\s]+")


def parse_pairs(text: str, where: str = "landmarks") -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Landmark pairs (k, 2) int64 (A's vertex, B's vertex) from CSV text, and their line numbers (k,).

    One pair a line, the two indices separated by a comma, semicolon or white space; blank lines
    and lines starting with ``#`` are skipped; the first other line may be a header (it then
    holds no digit-only field). Any other line that is not two non-negative integers is an error
    naming its line number.
    """
    pairs: list[tuple[int, int]] = []
    lines: list[int] = []
    seen_data = False
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f for f in _SPLIT.split(line) if f]
        if len(fields) == 2 and all(f.isdigit() for f in fields):
            pairs.append((int(fields[0]), int(fields[1])))
            lines.append(number)
            seen_data = True
            continue
        if not seen_data and not pairs and not any(f.lstrip("+-").isdigit() for f in fields):
            seen_data = True  # the header: only the first line that is not blank or a comment
            continue
        shown = line if len(line) <= 40 else line[:37] + "..."
        raise ParamError(f"{where}: line {number}: {shown!r} is not two vertex indices (A's, then B's)")
    if not pairs:
        raise ParamError(f"{where}: no landmark pairs (one 'A vertex, B vertex' pair a line)")
    if len(pairs) > MAX_PAIRS:
        raise ParamError(f"{where}: {len(pairs)} landmark pairs; at most {MAX_PAIRS}")
    return np.array(pairs, np.int64), np.array(lines, np.int64)


def read_pairs(path: str | os.PathLike, where: str | None = None) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """:func:`parse_pairs` of a UTF-8 text file (at most ``MAX_BYTES``)."""
    where = where or os.path.basename(os.fspath(path))
    try:
        size = os.path.getsize(path)
        if size > MAX_BYTES:
            raise ParamError(f"{where}: the landmark file is {size} bytes; at most {MAX_BYTES}")
        with open(path, "rb") as fh:
            data = fh.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise ParamError(f"{where}: landmark file not found ({os.fspath(path)})") from None
    except IsADirectoryError:
        raise ParamError(f"{where}: the landmark file is a directory ({os.fspath(path)})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParamError(f"{where}: the landmark file is not UTF-8 text (byte {exc.start})") from None
    return parse_pairs(text, where)


def pair_names(pairs: NDArray[np.int64], lines: NDArray[np.int64] | None = None) -> list[str]:
    """How messages name each pair: its line of the file (or its place in the list) and its vertices."""
    at = [f"line {n}" for n in lines.tolist()] if lines is not None else [f"pair {i + 1}" for i in range(len(pairs))]
    return [f"{w} (A vertex {a}, B vertex {b})" for w, (a, b) in zip(at, pairs.tolist())]


def check_pairs(
    pairs: Any, n_a: int, n_b: int, where: str = "landmarks", lines: NDArray[np.int64] | None = None
) -> NDArray[np.int64]:
    """``pairs`` as (k, 2) int64 after checking every index is a vertex and no vertex is used twice.

    Two pairs on one vertex of B would ask one point to be in two places, two on one vertex of A
    two points of B to meet: neither has a bijective solution. ``lines`` (the pairs' line numbers
    in their file) name the offending pair in the messages.
    """
    P = np.asarray(pairs)
    if P.ndim != 2 or P.shape[1] != 2 or len(P) == 0 or not (np.issubdtype(P.dtype, np.integer) or P.dtype == object):
        raise ParamError(f"{where}: landmark pairs must be a (k, 2) integer array, got {P.dtype} {P.shape}")
    P = P.astype(np.int64)
    names = pair_names(P, lines)
    bad = (P[:, 0] < 0) | (P[:, 0] >= n_a) | (P[:, 1] < 0) | (P[:, 1] >= n_b)
    if bad.any():
        raise ParamError(
            f"{where}: {int(bad.sum())} of {len(P)} landmark pairs have a vertex index out of range "
            f"(A has {n_a} vertices, B {n_b}); first: {names[int(np.flatnonzero(bad)[0])]}"
        )
    for col, name in ((1, "B"), (0, "A")):
        _, first, counts = np.unique(P[:, col], return_index=True, return_counts=True)
        if (counts > 1).any():
            v = int(P[first[counts > 1][0], col])
            at = np.flatnonzero(P[:, col] == v)
            what = "the same pair twice" if (P[at] == P[at[0]]).all() else "two landmarks on one vertex"
            where_at = " and ".join(n.split(" (")[0] for n in (names[at[0]], names[at[1]]))
            more = int((counts > 1).sum())
            also = f"; {more} of {name}'s vertices are in more than one pair" if more > 1 else ""
            raise ParamError(f"{where}: {name} vertex {v} is in {len(at)} pairs ({what}): {where_at}{also}")
    return P


def _bump(s: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(1 − s²)²`` on ``[0, 1)``, 0 beyond: 1 at the landmark, smooth to zero at the radius."""
    return np.where(s < 1.0, (1.0 - np.minimum(s, 1.0) ** 2) ** 2, 0.0)


def _turned(X: NDArray[np.float64], axis: NDArray[np.float64], angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Each row of ``X`` turned about the unit ``axis`` by its ``angle`` (Rodrigues)."""
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return X * c + np.cross(axis, X) * s + axis * (X @ axis)[:, None] * (1.0 - c)


def _angle(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles between unit rows (stable near 0 and π)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.einsum("...i,...i->...", a, b))


def _drag(S, F, dets, i, vertices, targets, arc_left):
    """Move landmark ``i`` toward its target, with its neighbourhood, as far as keeps every face
    above ``KEEP`` of its determinant; returns the new map and determinants, or None when that is
    less than ``T_MIN`` of the way."""
    p, q, theta = S[vertices[i]], targets[i], arc_left
    axis = np.cross(p, q)
    norm = np.linalg.norm(axis)
    if norm < 1e-12:  # target opposite (or on top): any great circle through both
        axis = np.cross(p, np.eye(3)[np.argmin(np.abs(p))])
        norm = np.linalg.norm(axis)
    axis = axis / norm
    others = np.delete(vertices, i)
    nearest = float(_angle(S[others], p[None]).min()) if len(others) else np.pi
    radius = min(RADIUS_ARCS * theta, RADIUS_MAX, RADIUS_SHARE * nearest)
    d = _angle(S, p[None])
    near = np.flatnonzero(d < radius)
    w = _bump(d[near] / radius)
    t = min(1.0, radius / theta)
    while t >= T_MIN:
        X = S.copy()
        X[near] = unit(_turned(S[near], axis, t * theta * w))
        if t == 1.0:
            X[vertices[i]] = q
        new = sphere_dets(X, F)
        if (new >= KEEP * dets).all() and (new > 0).all():
            return X, new
        t *= 0.5
    return None


def smooth_field(points: NDArray[np.float64], moves: NDArray[np.float64], at: NDArray[np.float64]) -> NDArray[np.float64]:
    """A smooth field (n, 3) at ``at`` (n, 3) through the displacements ``moves`` (k, 3) at ``points`` (k, 3).

    The radial-basis interpolant ``Σ c_i |x − p_i|`` plus an affine part (the biharmonic spline of
    space, restricted to the sphere; a least-squares solve of the augmented system, so fewer
    than four points, or four on one circle, still interpolate): the correction a few landmarks
    ask for spreads over the whole sphere instead of piling up around the pins, and more
    landmarks refine it without the overshoot of smoother kernels.
    """
    k = len(points)
    A = np.zeros((k + 4, k + 4))
    A[:k, :k] = np.linalg.norm(points[:, None] - points[None], axis=2)
    A[:k, k] = A[k, :k] = 1.0
    A[:k, k + 1 :] = points
    A[k + 1 :, :k] = points.T
    rhs = np.zeros((k + 4, 3))
    rhs[:k] = moves
    coef = np.linalg.lstsq(A, rhs, rcond=None)[0]
    out = np.empty((len(at), 3))
    for lo in range(0, len(at), 4096):  # the (n, k) distances a block at a time
        x = at[lo : lo + 4096]
        out[lo : lo + 4096] = np.linalg.norm(x[:, None] - points[None], axis=2) @ coef[:k] + coef[k] + x @ coef[k + 1 :]
    return out


def _smooth_step(S, F, dets, L, Q):
    """The map moved by a fraction of :func:`smooth_field` (landmarks along their great circles),
    the largest of 1, 1/2, 1/4... that keeps every face above ``KEEP`` of its determinant; None below ``T_MIN``."""
    field = smooth_field(S[L], Q - S[L], S)
    t = 1.0
    while t >= T_MIN:
        X = unit(S + t * field)
        if t == 1.0:
            X[L] = Q
        new = sphere_dets(X, F)
        if (new >= KEEP * dets).all() and (new > 0).all():
            return X, new
        t *= 0.5
    return None


def map_relaxation(
    sphere: Any,
    faces: Any,
    *,
    area_weight: float = 1.5,
    iterations: int = 50,
    tol: float = 3e-3,
    max_step: float = 0.5,
) -> Callable[[NDArray[np.float64], NDArray[np.bool_]], NDArray[np.float64]]:
    """``relax(S, fixed)``: flip-free projected Newton on the distortion of ``S`` against the map ``sphere``.

    The energy is ``sphere_relax``'s conformal one (MIPS ``|M|²/J`` with uniform weights plus
    ``area_weight`` · ``J + 1/J`` by area share, infinite where a face flips), with the rest
    triangles taken from ``sphere`` itself (its tangent-plane triangles, the energy's own notion
    of a sphere triangle): unpinned, its minimiser is ``sphere``, so pinned landmarks deform
    the map only as much as they must, and the parameterization's other choices are kept.
    """
    S0 = unit(np.array(sphere, np.float64))
    F = np.asarray(faces, np.int64)
    _, P0 = face_frames(S0, F)
    area = P0[:, 0, 0] * P0[:, 1, 1] - P0[:, 0, 1] * P0[:, 1, 0]
    if not (area > 0).all():
        raise FilterRuntimeError(f"landmarks: {int((area <= 0).sum())} faces of the start map are flipped")
    Ws = np.full(len(F), 1.0 / len(F))
    Wa = float(area_weight) * area / area.sum()
    newton = ProjectedNewton(F, len(S0), np.linalg.inv(P0), 1.0, max_step, RelaxWorkspace(F, len(S0)))

    def relax(S: NDArray[np.float64], fixed: NDArray[np.bool_]) -> NDArray[np.float64]:
        return newton.minimise(S, Ws, Wa, int(iterations), tol, None, fixed)[0]

    return relax


def match_landmarks(
    sphere: Any,
    faces: Any,
    vertices: Any,
    targets: Any,
    relax: Callable[[NDArray[np.float64], NDArray[np.bool_]], NDArray[np.float64]] | None = None,
    *,
    rounds: int = 100,
    smooth: bool = True,
    names: list[str] | None = None,
    where: str = "landmarks",
) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """B's sphere map deformed, flip-free at every step, until ``vertices[i]`` sits on ``targets[i]``.

    Parameters
    ----------
    sphere : (n_vertices, 3) float64
        A flip-free unit sphere map (B's, already rotated onto A's).
    faces : (n_faces, 3) int64
        Counter-clockwise seen from outside.
    vertices : (k,) int64
        The landmark vertices of B, distinct.
    targets : (k, 3) float64
        Their unit target points (A's sphere points of the partner vertices), distinct.
    relax : callable, optional
        ``relax(sphere, fixed) -> sphere``: a flip-free relaxation that keeps the vertices of the
        (n_vertices,) bool mask ``fixed`` where they are. Default: :func:`map_relaxation` of
        the map after the smooth step (its least change); ``sphere_relax(V, F, S, fixed=fixed)``
        relaxes against the surface instead.
    rounds : int, optional
        Most drag-and-relax rounds. Default 100.
    smooth : bool, optional
        First move the whole map by the smoothest field through the landmarks' displacements
        (:func:`smooth_field`), as far along it as stays flip-free; the drag-and-relax rounds
        then finish what is left (none when the whole way was flip-free). Default True.
    names : list of str, optional
        How the error messages name pair ``i`` (default ``"pair i+1"``).
    where : str, optional
        What the error messages start with (the landmark file, say).

    Returns
    -------
    sphere : (n_vertices, 3) float64
        Flip-free, with ``sphere[vertices] == targets`` (rows of unit length within rounding).
    report : dict
        ``rounds``, ``residual`` (largest distance of a landmark from its target),
        ``arc_degrees`` (the largest landmark arc at the start), ``flipped`` (0).

    Raises
    ------
    ParamError
        For landmark vertices out of range or repeated, or targets missing, repeated or not finite.
    FilterRuntimeError
        When a landmark cannot come closer without flipping a face (the message names its pair),
        or is not on its target after ``rounds`` rounds.
    """
    S = unit(np.array(sphere, np.float64))
    F = np.asarray(faces, np.int64)
    L = np.asarray(vertices, np.int64).reshape(-1)
    Q = np.array(targets, np.float64).reshape(-1, 3) if np.size(targets) else np.zeros((0, 3))
    if len(Q) != len(L) or not np.isfinite(Q).all() or not (np.linalg.norm(Q, axis=1) > 0).all():
        raise ParamError(f"{where}: {len(L)} vertices need as many finite, non-zero targets, got {np.shape(targets)}")
    if ((L < 0) | (L >= len(S))).any() or len(np.unique(L)) != len(L):
        raise ParamError(f"{where}: the landmark vertices must be distinct vertices of the {len(S)}-vertex map")
    Q = unit(Q)
    if len(np.unique(Q, axis=0)) != len(Q):
        raise ParamError(f"{where}: two landmarks have the same target point; no bijective map puts them there")
    if not len(L):
        return S, {"rounds": 0, "residual": 0.0, "arc_degrees": 0.0, "flipped": int((sphere_dets(S, F) <= 0).sum())}
    names = names or [f"pair {i + 1}" for i in range(len(L))]
    fixed = np.zeros(len(S), bool)
    fixed[L] = True
    dets = sphere_dets(S, F)
    if not (dets > 0).all():
        raise FilterRuntimeError(f"{where}: {int((dets <= 0).sum())} faces of the start map are flipped")
    start = _angle(S[L], Q)
    if smooth and len(L) and not (S[L] == Q).all():
        moved = _smooth_step(S, F, dets, L, Q)
        if moved is not None:
            S, dets = moved
    relax = relax or map_relaxation(S, F)
    done = 0
    for done in range(1, int(rounds) + 1):
        left = _angle(S[L], Q)
        todo = np.flatnonzero(~(S[L] == Q).all(axis=1))
        if not todo.size:
            done -= 1
            break
        blocked = []
        for i in todo[np.argsort(-left[todo])]:
            moved = _drag(S, F, dets, i, L, Q, float(_angle(S[L[i]], Q[i])))
            if moved is None:
                blocked.append(i)
                continue
            S, dets = moved
        if len(blocked) == len(todo):
            i = blocked[0]
            raise FilterRuntimeError(
                f"{where}: {names[i]} cannot come closer to its target without flipping a face "
                f"({np.degrees(left[i]):.3g} deg left after {done - 1} rounds)"
            )
        held = S[L]
        S = np.array(relax(S, fixed), np.float64)
        S[L] = held  # exactly where the drag put them (the relaxation may renormalise them by an ulp)
        dets = sphere_dets(S, F)
        if not (dets > 0).all():  # the relaxation is flip-free by contract; never return a folded map
            raise FilterRuntimeError(f"{where}: the relaxation flipped {int((dets <= 0).sum())} faces")
    left = _angle(S[L], Q)
    if not (S[L] == Q).all():
        i = int(np.argmax(left))
        raise FilterRuntimeError(
            f"{where}: {names[i]} is still {np.degrees(left[i]):.3g} deg from its target after {rounds} rounds"
        )
    return S, {
        "rounds": done,
        "residual": float(np.linalg.norm(S[L] - Q, axis=1).max()),
        "arc_degrees": float(np.degrees(start.max())),
        "flipped": int((sphere_dets(S, F) <= 0).sum()),
    }
