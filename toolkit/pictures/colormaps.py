"""The picture palette and the two colour maps (diverging for signed values, sequential for magnitudes)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BACKGROUND",
    "CHECKER_COLORS",
    "SURFACE_GREY",
    "NORTH_SOUTH",
    "SEAM_RED",
    "NAN_COLOR",
    "diverging",
    "sequential",
    "apply_colormap",
]

BACKGROUND = (1.0, 1.0, 1.0)
CHECKER_COLORS = ((0.96, 0.62, 0.16), (0.14, 0.24, 0.52))
SURFACE_GREY = (0.80, 0.80, 0.80)
NORTH_SOUTH = ((0.55, 0.72, 0.92), (0.95, 0.78, 0.52))
SEAM_RED = (0.85, 0.08, 0.08)
#: the colour of NaN values in both colour maps
NAN_COLOR = (0.45, 0.45, 0.45)

# control points (t, r, g, b); the diverging centre is a light grey, distinct from the white background
_DIVERGING = np.array(
    [
        [-1.0, 0.02, 0.19, 0.38],
        [-0.5, 0.26, 0.58, 0.77],
        [0.0, 0.88, 0.88, 0.88],
        [0.5, 0.96, 0.55, 0.40],
        [1.0, 0.40, 0.00, 0.12],
    ]
)
_SEQUENTIAL = np.array(
    [  # viridis, sampled
        [0.00, 0.267, 0.005, 0.329],
        [0.25, 0.229, 0.322, 0.546],
        [0.50, 0.128, 0.567, 0.551],
        [0.75, 0.369, 0.789, 0.383],
        [1.00, 0.993, 0.906, 0.144],
    ]
)


def _interp_table(t: NDArray[np.float64], table: NDArray[np.float64]) -> NDArray[np.float64]:
    t = np.asarray(t, np.float64)
    out = np.empty(t.shape + (3,), np.float64)
    for k in range(3):
        out[..., k] = np.interp(t, table[:, 0], table[:, k + 1])
    bad = ~np.isfinite(t)
    out[bad] = NAN_COLOR
    return out


def diverging(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Blue - grey - red colours for ``t`` in [-1, 1] (clipped); NaN gives dark grey.

    Returns
    -------
    t.shape + (3,) float64
        RGB in [0, 1].
    """
    return _interp_table(np.clip(t, -1.0, 1.0), _DIVERGING)


def sequential(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Viridis-like colours for ``t`` in [0, 1] (clipped); NaN gives dark grey."""
    return _interp_table(np.clip(t, 0.0, 1.0), _SEQUENTIAL)


def apply_colormap(values: NDArray[np.float64], cmap: str, vmin: float, vmax: float) -> NDArray[np.float64]:
    """Map ``values`` linearly from ``[vmin, vmax]`` onto ``cmap`` ("diverging" or "sequential")."""
    values = np.asarray(values, np.float64)
    span = vmax - vmin if vmax > vmin else 1.0
    t = (values - vmin) / span
    if cmap == "diverging":
        return diverging(2.0 * t - 1.0)
    if cmap == "sequential":
        return sequential(t)
    raise ValueError(f"`cmap` must be 'diverging' or 'sequential', got {cmap!r}")
