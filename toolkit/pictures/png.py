"""PNG files of 8-bit RGB pictures: encoding and decoding (Pillow), and atomic writing."""

from __future__ import annotations

import io
import os

import numpy as np
from numpy.typing import NDArray

from toolkit.io.atomic import atomic_path

__all__ = ["encode_png", "write_png", "read_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def encode_png(rgb: NDArray[np.uint8]) -> bytes:
    """8-bit RGB PNG bytes of a (height, width, 3) uint8 array (Pillow's encoder, zlib level 6)."""
    from PIL import Image

    a = np.ascontiguousarray(rgb, np.uint8)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"`rgb` must be (height, width, 3) uint8, got {a.shape}")
    buf = io.BytesIO()
    Image.fromarray(a).save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def write_png(path: str, rgb: NDArray[np.uint8], *, force: bool = True) -> str:
    """Write ``rgb`` as a PNG atomically (:func:`toolkit.io.atomic.atomic_path`)."""
    data = encode_png(rgb)
    with atomic_path(path, force) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
    return os.path.abspath(path)


def read_png(path_or_bytes: str | bytes) -> NDArray[np.uint8]:
    """Read an 8-bit RGB or RGBA PNG (file path or bytes) into (height, width, 3) uint8, alpha dropped.

    Decoded by Pillow, so PNGs from any writer (every row filter, interlaced) work.
    """
    from PIL import Image

    if isinstance(path_or_bytes, bytes):
        data = path_or_bytes
    else:
        with open(path_or_bytes, "rb") as fh:
            data = fh.read()
    if data[:8] != _SIGNATURE:
        raise ValueError("not a PNG file")
    if len(data) < 33 or data[12:16] != b"IHDR":  # the PNG standard puts IHDR first
        raise ValueError("PNG without IHDR")
    depth, ctype = data[24], data[25]
    if depth != 8 or ctype not in (2, 6):
        raise ValueError(f"unsupported PNG (bit depth {depth}, colour type {ctype}): 8-bit RGB or RGBA expected")
    with Image.open(io.BytesIO(data)) as im:
        return np.array(im.convert("RGB"), np.uint8)
