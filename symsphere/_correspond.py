"""Correspondence of two shapes in Python: B's spherical parameterization rotated onto A's.

:func:`align` does what ``symsphere align`` does, through the ``sphere_align`` filter (reached
by id through :mod:`toolkit.registry`), with the same checks and one-line errors.
"""

from __future__ import annotations

import os
from typing import Any

from symsphere._pipeline import SphereMap, _with_sphere
from toolkit import registry
from toolkit.errors import ParamError
from toolkit.execute import run_filter

__all__ = ["align"]

FILTER = "sphere_align"


def align(
    a: Any,
    b: Any,
    *,
    sphere_a: Any = None,
    sphere_b: Any = None,
    signal: str | None = None,
    rotations: int | None = None,
    sample_level: int | None = None,
    landmarks: str | os.PathLike | None = None,
) -> SphereMap:
    """B's parameterization rotated so that the point ``s`` of A's sphere corresponds to ``s`` of B's.

    Parameters
    ----------
    a, b : path, (V, F) arrays, SphereMap or any supported mesh object
        The reference shape and the shape whose sphere is rotated. A mesh without a sphere
        (and no ``sphere_a`` / ``sphere_b``) is parameterized here.
    sphere_a, sphere_b : path, (n, 3) array or SphereMap, optional
        The shapes' parameterizations (as ``symsphere param`` writes them).
    signal, rotations, sample_level
        The ``sphere_align`` filter's parameters (its defaults when None).
    landmarks : path, optional
        A CSV file of vertex pairs (A's vertex, B's vertex, one pair a line, an optional
        header line): B's rotated map is then deformed, flip-free, until each landmark vertex
        of B sits exactly on A's sphere point of its partner.

    Returns
    -------
    SphereMap
        B's map with the rotated sphere, in B's vertex order; ``report`` holds ``rotation``
        (3 × 3), ``angle_degrees`` and ``score`` (RMS signal difference, in shape radii); with
        landmarks also ``landmarks`` (their count), ``landmark_rounds`` and ``landmark_residual``.

    Examples
    --------
    >>> s = symsphere.align("examples/spot.obj", "bunny.obj")   # doctest: +SKIP
    >>> s.report["score"], s.sphere.shape                        # doctest: +SKIP
    """
    given = {"signal": signal, "rotations": rotations, "sample_level": sample_level}
    if landmarks is not None:
        if not isinstance(landmarks, (str, os.PathLike)):
            raise ParamError(f"align: `landmarks` must be the path of a CSV file of vertex pairs, got {type(landmarks).__name__}")
        given["landmarks"] = os.path.abspath(os.fspath(landmarks))
    params = {k: v for k, v in given.items() if v is not None}
    spec = registry.get(FILTER)
    spec.check_params(dict(params), "align")
    ma, _, _ = _with_sphere(a, sphere_a)
    mb, source_b, _ = _with_sphere(b, sphere_b)
    out, report = run_filter(spec, [ma, mb], params, where=f"{source_b.where}: align")
    return SphereMap(out, report, source_b)
