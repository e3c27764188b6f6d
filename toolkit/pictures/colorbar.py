"""Colour-bar legends: what a bar shows (:class:`ColorBar`) and drawing it with its ticks and label."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from toolkit.pictures.colormaps import apply_colormap

__all__ = ["ColorBar", "draw_colorbar"]


@dataclass
class ColorBar:
    """A colour-bar legend: ``cmap`` over ``[vmin, vmax]`` with a ``label`` and tick texts."""

    cmap: str
    vmin: float
    vmax: float
    label: str
    ticks: tuple[str, str, str] = ("", "", "")


def _font(size: int):
    """Pillow's built-in font at ``size`` pixels (its fixed-size bitmap font before Pillow 10.1)."""
    try:
        from PIL import ImageFont
    except ImportError:
        return None
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def draw_colorbar(img: NDArray[np.uint8], bar: ColorBar, x0: int, width: int) -> NDArray[np.uint8]:
    """Draw a vertical colour bar (vmax at the top) with its ticks and label into columns
    ``[x0, x0 + width)`` of ``img`` (modified in place and returned). Text needs Pillow; without
    it the bar is drawn unlabelled."""
    h = img.shape[0]
    top, bottom = int(0.12 * h), int(0.88 * h)
    bw = max(6, width // 4)
    bx = x0 + max(2, width // 10)
    t = np.linspace(1.0, 0.0, bottom - top)
    colors = apply_colormap(bar.vmin + t * (bar.vmax - bar.vmin), bar.cmap, bar.vmin, bar.vmax)
    img[top:bottom, bx : bx + bw] = np.rint(colors[:, None, :] * 255).astype(np.uint8)
    img[top - 1 : bottom + 1, [bx - 1, bx + bw]] = 0
    img[[top - 1, bottom], bx - 1 : bx + bw + 1] = 0
    font = _font(max(10, h // 40))
    if font is None:
        return img
    from PIL import Image, ImageDraw

    pil = Image.fromarray(img)
    d = ImageDraw.Draw(pil)
    tx = bx + bw + 4
    lo, mid, hi = bar.ticks
    for text, yy in ((hi, top), (mid, (top + bottom) // 2), (lo, bottom)):
        d.text((tx, yy), text, fill=(0, 0, 0), font=font, anchor="lm")
    d.text((img.shape[1] - 3, max(2, top - 8)), bar.label, fill=(0, 0, 0), font=font, anchor="rb")
    img[:] = np.asarray(pil)
    return img
