"""Correspondence of two shapes in Python: B's spherical parameterization rotated onto A's.

:func:`align` does what ``symsphere align`` does, through the ``sphere_align`` filter (reached
by id through :mod:`toolkit.registry`), with the same checks and one-line errors.
"""

from __future__ import annotations

from typing import Any

from symsphere._pipeline import SphereMap, _with_sphere
from toolkit import registry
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

    Returns
    -------
    SphereMap
        B's map with the rotated sphere, in B's vertex order; ``report`` holds ``rotation``
        (3 × 3), ``angle_degrees`` and ``score`` (RMS signal difference, in shape radii).

    Examples
    --------
    >>> s = symsphere.align("examples/spot.obj", "bunny.obj")   # doctest: +SKIP
    >>> s.report["score"], s.sphere.shape                        # doctest: +SKIP
    """
    params = {k: v for k, v in {"signal": signal, "rotations": rotations, "sample_level": sample_level}.items() if v is not None}
    spec = registry.get(FILTER)
    spec.check_params(dict(params), "align")
    ma, _, _ = _with_sphere(a, sphere_a)
    mb, source_b, _ = _with_sphere(b, sphere_b)
    out, report = run_filter(spec, [ma, mb], params, where=f"{source_b.where}: align")
    return SphereMap(out, report, source_b)
