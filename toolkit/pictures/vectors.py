"""Row-wise unit vectors, the one piece of vector algebra scenes, cameras and the renderer share."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["unit"]


def unit(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``x`` scaled to length 1 along the last axis; zero vectors stay zero.

    Parameters
    ----------
    x : (..., 3) float64

    Returns
    -------
    (..., 3) float64
    """
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.where(n > 0, n, 1.0)
