"""The octahedral layout of geometry images: square [-1, 1]² ↔ octahedron ↔ unit sphere.

Square ↔ octahedron (Praun & Hoppe 2003): the octahedron is ``|x| + |y| + |z| = 1``. The inner
diamond ``|u| + |v| <= 1`` of the square is the northern half (``(x, y) = (u, v)``,
``z = 1 - |u| - |v|``); the four corner triangles fold onto the southern half
(``(x, y) = (sign(u) (1 - |v|), sign(v) (1 - |u|))``, ``z = 1 - |u| - |v| < 0``). Every edge of the
square is glued to itself folded at its midpoint: ``(u, 1) ≡ (-u, 1)``, ``(1, v) ≡ (1, -v)``,
``(u, -1) ≡ (-u, -1)``, ``(-1, v) ≡ (-1, -v)``; the four corners are the south pole.

Octahedron ↔ sphere, two choices:

``equal_area`` (default)
    Clarberg's area-preserving octahedral map (Clarberg 2008): with ``r = |x| + |y| = 1 - |z|`` and
    ``t = (|y| - |x|) / r`` the sphere point is
    ``(±cos φ · r√(2 - r²), ±sin φ · r√(2 - r²), ±(1 - r²))``, ``φ = (t + 1) π/4``. Every region of
    the square covers a sphere area of exactly ``π`` times its own area (the square's area 4 maps
    to 4π), so every pixel of a geometry image gets the same sphere area.
``radial``
    Central projection ``p / |p|`` (area ratio varies by a factor of about 5.2).

Composition: :func:`square_to_sphere` / :func:`sphere_to_square`. Every function is vectorised
over leading axes. Image convention (``docs/concepts/conventions.md``): node ``(i, j)`` of an
``n × n`` image sits at ``u = -1 + 2 j / (n - 1)``, ``v = 1 - 2 i / (n - 1)`` (row 0 is v = 1).

References
----------
E. Praun, H. Hoppe, "Spherical parametrization and remeshing", ACM SIGGRAPH 2003,
doi:10.1145/1201775.882276.
P. Clarberg, "Fast equal-area mapping of the (hemi)sphere using SIMD", Journal of Graphics Tools
13(3), 2008, doi:10.1080/2151237X.2008.10129266.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from toolkit.triangles import unit

__all__ = [
    "MAPS",
    "square_to_octahedron",
    "octahedron_to_square",
    "octahedron_to_sphere",
    "sphere_to_octahedron",
    "square_to_sphere",
    "sphere_to_square",
    "grid_uv",
    "grid_sphere",
    "fold_index",
    "is_valid_size",
]

MAPS = ("equal_area", "radial")


def _sgn(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """+1 for a >= +0, -1 for a <= -0 (never 0, unlike ``np.sign``)."""
    return np.copysign(1.0, a)


def _check_map(mapping: str) -> None:
    if mapping not in MAPS:
        raise ValueError(f"`mapping` must be one of {', '.join(MAPS)}, got {mapping!r}")


def _last_axis(a: ArrayLike, k: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != k:
        raise ValueError(f"`{name}` must have shape (..., {k}), got {arr.shape}")
    return arr


def square_to_octahedron(uv: ArrayLike) -> NDArray[np.float64]:
    """Unfolded square → octahedron ``|x| + |y| + |z| = 1``.

    Parameters
    ----------
    uv : (..., 2) float64
        Points of the square [-1, 1]².

    Returns
    -------
    (..., 3) float64
        Points of the octahedron; inner diamond → ``z >= 0``, corner triangles → ``z < 0``.
    """
    uv = _last_axis(uv, 2, "uv")
    u, v = uv[..., 0], uv[..., 1]
    au, av = np.abs(u), np.abs(v)
    z = 1.0 - au - av
    south = z < 0
    x = np.where(south, _sgn(u) * (1.0 - av), u)
    y = np.where(south, _sgn(v) * (1.0 - au), v)
    return np.stack([x, y, z], axis=-1)


def octahedron_to_square(p: ArrayLike) -> NDArray[np.float64]:
    """Octahedron → unfolded square (inverse of :func:`square_to_octahedron`).

    Parameters
    ----------
    p : (..., 3) float64
        Points with ``|x| + |y| + |z| = 1`` (other points are scaled onto it first).

    Returns
    -------
    (..., 2) float64
        Points of [-1, 1]². Both formulas agree on the equator ``z = 0``. A point of a
        folded square edge (``x = 0`` or ``y = 0`` with ``z < 0``) has two preimages; the sign
        of the zero coordinate picks one.
    """
    p = _last_axis(p, 3, "p")
    norm1 = np.abs(p).sum(axis=-1)
    if np.any(norm1 == 0):
        raise ValueError("`p` contains the origin, which has no octahedral direction")
    p = p / norm1[..., None]
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    south = z < 0
    u = np.where(south, _sgn(x) * (1.0 - np.abs(y)), x)
    v = np.where(south, _sgn(y) * (1.0 - np.abs(x)), y)
    return np.stack([u, v], axis=-1)


def octahedron_to_sphere(p: ArrayLike, *, mapping: str = "equal_area") -> NDArray[np.float64]:
    """Octahedron → unit sphere.

    Parameters
    ----------
    p : (..., 3) float64
        Points with ``|x| + |y| + |z| = 1``.
    mapping : {'equal_area', 'radial'}, optional
        Clarberg's area-preserving map (default) or central projection.

    Returns
    -------
    (..., 3) float64
        Unit vectors, in the same octant as ``p``.
    """
    _check_map(mapping)
    p = _last_axis(p, 3, "p")
    if mapping == "radial":
        return unit(p)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    ax, ay = np.abs(x), np.abs(y)
    r = ax + ay  # = 1 - |z| on the octahedron
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(r > 0, (ay - ax) / np.where(r > 0, r, 1.0), 0.0)
    phi = (t + 1.0) * (np.pi / 4.0)
    s = r * np.sqrt(np.maximum(2.0 - r * r, 0.0))
    sx = _sgn(x) * np.cos(phi) * s
    sy = _sgn(y) * np.sin(phi) * s
    sz = _sgn(z) * (1.0 - r * r)
    return np.stack([sx, sy, sz], axis=-1)


def sphere_to_octahedron(s: ArrayLike, *, mapping: str = "equal_area") -> NDArray[np.float64]:
    """Unit sphere → octahedron (inverse of :func:`octahedron_to_sphere`).

    Parameters
    ----------
    s : (..., 3) float64
        Directions (normalised internally).
    mapping : {'equal_area', 'radial'}, optional

    Returns
    -------
    (..., 3) float64
        Points with ``|x| + |y| + |z| = 1``.
    """
    _check_map(mapping)
    s = _last_axis(s, 3, "s")
    norm = np.linalg.norm(s, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("`s` contains the zero vector, which has no direction")
    s = s / norm
    if mapping == "radial":
        return s / np.abs(s).sum(axis=-1, keepdims=True)
    X, Y, Z = s[..., 0], s[..., 1], s[..., 2]
    ax, ay, az = np.abs(X), np.abs(Y), np.abs(Z)
    # r² = 1 - |Z|, written without cancellation near the poles.
    r = np.sqrt((ax * ax + ay * ay) / (1.0 + az))
    r = np.minimum(r, 1.0)
    phi = np.arctan2(ay, ax)  # [0, π/2]
    t = phi * (4.0 / np.pi) - 1.0  # (|y| - |x|) / r
    px = _sgn(X) * r * (1.0 - t) * 0.5
    py = _sgn(Y) * r * (1.0 + t) * 0.5
    pz = _sgn(Z) * (1.0 - r)
    return np.stack([px, py, pz], axis=-1)


def square_to_sphere(uv: ArrayLike, *, mapping: str = "equal_area") -> NDArray[np.float64]:
    """Square [-1, 1]² → unit sphere: :func:`octahedron_to_sphere` ∘ :func:`square_to_octahedron`.

    Parameters
    ----------
    uv : (..., 2) float64
    mapping : {'equal_area', 'radial'}, optional

    Returns
    -------
    (..., 3) float64
        Unit vectors.
    """
    return octahedron_to_sphere(square_to_octahedron(uv), mapping=mapping)


def sphere_to_square(s: ArrayLike, *, mapping: str = "equal_area") -> NDArray[np.float64]:
    """Unit sphere → square [-1, 1]² (inverse of :func:`square_to_sphere`).

    Parameters
    ----------
    s : (..., 3) float64
    mapping : {'equal_area', 'radial'}, optional

    Returns
    -------
    (..., 2) float64
    """
    return octahedron_to_square(sphere_to_octahedron(s, mapping=mapping))


def is_valid_size(n: int) -> bool:
    """True if ``n = 2^k + 1`` with ``k >= 1`` (the node grid then contains the octahedron's edges)."""
    n = int(n)
    return n >= 3 and ((n - 1) & (n - 2)) == 0


def _require_size(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not is_valid_size(int(n)):
        raise ValueError(f"image size must be 2^k + 1 with k >= 1 (3, 5, 9, 17, ..., 1025), got {n!r}")
    return int(n)


def grid_uv(n: int) -> NDArray[np.float64]:
    """Node positions of an ``n × n`` image in the square.

    Parameters
    ----------
    n : int
        Image size, ``2^k + 1``.

    Returns
    -------
    (n, n, 2) float64
        ``uv[i, j] = (-1 + 2 j / (n - 1), 1 - 2 i / (n - 1))``, exact on the folds
        (``uv[i, n - 1 - j, 0] == -uv[i, j, 0]`` bit for bit).
    """
    n = _require_size(n)
    h = (n - 1) // 2
    c = (np.arange(n, dtype=np.float64) - h) / h  # exact: h is a power of two
    u = np.broadcast_to(c[None, :], (n, n))
    v = np.broadcast_to(-c[:, None], (n, n))
    return np.stack([u, v], axis=-1)


@lru_cache(maxsize=4)
def _grid_sphere(n: int, mapping: str) -> NDArray[np.float64]:
    out = square_to_sphere(grid_uv(n), mapping=mapping)
    out.setflags(write=False)
    return out


def grid_sphere(n: int, *, mapping: str = "equal_area") -> NDArray[np.float64]:
    """Sphere points of the nodes of an ``n × n`` image (cached, read-only).

    Parameters
    ----------
    n : int
        Image size, ``2^k + 1``.
    mapping : {'equal_area', 'radial'}, optional

    Returns
    -------
    (n, n, 3) float64
        ``square_to_sphere(grid_uv(n), mapping=mapping)``.
    """
    _check_map(mapping)
    return _grid_sphere(_require_size(n), mapping)


def fold_index(n: int) -> NDArray[np.int64]:
    """Canonical node of every node of an ``n × n`` image under the border gluing.

    Parameters
    ----------
    n : int
        Image size, ``2^k + 1``.

    Returns
    -------
    (n, n) int64
        Flat index ``i * n + j`` of the representative node: interior nodes map to
        themselves; on each border the half with the smaller flat index represents both
        halves (``(u, 1) ≡ (-u, 1)`` ...); the four corners map to node 0 (the south pole).
        ``image.reshape(n * n, -1)[fold_index(n).ravel()]`` makes an image fold-symmetric.
    """
    n = _require_size(n)
    canon = np.arange(n * n, dtype=np.int64).reshape(n, n)
    top = canon[0].copy()
    bottom = canon[n - 1].copy()
    left = canon[:, 0].copy()
    right = canon[:, n - 1].copy()
    canon[0, :] = np.minimum(top, top[::-1])
    canon[n - 1, :] = np.minimum(bottom, bottom[::-1])
    canon[:, 0] = np.minimum(left, left[::-1])
    canon[:, n - 1] = np.minimum(right, right[::-1])
    canon[0, 0] = canon[0, n - 1] = canon[n - 1, 0] = canon[n - 1, n - 1] = 0
    return canon
