"""Small charts for the report, drawn with NumPy and Pillow (no plotting library).

:func:`histogram` bins values into bars; :func:`scatter` places labelled points. Both return
``(height, width, 3) uint8`` RGB arrays for :func:`toolkit.pictures.write_png`, with axis ticks
and labels in Pillow's built-in font.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from toolkit.pictures.colorbar import _font

__all__ = ["histogram", "scatter", "nice_ticks"]

_BAR = (70, 110, 170)
_HIGHLIGHT = (200, 60, 40)
_AXIS = (60, 60, 60)
_GRID = (225, 225, 225)
_MARGIN = (46, 12, 24, 40)  # left, right, top, bottom pixels


def nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    """About ``n`` round tick values (steps of 1, 2 or 5 × 10^k) within ``[lo, hi]``."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return [float(lo)]
    raw = (hi - lo) / max(1, n)
    mag = 10.0 ** np.floor(np.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    first = np.ceil(lo / step) * step
    return [float(round(t, 12)) for t in np.arange(first, hi + step * 1e-9, step)]


def _fmt(v: float) -> str:
    return f"{v:.3g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.1e}"


class _Canvas:
    """A white image with a plot area mapped from data ``[x0, x1] × [y0, y1]``."""

    def __init__(self, width: int, height: int, xr: tuple[float, float], yr: tuple[float, float]):
        from PIL import Image, ImageDraw

        self.img = Image.new("RGB", (width, height), (255, 255, 255))
        self.draw = ImageDraw.Draw(self.img)
        self.font = _font(11)
        left, right, top, bottom = _MARGIN
        self.box = (left, top, width - right, height - bottom)
        self.xr = xr if xr[1] > xr[0] else (xr[0] - 0.5, xr[0] + 0.5)
        self.yr = yr if yr[1] > yr[0] else (yr[0] - 0.5, yr[0] + 0.5)

    def px(self, x: float, y: float) -> tuple[float, float]:
        l, t, r, b = self.box
        return (
            l + (x - self.xr[0]) / (self.xr[1] - self.xr[0]) * (r - l),
            b - (y - self.yr[0]) / (self.yr[1] - self.yr[0]) * (b - t),
        )

    def axes(self, xlabel: str, ylabel: str, title: str) -> None:
        l, t, r, b = self.box
        for y in nice_ticks(*self.yr, 4):
            _, py = self.px(self.xr[0], y)
            self.draw.line([(l, py), (r, py)], fill=_GRID)
            self.draw.text((l - 4, py), _fmt(y), fill=_AXIS, font=self.font, anchor="rm")
        for x in nice_ticks(*self.xr, 5):
            px, _ = self.px(x, self.yr[0])
            self.draw.line([(px, b), (px, b + 3)], fill=_AXIS)
            self.draw.text((px, b + 5), _fmt(x), fill=_AXIS, font=self.font, anchor="ma")
        self.draw.rectangle([l, t, r, b], outline=_AXIS)
        self.draw.text(((l + r) / 2, b + 20), xlabel, fill=_AXIS, font=self.font, anchor="ma")
        self.draw.text((l, 4), f"{title}   ({ylabel})" if ylabel else title, fill=_AXIS, font=self.font)

    def array(self) -> NDArray[np.uint8]:
        return np.asarray(self.img, dtype=np.uint8).copy()


def _place_label(
    c: _Canvas, x: float, y: float, text: str, color: tuple[int, int, int], taken: list[tuple[float, float, float, float]]
) -> tuple[float, float, float, float]:
    """Draw ``text`` beside point (x, y): right of it unless it would leave the image, moved down
    past labels already drawn (``taken`` boxes, towards the plot's middle), so clustered points stay readable."""
    l, t, r, b = c.draw.textbbox((0, 0), text, font=c.font)
    w, h = r - l, b - t + 2
    tx = x + 7 if x + 7 + w < c.img.width - 2 else x - 7 - w
    ty = y - h
    step = -h if y > (c.box[1] + c.box[3]) / 2 else h  # stack into the emptier half of the plot
    while any(tx < bx1 and tx + w > bx0 and ty < by1 and ty + h > by0 for bx0, by0, bx1, by1 in taken):
        ty += step
    c.draw.text((tx, ty), text, fill=color, font=c.font)
    return (tx, ty, tx + w, ty + h)


def histogram(
    values: NDArray[np.float64],
    *,
    bins: int = 40,
    value_range: tuple[float, float] | None = None,
    xlabel: str = "",
    title: str = "",
    width: int = 420,
    height: int = 240,
    marker: float | None = None,
) -> NDArray[np.uint8]:
    """A bar chart of the counts of finite ``values`` in ``bins`` equal bins.

    ``value_range`` defaults to the 0.5 and 99.5 percentiles (outliers fall into the end
    bins, so one degenerate face does not squash the rest); ``marker`` draws a vertical line
    (the ideal value, e.g. 0).
    """
    v = np.asarray(values, np.float64).ravel()
    v = v[np.isfinite(v)]
    if value_range is None:
        value_range = (float(np.percentile(v, 0.5)), float(np.percentile(v, 99.5))) if len(v) else (0.0, 1.0)
    lo, hi = value_range
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    counts, edges = np.histogram(np.clip(v, lo, hi), bins=bins, range=(lo, hi))
    c = _Canvas(width, height, (lo, hi), (0.0, float(max(1, counts.max())) * 1.05))
    c.axes(xlabel, "count", title or f"{len(v)} values")
    for k, n in enumerate(counts):
        if n:
            x0, y0 = c.px(edges[k], n)
            x1, y1 = c.px(edges[k + 1], 0)
            c.draw.rectangle([x0 + 0.5, y0, max(x0 + 0.5, x1 - 0.5), y1], fill=_BAR)
    if marker is not None and lo <= marker <= hi:
        x, _ = c.px(marker, 0)
        c.draw.line([(x, c.box[1]), (x, c.box[3])], fill=_HIGHLIGHT, width=1)
    return c.array()


def scatter(
    points: Sequence[tuple[float, float]],
    labels: Sequence[str],
    *,
    highlight: int | None = None,
    xlabel: str = "",
    ylabel: str = "",
    title: str = "",
    width: int = 420,
    height: int = 300,
    connect: bool = True,
) -> NDArray[np.uint8]:
    """Labelled points (x, y), joined in the given order with ``connect``; point ``highlight`` in red."""
    p = np.asarray(points, np.float64).reshape(-1, 2)
    ok = np.isfinite(p).all(axis=1)
    q = p[ok] if ok.any() else np.zeros((1, 2))
    pad = 0.08 * np.maximum(q.max(axis=0) - q.min(axis=0), 1e-9)
    lo, hi = q.min(axis=0) - pad, q.max(axis=0) + pad
    c = _Canvas(width, height, (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])))
    c.axes(xlabel, ylabel, title)
    pix = [c.px(x, y) for x, y in p]
    if connect:
        line = [pix[k] for k in range(len(p)) if ok[k] and k != highlight]
        if len(line) > 1:
            c.draw.line(line, fill=_BAR, width=1)
    taken: list[tuple[float, float, float, float]] = []
    for k, ((x, y), text) in enumerate(zip(pix, labels)):
        if not ok[k]:
            continue
        color, r = (_HIGHLIGHT, 5) if k == highlight else (_BAR, 4)
        c.draw.ellipse([x - r, y - r, x + r, y + r], fill=color)
        taken.append(_place_label(c, x, y, text, color, taken))
    return c.array()
