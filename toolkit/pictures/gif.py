"""Animated GIFs and picture strips of rendered frames (Pillow)."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from toolkit.io.atomic import atomic_path

__all__ = ["encode_gif", "write_gif", "strip"]


def encode_gif(frames: Sequence[NDArray[np.uint8]], *, seconds_per_frame: float = 0.1, loop: bool = True) -> bytes:
    """Encode (height, width, 3) uint8 frames of one size as an animated GIF (adaptive palette per frame)."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to encode")
    shapes = {f.shape for f in frames}
    if len(shapes) != 1:
        raise ValueError(f"frames of {len(shapes)} different sizes; a GIF needs one size")
    images = [Image.fromarray(np.ascontiguousarray(f, np.uint8), "RGB") for f in frames]
    buf = io.BytesIO()
    images[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(20, int(round(1000 * seconds_per_frame))),
        loop=0 if loop else 1,
        disposal=1,
    )
    return buf.getvalue()


def write_gif(path: str, frames: Sequence[NDArray[np.uint8]], *, seconds_per_frame: float = 0.1, force: bool = True) -> str:
    """Write :func:`encode_gif` of ``frames`` atomically (:func:`toolkit.io.atomic.atomic_path`)."""
    data = encode_gif(frames, seconds_per_frame=seconds_per_frame)
    with atomic_path(path, force) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return os.path.abspath(path)


def strip(frames: Sequence[NDArray[np.uint8]]) -> NDArray[np.uint8]:
    """The frames side by side, left to right, as one (height, n·width, 3) picture."""
    if not frames:
        raise ValueError("no frames to put in a strip")
    return np.concatenate([np.asarray(f, np.uint8) for f in frames], axis=1)
