"""Half-precision positions stored relative to the bounding box, so their precision does not depend on scale.

A half float has 11 significant bits and a range of about 6e-5 to 65504: absolute positions of a
shape a millimetre across lose most of their bits to subnormals, and those of one 1e12 across
overflow. A half geometry image therefore stores ``Q = (P - offset) / scale`` with ``offset``
the bounding-box centre and ``scale`` its largest half-extent, so ``Q`` lies in ``[-1, 1]`` at
every scale; ``offset`` and ``scale`` are rounded to float32 (as the EXR header holds them) and
travel in the header as ``position_offset`` and ``position_scale``. Decoding is
``P = Q · scale + offset`` in float64, rounded to float32 (the image "as stored").

The image in memory holds float32 positions, as a float image does: a shape farther from the
origin than about a thousand times its size keeps fewer bits there, whatever the pixel type.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["position_frame", "encode_positions", "decode_positions"]


def position_frame(points: NDArray[np.floating]) -> tuple[NDArray[np.float64], float]:
    """``(offset (3,), scale)`` of ``points``: bounding-box centre and largest half-extent, float32-exact."""
    P = np.asarray(points, np.float64).reshape(-1, 3)
    lo, hi = P.min(axis=0), P.max(axis=0)
    offset = np.float32(0.5 * (lo + hi)).astype(np.float64)
    scale = float(np.float32(np.max(np.maximum(hi - offset, offset - lo))))
    if not scale > 0 or not np.isfinite(scale):
        scale = 1.0
    return offset, scale


def encode_positions(P: NDArray[np.floating], offset, scale: float) -> NDArray[np.float16]:
    """Half values ``(P - offset) / scale`` of positions ``(..., 3)``."""
    return ((np.asarray(P, np.float64) - np.asarray(offset, np.float64)) / float(scale)).astype(np.float16)


def decode_positions(Q: NDArray[np.floating], offset, scale: float) -> NDArray[np.float32]:
    """Positions ``Q · scale + offset`` (float32) of stored half values ``(..., 3)``."""
    return (np.asarray(Q, np.float64) * float(scale) + np.asarray(offset, np.float64)).astype(np.float32)
