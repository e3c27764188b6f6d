"""In-between shapes of two meshes that share their faces (aligned icosahedral remeshes).

Uniform icosahedral remeshes of two shapes at one level, made from rotationally aligned
spheres (:mod:`remesh.align`), have the same faces and corresponding vertices: vertex ``i`` of
both is the surface point over the icosphere vertex ``i``. The morph is the linear blend of
their positions; every frame has the icosphere's faces, so every frame is closed genus 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["blend", "frame_times", "matched_scale"]


def frame_times(frames: int) -> NDArray[np.float64]:
    """The ``frames`` blend weights ``t_k = k / (frames - 1)`` from A (0) to B (1)."""
    if frames < 2:
        raise ValueError(f"`frames` must be at least 2 (A and B), got {frames}")
    return np.linspace(0.0, 1.0, frames)


def blend(vertices_a: Any, vertices_b: Any, frames: int) -> NDArray[np.float64]:
    """Positions of the ``frames`` in-between shapes, (frames, n_vertices, 3): ``(1 - t) A + t B``.

    Raises ``ValueError`` unless both inputs have the same (n_vertices, 3) shape.
    """
    A = np.asarray(vertices_a, np.float64)
    B = np.asarray(vertices_b, np.float64)
    if A.shape != B.shape or A.ndim != 2 or A.shape[1] != 3:
        raise ValueError(f"the two meshes must have the same (n, 3) vertices, got {A.shape} and {B.shape}")
    t = frame_times(frames)[:, None, None]
    return (1.0 - t) * A[None] + t * B[None]


def matched_scale(vertices: Any, reference: Any) -> NDArray[np.float64]:
    """``vertices`` moved and scaled uniformly to the centroid and RMS radius of ``reference``.

    The alignment compares shapes normalised this way, so a morph between shapes of different
    size and place blends the normalised shapes rather than a shrinking and sliding one.
    """
    V = np.asarray(vertices, np.float64)
    R = np.asarray(reference, np.float64)
    cv, cr = V.mean(axis=0), R.mean(axis=0)
    sv = np.sqrt(np.mean(np.einsum("ij,ij->i", V - cv, V - cv)))
    sr = np.sqrt(np.mean(np.einsum("ij,ij->i", R - cr, R - cr)))
    if not sv > 0:
        raise ValueError("the mesh has no extent (all vertices coincide)")
    return cr + (V - cv) * (sr / sv)
